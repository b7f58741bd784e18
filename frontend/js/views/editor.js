// Table editor view (the calibration workbench): parameter browser (search, filters, scalar lists), the
// virtualised INCA-style grid, the shift-schedule editor, live plot, value history, release state, drafts in
// local storage and a guard against leaving with unsaved edits; save as new version (422 / 409 handling).
import { api } from '../api.js';
import { valueEditor, axisLinks, isTextKind } from '../components/value-editor.js';
import { href, navigate, setLeaveGuard, noteHash, parseHash } from '../router.js';
import { el, clear, field, fmtNum, fmtDate, toast, errorBox, spinner, deepCopy, getAuthor, modal } from '../util.js';
import { TableEditor, changedKeys, cellInfo, getCell, gridShape, HEAT_CSS } from '../components/table-editor.js';
import { react, purge, baseLayout, axisStyle, COLORS, HEAT_SCALE } from '../components/plots.js';
import { SurfaceView } from '../components/surface3d.js';
import { ScheduleEditor } from '../components/schedule-editor.js';
import { scalarList } from '../components/scalar-list.js';
import { valueHistory } from '../components/value-history.js';
import { hasSchedule, checkSchedule, LINES, MIN_HYSTERESIS } from '../schedule-model.js';
import { GRADE_UNITS, gradeConversions, hasGrade } from '../units.js';
import { loadDraft, saveDraft, dropDraft } from '../drafts.js';

const KIND_LABEL = { scalar: 'scal', array: 'arr', curve: 'curve', map: 'map' };
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);
export const SCHEDULE = '__schedule';
/** "AdaptiveShift" → "Adaptive shift" (group names are CamelCase in the datasets). */
export const groupTitle = (g) => String(g || 'other').replace(/([a-z0-9])([A-Z])/g, '$1 $2').replace(/(?<= )[A-Z](?=[a-z])/g, (c) => c.toLowerCase());
/** Does parameter `p` (named `n`) match a search text (name, description, unit, axis labels)? */
export function matches(n, p, text) {
  const t = text.trim().toLowerCase();
  if (!t) return true;
  const hay = [n, p.description, p.unit, p.unit_x, p.unit_y, p.x_label, p.y_label, p.group, groupTitle(p.group)].filter(Boolean).join(' ').toLowerCase();
  return t.split(/\s+/).every((w) => hay.includes(w));
}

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
  let ver; let info; let release = null;
  try {
    [ver, info, release] = await Promise.all([api.getVersion(name, version), api.getCalibration(name),
      api.versionRelease(name, version).catch(() => null)]);
  } catch (e) {
    clear(root); root.append(errorBox(e, `Could not load ${name} v${version}`)); return null;
  }
  clear(root);
  const view = new EditorView(root, name, ver, info, route.query.get('param'), release);
  return () => view.destroy();
}

class EditorView {
  constructor(root, name, ver, info, paramName, release) {
    this.root = root;
    this.name = name;
    this.release = release;
    this.filter = { text: '', group: '', kind: '', modified: false };
    this.gradeUnit = localStorage.getItem('shiftcal.gradeUnit') || 'sin';
    this.baseVersion = ver.number;
    this.headVersion = info.head_version;
    this.base = ver.dataset.parameters;
    this.fuzzy = ver.dataset.fuzzy;
    this.work = deepCopy(this.base);
    this.problems = [];
    const names = Object.keys(this.work);
    const firstEditable = names.find((n) => !this.work[n].derived && this.work[n].kind !== 'scalar') || names[0];
    this.current = paramName === SCHEDULE || (paramName && this.work[paramName]) ? paramName : firstEditable;
    this.draft = loadDraft(name);
    this.build();
    this.select(this.current);
    this.offerDraft();
    setLeaveGuard((target) => this.leaveGuard(target));
  }

  destroy() {
    cancelAnimationFrame(this.plotFrame);
    clearTimeout(this.surfaceTimer);
    clearTimeout(this.draftTimer);
    this.writeDraft();
    this.editor.destroy();
    if (this.schedule) this.schedule.destroy();
    purge(this.plotA);
    if (this.surface) this.surface.destroy();
    window.removeEventListener('beforeunload', this.onUnload);
  }

