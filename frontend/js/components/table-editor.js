// INCA/CAGE-style table editor for calibration parameters (scalar, array, curve, map).
//
// Grid layout (r = row, c = column of the HTML table):
//   map    r=0: corner + x axis; r>=1: y axis in c=0, values[r-1][c-1]
//   curve  r=0: corner + x axis; r=1: row label + values[c-1]
//   array  r=0: corner + index;  r=1: row label + values[c-1]
//   scalar r=0: row label + value
// A cell address used by the server (422 problems) is [iy, ix] for maps, [i] for curves/arrays, null for scalars.

import { el, clear, deepCopy, fmtNum, toast, extent } from '../util.js';

// light sequential palette: dark text stays readable on every stop
const HEAT = ['#6f9fd8', '#86c2dc', '#a9dcc0', '#d6e99a', '#f2df86', '#f6b872', '#f08f6c', '#e7706e'];

export function heatColor(t) {
  if (!Number.isFinite(t)) return '#9aa4ae';
  const u = Math.min(1, Math.max(0, t)) * (HEAT.length - 1);
  const i = Math.min(HEAT.length - 2, Math.floor(u));
  const f = u - i;
  const a = hex(HEAT[i]);
  const b = hex(HEAT[i + 1]);
  const m = a.map((v, k) => Math.round(v + (b[k] - v) * f));
  return `rgb(${m[0]},${m[1]},${m[2]})`;
}
const hex = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16));
export const HEAT_CSS = `linear-gradient(90deg, ${HEAT.join(', ')})`;

/** Parses a number typed or pasted by an engineer ("1,5" is accepted as 1.5). */
export function parseNumber(s) {
  let t = String(s).trim().replace(/\s+/g, '');
  if (t === '') return NaN;
  if (!t.includes('.') && /^-?\d+,\d+$/.test(t)) t = t.replace(',', '.');
  if (!/^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(t)) return NaN;
  return Number(t);
}

/** Parses a tab-separated block (spreadsheet clipboard) into a matrix of numbers (NaN if not a number). */
export function parseTSV(text) {
  const lines = String(text).replace(/\r\n?/g, '\n').split('\n');
  while (lines.length && lines[lines.length - 1].trim() === '') lines.pop();
  return lines.map((line) => line.split('\t').map(parseNumber));
}

/** Geometry of the grid for a parameter. */
export function gridShape(p) {
  if (p.kind === 'map') return { rows: p.y.length + 1, cols: p.x.length + 1 };
  if (p.kind === 'curve' || p.kind === 'array' || p.kind === 'axis') return { rows: 2, cols: p.values.length + 1 };
  return { rows: 1, cols: 2 };
}

/** What sits at grid (r, c): {type: 'x'|'y'|'v'|'corner'|'label'|'idx', ix, iy, cell}. */
export function cellInfo(p, r, c) {
  const k = p.kind;
  if (k === 'scalar') return c === 1 ? { type: 'v', cell: null } : { type: 'label' };
  if (k === 'map') {
    if (r === 0 && c === 0) return { type: 'corner' };
    if (r === 0) return { type: 'x', ix: c - 1 };
    if (c === 0) return { type: 'y', iy: r - 1 };
    return { type: 'v', iy: r - 1, ix: c - 1, cell: [r - 1, c - 1] };
  }
  if (r === 0 && c === 0) return { type: 'corner' };
  if (r === 0) return k === 'curve' ? { type: 'x', ix: c - 1 } : { type: 'idx', ix: c - 1 };
  if (c === 0) return { type: 'label' };
  return { type: 'v', ix: c - 1, cell: [c - 1] };
}

export function getCell(p, info) {
  switch (info.type) {
    case 'x': return p.x[info.ix];
    case 'y': return p.y[info.iy];
    case 'idx': return info.ix;
    case 'v':
      if (p.kind === 'scalar') return p.values;
      if (p.kind === 'map') return p.values[info.iy][info.ix];
      return p.values[info.ix];
    default: return undefined;
  }
}

/** The shared axis parameter a grid cell belongs to (a linked axis is edited there, not here). */
export function linkedAxis(p, info) {
  if (info.type === 'x') return p.x_ref || null;
  if (info.type === 'y') return p.y_ref || null;
  return null;
}

