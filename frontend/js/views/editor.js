// Table editor view: parameter list, INCA-style grid, live plot, save as new version (422 / 409 handling).
import { api } from '../api.js';
import { href, navigate } from '../router.js';
import { el, clear, field, fmtNum, fmtDate, toast, errorBox, spinner, deepCopy, getAuthor, modal } from '../util.js';
import { TableEditor, changedKeys, cellInfo, getCell, gridShape, HEAT_CSS } from '../components/table-editor.js';
import { react, purge, baseLayout, axisStyle, COLORS, HEAT_SCALE, webglInfo } from '../components/plots.js';

const KIND_LABEL = { scalar: 'scal', array: 'arr', curve: 'curve', map: 'map' };
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

export async function render(root, route) {
  let [name, version] = route.args;
  if (!name) {
    const cals = await api.listCalibrations();
    if (!cals.length) { root.append(el('div.infobox', 'No calibration exists yet.')); return null; }
    navigate('edit', [cals[0].name, cals[0].head_version], null, { replace: true });
    return null;
  }
  if (!version) {
    const info = await api.getCalibration(name);
    navigate('edit', [name, info.head_version], route.query, { replace: true });
    return null;
  }
  version = Number(version);
  root.append(spinner(`Loading ${name} v${version}…`));
  let ver; let info;
  try {
    [ver, info] = await Promise.all([api.getVersion(name, version), api.getCalibration(name)]);
  } catch (e) {
    clear(root); root.append(errorBox(e, `Could not load ${name} v${version}`)); return null;
  }
  clear(root);
  const view = new EditorView(root, name, ver, info, route.query.get('param'));
  return () => view.destroy();
}

class EditorView {
  constructor(root, name, ver, info, paramName) {
    this.root = root;
    this.name = name;
    this.baseVersion = ver.number;
    this.headVersion = info.head_version;
    this.base = ver.dataset.parameters;
    this.fuzzy = ver.dataset.fuzzy;
    this.work = deepCopy(this.base);
    this.problems = [];
    const names = Object.keys(this.work);
    const firstEditable = names.find((n) => !this.work[n].derived && this.work[n].kind !== 'scalar') || names[0];
    this.current = paramName && this.work[paramName] ? paramName : firstEditable;
    this.build();
    this.select(this.current);
  }

  destroy() {
    clearTimeout(this.surfaceTimer);
    this.editor.destroy();
    purge(this.plotA); purge(this.plotB);
    window.removeEventListener('beforeunload', this.onUnload);
  }

  modifiedNames() { return Object.keys(this.work).filter((n) => !same(this.work[n], this.base[n])); }

