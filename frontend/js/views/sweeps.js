// Sweep studies: launch a mass × peak-gradient sweep of any scenario, follow its progress (SSE), the list of
// past sweeps (calibration, exact version, scenario, status), heat maps per strategy with titled colour bars
// on one scale, difference maps (strategy against strategy, or this sweep against another one, e.g. another
// version), and a click on a cell that runs that cell and opens it in the compare view.
import { api } from '../api.js';
import { navigate, href } from '../router.js';
import { el, clear, field, fmtNum, fmtDate, toast, errorBox, extent } from '../util.js';
import { react, purge, baseLayout, axisStyle, HEAT_SCALE } from '../components/plots.js';
import { metricInfo } from '../measure.js';

const parseList = (s) => String(s).split(/[\s,;]+/).filter(Boolean).map(Number);
const FORM_KEY = 'shiftcal.sweepForm';
const DIVERGING = [[0, '#2166ac'], [0.25, '#67a9cf'], [0.5, '#f7f7f7'], [0.75, '#ef8a62'], [1, '#b2182b']];

export async function render(root, route) {
  const id = route.query.get('id');
  const form = el('section.panel', { 'aria-label': 'Launch a sweep' });
  const past = el('section.panel', { 'aria-label': 'Past sweeps', 'data-testid': 'sweep-list' });
  const status = el('section.panel', { 'aria-label': 'Sweep status' });
  const maps = el('div', { 'data-testid': 'sweep-heatmaps' });
  root.append(el('div.row', el('div', { style: { flex: '0 0 360px' } }, form, past), el('div.col', status, maps)));
  let cals = []; let scenarios = []; let sweeps = [];
  try {
    [cals, scenarios, sweeps] = await Promise.all([api.listCalibrations(), api.listScenarios(), api.listSweeps({ limit: 100 })]);
  } catch (e) { form.append(errorBox(e, 'Could not load calibrations, scenarios or sweeps')); }
  const current = id ? sweeps.find((s) => String(s.id) === String(id)) : null;
  buildForm(form, cals, scenarios, current);
  renderPast(past, sweeps, id);
  let es = null;
  if (id) es = follow(id, status, maps, sweeps, route);
  else status.append(el('div.muted', 'No sweep selected: launch one, or pick a past sweep on the left.'));
  return () => { if (es) es.close(); for (const d of maps.querySelectorAll('.plot')) purge(d); };
}

function savedForm() {
  try { return JSON.parse(sessionStorage.getItem(FORM_KEY)) || null; } catch { return null; }
}

