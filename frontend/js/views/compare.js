// Compare view as a measurement window: overlaid, time-synchronised traces of several runs (one plotly
// figure, stacked subplots, one shared time axis), signals added or removed from the runs' full channel
// list, two cursors that read every signal of every run, a fixed colour per run, a chosen reference run
// for the Δ column, metrics with units coloured better/worse, panel heights that fit the window, and a
// "two versions on one scenario" launcher with the versions' diff beside the traces.
import { api } from '../api.js';
import { href, navigate } from '../router.js';
import { el, clear, fmtNum, fmtDate, errorBox, spinner, toast, field } from '../util.js';
import { react, purge, ensurePlotly, COLORS, THEME, lineTraceType, webglInfo } from '../components/plots.js';
import { metricInfo, betterOrWorse, signalUnit, runColors } from '../measure.js';
import { mountEnergy } from '../components/energy.js';
import { ESTIMATES, K_SIGMA, estimateOf, knownAt, unknownSpans, bandPolygon, metricWindow, firstKnownS, lastKnownS, fadeColor, spanLabel } from '../components/estimate-band.js';

// Each panel: title, unit, and the signals (regexes tried in order against the trace columns).
// `dash` tells the variant of a signal (true vs estimated...) apart while the colour tells the run.
export const PANELS = [
  { id: 'speed', title: 'Vehicle speed', unit: 'km/h', signals: [{ col: /^speed_kmh$/, label: 'speed' }, { col: /^target_speed_kmh$/, label: 'target', dash: 'dash' }] },
  { id: 'gear', title: 'Gear', unit: '', signals: [{ col: /^gear$/, label: 'gear', shape: 'hv' }, { col: /^target_gear$/, label: 'target gear', dash: 'dot', shape: 'hv' }] },
  { id: 'pedal', title: 'Pedal / brake', unit: '%', signals: [{ col: /^pedal_pct$/, label: 'pedal' }, { col: /^brake_pct$/, label: 'brake', dash: 'dot' }] },
  { id: 'motor_speed', title: 'Motor speed', unit: 'rpm', signals: [{ col: /^motor_speed_rpm$/, label: 'motor speed' }] },
  { id: 'motor_torque', title: 'Motor torque', unit: 'N·m', signals: [{ col: /^motor_torque_nm$/i, label: 'torque' }] },
  { id: 'grade', title: 'Gradient true vs estimated', unit: 'sin α', signals: [{ col: /^grade_sin$/, label: 'true' }, { col: /^grade_sin_est$/, label: 'estimated', dash: 'dot' }] },
  { id: 'mass', title: 'Mass true vs estimated', unit: 'kg', signals: [{ col: /^mass_kg$/, label: 'true' }, { col: /^mass_est_kg$/, label: 'estimated', dash: 'dot' }] },
  { id: 'offset', title: 'Shift offset and upshift point', unit: 'km/h', signals: [{ col: /^shift_offset_kmh$/, label: 'offset' }, { col: /^upshift_point_kmh$/, label: 'upshift point', dash: 'dash' }] },
  { id: 'lever', title: 'Lever positions', unit: 'mm', signals: [{ col: /^lever_push_mm$/, label: 'push (shift)', shape: 'linear' }, { col: /^lever_select_mm$/, label: 'select', dash: 'dot' }] },
];

/** The comparison endpoint's default columns (backend/api/comparisons.py DEFAULT_COLUMNS). */
export const DEFAULT_COLUMNS = ['speed_kmh', 'target_speed_kmh', 'gear', 'target_gear', 'pedal_pct', 'brake_pct', 'motor_torque_nm',
  'motor_speed_rpm', 'grade_sin', 'mass_kg', 'mass_est_kg', 'grade_sin_est', 'mass_est_valid', 'grade_sin_est_valid', 'grade_sin_est_std',
  'mass_est_std_kg', 'shift_offset_kmh', 'upshift_point_kmh', 'lever_push_mm', 'lever_select_mm'];

const KEY_METRICS = ['shift_count', 'hunting_count', 'min_speed_kmh', 'energy_kwh', 'mass_convergence_time_s',
  'mass_error_max_pct', 'mass_error_final_pct', 'grade_error_model_max_sin', 'grade_error_model_rms_sin',
  'grade_error_table_max_sin', 'mass_est_err', 'grade_est_err', 'upshift_count', 'downshift_count', 'first_upshift_12_s',
  'speed_error_rms_kmh', 'speed_error_max_kmh'];

export function runLabel(r) {
  return `#${r.id} ${r.strategy} · ${r.calibration} v${r.version ?? '?'} · ${fmtNum(r.mass_kg / 1000, 3)} t`;
}

