// Import a DCM, CDFX or JSON file onto a version: upload → import report (added, changed, skipped with the
// reason, notes) and plausibility problems → diff against the base version → save as a new version.
// Server side: POST /api/calibrations/{name}/import/preview (writes nothing) and POST .../import.
import { api } from '../api.js';
import { navigate } from '../router.js';
import { el, clear, field, fmtNum, toast, errorBox, spinner, getAuthor } from '../util.js';

const MAX_CELLS_SHOWN = 12;

/** The import panel of calibration `name`; `numbers` are its version numbers, `head` its head version. */
export function importPanel(name, numbers, head) {
  const file = el('input', { type: 'file', accept: '.dcm,.cdfx,.cdf,.xml,.json', 'data-testid': 'import-file',
    'aria-label': 'Calibration file to import' });
  const base = el('select', { 'aria-label': 'Import onto version', 'data-testid': 'import-base' },
    numbers.map((n) => el('option', { value: n, selected: n === head }, `v${n}${n === head ? ' (head)' : ''}`)));
  const message = el('input', { type: 'text', placeholder: 'import <file name>', 'data-testid': 'import-message' });
  const out = el('div', { 'data-testid': 'import-output' });
  const previewBtn = el('button.btn', { type: 'button', 'data-testid': 'import-preview' }, 'Preview import');
  let last = null; // {file, base, preview}

  previewBtn.addEventListener('click', async () => {
    const f = file.files && file.files[0];
    if (!f) { toast('choose a DCM, CDFX or JSON file first', 'warn'); return; }
    const form = new FormData();
    form.append('file', f, f.name);
    form.append('base_version', base.value);
    clear(out).append(spinner(`Reading ${f.name}…`));
    previewBtn.disabled = true;
    try {
      const preview = await api.importPreview(name, form);
      last = { file: f, base: Number(base.value), preview };
      renderPreview(out, name, last, message);
    } catch (e) {
      clear(out).append(errorBox(e, `Cannot import ${f.name}`));
      last = null;
    } finally {
      previewBtn.disabled = false;
    }
  });

  return el('section.panel', { 'aria-label': `Import into ${name}` },
    el('details', { 'data-testid': 'import-panel' },
      el('summary', 'Import a DCM, CDFX or JSON file as a new version'),
      el('p.muted.small', 'The file\'s parameters replace or add to those of the chosen version; nothing is removed. '
        + 'Preview first: you see what is added, changed and skipped (with the reason) and the diff, then save.'),
      el('div.inline-fields', field('File', file), field('Onto version', base), previewBtn),
      out));
}