function buildForm(panel, cals, scenarios, current) {
  // the form shows what ran (the sweep on screen) or what was typed last, never a reset form
  const last = current ? { calibration: current.calibration, version: current.version, scenario: current.scenario,
    masses_kg: current.masses_kg, peak_grades_deg: current.peak_grades_deg, strategies: current.strategies, noise: current.noise } : savedForm();
  const cal = el('select', { 'data-testid': 'sweep-calibration' }, cals.map((c) => el('option', { value: c.name,
    selected: c.name === (last ? last.calibration : 'paper-default') }, c.name)));
  const version = el('select', { 'data-testid': 'sweep-version', 'aria-label': 'Version' });
  const loadVersions = async (want) => {
    clear(version);
    version.append(el('option', { value: '' }, 'head'));
    try {
      const vs = await api.listVersions(cal.value);
      for (const v of vs.sort((a, b) => b.number - a.number)) {
        version.append(el('option', { value: v.number, selected: want !== undefined && Number(want) === v.number },
          `v${v.number}${v.released ? ' (released)' : ''}`));
      }
    } catch (e) { console.warn('versions unavailable', e.message); }
  };
  cal.addEventListener('change', () => loadVersions());
  loadVersions(last && last.calibration === cal.value ? last.version : undefined);
  const scn = el('select', { 'data-testid': 'sweep-scenario', 'aria-label': 'Scenario' },
    scenarios.map((s) => el('option', { value: s.id, selected: s.id === (last ? last.scenario : 'hill-10deg') }, `${s.title || s.id}`)));
  const masses = el('input', { type: 'text', value: last ? last.masses_kg.join(', ') : '6800, 14400, 22000', 'data-testid': 'sweep-masses' });
  const grades = el('input', { type: 'text', value: last ? last.peak_grades_deg.join(', ') : '4, 7, 10', 'data-testid': 'sweep-grades' });
  const strategies = last ? last.strategies : ['baseline', 'adaptive'];
  const base = el('input', { type: 'checkbox', checked: strategies.includes('baseline'), id: 'sw-base' });
  const adap = el('input', { type: 'checkbox', checked: strategies.includes('adaptive'), id: 'sw-adap' });
  const noise = el('input', { type: 'checkbox', checked: last ? last.noise !== false : true, id: 'sw-noise' });
  const btn = el('button.btn.primary', { type: 'submit', 'data-testid': 'sweep-launch' }, '▶ Launch sweep');
  const count = el('div.muted.small', { 'data-testid': 'sweep-count' });
  const hint = el('div.small.warn-text', { 'data-testid': 'sweep-flat-hint' });
  const flat = new Map(); // scenario id → is flat
  const upd = async () => {
    const n = parseList(masses.value).length * parseList(grades.value).length * (Number(base.checked) + Number(adap.checked));
    const title = scn.options[scn.selectedIndex] ? scn.options[scn.selectedIndex].textContent : scn.value;
    count.textContent = `${n} simulations of ${title} (its gradient profile scaled to each peak)`;
    hint.textContent = '';
    if (!flat.has(scn.value)) {
      try {
        const d = await api.getScenario(scn.value);
        flat.set(scn.value, !(d.grade_over_distance || d.grade).grade_sin.some((g) => g !== 0));
      } catch { /* the server will say */ }
    }
    if (flat.get(scn.value)) hint.textContent = 'This scenario is flat: its gradient cannot be scaled, sweep it at a peak of 0° (masses only).';
  };
  [masses, grades, base, adap].forEach((x) => x.addEventListener('input', upd));
  scn.addEventListener('change', () => { upd().then(() => { if (flat.get(scn.value)) { grades.value = '0'; upd(); } }); });
  upd();
  const f = el('form', {
    onsubmit: async (e) => {
      e.preventDefault();
      const body = {
        scenario: scn.value, calibration: cal.value, masses_kg: parseList(masses.value), peak_grades_deg: parseList(grades.value),
        strategies: [base.checked && 'baseline', adap.checked && 'adaptive'].filter(Boolean), seed: 0, noise: noise.checked,
      };
      if (version.value) body.version = Number(version.value);
      if (!body.masses_kg.length || !body.peak_grades_deg.length || !body.strategies.length || [...body.masses_kg, ...body.peak_grades_deg].some((v) => !Number.isFinite(v))) {
        toast('masses, gradients and at least one strategy are needed (numbers separated by commas)', 'warn'); return;
      }
      sessionStorage.setItem(FORM_KEY, JSON.stringify({ ...body, version: body.version ?? null }));
      btn.disabled = true;
      try {
        const s = await api.createSweep(body);
        navigate('sweeps', [], { id: s.id });
      } catch (err) { toast(`sweep rejected: ${err.message}`, 'error', 8000); } finally { btn.disabled = false; }
    },
  }, field('Calibration', cal), field('Version', version), field('Scenario', scn), field('Masses [kg]', masses, 'comma separated'),
  field('Peak gradients [°]', grades, 'comma separated, 0–20'), hint,
  el('div.field', el('span.muted.small', 'Strategies'), el('div', el('label.check', { for: 'sw-base' }, base, 'baseline'), ' ',
    el('label.check', { for: 'sw-adap' }, adap, 'adaptive'))),
  el('div.field', el('label.check', { for: 'sw-noise' }, noise, 'sensor noise')), count, el('div.toolbar', { style: { marginTop: '8px' } }, btn));
  panel.append(el('div.panel-head', el('h1', 'Mass × gradient sweep')), f);
}

function renderPast(panel, sweeps, id) {
  panel.append(el('div.panel-head', el('h2', 'Past sweeps'), el('span.spacer'), el('span.muted.small', `${sweeps.length}`)));
  if (!sweeps.length) { panel.append(el('div.muted.small', 'None yet.')); return; }
  const tbody = el('tbody');
  for (const s of sweeps) {
    tbody.append(el('tr.clickable', { 'data-sweep': s.id, class: String(s.id) === String(id) ? 'clickable selected' : 'clickable',
      onclick: () => navigate('sweeps', [], { id: s.id }) },
    el('td.num', el('a', { href: href('sweeps', [], { id: s.id }) }, `#${s.id}`)),
    el('td.small', el('span.mono', s.calibration), ` v${s.version ?? '?'}`, el('div.muted', s.scenario)),
    el('td.small', `${s.masses_kg.length}×${s.peak_grades_deg.length}×${s.strategies.length}`, el('div.muted', fmtDate(s.created_at))),
    el('td', el(`span.badge${s.status === 'done' ? '.ok' : s.status === 'failed' ? '.bad' : '.info'}`, s.status))));
  }
  panel.append(el('div.scroll', { style: { maxHeight: '320px' } }, el('table.data', el('thead', el('tr', el('th.num', '#'), el('th', 'Calibration · scenario'),
    el('th', 'Grid'), el('th', 'Status'))), tbody)));
}