export async function render(root, route) {
  const t0 = performance.now();
  const ids = (route.query.get('runs') || '').split(',').map((s) => s.trim()).filter(Boolean);
  const perf = { t0, runs: ids.length };
  window.__shiftcal.compare = null;

  const picker = el('section.panel', { 'aria-label': 'Pick runs' });
  const out = el('div');
  root.append(picker, out);
  const plotlyReady = ids.length ? ensurePlotly() : null;
  renderPicker(picker, ids).catch((e) => picker.append(errorBox(e, 'Could not list runs')));
  if (!ids.length) {
    out.append(el('div.infobox', 'Pick two or more runs above and press Compare, or launch runs from ',
      el('a', { href: href('run') }, 'Scenarios & runs'), '.'));
    return null;
  }
  out.append(spinner('Loading traces…'));
  const extra = addedSignals();
  let cmp;
  try {
    let columns = null;
    if (extra.length) {
      // only the columns some run has (the server refuses a column no run holds)
      const have = new Set((await Promise.all(ids.map((i) => api.channels(i).then((c) => c.columns).catch(() => [])))).flat());
      columns = [...DEFAULT_COLUMNS, ...extra].filter((c) => have.has(c));
    }
    [cmp] = await Promise.all([api.compare(ids, columns), plotlyReady]);
    await addMissingColumns(cmp);
  } catch (e) {
    clear(out); out.append(errorBox(e, 'Comparison failed')); return null;
  }
  perf.fetch_ms = performance.now() - t0;
  clear(out);
  const runs = cmp.runs || [];
  // a run keeps its colour wherever it appears (assigned once, kept in this browser)
  const colorOf = runColors(runs.map((r) => r.id), COLORS);
  const refId = runs.some((r) => String(r.id) === route.query.get('ref')) ? route.query.get('ref') : String(runs[0].id);
  const state = { ids, refId, cursors: [null, null], route };
  const pref = localStorage.getItem('shiftcal.renderer') || 'auto';
  const rendererSel = el('select', { id: 'renderer-select', 'aria-label': 'Plot renderer', onchange: (e) => {
    localStorage.setItem('shiftcal.renderer', e.target.value);
    navigate('compare', [], { runs: ids.join(',') }, { replace: true });
  } }, [['auto', 'auto'], ['svg', 'SVG'], ['webgl', 'WebGL']].map(([v, l]) => el('option', { value: v, selected: v === pref }, l)));
  const refSel = el('select', { id: 'ref-run', 'data-testid': 'ref-run', 'aria-label': 'Reference run for Δ',
    onchange: () => navigate('compare', [], { ...Object.fromEntries(route.query), ref: refSel.value }, { replace: true }) },
  runs.map((r) => el('option', { value: r.id, selected: String(r.id) === refId }, `#${r.id}`)));
  const heightSel = el('select', { id: 'panel-height', 'data-testid': 'panel-height', 'aria-label': 'Panel height',
    onchange: () => { localStorage.setItem('shiftcal.panelHeight', heightSel.value); navigate('compare', [], Object.fromEntries(route.query), { replace: true }); } },
  [['fit', 'fit window'], ['tall', 'tall (135 px)']].map(([v, l]) => el('option', { value: v, selected: v === (localStorage.getItem('shiftcal.panelHeight') || 'fit') }, l)));
  out.append(el('section.panel', { 'aria-label': 'Runs compared', 'data-testid': 'run-legend' }, el('div.toolbar',
    el('label.muted.small', { for: 'renderer-select' }, 'Renderer'), rendererSel,
    el('label.muted.small', { for: 'panel-height' }, 'Panels'), heightSel,
    el('label.muted.small', { for: 'ref-run' }, 'Δ reference'), refSel, el('span.sep'),
    runs.map((r) => el('span.run-chip', { 'data-run': r.id, class: String(r.id) === refId ? 'run-chip ref' : 'run-chip' },
      el('span.legend-swatch', { style: { background: colorOf.get(String(r.id)) } }), runLabel(r), ' ',
      el('span.muted', r.scenario && typeof r.scenario === 'object' ? r.scenario.title || 'custom' : r.scenario), ' ',
      String(r.id) === refId ? el('span.badge.info', 'ref') : null, ' ',
      el('a', { href: api.traceUrl(r.id, 'csv'), download: '', 'aria-label': `Trace CSV of run ${r.id}` }, 'CSV'), ' ',
      el('a', { href: api.traceUrl(r.id, 'mf4'), download: '', 'aria-label': `Trace MDF4 of run ${r.id}` }, 'MF4'))))));
  const signalsPanel = el('section.panel', { 'aria-label': 'Signals', 'data-testid': 'signals-panel' });
  out.append(signalsPanel);

  const metricsPanel = el('section.panel', { 'aria-label': 'Metrics' });
  const cursorPanel = el('section.panel', { 'aria-label': 'Cursors', 'data-testid': 'cursor-panel' });
  const diffPanel = el('section.panel', { 'aria-label': 'Version diff', 'data-testid': 'version-diff' });
  const plotDiv = el('div.compare-plot', { 'data-testid': 'compare-plot' });
  const side = el('div.compare-side', cursorPanel, metricsPanel);
  out.append(el('div.row', { style: { alignItems: 'flex-start' } },
    el('section.panel.col', { style: { padding: '4px' } }, plotDiv), side));
  renderMetrics(metricsPanel, cmp, runs, colorOf, refId);
  const diffSpec = route.query.get('diff');
  if (diffSpec) { side.prepend(diffPanel); renderVersionDiff(diffPanel, diffSpec).catch((e) => diffPanel.append(errorBox(e, 'Diff failed'))); }
  mountEnergy(out, cmp, runs, colorOf).catch((e) => out.append(errorBox(e, 'Energy view failed')));

  const t1 = performance.now();
  const fit = (localStorage.getItem('shiftcal.panelHeight') || 'fit') === 'fit';
  const panelsDef = activePanels();
  // "fit window": every panel on one screen below the top bar (scroll to the plot and all of it shows)
  // the plot's width from the window's (reading the element's would force a layout of the page here, and
  // plotly lays it out again after renderSignals): the side column is 400 px (340 px below 1400 px)
  const widthGuess = Math.max(300, window.innerWidth - (window.innerWidth <= 1400 ? 340 : 400) - 150);
  const fig = buildFigure(cmp, runs, colorOf, pref, { panels: panelsDef, height: fit ? Math.max(420, window.innerHeight - 44 - 20) : null,
    width: widthGuess });
  perf.build_ms = performance.now() - t1;
  renderSignals(signalsPanel, runs, fig, state);
  const tReact = performance.now();
  await react(plotDiv, fig.data, fig.layout, { responsive: true });
  perf.react_ms = performance.now() - tReact;
  const cursors = new Cursors(plotDiv, cursorPanel, cmp, runs, colorOf, fig);
  fig.drawnRange = timeRangeKey(plotDiv);
  plotDiv.on('plotly_relayout', () => onTimeRange(plotDiv, fig));
  plotDiv.on('plotly_click', (ev) => { if (ev && ev.points && ev.points.length) cursors.set(ev.event && ev.event.shiftKey ? 1 : 0, ev.points[0].x); });
  window.__shiftcal.cursors = cursors;
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  const t2 = performance.now();
  perf.draw_ms = t2 - t1;
  perf.total_ms = t2 - t0;
  perf.samples = fig.samples;
  perf.traces = fig.data.length;
  perf.trace_type = fig.traceType;
  perf.webgl_renderer = webglInfo().renderer;
  window.__shiftcal.compare = perf;
  plotDiv.dataset.rendered = '1';
  return () => purge(plotDiv);
}

// ---- panels: the default set, minus the removed ones, plus signals added from the channel list ----
const PANEL_KEY = 'shiftcal.comparePanels';
function panelPrefs() {
  try { return JSON.parse(localStorage.getItem(PANEL_KEY)) || { removed: [], added: [] }; } catch { return { removed: [], added: [] }; }
}
function savePanelPrefs(p) { localStorage.setItem(PANEL_KEY, JSON.stringify(p)); }
function addedSignals() { return panelPrefs().added; }