  // ---- nothing lost unsaved: drafts in local storage, a guard on leaving ----
  leaveGuard(target) {
    const mods = this.modifiedNames();
    if (!mods.length || this.saved) return null;
    const r = parseHash(target);
    if (r.view === 'edit' && r.args[0] === this.name && Number(r.args[1]) === this.baseVersion) return null;
    this.writeDraft();
    return {
      message: `${mods.length} parameter(s) of ${this.name} v${this.baseVersion} are edited and not saved: ${mods.slice(0, 6).join(', ')}${mods.length > 6 ? ' …' : ''}.`,
      discard: () => { this.discarded = true; dropDraft(this.name); },
    };
  }

  /** Writes (or clears) the draft of this calibration: the changed fields of every modified parameter. */
  writeDraft() {
    if (this.saved || this.discarded || this.draftPending) return;
    const changes = this.buildChanges();
    if (!Object.keys(changes).length) { dropDraft(this.name); this.draftState = null; return; }
    if (saveDraft(this.name, { base_version: this.baseVersion, current: this.current, changes })) this.draftState = new Date();
    else this.draftState = 'full';
  }

  scheduleDraft() {
    clearTimeout(this.draftTimer);
    this.draftTimer = setTimeout(() => { this.writeDraft(); this.renderHeader(); }, 400);
  }

  offerDraft() {
    const d = this.draft;
    if (!d || !d.changes || !Object.keys(d.changes).length) return;
    const names = Object.keys(d.changes).filter((n) => this.work[n]);
    if (!names.length) { dropDraft(this.name); return; }
    this.draftPending = true;
    const other = d.base_version !== this.baseVersion;
    const banner = el('div.infobox.draft-banner', { role: 'alert', 'data-testid': 'draft-banner' },
      el('strong', 'Unsaved draft: '),
      `${names.length} parameter(s) edited on v${d.base_version}, kept in this browser since ${fmtDate(d.saved_at)}: `,
      el('span.mono', names.slice(0, 5).join(', ')), names.length > 5 ? ' …' : '', '. ',
      other ? el('span.badge.warn', `made on v${d.base_version}, you are on v${this.baseVersion}: restoring puts those values onto v${this.baseVersion}`) : null,
      ' ',
      el('button.btn.small.primary', { type: 'button', 'data-testid': 'draft-restore', onclick: () => { banner.remove(); this.restoreDraft(d); } }, 'Restore draft'), ' ',
      el('button.btn.small', { type: 'button', 'data-testid': 'draft-discard', onclick: () => { banner.remove(); this.draftPending = false; dropDraft(this.name); toast('draft discarded', 'info'); } }, 'Discard draft'));
    this.centerPanel.prepend(banner);
  }

  restoreDraft(d) {
    this.draftPending = false;
    this.editSeq = (this.editSeq || 0) + 1;
    for (const [n, ch] of Object.entries(d.changes)) {
      const w = this.work[n];
      if (!w) continue;
      for (const f of ['x', 'y', 'values']) if (f in ch) w[f] = deepCopy(ch[f]);
    }
    this.editor.stacks.clear();
    const cur = d.current && (d.current === SCHEDULE || this.work[d.current]) ? d.current : this.current;
    this.select(cur);
    this.onEdit();
    toast(`draft restored: ${Object.keys(d.changes).length} parameter(s)`, 'ok');
  }

  /** Whether parameter `n` differs from the base (memoised per edit: a large map is compared once per change). */
  isModified(n) {
    const seq = this.editSeq || 0;
    if (!this.modMemo || this.modMemo.seq !== seq) this.modMemo = { seq, map: new Map() };
    let m = this.modMemo.map.get(n);
    if (m === undefined) { m = !same(this.work[n], this.base[n]); this.modMemo.map.set(n, m); }
    return m;
  }

  modifiedNames() { return Object.keys(this.work).filter((n) => this.isModified(n)); }

