// INCA/CAGE-style table editor for calibration parameters (scalar, array, curve, map): a virtualised grid.
//
// Only the cells in view are in the DOM (plus the frozen axis row and column), so a 256 × 256 map opens and
// moves its cursor as fast as a 10-point curve. The grid model (geometry, edits, checks, range operations)
// is the pure module grid-model.js; this file draws it, handles the keyboard/mouse/clipboard and keeps
// the undo stacks.

import { el, clear, deepCopy, fmtNum, toast } from '../util.js';
import {
  HEAT_CSS, heatColor, parseNumber, parseTSV, gridShape, frozen, cellInfo, getCell, setCell, isEditable, cellKey,
  keyToRC, problemKeys, changedKeys, valueRange, localProblems, roundSig, normSel, selectedCells, selectionSummary,
  applyOp, pasteMatrix, copyBlock, moveCursor, windowRange, scrollToShow, cellLabel, convOf, linkedAxis,
} from './grid-model.js';

export { HEAT_CSS, heatColor, parseNumber, parseTSV, gridShape, cellInfo, getCell, setCell, isEditable, cellKey, problemKeys, changedKeys, roundSig, linkedAxis };

const ROW_PX = 24;
// 256 precomputed heat colours: a window of a large map paints without building colour strings per cell
const HEAT_LUT = Array.from({ length: 256 }, (_, i) => heatColor(i / 255));
const heat = (t) => (Number.isFinite(t) ? HEAT_LUT[Math.max(0, Math.min(255, Math.round(t * 255)))] : heatColor(t));

/** Column widths (px) of a parameter's grid: first (axis/label) column and the body columns. */
function columnWidths(p, notes) {
  // sample the formatted values for the widest one (no full pass over a large map)
  let chars = 4;
  const probe = (v) => { const n = fmtNum(v, 5).length; if (n > chars) chars = n; };
  if (p.kind === 'map') {
    const step = Math.max(1, Math.floor(p.values.length / 24));
    for (let i = 0; i < p.values.length; i += step) p.values[i].forEach(probe);
    p.x.forEach(probe);
  } else if (Array.isArray(p.values)) { p.values.forEach(probe); (p.x || []).forEach(probe); } else probe(p.values);
  let body = Math.max(58, Math.ceil(chars * 7.4) + 14);
  if (notes && notes.size) body = body * 2 + 18;
  let first = 96;
  if (p.kind === 'map') {
    let yc = 4;
    for (const v of p.y) yc = Math.max(yc, fmtNum(v, 5).length);
    first = Math.max(96, Math.ceil(yc * 7.4) + 16);
  } else if (p.kind === 'scalar') first = Math.min(260, Math.max(120, p.name.length * 7.6 + 40));
  else first = 120;
  // axis notes: a CellNotes (diff view) lists them apart, a plain Map is small
  if (notes && [...(notes.axisKeys ? notes.axisKeys() : notes.keys())].some((k) => k.startsWith('y:'))) first = first * 2 + 18;
  return { first, body };
}

/**
 * The editor. `opts`: {readonly, onChange(param), onSelection(sel), label, notes}.
 * `notes` (Map key → {old, new}) turns it into the read-only diff grid ("old → new" in the changed cells).
 * Use setParam(param, base, problems) to show a parameter; getParam() returns the working copy.
 */
