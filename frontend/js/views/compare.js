// Compare view: overlaid, time-synchronised traces of several runs (one plotly figure, stacked subplots,
// one shared time axis, WebGL lines), shift events marked across every subplot, metrics side by side.
import { api } from '../api.js';
import { href, navigate } from '../router.js';
import { el, clear, fmtNum, fmtDate, errorBox, spinner } from '../util.js';
import { react, purge, ensurePlotly, COLORS, THEME, lineTraceType, webglInfo } from '../components/plots.js';
import { mountEnergy } from '../components/energy.js';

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
  let cmp;
  try {
    [cmp] = await Promise.all([api.compare(ids), plotlyReady]);
    await addMissingColumns(cmp);
  } catch (e) {
    clear(out); out.append(errorBox(e, 'Comparison failed')); return null;
  }
  perf.fetch_ms = performance.now() - t0;
  clear(out);
  const runs = cmp.runs || [];
  const colorOf = new Map(runs.map((r, i) => [String(r.id), COLORS[i % COLORS.length]]));
  const pref = localStorage.getItem('shiftcal.renderer') || 'auto';
  const rendererSel = el('select', { id: 'renderer-select', 'aria-label': 'Plot renderer', onchange: (e) => {
    localStorage.setItem('shiftcal.renderer', e.target.value);
    navigate('compare', [], { runs: ids.join(',') }, { replace: true });
  } }, [['auto', 'auto'], ['svg', 'SVG'], ['webgl', 'WebGL']].map(([v, l]) => el('option', { value: v, selected: v === pref }, l)));
  out.append(el('section.panel', { 'aria-label': 'Runs compared' }, el('div.toolbar', el('label.muted.small', { for: 'renderer-select' }, 'Renderer'), rendererSel, el('span.sep'), runs.map((r) => el('span.run-chip',
    el('span.legend-swatch', { style: { background: colorOf.get(String(r.id)) } }), runLabel(r), ' ',
    el('span.muted', r.scenario && typeof r.scenario === 'object' ? r.scenario.title || 'custom' : r.scenario), ' ',
    el('a', { href: api.traceUrl(r.id, 'csv'), download: '', 'aria-label': `Trace CSV of run ${r.id}` }, 'CSV'), ' ',
    el('a', { href: api.traceUrl(r.id, 'mf4'), download: '', 'aria-label': `Trace MDF4 of run ${r.id}` }, 'MF4'))))));

  const metricsPanel = el('section.panel', { 'aria-label': 'Metrics' });
  const plotDiv = el('div.compare-plot', { 'data-testid': 'compare-plot' });
  out.append(el('div.row', { style: { alignItems: 'flex-start' } },
    el('section.panel.col', { style: { padding: '4px' } }, plotDiv),
    el('div', { style: { flex: '0 0 400px', position: 'sticky', top: '56px' } }, metricsPanel)));
  renderMetrics(metricsPanel, cmp, runs, colorOf);
  mountEnergy(out, cmp, runs, colorOf).catch((e) => out.append(errorBox(e, 'Energy view failed')));

  const t1 = performance.now();
  const fig = buildFigure(cmp, runs, colorOf, pref);
  await react(plotDiv, fig.data, fig.layout, { responsive: true });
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
  panel.append(el('div.panel-head', el('h1', 'Compare runs'), el('span.spacer'), ids.length ? el('span.muted.small', `runs ${ids.join(', ')}`) : null), details);
}

