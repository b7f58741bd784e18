// Unit tests of the pure parts of the diff view (components/diff-view.js) and of the Canvas 2D 3-D view
// (components/surface3d.js): changed cells, the notes index, the list window, decimation, ticks, projection.
import test from 'node:test';
import assert from 'node:assert/strict';
import { changedCells, ChangedCells, CellNotes, listWindow, deltaGrid, summaryText, LIST_ROW_PX } from '../js/components/diff-view.js';
import { every, niceTicks, project, heatRgb, DEFAULT_VIEW } from '../js/components/surface3d.js';

const map = (values) => ({ name: 'M', kind: 'map', x: values[0].map((_, i) => i * 10), y: values.map((_, j) => j), values });

const all = (cells) => Array.from({ length: cells.length }, (_, k) => cells.at(k));

test('changedCells lists the changed cells of a map in reading order, NaN equal to NaN', () => {
  const a = [[1, 2, NaN], [4, 5, 6]];
  const b = [[1, 2.5, NaN], [3, 5, 6.25]];
  const c = all(changedCells(a, b));
  assert.deepEqual(c.map((x) => x.key), ['v:0,1', 'v:1,0', 'v:1,2']);
  assert.deepEqual(c.map((x) => x.d), [0.5, -1, 0.25]);
  assert.deepEqual(c[1], { key: 'v:1,0', cell: [1, 0], old: 4, new: 3, d: -1 });
});

test('changedCells of a curve, of a number that became NaN, and of shapes that differ', () => {
  const c = all(changedCells([1, 2, 3], [1, NaN, 4]));
  assert.deepEqual(c.map((x) => x.key), ['v:1', 'v:2']);
  assert.deepEqual(c[1].cell, [2]);
  assert.ok(Number.isNaN(c[0].d));
  assert.equal(changedCells([1, 2], [1, 2, 3]).length, 0);
  assert.equal(changedCells([[1, 2]], [[1, 2, 3]]).length, 0);
});

test('ChangedCells.fromServer reads the cells of a ParameterChange', () => {
  const c = ChangedCells.fromServer([{ cell: [2, 3], old: 1, new: 1.5 }], true);
  assert.deepEqual(c.at(0), { key: 'v:2,3', cell: [2, 3], old: 1, new: 1.5, d: 0.5 });
});

test('CellNotes answers get/has for value and axis keys without a Map entry per cell', () => {
  const a = [[0, 0, 0], [0, 0, 0]];
  const b = [[0, 1, 0], [0, 0, 2]];
  const p = map(b);
  const cells = changedCells(a, b);
  const notes = new CellNotes(p, cells, new Map([['x:2', { old: 20, new: 25 }]]));
  assert.equal(notes.size, 3);
  assert.deepEqual(notes.get('v:0,1'), { old: 0, new: 1 });
  assert.equal(notes.get('v:1,2').new, 2);
  assert.equal(notes.get('v:1,1'), undefined);
  assert.equal(notes.has('v:0,0'), false);
  assert.equal(notes.has('v:1,2'), true);
  assert.equal(notes.has('x:2'), true);
  assert.equal(notes.get('x:2').new, 25);
  assert.deepEqual([...notes.keys()], ['x:2', 'v:0,1', 'v:1,2']);
  assert.deepEqual(notes.candidates(), ['x:2', 'v:0,1']);
  const curve = { kind: 'curve', x: [0, 1, 2], values: [1, 5, 3] };
  const cn = new CellNotes(curve, changedCells([1, 2, 3], curve.values));
  assert.equal(cn.get('v:1').new, 5);
  assert.equal(cn.get('v:0'), undefined);
});

test('listWindow keeps the rows in view and a few beside them, within the list', () => {
  assert.deepEqual(listWindow(0, 220, 65536), [0, 10 + 6]);
  const [a, b] = listWindow(1000 * LIST_ROW_PX, 220, 65536);
  assert.ok(a <= 1000 && b >= 1010 && b - a < 40);
  assert.deepEqual(listWindow(1e9, 220, 50), [50, 50]);
  assert.deepEqual(listWindow(0, 220, 3), [0, 3]);
});

test('deltaGrid holds new − old where a cell changed and null elsewhere', () => {
  const a = [[1, 2], [3, 4]];
  const b = [[1, 2.5], [2, 4]];
  assert.deepEqual(deltaGrid(map(b), changedCells(a, b)), [[null, 0.5], [-1, null]]);
});

test('summaryText names the count and the summary of all changed cells', () => {
  const t = summaryText({ cell_count: 65536, cells: [], delta: { count: 65536, max_abs: 0.01, mean: 0.01, min: 0.01, max: 0.01 } }, 'm/s^2');
  assert.equal(t, '65,536 cells changed · max |Δ| 0.01 · mean Δ +0.01 · Δ +0.01 … +0.01 [m/s^2]');
  assert.equal(summaryText({ cells: [{ cell: [], old: true, new: false }], delta: null }), '1 cell changed');
});

test('every keeps the first and the last breakpoint and at most n of them', () => {
  const e = every(256, 64);
  assert.equal(e.idx[0], 0);
  assert.equal(e.idx[e.idx.length - 1], 255);
  assert.ok(e.idx.length <= 64);
  assert.equal(e.step, 5);
  assert.deepEqual(every(9, 64).idx, [0, 1, 2, 3, 4, 5, 6, 7, 8]);
  assert.deepEqual(every(1, 64).idx, [0]);
});

test('niceTicks are round numbers covering the range', () => {
  assert.deepEqual(niceTicks(0, 10, 5), [0, 2.5, 5, 7.5, 10]);
  const t = niceTicks(6800, 23000, 5);
  assert.ok(t.every((v) => v >= 6800 && v <= 23000 && v % 1000 === 0));
  assert.deepEqual(niceTicks(3, 3), [3]);
});

test('project: a turn about z keeps the height, the far corner is deeper, the top is higher', () => {
  const v = DEFAULT_VIEW;
  const [, yLow] = project(0, 0, -0.7, v);
  const [, yHigh] = project(0, 0, 0.7, v);
  assert.ok(yHigh > yLow);
  const depths = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([x, y]) => project(x, y, 0, v)[2]);
  assert.ok(Math.max(...depths) > 0 && Math.min(...depths) < 0);
  // orthographic: lengths along z do not depend on the azimuth
  const a = project(0.3, 0.2, 0.5, { az: 0.4, el: 0.5 })[1] - project(0.3, 0.2, -0.5, { az: 0.4, el: 0.5 })[1];
  const b = project(0.3, 0.2, 0.5, { az: 1.9, el: 0.5 })[1] - project(0.3, 0.2, -0.5, { az: 1.9, el: 0.5 })[1];
  assert.ok(Math.abs(a - b) < 1e-12);
});

test('heatRgb runs from the scale\'s blue to its red', () => {
  assert.deepEqual(heatRgb(0).map(Math.round), [0x31, 0x36, 0x95]);
  assert.deepEqual(heatRgb(1).map(Math.round), [0xd7, 0x30, 0x27]);
  const mid = heatRgb(0.5).map(Math.round);
  assert.deepEqual(mid, [0xab, 0xd9, 0xe9]);
});