function renderPreview(out, name, state, message) {
  const { preview, file } = state;
  const { report, diff, problems } = preview;
  clear(out);
  const skipped = report.skipped || [];
  const notes = report.notes || [];
  const changedNames = new Set((diff.changed || []).map((c) => c.parameter));
  out.append(el('div.toolbar', { 'data-testid': 'import-summary' },
    el('span.badge.info', `${(report.format || '').toUpperCase()} · onto v${preview.base_version}`),
    el('span.badge.ok', `${(report.added || []).length} added`),
    el('span.badge.warn', `${changedNames.size} changed`),
    el('span.badge.bad', `${skipped.length} skipped`),
    el('span.badge', `${notes.length} note${notes.length === 1 ? '' : 's'}`),
    report.fuzzy_imported ? el('span.badge.info', 'fuzzy system in the file') : null,
    (diff.dataset_changed || []).length ? el('span.badge.info', `${diff.dataset_changed.join(', ')} changed`) : null));

  if (problems && problems.length) {
    out.append(el('div.errorbox', { role: 'alert', 'data-testid': 'import-problems' },
      el('strong', `${problems.length} plausibility problem${problems.length === 1 ? '' : 's'}: saving would be refused`),
      el('ul', problems.slice(0, 50).map((p) => el('li', el('b.mono', p.parameter),
        p.cell ? ` [${p.cell.join(', ')}]` : '', p.axis ? ` (axis ${p.axis})` : '', ': ', p.message)))));
  }
  if (skipped.length) {
    out.append(el('h3', 'Skipped (not imported)'),
      el('table.data', { 'data-testid': 'import-skipped' }, el('thead', el('tr', el('th', 'Block'), el('th', 'Reason'))),
        el('tbody', skipped.map((s) => el('tr', el('td.mono', s.name), el('td', s.reason))))));
  }
  if ((report.added || []).length) {
    out.append(el('h3', 'Added'), el('div.small.mono', { 'data-testid': 'import-added' }, report.added.join(', ')));
  }
  out.append(el('h3', 'Changed (diff against the base version)'));
  const diffBox = el('div', { 'data-testid': 'import-diff' });
  if (!(diff.changed || []).length) diffBox.append(el('div.muted', 'No parameter of the base version changes.'));
  for (const ch of diff.changed || []) diffBox.append(changeBlock(ch));
  out.append(diffBox);
  if (notes.length) {
    out.append(el('details', el('summary', `Notes (${notes.length}): imported, with something not kept or resolved`),
      el('table.data', { 'data-testid': 'import-notes' }, el('tbody', notes.map((n) => el('tr', el('td.mono', n.name), el('td', n.reason)))))));
  }

  const nothing = !(report.added || []).length && !changedNames.size && !diff.fuzzy_changed && !(diff.dataset_changed || []).length;
  const save = el('button.btn.primary', { type: 'button', 'data-testid': 'import-save',
    disabled: !!(problems && problems.length) || nothing }, 'Save as new version');
  save.addEventListener('click', async () => {
    const form = new FormData();
    form.append('file', file, file.name);
    form.append('author', getAuthor());
    form.append('base_version', String(preview.base_version));
    if (message.value.trim()) form.append('message', message.value.trim());
    save.disabled = true;
    try {
      const res = await api.importFile(name, form);
      toast(`${file.name} saved as ${name} v${res.version.number}`, 'ok', 6000);
      navigate('calibrations', [name], { from: preview.base_version, to: res.version.number });
    } catch (e) {
      save.disabled = false;
      const what = e.status === 409 ? 'Someone saved a new version meanwhile: preview again' : 'Import failed';
      out.append(errorBox(e, what));
    }
  });
  out.append(el('div.inline-fields', { style: { marginTop: '10px' } }, field('Message', message), save,
    nothing ? el('span.muted.small', 'nothing to save: the file matches the base version') : null));
}

function changeBlock(ch) {
  const shared = Object.entries(ch.shared_axes || {});
  const block = el('div', { style: { margin: '8px 0' }, 'data-testid': `import-diff-${ch.parameter}` },
    el('div', el('b.mono', ch.parameter), ' ', el('span.muted.small', `fields: ${(ch.fields || []).join(', ')}`),
      shared.map(([axis, ref]) => [' ', el('span.badge.info', `axis ${axis} from shared axis ${ref}`)])));
  const rows = [];
  for (const c of (ch.cells || []).slice(0, MAX_CELLS_SHOWN)) {
    rows.push(el('tr', el('td.mono', c.cell && c.cell.length ? `[${c.cell.join(', ')}]` : 'value'),
      el('td.num', fmtNum(c.old, 8)), el('td.num', fmtNum(c.new, 8))));
  }
  for (const a of (ch.axis_changes || []).slice(0, MAX_CELLS_SHOWN)) {
    rows.push(el('tr', el('td.mono', `${a.axis}[${a.index}]`), el('td.num', fmtNum(a.old, 8)), el('td.num', fmtNum(a.new, 8))));
  }
  for (const [f, pair] of Object.entries(ch.meta || {})) {
    rows.push(el('tr', el('td.mono', f), el('td', shortText(pair[0])), el('td', shortText(pair[1]))));
  }
  if ('old' in ch && ch.old !== null && !(ch.cells || []).length) {
    rows.push(el('tr', el('td.mono', 'values'), el('td', shortText(ch.old)), el('td', shortText(ch.new))));
  }
  if (rows.length) {
    block.append(el('table.data.small', el('thead', el('tr', el('th', 'where'), el('th', 'base'), el('th', 'file'))), el('tbody', rows)));
  }
  const more = (ch.cells || []).length - MAX_CELLS_SHOWN;
  if (more > 0) block.append(el('div.muted.small', `… and ${more} more cell(s)`));
  return block;
}

function shortText(v) {
  if (v === null || v === undefined) return '–';
  const s = typeof v === 'string' ? v : JSON.stringify(v);
  return s.length > 80 ? `${s.slice(0, 77)}…` : s;
}