const escapeRe = (c) => c.replace(/[.*+?^${}()|[\]\\]/g, '\\$&');
/** The panels to draw: default panels not removed, then one panel per added signal. */
export function activePanels(prefs = panelPrefs()) {
  const removed = new Set(prefs.removed || []);
  const out = PANELS.filter((p) => !removed.has(p.id));
  for (const c of prefs.added || []) {
    if (out.some((p) => p.signals.some((s) => s.col.test(c)))) continue;
    out.push({ id: `sig:${c}`, title: c, unit: signalUnit(c), signals: [{ col: new RegExp(`^${escapeRe(c)}$`), label: c }], added: true });
  }
  return out;
}

function renderSignals(panel, runs, fig, state) {
  clear(panel);
  const prefs = panelPrefs();
  const chips = fig.panelDefs.map((p) => el('span.signal-chip', { 'data-panel': p.id },
    el('b', p.title), p.unit ? el('span.muted', ` [${p.unit}]`) : null, ' ',
    el('span.muted.small', p.signals.map((s) => `${s.label}${s.dash === 'dash' ? ' - -' : s.dash === 'dot' ? ' ···' : ' —'}`).join(', ')
      + (fig.bands.some((b) => fig.data[b.index].meta.panel === p.id) ? `, ±${K_SIGMA}σ ▒` : '')), ' ',
    el('button.btn.small', { type: 'button', title: `remove the panel ${p.title}`, 'aria-label': `Remove panel ${p.title}`, 'data-testid': `remove-${p.id}`,
      onclick: () => {
        if (p.added) prefs.added = prefs.added.filter((c) => `sig:${c}` !== p.id);
        else prefs.removed = [...new Set([...(prefs.removed || []), p.id])];
        savePanelPrefs(prefs);
        navigate('compare', [], Object.fromEntries(state.route.query), { replace: true });
      } }, '×')));
  const pick = el('select', { 'data-testid': 'add-signal', 'aria-label': 'Add a signal' }, el('option', { value: '' }, 'loading channels…'));
  const add = el('button.btn.small', { type: 'button', 'data-testid': 'add-signal-go', onclick: () => {
    const c = pick.value;
    if (!c) return;
    if (c.startsWith('panel:')) prefs.removed = (prefs.removed || []).filter((x) => x !== c.slice(6));
    else prefs.added = [...new Set([...(prefs.added || []), c])];
    savePanelPrefs(prefs);
    navigate('compare', [], Object.fromEntries(state.route.query), { replace: true });
  } }, '+ Add');
  const reset = el('button.btn.small', { type: 'button', title: 'the default panels', onclick: () => { savePanelPrefs({ removed: [], added: [] }); navigate('compare', [], Object.fromEntries(state.route.query), { replace: true }); } }, 'Default panels');
  panel.append(el('div.toolbar', { style: { marginBottom: 0 } }, el('span.muted.small', 'Signals:'), chips, el('span.sep'), pick, add, reset));
  Promise.all(runs.map((r) => api.channels(r.id).then((c) => c.columns).catch(() => []))).then((lists) => {
    const all = [...new Set(lists.flat())].filter((c) => c !== 't_s').sort();
    const shown = new Set(fig.columns);
    clear(pick);
    pick.append(el('option', { value: '' }, `${all.length} channels — pick one`));
    for (const p of PANELS.filter((q) => (prefs.removed || []).includes(q.id))) pick.append(el('option', { value: `panel:${p.id}` }, `panel: ${p.title}`));
    for (const c of all) pick.append(el('option', { value: c, disabled: shown.has(c) }, `${c}${signalUnit(c) ? ` [${signalUnit(c)}]` : ''}${shown.has(c) ? ' (shown)' : ''}`));
    pick.dataset.loaded = String(all.length);
  });
}

/** Two cursors (click; Shift+click for the second): every signal of every run read at both, and Δt. */
class Cursors {
  constructor(gd, panel, cmp, runs, colorOf, fig) {
    Object.assign(this, { gd, panel, cmp, runs, colorOf, fig, t: [null, null] });
    this.render();
  }

  /** Index of the sample of run `id` nearest to time t (null without samples). */
  indexAt(id, t) {
    const tr = (this.cmp.traces || {})[id] || {};
    const x = tr.t_s || this.cmp.t_s || [];
    if (!x.length) return null;
    let lo = 0; let hi = x.length - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (x[mid] < t) lo = mid; else hi = mid; }
    return Math.abs(x[lo] - t) <= Math.abs(x[hi] - t) ? lo : hi;
  }

  /** Value of `col` of run `id` at time t (nearest sample of the common time base). */
  valueAt(id, col, t) {
    const y = ((this.cmp.traces || {})[id] || {})[col];
    const i = this.indexAt(id, t);
    return !y || i === null ? null : y[i];
  }

  /** False when `col` is an estimate (or its 1σ) that run `id` does not know at time t. */
  knownAt(id, col, t) {
    const e = estimateOf(col);
    if (!e) return true;
    const tr = (this.cmp.traces || {})[id] || {};
    const i = this.indexAt(id, t);
    if (!tr[e.est] || i === null) return true; // the run has no such estimate: nothing to say
    return knownAt(tr[e.est], tr[e.valid], i);
  }

  /** The read-out cell text of `col` of run `id` at time t: the value, or "not yet known". */
  cell(id, col, t, k = 1) {
    if (!this.knownAt(id, col, t)) return el('td.num.unknown', { 'data-run': id, 'data-known': '0', title: `${estimateOf(col).what} not yet known at ${fmtNum(t, 5)} s` }, 'not yet known');
    const v = this.valueAt(id, col, t);
    return el('td.num', { 'data-run': id }, fmtNum(typeof v === 'number' ? k * v : v, 5));
  }

  set(k, t) {
    this.t[k] = t;
    const shapes = (this.gd.layout.shapes || []).filter((s) => !s.name || !s.name.startsWith('cursor'));
    this.t.forEach((v, i) => {
      if (v === null) return;
      shapes.push({ name: `cursor${i + 1}`, type: 'line', xref: 'x', yref: 'paper', x0: v, x1: v, y0: 0, y1: 1,
        line: { color: i === 0 ? '#ffffff' : '#f7d154', width: 1.5, dash: i === 0 ? 'solid' : 'dash' } });
    });
    window.Plotly.relayout(this.gd, { shapes });
    this.render();
  }

  render() {
    const p = this.panel;
    clear(p);
    const [a, b] = this.t;
    p.append(el('div.panel-head', el('h2', 'Cursors'), el('span.spacer'),
      el('span.mono.small', { 'data-testid': 'cursor-times' }, a === null ? 'click the plot: cursor 1 · Shift+click: cursor 2'
        : `C1 ${fmtNum(a, 5)} s${b !== null ? ` · C2 ${fmtNum(b, 5)} s · Δt ${fmtNum(b - a, 4)} s` : ''}`)));
    if (a === null) return;
    const head = el('tr', el('th', 'Signal'), this.runs.map((r) => el('th.num', { colspan: b !== null ? 3 : 1 },
      el('span.legend-swatch', { style: { background: this.colorOf.get(String(r.id)) } }), `#${r.id}`)));
    const sub = b !== null ? el('tr', el('th', ''), this.runs.map(() => [el('th.num.small', 'C1'), el('th.num.small', 'C2'), el('th.num.small', 'Δ')])) : null;
    const body = el('tbody');
    const traces = this.cmp.traces || {};
    const rows = [];
    for (const col of this.fig.columns) {
      rows.push({ col, label: col, k: 1 });
      // an estimate with a band: its ±2σ on the next row
      const e = estimateOf(col);
      if (e && e.est === col && this.runs.some((r) => (traces[String(r.id)] || {})[e.std])) {
        rows.push({ col: e.std, label: `${col} ±${K_SIGMA}σ`, k: K_SIGMA });
      }
    }
    for (const { col, label, k } of rows) {
      const unit = signalUnit(col);
      body.append(el('tr', { 'data-signal': col }, el('td.mono.small', { title: unit ? `${col} [${unit}]${k !== 1 ? ` × ${k}` : ''}` : col }, label),
        this.runs.map((r) => {
          const id = String(r.id);
          const ca = this.cell(id, col, a, k);
          if (b === null) return ca;
          const cb = this.cell(id, col, b, k);
          cb.removeAttribute('data-run');
          const va = this.knownAt(id, col, a) ? this.valueAt(id, col, a) : null;
          const vb = this.knownAt(id, col, b) ? this.valueAt(id, col, b) : null;
          return [ca, cb, el('td.num.muted', Number.isFinite(va) && Number.isFinite(vb) ? fmtNum(k * (vb - va), 4) : '–')];
        })));
    }
    p.append(el('div.scroll', { style: { maxHeight: '38vh' } }, el('table.data.readout', { 'data-testid': 'cursor-readout' }, el('thead', head, sub), body)));
  }
}

