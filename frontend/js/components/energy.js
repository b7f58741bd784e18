// Energy of compared runs: the energy breakdown per run (losses by source, kWh) and the motor + inverter
// efficiency map of a run's calibration, drawn only within the run's motor envelope (torque/power limit), with
// that run's operating points on it (time-weighted density).
import { api } from '../api.js';
import { el, clear, fmtNum, errorBox } from '../util.js';
import { react, baseLayout, axisStyle, PLOT_CONFIG, HEAT_SCALE } from './plots.js';

export const SOURCES = [
  ['motor', 'motor'], ['inverter', 'inverter'], ['driveline', 'driveline'], ['battery', 'battery'],
  ['friction_brake', 'friction brake'], ['aero', 'aero'], ['rolling', 'rolling'], ['grade', 'grade (potential)'],
  ['kinetic', 'kinetic'],
];
const SPEED_BIN_RPM = 500;
const TORQUE_BIN_NM = 25;

/** Appends the energy section for ``runs`` to ``container`` and draws it; resolves when drawn. */
export async function mountEnergy(container, cmp, runs, colorOf) {
  const withEnergy = runs.filter((r) => r.summary && r.summary.metrics && r.summary.metrics.energy_breakdown_kwh);
  if (!withEnergy.length) return null;
  const section = el('section.panel', { 'aria-label': 'Energy', 'data-testid': 'energy-section' });
  container.append(section);
  section.append(el('div.panel-head', el('h2', 'Energy'), el('span.spacer'),
    el('span.muted.small', 'battery energy by use (kWh); efficiency map with the run\'s time at each operating point')));
  section.append(energyTable(withEnergy, colorOf));
  const bars = el('div', { 'data-testid': 'energy-breakdown', style: { height: '300px' } });
  const mapHead = el('div.toolbar');
  const mapNote = el('span.muted.small', { 'data-testid': 'efficiency-note' });
  const mapDiv = el('div', { 'data-testid': 'efficiency-map', style: { height: '420px' } });
  section.append(bars, mapHead, mapDiv);
  await react(bars, breakdownTraces(withEnergy, colorOf), baseLayout({
    barmode: 'group', height: 300, margin: { l: 56, r: 12, t: 10, b: 60 },
    xaxis: { ...axisStyle() }, yaxis: { ...axisStyle(), title: { text: 'kWh' } },
    legend: { orientation: 'h', y: 1.12 },
  }), PLOT_CONFIG);
  bars.dataset.rendered = '1';

  const select = el('select', { 'aria-label': 'Run on the efficiency map', 'data-testid': 'efficiency-run' },
    withEnergy.map((r) => el('option', { value: r.id }, `#${r.id} ${r.strategy}`)));
  mapHead.append(el('label.muted.small', 'Operating points of run '), select, el('span.spacer'), mapNote);
  const draw = async () => {
    const run = withEnergy.find((r) => String(r.id) === select.value) || withEnergy[0];
    try {
      const tr = (cmp.traces || {})[String(run.id)] || {};
      await drawEfficiencyMap(mapDiv, run, { ...tr, t_s: tr.t_s || cmp.t_s || [] }, mapNote);
      mapDiv.dataset.rendered = '1';
    } catch (e) {
      clear(mapDiv); mapDiv.append(errorBox(e, 'Efficiency map unavailable'));
    }
  };
  select.addEventListener('change', draw);
  await draw();
  return section;
}

function energyTable(runs, colorOf) {
  const rows = [
    ['battery_energy_kwh', 'battery energy kWh', 3], ['kwh_per_100km', 'kWh/100 km', 4],
    ['kwh_per_tkm', 'kWh per t·km', 3], ['regen_recovered_kwh', 'recovered kWh', 3], ['regen_share', 'recovered / discharged', 3],
    ['soc_end', 'SOC at the end', 4], ['overspeed_s', 'overspeed s', 3], ['thermal_derate_s', 'torque derated s', 3],
  ];
  const head = el('tr', el('th', 'metric'), runs.map((r) => el('th.num', { style: { color: colorOf.get(String(r.id)) } }, `#${r.id}`)));
  const body = el('tbody', rows.map(([key, label, digits]) => el('tr', el('td', label),
    runs.map((r) => el('td.num', fmtNum(r.summary.metrics[key], digits))))));
  return el('table.data', { 'data-testid': 'energy-table' }, el('thead', head), body);
}

export function breakdownTraces(runs, colorOf) {
  return runs.map((r) => {
    const bd = r.summary.metrics.energy_breakdown_kwh;
    return {
      type: 'bar', name: `#${r.id} ${r.strategy}`, x: SOURCES.map(([, label]) => label),
      y: SOURCES.map(([key]) => bd[key] ?? null), marker: { color: colorOf.get(String(r.id)) },
      hovertemplate: '%{x}: %{y:.3f} kWh<extra>%{fullData.name}</extra>',
    };
  });
}

