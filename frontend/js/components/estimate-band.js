// What the estimators know, for the compare view (issue 10, item 3): the published estimate with a ±2σ
// band from its 1σ column, the stretches where it is not yet known (NaN in the trace, validity flag 0),
// and the window each estimation metric counts over. Pure functions of the trace arrays (no DOM, no
// plotly), so that node's test runner checks them (frontend/tests/estimate-band.test.js).

/** Band width in standard deviations (the band drawn is estimate ± K_SIGMA · σ). */
export const K_SIGMA = 2;

/**
 * The published estimates the compare view draws with a band: panel id, estimate column, its 1σ column,
 * its validity flag (1 when known) and the word for "… not yet known".
 */
export const ESTIMATES = [
  { panel: 'mass', est: 'mass_est_kg', std: 'mass_est_std_kg', valid: 'mass_est_valid', what: 'mass', digits: 5 },
  { panel: 'grade', est: 'grade_sin_est', std: 'grade_sin_est_std', valid: 'grade_sin_est_valid', what: 'gradient', digits: 3 },
];

/** The estimate definition whose estimate or 1σ column is `col` (undefined for other signals). */
export function estimateOf(col) {
  return ESTIMATES.find((e) => e.est === col || e.std === col);
}

const finite = (v) => typeof v === 'number' && Number.isFinite(v);

/**
 * Whether sample `i` of an estimate is known: its validity flag is 1 (where the trace has one) and the
 * value is a finite number (the API sends NaN as null).
 *
 * @param {Array<number|null>} est estimate values
 * @param {Array<number|null>|undefined} valid validity flags (0/1), optional
 * @param {number} i sample index
 */
export function knownAt(est, valid, i) {
  if (!est || !finite(est[i])) return false;
  if (valid && valid.length > i) return finite(valid[i]) && valid[i] > 0.5;
  return true;
}

/**
 * The stretches where an estimate is not yet known, as sample indices and times.
 *
 * Each span is `{i0, i1, x0_s, x1_s}`: samples `i0..i1` (inclusive) are unknown; on the time axis the span
 * runs from the last known sample before it (or the first sample) to the first known sample after it (or
 * the last sample), i.e. exactly over the gap the estimate's line leaves.
 *
 * @param {number[]} t_s sample times, s (ascending)
 * @param {Array<number|null>} est estimate values (null/NaN while not known)
 * @param {Array<number|null>} [valid] validity flags (0/1)
 * @returns {{i0: number, i1: number, x0_s: number, x1_s: number}[]}
 */
export function unknownSpans(t_s, est, valid) {
  const spans = [];
  const n = Math.min(t_s.length, est ? est.length : 0);
  let i = 0;
  while (i < n) {
    if (knownAt(est, valid, i)) { i += 1; continue; }
    const i0 = i;
    while (i < n && !knownAt(est, valid, i)) i += 1;
    const i1 = i - 1;
    spans.push({ i0, i1, x0_s: t_s[i0 > 0 ? i0 - 1 : 0], x1_s: t_s[i1 + 1 < n ? i1 + 1 : n - 1] });
  }
  return spans;
}

/**
 * The ±kσ band of an estimate as one closed polygon per known stretch (plotly `fill: 'toself'` fills each
 * segment between null separators on its own): upper edge forwards, lower edge backwards.
 *
 * Long stretches are reduced to at most `maxPoints` points per edge by buckets whose upper edge is the
 * largest upper value and whose lower edge the smallest lower value in the bucket (the band drawn never
 * hides a wider sample).
 *
 * @param {number[]} t_s sample times, s
 * @param {Array<number|null>} est estimate values
 * @param {Array<number|null>} std 1σ of the estimate, same unit
 * @param {{k?: number, valid?: Array<number|null>, maxPoints?: number, range?: number[]}} [opts] `range`: only the
 *   samples within [range[0], range[1]] s and one on either side (the visible part after a zoom)
 * @returns {{x: Array<number|null>, y: Array<number|null>, points: number}} polygon vertices (null between stretches)
 */
export function bandPolygon(t_s, est, std, { k = K_SIGMA, valid, maxPoints = 20000, range = null } = {}) {
  const x = [];
  const y = [];
  let n = Math.min(t_s.length, est ? est.length : 0, std ? std.length : 0);
  const ok = (i) => knownAt(est, valid, i) && finite(std[i]) && std[i] >= 0;
  let i = 0;
  if (range) {
    while (i < n - 1 && t_s[i + 1] < range[0]) i += 1;
    let e = n - 1;
    while (e > i && t_s[e - 1] > range[1]) e -= 1;
    n = e + 1;
  }
  let stretches = 0;
  const counted = [];
  while (i < n) {
    if (!ok(i)) { i += 1; continue; }
    const a = i;
    while (i < n && ok(i)) i += 1;
    counted.push([a, i - 1]);
  }
  const total = counted.reduce((s, [a, b]) => s + b - a + 1, 0);
  for (const [a, b] of counted) {
    const len = b - a + 1;
    // buckets: this stretch's share of maxPoints, at least 2 points (a single sample draws nothing)
    const nb = total <= maxPoints ? len : Math.max(2, Math.min(len, Math.round((maxPoints * len) / total)));
    const tx = []; const up = []; const lo = [];
    for (let j = 0; j < nb; j += 1) {
      const s = a + Math.floor((j * len) / nb);
      const e = a + Math.floor(((j + 1) * len) / nb) - 1;
      let u = -Infinity; let l = Infinity;
      for (let q = s; q <= e; q += 1) {
        const w = k * std[q];
        if (est[q] + w > u) u = est[q] + w;
        if (est[q] - w < l) l = est[q] - w;
      }
      // bucket time: its first sample, and the stretch's last sample for the last bucket (the band ends where the line ends)
      tx.push(j === nb - 1 && nb > 1 ? t_s[b] : t_s[s]); up.push(u); lo.push(l);
    }
    if (stretches) { x.push(null); y.push(null); }
    for (let j = 0; j < tx.length; j += 1) { x.push(tx[j]); y.push(up[j]); }
    for (let j = tx.length - 1; j >= 0; j -= 1) { x.push(tx[j]); y.push(lo[j]); }
    stretches += 1;
  }
  return { x, y, points: x.length - Math.max(0, stretches - 1) };
}