function setCell(p, info, v) {
  if (linkedAxis(p, info)) return; // kept by the server from the shared axis parameter
  switch (info.type) {
    case 'x': p.x[info.ix] = v; break;
    case 'y': p.y[info.iy] = v; break;
    case 'v':
      if (p.kind === 'scalar') p.values = v;
      else if (p.kind === 'map') p.values[info.iy][info.ix] = v;
      else p.values[info.ix] = v;
      break;
    default: break;
  }
}

const editable = (info) => info.type === 'x' || info.type === 'y' || info.type === 'v';

/** Key of a cell for problem/changed lookups: "v:iy,ix" | "v:i" | "v:" | "x:i" | "y:i". */
export function cellKey(info) {
  if (info.type === 'v') return `v:${info.cell ? info.cell.join(',') : ''}`;
  if (info.type === 'x') return `x:${info.ix}`;
  if (info.type === 'y') return `y:${info.iy}`;
  return null;
}

/** Keys of the cells named by a server problem `{cell, axis}`; `null` cell with an axis → the whole axis. */
export function problemKeys(p, prob) {
  const keys = [];
  if (prob.axis === 'x' || prob.axis === 'y') {
    const n = (prob.axis === 'x' ? p.x : p.y) || [];
    if (Array.isArray(prob.cell) && prob.cell.length) keys.push(`${prob.axis}:${prob.cell[prob.cell.length - 1]}`);
    else for (let i = 0; i < n.length; i += 1) keys.push(`${prob.axis}:${i}`);
  } else if (Array.isArray(prob.cell)) {
    keys.push(`v:${prob.cell.join(',')}`);
  } else if (p.kind === 'scalar') {
    keys.push('v:');
  } else {
    // a problem with the whole parameter: mark every value cell
    const { rows, cols } = gridShape(p);
    for (let r = 0; r < rows; r += 1) {
      for (let c = 0; c < cols; c += 1) {
        const info = cellInfo(p, r, c);
        if (info.type === 'v') keys.push(cellKey(info));
      }
    }
  }
  return keys;
}

/** Cells of `p` that differ from `base` (same shape expected); returns Set of keys. */
export function changedKeys(p, base) {
  const out = new Set();
  if (!base) return out;
  const { rows, cols } = gridShape(p);
  for (let r = 0; r < rows; r += 1) {
    for (let c = 0; c < cols; c += 1) {
      const info = cellInfo(p, r, c);
      if (!editable(info)) continue;
      let b;
      try { b = getCell(base, info); } catch { b = undefined; }
      if (b !== getCell(p, info)) out.add(cellKey(info));
    }
  }
  return out;
}

function valueRange(p) {
  let lo = Infinity;
  let hi = -Infinity;
  const walk = (v) => {
    if (Array.isArray(v)) v.forEach(walk);
    else if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  };
  walk(p.values);
  return [lo, hi];
}

function localProblems(p) {
  const out = new Map();
  const check = (key, v) => {
    if (!Number.isFinite(v)) out.set(key, 'not a number');
    else if (p.min !== null && p.min !== undefined && v < p.min) out.set(key, `below the limit ${p.min}`);
    else if (p.max !== null && p.max !== undefined && v > p.max) out.set(key, `above the limit ${p.max}`);
  };
  const { rows, cols } = gridShape(p);
  for (let r = 0; r < rows; r += 1) {
    for (let c = 0; c < cols; c += 1) {
      const info = cellInfo(p, r, c);
      if (info.type === 'v') check(cellKey(info), getCell(p, info));
    }
  }
  for (const ax of ['x', 'y']) {
    const a = p[ax];
    if (!Array.isArray(a) || (ax === 'y' && p.kind !== 'map')) continue;
    for (let i = 1; i < a.length; i += 1) {
      if (!(a[i] > a[i - 1])) out.set(`${ax}:${i}`, `axis ${ax} not strictly increasing`);
    }
  }
  return out;
}