async function renderVersionDiff(panel, spec) {
  const [name, a, b] = spec.split(':');
  panel.append(el('h2', `Diff ${name} v${a} → v${b}`), spinner('Computing diff…'));
  const d = await api.diff(name, Number(a), Number(b));
  panel.querySelector('.loading').remove();
  const rows = (d.changed || []).map((c) => el('li', el('span.mono', c.parameter), ' ', el('span.muted.small',
    (c.cell_count ?? (c.cells || []).length) ? `${(c.cell_count ?? c.cells.length).toLocaleString('en')} cell(s)${c.delta && c.delta.max_abs !== null ? `, max |Δ| ${fmtNum(c.delta.max_abs, 4)}` : ''}`
      : 'old' in c ? `${fmtNum(c.old, 6)} → ${fmtNum(c.new, 6)}` : (c.fields || []).join(', '))));
  if (d.fuzzy_changed) rows.push(el('li', 'fuzzy system changed'));
  panel.append(rows.length ? el('ul.small', rows) : el('div.muted', 'The two versions hold the same parameters.'),
    el('a.small', { href: href('calibrations', [name], { from: a, to: b }) }, 'full diff →'));
}

async function renderPicker(panel, ids) {
  const runs = await api.listSimulations();
  const chosen = new Set(ids.map(String));
  const tbody = el('tbody');
  for (const r of runs.slice(0, 200)) {
    const cb = el('input', { type: 'checkbox', value: r.id, checked: chosen.has(String(r.id)), 'aria-label': `Select run ${r.id}` });
    tbody.append(el('tr', el('td', cb), el('td.num', `#${r.id}`),
      el('td', typeof r.scenario === 'object' ? (r.scenario.title || 'custom') : r.scenario),
      el('td', r.strategy), el('td', `${r.calibration} v${r.version ?? '?'}`), el('td.num', fmtNum(r.mass_kg, 6)),
      el('td.num', r.summary && r.summary.metrics ? r.summary.metrics.shift_count ?? '–' : '–'),
      el('td.small.nowrap', fmtDate(r.created_at))));
  }
  const go = el('button.btn.primary', { type: 'button', 'data-testid': 'compare-go', onclick: () => {
    const sel = [...tbody.querySelectorAll('input:checked')].map((c) => c.value);
    navigate('compare', [], sel.length ? { runs: sel.join(',') } : null);
  } }, 'Compare');
  const details = el('details', { open: ids.length ? null : true },
    el('summary', `Runs (${runs.length}) — pick the runs to compare`),
    el('div.scroll', { style: { maxHeight: '220px' } }, el('table.data', el('thead', el('tr', el('th', ''), el('th.num', 'Run'),
      el('th', 'Scenario'), el('th', 'Strategy'), el('th', 'Calibration'), el('th.num', 'Mass kg'), el('th.num', 'Shifts'), el('th', 'Created'))), tbody)),
    el('div.toolbar', { style: { marginTop: '6px' } }, go));
  panel.append(el('div.panel-head', el('h1', 'Compare runs'), el('span.spacer'), ids.length ? el('span.muted.small', `runs ${ids.join(', ')}`) : null), details,
    await versionsLauncher());
}