  build() {
    const root = this.root;
    this.header = el('div.panel-head');
    this.list = el('nav.panel.param-list', { 'aria-label': 'Parameters', 'data-testid': 'param-list' });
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
    this.valueHost = el('div');
    this.plotA = el('div.plot', { 'data-testid': 'param-plot', style: { height: '280px' } });
    this.plotB = el('div.plot', { 'data-testid': 'param-plot-3d', style: { height: '270px', minHeight: '120px' } });
    this.history = el('div.small');
    this.unitSel = el('select', { id: 'grade-unit', 'data-testid': 'grade-unit', 'aria-label': 'Gradient unit',
      onchange: () => { this.gradeUnit = this.unitSel.value; localStorage.setItem('shiftcal.gradeUnit', this.gradeUnit); this.applyUnits(); this.plot(); } },
    Object.values(GRADE_UNITS).map((u) => el('option', { value: u.id, selected: u.id === this.gradeUnit }, u.label)));
    this.unitBox = el('span.unit-box', el('label.muted.small', { for: 'grade-unit' }, 'Gradient in'), this.unitSel);
    toolbar.append(el('span.sep'), this.unitBox);
    this.paramPane = el('div.param-pane');
    this.schedulePane = el('div.schedule-pane', { 'data-testid': 'schedule-editor' });
    this.scalarPane = el('div.scalar-pane', { 'data-testid': 'scalar-list' });
    const center = this.centerPanel = el('section.panel', { 'aria-label': 'Table editor' }, this.header, this.paramPane, this.schedulePane, this.scalarPane);
    this.paramPane.append(this.meta, toolbar, this.problemBox, this.valueHost, this.gridHost,
      el('div.row', { style: { marginTop: '6px', alignItems: 'center' } },
        el('div.heat-legend', el('span', 'low'), el('span.bar', { style: { background: HEAT_CSS } }), el('span', 'high')),
        el('span.small', el('span.legend-swatch', { style: { border: '2px solid var(--changed)' } }), 'changed vs base'),
        el('span.small', el('span.legend-swatch', { style: { border: '2px solid var(--bad)' } }), 'rejected by server'),
        el('span.grow'), this.selInfo),
      el('div.muted.small', { style: { marginTop: '4px' } },
        'Arrows/Tab/Enter/PgUp/PgDn move · type or F2 to edit · Shift+arrows or drag to select · Ctrl+V pastes a spreadsheet block · Ctrl+Z/Ctrl+Y'));
    this.historyTitle = el('h3', 'Value history');
    const side = this.sidePanel = el('section.panel', { 'aria-label': 'Plot' }, this.plotA, this.plotB, this.historyTitle, this.history);
    this.browser = this.buildBrowser();
    this.layout = el('div.editor-layout', el('div.param-browser', this.browser, this.list), center, side);
    root.append(this.layout);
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
      this.releaseBadge(),
      ...(this.draftState ? [el('span.muted.small', { 'data-testid': 'draft-state', title: 'your edits are kept in this browser until saved or discarded' },
        this.draftState === 'full' ? 'draft NOT kept: local storage full' : `draft kept ${fmtDate(this.draftState.toISOString())}`)] : []),
      el('span.spacer'),
      el('a.btn.small', { href: href('fuzzy', [this.name, this.baseVersion]) }, 'Fuzzy'),
      el('a.btn.small', { href: href('calibrations', [this.name]) }, 'History'),
      el('span.badge', { class: mods ? 'badge warn' : 'badge', 'data-testid': 'modified-count' }, `${mods} modified`),
      this.saveBtn);
    this.saveBtn.disabled = mods === 0;
  }

  releaseBadge() {
    const r = this.release;
    if (!r) return el('span.badge', { 'data-testid': 'release-state' }, 'release state unknown');
    if (r.released) {
      return el('span.badge.ok', { 'data-testid': 'release-state', 'data-released': '1',
        title: `released ${fmtDate(r.released_at)}${r.released_by ? ` by ${r.released_by}` : ''}` },
      `released ${fmtDate(r.released_at)}${r.released_by ? ` by ${r.released_by}` : ''}`);
    }
    return el('span.badge.warn', { 'data-testid': 'release-state', 'data-released': '0',
      title: r.reference_version ? `the reference (released) version is v${r.reference_version}` : 'no version is released yet' },
    `not released${r.reference_version ? ` · reference v${r.reference_version}` : ''}`);
  }

  buildBrowser() {
    const groups = [...new Set(Object.values(this.work).map((p) => p.group || 'other'))].sort();
    const search = el('input', { type: 'search', placeholder: 'Search name, description, unit…', 'data-testid': 'param-search',
      'aria-label': 'Search parameters', oninput: () => { this.filter.text = search.value; this.renderList(); } });
    const group = el('select', { 'data-testid': 'param-group', 'aria-label': 'Filter by group',
      onchange: () => { this.filter.group = group.value; this.renderList(); } },
    el('option', { value: '' }, 'all groups'), groups.map((g) => el('option', { value: g }, groupTitle(g))));
    const kind = el('select', { 'data-testid': 'param-kind', 'aria-label': 'Filter by kind',
      onchange: () => { this.filter.kind = kind.value; this.renderList(); } },
    [['', 'all kinds'], ['scalar', 'scalars'], ['curve', 'curves'], ['map', 'maps'], ['array', 'arrays']].map(([v, l]) => el('option', { value: v }, l)));
    const mod = el('input', { type: 'checkbox', id: 'param-modified', 'data-testid': 'param-modified',
      onchange: () => { this.filter.modified = mod.checked; this.renderList(); } });
    this.countLabel = el('span.muted.small', { 'data-testid': 'param-count' });
    return el('div.panel.param-filter', search, el('div.row', { style: { gap: '4px', marginTop: '4px' } }, group, kind),
      el('div.row', { style: { gap: '6px', marginTop: '4px', alignItems: 'center' } },
        el('label.check.small', { for: 'param-modified' }, mod, 'modified only'), el('span.grow'), this.countLabel));
  }

  visibleNames() {
    const f = this.filter;
    return Object.keys(this.work).filter((n) => {
      const p = this.work[n];
      if (f.group && (p.group || 'other') !== f.group) return false;
      if (f.kind && p.kind !== f.kind) return false;
      if (f.modified && !this.isModified(n)) return false;
      return matches(n, p, f.text);
    });
  }

  renderList() {
    clear(this.list);
    const visible = this.visibleNames();
    this.countLabel.textContent = `${visible.length} of ${Object.keys(this.work).length}`;
    if (hasSchedule(this.work) && !this.filter.kind && !this.filter.modified
      && (!this.filter.group || this.filter.group === 'ShiftSchedule') && (matches('shift schedule lines', {}, this.filter.text) || LINES.some((l) => visible.includes(l.name)))) {
      const schedMod = LINES.some((l) => this.isModified(l.name));
      this.list.append(el('a', { class: `pl special${this.current === SCHEDULE ? ' active' : ''}${schedMod ? ' modified' : ''}`,
        href: href('edit', [this.name, this.baseVersion], { param: SCHEDULE }), 'data-param': SCHEDULE,
        onclick: (e) => { e.preventDefault(); this.select(SCHEDULE); } },
      el('span.kind', 'all'), 'Shift schedule (4 lines)', el('span.flag')));
    }
    if (!visible.length) this.list.append(el('div.muted.small', { style: { padding: '8px 10px' } }, 'No parameter matches.'));
    const byGroup = new Map();
    for (const n of visible) {
      const p = this.work[n];
      const g = p.group || 'other';
      if (!byGroup.has(g)) byGroup.set(g, []);
      byGroup.get(g).push(n);
    }
    const probNames = new Set(this.problems.map((p) => p.parameter));
    for (const [g, names] of [...byGroup.entries()].sort()) {
      const scalars = names.filter((n) => this.work[n].kind === 'scalar');
      this.list.append(el('div.group', { 'data-group': g, title: `${names.length} parameter(s)` }, el('span.grow', groupTitle(g)),
        scalars.length > 1 ? el('a.scalars-link', { href: '#', 'data-testid': `scalars-${g}`, title: `all ${scalars.length} scalars of ${groupTitle(g)} as one editable list`,
          onclick: (e) => { e.preventDefault(); this.select(scalars.sort()[0]); } }, `${scalars.length} scalars`) : null));
      for (const n of names.sort()) {
        const p = this.work[n];
        const cls = ['pl'];
        if (n === this.current) cls.push('active');
        if (this.isModified(n)) cls.push('modified');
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
    noteHash();
    const mode = n === SCHEDULE ? 'schedule' : this.work[n].kind === 'scalar' ? 'scalars' : 'param';
    this.mode = mode;
    this.paramPane.style.display = mode === 'param' ? '' : 'none';
    this.schedulePane.style.display = mode === 'schedule' ? '' : 'none';
    this.scalarPane.style.display = mode === 'scalars' ? '' : 'none';
    // the schedule takes the plot column too: its graph and its table side by side
    this.layout.classList.toggle('wide', mode === 'schedule');
    this.sidePanel.style.display = mode === 'schedule' ? 'none' : '';
    if (mode === 'schedule') { this.showSchedule(); return; }
    if (this.schedule) { this.schedule.destroy(); this.schedule = null; clear(this.schedulePane); }
    if (mode === 'scalars') { this.showScalars(n); return; }
    const p = this.work[n];
    clear(this.meta);
    const lim = (v) => (v === null || v === undefined ? '–' : fmtNum(v, 6));
    this.meta.append(el('h2', { 'data-testid': 'param-name' }, el('span.mono', n), ' ', el('span.badge', p.kind),
      p.derived ? el('span.badge.warn', { style: { marginLeft: '4px' } }, 'derived · read-only') : null),
    el('dl.param-meta',
      el('dt', 'Description'), el('dd', p.description || '–'),
      el('dt', 'Unit'), el('dd', `${p.unit || '–'}${p.kind === 'curve' || p.kind === 'map' ? ` over ${p.x_label || 'x'} [${p.unit_x || ''}]` : ''}${p.kind === 'map' ? ` × ${p.y_label || 'y'} [${p.unit_y || ''}]` : ''}`),
      el('dt', 'Limits'), el('dd', `${lim(p.min)} … ${lim(p.max)}`),
      axisLinks(p, (ref) => { if (this.work[ref]) this.select(ref); })));
    if (p.derived) {
      this.meta.append(el('div.infobox.small', 'Computed by the server from the fuzzy sets and rules. ',
        el('a', { href: href('fuzzy', [this.name, this.baseVersion]) }, 'Edit the fuzzy system'), ' to change it.'));
    }
    const textKind = isTextKind(p); // text, enum, boolean: an input of their own, not the numeric grid
    this.toolbar.style.display = p.derived || textKind ? 'none' : '';
    this.gridHost.style.display = textKind ? 'none' : '';
    this.unitBox.style.display = !textKind && hasGrade(p) ? '' : 'none';
    clear(this.valueHost);
    if (textKind) this.valueHost.append(valueEditor(p, (v) => { p.values = v; this.onEdit(); }, { readonly: p.derived }));
    else {
      this.editor.conv = hasGrade(p) ? this.convFor(p) : null;
      this.editor.setParam(p, this.base[n], this.problemsFor(n));
    }
    this.renderList();
    this.renderProblems();
    this.updateButtons();
    // the grid first: the plot (a heat map of a large map costs a few hundred ms) follows after a paint
    cancelAnimationFrame(this.plotFrame);
    this.plotFrame = requestAnimationFrame(() => { if (this.current === n) this.plot(); });
    this.loadHistory(n);
  }

  convFor(p) {
    const c = gradeConversions(p, this.gradeUnit);
    return Object.keys(c).length ? c : null;
  }

  applyUnits() {
    const p = this.work[this.current];
    if (!p || this.mode !== 'param') return;
    this.editor.setDisplay(this.convFor(p));
  }

  /** Server problems of a parameter, and the schedule rules checked while editing (shown as local checks). */
  problemsFor(n) {
    const out = this.problems.filter((x) => x.parameter === n);
    return out;
  }

  scheduleProblems() {
    if (!hasSchedule(this.work)) return [];
    const mh = this.work[MIN_HYSTERESIS];
    return checkSchedule(this.work, mh ? mh.values : null);
  }

  showSchedule() {
    clear(this.schedulePane);
    clear(this.meta);
    this.schedulePane.append(el('h2', { 'data-testid': 'param-name' }, 'Shift schedule ', el('span.badge', '4 curves over pedal'),
      ' ', el('span.muted.small', LINES.map((l) => l.name).join(' · '))));
    if (this.schedule) this.schedule.destroy();
    this.schedule = new ScheduleEditor(this.schedulePane, { work: this.work, base: this.base, onChange: () => this.onEdit() });
    this.schedule.side.append(el('div.small', { style: { marginTop: '8px' } }, el('span.muted', 'Edit one line in the grid editor: '),
      LINES.map((l) => [el('a.btn.small', { href: href('edit', [this.name, this.baseVersion], { param: l.name }),
        onclick: (e) => { e.preventDefault(); this.select(l.name); } }, l.label), ' '])));
    this.renderList();
    this.renderProblems();
    purge(this.plotA);
  }

  showScalars(focus) {
    const g = this.work[focus].group || 'other';
    const names = Object.keys(this.work).filter((n) => this.work[n].kind === 'scalar' && (this.work[n].group || 'other') === g).sort();
    clear(this.scalarPane);
    clear(this.meta);
    this.scalarPane.append(el('h2', { 'data-testid': 'param-name' }, `${groupTitle(g)} — scalars `, el('span.badge', `${names.length}`)));
    const tbody = scalarList(this.scalarPane, {
      work: this.work, base: this.base, names, focus, baseVersion: this.baseVersion, problems: this.problems,
      onEdit: () => this.onEdit(),
      onFocus: (n) => {
        if (this.current === n) return;
        this.current = n;
        history.replaceState(null, '', href('edit', [this.name, this.baseVersion], { param: n }));
        noteHash();
        this.renderList();
        this.loadHistory(n);
      },
      onHistory: (n) => { this.current = n; this.renderList(); this.loadHistory(n); },
    });
    this.renderList();
    this.renderProblems();
    purge(this.plotA); clear(this.plotA);
    this.plotA.style.display = 'none';
    this.plotB.style.display = 'none';
    this.loadHistory(focus);
    const row = tbody.querySelector(`tr[data-param="${CSS.escape(focus)}"] input`);
    if (row) requestAnimationFrame(() => row.focus({ preventScroll: false }));
  }

  onEdit() {
    this.editSeq = (this.editSeq || 0) + 1;
    this.renderHeader();
    this.renderList();
    this.updateButtons();
    if (this.mode === 'param') {
      // the schedule rules are checked while editing a single line as well
      if (LINES.some((l) => l.name === this.current)) this.showLiveScheduleChecks();
      this.plot();
    }
    this.scheduleDraft();
  }

  showLiveScheduleChecks() {
    const mine = this.scheduleProblems().filter((x) => x.parameter === this.current);
    let box = this.problemBox.querySelector('[data-testid="live-checks"]');
    if (box) box.remove();
    if (!mine.length) return;
    box = el('div.warnbox.small', { 'data-testid': 'live-checks' }, el('strong', 'Shift-schedule rules (checked while you edit): '),
      el('ul.problems', mine.map((x) => el('li', `[${x.cell.join(', ')}] ${x.message}`))));
    this.problemBox.append(box);
  }

  updateButtons() {
    if (!this.editor.p) return;
    this.undoBtn.disabled = !this.editor.canUndo();
    this.redoBtn.disabled = !this.editor.canRedo();
    this.revertBtn.disabled = !this.work[this.current] || !this.isModified(this.current);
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
        el('a', { onclick: () => this.select(pr.parameter in this.work ? pr.parameter : this.current) }, el('span.mono', pr.parameter)),
        pr.cell ? ` [${pr.cell.join(', ')}]` : '', pr.axis ? ` (axis ${pr.axis})` : '', ': ', pr.message)))));
  }

  async plot() {
    const p = this.work[this.current];
    const b = this.base[this.current];
    if (!p) return;
    this.plotA.style.display = '';
    const ax = axisStyle();
    const conv = hasGrade(p) ? this.convFor(p) : null;
    const cv = (part, arr) => (conv && conv[part] ? arr.map((row) => (Array.isArray(row) ? row.map(conv[part].to) : conv[part].to(row))) : arr);
    const unitOf = (part, u) => (conv && conv[part] ? conv[part].label : u);
    try {
      if (p.kind === 'curve' || p.kind === 'array') {
        const x = p.kind === 'curve' ? p.x : p.values.map((_, i) => i);
        const data = [];
        // the other curves of the same group (e.g. the whole shift schedule), faint
        // the other curves of the same group (e.g. the whole shift schedule), each in its own colour
        let k = 1;
        for (const [n, q] of Object.entries(this.work)) {
          if (n === this.current || q.kind !== 'curve' || q.group !== p.group || q.x_label !== p.x_label) continue;
          data.push({ x: cv('x', q.x), y: cv('v', q.values), name: n, mode: 'lines', line: { width: 1.2, color: COLORS[k % COLORS.length], dash: /_Dn/.test(n) ? 'dash' : 'solid' }, opacity: 0.75, hoverinfo: 'name+y' });
          k += 1;
        }
        if (b && !same(b.values, p.values)) {
          data.push({ x: cv('x', b.kind === 'curve' ? b.x : x), y: cv('v', b.values), name: `v${this.baseVersion}`, mode: 'lines', line: { dash: 'dot', color: '#8b96a3' } });
        }
        data.push({ x: p.kind === 'curve' ? cv('x', x) : x, y: cv('v', p.values), name: this.current, mode: 'lines+markers', line: { color: COLORS[0], width: 2.5 }, marker: { size: 6 } });
        await react(this.plotA, data, baseLayout({
          margin: { l: 50, r: 10, t: 50, b: 40 },
          xaxis: { ...ax, title: { text: `${p.x_label || 'index'} ${p.unit_x ? `[${unitOf('x', p.unit_x)}]` : ''}` } },
          yaxis: { ...ax, title: { text: unitOf('v', p.unit) || '' } },
          legend: { orientation: 'h', y: 1.02, yanchor: 'bottom', x: 0, font: { size: 10 } },
        }));
        this.plotB.style.display = 'none';
      } else if (p.kind === 'map') {
        const titleX = `${p.x_label || 'x'} [${unitOf('x', p.unit_x) || ''}]`;
        const titleY = `${p.y_label || 'y'} [${unitOf('y', p.unit_y) || ''}]`;
        // the 3-D view first: it needs no plotly (Canvas 2D), the heat map may still be loading it
        this.plotB.style.display = '';
        this.scheduleSurface(p, { x: cv('x', p.x), y: cv('y', p.y), values: cv('v', p.values),
          unit_x: unitOf('x', p.unit_x), unit_y: unitOf('y', p.unit_y), unit: unitOf('v', p.unit) });
        await react(this.plotA, [{ type: 'heatmap', x: cv('x', p.x), y: cv('y', p.y), z: cv('v', p.values), colorscale: HEAT_SCALE, zsmooth: false,
          colorbar: { thickness: 10, title: { text: unitOf('v', p.unit) || '', side: 'right' } }, hovertemplate: 'x %{x}<br>y %{y}<br>%{z}<extra></extra>' }],
        baseLayout({ title: { text: `${this.current} — heat map`, font: { size: 12 } }, margin: { l: 55, r: 10, t: 28, b: 44 },
          xaxis: { ...ax, title: { text: titleX } }, yaxis: { ...ax, title: { text: titleY } } }));
      } else {
        purge(this.plotA);
        clear(this.plotA);
        this.plotA.append(el('div.muted', { style: { padding: '20px' } }, 'Scalar parameter: no plot.'));
        this.plotB.style.display = 'none';
      }
    } catch (e) {
      console.warn('plot failed', e);
    }
  }

  /**
   * The 3-D surface (Canvas 2D, components/surface3d.js: milliseconds for a 64 × 64 mesh, no WebGL), drawn
   * before the heat map (which may wait for plotly), at once for a new parameter, at most every 120 ms while
   * editing; `shown` carries the axes, values and units as displayed (gradient in %, ° or sin α).
   */
  scheduleSurface(p, shown) {
    clearTimeout(this.surfaceTimer);
    const draw = () => {
      if (this.work[this.current] !== p || p.kind !== 'map') return;
      if (!this.surface) this.surface = new SurfaceView(this.plotB);
      this.surfaceFor = this.current;
      const t0 = performance.now();
      this.surface.setMap({ ...p, ...shown, name: this.current });
      window.__shiftcal.surface = { ms: performance.now() - t0, mesh: this.plotB.dataset.mesh, source: this.plotB.dataset.source };
    };
    if (!this.surface || this.surfaceFor !== this.current) draw();
    else this.surfaceTimer = setTimeout(draw, 120);
  }

  /** Value history of `n`: the value in every version that changed it, released versions marked. */
  async loadHistory(n, force = false) {
    clear(this.history);
    clear(this.historyTitle);
    this.historyTitle.append('Value history ', el('span.mono.plain', n));
    this.history.append(spinner('Loading history…'));
    try {
      const h = await api.parameterValues(this.name, n);
      if (n !== this.current && !force) return;
      clear(this.history);
      this.history.append(valueHistory(h, { name: this.name, param: n, current: this.work[n], baseVersion: this.baseVersion,
        onUse: (value) => { this.work[n].values = value; this.editSeq = (this.editSeq || 0) + 1; this.select(n); this.onEdit(); } }));
    } catch (e) {
      clear(this.history);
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
      this.saved = true;
      dropDraft(this.name);
      setLeaveGuard(null);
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
        (ch.cell_count ?? (ch.cells || []).length) > 8 ? el('div.muted', `… ${(ch.cell_count ?? (ch.cells || []).length) - 8} more`) : null));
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
      this.discarded = true;
      dropDraft(this.name);
      setLeaveGuard(null);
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
    this.editSeq = (this.editSeq || 0) + 1;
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