export class TableEditor {
  constructor(host, opts = {}) {
    this.host = host;
    this.opts = opts;
    this.p = null;
    this.base = null;
    this.problems = [];
    this.stacks = new Map();
    this.sel = { r0: 1, c0: 1, r1: 1, c1: 1 };
    this.cursor = { r: 1, c: 1 };
    this.editing = null;
    this.win = null;
    this.tdAt = new Map();
    this.trAt = new Map();
    this.tbody = null;
    this.wrap = el('div.grid-wrap.vgrid', { tabindex: '0', role: 'grid', 'aria-label': opts.label || 'calibration table',
      'data-testid': opts.testid || 'table-grid' });
    this.sizer = el('div.vgrid-sizer');
    this.table = el('table.calgrid');
    this.sizer.append(this.table);
    this.wrap.append(this.sizer);
    host.append(this.wrap);
    this.wrap.addEventListener('scroll', () => this.renderWindow());
    this.wrap.addEventListener('keydown', (e) => this.onKey(e));
    this.wrap.addEventListener('paste', (e) => this.onPaste(e));
    this.wrap.addEventListener('copy', (e) => this.onCopy(e));
    this.wrap.addEventListener('mousedown', (e) => this.onMouseDown(e));
    this.wrap.addEventListener('mouseover', (e) => this.onMouseOver(e));
    this.wrap.addEventListener('dblclick', (e) => {
      const td = e.target.closest('td');
      if (td && td.dataset.r !== undefined) this.startEdit(null);
    });
    this.onMouseUp = () => { this.dragging = false; };
    window.addEventListener('mouseup', this.onMouseUp);
    this.onResize = () => { if (this.p) { this.fit(); } };
    window.addEventListener('resize', this.onResize);
  }

  destroy() {
    window.removeEventListener('mouseup', this.onMouseUp);
    window.removeEventListener('resize', this.onResize);
  }

  get readonly() { return !!(this.opts.readonly || this.opts.notes || (this.p && this.p.derived)); }

  stack() {
    if (!this.stacks.has(this.p.name)) this.stacks.set(this.p.name, { undo: [], redo: [] });
    return this.stacks.get(this.p.name);
  }

  setParam(p, base, problems = []) {
    const same = this.p && this.p.name === p.name;
    this.p = p;
    this.base = base;
    this.problems = problems;
    if (!same) {
      const { rows, cols } = gridShape(p);
      const r = p.kind === 'scalar' ? 0 : Math.min(1, rows - 1);
      const c = Math.min(1, cols - 1);
      this.cursor = { r, c };
      this.sel = { r0: r, c0: c, r1: r, c1: c };
      this.wrap.scrollTop = 0;
      this.wrap.scrollLeft = 0;
    }
    this.build();
  }

  /** Display conversions {v?, x?, y?} of {to, from, label} (e.g. a gradient in % instead of sin α). */
  setDisplay(conv) {
    this.conv = conv && Object.keys(conv).length ? conv : null;
    if (this.p) this.build();
  }

  shown(info, v) {
    const cv = convOf(this.conv, info);
    return cv ? cv.to(v) : v;
  }

  setProblems(problems) {
    this.problems = problems || [];
    this.refresh();
  }

  getParam() { return this.p; }

  // ---- geometry ----
  build() {
    const p = this.p;
    this.widths = columnWidths(p, this.opts.notes);
    this.frozen = frozen(p);
    const { rows, cols } = gridShape(p);
    this.nBodyRows = rows - this.frozen.rows;
    this.nBodyCols = cols - this.frozen.cols;
    this.headPx = this.frozen.rows ? (p.kind === 'map' ? 34 : ROW_PX) : 0;
    this.sizeSizer();
    this.wrap.classList.toggle('big', rows * cols > 400);
    this.wrap.dataset.rows = String(rows);
    this.wrap.dataset.cols = String(cols);
    this.win = null;
    this.computeState();
    this.renderWindow(true);
    this.fit();
  }

  /** Fits the grid into the space left in the window (leaving `reserve` px below it). */
  fit(reserve = 78) {
    if (this.opts.height) {
      this.wrap.style.height = `${Math.min(this.opts.height, this.headPx + this.nBodyRows * ROW_PX + 18)}px`;
      this.renderWindow(true);
      return;
    }
    requestAnimationFrame(() => {
      if (!this.wrap.isConnected) return;
      const top = this.wrap.getBoundingClientRect().top + window.scrollY;
      const h = Math.max(200, window.innerHeight - top - reserve);
      this.wrap.style.maxHeight = `${h}px`;
      if (this.wrap.classList.contains('big')) this.wrap.style.height = `${h}px`;
      else this.wrap.style.height = '';
      this.renderWindow(true);
    });
  }