/** "Compare versions": one scenario on two versions of a calibration, then the traces and the diff. */
async function versionsLauncher() {
  const [cals, scenarios] = await Promise.all([api.listCalibrations(), api.listScenarios()]);
  const cal = el('select', { 'data-testid': 'cv-calibration', 'aria-label': 'Calibration' }, cals.map((c) => el('option', { value: c.name }, c.name)));
  const va = el('select', { 'data-testid': 'cv-from', 'aria-label': 'Version A' });
  const vb = el('select', { 'data-testid': 'cv-to', 'aria-label': 'Version B' });
  const scn = el('select', { 'data-testid': 'cv-scenario', 'aria-label': 'Scenario' }, scenarios.map((x) => el('option', { value: x.id, selected: x.id === 'hill-10deg' }, x.title || x.id)));
  const strat = el('select', { 'data-testid': 'cv-strategy', 'aria-label': 'Strategy' }, ['adaptive', 'baseline'].map((x) => el('option', { value: x }, x)));
  const mass = el('input', { type: 'number', min: 1000, max: 60000, step: 100, placeholder: 'scenario', 'data-testid': 'cv-mass', 'aria-label': 'Mass kg' });
  const go = el('button.btn.primary', { type: 'button', 'data-testid': 'cv-go' }, 'Run both & compare');
  const status = el('span.muted.small', { 'data-testid': 'cv-status' });
  const loadVersions = async () => {
    const vs = (await api.listVersions(cal.value)).map((v) => v.number).sort((x, y) => y - x);
    clear(va); clear(vb);
    vs.forEach((n, i) => { va.append(el('option', { value: n, selected: i === Math.min(1, vs.length - 1) }, `v${n}`)); vb.append(el('option', { value: n, selected: i === 0 }, `v${n}`)); });
  };
  cal.addEventListener('change', loadVersions);
  await loadVersions();
  go.addEventListener('click', async () => {
    go.disabled = true;
    try {
      const made = [];
      for (const v of [va.value, vb.value]) {
        status.textContent = `running ${scn.value} on ${cal.value} v${v}…`;
        made.push(await api.createSimulation({ scenario: scn.value, calibration: cal.value, version: Number(v), strategy: strat.value,
          mass_kg: mass.value ? Number(mass.value) : undefined, seed: 0, noise: true }));
      }
      navigate('compare', [], { runs: made.map((r) => r.id).join(','), diff: `${cal.value}:${va.value}:${vb.value}` });
    } catch (e) { toast(`could not run: ${e.message}`, 'error', 8000); status.textContent = e.message; } finally { go.disabled = false; }
  });
  return el('details', { 'data-testid': 'compare-versions' }, el('summary', 'Compare versions — one scenario on two versions, with their diff'),
    el('div.inline-fields', field('Calibration', cal), field('Version A', va), field('Version B', vb), field('Scenario', scn), field('Strategy', strat),
      field('Mass [kg]', mass), go, status));
}

/** Builds the stacked figure: every panel is a y axis on a shared x (time) axis. */
export function buildFigure(cmp, runs, colorOf, pref = 'auto', { panels: panelDefs = PANELS, height = null, width = 900 } = {}) {
  const traces = cmp.traces || {};
  const tBase = cmp.t_s || [];
  const nSamples = Math.max(tBase.length, ...Object.values(traces).map((t) => (t.speed_kmh || t.t_s || []).length));
  let nCols = 0;
  for (const tr of Object.values(traces)) nCols += Object.keys(tr).length;
  const traceType = lineTraceType(nSamples, nSamples * nCols, pref);
  const cols = new Set();
  for (const tr of Object.values(traces)) for (const c of Object.keys(tr)) cols.add(c);
  const panels = panelDefs.map((p) => ({ ...p, signals: p.signals.map((s) => ({ ...s, name: [...cols].find((c) => s.col.test(c)) })).filter((s) => s.name) }))
    .filter((p) => p.signals.length);
  const n = panels.length;
  const gap = 0.012;
  const h = (1 - gap * (n - 1)) / n;
  const layout = {
    paper_bgcolor: THEME.paper_bgcolor, plot_bgcolor: THEME.plot_bgcolor, font: THEME.font,
    height: height ? Math.max(n * 48 + 70, height) : Math.max(700, n * 135 + 70), margin: { l: 62, r: 12, t: 12, b: 40 },
    showlegend: false, hovermode: 'x', dragmode: 'zoom',
    hoverlabel: { bgcolor: '#0d1117', bordercolor: '#3a4452', font: { color: '#e6edf3', size: 10 } },
    shapes: [], annotations: [],
  };
  const ax = { gridcolor: THEME.grid, zerolinecolor: THEME.zero, linecolor: '#3a4452' };
  layout.xaxis = { ...ax, title: { text: 't [s]' }, anchor: `y${n === 1 ? '' : n}`, showspikes: true, spikemode: 'across', spikethickness: 1, spikecolor: '#8b96a3' };
  const data = [];
  const unknownLabels = [];
  const bands = [];
  let samples = 0;
  panels.forEach((p, i) => {
    const yname = i === 0 ? 'y' : `y${i + 1}`;
    const lname = i === 0 ? 'yaxis' : `yaxis${i + 1}`;
    const top = 1 - i * (h + gap);
    layout[lname] = { ...ax, domain: [top - h, top], title: { text: p.unit, font: { size: 10 } }, automargin: false,
      ...(p.id === 'gear' ? { dtick: 1, range: [0.5, 3.5] } : {}) };
    // the panel title is its legend: signal names with their line style (the colour is the run)
    const band = ESTIMATES.find((e) => e.panel === p.id && p.signals.some((sg) => sg.name === e.est));
    const hasBand = !!band && runs.some((r) => ((traces[String(r.id)] || traces[r.id] || {})[band.std]));
    const styles = p.signals.map((sg) => `${sg.label} ${sg.dash === 'dash' ? '╌╌' : sg.dash === 'dot' ? '┈┈' : '──'}`).join('  ')
      + (hasBand ? `  ±${K_SIGMA}σ ▒▒` : '');
    layout.annotations.push({ text: `<b>${p.title}</b>${p.signals.length > 1 ? `  <span style="color:#8b96a3">${styles}</span>` : ''}`, xref: 'paper', yref: 'paper', x: 0.005, y: top, xanchor: 'left', yanchor: 'top',
      showarrow: false, font: { size: 11, color: '#c9d1d9' }, bgcolor: 'rgba(22,27,34,.75)' });
    for (const r of runs) {
      const id = String(r.id);
      const tr = traces[id] || traces[r.id] || {};
      const x = tr.t_s || tBase;
      const std = hasBand ? tr[band.std] : null;
      if (std && tr[band.est]) {
        // the ±2σ band under the lines: one filled polygon per known stretch, in the run's colour, light; one
        // vertex per 2 px of the plot's width (bucket envelopes: a filled SVG path of every sample costs a
        // third more time to draw the view, bench/ui_speed.py compare), every sample once zoomed in
        const poly = bandPolygon(x, tr[band.est], std, { valid: tr[band.valid], maxPoints: bandVertices(width) });
        bands.push({ index: data.length, x, est: tr[band.est], std, valid: tr[band.valid] });
        data.push({
          type: 'scatter', mode: 'lines', x: poly.x, y: poly.y, xaxis: 'x', yaxis: yname, fill: 'toself',
          fillcolor: fadeColor(colorOf.get(id), 0.2), line: { width: 0, color: fadeColor(colorOf.get(id), 0.2) },
          hoverinfo: 'skip', name: `#${id} estimated ±${K_SIGMA}σ`, legendgroup: id,
          meta: { panel: p.id, run: id, column: band.std, band: K_SIGMA, of: band.est },
        });
      }
      for (const s of p.signals) {
        const y = tr[s.name];
        if (!y) continue;
        samples = Math.max(samples, y.length);
        const withBand = std && s.name === band.est;
        data.push({
          type: traceType, mode: 'lines', x, y, xaxis: 'x', yaxis: yname,
          name: `#${id} ${s.label}`, legendgroup: id,
          line: { color: colorOf.get(id), width: 1.4, dash: s.dash || 'solid', shape: s.shape === 'hv' ? 'hv' : 'linear' },
          ...(withBand ? { customdata: std.map((v) => (v === null ? null : K_SIGMA * v)) } : {}),
          hovertemplate: withBand ? `#${id} ${s.label}: %{y:.4g} ± %{customdata:.2g} (±${K_SIGMA}σ)<extra></extra>`
            : `#${id} ${s.label}: %{y:.4g}<extra></extra>`,
          meta: { panel: p.id, run: id, column: s.name },
        });
      }
    }
    if (band) unknownShapes(layout, unknownLabels, p, band, yname, runs, traces, tBase, colorOf, width);
    if (p.id === 'mass') refutationMarks(layout, data, yname, runs, traces, tBase, colorOf);
  });
  // shift events: a vertical line across all subplots per shift, and a labelled marker on the speed plot
  const shifts = cmp.shifts || {};
  for (const r of runs) {
    const id = String(r.id);
    const list = shifts[id] || shifts[r.id] || (r.summary && r.summary.shifts) || [];
    const color = colorOf.get(id);
    for (const s of list) {
      layout.shapes.push({ type: 'line', xref: 'x', yref: 'paper', x0: s.t_s, x1: s.t_s, y0: 0, y1: 1,
        line: { color, width: 1, dash: 'dot' }, opacity: 0.55, layer: 'below' });
    }
    if (list.length && panels.length && panels[0].id === 'speed') {
      data.push({ type: 'scatter', mode: 'markers+text', cliponaxis: false, x: list.map((s) => s.t_s), y: list.map((s) => s.speed_kmh),
        xaxis: 'x', yaxis: 'y', marker: { color, size: 8, symbol: list.map((s) => (s.to_gear > s.from_gear ? 'triangle-up' : 'triangle-down')),
          line: { color: '#0d1117', width: 1 } },
        text: list.map((s) => `${s.from_gear}→${s.to_gear}`), textposition: 'top center', textfont: { color, size: 10 },
        name: `#${id} shifts`, hovertemplate: `#${id} shift %{text} at %{x:.2f} s, %{y:.1f} km/h<extra></extra>`,
        meta: { panel: 'speed', run: id, column: 'shifts' } });
    }
  }
  const columns = [...new Set(panels.flatMap((p) => p.signals.map((sg) => sg.name)))];
  return { data, layout, samples, traceType, panels: panels.map((p) => p.id), panelDefs: panels, columns, unknownLabels, bands };
}

