// The diff of one table parameter (curve, array or map) between two versions: a summary line (changed
// cells, max |Δ|, mean Δ, range), a heat map of Δ = new − old (maps), the read-only virtualised grid with
// "old → new" in the changed cells, and a virtualised list of the changed cells that can be sorted by |Δ|.
// The cells come from the two versions' values (both are loaded), so that every changed cell is shown
// while the server's diff lists only its first page of cells (GET …/diff answers cell_count and delta).
import { el, clear, fmtNum } from '../util.js';
import { diffGrid } from './table-editor.js';
import { react, baseLayout, axisStyle } from './plots.js';

export const LIST_ROW_PX = 22;
/** Diverging scale for Δ (blue: lower, red: higher, white: unchanged), symmetric about 0. */
export const DELTA_SCALE = [[0, '#2166ac'], [0.25, '#67a9cf'], [0.5, '#f7f7f7'], [0.75, '#ef8a62'], [1, '#b2182b']];

const differs = (a, b) => a !== b && !(Number.isNaN(a) && Number.isNaN(b));

/**
 * The changed cells of a table in reading order, as parallel arrays (no object per cell: a diff of a large
 * map has tens of thousands): row `iy`, column `ix` (-1 for a curve or array), `old`, `new` and `d` =
 * new − old (NaN where a side is not a number). `at(k)` builds one cell's object when it is shown.
 */
export class ChangedCells {
  constructor(twoD) {
    this.twoD = twoD;
    this.iy = []; this.ix = []; this.old = []; this.new = []; this.d = [];
  }

  get length() { return this.d.length; }

  push(iy, ix, a, b) {
    this.iy.push(iy); this.ix.push(ix); this.old.push(a); this.new.push(b);
    this.d.push(typeof a === 'number' && typeof b === 'number' ? b - a : NaN);
  }

  key(k) { return this.twoD ? `v:${this.iy[k]},${this.ix[k]}` : `v:${this.iy[k]}`; }

  cell(k) { return this.twoD ? [this.iy[k], this.ix[k]] : [this.iy[k]]; }

  at(k) { return { key: this.key(k), cell: this.cell(k), old: this.old[k], new: this.new[k], d: this.d[k] }; }

  /** The cells listed in a server's ParameterChange (when the old version is not at hand). */
  static fromServer(cells, twoD) {
    const out = new ChangedCells(twoD);
    for (const c of cells || []) out.push(c.cell[0] ?? 0, twoD ? c.cell[1] : -1, c.old, c.new);
    return out;
  }
}

/** Changed cells between two value arrays of the same shape (reading order, NaN equal to NaN); empty when
 * the shapes differ. */
export function changedCells(oldValues, newValues) {
  const twoD = Array.isArray(newValues) && Array.isArray(newValues[0]);
  const out = new ChangedCells(twoD);
  if (!Array.isArray(newValues) || !Array.isArray(oldValues) || oldValues.length !== newValues.length) return out;
  for (let j = 0; j < newValues.length; j += 1) {
    const ra = oldValues[j]; const rb = newValues[j];
    if (twoD) {
      if (!Array.isArray(ra) || ra.length !== rb.length) return new ChangedCells(twoD);
      for (let i = 0; i < rb.length; i += 1) if (differs(ra[i], rb[i])) out.push(j, i, ra[i], rb[i]);
    } else if (differs(ra, rb)) out.push(j, -1, ra, rb);
  }
  return out;
}

/** The rows of a virtualised list in view: [first, last) for a scroll position (with `extra` rows each side). */
export function listWindow(scrollTop, viewPx, count, rowPx = LIST_ROW_PX, extra = 6) {
  const first = Math.min(count, Math.max(0, Math.floor(scrollTop / rowPx) - extra));
  const last = Math.min(count, Math.ceil((scrollTop + viewPx) / rowPx) + extra);
  return [first, Math.max(first, last)];
}

/** new − old over the map as rows of numbers (null where the cell did not change), for the Δ heat map. */
export function deltaGrid(p, cells) {
  const z = p.values.map((row) => row.map(() => null));
  for (let k = 0; k < cells.length; k += 1) if (Number.isFinite(cells.d[k])) z[cells.iy[k]][cells.ix[k]] = cells.d[k];
  return z;
}

/**
 * The notes of a diff grid (key → {old, new}) over the changed cells of a table without one Map entry per
 * cell: value keys are looked up through an index of the grid (Int32Array), axis notes kept in a Map.
 */
export class CellNotes {
  constructor(p, cells, axisNotes = new Map()) {
    this.cells = cells;
    this.axis = axisNotes;
    this.nx = p.kind === 'map' ? p.x.length : 1;
    const n = p.kind === 'map' ? p.values.length * this.nx : (Array.isArray(p.values) ? p.values.length : 1);
    this.index = new Int32Array(n).fill(-1);
    for (let k = 0; k < cells.length; k += 1) this.index[cells.twoD ? cells.iy[k] * this.nx + cells.ix[k] : cells.iy[k]] = k;
    this.size = cells.length + axisNotes.size;
  }