  build() {
    const root = this.root;
    this.header = el('div.panel-head');
    this.list = el('nav.panel.param-list', { 'aria-label': 'Parameters' });
    this.meta = el('div');
    this.problemBox = el('div', { 'data-testid': 'problems' });
    this.selInfo = el('span.muted.small.mono', { 'aria-live': 'polite' });
    this.operand = el('input', { type: 'text', id: 'op-operand', inputmode: 'decimal', placeholder: 'value', style: { width: '80px' },
      'aria-label': 'Operand for range operations' });
    const opBtn = (op, label, title) => el('button.btn', { type: 'button', title, 'data-testid': `op-${op}`,
      onclick: () => { this.editor.applyOp(op, Number(String(this.operand.value).replace(',', '.'))); this.editor.wrap.focus(); } }, label);
    this.undoBtn = el('button.btn', { type: 'button', title: 'Undo (Ctrl+Z)', 'aria-label': 'Undo', onclick: () => this.editor.undo() }, '↶ Undo');
    this.redoBtn = el('button.btn', { type: 'button', title: 'Redo (Ctrl+Y)', 'aria-label': 'Redo', onclick: () => this.editor.redo() }, '↷ Redo');
    this.saveBtn = el('button.btn.primary', { type: 'button', 'data-testid': 'save-version', onclick: () => this.save() }, 'Save version…');
    this.revertBtn = el('button.btn', { type: 'button', title: 'Discard the edits of this parameter', onclick: () => this.revert() }, 'Revert');
    const toolbar = this.toolbar = el('div.toolbar', this.undoBtn, this.redoBtn, el('span.sep'),
      el('label.muted.small', { for: 'op-operand' }, 'Selection'), this.operand,
      opBtn('set', '= Set', 'Set the selected cells to the value'),
      opBtn('add', '+ Add', 'Add the value to the selected cells'),
      opBtn('mul', '× Multiply', 'Multiply the selected cells by the value'),
      opBtn('interp', 'Interpolate', 'Linear (1-D) or bilinear (2-D) interpolation between the corners of the selection'),
      el('span.sep'), this.revertBtn);
    this.gridHost = el('div');
    this.plotA = el('div.plot', { 'data-testid': 'param-plot', style: { height: '280px' } });
    this.plotB = el('div.plot', { 'data-testid': 'param-plot-3d', style: { height: '270px', minHeight: '120px' } });
    this.history = el('div.small');
    const center = el('section.panel', { 'aria-label': 'Table editor' }, this.header, this.meta, toolbar, this.problemBox, this.gridHost,
      el('div.row', { style: { marginTop: '6px', alignItems: 'center' } },
        el('div.heat-legend', el('span', 'low'), el('span.bar', { style: { background: HEAT_CSS } }), el('span', 'high')),
        el('span.small', el('span.legend-swatch', { style: { border: '2px solid var(--changed)' } }), 'changed vs base'),
        el('span.small', el('span.legend-swatch', { style: { border: '2px solid var(--bad)' } }), 'rejected by server'),
        el('span.grow'), this.selInfo),
      el('div.muted.small', { style: { marginTop: '4px' } },
        'Arrows/Tab/Enter move · type or F2 to edit · Shift+arrows or drag to select · Ctrl+V pastes a spreadsheet block · Ctrl+Z/Ctrl+Y'));
    const side = el('section.panel', { 'aria-label': 'Plot' }, this.plotA, this.plotB, el('h3', 'Parameter history'), this.history);
    root.append(el('div.editor-layout', this.list, center, side));
    this.editor = new TableEditor(this.gridHost, {
      label: 'calibration table',
      onChange: () => this.onEdit(),
      onSelection: (s) => {
        this.selInfo.textContent = s.count ? `${s.count} cell${s.count > 1 ? 's' : ''} · min ${fmtNum(s.min)} · max ${fmtNum(s.max)} · mean ${fmtNum(s.mean)}` : '';
      },
    });
    this.onUnload = (e) => { if (this.modifiedNames().length) { e.preventDefault(); e.returnValue = ''; } };
    window.addEventListener('beforeunload', this.onUnload);
    this.renderHeader();
    this.renderList();
  }

  renderHeader() {
    clear(this.header);
    const mods = this.modifiedNames().length;
    this.header.append(el('h1.nowrap', { style: { margin: 0, fontSize: '15px' } }, el('span.mono', this.name), ` · base v${this.baseVersion}`),
      this.baseVersion < this.headVersion ? el('span.badge.warn', { title: 'saving will need a rebase' }, `head is v${this.headVersion}`) : el('span.badge.info', 'head'),
      el('span.spacer'),
      el('a.btn.small', { href: href('fuzzy', [this.name, this.baseVersion]) }, 'Fuzzy'),
      el('a.btn.small', { href: href('calibrations', [this.name]) }, 'History'),
      el('span.badge', { class: mods ? 'badge warn' : 'badge', 'data-testid': 'modified-count' }, `${mods} modified`),
      this.saveBtn);
    this.saveBtn.disabled = mods === 0;
  }

