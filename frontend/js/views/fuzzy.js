// Fuzzy editor: membership functions (plotted, editable), the 3×3 rule table, and the offset surface —
// a live preview computed in the browser, and the server-compiled FZY_OffsetMap of the saved version.
import { api } from '../api.js';
import { href, navigate, setLeaveGuard, noteHash, parseHash } from '../router.js';
import { loadDraft, saveDraft, dropDraft } from '../drafts.js';
import { el, clear, fmtNum, toast, errorBox, spinner, deepCopy, getAuthor, modal, field, linspace, extent } from '../util.js';
import { react, purge, baseLayout, axisStyle, COLORS, HEAT_SCALE, webglInfo } from '../components/plots.js';
import { trimf, surface, checkVariable } from '../fuzzy.js';

const OFFSET_MAP = 'FZY_OffsetMap';

export async function render(root, route) {
  let [name, version] = route.args;
  if (!name) {
    const cals = await api.listCalibrations();
    if (!cals.length) { root.append(el('div.infobox', 'No calibration exists yet.')); return null; }
    navigate('fuzzy', [cals[0].name, cals[0].head_version], null, { replace: true });
    return null;
  }
  if (!version) {
    const info = await api.getCalibration(name);
    navigate('fuzzy', [name, info.head_version], null, { replace: true });
    return null;
  }
  root.append(spinner('Loading fuzzy system…'));
  let ver;
  try { ver = await api.getVersion(name, Number(version)); } catch (e) { clear(root); root.append(errorBox(e, 'Could not load version')); return null; }
  clear(root);
  if (!ver.dataset.fuzzy) { root.append(el('div.warnbox', `${name} v${version} has no fuzzy system.`)); return null; }
  const holder = { view: null };
  const mountView = (vv, edits = null) => {
    if (holder.view) holder.view.destroy();
    clear(root);
    holder.view = new FuzzyView(root, name, vv, mountView, edits);
  };
  mountView(ver);
  return () => holder.view.destroy();
}

/** Leaves of a JSON value by path ("mass.sets.0.a", "rules.2.0" …). */
function leaves(obj, prefix = '', out = new Map()) {
  if (obj !== null && typeof obj === 'object') {
    for (const [k, v] of Object.entries(obj)) leaves(v, prefix ? `${prefix}.${k}` : k, out);
  } else out.set(prefix, obj);
  return out;
}

function setPath(obj, path, value) {
  const keys = path.split('.');
  let o = obj;
  for (const k of keys.slice(0, -1)) o = o[k];
  o[keys[keys.length - 1]] = value;
}

/**
 * Three-way merge of fuzzy systems: what I changed from my base goes onto the head; everything else
 * is the head's. Returns {merged, conflicts (paths both changed differently), structural}.
 */
export function rebaseFuzzy(base, mine, head) {
  const lb = leaves(base); const lm = leaves(mine); const lh = leaves(head);
  const sameKeys = (a, b) => a.size === b.size && [...a.keys()].every((k) => b.has(k));
  if (!sameKeys(lb, lm) || !sameKeys(lb, lh)) return { merged: deepCopy(mine), conflicts: [], structural: true };
  const merged = deepCopy(head);
  const conflicts = [];
  for (const [path, mv] of lm) {
    const bv = lb.get(path); const hv = lh.get(path);
    if (mv === bv) continue;
    if (hv !== bv && hv !== mv) conflicts.push(path);
    setPath(merged, path, mv);
  }
  return { merged, conflicts, structural: false };
}