/** Builds the stacked figure: every panel is a y axis on a shared x (time) axis. */
export function buildFigure(cmp, runs, colorOf, pref = 'auto') {
  const traces = cmp.traces || {};
  const tBase = cmp.t_s || [];
  const nSamples = Math.max(tBase.length, ...Object.values(traces).map((t) => (t.speed_kmh || t.t_s || []).length));
  let nCols = 0;
  for (const tr of Object.values(traces)) nCols += Object.keys(tr).length;
  const traceType = lineTraceType(nSamples, nSamples * nCols, pref);
  const cols = new Set();
  for (const tr of Object.values(traces)) for (const c of Object.keys(tr)) cols.add(c);
  const panels = PANELS.map((p) => ({ ...p, signals: p.signals.map((s) => ({ ...s, name: [...cols].find((c) => s.col.test(c)) })).filter((s) => s.name) }))
    .filter((p) => p.signals.length);
  const n = panels.length;
  const gap = 0.012;
  const h = (1 - gap * (n - 1)) / n;
  const layout = {
    paper_bgcolor: THEME.paper_bgcolor, plot_bgcolor: THEME.plot_bgcolor, font: THEME.font,
    height: Math.max(700, n * 135 + 70), margin: { l: 62, r: 12, t: 30, b: 40 },
    showlegend: false, hovermode: 'x', dragmode: 'zoom',
    hoverlabel: { bgcolor: '#0d1117', bordercolor: '#3a4452', font: { color: '#e6edf3', size: 10 } },
    shapes: [], annotations: [],
  };
  const ax = { gridcolor: THEME.grid, zerolinecolor: THEME.zero, linecolor: '#3a4452' };
  layout.xaxis = { ...ax, title: { text: 't [s]' }, anchor: `y${n === 1 ? '' : n}`, showspikes: true, spikemode: 'across', spikethickness: 1, spikecolor: '#8b96a3' };
  const data = [];
  let samples = 0;
  panels.forEach((p, i) => {
    const yname = i === 0 ? 'y' : `y${i + 1}`;
    const lname = i === 0 ? 'yaxis' : `yaxis${i + 1}`;
    const top = 1 - i * (h + gap);
    layout[lname] = { ...ax, domain: [top - h, top], title: { text: p.unit, font: { size: 10 } }, automargin: false,
      ...(p.id === 'gear' ? { dtick: 1, range: [0.5, 3.5] } : {}) };
    layout.annotations.push({ text: `<b>${p.title}</b>`, xref: 'paper', yref: 'paper', x: 0.005, y: top, xanchor: 'left', yanchor: 'top',
      showarrow: false, font: { size: 11, color: '#c9d1d9' }, bgcolor: 'rgba(22,27,34,.75)' });
    for (const r of runs) {
      const id = String(r.id);
      const tr = traces[id] || traces[r.id] || {};
      const x = tr.t_s || tBase;
      for (const s of p.signals) {
        const y = tr[s.name];
        if (!y) continue;
        samples = Math.max(samples, y.length);
        data.push({
          type: traceType, mode: 'lines', x, y, xaxis: 'x', yaxis: yname,
          name: `#${id} ${s.label}`, legendgroup: id,
          line: { color: colorOf.get(id), width: 1.4, dash: s.dash || 'solid', shape: s.shape === 'hv' ? 'hv' : 'linear' },
          hovertemplate: `#${id} ${s.label}: %{y:.4g}<extra></extra>`,
          meta: { panel: p.id, run: id, column: s.name },
        });
      }
    }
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
  return { data, layout, samples, traceType, panels: panels.map((p) => p.id) };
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

function renderMetrics(panel, cmp, runs, colorOf) {
  const rows = flattenMetrics(cmp, runs);
  const first = runs[0] ? String(runs[0].id) : null;
  const head = el('tr', el('th', 'Metric'), runs.map((r) => el('th.num', el('span.legend-swatch', { style: { background: colorOf.get(String(r.id)) } }), `#${r.id}`)),
    runs.slice(1).map((r) => el('th.num', `Δ#${r.id}`)));
  const body = el('tbody');
  for (const m of rows) {
    const vals = m.values || {};
    const get = (id) => vals[id] ?? vals[Number(id)];
    body.append(el('tr', { 'data-metric': m.metric },
      el('td.mono.small', { title: m.computed ? 'computed in the browser from the traces (t ≥ 5 s, after the estimator settles)' : '' }, m.metric, m.computed ? ' *' : ''),
      runs.map((r) => el('td.num', { 'data-run': r.id }, fmtNum(get(String(r.id)), 5))),
      runs.slice(1).map((r) => {
        const id = String(r.id);
        let d = m.diff ? (m.diff[id] ?? m.diff[Number(id)]) : undefined;
        const a = get(first); const b = get(id);
        if ((d === undefined || d === null) && typeof a === 'number' && typeof b === 'number') d = b - a;
        const cls = typeof d === 'number' ? (d > 0 ? 'td.num.pos' : d < 0 ? 'td.num.neg' : 'td.num.zero') : 'td.num';
        return el(cls, typeof d === 'number' ? `${d > 0 ? '+' : ''}${fmtNum(d, 4)}` : '–');
      })));
  }
  panel.append(el('h2', 'Metrics'), el('div.muted.small', `Δ = run − #${first} · * from the traces, t ≥ 5 s`),
    el('div.scroll', { style: { maxHeight: 'calc(100vh - 170px)' } }, el('table.data', { 'data-testid': 'metrics-table' }, el('thead', head), body)));
}