  renderList() {
    clear(this.list);
    const byGroup = new Map();
    for (const [n, p] of Object.entries(this.work)) {
      const g = p.group || 'other';
      if (!byGroup.has(g)) byGroup.set(g, []);
      byGroup.get(g).push(n);
    }
    const probNames = new Set(this.problems.map((p) => p.parameter));
    for (const [g, names] of [...byGroup.entries()].sort()) {
      this.list.append(el('div.group', g));
      for (const n of names.sort()) {
        const p = this.work[n];
        const cls = ['pl'];
        if (n === this.current) cls.push('active');
        if (!same(p, this.base[n])) cls.push('modified');
        if (probNames.has(n)) cls.push('hasproblem');
        if (p.derived) cls.push('derived');
        this.list.append(el('a', {
          class: cls.join(' '), href: href('edit', [this.name, this.baseVersion], { param: n }),
          'data-param': n, title: p.description || n,
          onclick: (e) => { e.preventDefault(); this.select(n); },
        }, el('span.kind', KIND_LABEL[p.kind] || p.kind), n, p.derived ? el('span.badge', { title: 'derived, read-only', style: { marginLeft: '4px' } }, 'RO') : null,
        el('span.flag')));
      }
    }
  }

  select(n) {
    if (this.editor.editing) this.editor.commitEdit(false);
    this.current = n;
    history.replaceState(null, '', href('edit', [this.name, this.baseVersion], { param: n }));
    const p = this.work[n];
    clear(this.meta);
    const lim = (v) => (v === null || v === undefined ? '–' : fmtNum(v, 6));
    this.meta.append(el('h2', { 'data-testid': 'param-name' }, el('span.mono', n), ' ', el('span.badge', p.kind),
      p.derived ? el('span.badge.warn', { style: { marginLeft: '4px' } }, 'derived · read-only') : null),
    el('dl.param-meta',
      el('dt', 'Description'), el('dd', p.description || '–'),
      el('dt', 'Unit'), el('dd', `${p.unit || '–'}${p.kind === 'curve' || p.kind === 'map' ? ` over ${p.x_label || 'x'} [${p.unit_x || ''}]` : ''}${p.kind === 'map' ? ` × ${p.y_label || 'y'} [${p.unit_y || ''}]` : ''}`),
      el('dt', 'Limits'), el('dd', `${lim(p.min)} … ${lim(p.max)}`)));
    if (p.derived) {
      this.meta.append(el('div.infobox.small', 'Computed by the server from the fuzzy sets and rules. ',
        el('a', { href: href('fuzzy', [this.name, this.baseVersion]) }, 'Edit the fuzzy system'), ' to change it.'));
    }
    this.toolbar.style.display = p.derived ? 'none' : '';
    this.editor.setParam(p, this.base[n], this.problems.filter((x) => x.parameter === n));
    this.renderList();
    this.renderProblems();
    this.updateButtons();
    this.plot();
    this.loadHistory(n);
  }

  onEdit() {
    this.renderHeader();
    this.renderList();
    this.updateButtons();
    this.plot();
  }

  updateButtons() {
    this.undoBtn.disabled = !this.editor.canUndo();
    this.redoBtn.disabled = !this.editor.canRedo();
    this.revertBtn.disabled = same(this.work[this.current], this.base[this.current]);
  }

  revert() {
    const n = this.current;
    if (!this.base[n]) return;
    this.editor.mutate(() => {
      const b = deepCopy(this.base[n]);
      this.work[n].x = b.x; this.work[n].y = b.y; this.work[n].values = b.values;
    });
  }

  renderProblems() {
    clear(this.problemBox);
    if (!this.problems.length) return;
    this.problemBox.append(el('div.errorbox', { role: 'alert' },
      el('strong', this.problemMessage || 'The server rejected the version:'),
      el('ul.problems', this.problems.map((pr) => el('li',
        el('a', { onclick: () => this.select(pr.parameter) }, el('span.mono', pr.parameter)),
        pr.cell ? ` [${pr.cell.join(', ')}]` : '', pr.axis ? ` (axis ${pr.axis})` : '', ': ', pr.message)))));
  }