/** Vertices per band edge for a plot `widthPx` wide: one per 2 px (a shaded band shows no finer detail). */
const bandVertices = (widthPx) => Math.max(300, Math.round(widthPx / 2));

/** The drawn time range and plot width, as a key (what the bands and labels were made for). */
function timeRangeKey(gd) {
  const xa = gd._fullLayout && gd._fullLayout.xaxis;
  return xa && xa.range ? `${xa.range.map(Number).join('|')}|${xa._length}` : '';
}

/**
 * After a zoom or pan: the ±2σ bands drawn again from the visible samples at the plot's resolution (every
 * sample once there are fewer samples than pixels), and the "not yet known" texts chosen again for the
 * visible part of their spans.
 */
function onTimeRange(gd, fig) {
  const xa = gd._fullLayout && gd._fullLayout.xaxis;
  if (!xa || !xa.range) return;
  const [r0, r1] = xa.range.map(Number);
  // only when the time range or the plot's width changed (plotly also reports other layout changes)
  const key = timeRangeKey(gd);
  if (key === fig.drawnRange) return;
  fig.drawnRange = key;
  if (fig.bands.length) {
    const polys = fig.bands.map((b) => bandPolygon(b.x, b.est, b.std, { valid: b.valid, maxPoints: bandVertices(xa._length), range: [r0, r1] }));
    window.Plotly.restyle(gd, { x: polys.map((q) => q.x), y: polys.map((q) => q.y) }, fig.bands.map((b) => b.index));
  }
  const labels = fig.unknownLabels;
  if (!labels.length) return;
  const pxPerS = xa._length / Math.max(r1 - r0, 1e-9);
  const upd = {};
  for (const l of labels) {
    const { text, x } = spanLabel(l.x0_s, l.x1_s, r0, r1, pxPerS, l.texts);
    const a = gd.layout.annotations[l.index];
    if (!a || (a.text === text && a.x === x)) continue;
    upd[`annotations[${l.index}].text`] = text;
    upd[`annotations[${l.index}].x`] = x;
  }
  if (Object.keys(upd).length) window.Plotly.relayout(gd, upd);
}

/**
 * "not yet known": a grey span over the panel for every stretch where a run's estimate is not known (from
 * the start to the first published sample, and later ones, e.g. the mass to be confirmed after a stop),
 * a strip in the run's colour at the panel's foot telling which run, and the text "… not yet known".
 */
/** Where a test refuted a run's published mass (summary.warnings `mass_refuted_by_…`): a line down the mass
 * panel and a marker on the last value shown before it, with which test and what it means on hover. */
function refutationMarks(layout, data, yname, runs, traces, tBase, colorOf) {
  for (const r of runs) {
    const id = String(r.id);
    const list = ((r.summary && r.summary.warnings) || []).filter((w) => (w.code || '').startsWith('mass_refuted_by'));
    const tr = traces[id] || traces[r.id] || {};
    const x = tr.t_s || tBase;
    const est = tr.mass_est_kg;
    if (!list.length || !est || !x || !x.length) continue;
    const color = colorOf.get(id);
    const ys = list.map((w) => {
      let k = x.findIndex((t) => t >= w.t_s);
      if (k < 0) k = x.length - 1;
      for (let j = k; j >= 0 && j >= k - 200; j -= 1) if (est[j] !== null && Number.isFinite(est[j])) return est[j];
      return null;
    });
    for (const w of list) {
      layout.shapes.push({ name: `refuted:${id}`, type: 'line', xref: 'x', yref: `${yname} domain`, x0: w.t_s, x1: w.t_s, y0: 0, y1: 1,
        line: { color, width: 1.5, dash: 'dash' }, layer: 'above' });
    }
    data.push({ type: 'scatter', mode: 'markers', x: list.map((w) => w.t_s), y: ys, xaxis: 'x', yaxis: yname,
      marker: { color, size: 11, symbol: 'x-thin-open', line: { color, width: 2 } },
      text: list.map((w) => (w.code === 'mass_refuted_by_the_road_test' ? 'the road test' : 'a shift or launch test')),
      name: `#${id} mass refuted`, hovertemplate: `#${id} mass refuted by %{text} at %{x:.2f} s: not known until confirmed<extra></extra>`,
      meta: { panel: 'mass', run: id, column: 'refutations' } });
  }
}