/**
 * The editor. `opts`: {readonly, onChange(param), onSelection(sel), label}.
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
    this.tds = [];
    this.wrap = el('div.grid-wrap', { tabindex: '0', role: 'grid', 'aria-label': opts.label || 'calibration table',
      'data-testid': 'table-grid' });
    host.append(this.wrap);
    this.wrap.addEventListener('keydown', (e) => this.onKey(e));
    this.wrap.addEventListener('paste', (e) => this.onPaste(e));
    this.wrap.addEventListener('copy', (e) => this.onCopy(e));
    this.wrap.addEventListener('mousedown', (e) => this.onMouseDown(e));
    this.wrap.addEventListener('dblclick', (e) => {
      const td = e.target.closest('td');
      if (td && td.dataset.r !== undefined) this.startEdit(null);
    });
    this.onMouseUp = () => { this.dragging = false; };
    window.addEventListener('mouseup', this.onMouseUp);
  }

  destroy() { window.removeEventListener('mouseup', this.onMouseUp); }

  get readonly() { return !!(this.opts.readonly || (this.p && this.p.derived)); }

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
    }
    this.build();
  }

  setProblems(problems) {
    this.problems = problems || [];
    this.refresh();
  }

  getParam() { return this.p; }

  // ---- rendering ----
  build() {
    const p = this.p;
    clear(this.wrap);
    const { rows, cols } = gridShape(p);
    const table = el('table.calgrid');
    const tbody = el('tbody');
    this.tds = [];
    for (let r = 0; r < rows; r += 1) {
      const tr = el('tr');
      const rowTds = [];
      for (let c = 0; c < cols; c += 1) {
        const info = cellInfo(p, r, c);
        const td = el('td', { dataset: { r, c } });
        td.setAttribute('role', 'gridcell');
        if (info.type === 'corner') {
          td.className = 'corner';
          const xl = `${p.x_label || 'x'}${p.unit_x ? ` [${p.unit_x}]` : ''} →`;
          const yl = p.kind === 'map' ? `${p.y_label || 'y'}${p.unit_y ? ` [${p.unit_y}]` : ''} ↓` : '';
          td.append(el('div', xl));
          if (yl) td.append(el('div', yl));
          if (p.kind === 'array' || p.kind === 'axis') td.textContent = 'index →';
          if (p.x_ref || p.y_ref) td.title = `shared axes: ${[p.x_ref && `x = ${p.x_ref}`, p.y_ref && `y = ${p.y_ref}`].filter(Boolean).join(', ')}`;
        } else if (info.type === 'label') {
          td.className = 'rowlabel';
          td.textContent = `${p.kind === 'scalar' ? p.name : 'value'}${p.unit ? ` [${p.unit}]` : ''}`;
        } else if (info.type === 'idx') {
          td.className = 'axis readonly';
          td.textContent = String(info.ix);
        }
        tr.append(td);
        rowTds.push(td);
      }
      tbody.append(tr);
      this.tds.push(rowTds);
    }
    table.append(tbody);
    this.wrap.classList.toggle('big', rows * cols > 400);
    this.wrap.append(table);
    this.refresh();
    this.fit();
  }

  /** Fits the grid into the space left in the window (leaving `reserve` px below it). */
  fit(reserve = 78) {
    requestAnimationFrame(() => {
      const top = this.wrap.getBoundingClientRect().top + window.scrollY;
      const h = Math.max(200, window.innerHeight - top - reserve);
      this.wrap.style.maxHeight = `${h}px`;
      if (this.wrap.classList.contains('big')) this.wrap.style.height = `${h}px`;
      else this.wrap.style.height = '';
    });
  }

  refresh() {
    const p = this.p;
    if (!p) return;
    const { rows, cols } = gridShape(p);
    const [lo, hi] = valueRange(p);
    const changed = changedKeys(p, this.base);
    const local = localProblems(p);
    const server = new Map();
    for (const prob of this.problems) {
      for (const k of problemKeys(p, prob)) server.set(k, prob.message);
    }
    const { r0, r1, c0, c1 } = this.normSel();
    for (let r = 0; r < rows; r += 1) {
      for (let c = 0; c < cols; c += 1) {
        const info = cellInfo(p, r, c);
        const td = this.tds[r][c];
        if (!editable(info)) continue;
        if (this.editing && this.editing.r === r && this.editing.c === c) continue;
        const v = getCell(p, info);
        const key = cellKey(info);
        const cls = [info.type === 'v' ? 'val' : 'axis'];
        if (info.type === 'y') cls.push('yaxis');
        if (this.readonly || linkedAxis(p, info)) cls.push('readonly');
        if (changed.has(key)) cls.push('changed');
        if (server.has(key)) cls.push('invalid');
        if (local.has(key)) cls.push('outoflimits');
        td._cls = cls.join(' ');
        td.className = td._cls + this.selFlags(r, c, r0, r1, c0, c1);
        td.textContent = fmtNum(v, 5);
        td.dataset.cell = key;
        if (info.type === 'v') td.style.background = heatColor(hi > lo ? (v - lo) / (hi - lo) : 0.5);
        const tips = [];
        if (server.has(key)) tips.push(`Server: ${server.get(key)}`);
        if (local.has(key)) tips.push(`Check: ${local.get(key)}`);
        if (changed.has(key)) {
          let b;
          try { b = getCell(this.base, info); } catch { b = undefined; }
          tips.push(`changed: ${fmtNum(b, 6)} → ${fmtNum(v, 6)}`);
        }
        td.title = tips.join('\n');
        td.setAttribute('aria-label', `${this.describe(info)} = ${v}${tips.length ? `; ${tips.join('; ')}` : ''}`);
      }
    }
    this.shownSel = { r0, r1, c0, c1, cr: this.cursor.r, cc: this.cursor.c };
    if (this.opts.onSelection) this.opts.onSelection(this.selectionSummary());
  }

  selFlags(r, c, r0, r1, c0, c1) {
    let f = '';
    if (r >= r0 && r <= r1 && c >= c0 && c <= c1) f += ' sel';
    if (r === this.cursor.r && c === this.cursor.c) f += ' cursor';
    return f;
  }

  /** Repaints only the cells whose selection/cursor state changed (fast on large maps). */
  refreshSelection() {
    const old = this.shownSel;
    if (!old || this.editing) { this.refresh(); return; }
    const { r0, r1, c0, c1 } = this.normSel();
    const rows = new Set();
    const paint = (ra, rb, ca, cb) => {
      for (let r = ra; r <= rb; r += 1) {
        for (let c = ca; c <= cb; c += 1) {
          const td = this.tds[r] && this.tds[r][c];
          if (td && td._cls !== undefined) {
            const want = td._cls + this.selFlags(r, c, r0, r1, c0, c1);
            if (td.className !== want) td.className = want;
            td.setAttribute('aria-selected', want.includes(' sel') ? 'true' : 'false');
          }
        }
      }
      rows.add(ra);
    };
    paint(old.r0, old.r1, old.c0, old.c1);
    paint(r0, r1, c0, c1);
    paint(old.cr, old.cr, old.cc, old.cc);
    paint(this.cursor.r, this.cursor.r, this.cursor.c, this.cursor.c);
    this.shownSel = { r0, r1, c0, c1, cr: this.cursor.r, cc: this.cursor.c };
    if (this.opts.onSelection) this.opts.onSelection(this.selectionSummary());
  }

  describe(info) {
    if (info.type === 'x') return `x axis ${info.ix}`;
    if (info.type === 'y') return `y axis ${info.iy}`;
    if (info.cell && info.cell.length === 2) return `cell ${info.cell[0]},${info.cell[1]}`;
    if (info.cell) return `cell ${info.cell[0]}`;
    return 'value';
  }

  normSel() {
    const s = this.sel;
    return { r0: Math.min(s.r0, s.r1), r1: Math.max(s.r0, s.r1), c0: Math.min(s.c0, s.c1), c1: Math.max(s.c0, s.c1) };
  }

  selectedCells() {
    const { r0, r1, c0, c1 } = this.normSel();
    const out = [];
    for (let r = r0; r <= r1; r += 1) {
      for (let c = c0; c <= c1; c += 1) {
        const info = cellInfo(this.p, r, c);
        if (editable(info)) out.push({ r, c, info });
      }
    }
    return out;
  }

  selectionSummary() {
    const cells = this.selectedCells();
    const vals = cells.map((x) => getCell(this.p, x.info)).filter(Number.isFinite);
    if (!vals.length) return { count: 0 };
    const [min, max] = extent(vals);
    return { count: vals.length, min, max, mean: vals.reduce((a, b) => a + b, 0) / vals.length };
  }

  // ---- mutation with undo ----
  snapshot() { return deepCopy({ x: this.p.x, y: this.p.y, values: this.p.values }); }

  restore(s) { this.p.x = s.x; this.p.y = s.y; this.p.values = s.values; }

  mutate(fn) {
    if (this.readonly) { toast(`${this.p.name} is derived (read-only)`, 'warn'); return false; }
    const before = this.snapshot();
    fn();
    const after = this.snapshot();
    if (JSON.stringify(before) === JSON.stringify(after)) return false;
    const st = this.stack();
    st.undo.push(before);
    if (st.undo.length > 200) st.undo.shift();
    st.redo = [];
    this.changed();
    return true;
  }

  changed() {
    this.refresh();
    if (this.opts.onChange) this.opts.onChange(this.p);
  }

  undo() {
    const st = this.stack();
    if (!st.undo.length) return false;
    st.redo.push(this.snapshot());
    this.restore(st.undo.pop());
    this.changed();
    return true;
  }

  redo() {
    const st = this.stack();
    if (!st.redo.length) return false;
    st.undo.push(this.snapshot());
    this.restore(st.redo.pop());
    this.changed();
    return true;
  }

  canUndo() { return this.p ? this.stack().undo.length > 0 : false; }

  canRedo() { return this.p ? this.stack().redo.length > 0 : false; }

  /** Range operations on the selection: op = 'set' | 'add' | 'mul' | 'interp'. */
  applyOp(op, operand) {
    const cells = this.selectedCells();
    if (!cells.length) return false;
    if (op !== 'interp' && !Number.isFinite(operand)) { toast('enter a number for the operation', 'warn'); return false; }
    return this.mutate(() => {
      if (op === 'interp') this.interpolate(cells);
      else {
        for (const { info } of cells) {
          const v = getCell(this.p, info);
          const nv = op === 'set' ? operand : op === 'add' ? v + operand : v * operand;
          setCell(this.p, info, roundSig(nv));
        }
      }
    });
  }

  // position of a cell along the axis the interpolation runs on
  pos(info, dir) {
    const p = this.p;
    if (info.type === 'v') {
      if (dir === 'x') return p.kind === 'map' || p.kind === 'curve' ? p.x[info.ix] : info.ix;
      return p.kind === 'map' ? p.y[info.iy] : 0;
    }
    return info.type === 'x' ? info.ix : info.iy;
  }

  interpolate(cells) {
    const { r0, r1, c0, c1 } = this.normSel();
    const at = (r, c) => cellInfo(this.p, r, c);
    const lerp = (a, b, pa, pb, px) => (pb === pa ? a : a + ((b - a) * (px - pa)) / (pb - pa));
    if (r0 === r1 || c0 === c1) {
      // one row or one column: linear between the two end cells, weighted by the axis breakpoints
      const horiz = r0 === r1;
      const first = at(r0, c0);
      const last = at(r1, c1);
      if (!editable(first) || !editable(last)) return;
      const a = getCell(this.p, first);
      const b = getCell(this.p, last);
      const dir = horiz ? 'x' : 'y';
      const pa = this.pos(first, dir);
      const pb = this.pos(last, dir);
      for (const { info } of cells) setCell(this.p, info, roundSig(lerp(a, b, pa, pb, this.pos(info, dir))));
      return;
    }
    // rectangle of map values: bilinear from the four corners
    const q = [at(r0, c0), at(r0, c1), at(r1, c0), at(r1, c1)];
    if (!q.every((i) => i.type === 'v')) { toast('2-D interpolation works on value cells only', 'warn'); return; }
    const [v00, v01, v10, v11] = q.map((i) => getCell(this.p, i));
    const xa = this.pos(q[0], 'x'); const xb = this.pos(q[1], 'x');
    const ya = this.pos(q[0], 'y'); const yb = this.pos(q[2], 'y');
    for (const { info } of cells) {
      if (info.type !== 'v') continue;
      const x = this.pos(info, 'x'); const y = this.pos(info, 'y');
      const top = lerp(v00, v01, xa, xb, x);
      const bot = lerp(v10, v11, xa, xb, x);
      setCell(this.p, info, roundSig(lerp(top, bot, ya, yb, y)));
    }
  }

  /** Writes a matrix at the cursor (or fills the whole selection with a single value). */
  pasteMatrix(m) {
    if (!m.length) return false;
    const bad = m.flat().some((v) => !Number.isFinite(v));
    if (bad) { toast('paste rejected: the block holds text that is not a number', 'error'); return false; }
    const { r0, c0 } = this.normSel();
    const { rows, cols } = gridShape(this.p);
    let clipped = false;
    const ok = this.mutate(() => {
      if (m.length === 1 && m[0].length === 1) {
        for (const { info } of this.selectedCells()) setCell(this.p, info, m[0][0]);
        return;
      }
      for (let i = 0; i < m.length; i += 1) {
        for (let j = 0; j < m[i].length; j += 1) {
          const r = r0 + i; const c = c0 + j;
          if (r >= rows || c >= cols) { clipped = true; continue; }
          const info = cellInfo(this.p, r, c);
          if (editable(info)) setCell(this.p, info, m[i][j]);
        }
      }
      this.sel = { r0, c0, r1: Math.min(rows - 1, r0 + m.length - 1), c1: Math.min(cols - 1, c0 + m.reduce((a, x) => Math.max(a, x.length), 0) - 1) };
    });
    if (clipped) toast('pasted block was larger than the table: the overflow was ignored', 'warn');
    return ok;
  }

  // ---- editing ----
  startEdit(initial) {
    if (this.readonly) { toast(`${this.p.name} is derived from the fuzzy system (read-only)`, 'warn'); return; }
    const { r, c } = this.cursor;
    const info = cellInfo(this.p, r, c);
    if (!editable(info)) return;
    const shared = linkedAxis(this.p, info);
    if (shared) { toast(`axis ${info.type} of ${this.p.name} is the shared axis ${shared}: edit ${shared}`, 'warn'); return; }
    const td = this.tds[r][c];
    const input = el('input.cell-input', { type: 'text', 'aria-label': `edit ${this.describe(info)}`, 'data-testid': 'cell-input' });
    input.value = initial !== null && initial !== undefined ? initial : String(getCell(this.p, info));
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
    input.addEventListener('blur', () => { if (this.editing && this.editing.input === input) this.commitEdit(false); });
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
    if (!this.mutate(() => setCell(this.p, info, v))) this.refresh();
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
    const { rows, cols } = gridShape(this.p);
    let { r, c } = this.cursor;
    for (let step = 0; step < Math.max(rows, cols); step += 1) {
      const nr = Math.min(rows - 1, Math.max(0, r + dr));
      const nc = Math.min(cols - 1, Math.max(0, c + dc));
      if (nr === r && nc === c) break;
      r = nr; c = nc;
      if (editable(cellInfo(this.p, r, c))) break;
    }
    if (!editable(cellInfo(this.p, r, c))) return;
    this.cursor = { r, c };
    if (extend) { this.sel.r1 = r; this.sel.c1 = c; } else this.sel = { r0: r, c0: c, r1: r, c1: c };
    this.refreshSelection();
    this.ensureVisible(this.tds[r][c]);
  }

  /** Scrolls the grid (not the page) so that `td` is visible beside the sticky axis row and column. */
  ensureVisible(td) {
    if (!td) return;
    const w = this.wrap;
    const wr = w.getBoundingClientRect();
    const r = td.getBoundingClientRect();
    const first = this.tds[0] && this.tds[0][0];
    const stickTop = this.p.kind === 'scalar' || !first ? 0 : first.getBoundingClientRect().height;
    const stickLeft = !first ? 0 : first.getBoundingClientRect().width;
    if (r.top < wr.top + stickTop) w.scrollTop -= wr.top + stickTop - r.top;
    else if (r.bottom > wr.bottom - 12) w.scrollTop += r.bottom - wr.bottom + 12;
    if (r.left < wr.left + stickLeft) w.scrollLeft -= wr.left + stickLeft - r.left;
    else if (r.right > wr.right - 12) w.scrollLeft += r.right - wr.right + 12;
  }

  selectAllValues() {
    const { rows, cols } = gridShape(this.p);
    const r0 = this.p.kind === 'scalar' ? 0 : 1;
    this.sel = { r0, c0: 1, r1: rows - 1, c1: cols - 1 };
    this.refreshSelection();
  }

  onKey(e) {
    if (!this.p || this.editing) return;
    const ctrl = e.ctrlKey || e.metaKey;
    const k = e.key;
    const arrows = { ArrowUp: [-1, 0], ArrowDown: [1, 0], ArrowLeft: [0, -1], ArrowRight: [0, 1] };
    if (arrows[k]) { e.preventDefault(); this.move(...arrows[k], e.shiftKey); return; }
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
    if (!editable(cellInfo(this.p, r, c))) return;
    e.preventDefault();
    if (this.editing) this.commitEdit(false);
    this.wrap.focus();
    this.cursor = { r, c };
    if (e.shiftKey) { this.sel.r1 = r; this.sel.c1 = c; } else this.sel = { r0: r, c0: c, r1: r, c1: c };
    this.dragging = true;
    this.refreshSelection();
    const onMove = (ev) => {
      if (!this.dragging) { this.wrap.removeEventListener('mouseover', onMove); return; }
      const t = ev.target.closest('td');
      if (!t || t.dataset.r === undefined) return;
      const rr = Number(t.dataset.r); const cc = Number(t.dataset.c);
      if (rr === this.sel.r1 && cc === this.sel.c1) return;
      this.sel.r1 = rr; this.sel.c1 = cc;
      this.refreshSelection();
    };
    this.wrap.addEventListener('mouseover', onMove);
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
    const lines = [];
    for (let r = r0; r <= r1; r += 1) {
      const row = [];
      for (let c = c0; c <= c1; c += 1) {
        const info = cellInfo(this.p, r, c);
        const v = getCell(this.p, info);
        row.push(v === undefined ? '' : String(v));
      }
      lines.push(row.join('\t'));
    }
    e.clipboardData.setData('text/plain', lines.join('\n'));
    e.preventDefault();
    toast(`copied ${(r1 - r0 + 1) * (c1 - c0 + 1)} cells`, 'info', 1500);
  }
}

