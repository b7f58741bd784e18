// Unit tests of the browser's Mamdani evaluator (frontend/js/fuzzy.js), node --test frontend/tests.
// The cross-check against the server's compiled map is tests/frontend/test_js_units.py.
import test from 'node:test';
import assert from 'node:assert/strict';
import { trimf, memberships, universe, compile, surface, checkVariable } from '../js/fuzzy.js';

const tri = (name, a, b, c) => ({ name, a, b, c });
const system = (rules) => ({
  mass: { name: 'mass', universe: [0, 10], sets: [tri('L', 0, 0, 5), tri('H', 5, 10, 10)] },
  grade: { name: 'grade', universe: [0, 1], sets: [tri('F', 0, 0, 0.5), tri('S', 0.5, 1, 1)] },
  offset: { name: 'offset', universe: [0, 10], sets: [tri('Z', 0, 0, 4), tri('M', 3, 5, 7), tri('B', 6, 10, 10)] },
  output_resolution: 0.01,
  rules,
});

test('trimf: triangle, shoulders, outside', () => {
  assert.equal(trimf(5, 0, 5, 10), 1);
  assert.equal(trimf(2.5, 0, 5, 10), 0.5);
  assert.equal(trimf(7.5, 0, 5, 10), 0.5);
  assert.equal(trimf(-1, 0, 5, 10), 0);
  assert.equal(trimf(0, 0, 0, 5), 1); // left shoulder
  assert.equal(trimf(10, 5, 10, 10), 1); // right shoulder
});

test('memberships clamp the input to the universe', () => {
  const v = { universe: [0, 10], sets: [tri('L', 0, 0, 5), tri('H', 5, 10, 10)] };
  assert.deepEqual(memberships(v, -3), [1, 0]);
  assert.deepEqual(memberships(v, 99), [0, 1]);
  assert.deepEqual(memberships(v, 2.5), [0.5, 0]);
});

test('output universe sampled as numpy.linspace at the resolution', () => {
  const z = universe({ universe: [0, 10] }, 0.5);
  assert.equal(z.length, 21);
  assert.equal(z[0], 0);
  assert.equal(z[20], 10);
});

test('one fully fired rule gives the centroid of its output set', () => {
  // rules[grade][mass]: only F × L → M (symmetric triangle 3..5..7, centroid 5)
  const f = compile(system([['M', null], [null, null]]));
  assert.ok(Math.abs(f(0, 0) - 5) < 1e-9);
  // nothing fires at (H, S): 0, as the server
  assert.equal(f(10, 1), 0);
});

test('clipping: a half-fired rule has the centroid of the clipped set', () => {
  const f = compile(system([['B', null], [null, null]]));
  // mass 2.5 → L = 0.5; B = trimf(6, 10, 10) clipped at 0.5: a trapezoid 6..8..10 with a flat top
  const z = universe({ universe: [0, 10] }, 0.01);
  let num = 0; let den = 0;
  for (const v of z) { const mu = Math.min(0.5, trimf(v, 6, 10, 10)); num += v * mu; den += mu; }
  assert.ok(Math.abs(f(2.5, 0) - num / den) < 1e-9);
});

test('max aggregation: two rules firing different sets move the centroid between them', () => {
  const fz = system([['Z', 'B'], [null, null]]);
  fz.mass.sets = [tri('L', 0, 0, 7), tri('H', 3, 10, 10)]; // overlapping: both fire at 5
  const f = compile(fz);
  const lowMass = f(0, 0); const highMass = f(10, 0); const mid = f(5, 0);
  assert.ok(lowMass < mid && mid < highMass, `${lowMass} < ${mid} < ${highMass}`);
  const s = surface(fz, [0, 5, 10], [0, 1]);
  assert.equal(s.length, 2);
  assert.equal(s[0].length, 3);
  assert.equal(s[0][1], mid);
});

test('checkVariable names broken sets', () => {
  const bad = { name: 'mass', universe: [0, 10], sets: [tri('L', 3, 1, 5), tri('X', 20, 30, 40)] };
  const msgs = checkVariable(bad);
  assert.ok(msgs.some((m) => m.includes('mass.L') && m.includes('a ≤ b ≤ c')));
  assert.ok(msgs.some((m) => m.includes('mass.X') && m.includes('outside')));
  assert.deepEqual(checkVariable(system([]).mass), []);
});

import { fuzzyDiff } from '../js/fuzzy.js';

test('fuzzyDiff lists changed sets (old → new breakpoints), added/removed sets and changed rules', () => {
  const a = system([['M', 'Z'], ['B', 'M']]);
  const b = JSON.parse(JSON.stringify(a));
  b.mass.sets[1].a = 4;
  b.offset.sets.push(tri('XB', 8, 10, 10));
  b.grade.sets = b.grade.sets.filter((s) => s.name !== 'S').concat([tri('Steep', 0.5, 1, 1)]);
  b.rules[1][0] = 'XB';
  b.output_resolution = 0.02;
  const d = fuzzyDiff(a, b);
  assert.deepEqual(d.sets.find((s) => s.variable === 'mass'), { variable: 'mass', set: 'H', old: { a: 5, b: 10, c: 10 }, new: { a: 4, b: 10, c: 10 } });
  assert.deepEqual(d.sets.find((s) => s.set === 'XB').old, null);
  assert.ok(d.sets.some((s) => s.set === 'S' && s.new === null));
  assert.ok(d.sets.some((s) => s.set === 'Steep' && s.old === null));
  assert.deepEqual(d.rules, [{ cell: [1, 0], grade: 'Steep', mass: 'L', old: 'B', new: 'XB' }]);
  assert.deepEqual(d.resolution, { old: 0.01, new: 0.02 });
  assert.deepEqual(fuzzyDiff(a, JSON.parse(JSON.stringify(a))), { sets: [], universes: [], rules: [], resolution: null });
});
