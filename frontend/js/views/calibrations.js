// Calibrations: list (head, reference, last author/date), version history, diff of two versions, release, exports.
import { api } from '../api.js';
import { href, navigate } from '../router.js';
import { el, clear, field, fmtDate, fmtNum, toast, errorBox, spinner, modal, userMay } from '../util.js';
import { diffGrid } from '../components/table-editor.js';
import { tableDiff } from '../components/diff-view.js';
import { importPanel } from '../components/import-dialog.js';
import { fuzzyDiff } from '../fuzzy.js';

export const EXPORT_FORMATS = [
  ['dcm', 'DCM'], ['cdfx', 'CDFX'], ['csv', 'CSV'], ['json', 'JSON'], ['h', '.h'],
];

export function exportLinks(name, n) {
  return el('span.exports', EXPORT_FORMATS.map(([f, label]) => [el('a.btn.small', {
    href: api.exportUrl(name, n, f), download: '', 'data-testid': `export-${f}-v${n}`,
    'aria-label': `Export ${name} version ${n} as ${label === '.h' ? 'C header' : label}`, title: label === '.h' ? 'C header' : label,
  }, label), ' ']));
}

export async function render(root, route) {
  const selected = route.args[0] || null;
  // a diff named in the address is asked for at once, beside the calibration list and version history
  const qFrom = Number(route.query.get('from')); const qTo = Number(route.query.get('to'));
  const early = selected && qFrom && qTo && qFrom !== qTo ? fetchDiff(selected, qFrom, qTo) : null;
  const page = el('div.row');
  const left = el('div.col', { style: { flex: '0 0 520px' } });
  const right = el('div.col');
  page.append(left, right);
  root.append(page);

  const listPanel = el('section.panel', { 'aria-label': 'Calibrations' });
  left.append(listPanel);
  let cals;
  try {
    cals = await api.listCalibrations();
  } catch (e) {
    listPanel.append(errorBox(e, 'Could not load calibrations'));
    return null;
  }
  renderList(listPanel, cals, selected);
  left.append(newCalibrationPanel(cals));

  const name = selected || (cals[0] && cals[0].name);
  if (name) {
    right.append(spinner('Loading versions…'));
    // the history loads after the list is on screen
    loadDetail(right, name, route, name === selected ? early : null).catch((e) => { clear(right); right.append(errorBox(e, 'Could not load versions')); });
  } else {
    right.append(el('div.infobox', 'No calibration yet: create one from paper-default on the left.'));
  }
  return null;
}

function renderList(panel, cals, selected) {
  panel.append(el('div.panel-head', el('h1', 'Calibrations'), el('span.spacer'),
    el('span.muted.small', `${cals.length} dataset${cals.length === 1 ? '' : 's'}`)));
  const tbody = el('tbody');
  const active = selected || (cals[0] && cals[0].name);
  for (const c of cals) {
    const tr = el('tr.clickable', {
      class: c.name === active ? 'clickable selected' : 'clickable',
      'data-testid': `cal-row-${c.name}`,
      onclick: () => navigate('calibrations', [c.name]),
    },
    el('td', el('a.nowrap', { href: href('calibrations', [c.name]) }, el('b.mono', c.name)),
      c.description ? el('div.muted.small.ellipsis', { title: c.description }, c.description) : null),
    el('td.num', `v${c.head_version}`),
    el('td.num', c.reference_version !== null && c.reference_version !== undefined
      ? el('span.badge.ok', `v${c.reference_version}`) : el('span.muted', '–')),
    el('td', c.last_author || '–', el('div.muted.small.ellipsis', { title: c.last_message || '' }, c.last_message || '')),
    el('td.nowrap.small', fmtDate(c.updated_at)),
    el('td.nowrap', el('a.btn.small', { href: href('edit', [c.name, c.head_version]), onclick: (e) => e.stopPropagation(),
      'aria-label': `Edit ${c.name} head version` }, 'Edit')));
    tbody.append(tr);
  }
  panel.append(el('div.scroll', { style: { maxHeight: '420px' } }, el('table.data', { 'data-testid': 'calibrations-table' },
    el('thead', el('tr', el('th', 'Name'), el('th.num', 'Head'), el('th.num', 'Reference'), el('th', 'Last author'),
      el('th', 'Updated'), el('th', ''))), tbody)));
}