  /** Scrolled extent: the body, plus one spare cell where it does not fit (the window starts on a whole cell). */
  sizeSizer() {
    const w = this.wrap;
    const vh = (w.clientHeight || 600) - this.headPx;
    const vw = (w.clientWidth || 900) - this.widths.first;
    const spareR = this.nBodyRows * ROW_PX > vh ? 1 : 0;
    const spareC = this.nBodyCols * this.widths.body > vw ? 1 : 0;
    const width = `${this.widths.first + (this.nBodyCols + spareC) * this.widths.body}px`;
    const height = `${this.headPx + (this.nBodyRows + spareR) * ROW_PX}px`;
    if (this.sizer.style.width !== width) this.sizer.style.width = width;
    if (this.sizer.style.height !== height) this.sizer.style.height = height;
  }

  /** The body rows/columns in view (indices into the body, i.e. without the frozen row/column). */
  currentWindow() {
    const w = this.wrap;
    const vh = Math.max(ROW_PX, (w.clientHeight || 600) - this.headPx);
    const vw = Math.max(this.widths.body, (w.clientWidth || 900) - this.widths.first);
    const rr = windowRange(w.scrollTop, vh, ROW_PX, this.nBodyRows);
    const cc = windowRange(w.scrollLeft, vw, this.widths.body, this.nBodyCols);
    return { r0: rr.first, nr: rr.count, c0: cc.first, nc: cc.count, vh, vw };
  }

  // ---- state derived from the parameter (once per change, not per cell paint) ----
  computeState() {
    const p = this.p;
    [this.lo, this.hi] = valueRange(p);
    // the notes answer has() themselves: a diff of a large map does not copy tens of thousands of keys
    this.changed = this.opts.notes ? this.opts.notes : changedKeys(p, this.base);
    this.local = this.opts.notes ? new Map() : localProblems(p);
    this.server = new Map();
    for (const prob of this.problems) {
      for (const k of problemKeys(p, prob)) this.server.set(k, prob.message);
    }
  }

  /** (Re)creates the cells of the window in view; a no-op when the window did not move (unless forced). */
  renderWindow(force = false) {
    if (!this.p) return;
    if (force) this.sizeSizer();
    const w = this.currentWindow();
    const old = this.win;
    if (!force && old && old.r0 === w.r0 && old.nr === w.nr && old.c0 === w.c0 && old.nc === w.nc) return;
    this.win = w;
    // a small move (arrow key, wheel) keeps the cells still in view and adds only the new rows/columns
    const small = !force && old && this.tbody && Math.abs(w.r0 - old.r0) < w.nr / 2 && Math.abs(w.c0 - old.c0) < w.nc / 2
      && w.nr === old.nr && w.nc === old.nc;
    if (small) this.shiftWindow(old, w); else this.buildWindow(w);
    if (this.editing) {
      const td = this.tdAt.get(this.editing.r * 1e6 + this.editing.c);
      if (td && this.editing.input.parentNode !== td) { td.textContent = ''; td.append(this.editing.input); this.editing.input.focus(); }
    }
    this.paintSelection();
  }

  bodyRows(w) {
    const out = [];
    for (let i = 0; i < w.nr; i += 1) out.push(this.frozen.rows + w.r0 + i);
    return out;
  }

  bodyCols(w) {
    const out = [];
    for (let j = 0; j < w.nc; j += 1) out.push(1 + w.c0 + j);
    return out;
  }

  makeTd(r, c) {
    const td = document.createElement('td');
    td.dataset.r = r; td.dataset.c = c;
    td.setAttribute('role', 'gridcell');
    td.setAttribute('aria-colindex', String(c + 1));
    this.decorate(td, r, c);
    this.tdAt.set(r * 1e6 + c, td);
    return td;
  }

