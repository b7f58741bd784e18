// Unit tests of the estimate helpers of the compare view: the ±2σ band polygon, the "not yet known" spans
// and the window each estimation metric counts over.
import test from 'node:test';
import assert from 'node:assert/strict';
import { knownAt, unknownSpans, bandPolygon, metricWindow, firstKnownS, lastKnownS, spanLabel, estimateOf, fadeColor, K_SIGMA } from '../js/components/estimate-band.js';

const T = Array.from({ length: 12 }, (_, i) => i * 0.5);

test('unknown spans cover the gaps of the line: from the last known sample before to the first after', () => {
  // unknown at the start (0..2), at a stop (6..7) and at the very end (11)
  const est = [null, null, null, 10, 11, 12, null, NaN, 13, 14, 15, null];
  const spans = unknownSpans(T, est);
  assert.deepEqual(spans.map((s) => [s.i0, s.i1]), [[0, 2], [6, 7], [11, 11]]);
  assert.deepEqual(spans.map((s) => [s.x0_s, s.x1_s]), [[0, 1.5], [2.5, 4], [5, 5.5]]);
});

test('the validity flag rules where it says not known, even beside a number', () => {
  const est = [5, 5, 5, 5, 5, 5];
  const valid = [0, 0, 1, 1, 0, 1];
  assert.equal(knownAt(est, valid, 1), false);
  assert.equal(knownAt(est, valid, 2), true);
  assert.equal(knownAt([null], [1], 0), false);
  assert.deepEqual(unknownSpans(T.slice(0, 6), est, valid).map((s) => [s.i0, s.i1]), [[0, 1], [4, 4]]);
  assert.deepEqual(unknownSpans(T.slice(0, 6), est, [1, 1, 1, 1, 1, 1]), []);
  assert.equal(firstKnownS(T, est, valid), 1.0);
  assert.equal(firstKnownS(T, [null, null], null), null);
  assert.equal(lastKnownS(T.slice(0, 6), est, valid), 2.5);
  assert.equal(lastKnownS(T, [null, null], null), null);
});

test('the band is estimate ± 2σ, one closed polygon per known stretch', () => {
  const est = [null, 100, 102, 104, null, 110, 111];
  const std = [null, 1, 2, 3, null, 0.5, 0.5];
  const { x, y } = bandPolygon(T.slice(0, 7), est, std);
  // stretch 1: upper forwards, lower backwards; null; stretch 2
  assert.deepEqual(x, [0.5, 1, 1.5, 1.5, 1, 0.5, null, 2.5, 3, 3, 2.5]);
  assert.deepEqual(y, [102, 106, 110, 98, 98, 98, null, 111, 112, 110, 109]);
  assert.equal(K_SIGMA, 2);
});

test('a long band is reduced to buckets that keep its widest extent', () => {
  const n = 10000;
  const t = Array.from({ length: n }, (_, i) => i * 0.01);
  const est = t.map((v) => 1000 + Math.sin(v));
  const std = t.map((_, i) => (i === 5003 ? 50 : 10)); // one wide sample
  const { x, y } = bandPolygon(t, est, std, { maxPoints: 500 });
  assert.equal(x.length, 1000);
  const upper = y.slice(0, 500);
  const lower = y.slice(500);
  assert.ok(Math.max(...upper) >= est[5003] + 100 - 1e-9);
  assert.ok(Math.min(...lower) <= est[5003] - 100 + 1e-9);
  // every sample's band lies inside the drawn one (the bucket holding it)
  for (let i = 0; i < n; i += 97) {
    const j = Math.min(499, Math.floor((i * 500) / n));
    assert.ok(upper[j] >= est[i] + 2 * std[i] - 1e-9 && lower[499 - j] <= est[i] - 2 * std[i] + 1e-9, `sample ${i}`);
  }
  assert.equal(x[499], t[n - 1]);
  assert.equal(x[0], 0);
});