function newCalibrationPanel(cals) {
  const name = el('input', { type: 'text', placeholder: 'e.g. truck-22t-hill', pattern: '[A-Za-z0-9_.\\-]+' });
  const from = el('select', cals.map((c) => el('option', { value: c.name }, c.name)));
  const desc = el('input', { type: 'text', placeholder: 'optional' });
  const btn = el('button.btn.primary', { type: 'submit' }, 'Create');
  const form = el('form', {
    onsubmit: async (e) => {
      e.preventDefault();
      if (!name.value.trim()) { toast('a name is required', 'warn'); return; }
      btn.disabled = true;
      try {
        const info = await api.createCalibration({
          name: name.value.trim(), description: desc.value, from_calibration: from.value,
          message: `created from ${from.value}`,
        });
        toast(`created ${info.name}`, 'ok');
        navigate('calibrations', [info.name]);
      } catch (err) {
        toast(err.message, 'error', 6000);
      } finally {
        btn.disabled = false;
      }
    },
  }, el('div.inline-fields', field('New calibration name', name), field('Copy of', from), field('Description', desc), btn));
  return el('section.panel', el('details', el('summary', 'New calibration (copy of an existing one)'), form));
}

/** Administrators: delete the calibration (one with a released version needs a reason, kept in the audit log). */
function deleteButton(name, info) {
  return el('button.btn.small.danger', {
    type: 'button', 'data-testid': 'delete-calibration',
    onclick: async () => {
      const released = info.reference_version !== null && info.reference_version !== undefined;
      const reason = el('input#delete-reason', { type: 'text', maxlength: 500 });
      const ok = await modal(`Delete ${name}?`, [
        el('p', `All ${info.version_count} version(s) of ${name} are deleted.`),
        released ? el('p', el('b', `v${info.reference_version} is released.`), ' Say why it may go; the reason is kept in the audit log.') : null,
        field(released ? 'Reason (required)' : 'Reason', reason)],
      [{ label: 'Cancel', value: 'cancel' }, { label: 'Delete', value: 'ok', primary: true, testid: 'confirm-delete' }]);
      if (ok !== 'ok') return;
      try {
        await api.deleteCalibration(name, reason.value.trim());
        toast(`${name} deleted`, 'ok');
        navigate('calibrations', [], null, { replace: true });
      } catch (e) { toast(e.message, 'error', 6000); }
    },
  }, 'Delete…');
}

async function loadDetail(right, name, route, early = null) {
  const [info, versions] = await Promise.all([api.getCalibration(name), api.listVersions(name)]);
  clear(right);
  versions.sort((a, b) => b.number - a.number);
  const head = info.head_version;

  const hist = el('section.panel', { 'aria-label': `Versions of ${name}` });
  hist.append(el('div.panel-head', el('h2', `${name} — version history`), el('span.spacer'),
    el('span.badge.info', `head v${head}`),
    info.reference_version !== null && info.reference_version !== undefined
      ? el('span.badge.ok', `reference v${info.reference_version}`) : el('span.badge', 'no reference'),
    el('span.muted.small', `${info.parameter_count ?? '?'} parameters`),
    userMay('admin') ? deleteButton(name, info) : null));
  const tbody = el('tbody');
  for (const v of versions) {
    const rel = el('button.btn.small', {
      type: 'button', 'data-testid': `release-v${v.number}`, 'aria-label': `Release version ${v.number}`,
      onclick: async () => {
        const ok = await modal(`Release ${name} v${v.number}?`,
          el('p', 'The released version becomes the reference page that runs and exports are compared with.'),
          [{ label: 'Cancel', value: 'cancel' }, { label: 'Release', value: 'ok', primary: true, testid: 'confirm-release' }]);
        if (ok !== 'ok') return;
        try {
          await api.releaseVersion(name, v.number);
          toast(`${name} v${v.number} released`, 'ok');
          navigate('calibrations', [name], null, { replace: true });
        } catch (e) { toast(e.message, 'error', 6000); }
      },
    }, 'Release');
    tbody.append(el('tr', { 'data-testid': `version-row-${v.number}` },
      el('td.num', el('b', `v${v.number}`)),
      el('td.num.muted', v.parent !== null && v.parent !== undefined ? `v${v.parent}` : '–'),
      el('td', v.message || el('span.muted', '(no message)'),
        v.released ? [' ', el('span.badge.ok', { title: `released${v.released_by ? ` by ${v.released_by}` : ''} ${fmtDate(v.released_at)}` }, 'released')] : null,
        v.number === head ? [' ', el('span.badge.info', 'head')] : null),
      el('td', v.author),
      el('td.nowrap.small', fmtDate(v.created_at)),
      el('td.nowrap', el('a.btn.small', { href: href('edit', [name, v.number]), 'aria-label': `Edit version ${v.number}` }, 'Edit'), ' ',
        el('a.btn.small', { href: href('fuzzy', [name, v.number]), 'aria-label': `Fuzzy editor for version ${v.number}` }, 'Fuzzy'), ' ',
        v.released || !userMay('releaser') ? null : rel),
      el('td.nowrap', exportLinks(name, v.number))));
  }
  hist.append(el('div.scroll', { style: { maxHeight: '300px' } }, el('table.data', { 'data-testid': 'versions-table' },
    el('thead', el('tr', el('th.num', 'Ver'), el('th.num', 'Parent'), el('th', 'Message'), el('th', 'Author'),
      el('th', 'Created'), el('th', ''), el('th', 'Export'))), tbody)));
  right.append(hist);
  right.append(importPanel(name, versions.map((v) => v.number), head));

  // diff of two versions
  const q = route.query;
  const numbers = versions.map((v) => v.number);
  const defTo = Number(q.get('to')) || head;
  const defFrom = Number(q.get('from')) || (numbers.find((n) => n < defTo) ?? defTo);
  const selFrom = el('select', { 'aria-label': 'Diff from version' }, numbers.map((n) => el('option', { value: n, selected: n === defFrom }, `v${n}`)));
  const selTo = el('select', { 'aria-label': 'Diff to version' }, numbers.map((n) => el('option', { value: n, selected: n === defTo }, `v${n}`)));
  const out = el('div', { 'data-testid': 'diff-output' });
  const show = () => navigate('calibrations', [name], { from: selFrom.value, to: selTo.value }, { replace: true });
  const diffPanel = el('section.panel', { 'aria-label': 'Diff' },
    el('div.panel-head', el('h2', 'Compare versions'), el('span.spacer'),
      el('label.muted.small', { for: 'diff-from' }, 'from'), Object.assign(selFrom, { id: 'diff-from' }),
      el('label.muted.small', { for: 'diff-to' }, 'to'), Object.assign(selTo, { id: 'diff-to' }),
      el('button.btn', { type: 'button', onclick: show, 'data-testid': 'show-diff' }, 'Show diff')),
    out);
  right.append(diffPanel);
  const [dFrom, dTo] = [Number(selFrom.value), Number(selTo.value)];
  const pending = early && dFrom === Number(q.get('from')) && dTo === Number(q.get('to')) ? early : null;
  if (numbers.length > 1 || q.get('from')) await renderDiff(out, name, dFrom, dTo, pending);
  else out.append(el('div.muted', 'Only one version so far.'));
}