  makeTr(r, cols) {
    const tr = document.createElement('tr');
    tr.setAttribute('role', 'row');
    tr.setAttribute('aria-rowindex', String(r + 1));
    if (r === 0 && this.frozen.rows) { tr.className = 'headrow'; tr.style.height = `${this.headPx}px`; }
    tr.append(this.makeTd(r, 0));
    for (const c of cols) tr.append(this.makeTd(r, c));
    this.trAt.set(r, tr);
    return tr;
  }

  /** The whole window anew. */
  buildWindow(w) {
    const cols = this.bodyCols(w);
    this.tdAt = new Map();
    this.trAt = new Map();
    const tbody = el('tbody');
    for (let r = 0; r < this.frozen.rows; r += 1) tbody.append(this.makeTr(r, cols));
    for (const r of this.bodyRows(w)) tbody.append(this.makeTr(r, cols));
    this.tbody = tbody;
    clear(this.table);
    this.table.style.width = `${this.widths.first + w.nc * this.widths.body}px`;
    this.table.append(this.colgroup(cols), tbody);
  }

  colgroup(cols) {
    return el('colgroup', el('col', { style: { width: `${this.widths.first}px` } }),
      cols.map(() => el('col', { style: { width: `${this.widths.body}px` } })));
  }

  /** Moves the window by a few rows/columns: drops the cells that left the view, creates the new ones. */
  shiftWindow(old, w) {
    const oldCols = this.bodyCols(old); const newCols = this.bodyCols(w);
    const oldRows = this.bodyRows(old); const newRows = this.bodyRows(w);
    const keepRows = new Set(newRows);
    for (const r of oldRows) {
      if (keepRows.has(r)) continue;
      const tr = this.trAt.get(r);
      if (tr) { for (const td of tr.children) this.tdAt.delete(r * 1e6 + Number(td.dataset.c)); tr.remove(); }
      this.trAt.delete(r);
    }
    if (w.c0 !== old.c0) {
      const gone = oldCols.filter((c) => c < newCols[0] || c > newCols[newCols.length - 1]);
      const added = newCols.filter((c) => c < oldCols[0] || c > oldCols[oldCols.length - 1]);
      const rows = [...Array(this.frozen.rows).keys(), ...oldRows.filter((r) => keepRows.has(r))];
      for (const r of rows) {
        const tr = this.trAt.get(r);
        for (const c of gone) { const td = this.tdAt.get(r * 1e6 + c); if (td) { td.remove(); this.tdAt.delete(r * 1e6 + c); } }
        const left = added.filter((c) => c < oldCols[0]);
        const right = added.filter((c) => c > oldCols[oldCols.length - 1]);
        const anchor = tr.children[1] || null;
        for (const c of left) tr.insertBefore(this.makeTd(r, c), anchor);
        for (const c of right) tr.append(this.makeTd(r, c));
      }
    }
    const have = new Set(oldRows.filter((r) => keepRows.has(r)));
    const firstKept = this.trAt.get(newRows.find((r) => have.has(r)));
    for (const r of newRows) {
      if (have.has(r)) continue;
      const tr = this.makeTr(r, newCols);
      if (firstKept && r < Number(firstKept.getAttribute('aria-rowindex')) - 1) this.tbody.insertBefore(tr, firstKept);
      else this.tbody.append(tr);
    }
  }

  td(r, c) { return this.tdAt.get(r * 1e6 + c); }