class FuzzyView {
  constructor(root, name, ver, remount = null, edits = null) {
    this.name = name;
    this.version = ver.number;
    this.base = ver.dataset.fuzzy;
    this.fz = deepCopy(edits || this.base);
    this.remount = remount;
    this.stored = ver.dataset.parameters[OFFSET_MAP] || null;
    this.plots = [];
    this.timer = null;

    const left = el('div');
    const right = el('div');
    this.saveBtn = el('button.btn.primary', { type: 'button', 'data-testid': 'fuzzy-save', onclick: () => this.save() }, 'Save version…');
    this.resetBtn = el('button.btn', { type: 'button', onclick: () => { this.fz = deepCopy(this.base); this.renderAll(); } }, 'Reset');
    this.errors = el('div', { 'data-testid': 'fuzzy-problems' });
    root.append(el('section.panel', el('div.panel-head', el('h1', { style: { margin: 0 } }, 'Fuzzy shift offset · ', el('span.mono', name), ` v${this.version}`),
      el('span.muted.small', 'Mamdani: min implication, max aggregation, centroid'), el('span.spacer'),
      el('a.btn', { href: href('edit', [name, this.version], { param: OFFSET_MAP }) }, 'Compiled map in table editor'),
      this.resetBtn, this.saveBtn), this.errors));
    const grid = el('div.fuzzy-layout', { style: { marginTop: '12px' } }, left, right);
    root.append(grid);
    this.varHosts = {};
    for (const key of ['mass', 'grade', 'offset']) {
      const host = el('section.panel', { 'aria-label': `Membership functions of ${key}` });
      this.varHosts[key] = host;
      left.append(host);
    }
    this.rulesHost = el('section.panel', { 'aria-label': 'Rule table' });
    this.previewPlot = el('div.plot', { style: { height: '330px' }, 'data-testid': 'fuzzy-preview' });
    this.storedPlot = el('div.plot', { style: { height: '250px' }, 'data-testid': 'fuzzy-stored' });
    this.previewInfo = el('div.small.muted', { 'data-testid': 'fuzzy-preview-info' });
    // a 3-D scene costs about a second per draw on software WebGL: contour map by default there
    this.previewMode = el('select', { id: 'fuzzy-preview-mode', 'aria-label': 'Preview plot type',
      onchange: () => { purge(this.previewPlot); this.plotPreview(); } },
    [['contour', 'contour map'], ['surface', '3-D surface']].map(([v, l]) => el('option', { value: v, selected: v === (webglInfo().software ? 'contour' : 'surface') }, l)));
    right.append(this.rulesHost,
      el('section.panel', { 'aria-label': 'Offset surface preview' }, el('div.panel-head', el('h2', 'Offset surface'),
        el('span.badge.warn', { title: 'computed in the browser from the sets and rules; the server recompiles FZY_OffsetMap on save' }, 'PREVIEW · not saved'),
        el('span.spacer'), this.previewMode),
      this.previewPlot, this.previewInfo),
      el('section.panel', { 'aria-label': 'Stored compiled map' }, el('div.panel-head', el('h2', `Stored ${OFFSET_MAP} (server, v${this.version})`)), this.storedPlot));
    this.renderAll();
    this.plotStored();
    if (!edits) this.offerDraft();
    setLeaveGuard((target) => {
      if (!this.dirty() || this.saved) return null;
      const r = parseHash(target);
      if (r.view === 'fuzzy' && r.args[0] === this.name && Number(r.args[1]) === this.version) return null;
      this.writeDraft();
      return { message: `The fuzzy system of ${this.name} v${this.version} is edited and not saved.`,
        discard: () => { this.discarded = true; dropDraft(this.name, 'fuzzy'); } };
    });
  }

  // ---- drafts: the edited fuzzy system kept in local storage until saved or discarded ----
  writeDraft() {
    if (this.saved || this.discarded || this.draftPending) return;
    if (this.dirty()) saveDraft(this.name, { base_version: this.version, changes: { '@fuzzy': this.fz } }, 'fuzzy');
    else dropDraft(this.name, 'fuzzy');
  }

  offerDraft() {
    const d = loadDraft(this.name, 'fuzzy');
    const fz = d && d.changes && d.changes['@fuzzy'];
    if (!fz || JSON.stringify(fz) === JSON.stringify(this.base)) return;
    this.draftPending = true;
    const banner = el('div.infobox.draft-banner', { role: 'alert', 'data-testid': 'draft-banner' },
      el('strong', 'Unsaved draft: '), `a fuzzy system edited on v${d.base_version}, kept in this browser since ${d.saved_at ? d.saved_at.slice(0, 16).replace('T', ' ') : '?'}. `,
      el('button.btn.small.primary', { type: 'button', 'data-testid': 'draft-restore', onclick: () => {
        banner.remove(); this.draftPending = false; this.fz = deepCopy(fz); this.renderAll(); toast('draft restored', 'ok');
      } }, 'Restore draft'), ' ',
      el('button.btn.small', { type: 'button', 'data-testid': 'draft-discard', onclick: () => {
        banner.remove(); this.draftPending = false; dropDraft(this.name, 'fuzzy');
      } }, 'Discard draft'));
    this.errors.before(banner);
  }

  destroy() {
    clearTimeout(this.timer);
    clearTimeout(this.draftTimer);
    this.writeDraft();
    for (const d of [this.previewPlot, this.storedPlot, ...Object.values(this.varHosts).map((h) => h.querySelector('.plot'))]) purge(d);
  }

  dirty() { return JSON.stringify(this.fz) !== JSON.stringify(this.base); }