/** Total efficiency (motor × inverter) over speed × torque, from the run's calibration version. */
async function efficiencyOf(run) {
  const v = await api.getVersion(run.calibration, run.version);
  const p = v.dataset.parameters;
  const m = p.MOT_EffMotor;
  const i = p.MOT_EffInverter;
  if (!m || !i) throw new Error(`calibration ${run.calibration} v${run.version} has no efficiency maps`);
  return { speed: m.x, torque: m.y, eta: m.values.map((row, r) => row.map((e, c) => e * i.values[r][c])) };
}

/** Time spent per (speed, torque) bin (s), from a trace sampled at a constant step. */
export function operatingDensity(trace) {
  const t = trace.t_s || [];
  const w = trace.motor_speed_rpm || [];
  const q = trace.motor_torque_nm || [];
  const dt = t.length > 1 ? (t[t.length - 1] - t[0]) / (t.length - 1) : 0;
  const bins = new Map();
  for (let k = 0; k < w.length; k++) {
    if (w[k] == null || q[k] == null || Math.abs(q[k]) < 1) continue; // stopped or coasting at zero torque
    const key = `${Math.round(w[k] / SPEED_BIN_RPM)}|${Math.round(q[k] / TORQUE_BIN_NM)}`;
    bins.set(key, (bins.get(key) || 0) + dt);
  }
  const out = { speed: [], torque: [], time: [] };
  for (const [key, s] of bins) {
    const [a, b] = key.split('|').map(Number);
    out.speed.push(a * SPEED_BIN_RPM); out.torque.push(b * TORQUE_BIN_NM); out.time.push(s);
  }
  return out;
}

/** Largest torque magnitude (Nm) of the envelope ``{speed_rpm, torque_nm}`` at ``rpm`` (linear between its
 * points, 0 beyond its last speed). */
export function envelopeTorque(env, rpm) {
  const s = env.speed_rpm;
  const t = env.torque_nm;
  const w = Math.abs(rpm);
  if (w > s[s.length - 1]) return 0;
  let i = 1;
  while (i < s.length - 1 && s[i] < w) i++;
  const f = (w - s[i - 1]) / (s[i] - s[i - 1] || 1);
  return t[i - 1] + Math.min(Math.max(f, 0), 1) * (t[i] - t[i - 1]);
}

/** Efficiency in % over the map's grid, ``null`` where the torque lies beyond the motor's envelope (a point
 * the drive cannot reach is not drawn as if it could be). */
export function maskedEfficiency(eff, env) {
  return eff.eta.map((row, r) => row.map((e, c) => {
    if (env && Math.abs(eff.torque[r]) > envelopeTorque(env, eff.speed[c]) + 1e-6) return null;
    return 100 * e;
  }));
}

async function drawEfficiencyMap(div, run, trace, note) {
  const eff = await efficiencyOf(run);
  const env = run.summary && run.summary.motor_envelope;
  const dens = operatingDensity(trace);
  const tMax = Math.max(1e-9, ...dens.time);
  const z = maskedEfficiency(eff, env);
  note.textContent = env ? 'shaded: where the motor can run (within its torque/power envelope, the lines)'
    : 'this run did not record its motor envelope: the whole grid is shaded, also where the motor cannot run';
  const data = [
    { type: 'heatmap', x: eff.speed, y: eff.torque, z, zmin: 60, zmax: 100, name: 'efficiency',
      colorscale: HEAT_SCALE, colorbar: { title: { text: 'η %' } }, zsmooth: false, hoverongaps: false,
      hovertemplate: '%{x} rpm, %{y} Nm: η %{z:.1f} %<extra></extra>' },
    { type: 'contour', x: eff.speed, y: eff.torque, z, showscale: false, connectgaps: false,
      contours: { coloring: 'none', showlabels: true, start: 80, end: 96, size: 2 }, line: { color: '#0d1117', width: 1 },
      hoverinfo: 'skip' },
  ];
  // the operating points first (the first scatter trace), the envelope lines over them
  data.push({ type: 'scatter', mode: 'markers', name: `run #${run.id}`, x: dens.speed, y: dens.torque,
    marker: { size: dens.time.map((s) => 4 + 22 * Math.sqrt(s / tMax)), color: 'rgba(255,255,255,0.55)',
      line: { color: '#0d1117', width: 1 } },
    text: dens.time.map((s) => `${fmtNum(s, 3)} s`), hovertemplate: '%{x} rpm, %{y} Nm: %{text}<extra></extra>' });
  if (env) {
    for (const [sign, label] of [[1, 'motoring'], [-1, 'generating']]) {
      data.push({ type: 'scatter', mode: 'lines', name: `envelope (${label})`, x: env.speed_rpm, y: env.torque_nm.map((t) => sign * t),
        line: { color: '#f0f6fc', width: 2 }, hovertemplate: `%{x:.0f} rpm: %{y:.0f} Nm (${label} limit)<extra></extra>` });
    }
  }
  await react(div, data, baseLayout({
    height: 420, margin: { l: 62, r: 12, t: 10, b: 44 }, showlegend: false,
    xaxis: { ...axisStyle(), title: { text: 'motor speed [rpm]' } },
    yaxis: { ...axisStyle(), title: { text: 'motor torque [Nm] (negative: generating)' } },
  }), PLOT_CONFIG);
}
