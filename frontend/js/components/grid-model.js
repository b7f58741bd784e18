// The pure model of the calibration grid: geometry, cell addressing, edits, checks, range operations.
// No DOM here (unit-tested with `node --test frontend/tests`); components/table-editor.js draws it.
//
// Grid layout (r = row, c = column of the grid):
//   map    r=0: corner + x axis; r>=1: y axis in c=0, values[r-1][c-1]
//   curve  r=0: corner + x axis; r=1: row label + values[c-1]
//   array  r=0: corner + index;  r=1: row label + values[c-1]
//   scalar r=0: row label + value
// A cell address used by the server (422 problems) is [iy, ix] for maps, [i] for curves/arrays, null for scalars.

// light sequential palette: dark text stays readable on every stop
export const HEAT = ['#6f9fd8', '#86c2dc', '#a9dcc0', '#d6e99a', '#f2df86', '#f6b872', '#f08f6c', '#e7706e'];
const hex = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16));
const HEAT_RGB = HEAT.map(hex);

/** Colour of a value at relative position `t` (0..1) in the table's range. */
export function heatColor(t) {
  if (!Number.isFinite(t)) return '#9aa4ae';
  const u = Math.min(1, Math.max(0, t)) * (HEAT.length - 1);
  const i = Math.min(HEAT.length - 2, Math.floor(u));
  const f = u - i;
  const a = HEAT_RGB[i];
  const b = HEAT_RGB[i + 1];
  return `rgb(${Math.round(a[0] + (b[0] - a[0]) * f)},${Math.round(a[1] + (b[1] - a[1]) * f)},${Math.round(a[2] + (b[2] - a[2]) * f)})`;
}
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
  if (p.kind === 'curve' || p.kind === 'array') return { rows: 2, cols: p.values.length + 1 };
  return { rows: 1, cols: 2 };
}