  async plot() {
    const p = this.work[this.current];
    const b = this.base[this.current];
    const ax = axisStyle();
    try {
      if (p.kind === 'curve' || p.kind === 'array') {
        const x = p.kind === 'curve' ? p.x : p.values.map((_, i) => i);
        const data = [];
        // the other curves of the same group (e.g. the whole shift schedule), faint
        for (const [n, q] of Object.entries(this.work)) {
          if (n === this.current || q.kind !== 'curve' || q.group !== p.group || q.x_label !== p.x_label) continue;
          data.push({ x: q.x, y: q.values, name: n, mode: 'lines', line: { width: 1, color: '#5b6673' }, hoverinfo: 'name+y' });
        }
        if (b && !same(b.values, p.values)) {
          data.push({ x: b.kind === 'curve' ? b.x : x, y: b.values, name: `v${this.baseVersion}`, mode: 'lines', line: { dash: 'dot', color: '#8b96a3' } });
        }
        data.push({ x, y: p.values, name: this.current, mode: 'lines+markers', line: { color: COLORS[0], width: 2 }, marker: { size: 6 } });
        await react(this.plotA, data, baseLayout({
          margin: { l: 50, r: 10, t: 50, b: 40 },
          xaxis: { ...ax, title: { text: `${p.x_label || 'index'} ${p.unit_x ? `[${p.unit_x}]` : ''}` } },
          yaxis: { ...ax, title: { text: p.unit || '' } },
          legend: { orientation: 'h', y: 1.02, yanchor: 'bottom', x: 0, font: { size: 10 } },
        }));
        this.plotB.style.display = 'none';
        purge(this.plotB);
        this.surfaceKey = undefined;
      } else if (p.kind === 'map') {
        const titleX = `${p.x_label || 'x'} [${p.unit_x || ''}]`;
        const titleY = `${p.y_label || 'y'} [${p.unit_y || ''}]`;
        await react(this.plotA, [{ type: 'heatmap', x: p.x, y: p.y, z: p.values, colorscale: HEAT_SCALE, zsmooth: false,
          colorbar: { thickness: 10, title: { text: p.unit || '' } }, hovertemplate: 'x %{x}<br>y %{y}<br>%{z}<extra></extra>' }],
        baseLayout({ title: { text: `${this.current} — heat map`, font: { size: 12 } }, margin: { l: 55, r: 10, t: 28, b: 44 },
          xaxis: { ...ax, title: { text: titleX } }, yaxis: { ...ax, title: { text: titleY } } }));
        this.plotB.style.display = '';
        this.scheduleSurface(p);
      } else {
        purge(this.plotA); purge(this.plotB);
        clear(this.plotA);
        this.plotA.append(el('div.muted', { style: { padding: '20px' } }, 'Scalar parameter: no plot.'));
        this.plotB.style.display = 'none';
      }
    } catch (e) {
      console.warn('plot failed', e);
    }
  }

  /** The 3-D surface is costly (WebGL): drawn after the heat map, at most every 300 ms while editing. */
  scheduleSurface(p) {
    clearTimeout(this.surfaceTimer);
    if (webglInfo().software && !this.surfaceOn) {
      // software WebGL (no GPU): a 3-D scene costs about a second per draw, so it is drawn on request
      purge(this.plotB);
      this.surfaceKey = undefined;
      clear(this.plotB);
      this.plotB.append(el('div.infobox.small', { style: { margin: '20px' } }, 'No GPU: the 3-D surface is drawn on request. ',
        el('button.btn.small', { type: 'button', 'data-testid': 'draw-surface', onclick: () => { this.surfaceOn = true; this.scheduleSurface(this.work[this.current]); } }, 'Draw 3-D surface')));
      return;
    }
    const key = `${this.current}|${JSON.stringify([p.x, p.y, p.values])}`;
    if (key === this.surfaceKey) return;
    this.surfaceTimer = setTimeout(async () => {
      if (this.work[this.current] !== p) return;
      if (this.plotB.querySelector('.infobox')) { purge(this.plotB); clear(this.plotB); }
      this.surfaceKey = key;
      try {
        await react(this.plotB, [{ type: 'surface', x: p.x, y: p.y, z: p.values, colorscale: HEAT_SCALE, showscale: false }],
          baseLayout({ title: { text: '3-D surface', font: { size: 12 } }, margin: { l: 0, r: 0, t: 26, b: 0 },
            scene: { xaxis: { title: { text: p.x_label || 'x' }, color: '#9aa4ae' }, yaxis: { title: { text: p.y_label || 'y' }, color: '#9aa4ae' },
              zaxis: { title: { text: p.unit || '' }, color: '#9aa4ae' }, camera: { eye: { x: 1.6, y: -1.6, z: 0.9 } } } }));
      } catch (e) { console.warn('surface plot failed', e); }
    }, this.surfaceKey === undefined ? 60 : (webglInfo().software ? 700 : 250));
  }