  /** Position of a value key among the changed cells, or -1. */
  find(key) {
    if (key[0] !== 'v') return -1;
    const comma = key.indexOf(',');
    const flat = comma < 0 ? Number(key.slice(2) || 0) : Number(key.slice(2, comma)) * this.nx + Number(key.slice(comma + 1));
    const k = this.index[flat];
    return k === undefined ? -1 : k;
  }

  get(key) {
    if (key[0] !== 'v') return this.axis.get(key);
    const k = this.find(key);
    return k < 0 ? undefined : { old: this.cells.old[k], new: this.cells.new[k] };
  }

  has(key) { return key[0] === 'v' ? this.find(key) >= 0 : this.axis.has(key); }

  * keys() { yield* this.axis.keys(); for (let k = 0; k < this.cells.length; k += 1) yield this.cells.key(k); }

  axisKeys() { return this.axis.keys(); }

  /** Keys that can be the first change in reading order: the axis notes and the first changed cell. */
  candidates() { return [...this.axis.keys(), ...(this.cells.length ? [this.cells.key(0)] : [])]; }
}

const unitText = (u) => (u ? ` [${u}]` : '');

/** "12 cells changed · max |Δ| 0.5 · mean Δ +0.1 · Δ −0.2 … +0.5 [unit]" from the server's summary. */
export function summaryText(ch, unit) {
  const n = ch.cell_count ?? (ch.cells || []).length;
  const parts = [`${n.toLocaleString('en')} cell${n === 1 ? '' : 's'} changed`];
  const s = ch.delta;
  if (s && s.max_abs !== null && s.max_abs !== undefined) {
    const signed = (v) => `${v > 0 ? '+' : ''}${fmtNum(v, 4)}`;
    parts.push(`max |Δ| ${fmtNum(s.max_abs, 4)}`, `mean Δ ${signed(s.mean)}`, `Δ ${signed(s.min)} … ${signed(s.max)}${unitText(unit)}`);
  }
  return parts.join(' · ');
}

/**
 * The diff block body of a table parameter. `pOld`/`pNew` are the parameter in the two versions, `ch` the
 * server's ParameterChange; `extraNotes` (Map) adds the axis changes. Returns the element; `.grid` is the
 * diff grid host (its `.editor` the TableEditor), `.cells` the changed cells.
 */
export function tableDiff(pOld, pNew, ch, extraNotes = new Map()) {
  const t0 = performance.now();
  const cells = pOld ? changedCells(pOld.values, pNew.values) : ChangedCells.fromServer(ch.cells, pNew.kind === 'map');
  const notes = new CellNotes(pNew, cells, extraNotes);
  const box = el('div.tablediff', { 'data-testid': `diff-view-${pNew.name}`, 'data-cells': String(cells.length) });
  box.append(el('div.small.diff-summary', { 'data-testid': `diff-summary-${pNew.name}` }, summaryText(ch, pNew.unit)));
  const grid = diffGrid(pNew, notes);
  const jump = (key) => { if (grid.editor) grid.editor.jumpTo(key); };
  const side = el('div.diff-side');
  if (pNew.kind === 'map' && cells.length) {
    const plot = el('div.plot.diff-heat', { 'data-testid': `diff-heat-${pNew.name}` });
    side.append(plot);
    // drawn once the grid has painted (the grid's first window is drawn in the next animation frame): the
    // heat map needs plotly and a few hundred ms on a slow machine, the grid does not
    requestAnimationFrame(() => setTimeout(() => drawDeltaHeat(plot, pNew, cells, jump).then(() => {
      box.dataset.heatMs = (performance.now() - t0).toFixed(0);
    }), 0));
  }
  if (cells.length) side.append(cellList(pNew, cells, jump));
  box.append(side, grid);
  box.grid = grid;
  box.cells = cells;
  return box;
}