test('estimation metrics name their window and its start in the run', () => {
  const summary = {
    metrics: { mass_convergence_time_s: 4.85, mass_valid_from_s: 4.84, mass_converged_flag_s: null },
    metric_windows: {
      grade_error_model_max_sin: 'largest |model gradient error| over published samples after mass convergence',
      grade_error_published_max_sin: 'largest |gradient error| over all published samples (what the plot shows)',
      mass_error_published_max_pct: 'largest |mass error| over all published samples (mass_est_valid = 1)',
      mass_valid_from_s: 'first time the estimator publishes a mass (mass_est_valid = 1)',
      mass_error_final_pct: 'signed mass error of the last published sample',
      grade_error_model_max_after_flag_sin: "largest |model gradient error| over published samples after the estimator's own convergence flag",
    },
  };
  const conv = metricWindow('grade_error_model_max_sin', summary);
  assert.equal(conv.kind, 'converged');
  assert.equal(conv.from_s, 4.85);
  assert.equal(conv.note, 'from 4.85 s');
  const pub = metricWindow('grade_error_published_max_sin', summary, { gradeValidFromS: 5.1 });
  assert.deepEqual([pub.kind, pub.from_s, pub.note], ['published', 5.1, 'from 5.1 s']);
  assert.equal(metricWindow('mass_error_published_max_pct', summary).from_s, 4.84);
  assert.equal(metricWindow('mass_valid_from_s', summary).kind, 'other');
  assert.deepEqual(metricWindow('mass_error_final_pct', summary, { massLastKnownS: 59.99 }).note, 'at 59.99 s');
  assert.equal(metricWindow('grade_error_model_max_after_flag_sin', summary).note, 'no convergence flag');
  assert.equal(metricWindow('shift_count', summary), null);
  assert.equal(metricWindow('grade_error_model_max_sin', { metric_windows: summary.metric_windows, metrics: {} }).note, 'mass never within ±2 %');
});

test('estimate columns and colours', () => {
  assert.equal(estimateOf('mass_est_std_kg').est, 'mass_est_kg');
  assert.equal(estimateOf('grade_sin_est').valid, 'grade_sin_est_valid');
  assert.equal(estimateOf('mass_kg'), undefined);
  assert.equal(fadeColor('#4fa3ff', 0.2), 'rgba(79,163,255,0.2)');
  assert.equal(fadeColor('#fff', 0.5), 'rgba(255,255,255,0.5)');
  assert.equal(fadeColor('red', 0.5), 'red');
});

test('a span label is the longest text that fits in the visible part, centred there', () => {
  const texts = ['mass not yet known · #1', 'mass not yet known', 'not yet known', '?'];
  // 0..4.8 s on 60 s over 900 px (15 px/s): 72 px, room 64 px → 'not yet known' (78 px) does not fit
  assert.deepEqual(spanLabel(0, 4.8, 0, 60, 15, texts), { text: '?', x: 2.4 });
  // zoomed on 0..20 s (45 px/s): 216 px → the full text (138 px)
  assert.equal(spanLabel(0, 4.8, 0, 20, 45, texts).text, 'mass not yet known · #1');
  // partly out of view: centred on what shows
  assert.deepEqual(spanLabel(10, 40, 30, 60, 15, texts), { text: 'mass not yet known · #1', x: 35 });
  assert.equal(spanLabel(10, 20, 30, 60, 15, texts).text, '');
});

test('after a zoom the band is made from the visible samples only, one beyond either end', () => {
  const t = Array.from({ length: 100 }, (_, i) => i * 0.1);
  const est = t.map(() => 10);
  const std = t.map((_, i) => i / 100);
  const { x, y } = bandPolygon(t, est, std, { range: [2.05, 3.0] });
  // samples 2.0 .. 3.1 (one outside on each side)
  assert.deepEqual(x.slice(0, 12).map((v) => Math.round(v * 10)), [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31]);
  assert.equal(x.length, 24);
  assert.ok(Math.abs(y[0] - (10 + 2 * 0.2)) < 1e-12 && Math.abs(y[23] - (10 - 2 * 0.2)) < 1e-12);
});