  async loadHistory(n) {
    clear(this.history);
    try {
      const h = await api.parameterHistory(this.name, n);
      if (n !== this.current) return;
      clear(this.history);
      this.history.append(el('table.data', el('tbody', h.slice(-8).reverse().map((e) => el('tr',
        el('td.num', `v${e.version}`), el('td', el('span.badge', e.change)), el('td', e.author), el('td', e.message),
        el('td.nowrap', fmtDate(e.created_at)))))));
    } catch (e) {
      this.history.append(el('span.muted', `history unavailable (${e.message})`));
    }
  }

  buildChanges() {
    const changes = {};
    for (const n of this.modifiedNames()) {
      const w = this.work[n];
      const b = this.base[n] || {};
      const ch = {};
      for (const f of ['x', 'y', 'values']) if (!same(w[f], b[f])) ch[f] = w[f];
      changes[n] = ch;
    }
    return changes;
  }

  async save() {
    if (this.editor.editing) this.editor.commitEdit(false);
    const changes = this.buildChanges();
    const names = Object.keys(changes);
    if (!names.length) { toast('nothing to save', 'warn'); return; }
    const msg = el('textarea', { id: 'save-message', 'aria-label': 'Version message', placeholder: 'What changed and why', required: true });
    const summary = el('ul.small', names.map((n) => el('li', el('span.mono', n), ` — ${changedKeys(this.work[n], this.base[n]).size} cell(s)`)));
    const choice = await modal(`Save new version of ${this.name}`, [
      el('p.small.muted', `Base v${this.baseVersion} · author ${getAuthor()}`), summary, field('Message', msg)],
    [{ label: 'Cancel', value: 'cancel' }, { label: 'Save version', value: 'save', primary: true, testid: 'confirm-save' }]);
    if (choice !== 'save') return;
    const message = msg.value.trim() || `edit ${names.join(', ')}`;
    this.saveBtn.disabled = true;
    try {
      const v = await api.createVersion(this.name, { base_version: this.baseVersion, message, changes });
      toast(`saved ${this.name} v${v.number}`, 'ok');
      window.removeEventListener('beforeunload', this.onUnload);
      navigate('edit', [this.name, v.number], { param: this.current });
    } catch (e) {
      this.saveBtn.disabled = false;
      if (e.status === 422) this.showProblems(e);
      else if (e.status === 409) this.showConflict(e, changes);
      else toast(`save failed: ${e.message}`, 'error', 8000);
    }
  }

  showProblems(e) {
    const d = e.detail || {};
    let problems = Array.isArray(d.problems) ? d.problems : [];
    if (!problems.length && Array.isArray(d)) {
      // FastAPI request validation (body shape) rather than calibration plausibility
      problems = d.map((x) => ({ parameter: (x.loc || []).find((l) => this.work[l]) || this.current, cell: null, axis: null, message: x.msg }));
    }
    if (!problems.length) problems = [{ parameter: this.current, cell: null, axis: null, message: e.message }];
    this.problems = problems;
    this.problemMessage = typeof d.message === 'string' ? d.message : 'The server rejected the version:';
    toast(`rejected: ${problems.length} problem(s)`, 'error', 6000);
    const first = problems.find((p) => p.parameter === this.current) ? this.current : (problems[0].parameter in this.work ? problems[0].parameter : this.current);
    this.select(first);
  }