/** The diff of two versions and both versions (the diff lists a page of cells; the tables come from these). */
function fetchDiff(name, from, to) {
  const t0 = performance.now();
  const p = Promise.all([api.diff(name, from, to), api.getVersion(name, to), api.getVersion(name, from)]);
  p.catch(() => {}); // awaited (and its error shown) by renderDiff
  p.t0 = t0;
  return p;
}

async function renderDiff(out, name, from, to, pending = null) {
  clear(out);
  if (from === to) { out.append(el('div.muted', 'Pick two different versions.')); return; }
  out.append(spinner('Computing diff…'));
  const t0 = performance.now();
  let diff; let toVer; let fromVer;
  try {
    // the server lists the first page of changed cells with their count and a Δ summary; every cell of a
    // table is drawn from the two versions' values, so both are loaded beside the diff
    [diff, toVer, fromVer] = await (pending || fetchDiff(name, from, to));
  } catch (e) {
    clear(out); out.append(errorBox(e, 'Diff failed')); return;
  }
  const tFetch = performance.now();
  clear(out);
  const changed = diff.changed || [];
  out.append(el('div.toolbar',
    el('span.badge.warn', `${changed.length} changed`),
    el('span.badge.ok', `${(diff.added || []).length} added`),
    el('span.badge.bad', `${(diff.removed || []).length} removed`),
    diff.fuzzy_changed ? el('span.badge.info', 'fuzzy system changed') : null,
    el('span.muted.small', `v${diff.from_version ?? from} → v${diff.to_version ?? to}`)));
  if (diff.added && diff.added.length) out.append(el('div.small', el('b', 'Added: '), diff.added.join(', ')));
  if (diff.removed && diff.removed.length) out.append(el('div.small', el('b', 'Removed: '), diff.removed.join(', ')));
  if (!changed.length && !diff.fuzzy_changed) out.append(el('div.muted', 'No parameter differs.'));
  if (diff.fuzzy_changed && fromVer) out.append(fuzzyReview(fuzzyDiff(fromVer.dataset.fuzzy, toVer.dataset.fuzzy), name, to));
  const params = (toVer.dataset && toVer.dataset.parameters) || {};
  const before = (fromVer.dataset && fromVer.dataset.parameters) || {};
  let cellsShown = 0;
  for (const ch of changed) {
    const p = params[ch.parameter];
    const q = before[ch.parameter];
    const count = ch.cell_count ?? (ch.cells || []).length;
    const axisNotes = new Map();
    for (const a of ch.axis_changes || []) axisNotes.set(`${a.axis}:${a.index}`, { old: a.old, new: a.new });
    const block = el('div', { style: { margin: '10px 0' }, 'data-testid': `diff-param-${ch.parameter}` },
      el('div', el('b.mono', ch.parameter), ' ', el('span.muted.small', `fields: ${(ch.fields || []).join(', ')}`),
        ' ', el('span.muted.small', `${count.toLocaleString('en')} cell(s)`)));
    const shapeChanged = ch.old !== null && ch.old !== undefined;
    if (p && (p.kind === 'map' || p.kind === 'curve' || p.kind === 'array') && !shapeChanged && (count || axisNotes.size)) {
      const view = tableDiff(q, p, ch, axisNotes);
      cellsShown += view.cells.length;
      block.append(view);
    } else if (p && (p.kind === 'map' || p.kind === 'curve' || p.kind === 'array') && axisNotes.size) {
      block.append(diffGrid(p, axisNotes));
    } else if (shapeChanged || 'new' in ch && ch.new !== null && ch.new !== undefined) {
      block.append(el('div.mono.small', el('span.pos', fmtNum(ch.old, 8)), ' → ', el('span.neg', fmtNum(ch.new, 8))));
    } else if (p && (ch.cells || []).length) {
      const c = ch.cells[0];
      block.append(el('div.mono.small', `${fmtNum(c.old, 8)} → ${fmtNum(c.new, 8)}`));
    }
    out.append(block);
  }
  // what the diff cost: the server's answer (and its transfer) against drawing it (bench/ui_speed.py)
  const perf = { started_at: t0, fetch_ms: tFetch - t0, render_ms: performance.now() - tFetch, cells: cellsShown, paint_ms: null };
  window.__shiftcal.diff = perf;
  // the grids' first windows are drawn in the next animation frame: that is when the first change shows
  requestAnimationFrame(() => {
    perf.paint_ms = performance.now() - tFetch - perf.render_ms;
    perf.shownAt = performance.now(); // ms since this document's navigation started (bench/ui_speed.py)
  });
}

