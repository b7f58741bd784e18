// Unit tests of the table editor's pure grid model (node --test frontend/tests).
import test from 'node:test';
import assert from 'node:assert/strict';
import {
  parseNumber, parseTSV, gridShape, cellInfo, getCell, setCell, cellKey, keyToRC, problemKeys, changedKeys,
  localProblems, applyOp, pasteMatrix, copyBlock, moveCursor, windowRange, scrollToShow, cellLabel, selectionSummary,
  valueRange, roundSig, heatColor,
} from '../js/components/grid-model.js';

const curve = () => ({ name: 'SHFT_Up12_kmh', kind: 'curve', x: [0, 20, 50, 100], values: [10, 12, 15, 20], unit: 'km/h',
  x_label: 'pedal', unit_x: '%', min: 0, max: 90 });
const map = (ny = 3, nx = 4) => ({ name: 'M', kind: 'map', x: Array.from({ length: nx }, (_, i) => i * 10),
  y: Array.from({ length: ny }, (_, i) => 1000 + i * 500), values: Array.from({ length: ny }, (_, i) => Array.from({ length: nx }, (_, j) => i * 100 + j)),
  x_label: 'acc0', unit_x: 'm/s²', y_label: 'mass', unit_y: 'kg', unit: 'm/s²', min: -1000, max: 1000 });
const clone = (o) => JSON.parse(JSON.stringify(o));

test('parseNumber accepts engineering input and rejects text', () => {
  assert.equal(parseNumber('1,5'), 1.5);
  assert.equal(parseNumber(' -2.5e3 '), -2500);
  assert.equal(parseNumber('1 000'), 1000);
  assert.ok(Number.isNaN(parseNumber('abc')));
  assert.ok(Number.isNaN(parseNumber('')));
  assert.ok(Number.isNaN(parseNumber('1,000.5,3')));
});

test('parseTSV reads a spreadsheet block with CRLF and a trailing newline', () => {
  assert.deepEqual(parseTSV('1\t2,5\r\n3\t4\r\n'), [[1, 2.5], [3, 4]]);
  assert.ok(Number.isNaN(parseTSV('1\tx')[0][1]));
});

test('geometry and addressing of a map: axis row, axis column, values', () => {
  const p = map();
  assert.deepEqual(gridShape(p), { rows: 4, cols: 5 });
  assert.equal(cellInfo(p, 0, 0).type, 'corner');
  assert.deepEqual(cellInfo(p, 0, 2), { type: 'x', ix: 1 });
  assert.deepEqual(cellInfo(p, 2, 0), { type: 'y', iy: 1 });
  const v = cellInfo(p, 2, 3);
  assert.deepEqual(v.cell, [1, 2]);
  assert.equal(getCell(p, v), p.values[1][2]);
  assert.equal(cellKey(v), 'v:1,2');
  // keyToRC inverts cellKey ∘ cellInfo on every editable cell
  for (let r = 0; r < 4; r += 1) {
    for (let c = 0; c < 5; c += 1) {
      const k = cellKey(cellInfo(p, r, c));
      if (k) assert.deepEqual(keyToRC(p, k), { r, c });
    }
  }
  assert.equal(keyToRC(p, 'v:9,9'), null);
});

test('scalar and curve addressing', () => {
  const s = { name: 'S', kind: 'scalar', values: 3 };
  assert.deepEqual(gridShape(s), { rows: 1, cols: 2 });
  assert.equal(cellKey(cellInfo(s, 0, 1)), 'v:');
  setCell(s, cellInfo(s, 0, 1), 4);
  assert.equal(s.values, 4);
  const c = curve();
  assert.equal(cellKey(cellInfo(c, 1, 3)), 'v:2');
  assert.equal(cellKey(cellInfo(c, 0, 3)), 'x:2');
});

test('changedKeys names exactly the edited cells and breakpoints', () => {
  const base = map();
  const p = clone(base);
  assert.equal(changedKeys(p, base).size, 0);
  p.values[2][1] += 1;
  p.x[3] = 35;
  assert.deepEqual([...changedKeys(p, base)].sort(), ['v:2,1', 'x:3']);
});

test('localProblems flags limits, non-numbers and a non-increasing axis', () => {
  const p = curve();
  p.values[1] = 95;
  p.values[2] = NaN;
  p.x[2] = 20;
  const probs = localProblems(p);
  assert.match(probs.get('v:1'), /above the limit 90/);
  assert.equal(probs.get('v:2'), 'not a number');
  assert.match(probs.get('x:2'), /not strictly increasing/);
  assert.equal(probs.has('v:0'), false);
});

test('problemKeys: a cell, a whole axis, the whole parameter', () => {
  const p = map();
  assert.deepEqual(problemKeys(p, { cell: [1, 2] }), ['v:1,2']);
  assert.deepEqual(problemKeys(p, { axis: 'y', cell: null }), ['y:0', 'y:1', 'y:2']);
  assert.equal(problemKeys(p, { cell: null }).length, 12);
});