  async showConflict(e, myChanges) {
    const d = e.detail || {};
    const head = d.head_version;
    const diff = d.diff || { changed: [] };
    const mine = new Set(Object.keys(myChanges));
    const body = [el('p', `Version v${head} was saved after your base v${this.baseVersion}. Changed meanwhile:`)];
    const list = el('ul.small');
    for (const ch of diff.changed || []) {
      const overlap = mine.has(ch.parameter);
      list.append(el('li', el('span.mono', ch.parameter), overlap ? el('span.badge.warn', { style: { marginLeft: '4px' } }, 'you edited it too') : null,
        el('div.mono', (ch.cells || []).slice(0, 8).map((c) => `[${(c.cell || []).join(',')}] ${fmtNum(c.old)} → ${fmtNum(c.new)}`).join('  ')),
        (ch.cells || []).length > 8 ? el('div.muted', `… ${(ch.cells || []).length - 8} more`) : null));
    }
    if (diff.added && diff.added.length) list.append(el('li', `added: ${diff.added.join(', ')}`));
    if (diff.removed && diff.removed.length) list.append(el('li', `removed: ${diff.removed.join(', ')}`));
    if (diff.fuzzy_changed) list.append(el('li', 'the fuzzy system changed'));
    if (!list.children.length) list.append(el('li.muted', '(no details sent by the server)'));
    body.push(list, el('p.small.muted', 'Rebase keeps the cells you edited and takes everything else from the new head; '
      + 'cells both of you changed get your value and are listed.'));
    const choice = await modal('Someone saved a newer version', body, [
      { label: 'Cancel', value: 'cancel' },
      { label: `Load v${head} (drop my edits)`, value: 'drop' },
      { label: `Rebase my edit onto v${head}`, value: 'rebase', primary: true, testid: 'confirm-rebase' }]);
    if (choice === 'drop') {
      window.removeEventListener('beforeunload', this.onUnload);
      navigate('edit', [this.name, head], { param: this.current });
    } else if (choice === 'rebase') {
      await this.rebase(head);
    }
  }

  async rebase(head) {
    let hv;
    try { hv = await api.getVersion(this.name, head); } catch (e) { toast(e.message, 'error'); return; }
    const headParams = hv.dataset.parameters;
    const rebased = deepCopy(headParams);
    const conflicts = [];
    for (const n of this.modifiedNames()) {
      const w = this.work[n]; const b = this.base[n]; const h = headParams[n];
      if (!h || !b || !same(gridShape(h), gridShape(w)) || !same(gridShape(b), gridShape(w))) { rebased[n] = deepCopy(w); continue; }
      const { rows, cols } = gridShape(w);
      for (let r = 0; r < rows; r += 1) {
        for (let c = 0; c < cols; c += 1) {
          const info = cellInfo(w, r, c);
          if (!['x', 'y', 'v'].includes(info.type)) continue;
          const mv = getCell(w, info); const bv = getCell(b, info); const hvv = getCell(h, info);
          if (mv === bv) continue;
          if (hvv !== bv && hvv !== mv) conflicts.push(`${n} ${info.type}${info.cell ? `[${info.cell.join(',')}]` : `[${info.ix ?? info.iy}]`}`);
          const tgt = rebased[n];
          if (info.type === 'x') tgt.x[info.ix] = mv;
          else if (info.type === 'y') tgt.y[info.iy] = mv;
          else if (w.kind === 'scalar') tgt.values = mv;
          else if (w.kind === 'map') tgt.values[info.iy][info.ix] = mv;
          else tgt.values[info.ix] = mv;
        }
      }
    }
    this.base = headParams;
    this.fuzzy = hv.dataset.fuzzy;
    this.work = rebased;
    this.baseVersion = head;
    this.headVersion = Math.max(this.headVersion, head);
    this.problems = [];
    this.editor.stacks.clear();
    this.renderHeader();
    this.select(this.work[this.current] ? this.current : Object.keys(this.work)[0]);
    if (conflicts.length) toast(`rebased onto v${head}; ${conflicts.length} cell(s) changed by both — yours kept: ${conflicts.slice(0, 5).join(', ')}`, 'warn', 9000);
    else toast(`rebased onto v${head}; review and save again`, 'ok');
  }
}