/**
 * The window an estimation metric counts over, for the metrics table: the run summary's description
 * (`summary.metric_windows[metric]`) and, where the window has a start the plot shows, that time.
 *
 * @param {string} metric metric name, e.g. `grade_error_model_max_sin`
 * @param {object} summary a run's summary (`metrics`, `metric_windows`)
 * @param {{gradeValidFromS?: number|null, massLastKnownS?: number|null}} [extra] from the run's trace: the first
 *   published gradient sample and the last published mass sample, s
 * @returns {{text: string, from_s: number|null, kind: 'converged'|'published'|'flag'|'last'|'other', note: string}|null}
 *   null when the summary names no window for the metric; `from_s` is the window's start (for 'last': the
 *   sample's time)
 */
export function metricWindow(metric, summary, { gradeValidFromS = null, massLastKnownS = null } = {}) {
  const windows = (summary && summary.metric_windows) || {};
  const text = windows[metric];
  if (typeof text !== 'string') return null;
  const m = (summary && summary.metrics) || {};
  const num = (v) => (finite(v) ? v : null);
  let kind = 'other';
  let from = null;
  if (/last published sample/.test(text)) { kind = 'last'; from = num(massLastKnownS); }
  else if (/convergence flag/.test(text)) { kind = 'flag'; from = num(m.mass_converged_flag_s); }
  else if (/after (mass )?convergence/.test(text)) { kind = 'converged'; from = num(m.mass_convergence_time_s); }
  else if (/published/.test(text) && !/^first time/.test(text)) {
    kind = 'published';
    from = /^grade/.test(metric) ? num(gradeValidFromS) : num(m.mass_valid_from_s);
  }
  const t = (v) => `${Number(v.toPrecision(4))} s`;
  let note = '';
  if (kind === 'converged') note = from === null ? 'mass never within ±2 %' : `from ${t(from)}`;
  else if (kind === 'flag') note = from === null ? 'no convergence flag' : `from ${t(from)}`;
  else if (kind === 'published') note = from === null ? 'nothing published' : `from ${t(from)}`;
  else if (kind === 'last') note = from === null ? 'nothing published' : `at ${t(from)}`;
  return { text, from_s: from, kind, note };
}

/** Time of the first known sample of an estimate (null: never known). */
export function firstKnownS(t_s, est, valid) {
  const n = Math.min(t_s.length, est ? est.length : 0);
  for (let i = 0; i < n; i += 1) if (knownAt(est, valid, i)) return t_s[i];
  return null;
}

/** Time of the last known sample of an estimate (null: never known). */
export function lastKnownS(t_s, est, valid) {
  const n = Math.min(t_s.length, est ? est.length : 0);
  for (let i = n - 1; i >= 0; i -= 1) if (knownAt(est, valid, i)) return t_s[i];
  return null;
}

/** `#rrggbb` (or `#rgb`) as `rgba(r,g,b,alpha)`; other colour strings are returned unchanged. */
export function fadeColor(color, alpha) {
  const m = /^#([0-9a-f]{3}|[0-9a-f]{6})$/i.exec(String(color || ''));
  if (!m) return color;
  const h = m[1].length === 3 ? m[1].replace(/./g, (c) => c + c) : m[1];
  const [r, g, b] = [0, 2, 4].map((i) => parseInt(h.slice(i, i + 2), 16));
  return `rgba(${r},${g},${b},${alpha})`;
}

/**
 * The label of a "not yet known" span for the visible time range: the longest of `texts` that fits in the
 * visible part of the span (about 6 px a character at 10 px, 8 px of margin), centred on that part;
 * `text` '' when the span is out of view.
 *
 * @param {number} x0_s span start, s
 * @param {number} x1_s span end, s
 * @param {number} r0_s visible range start, s
 * @param {number} r1_s visible range end, s
 * @param {number} pxPerS pixels per second of the time axis
 * @param {string[]} texts candidate texts, longest first (the last one is used when none fits, e.g. '?')
 * @returns {{text: string, x: number}}
 */
export function spanLabel(x0_s, x1_s, r0_s, r1_s, pxPerS, texts) {
  const a = Math.max(x0_s, r0_s);
  const b = Math.min(x1_s, r1_s);
  if (!(b > a)) return { text: '', x: (x0_s + x1_s) / 2 };
  const room = (b - a) * pxPerS - 8;
  const text = texts.find((x) => x.length * 6 <= room) || texts[texts.length - 1];
  return { text, x: (a + b) / 2 };
}
