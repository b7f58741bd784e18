// Measurement helpers of the compare and sweep views: metric labels with units and the direction that is
// better, units of trace signals from their names, and a fixed colour per run. Pure apart from the
// colour assignment, which is kept in local storage so that a run keeps its colour in every view.

/** Units from a name's suffix (the project names quantities with their unit: speed_kmh, t_s …). */
const SUFFIX_UNITS = [
  [/_kmhps$/, 'km/h/s'], [/_kmh$/, 'km/h'], [/_mps2$/, 'm/s²'], [/_mps$/, 'm/s'], [/_rpmps$/, 'rpm/s'], [/_rpm$/, 'rpm'],
  [/_nm$/i, 'N·m'], [/_pct$/, '%'], [/_sin$/, 'sin α'], [/_kg$/, 'kg'], [/_mm$/, 'mm'], [/_ma$/i, 'mA'], [/_kwh$/i, 'kWh'],
  [/_per_100km$/, 'kWh/100 km'], [/_per_tkm$/, 'kWh/(t·km)'], [/_kw$/i, 'kW'], [/_wh$/i, 'Wh'], [/_w$/i, 'W'], [/_v$/i, 'V'], [/_a$/i, 'A'], [/_m$/, 'm'], [/_s$/, 's'], [/_deg$/, '°'],
];

export function signalUnit(name) {
  const n = String(name);
  for (const [re, u] of SUFFIX_UNITS) if (re.test(n)) return u;
  if (/gear/.test(n)) return '';
  return '';
}

/** Better direction of the metrics where one is defined ('lower' | 'higher'). */
const BETTER = [
  [/^hunting_count/, 'lower'], [/^shift_count/, 'lower'], [/^(upshift|downshift)_count/, null], [/^min_(hill_)?speed/, 'higher'],
  [/^energy/, 'lower'], [/^kwh_per_/, 'lower'], [/^battery_energy/, 'lower'], [/convergence_time/, 'lower'], [/error/, 'lower'], [/_err(_|$)/, 'lower'], [/^time_to_climb/, 'lower'],
  [/^hill_distance/, 'higher'], [/^max_speed/, null], [/^first_upshift/, null], [/^time_in_gear/, null],
];

const LABELS = {
  shift_count: 'Shifts', hunting_count: 'Hunting events', min_speed_kmh: 'Minimum speed', min_hill_speed_kmh: 'Minimum speed on the hill',
  kwh_per_100km: 'Energy per 100 km', kwh_per_tkm: 'Energy per t·km', battery_energy_kwh: 'Battery energy',
  time_to_climb_s: 'Time to climb', hill_distance_m: 'Distance on the hill', energy_kwh: 'Net motor energy',
  mass_convergence_time_s: 'Mass convergence time', upshift_count: 'Upshifts', downshift_count: 'Downshifts',
  first_upshift_12_s: 'First 1→2 upshift', speed_error_rms_kmh: 'Speed error RMS', speed_error_max_kmh: 'Speed error max',
  mass_error_max_pct: 'Mass error max', mass_error_final_pct: 'Mass error final', grade_error_model_max_sin: 'Gradient error max (model)',
  grade_error_model_rms_sin: 'Gradient error RMS (model)', grade_error_table_max_sin: 'Gradient error max (table)',
  grade_change_per_m_max_sin: 'Largest gradient change within 1 m of travel',
};

/** {label, unit, better} of a metric name (time_in_gear_s.2 → "Time in gear 2 [s]"). */
export function metricInfo(name) {
  const n = String(name);
  const [head, sub] = n.split('.');
  const unit = signalUnit(head.replace(/_(max|rms|final)$/, ''));
  let label = LABELS[head];
  if (!label) {
    const words = head.replace(/_(kmhps|kmh|mps2|mps|rpm|nm|pct|sin|kg|mm|kwh|kw|wh|m|s)$/i, '').replace(/_/g, ' ');
    label = words.charAt(0).toUpperCase() + words.slice(1);
  }
  if (sub !== undefined) label += ` ${sub}`;
  const b = BETTER.find(([re]) => re.test(head));
  return { label, unit: unit || (/_pct$/.test(head) ? '%' : ''), better: b ? b[1] : null };
}

/** 'better' | 'worse' | null for a difference `d` (run − reference) of `metric`. */
export function betterOrWorse(metric, d) {
  if (typeof d !== 'number' || !Number.isFinite(d) || d === 0) return null;
  const { better } = metricInfo(metric);
  if (!better) return null;
  return (better === 'lower') === (d < 0) ? 'better' : 'worse';
}

const COLOR_KEY = 'shiftcal.runColors';

/**
 * Map run id → colour that stays the same in every view and every selection: a run gets a colour once
 * (the least used among the runs on screen), stored in local storage (at most 500 runs remembered).
 */
export function runColors(ids, palette, store = globalThis.localStorage) {
  let known = {};
  try { known = JSON.parse(store.getItem(COLOR_KEY)) || {}; } catch { known = {}; }
  const out = new Map();
  const used = new Map();
  for (const id of ids) if (known[id] !== undefined) used.set(known[id], (used.get(known[id]) || 0) + 1);
  for (const id of ids) {
    let k = known[id];
    if (k === undefined || k >= palette.length) {
      k = palette.map((_, i) => i).sort((a, b) => (used.get(a) || 0) - (used.get(b) || 0) || a - b)[0];
      known[id] = k;
      used.set(k, (used.get(k) || 0) + 1);
    }
    out.set(String(id), palette[k]);
  }
  const entries = Object.entries(known);
  if (entries.length > 500) known = Object.fromEntries(entries.slice(-500));
  try { store.setItem(COLOR_KEY, JSON.stringify(known)); } catch { /* storage unavailable: colours still fixed here */ }
  return out;
}
