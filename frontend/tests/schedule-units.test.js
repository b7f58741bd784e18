// Unit tests of the shift-schedule checks and the gradient units (node --test frontend/tests).
import test from 'node:test';
import assert from 'node:assert/strict';
import { checkSchedule, scheduleTable, interp, bandPolygon, hasSchedule } from '../js/schedule-model.js';
import { GRADE_UNITS, gradeConversions, isGradeUnit } from '../js/units.js';

const curve = (values, x = [0, 20, 40, 60, 80, 100]) => ({ kind: 'curve', x: [...x], values: [...values] });
const schedule = () => ({
  SHFT_Up12_kmh: curve([8, 9, 10, 12, 14, 16]),
  SHFT_Dn21_kmh: curve([4, 4.5, 5, 5.5, 6, 6.5]),
  SHFT_Up23_kmh: curve([20, 24, 28, 32, 36, 40]),
  SHFT_Dn32_kmh: curve([16, 19, 23, 27, 31, 35]),
});

test('interp is numpy.interp: linear inside, held outside', () => {
  assert.equal(interp([0, 10], [0, 100], 2.5), 25);
  assert.equal(interp([0, 10], [0, 100], -1), 0);
  assert.equal(interp([0, 10], [0, 100], 11), 100);
});

test('a sound schedule has no problem', () => {
  const s = schedule();
  assert.ok(hasSchedule(s));
  assert.deepEqual(checkSchedule(s, 2), []);
});

test('a downshift above its upshift is an order problem on the downshift cell', () => {
  const s = schedule();
  s.SHFT_Dn21_kmh.values[2] = 15; // above SHFT_Up12 = 10 at 40 %
  const probs = checkSchedule(s);
  assert.equal(probs.length, 1);
  assert.deepEqual([probs[0].parameter, probs[0].cell, probs[0].kind], ['SHFT_Dn21_kmh', [2], 'order']);
  assert.match(probs[0].message, /at pedal 40 % SHFT_Dn21_kmh = 15 is not below SHFT_Up12_kmh = 10/);
});

test('the upper line is checked at its own breakpoints when the lower line lacks them', () => {
  const s = schedule();
  s.SHFT_Up12_kmh = curve([8, 9, 4.6, 12], [0, 20, 30, 100]); // at 30 % the 2→1 line is 4.75
  const probs = checkSchedule(s);
  assert.ok(probs.some((p) => p.parameter === 'SHFT_Up12_kmh' && p.cell[0] === 2 && p.kind === 'order'), JSON.stringify(probs));
});

test('a band narrower than the minimum hysteresis is flagged, a wide one is not', () => {
  const s = schedule();
  s.SHFT_Dn32_kmh.values[1] = 23; // 2↔3 band at 20 %: 24 − 23 = 1 km/h
  const probs = checkSchedule(s, 2);
  assert.equal(probs.length, 1);
  assert.equal(probs[0].kind, 'hysteresis');
  assert.match(probs[0].message, /hysteresis 2↔3 at pedal 20 % is 1 km\/h/);
  assert.deepEqual(checkSchedule(s, 0.5), []);
});

test('the schedule table joins the breakpoints and gives each band', () => {
  const s = schedule();
  s.SHFT_Dn21_kmh = curve([4, 6], [0, 100]);
  const rows = scheduleTable(s);
  assert.deepEqual(rows.map((r) => r.pedal), [0, 20, 40, 60, 80, 100]);
  assert.equal(rows[1].values.SHFT_Dn21_kmh, null);
  assert.equal(rows[5].index.SHFT_Dn21_kmh, 1);
  assert.ok(Math.abs(rows[1].hysteresis['1↔2'] - (9 - 4.4)) < 1e-12);
  const band = bandPolygon(s, 'SHFT_Dn21_kmh', 'SHFT_Up12_kmh');
  assert.equal(band.x.length, 12);
  assert.equal(band.y[0], 4);
  assert.equal(band.y[11], 8);
});

test('gradient units: % is 100·tan α, degrees are asin, both round trip', () => {
  const s = Math.sin(10 * Math.PI / 180);
  assert.ok(Math.abs(GRADE_UNITS.deg.to(s) - 10) < 1e-12);
  assert.ok(Math.abs(GRADE_UNITS.pct.to(s) - 100 * Math.tan(10 * Math.PI / 180)) < 1e-12);
  for (const u of Object.values(GRADE_UNITS)) assert.ok(Math.abs(u.from(u.to(0.123)) - 0.123) < 1e-12);
  assert.ok(isGradeUnit('sin') && isGradeUnit('sin α') && !isGradeUnit('sin/s') && !isGradeUnit('km/h'));
  const p = { unit: 'km/h', unit_x: 'kg', unit_y: 'sin' };
  assert.deepEqual(Object.keys(gradeConversions(p, 'deg')), ['y']);
  assert.deepEqual(gradeConversions(p, 'sin'), {});
});