/** Rows and columns that stay on screen while the body scrolls (axis row, axis/label column). */
export function frozen(p) {
  return { rows: p.kind === 'scalar' ? 0 : 1, cols: 1 };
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

export function setCell(p, info, v) {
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

export const isEditable = (info) => info.type === 'x' || info.type === 'y' || info.type === 'v';

/** Key of a cell for problem/changed lookups: "v:iy,ix" | "v:i" | "v:" | "x:i" | "y:i". */
export function cellKey(info) {
  if (info.type === 'v') return `v:${info.cell ? info.cell.join(',') : ''}`;
  if (info.type === 'x') return `x:${info.ix}`;
  if (info.type === 'y') return `y:${info.iy}`;
  return null;
}

/** Grid position {r, c} of a cell key (inverse of cellKey ∘ cellInfo); null if the key does not fit `p`. */
export function keyToRC(p, key) {
  const m = /^([vxy]):(.*)$/.exec(String(key));
  if (!m) return null;
  const idx = m[2] === '' ? [] : m[2].split(',').map(Number);
  const { rows, cols } = gridShape(p);
  let rc;
  if (m[1] === 'x') rc = { r: 0, c: idx[0] + 1 };
  else if (m[1] === 'y') rc = { r: idx[0] + 1, c: 0 };
  else if (p.kind === 'scalar') rc = { r: 0, c: 1 };
  else if (p.kind === 'map') rc = { r: idx[0] + 1, c: idx[1] + 1 };
  else rc = { r: 1, c: idx[0] + 1 };
  if (!(rc.r >= 0 && rc.r < rows && rc.c >= 0 && rc.c < cols)) return null;
  return rc;
}

/** Every value cell of a parameter as [info...] (row-major). */
function valueInfos(p) {
  const out = [];
  const { rows, cols } = gridShape(p);
  for (let r = 0; r < rows; r += 1) {
    for (let c = 0; c < cols; c += 1) {
      const info = cellInfo(p, r, c);
      if (info.type === 'v') out.push(info);
    }
  }
  return out;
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
    for (const info of valueInfos(p)) keys.push(cellKey(info));
  }
  return keys;
}

/** Cells of `p` that differ from `base` (same shape expected); returns Set of keys. */
export function changedKeys(p, base) {
  const out = new Set();
  if (!base) return out;
  const diff1 = (a, b, prefix) => {
    const n = Math.max((a || []).length, (b || []).length);
    for (let i = 0; i < n; i += 1) if ((a || [])[i] !== (b || [])[i]) out.add(`${prefix}${i}`);
  };
  if (p.kind === 'scalar') {
    if (p.values !== base.values) out.add('v:');
    return out;
  }
  if (p.kind === 'map' || p.kind === 'curve') diff1(p.x, base.x, 'x:');
  if (p.kind === 'map') {
    diff1(p.y, base.y, 'y:');
    const bv = Array.isArray(base.values) ? base.values : [];
    for (let iy = 0; iy < p.values.length; iy += 1) {
      const row = p.values[iy]; const brow = bv[iy] || [];
      for (let ix = 0; ix < row.length; ix += 1) if (row[ix] !== brow[ix]) out.add(`v:${iy},${ix}`);
    }
  } else {
    const bv = Array.isArray(base.values) ? base.values : [];
    for (let i = 0; i < p.values.length; i += 1) if (p.values[i] !== bv[i]) out.add(`v:${i}`);
  }
  return out;
}

/** [min, max] of the finite values of a parameter ([Infinity, -Infinity] when there is none). */
export function valueRange(p) {
  let lo = Infinity;
  let hi = -Infinity;
  const walk = (v) => {
    if (Array.isArray(v)) { for (const x of v) walk(x); }
    else if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
  };
  walk(p.values);
  return [lo, hi];
}

/** Local checks while editing: not a number, outside the limits, axis not strictly increasing (Map key → text). */
export function localProblems(p) {
  const out = new Map();
  const hasMin = p.min !== null && p.min !== undefined;
  const hasMax = p.max !== null && p.max !== undefined;
  const check = (key, v) => {
    if (!Number.isFinite(v)) out.set(key, 'not a number');
    else if (hasMin && v < p.min) out.set(key, `below the limit ${p.min}`);
    else if (hasMax && v > p.max) out.set(key, `above the limit ${p.max}`);
  };
  if (p.kind === 'scalar') check('v:', p.values);
  else if (p.kind === 'map') p.values.forEach((row, iy) => row.forEach((v, ix) => check(`v:${iy},${ix}`, v)));
  else p.values.forEach((v, i) => check(`v:${i}`, v));
  for (const ax of ['x', 'y']) {
    const a = p[ax];
    if (!Array.isArray(a) || (ax === 'y' && p.kind !== 'map') || p.kind === 'array') continue;
    for (let i = 1; i < a.length; i += 1) {
      if (!(a[i] > a[i - 1])) out.set(`${ax}:${i}`, `axis ${ax} not strictly increasing`);
    }
  }
  return out;
}

/** Rounds to 10 significant digits (keeps 0.1 + 0.2 tidy without losing calibration resolution). */
export function roundSig(v) {
  if (!Number.isFinite(v) || v === 0) return v;
  return Number(v.toPrecision(10));
}

/** Normalised selection rectangle {r0 ≤ r1, c0 ≤ c1}. */
export function normSel(s) {
  return { r0: Math.min(s.r0, s.r1), r1: Math.max(s.r0, s.r1), c0: Math.min(s.c0, s.c1), c1: Math.max(s.c0, s.c1) };
}

/** Editable cells of a selection rectangle: [{r, c, info}]. */
export function selectedCells(p, sel) {
  const { r0, r1, c0, c1 } = normSel(sel);
  const out = [];
  for (let r = r0; r <= r1; r += 1) {
    for (let c = c0; c <= c1; c += 1) {
      const info = cellInfo(p, r, c);
      if (isEditable(info)) out.push({ r, c, info });
    }
  }
  return out;
}

/** Display conversion {to, from} of a cell under `conv` ({v?, x?, y?}), or null. */
export function convOf(conv, info) {
  if (!conv) return null;
  return (info.type === 'v' ? conv.v : info.type === 'x' ? conv.x : info.type === 'y' ? conv.y : null) || null;
}

/** count, min, max, mean of the selected values ({count: 0} when nothing numeric is selected), in display units. */
export function selectionSummary(p, sel, conv = null) {
  let n = 0; let s = 0; let lo = Infinity; let hi = -Infinity;
  for (const { info } of selectedCells(p, sel)) {
    const cv = convOf(conv, info);
    const v = cv ? cv.to(getCell(p, info)) : getCell(p, info);
    if (!Number.isFinite(v)) continue;
    n += 1; s += v; if (v < lo) lo = v; if (v > hi) hi = v;
  }
  return n ? { count: n, min: lo, max: hi, mean: s / n } : { count: 0 };
}

// position of a cell along the axis the interpolation runs on
function pos(p, info, dir) {
  if (info.type === 'v') {
    if (dir === 'x') return p.kind === 'map' || p.kind === 'curve' ? p.x[info.ix] : info.ix;
    return p.kind === 'map' ? p.y[info.iy] : 0;
  }
  return info.type === 'x' ? info.ix : info.iy;
}

/**
 * Range operation on the selection, in place: op = 'set' | 'add' | 'mul' | 'interp'; `conv` ({v?, x?, y?}
 * of {to, from}) makes set/add/mul work in the displayed unit.
 * 'interp' is linear between the end cells of one row/column (weighted by the axis breakpoints) or
 * bilinear from the four corners of a rectangle of map values.
 *
 * @throws {Error} a non-finite operand, or a 2-D interpolation over axis cells.
 */
export function applyOp(p, sel, op, operand, conv = null) {
  const cells = selectedCells(p, sel);
  if (!cells.length) return;
  if (op === 'interp') { interpolate(p, sel, cells); return; }
  if (!Number.isFinite(operand)) throw new Error('enter a number for the operation');
  if (!['set', 'add', 'mul'].includes(op)) throw new Error(`unknown operation ${op}`);
  for (const { info } of cells) {
    // with a display conversion (e.g. a gradient shown in %), the operation works in the displayed unit
    const cv = convOf(conv, info);
    const v = cv ? cv.to(getCell(p, info)) : getCell(p, info);
    const nv = op === 'set' ? operand : op === 'add' ? v + operand : v * operand;
    setCell(p, info, roundSig(cv ? cv.from(nv) : nv));
  }
}

function interpolate(p, sel, cells) {
  const { r0, r1, c0, c1 } = normSel(sel);
  const at = (r, c) => cellInfo(p, r, c);
  const lerp = (a, b, pa, pb, px) => (pb === pa ? a : a + ((b - a) * (px - pa)) / (pb - pa));
  if (r0 === r1 || c0 === c1) {
    const horiz = r0 === r1;
    const first = at(r0, c0);
    const last = at(r1, c1);
    if (!isEditable(first) || !isEditable(last)) return;
    const a = getCell(p, first);
    const b = getCell(p, last);
    const dir = horiz ? 'x' : 'y';
    const pa = pos(p, first, dir);
    const pb = pos(p, last, dir);
    for (const { info } of cells) setCell(p, info, roundSig(lerp(a, b, pa, pb, pos(p, info, dir))));
    return;
  }
  const q = [at(r0, c0), at(r0, c1), at(r1, c0), at(r1, c1)];
  if (!q.every((i) => i.type === 'v')) throw new Error('2-D interpolation works on value cells only');
  const [v00, v01, v10, v11] = q.map((i) => getCell(p, i));
  const xa = pos(p, q[0], 'x'); const xb = pos(p, q[1], 'x');
  const ya = pos(p, q[0], 'y'); const yb = pos(p, q[2], 'y');
  for (const { info } of cells) {
    if (info.type !== 'v') continue;
    const x = pos(p, info, 'x'); const y = pos(p, info, 'y');
    const top = lerp(v00, v01, xa, xb, x);
    const bot = lerp(v10, v11, xa, xb, x);
    setCell(p, info, roundSig(lerp(top, bot, ya, yb, y)));
  }
}

/**
 * Writes a matrix at the selection's top-left corner (a single value fills the whole selection), in place.
 * Returns {sel, clipped}: the pasted rectangle and whether part of the block fell outside the table.
 *
 * @throws {Error} the block holds a cell that is not a number.
 */
export function pasteMatrix(p, sel, m) {
  if (!m.length) return { sel, clipped: false };
  if (m.some((row) => row.some((v) => !Number.isFinite(v)))) throw new Error('paste rejected: the block holds text that is not a number');
  const { r0, c0 } = normSel(sel);
  const { rows, cols } = gridShape(p);
  if (m.length === 1 && m[0].length === 1) {
    for (const { info } of selectedCells(p, sel)) setCell(p, info, m[0][0]);
    return { sel, clipped: false };
  }
  let clipped = false;
  for (let i = 0; i < m.length; i += 1) {
    for (let j = 0; j < m[i].length; j += 1) {
      const r = r0 + i; const c = c0 + j;
      if (r >= rows || c >= cols) { clipped = true; continue; }
      const info = cellInfo(p, r, c);
      if (isEditable(info)) setCell(p, info, m[i][j]);
    }
  }
  const width = m.reduce((a, x) => Math.max(a, x.length), 0);
  return { sel: { r0, c0, r1: Math.min(rows - 1, r0 + m.length - 1), c1: Math.min(cols - 1, c0 + width - 1) }, clipped };
}

/** The selection as tab-separated text (what a spreadsheet pastes). */
export function copyBlock(p, sel) {
  const { r0, r1, c0, c1 } = normSel(sel);
  const lines = [];
  for (let r = r0; r <= r1; r += 1) {
    const row = [];
    for (let c = c0; c <= c1; c += 1) {
      const v = getCell(p, cellInfo(p, r, c));
      row.push(v === undefined ? '' : String(v));
    }
    lines.push(row.join('\t'));
  }
  return lines.join('\n');
}

/** Next editable cell from `cur` one step (dr, dc) away, skipping non-editable ones; `cur` when at the edge. */
export function moveCursor(p, cur, dr, dc) {
  const { rows, cols } = gridShape(p);
  let { r, c } = cur;
  for (let step = 0; step < Math.max(rows, cols); step += 1) {
    const nr = Math.min(rows - 1, Math.max(0, r + dr));
    const nc = Math.min(cols - 1, Math.max(0, c + dc));
    if (nr === r && nc === c) break;
    r = nr; c = nc;
    if (isEditable(cellInfo(p, r, c))) break;
  }
  return isEditable(cellInfo(p, r, c)) ? { r, c } : { ...cur };
}

/**
 * Body rows/columns of a virtual window that shows whole cells from the top/left edge: first index and
 * count, clamped so that the last cell is fully visible at the end of the scroll range (the scrolled
 * extent must hold one spare cell beyond the last one, since the window starts on a whole cell).
 * `offsetPx` is the scroll offset, `viewPx` the visible body size, `cellPx` the cell size, `n` the body count.
 */
export function windowRange(offsetPx, viewPx, cellPx, n) {
  const full = Math.max(1, Math.floor(viewPx / cellPx));
  const first = Math.max(0, Math.min(Math.max(0, n - full), Math.floor(offsetPx / cellPx)));
  const count = Math.max(0, Math.min(Math.ceil(viewPx / cellPx) + 1, n - first));
  return { first, count };
}

/**
 * Scroll offset (px) that brings body index `i` fully into view (see windowRange); unchanged when it is.
 */
export function scrollToShow(offsetPx, viewPx, cellPx, i) {
  const full = Math.max(1, Math.floor(viewPx / cellPx));
  const first = Math.floor(offsetPx / cellPx);
  if (i < first) return i * cellPx;
  if (i >= first + full) return (i - full + 1) * cellPx;
  return offsetPx;
}

const axisName = (label, unit, fallback) => `${label || fallback}${unit ? ` [${unit}]` : ''}`;
const num = (v) => (Number.isFinite(v) ? String(Number(v.toPrecision(6))) : String(v));

/**
 * The name of a cell in axis values, as an engineer reads it: "pedal_pct 40 × mass_kg 14400",
 * "x axis 3 (40)" for a breakpoint, "[i]" for an array element, "value" for a scalar.
 */
export function cellLabel(p, info) {
  if (info.type === 'x') return `${axisName(p.x_label, p.unit_x, 'x')} breakpoint ${info.ix} (${num(p.x[info.ix])})`;
  if (info.type === 'y') return `${axisName(p.y_label, p.unit_y, 'y')} breakpoint ${info.iy} (${num(p.y[info.iy])})`;
  if (info.type !== 'v') return '';
  if (p.kind === 'scalar') return 'value';
  if (p.kind === 'array') return `[${info.ix}]`;
  const xs = `${p.x_label || 'x'} ${num(p.x[info.ix])}${p.unit_x ? ` ${p.unit_x}` : ''}`;
  if (p.kind === 'curve') return `at ${xs}`;
  return `at ${p.y_label || 'y'} ${num(p.y[info.iy])}${p.unit_y ? ` ${p.unit_y}` : ''} × ${xs}`;
}