test('range operations: add, multiply, set, linear interpolation weighted by the axis', () => {
  const p = curve();
  const row = { r0: 1, c0: 1, r1: 1, c1: 4 };
  applyOp(p, { r0: 1, c0: 2, r1: 1, c1: 3 }, 'add', 1);
  assert.deepEqual(p.values, [10, 13, 16, 20]);
  applyOp(p, { r0: 1, c0: 1, r1: 1, c1: 1 }, 'mul', 1.1);
  assert.equal(p.values[0], 11);
  applyOp(p, row, 'interp');
  // linear in the pedal axis 0, 20, 50, 100 between 11 and 20
  p.values.forEach((v, i) => assert.ok(Math.abs(v - (11 + (9 * p.x[i]) / 100)) < 1e-9));
  applyOp(p, row, 'set', 5);
  assert.deepEqual(p.values, [5, 5, 5, 5]);
  assert.throws(() => applyOp(p, row, 'add', NaN), /number/);
});

test('bilinear interpolation of a map rectangle reproduces a bilinear surface', () => {
  const p = map(4, 5);
  const f = (x, y) => 2 * x + 0.01 * y + 0.001 * x * y;
  p.values = p.y.map((y) => p.x.map((x) => f(x, y) + 7)); // disturb, then keep the corners exact
  for (const [iy, ix] of [[0, 0], [0, 4], [3, 0], [3, 4]]) p.values[iy][ix] = f(p.x[ix], p.y[iy]);
  applyOp(p, { r0: 1, c0: 1, r1: 4, c1: 5 }, 'interp');
  p.values.forEach((row, iy) => row.forEach((v, ix) => assert.ok(Math.abs(v - f(p.x[ix], p.y[iy])) < 1e-6)));
  assert.throws(() => applyOp(p, { r0: 0, c0: 0, r1: 2, c1: 2 }, 'interp'), /value cells/);
});

test('paste writes a block at the selection, clips overflow, rejects text; copy gives it back', () => {
  const p = map();
  const res = pasteMatrix(p, { r0: 3, c0: 3, r1: 3, c1: 3 }, [[1, 2, 3], [4, 5, 6]]);
  assert.equal(res.clipped, true);
  assert.equal(p.values[2][2], 1);
  assert.equal(p.values[2][3], 2);
  assert.deepEqual(res.sel, { r0: 3, c0: 3, r1: 3, c1: 4 });
  assert.equal(copyBlock(p, res.sel), '1\t2');
  assert.throws(() => pasteMatrix(p, res.sel, [[1, NaN]]), /not a number/);
  // a single value fills the whole selection
  pasteMatrix(p, { r0: 1, c0: 1, r1: 2, c1: 2 }, [[9]]);
  assert.deepEqual([p.values[0][0], p.values[0][1], p.values[1][0], p.values[1][1]], [9, 9, 9, 9]);
});

test('cursor moves skip non-editable cells and stop at the edges', () => {
  const a = { name: 'A', kind: 'array', values: [1, 2, 3] };
  assert.deepEqual(moveCursor(a, { r: 1, c: 1 }, -1, 0), { r: 1, c: 1 }); // the index row is not editable
  assert.deepEqual(moveCursor(a, { r: 1, c: 3 }, 0, 1), { r: 1, c: 3 });
  const m = map();
  assert.deepEqual(moveCursor(m, { r: 1, c: 1 }, -1, 0), { r: 0, c: 1 }); // x axis breakpoints are editable
  assert.deepEqual(moveCursor(m, { r: 1, c: 1 }, 0, -1), { r: 1, c: 0 });
});

test('virtual window: whole cells, last cell fully visible at the end of the scroll range', () => {
  const n = 256; const cell = 24; const view = 500;
  const w0 = windowRange(0, view, cell, n);
  assert.equal(w0.first, 0);
  assert.ok(w0.count * cell >= view);
  // the sizer holds one spare cell beyond the last one (see windowRange)
  const maxScroll = (n + 1) * cell - view;
  const wEnd = windowRange(maxScroll, view, cell, n);
  assert.ok(wEnd.first + Math.floor(view / cell) >= n, 'the last row is within the full rows of the window');
  assert.equal(wEnd.first + wEnd.count <= n, true);
  // small table: the window is the whole table
  assert.deepEqual(windowRange(0, view, cell, 3), { first: 0, count: 3 });
  // scrollToShow brings a row below the window to the last full row, and leaves a visible one alone
  const off = scrollToShow(0, view, cell, 100);
  const w = windowRange(off, view, cell, n);
  assert.ok(100 >= w.first && 100 < w.first + Math.floor(view / cell));
  assert.equal(scrollToShow(off, view, cell, 100), off);
  assert.equal(scrollToShow(off, view, cell, 3), 3 * cell);
});

test('cells are named by their axis values', () => {
  const m = map();
  assert.equal(cellLabel(m, cellInfo(m, 2, 3)), 'at mass 1500 kg × acc0 20 m/s²');
  const c = curve();
  assert.equal(cellLabel(c, cellInfo(c, 1, 2)), 'at pedal 20 %');
  assert.match(cellLabel(c, cellInfo(c, 0, 2)), /pedal \[%\] breakpoint 1 \(20\)/);
});

test('selection summary, value range, rounding, heat colours', () => {
  const p = map();
  const s = selectionSummary(p, { r0: 1, c0: 1, r1: 2, c1: 2 });
  assert.deepEqual(s, { count: 4, min: 0, max: 101, mean: 50.5 });
  assert.deepEqual(valueRange(p), [0, 203]);
  assert.equal(roundSig(0.1 + 0.2), 0.3);
  assert.equal(heatColor(0), 'rgb(111,159,216)');
  assert.equal(heatColor(1), 'rgb(231,112,110)');
  assert.equal(heatColor(NaN), '#9aa4ae');
});