function unknownShapes(layout, labels, p, band, yname, runs, traces, tBase, colorOf, plotWidthPx) {
  const dom = `${yname} domain`;
  const groups = new Map(); // one text per distinct span (runs with the same stretch share it)
  let tMin = Infinity; let tMax = -Infinity;
  runs.forEach((r, k) => {
    const id = String(r.id);
    const tr = traces[id] || traces[r.id] || {};
    const x = tr.t_s || tBase;
    const est = tr[band.est];
    if (!est || !x.length) return;
    tMin = Math.min(tMin, x[0]); tMax = Math.max(tMax, x[x.length - 1]);
    const strip = Math.min(0.06, 0.18 / runs.length);
    for (const sp of unknownSpans(x, est, tr[band.valid])) {
      const name = `unknown:${p.id}:${id}`;
      layout.shapes.push({ name, type: 'rect', xref: 'x', yref: dom, x0: sp.x0_s, x1: sp.x1_s, y0: 0, y1: 1,
        fillcolor: 'rgba(139,150,163,0.16)', line: { width: 0 }, layer: 'below' });
      layout.shapes.push({ name: `${name}:strip`, type: 'rect', xref: 'x', yref: dom, x0: sp.x0_s, x1: sp.x1_s,
        y0: k * strip, y1: (k + 1) * strip, fillcolor: fadeColor(colorOf.get(id), 0.55), line: { width: 0 }, layer: 'below' });
      const key = `${sp.x0_s}|${sp.x1_s}`;
      if (!groups.has(key)) groups.set(key, { ...sp, runs: [] });
      groups.get(key).runs.push(id);
    }
  });
  const range = Math.max(tMax - tMin, 1e-9);
  const pxPerS = Math.max(200, plotWidthPx - 74) / range;
  const lane = new Map(runs.map((r, k) => [String(r.id), k]));
  for (const g of groups.values()) {
    const who = runs.length > 1 ? ` · #${g.runs.join(' #')}` : '';
    // the text where it fits in the span (the runs' numbers first left out), else a "?" that tells on hover;
    // re-chosen on zoom (relabelUnknown); one height per run, so that texts of overlapping spans do not cover each other
    const texts = [`${band.what} not yet known${who}`, `${band.what} not yet known`, 'not yet known', '?'];
    const { text, x } = spanLabel(g.x0_s, g.x1_s, tMin, tMax, pxPerS, texts);
    const k = lane.get(g.runs[0]) || 0;
    labels.push({ index: layout.annotations.length, x0_s: g.x0_s, x1_s: g.x1_s, texts });
    layout.annotations.push({ name: `unknown:${p.id}`, text, x,
      hovertext: `${band.what} not yet known from ${fmtNum(g.x0_s, 4)} s to ${fmtNum(g.x1_s, 4)} s${who}`,
      xref: 'x', yref: dom, y: Math.max(0.12, 0.62 - 0.26 * k), xanchor: 'center', yanchor: 'middle',
      showarrow: false, font: { size: 10, color: '#aab4bf' }, bgcolor: 'rgba(22,27,34,.6)' });
  }
}

/** Columns a panel needs that the comparison did not send (e.g. lever positions): fetched per run. */
async function addMissingColumns(cmp) {
  const have = new Set();
  for (const tr of Object.values(cmp.traces || {})) Object.keys(tr).forEach((c) => have.add(c));
  const wanted = { lever_push_mm: 1, lever_select_mm: 1 };
  const missing = Object.keys(wanted).filter((c) => !have.has(c));
  if (!missing.length) return;
  await Promise.all(Object.keys(cmp.traces || {}).map(async (id) => {
    try {
      const t = await fetch(`/api/simulations/${encodeURIComponent(id)}/trace?format=json&columns=t_s,${missing.join(',')}`).then((r) => (r.ok ? r.json() : null));
      if (!t || !t.data) return;
      const base = cmp.t_s || [];
      const tt = t.data.t_s;
      for (const c of missing) {
        const col = t.data[c];
        if (!col) continue;
        // the comparison's time base is shared; resample by index when both are on the same grid
        cmp.traces[id][c] = tt && base.length && tt.length !== base.length ? resample(tt, col, base) : col;
      }
    } catch (e) { console.warn(`columns ${missing} unavailable for run ${id}`, e); }
  }));
}

function resample(t, y, base) {
  const out = new Array(base.length);
  let j = 0;
  for (let i = 0; i < base.length; i += 1) {
    while (j < t.length - 2 && t[j + 1] < base[i]) j += 1;
    const f = t[j + 1] === t[j] ? 0 : (base[i] - t[j]) / (t[j + 1] - t[j]);
    // lever positions are piecewise motions; linear between samples, held at the ends
    out[i] = base[i] <= t[0] ? y[0] : base[i] >= t[t.length - 1] ? y[y.length - 1] : y[j] + (y[j + 1] - y[j]) * f;
  }
  return out;
}

/** Estimation errors from the traces (not in the server summary): after `settle_s`, max and RMS of est − true. */
export function estimationErrors(cmp, runs, settleS = 5.0) {
  const rows = [];
  const t = cmp.t_s || [];
  const i0 = Math.max(0, t.findIndex((v) => v >= settleS));
  const pairs = [['mass_est_err', 'mass_est_kg', 'mass_kg', 'kg'], ['grade_est_err', 'grade_sin_est', 'grade_sin', 'sin']];
  for (const [name, est, tru, unit] of pairs) {
    const mx = {}; const rms = {};
    for (const r of runs) {
      const tr = (cmp.traces || {})[String(r.id)] || {};
      const e = tr[est]; const g = tr[tru];
      if (!e || !g) continue;
      let m = 0; let s2 = 0; let n = 0;
      for (let i = i0; i < Math.min(e.length, g.length); i += 1) {
        const d = e[i] - g[i];
        if (!Number.isFinite(d)) continue;
        m = Math.max(m, Math.abs(d)); s2 += d * d; n += 1;
      }
      if (n) { mx[String(r.id)] = m; rms[String(r.id)] = Math.sqrt(s2 / n); }
    }
    if (Object.keys(mx).length) {
      rows.push({ metric: `${name}_max_${unit}`, values: mx, computed: true });
      rows.push({ metric: `${name}_rms_${unit}`, values: rms, computed: true });
    }
  }
  return rows;
}