/** The fuzzy part of a diff: changed membership sets (old → new breakpoints), universes and rules. */
function fuzzyReview(d, name, to) {
  const abc = (s) => (s ? `${fmtNum(s.a, 6)} / ${fmtNum(s.b, 6)} / ${fmtNum(s.c, 6)}` : '—');
  const block = el('div', { style: { margin: '10px 0' }, 'data-testid': 'diff-fuzzy' },
    el('div', el('b', 'Fuzzy system'), ' ', el('a.small', { href: href('fuzzy', [name, to]) }, 'open in the fuzzy editor')));
  if (d.sets.length || d.universes.length) {
    block.append(el('table.data.small', { 'data-testid': 'diff-fuzzy-sets', style: { width: 'auto', marginTop: '4px' } },
      el('thead', el('tr', el('th', 'Variable'), el('th', 'Set'), el('th', 'old a / b / c'), el('th', 'new a / b / c'))),
      el('tbody', d.universes.map((u) => el('tr', { 'data-set': `${u.variable}:universe` }, el('td', u.variable), el('td', el('i', 'universe')),
        el('td.mono', `${fmtNum(u.old[0], 6)} … ${fmtNum(u.old[1], 6)}`), el('td.mono', `${fmtNum(u.new[0], 6)} … ${fmtNum(u.new[1], 6)}`))),
      d.sets.map((s) => el('tr', { 'data-set': `${s.variable}:${s.set}` }, el('td', s.variable), el('td.mono', s.set, s.old === null ? ' (added)' : s.new === null ? ' (removed)' : ''),
        el('td.mono', el('span.old-text', abc(s.old))), el('td.mono', abc(s.new)))))));
  }
  if (d.rules.length) {
    block.append(el('table.data.small', { 'data-testid': 'diff-fuzzy-rules', style: { width: 'auto', marginTop: '4px' } },
      el('thead', el('tr', el('th', 'Rule cell'), el('th', 'gradient'), el('th', 'mass'), el('th', 'old → new offset set'))),
      el('tbody', d.rules.map((r) => el('tr', { 'data-rule': r.cell.join(',') }, el('td.mono', `[${r.cell.join(', ')}]`), el('td', r.grade), el('td', r.mass),
        el('td.mono', el('span.old-text', r.old ?? '—'), ' → ', r.new ?? '—'))))));
  }
  if (d.resolution) block.append(el('div.small', `output resolution ${fmtNum(d.resolution.old)} → ${fmtNum(d.resolution.new)}`));
  if (!d.sets.length && !d.rules.length && !d.universes.length && !d.resolution) block.append(el('div.muted.small', 'Only names or order changed.'));
  return block;
}