  /** Content, classes and tooltip of one cell. */
  decorate(td, r, c) {
    const p = this.p;
    const info = cellInfo(p, r, c);
    if (info.type === 'corner') {
      td.className = 'corner';
      if (p.kind === 'array' || p.kind === 'axis') { td.textContent = 'index →'; return; }
      if (p.x_ref || p.y_ref) td.title = `shared axes: ${[p.x_ref && `x = ${p.x_ref}`, p.y_ref && `y = ${p.y_ref}`].filter(Boolean).join(', ')}`;
      const ux = this.conv && this.conv.x ? this.conv.x.label : p.unit_x;
      const uy = this.conv && this.conv.y ? this.conv.y.label : p.unit_y;
      td.append(el('div', `${p.x_label || 'x'}${ux ? ` [${ux}]` : ''} →`));
      if (p.kind === 'map') td.append(el('div', `${p.y_label || 'y'}${uy ? ` [${uy}]` : ''} ↓`));
      return;
    }
    if (info.type === 'label') {
      td.className = 'rowlabel';
      const u = this.conv && this.conv.v ? this.conv.v.label : p.unit;
      td.textContent = `${p.kind === 'scalar' ? p.name : 'value'}${u ? ` [${u}]` : ''}`;
      return;
    }
    if (info.type === 'idx') { td.className = 'axis readonly'; td.textContent = String(info.ix); return; }
    const v = getCell(p, info);
    const key = cellKey(info);
    const cls = [info.type === 'v' ? 'val' : 'axis'];
    if (info.type === 'y') cls.push('yaxis');
    if (this.readonly || linkedAxis(p, info)) cls.push('readonly');
    const changed = this.changed.has(key);
    if (changed) cls.push('changed');
    if (this.server.has(key)) cls.push('invalid');
    if (this.local.has(key)) cls.push('outoflimits');
    const note = this.opts.notes ? this.opts.notes.get(key) : null;
    if (note) cls.push('diffcell');
    td._cls = cls.join(' ');
    td.className = td._cls;
    td.dataset.cell = key;
    if (info.type === 'v') td.style.background = heat(this.hi > this.lo ? (v - this.lo) / (this.hi - this.lo) : 0.5);
    if (note) {
      td.append(el('span.old', fmtNum(note.old, 5)), ' → ', el('span.new', fmtNum(note.new, 5)));
    } else {
      td.textContent = fmtNum(this.shown(info, v), 5);
    }
    const cv = convOf(this.conv, info);
    if (!cv && !note && !changed && !this.server.has(key) && !this.local.has(key)) {
      // a plain cell: its name in axis values is set when the mouse comes (see onMouseOver), which
      // keeps a window of a large map cheap to draw
      return;
    }
    const tips = [cellLabel(p, info)];
    if (cv) tips.push(`stored ${fmtNum(v, 8)}`);
    if (this.server.has(key)) tips.push(`Server: ${this.server.get(key)}`);
    if (this.local.has(key)) tips.push(`Check: ${this.local.get(key)}`);
    if (note) tips.push(`${fmtNum(note.old, 8)} → ${fmtNum(note.new, 8)}`);
    else if (changed) {
      let b;
      try { b = getCell(this.base, info); } catch { b = undefined; }
      tips.push(`changed: ${fmtNum(b, 6)} → ${fmtNum(v, 6)}`);
    }
    td.title = tips.join('\n');
    td.setAttribute('aria-label', `${tips[0]} = ${v}${tips.length > 1 ? `; ${tips.slice(1).join('; ')}` : ''}`);
  }

  /** Recomputes the checks and repaints the cells in view (after an edit or new problems). */
  refresh() {
    if (!this.p) return;
    this.computeState();
    this.renderWindow(true);
  }

  selFlags(r, c, s) {
    let f = '';
    if (r >= s.r0 && r <= s.r1 && c >= s.c0 && c <= s.c1) f += ' sel';
    if (r === this.cursor.r && c === this.cursor.c) f += ' cursor';
    return f;
  }

  /** Repaints the selection and cursor flags of the cells in view (a few hundred at most). */
  paintSelection() {
    const s = normSel(this.sel);
    for (const td of this.tdAt.values()) {
      if (td._cls === undefined) continue;
      const want = td._cls + this.selFlags(Number(td.dataset.r), Number(td.dataset.c), s);
      if (td.className !== want) {
        td.className = want;
        td.setAttribute('aria-selected', want.includes(' sel') ? 'true' : 'false');
      }
    }
    if (this.opts.onSelection) this.opts.onSelection(this.selectionSummary());
  }