/** Rounds to 10 significant digits (keeps 0.1 + 0.2 tidy without losing calibration resolution). */
export function roundSig(v) {
  if (!Number.isFinite(v) || v === 0) return v;
  return Number(v.toPrecision(10));
}

/**
 * A read-only grid of `p` where the cells named in `notes` (Map key → {old, new}) show "old → new".
 * Used by the diff view.
 */
export function diffGrid(p, notes) {
  const { rows, cols } = gridShape(p);
  const [lo, hi] = valueRange(p);
  const table = el('table.calgrid');
  const tbody = el('tbody');
  for (let r = 0; r < rows; r += 1) {
    const tr = el('tr');
    for (let c = 0; c < cols; c += 1) {
      const info = cellInfo(p, r, c);
      const td = el('td');
      if (info.type === 'corner') { td.className = 'corner'; td.textContent = p.kind === 'map' ? `${p.x_label || 'x'} → / ${p.y_label || 'y'} ↓` : `${p.x_label || 'x'} →`; }
      else if (info.type === 'label') { td.className = 'rowlabel'; td.textContent = `value${p.unit ? ` [${p.unit}]` : ''}`; }
      else if (info.type === 'idx') { td.className = 'axis'; td.textContent = String(info.ix); }
      else {
        const key = cellKey(info);
        const v = getCell(p, info);
        td.className = info.type === 'v' ? 'val' : 'axis';
        if (info.type === 'v') td.style.background = heatColor(hi > lo ? (v - lo) / (hi - lo) : 0.5);
        const n = notes.get(key);
        if (n) {
          td.classList.add('changed', 'diffcell');
          td.dataset.cell = key;
          td.append(el('span.old', fmtNum(n.old, 5)), ' → ', el('span.new', fmtNum(n.new, 5)));
          td.title = `${fmtNum(n.old, 8)} → ${fmtNum(n.new, 8)}`;
        } else {
          td.textContent = fmtNum(v, 5);
        }
      }
      tr.append(td);
    }
    tbody.append(tr);
  }
  table.append(tbody);
  return el('div.grid-wrap', { style: { maxHeight: '340px' } }, table);
}