  renderAll() {
    for (const key of ['mass', 'grade', 'offset']) this.renderVariable(key);
    this.renderRules();
    this.changed();
  }

  changed() {
    this.saveBtn.disabled = !this.dirty();
    clearTimeout(this.draftTimer);
    this.draftTimer = setTimeout(() => this.writeDraft(), 400);
    const probs = ['mass', 'grade', 'offset'].flatMap((k) => checkVariable(this.fz[k]));
    clear(this.errors);
    if (probs.length) this.errors.append(el('div.warnbox', el('b', 'Check: '), probs.join(' · ')));
    for (const key of ['mass', 'grade', 'offset']) this.plotVariable(key);
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.plotPreview(), 30);
  }

  renderVariable(key) {
    const host = clear(this.varHosts[key]);
    const v = this.fz[key];
    const title = key === 'grade' ? 'Gradient' : key === 'mass' ? 'Mass' : 'Output: shift-point offset';
    const bv = this.base && this.base[key];
    // a value that differs from the saved version is outlined (sets as well as rules)
    const mark = (i, was) => {
      const changed = was !== undefined && Number(i.value) !== was;
      i.classList.toggle('fz-changed', changed);
      i.title = changed ? `saved: ${was}` : '';
    };
    const num = (val, label, on, was) => {
      const i = el('input', { type: 'number', value: val, step: 'any', 'aria-label': label });
      mark(i, was);
      i.addEventListener('input', () => { const x = Number(i.value); if (i.value !== '' && Number.isFinite(x)) { on(x); mark(i, was); this.changed(); } });
      return i;
    };
    const lo = num(v.universe[0], `${key} universe lower bound`, (x) => { v.universe = [x, v.universe[1]]; }, bv ? bv.universe[0] : undefined);
    const hi = num(v.universe[1], `${key} universe upper bound`, (x) => { v.universe = [v.universe[0], x]; }, bv ? bv.universe[1] : undefined);
    const tbody = el('tbody');
    v.sets.forEach((s, i) => {
      const bs = bv ? bv.sets.find((x) => x.name === s.name) : undefined;
      tbody.append(el('tr', { 'data-set': s.name, class: bs ? '' : 'fz-new' }, el('td', el('span.legend-swatch', { style: { background: COLORS[i % COLORS.length] } }), el('b.mono', s.name)),
        ['a', 'b', 'c'].map((k) => el('td', num(s[k], `${key} set ${s.name} ${k}`, (x) => { s[k] = x; }, bs ? bs[k] : undefined)))));
    });
    const plot = el('div.plot', { style: { height: '150px', minHeight: '150px' }, 'data-testid': `mf-plot-${key}` });
    host.append(el('div.panel-head', el('h2', `${title} [${v.unit || '–'}]`), el('span.spacer'),
      el('span.muted.small', 'universe'), lo, el('span.muted', '…'), hi),
    el('div.row', el('table.data.setstable', { style: { width: 'auto' } }, el('thead', el('tr', el('th', 'Set'), el('th', 'a (foot)'), el('th', 'b (peak)'), el('th', 'c (foot)'))), tbody),
      el('div.col', plot)));
  }

  async plotVariable(key) {
    const v = this.fz[key];
    const plot = this.varHosts[key].querySelector('.plot');
    if (!plot) return;
    const [lo, hi] = v.universe;
    const xs = linspace(lo, hi, 301);
    const data = v.sets.map((s, i) => ({ x: xs, y: xs.map((x) => trimf(x, s.a, s.b, s.c)), name: s.name, mode: 'lines',
      line: { color: COLORS[i % COLORS.length], width: 2 }, fill: 'tozeroy', fillcolor: `${COLORS[i % COLORS.length]}22` }));
    const ax = axisStyle();
    try {
      await react(plot, data, baseLayout({ margin: { l: 30, r: 8, t: 6, b: 26 }, showlegend: false,
        xaxis: { ...ax, range: [lo, hi] }, yaxis: { ...ax, range: [0, 1.05], dtick: 0.5 } }), { displayModeBar: false });
    } catch (e) { console.warn(e); }
  }

  renderRules() {
    const host = clear(this.rulesHost);
    const fz = this.fz;
    const outNames = fz.offset.sets.map((s) => s.name);
    const table = el('table.rules', { 'data-testid': 'rule-table' },
      el('thead', el('tr', el('th', 'gradient \\ mass'), fz.mass.sets.map((s) => el('th', s.name)))),
      el('tbody', fz.grade.sets.map((g, i) => el('tr', el('th', g.name), fz.mass.sets.map((m, j) => {
        const sel = el('select', { 'aria-label': `Rule: gradient ${g.name}, mass ${m.name}`, 'data-testid': `rule-${i}-${j}` },
          outNames.map((o) => el('option', { value: o, selected: fz.rules[i] && fz.rules[i][j] === o }, o)));
        if (this.base.rules[i] && this.base.rules[i][j] !== fz.rules[i][j]) sel.style.outline = '2px solid var(--changed)';
        sel.addEventListener('change', () => {
          fz.rules[i][j] = sel.value;
          sel.style.outline = this.base.rules[i][j] !== sel.value ? '2px solid var(--changed)' : '';
          this.changed();
        });
        return el('td', sel);
      })))));
    host.append(el('div.panel-head', el('h2', 'Rule table'), el('span.muted.small', 'rows: gradient sets · columns: mass sets · cell: offset set')), table);
  }

  axes() {
    if (this.stored && this.stored.kind === 'map') {
      const massOnX = /mass/i.test(this.stored.x_label || '') || !/grad/i.test(this.stored.x_label || '');
      return massOnX ? { mass: this.stored.x, grade: this.stored.y, massOnX } : { mass: this.stored.y, grade: this.stored.x, massOnX };
    }
    return { mass: linspace(...this.fz.mass.universe, 39), grade: linspace(...this.fz.grade.universe, 41), massOnX: true };
  }

  async plotPreview() {
    const t0 = performance.now();
    const { mass, grade } = this.axes();
    let z;
    try { z = surface(this.fz, mass, grade); } catch (e) { this.previewInfo.textContent = `preview failed: ${e.message}`; return; }
    const ms = performance.now() - t0;
    const [zlo, zhi] = extent(z.flat());
    let info = `${grade.length} × ${mass.length} points in ${ms.toFixed(1)} ms · offset ${fmtNum(zlo)} … ${fmtNum(zhi)} km/h`;
    if (this.stored && !this.dirty()) {
      const s = this.storedGradeByMass();
      let dmax = 0;
      z.forEach((row, i) => row.forEach((v, j) => { dmax = Math.max(dmax, Math.abs(v - s[i][j])); }));
      info += ` · max |preview − stored| = ${fmtNum(dmax, 3)} km/h`;
      this.previewInfo.dataset.maxdiff = String(dmax);
    } else {
      delete this.previewInfo.dataset.maxdiff;
    }
    this.previewInfo.textContent = info;
    this.previewZ = z;
    try {
      const ax = axisStyle();
      if (this.previewMode.value === 'contour') {
        await react(this.previewPlot, [{ type: 'contour', x: mass, y: grade, z, colorscale: HEAT_SCALE, colorbar: { thickness: 10, title: { text: 'km/h' } },
          contours: { coloring: 'heatmap', showlabels: true, labelfont: { size: 9, color: '#0d1117' } }, line: { width: 0.5, color: 'rgba(0,0,0,.35)' },
          hovertemplate: 'mass %{x:.0f} kg<br>sin α %{y:.3f}<br>offset %{z:.2f} km/h<extra></extra>' }],
        baseLayout({ margin: { l: 55, r: 10, t: 6, b: 40 }, xaxis: { ...ax, title: { text: 'mass [kg]' } }, yaxis: { ...ax, title: { text: 'gradient [sin α]' } } }));
        return;
      }
      await react(this.previewPlot, [{ type: 'surface', x: mass, y: grade, z, colorscale: HEAT_SCALE, colorbar: { thickness: 10, title: { text: 'km/h' } },
        contours: { z: { show: true, usecolormap: true, project: { z: true } } } }],
      baseLayout({ margin: { l: 0, r: 0, t: 6, b: 0 },
        scene: { xaxis: { title: { text: 'mass [kg]' }, color: '#9aa4ae' }, yaxis: { title: { text: 'gradient [sin α]' }, color: '#9aa4ae' },
          zaxis: { title: { text: 'offset [km/h]' }, color: '#9aa4ae' }, camera: { eye: { x: -1.5, y: -1.6, z: 0.9 } } } }));
    } catch (e) { console.warn(e); }
  }

  storedGradeByMass() {
    const { massOnX } = this.axes();
    const v = this.stored.values;
    if (massOnX) return v;
    return v[0].map((_, j) => v.map((row) => row[j]));
  }

  async plotStored() {
    if (!this.stored) { this.storedPlot.append(el('div.muted', 'This version has no compiled map.')); return; }
    const p = this.stored;
    const ax = axisStyle();
    try {
      await react(this.storedPlot, [{ type: 'heatmap', x: p.x, y: p.y, z: p.values, colorscale: HEAT_SCALE, colorbar: { thickness: 10, title: { text: p.unit } } }],
        baseLayout({ margin: { l: 55, r: 10, t: 6, b: 40 }, xaxis: { ...ax, title: { text: `${p.x_label} [${p.unit_x}]` } }, yaxis: { ...ax, title: { text: `${p.y_label} [${p.unit_y}]` } } }));
    } catch (e) { console.warn(e); }
  }

  async showConflict(e) {
    const d = e.detail || {};
    const head = d.head_version;
    const diff = d.diff || {};
    const changed = (diff.changed || []).map((c) => c.parameter).filter((p) => p !== OFFSET_MAP);
    const body = [el('p', `Version v${head} was saved after your base v${this.version}.`),
      el('ul.small', diff.fuzzy_changed ? el('li', el('b', 'the fuzzy system changed too'), ' — rebasing keeps your sets and rules where you edited them') : el('li', 'the fuzzy system is unchanged there'),
        changed.length ? el('li', 'parameters changed: ', el('span.mono', changed.slice(0, 8).join(', ')), changed.length > 8 ? ` … ${changed.length - 8} more` : '') : null),
      el('p.small.muted', 'Rebase puts what you changed onto the head and takes everything else from it; values both of you changed get yours and are listed.')];
    const choice = await modal('Someone saved a newer version', body, [
      { label: 'Cancel', value: 'cancel' },
      { label: `Load v${head} (drop my edits)`, value: 'drop' },
      { label: `Rebase my edit onto v${head}`, value: 'rebase', primary: true, testid: 'confirm-rebase' }]);
    if (choice === 'drop') { this.discarded = true; dropDraft(this.name, 'fuzzy'); setLeaveGuard(null); navigate('fuzzy', [this.name, head]); }
    else if (choice === 'rebase') await this.rebase(head);
  }

  async rebase(head) {
    let hv;
    try { hv = await api.getVersion(this.name, head); } catch (e) { toast(e.message, 'error'); return; }
    if (!hv.dataset.fuzzy) { toast(`v${head} has no fuzzy system`, 'error'); return; }
    const { merged, conflicts, structural } = rebaseFuzzy(this.base, this.fz, hv.dataset.fuzzy);
    history.replaceState(null, '', href('fuzzy', [this.name, head]));
    noteHash();
    document.getElementById('app')?.setAttribute('data-route', location.hash);
    this.remount(hv, merged);
    if (structural) toast(`rebased onto v${head}: the sets differ in number, so your whole fuzzy system is kept`, 'warn', 9000);
    else if (conflicts.length) toast(`rebased onto v${head}; ${conflicts.length} value(s) changed by both — yours kept: ${conflicts.slice(0, 5).join(', ')}`, 'warn', 9000);
    else toast(`rebased onto v${head}; review and save again`, 'ok');
  }

  async save() {
    const msg = el('textarea', { id: 'fuzzy-save-message', 'aria-label': 'Version message', placeholder: 'What changed and why' });
    const choice = await modal(`Save fuzzy system of ${this.name}`, [el('p.small.muted', `Base v${this.version} · author ${getAuthor()} · the server recompiles ${OFFSET_MAP}`), field('Message', msg)],
      [{ label: 'Cancel', value: 'cancel' }, { label: 'Save version', value: 'save', primary: true, testid: 'confirm-save' }]);
    if (choice !== 'save') return;
    try {
      const v = await api.createVersion(this.name, { base_version: this.version, message: msg.value.trim() || 'fuzzy system edit', changes: {}, fuzzy: this.fz });
      toast(`saved ${this.name} v${v.number}; ${OFFSET_MAP} recompiled`, 'ok');
      this.saved = true;
      dropDraft(this.name, 'fuzzy');
      setLeaveGuard(null);
      navigate('fuzzy', [this.name, v.number]);
    } catch (e) {
      if (e.status === 422 && e.detail && Array.isArray(e.detail.problems)) {
        clear(this.errors);
        this.errors.append(el('div.errorbox', { role: 'alert' }, el('b', e.detail.message || 'rejected'),
          el('ul.problems', e.detail.problems.map((p) => el('li', el('span.mono', p.parameter), p.cell ? ` [${p.cell.join(',')}]` : '', `: ${p.message}`)))));
      } else if (e.status === 409) {
        await this.showConflict(e);
      } else toast(`save failed: ${e.message}`, 'error', 8000);
    }
  }
}