function flattenMetrics(cmp, runs) {
  // rows [{metric, values: {id: v}}]; nested objects (time in gear) become one row per key
  const rows = [];
  const src = Array.isArray(cmp.metrics) && cmp.metrics.length ? cmp.metrics
    : Object.keys((runs[0] && runs[0].summary && runs[0].summary.metrics) || {}).map((m) => ({
      metric: m, values: Object.fromEntries(runs.map((r) => [String(r.id), r.summary.metrics[m]])) }));
  for (const m of src) {
    const vals = m.values || {};
    const sample = Object.values(vals).find((v) => v !== null && v !== undefined);
    if (sample && typeof sample === 'object' && !Array.isArray(sample)) {
      const keys = new Set();
      for (const v of Object.values(vals)) if (v && typeof v === 'object') Object.keys(v).forEach((k) => keys.add(k));
      for (const k of keys) rows.push({ metric: `${m.metric}.${k}`, values: Object.fromEntries(Object.entries(vals).map(([id, v]) => [id, v ? v[k] : null])) });
    } else {
      rows.push({ metric: m.metric, values: vals, diff: m.diff });
    }
  }
  // the server's summary has the estimation errors (after the mass has converged); older runs may not
  const serverHasErrors = runs.every((r) => r.summary && r.summary.metrics && 'mass_error_max_kg' in r.summary.metrics);
  if (!serverHasErrors) rows.push(...estimationErrors(cmp, runs));
  const rank = (name) => { const i = KEY_METRICS.findIndex((k) => name.startsWith(k)); return i < 0 ? 99 : i; };
  return rows.sort((a, b) => rank(a.metric) - rank(b.metric));
}

function renderMetrics(panel, cmp, runs, colorOf, refId) {
  const rows = flattenMetrics(cmp, runs);
  const ref = refId || (runs[0] ? String(runs[0].id) : null);
  const others = runs.filter((r) => String(r.id) !== ref);
  const head = el('tr', el('th', 'Metric'), runs.map((r) => el('th.num', el('span.legend-swatch', { style: { background: colorOf.get(String(r.id)) } }), `#${r.id}`)),
    others.map((r) => el('th.num', `Δ#${r.id}`)));
  const body = el('tbody');
  // the first published gradient of each run (the window of the published-gradient metrics starts there)
  const fromTrace = new Map(runs.map((r) => {
    const tr = (cmp.traces || {})[String(r.id)] || {};
    const t = tr.t_s || cmp.t_s || [];
    return [String(r.id), {
      gradeValidFromS: tr.grade_sin_est ? firstKnownS(t, tr.grade_sin_est, tr.grade_sin_est_valid) : null,
      massLastKnownS: tr.mass_est_kg ? lastKnownS(t, tr.mass_est_kg, tr.mass_est_valid) : null,
    }];
  }));
  for (const m of rows) {
    const vals = m.values || {};
    const get = (id) => vals[id] ?? vals[Number(id)];
    const info = metricInfo(m.metric);
    // estimation metrics: the window they count over (summary.metric_windows), with its start per run
    const win = new Map(runs.map((r) => [String(r.id), metricWindow(m.metric, r.summary, fromTrace.get(String(r.id)))]));
    const anyWin = [...win.values()].find(Boolean);
    body.append(el('tr', { 'data-metric': m.metric },
      el('td.small', { title: `${m.metric}${m.computed ? ' — computed in the browser from the traces (t ≥ 5 s, after the estimator settles)' : ''}${anyWin ? ` — counts over: ${anyWin.text}` : ''}${info.better ? ` · ${info.better} is better` : ''}` },
        info.label, info.unit ? el('span.muted', ` [${info.unit}]`) : null, m.computed ? ' *' : '',
        anyWin && anyWin.kind !== 'other' ? el('span.muted.window-kind', { 'data-window': anyWin.kind },
          ` (${{ published: 'published samples', flag: 'after the convergence flag', last: 'last published sample', converged: 'after mass convergence' }[anyWin.kind]})`) : null),
      runs.map((r) => {
        const w = win.get(String(r.id));
        const attrs = { 'data-run': r.id, class: String(r.id) === ref ? 'num ref' : 'num' };
        if (w) { attrs.title = `#${r.id}: counts over ${w.text}${w.note ? ` (${w.note})` : ''}`; if (w.from_s !== null) attrs['data-window-from'] = w.from_s; }
        return el('td', attrs, fmtNum(get(String(r.id)), 5), w && w.note ? el('div.window-note', w.note) : null);
      }),
      others.map((r) => {
        const id = String(r.id);
        const a = get(ref); const b = get(id);
        const d = typeof a === 'number' && typeof b === 'number' ? b - a : undefined;
        const verdict = betterOrWorse(m.metric, d);
        const cls = typeof d !== 'number' ? 'num' : verdict ? `num ${verdict}` : d === 0 ? 'num zero' : 'num neutral';
        return el('td', { class: cls, 'data-delta': id, title: verdict ? `${verdict} than #${ref}` : '' }, typeof d === 'number' ? `${d > 0 ? '+' : ''}${fmtNum(d, 4)}` : '–');
      })));
  }
  // what the simulator says about a run's scenario (e.g. a gradient over time that changes under a
  // standing truck: the estimates of such a run are not those of a road)
  const warned = runs.filter((r) => r.summary && Array.isArray(r.summary.warnings) && r.summary.warnings.length);
  if (warned.length) {
    panel.append(el('div.run-warnings', { 'data-testid': 'run-warnings', role: 'note' },
      warned.map((r) => r.summary.warnings.map((w) => el('div.warn-text.small', { 'data-run': r.id, 'data-code': w.code || '' },
        el('span.legend-swatch', { style: { background: colorOf.get(String(r.id)) } }), `#${r.id}: ${w.message || w.code}`)))));
  }
  panel.append(el('h2', 'Metrics'), el('div.muted.small', `Δ = run − #${ref} (reference) · green better, red worse where defined · * from the traces, t ≥ 5 s · estimation metrics name their window (hover for it)`),
    el('div.scroll', { style: { maxHeight: 'calc(100vh - 170px)' } }, el('table.data', { 'data-testid': 'metrics-table' }, el('thead', head), body)));
}