function follow(id, status, maps, sweeps, route) {
  const bar = el('div', { style: { width: '0%' } });
  const label = el('span.mono.small', { 'data-testid': 'sweep-progress-label' }, 'waiting…');
  const context = el('div.small', { 'data-testid': 'sweep-context' });
  status.append(el('div.panel-head', el('h2', `Sweep #${id}`), context, el('span.spacer'), label),
    el('div.progress', { role: 'progressbar', 'aria-label': 'Sweep progress', 'aria-valuemin': 0, 'aria-valuemax': 100, 'data-testid': 'sweep-progress' }, bar));
  const prog = status.querySelector('.progress');
  const setContext = (s) => {
    clear(context);
    context.append(el('span.mono', s.calibration), ` v${s.version ?? '?'} · `, el('span.mono', s.scenario), ` · ${s.strategies.join(' & ')} · seed ${s.seed ?? 0}`,
      s.noise === false ? ' · ideal sensors' : '', ' · ', el(`span.badge${s.status === 'done' ? '.ok' : s.status === 'failed' ? '.bad' : '.info'}`, s.status));
  };
  const setProgress = (done, total) => {
    const pct = total ? (100 * done) / total : 0;
    bar.style.width = `${pct}%`;
    prog.setAttribute('aria-valuenow', String(Math.round(pct)));
    label.textContent = `${done} / ${total}`;
  };
  api.getSweep(id).then(setContext).catch(() => {});
  let finished = false;
  const finish = async () => {
    if (finished) return;
    finished = true;
    es.close();
    try {
      const s = await api.getSweep(id);
      setContext(s);
      setProgress(s.done, s.total);
      if (s.status === 'failed') { status.append(el('div.errorbox', { role: 'alert', 'data-testid': 'sweep-failed' }, `sweep failed${s.error ? `: ${s.error}` : ''}`)); return; }
      await drawMaps(maps, s, sweeps, route);
    } catch (e) { status.append(errorBox(e, 'Could not load the sweep')); }
  };
  const es = new EventSource(api.sweepEventsUrl(id));
  es.addEventListener('progress', (ev) => {
    try { const d = JSON.parse(ev.data); setProgress(d.done, d.total); } catch { /* ignore a malformed frame */ }
  });
  es.addEventListener('done', () => finish());
  es.onerror = async () => {
    // the server closes the stream after `done`; check the state instead of reporting an error
    if (finished) return;
    try {
      const s = await api.getSweep(id);
      setProgress(s.done, s.total);
      if (s.status === 'done' || s.status === 'failed') finish();
    } catch (e) { es.close(); status.append(errorBox(e, 'Lost the sweep')); }
  };
  return es;
}

const key = (strategy, m, g) => `${strategy}|${m}|${g}`;

/** z[grade][mass] of `metric` for one strategy, from cells indexed by key(). */
function grid(s, byKey, strategy, metric) {
  return s.peak_grades_deg.map((g) => s.masses_kg.map((kg) => {
    const c = byKey.get(key(strategy, kg, g));
    const v = c ? c.metrics[metric] : null;
    return Number.isFinite(v) ? v : null;
  }));
}

const sub = (a, b) => a.map((row, i) => row.map((v, j) => (v === null || b[i][j] === null || b[i][j] === undefined ? null : v - b[i][j])));