async function drawDeltaHeat(plot, p, cells, onPick) {
  const z = deltaGrid(p, cells);
  let m = 0;
  for (const d of cells.d) if (Number.isFinite(d)) m = Math.max(m, Math.abs(d));
  const ax = axisStyle();
  try {
    await react(plot, [{ type: 'heatmap', x: p.x, y: p.y, z, colorscale: DELTA_SCALE, zmin: -m || -1, zmax: m || 1, zsmooth: false,
      colorbar: { thickness: 10, title: { text: `Δ${unitText(p.unit)}`, side: 'right' } },
      hovertemplate: `${p.y_label || 'y'} %{y}<br>${p.x_label || 'x'} %{x}<br>Δ %{z}<extra></extra>` }],
    baseLayout({ title: { text: 'Δ = new − old (blank: unchanged)', font: { size: 11 } }, margin: { l: 50, r: 8, t: 24, b: 36 },
      xaxis: { ...ax, title: { text: `${p.x_label || 'x'}${unitText(p.unit_x)}` } }, yaxis: { ...ax, title: { text: `${p.y_label || 'y'}${unitText(p.unit_y)}` } } }));
    plot.on('plotly_click', (e) => {
      const pt = e && e.points && e.points[0];
      if (pt && pt.pointIndex) onPick(`v:${pt.pointIndex[0]},${pt.pointIndex[1]}`);
    });
  } catch (e) { console.warn('Δ heat map failed', e); }
}

/** A virtualised list of the changed cells (only the rows in view are in the DOM); a click jumps the grid. */
export function cellList(p, cells, onPick, { height = 236 } = {}) {
  const isMap = p.kind === 'map';
  const ax = (axis, i) => (axis && axis[i] !== undefined ? fmtNum(axis[i], 5) : String(i));
  const reading = { length: cells.length, at: (i) => i };  // list position → cell
  let order = reading;
  const sortSel = el('select.small', { 'aria-label': 'Order of the changed cells', 'data-testid': 'diff-list-order' },
    el('option', { value: 'read' }, 'reading order'), el('option', { value: 'abs' }, 'largest |Δ| first'));
  // [header, tooltip]: the axis label in the header, with its unit in the tooltip
  const cols = isMap ? [['#', 'position in the list'], [p.y_label || 'y', `${p.y_label || 'y'}${unitText(p.unit_y)}`], [p.x_label || 'x', `${p.x_label || 'x'}${unitText(p.unit_x)}`], ['old', `old${unitText(p.unit)}`], ['new', `new${unitText(p.unit)}`], ['Δ', `new − old${unitText(p.unit)}`]]
    : [['#', 'position in the list'], [p.x_label || 'index', `${p.x_label || 'index'}${unitText(p.unit_x)}`], ['old', `old${unitText(p.unit)}`], ['new', `new${unitText(p.unit)}`], ['Δ', `new − old${unitText(p.unit)}`]];
  const head = el('div.vrow.vhead', cols.map(([c, t]) => el('span', { title: t }, c)));
  const body = el('div.vbody', { style: { height: `${cells.length * LIST_ROW_PX}px` } });
  const scroller = el('div.vscroll', { style: { height: `${height}px` }, tabindex: '0', 'aria-label': `changed cells of ${p.name}` }, body);
  const row = (k, i) => {
    const c = cells.at(k);
    const pos = isMap ? [ax(p.y, c.cell[0]), ax(p.x, c.cell[1])] : [ax(p.x, c.cell[0])];
    const dcls = c.d > 0 ? 'span.dpos' : c.d < 0 ? 'span.dneg' : 'span.zero';  // the heat map's colours
    return el('div.vrow', { style: { top: `${i * LIST_ROW_PX}px` }, 'data-cell': c.key, title: `cell [${c.cell.join(', ')}]`, onclick: () => onPick(c.key) },
      el('span.muted', String(i + 1)), pos.map((t) => el('span', t)), el('span', fmtNum(c.old, 6)), el('span', fmtNum(c.new, 6)),
      el(dcls, Number.isFinite(c.d) ? `${c.d > 0 ? '+' : ''}${fmtNum(c.d, 4)}` : '–'));
  };
  let shown = null;
  const paint = () => {
    const [a, b] = listWindow(scroller.scrollTop, scroller.clientHeight || height, order.length);
    if (shown && shown[0] === a && shown[1] === b && shown[2] === order) return;
    shown = [a, b, order];
    clear(body);
    for (let i = a; i < b; i += 1) body.append(row(order.at(i), i));
  };
  scroller.addEventListener('scroll', paint, { passive: true });
  sortSel.addEventListener('change', () => {
    if (sortSel.value === 'abs') {
      const mag = Float64Array.from(cells.d, (d) => (Number.isFinite(d) ? Math.abs(d) : -1));
      const idx = Uint32Array.from({ length: cells.length }, (_, k) => k).sort((u, v) => mag[v] - mag[u] || u - v);
      order = { length: idx.length, at: (i) => idx[i] };
    } else order = reading;
    scroller.scrollTop = 0;
    paint();
  });
  const box = el(`div.vlist.cols${cols.length}`, { 'data-testid': 'diff-cell-list', 'data-count': String(cells.length) },
    el('div.toolbar.small', el('b', 'Changed cells'), el('span.muted', `${cells.length.toLocaleString('en')}`), el('span.spacer'), sortSel), head, scroller);
  requestAnimationFrame(paint);
  box.paint = paint;
  return box;
}