  refreshSelection() { this.paintSelection(); }

  describe(info) { return cellLabel(this.p, info); }

  normSel() { return normSel(this.sel); }

  selectedCells() { return selectedCells(this.p, this.sel); }

  selectionSummary() { return selectionSummary(this.p, this.sel, this.conv); }

  /** Scrolls to the cell with `key` (e.g. the first change of a diff) and puts the cursor there. */
  jumpTo(key) {
    const rc = keyToRC(this.p, key);
    if (!rc) return false;
    this.cursor = rc;
    this.sel = { r0: rc.r, c0: rc.c, r1: rc.r, c1: rc.c };
    this.ensureVisible(rc.r, rc.c);
    this.paintSelection();
    return true;
  }

  // ---- mutation with undo ----
  snapshot() { return deepCopy({ x: this.p.x, y: this.p.y, values: this.p.values }); }

  restore(s) { this.p.x = s.x; this.p.y = s.y; this.p.values = s.values; }

  mutate(fn) {
    if (this.readonly) { toast(`${this.p.name} is ${this.opts.notes ? 'a diff' : 'derived'} (read-only)`, 'warn'); return false; }
    const before = this.snapshot();
    try { fn(); } catch (e) { this.restore(before); toast(e.message, 'error'); this.refresh(); return false; }
    const after = this.snapshot();
    if (JSON.stringify(before) === JSON.stringify(after)) return false;
    const st = this.stack();
    st.undo.push(before);
    if (st.undo.length > 200) st.undo.shift();
    st.redo = [];
    this.changed_();
    return true;
  }

  changed_() {
    this.refresh();
    if (this.opts.onChange) this.opts.onChange(this.p);
  }

  undo() {
    const st = this.stack();
    if (!st.undo.length) return false;
    st.redo.push(this.snapshot());
    this.restore(st.undo.pop());
    this.changed_();
    return true;
  }

  redo() {
    const st = this.stack();
    if (!st.redo.length) return false;
    st.undo.push(this.snapshot());
    this.restore(st.redo.pop());
    this.changed_();
    return true;
  }

  canUndo() { return this.p ? this.stack().undo.length > 0 : false; }

  canRedo() { return this.p ? this.stack().redo.length > 0 : false; }

  /** Range operations on the selection: op = 'set' | 'add' | 'mul' | 'interp'. */
  applyOp(op, operand) {
    if (!this.selectedCells().length) return false;
    if (op !== 'interp' && !Number.isFinite(operand)) { toast('enter a number for the operation', 'warn'); return false; }
    return this.mutate(() => applyOp(this.p, this.sel, op, operand, this.conv));
  }

  /** Writes a matrix at the cursor (or fills the whole selection with a single value). */
  pasteMatrix(m) {
    if (!m.length) return false;
    let clipped = false;
    const ok = this.mutate(() => {
      const res = pasteMatrix(this.p, this.sel, m);
      this.sel = res.sel;
      clipped = res.clipped;
    });
    if (clipped) toast('pasted block was larger than the table: the overflow was ignored', 'warn');
    return ok;
  }