async function drawMaps(host, s, sweeps, route) {
  clear(host);
  const cells = s.cells || [];
  if (!cells.length) { host.append(el('div.muted', 'The sweep holds no cells.')); return; }
  const byKey = new Map(cells.map((c) => [key(c.strategy, c.mass_kg, c.peak_grade_deg), c]));
  const metricNames = Object.keys(cells[0].metrics || {}).filter((k) => cells.some((c) => typeof c.metrics[k] === 'number'));
  const pick = el('select', { id: 'sweep-metric', 'data-testid': 'sweep-metric' }, metricNames.map((m) => {
    const info = metricInfo(m);
    return el('option', { value: m, selected: m === (route.query.get('metric') || 'shift_count') }, `${info.label}${info.unit ? ` [${info.unit}]` : ''}`);
  }));
  // other sweeps on the same grid and scenario: their difference map (e.g. another version of the calibration)
  const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);
  const peers = sweeps.filter((o) => String(o.id) !== String(s.id) && o.status === 'done' && o.scenario === s.scenario
    && same(o.masses_kg, s.masses_kg) && same(o.peak_grades_deg, s.peak_grades_deg));
  const against = el('select', { id: 'sweep-against', 'data-testid': 'sweep-against', 'aria-label': 'Difference with' },
    el('option', { value: '' }, s.strategies.length > 1 ? `${s.strategies[1]} − ${s.strategies[0]} (this sweep)` : '— none —'),
    peers.map((o) => el('option', { value: o.id, selected: String(o.id) === route.query.get('against') }, `this − sweep #${o.id} (${o.calibration} v${o.version})`)));
  const panels = el('div.heatmaps');
  const diffHost = el('div', { 'data-testid': 'sweep-diff' });
  host.append(el('section.panel', { style: { marginBottom: '12px' } }, el('div.inline-fields', field('Metric', pick), field('Difference map', against),
    el('span.muted.small', `${s.masses_kg.length} masses × ${s.peak_grades_deg.length} peak gradients · click a cell to run it and open it in Compare`))), panels, diffHost);
  const ax = axisStyle();
  const layoutFor = (title) => baseLayout({ margin: { l: 62, r: 10, t: 10, b: 48 }, xaxis: { ...ax, title: { text: 'mass [kg]' }, type: 'category', automargin: false },
    yaxis: { ...ax, title: { text: 'peak gradient [°]' }, type: 'category', automargin: false }, title: undefined, meta: title });
  const heat = (z, zmin, zmax, title, scale = HEAT_SCALE) => ({ type: 'heatmap', x: s.masses_kg.map(String), y: s.peak_grades_deg.map(String), z, zmin, zmax, colorscale: scale,
    text: z.map((r) => r.map((v) => fmtNum(v, 4))), texttemplate: '%{text}', hovertemplate: 'mass %{x} kg<br>peak %{y}°<br>%{z}<extra></extra>',
    colorbar: { thickness: 10, len: 1, title: { text: title, side: 'right', font: { size: 10 } } } });
  const draw = async () => {
    for (const d of host.querySelectorAll('.plot')) purge(d);
    clear(panels); clear(diffHost);
    const m = pick.value;
    const info = metricInfo(m);
    const unit = info.unit ? ` [${info.unit}]` : '';
    const all = cells.map((c) => c.metrics[m]).filter(Number.isFinite);
    const [zmin, zmax] = extent(all);
    const divs = s.strategies.map((strat) => {
      const div = el('div.plot', { style: { height: '300px' }, 'data-testid': `sweep-map-${strat}`, 'data-strategy': strat });
      panels.append(el('section.panel', el('h2', `${strat} — ${info.label}${unit}`), div));
      return div;
    });
    for (const [k, strat] of s.strategies.entries()) {
      const div = divs[k];
      await react(div, [heat(grid(s, byKey, strat, m), zmin, zmax, `${info.label}${unit}`)], layoutFor(strat));
      div.on('plotly_click', (ev) => {
        const pt = ev && ev.points && ev.points[0];
        if (pt) openCell(s, Number(pt.x), Number(pt.y), div);
      });
    }
    // difference map: another sweep (same grid), or the second strategy against the first
    let dz = null; let dtitle = '';
    if (against.value) {
      const other = await api.getSweep(against.value);
      const ob = new Map((other.cells || []).map((c) => [key(c.strategy, c.mass_kg, c.peak_grade_deg), c]));
      const strat = s.strategies.find((x) => other.strategies.includes(x)) || s.strategies[0];
      dz = sub(grid(s, byKey, strat, m), grid(other, ob, strat, m));
      dtitle = `${strat}: sweep #${s.id} (${s.calibration} v${s.version}) − sweep #${other.id} (${other.calibration} v${other.version})`;
    } else if (s.strategies.length > 1) {
      dz = sub(grid(s, byKey, s.strategies[1], m), grid(s, byKey, s.strategies[0], m));
      dtitle = `${s.strategies[1]} − ${s.strategies[0]}`;
    }
    if (dz) {
      const mag = Math.max(1e-12, ...dz.flat().filter(Number.isFinite).map(Math.abs));
      const note = info.better ? ` (${info.better} is better: blue better, red worse)` : '';
      const div = el('div.plot', { style: { height: '300px' }, 'data-testid': 'sweep-map-diff' });
      diffHost.append(el('section.panel', { style: { marginTop: '12px' } }, el('h2', `Difference — ${dtitle} — Δ ${info.label}${unit}${note}`), div));
      // red is worse, blue better, where the metric has a better direction (else red is more)
      await react(div, [{ ...heat(dz, -mag, mag, `Δ ${info.label}${unit}`, DIVERGING), reversescale: info.better === 'higher' }], layoutFor('diff'));
    }
  };
  const table = el('section.panel', { style: { marginTop: '12px' } });
  host.append(table);
  const drawTable = () => cellTable(table, s, cells, pick.value);
  pick.addEventListener('change', () => { drawTable(); draw(); });
  against.addEventListener('change', draw);
  drawTable();
  await draw();
}

