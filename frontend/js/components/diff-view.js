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
 * Changed cells between two value arrays of the same shape, in reading order (row by row).
 * @returns {{key: string, cell: number[], old: *, new: *, d: number}[]} `d` = new − old (NaN if not numeric)
 */
export function changedCells(oldValues, newValues) {
  const out = [];
  const push = (cell, a, b) => {
    out.push({ key: `v:${cell.join(',')}`, cell, old: a, new: b,
      d: typeof a === 'number' && typeof b === 'number' ? b - a : NaN });
  };
  if (!Array.isArray(newValues) || !Array.isArray(oldValues) || oldValues.length !== newValues.length) return out;
  for (let j = 0; j < newValues.length; j += 1) {
    const ra = oldValues[j]; const rb = newValues[j];
    if (Array.isArray(rb)) {
      if (!Array.isArray(ra) || ra.length !== rb.length) return [];
      for (let i = 0; i < rb.length; i += 1) if (differs(ra[i], rb[i])) push([j, i], ra[i], rb[i]);
    } else if (differs(ra, rb)) push([j], ra, rb);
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
  for (const c of cells) if (Number.isFinite(c.d)) z[c.cell[0]][c.cell[1]] = c.d;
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
    cells.forEach((c, k) => { this.index[c.cell.length === 2 ? c.cell[0] * this.nx + c.cell[1] : c.cell[0] || 0] = k; });
    this.size = cells.length + axisNotes.size;
  }

  get(key) {
    if (key[0] !== 'v') return this.axis.get(key);
    const comma = key.indexOf(',');
    const flat = comma < 0 ? Number(key.slice(2) || 0) : Number(key.slice(2, comma)) * this.nx + Number(key.slice(comma + 1));
    const k = this.index[flat];
    return k === undefined || k < 0 ? undefined : this.cells[k];
  }

  has(key) { return this.get(key) !== undefined; }

  * keys() { yield* this.axis.keys(); for (const c of this.cells) yield c.key; }

  axisKeys() { return this.axis.keys(); }

  /** Keys that can be the first change in reading order: the axis notes and the first changed cell. */
  candidates() { return [...this.axis.keys(), ...(this.cells.length ? [this.cells[0].key] : [])]; }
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
  const cells = pOld ? changedCells(pOld.values, pNew.values) : (ch.cells || []).map((c) => (
    { key: `v:${(c.cell || []).join(',')}`, cell: c.cell || [], old: c.old, new: c.new, d: typeof c.new === 'number' && typeof c.old === 'number' ? c.new - c.old : NaN }));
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
  for (const c of cells) if (Number.isFinite(c.d)) m = Math.max(m, Math.abs(c.d));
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
  let order = cells;
  const sortSel = el('select.small', { 'aria-label': 'Order of the changed cells', 'data-testid': 'diff-list-order' },
    el('option', { value: 'read' }, 'reading order'), el('option', { value: 'abs' }, 'largest |Δ| first'));
  // [header, tooltip]: the axis label in the header, with its unit in the tooltip
  const cols = isMap ? [['#', 'position in the list'], [p.y_label || 'y', `${p.y_label || 'y'}${unitText(p.unit_y)}`], [p.x_label || 'x', `${p.x_label || 'x'}${unitText(p.unit_x)}`], ['old', `old${unitText(p.unit)}`], ['new', `new${unitText(p.unit)}`], ['Δ', `new − old${unitText(p.unit)}`]]
    : [['#', 'position in the list'], [p.x_label || 'index', `${p.x_label || 'index'}${unitText(p.unit_x)}`], ['old', `old${unitText(p.unit)}`], ['new', `new${unitText(p.unit)}`], ['Δ', `new − old${unitText(p.unit)}`]];
  const head = el('div.vrow.vhead', cols.map(([c, t]) => el('span', { title: t }, c)));
  const body = el('div.vbody', { style: { height: `${cells.length * LIST_ROW_PX}px` } });
  const scroller = el('div.vscroll', { style: { height: `${height}px` }, tabindex: '0', 'aria-label': `changed cells of ${p.name}` }, body);
  const row = (c, i) => {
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
    for (let i = a; i < b; i += 1) body.append(row(order[i], i));
  };
  scroller.addEventListener('scroll', paint, { passive: true });
  sortSel.addEventListener('change', () => {
    order = sortSel.value === 'abs'
      ? [...cells].sort((u, v) => (Number.isFinite(v.d) ? Math.abs(v.d) : -1) - (Number.isFinite(u.d) ? Math.abs(u.d) : -1))
      : cells;
    scroller.scrollTop = 0;
    paint();
  });
  const box = el(`div.vlist.cols${cols.length}`, { 'data-testid': 'diff-cell-list', 'data-count': String(cells.length) },
    el('div.toolbar.small', el('b', 'Changed cells'), el('span.muted', `${cells.length.toLocaleString('en')}`), el('span.spacer'), sortSel), head, scroller);
  requestAnimationFrame(paint);
  box.paint = paint;
  return box;
}