  // ---- editing ----
  startEdit(initial) {
    if (this.readonly) { toast(`${this.p.name} is ${this.opts.notes ? 'a diff' : 'derived from the fuzzy system'} (read-only)`, 'warn'); return; }
    const { r, c } = this.cursor;
    const info = cellInfo(this.p, r, c);
    if (!isEditable(info)) return;
    const shared = linkedAxis(this.p, info);
    if (shared) { toast(`axis ${info.type} of ${this.p.name} is the shared axis ${shared}: edit ${shared}`, 'warn'); return; }
    this.ensureVisible(r, c);
    const td = this.td(r, c);
    if (!td) return;
    const input = el('input.cell-input', { type: 'text', 'aria-label': `edit ${this.describe(info)}`, 'data-testid': 'cell-input' });
    input.value = initial !== null && initial !== undefined ? initial : String(Number(this.shown(info, getCell(this.p, info)).toPrecision(10)));
    this.editing = { r, c, input };
    td.textContent = '';
    td.append(input);
    input.focus();
    if (initial === null || initial === undefined) input.select();
    input.addEventListener('keydown', (e) => {
      e.stopPropagation();
      if (e.key === 'Enter') { e.preventDefault(); if (this.commitEdit()) this.move(e.shiftKey ? -1 : 1, 0); }
      else if (e.key === 'Tab') { e.preventDefault(); if (this.commitEdit()) this.move(0, e.shiftKey ? -1 : 1); }
      else if (e.key === 'Escape') { e.preventDefault(); this.cancelEdit(); }
      else if (e.key === 'ArrowUp' || e.key === 'ArrowDown') {
        e.preventDefault();
        if (this.commitEdit()) this.move(e.key === 'ArrowUp' ? -1 : 1, 0);
      }
    });
    input.addEventListener('blur', () => {
      // a re-render of the window moves the input (and blurs it): only a real blur commits
      setTimeout(() => { if (this.editing && this.editing.input === input && document.activeElement !== input) this.commitEdit(false); }, 0);
    });
  }

  commitEdit(refocus = true) {
    if (!this.editing) return true;
    const { r, c, input } = this.editing;
    const v = parseNumber(input.value);
    if (!Number.isFinite(v)) {
      toast(`"${input.value}" is not a number`, 'error');
      if (refocus) { input.focus(); input.select(); return false; }
      this.editing = null;
      this.refresh();
      return false;
    }
    this.editing = null;
    const info = cellInfo(this.p, r, c);
    const cv = convOf(this.conv, info);
    const stored = cv ? roundSig(cv.from(v)) : v;
    if (!this.mutate(() => setCell(this.p, info, stored))) this.refresh();
    if (refocus) this.wrap.focus();
    return true;
  }

  cancelEdit() {
    this.editing = null;
    this.refresh();
    this.wrap.focus();
  }

  // ---- navigation ----
  move(dr, dc, extend = false) {
    const next = moveCursor(this.p, this.cursor, dr, dc);
    if (!isEditable(cellInfo(this.p, next.r, next.c))) return;
    this.cursor = next;
    if (extend) { this.sel.r1 = next.r; this.sel.c1 = next.c; } else this.sel = { r0: next.r, c0: next.c, r1: next.r, c1: next.c };
    this.ensureVisible(next.r, next.c);
    this.paintSelection();
  }

  /** Scrolls the grid (not the page) so that cell (r, c) is in view beside the frozen axis row and column. */
  ensureVisible(r, c) {
    const w = this.wrap;
    const win = this.win || this.currentWindow();
    if (r >= this.frozen.rows) w.scrollTop = scrollToShow(w.scrollTop, win.vh, ROW_PX, r - this.frozen.rows);
    if (c >= this.frozen.cols) w.scrollLeft = scrollToShow(w.scrollLeft, win.vw, this.widths.body, c - this.frozen.cols);
    this.renderWindow();
  }

  selectAllValues() {
    const { rows, cols } = gridShape(this.p);
    const r0 = this.p.kind === 'scalar' ? 0 : 1;
    this.sel = { r0, c0: 1, r1: rows - 1, c1: cols - 1 };
    this.paintSelection();
  }