/** The fixed columns of the cell table (the metric picked for the maps is added when it is another one). */
const CELL_COLUMNS = ['kwh_per_100km', 'shift_count', 'min_hill_speed_kmh', 'time_to_climb_s'];

/** A table of every cell: strategy, mass, peak gradient, energy per 100 km and the other key metrics. */
function cellTable(panel, s, cells, picked) {
  clear(panel);
  const cols = CELL_COLUMNS.filter((m) => cells.some((c) => c.metrics && m in c.metrics));
  if (picked && !cols.includes(picked)) cols.push(picked);
  const order = (c) => [s.strategies.indexOf(c.strategy), c.mass_kg, c.peak_grade_deg];
  const sorted = [...cells].sort((a, b) => {
    const x = order(a); const y = order(b);
    return x[0] - y[0] || x[1] - y[1] || x[2] - y[2];
  });
  const head = el('tr', el('th', 'strategy'), el('th.num', 'mass [kg]'), el('th.num', 'peak [°]'), cols.map((m) => {
    const info = metricInfo(m);
    return el('th.num', { 'data-col': m }, `${info.label}${info.unit ? ` [${info.unit}]` : ''}`);
  }));
  const body = el('tbody', sorted.map((c) => el('tr', { 'data-strategy': c.strategy, 'data-mass': c.mass_kg, 'data-grade': c.peak_grade_deg },
    el('td', c.strategy), el('td.num', fmtNum(c.mass_kg, 5)), el('td.num', fmtNum(c.peak_grade_deg, 3)),
    cols.map((m) => el('td.num', { 'data-col': m }, fmtNum(c.metrics[m], 4))))));
  panel.append(el('div.panel-head', el('h2', 'Cells'), el('span.spacer'), el('span.muted.small', `${cells.length} runs`)),
    el('div.scroll', { style: { maxHeight: '360px' } }, el('table.data', { 'data-testid': 'sweep-cells' }, el('thead', head), body)));
}

/** Runs the cell (every strategy of the sweep, same seed and noise) and opens it in the compare view. */
async function openCell(s, massKg, peakDeg, div) {
  toast(`running ${s.scenario} at ${massKg} kg, ${peakDeg}° on ${s.calibration} v${s.version}…`, 'info', 3000);
  div.dataset.opening = '1';
  try {
    const d = await api.getScenario(s.scenario);
    // the gradient in effect: over time (grade) or over distance (grade_over_distance, a road)
    const road = d.grade_over_distance;
    const g = (road || d.grade).grade_sin;
    const peak = Math.max(...g.map(Math.abs));
    const target = Math.sin((peakDeg * Math.PI) / 180);
    const factor = peak > 0 ? target / peak : 0;
    const scaled = g.map((v) => v * factor);
    const scenario = { title: `${d.title || s.scenario} · peak ${peakDeg}° (sweep #${s.id})`, description: `sweep #${s.id} cell`,
      duration_s: d.duration_s, dt_s: d.dt_s, mass_kg: massKg };
    if (road) scenario.grade_over_distance = { x_m: road.x_m, grade_sin: scaled };
    else scenario.grade = { t_s: d.grade.t_s, grade_sin: scaled };
    if (d.target_speed) scenario.target_speed = d.target_speed;
    else { scenario.pedal = d.pedal; scenario.brake = d.brake; }
    const runs = [];
    for (const strategy of s.strategies) {
      runs.push(await api.createSimulation({ scenario, calibration: s.calibration, version: s.version ?? undefined, strategy, mass_kg: massKg,
        seed: s.seed ?? 0, noise: s.noise !== false }));
    }
    navigate('compare', [], { runs: runs.map((r) => r.id).join(',') });
  } catch (e) {
    toast(`could not run the cell: ${e.message}`, 'error', 8000);
  } finally { delete div.dataset.opening; }
}