  onKey(e) {
    if (!this.p || this.editing) return;
    const ctrl = e.ctrlKey || e.metaKey;
    const k = e.key;
    const arrows = { ArrowUp: [-1, 0], ArrowDown: [1, 0], ArrowLeft: [0, -1], ArrowRight: [0, 1] };
    if (arrows[k]) { e.preventDefault(); this.move(...arrows[k], e.shiftKey); return; }
    if (k === 'PageDown' || k === 'PageUp') {
      e.preventDefault();
      const n = Math.max(1, Math.floor((this.win ? this.win.vh : 400) / ROW_PX) - 1);
      for (let i = 0; i < n; i += 1) this.cursor = moveCursor(this.p, this.cursor, k === 'PageDown' ? 1 : -1, 0);
      this.move(0, 0, e.shiftKey);
      return;
    }
    if (k === 'Tab') { e.preventDefault(); this.move(0, e.shiftKey ? -1 : 1); return; }
    if (k === 'Enter') { e.preventDefault(); this.move(e.shiftKey ? -1 : 1, 0); return; }
    if (k === 'F2') { e.preventDefault(); this.startEdit(null); return; }
    if (ctrl && (k === 'z' || k === 'Z')) { e.preventDefault(); if (e.shiftKey) this.redo(); else this.undo(); return; }
    if (ctrl && (k === 'y' || k === 'Y')) { e.preventDefault(); this.redo(); return; }
    if (ctrl && (k === 'a' || k === 'A')) { e.preventDefault(); this.selectAllValues(); return; }
    if (ctrl) return; // let copy/paste events fire
    if (k.length === 1 && /[0-9.,+\-eE]/.test(k)) { e.preventDefault(); this.startEdit(k); }
  }

  onMouseDown(e) {
    const td = e.target.closest('td');
    if (!td || td.dataset.r === undefined || e.target.tagName === 'INPUT') return;
    const r = Number(td.dataset.r); const c = Number(td.dataset.c);
    if (!isEditable(cellInfo(this.p, r, c))) return;
    e.preventDefault();
    if (this.editing) this.commitEdit(false);
    this.wrap.focus({ preventScroll: true });
    this.cursor = { r, c };
    if (e.shiftKey) { this.sel.r1 = r; this.sel.c1 = c; } else this.sel = { r0: r, c0: c, r1: r, c1: c };
    this.dragging = true;
    this.paintSelection();
  }

  onMouseOver(e) {
    const td = e.target.closest('td');
    if (td && td.dataset.cell && !td.title) {
      const info = cellInfo(this.p, Number(td.dataset.r), Number(td.dataset.c));
      td.title = cellLabel(this.p, info);
    }
    if (!this.dragging) return;
    const t = td;
    if (!t || t.dataset.r === undefined) return;
    const rr = Number(t.dataset.r); const cc = Number(t.dataset.c);
    if (rr === this.sel.r1 && cc === this.sel.c1) return;
    this.sel.r1 = rr; this.sel.c1 = cc;
    this.paintSelection();
  }

  onPaste(e) {
    if (this.editing) return;
    const text = e.clipboardData ? e.clipboardData.getData('text/plain') : '';
    if (!text) return;
    e.preventDefault();
    this.pasteMatrix(parseTSV(text));
  }

  onCopy(e) {
    if (this.editing) return;
    const { r0, r1, c0, c1 } = this.normSel();
    e.clipboardData.setData('text/plain', copyBlock(this.p, this.sel));
    e.preventDefault();
    toast(`copied ${(r1 - r0 + 1) * (c1 - c0 + 1)} cells`, 'info', 1500);
  }
}

/**
 * A read-only, virtualised grid of `p` where the cells named in `notes` (key → {old, new}: a Map, or a
 * CellNotes of components/diff-view.js) show "old → new", scrolled to the first change. Used by the diff view.
 */
export function diffGrid(p, notes, { height = 340 } = {}) {
  const host = el('div.diffgrid-host');
  const ed = new TableEditor(host, { notes, height, label: `diff of ${p.name}`, testid: 'diff-grid' });
  ed.setParam(p, null, []);
  // the first change in reading order (a CellNotes names its candidates: the axis notes and its first cell)
  let first = null; let best = null;
  for (const k of notes.candidates ? notes.candidates() : notes.keys()) {
    const rc = keyToRC(p, k);
    if (rc && (!best || rc.r < best.r || (rc.r === best.r && rc.c < best.c))) { best = rc; first = k; }
  }
  requestAnimationFrame(() => { ed.renderWindow(true); if (first) ed.jumpTo(first); });
  host.editor = ed;
  return host;
}
