// Scenario launcher: scenario (10° hill first) or a drawn gradient profile (over time, or over distance: a
// road), mass, strategy, calibration version(s); launch → POST /api/simulations; runs list with compare and
// trace downloads.
import { api } from '../api.js';
import { href, navigate } from '../router.js';
import { el, clear, field, fmtNum, fmtDate, toast, errorBox, spinner, uid } from '../util.js';
import { react, purge, baseLayout, axisStyle, COLORS } from '../components/plots.js';

const DEG = Math.PI / 180;

export async function render(root) {
  const left = el('div', { style: { flex: '0 0 470px' } });
  const right = el('div.col');
  root.append(el('div.row', left, right));
  let scenarios; let cals;
  try {
    [scenarios, cals] = await Promise.all([api.listScenarios(),
      // runs need only a calibration name: fall back to the seeded one when the list is unavailable
      api.listCalibrations().catch((e) => { console.warn('calibrations unavailable', e.message); return [{ name: 'paper-default', head_version: null }]; })]);
  } catch (e) {
    left.append(errorBox(e, 'Could not load scenarios')); return null;
  }
  scenarios.sort((a, b) => (a.id === 'hill-10deg' ? -1 : b.id === 'hill-10deg' ? 1 : 0));
  const launcher = new Launcher(left, scenarios, cals, () => runs.reload());
  const runs = new RunsList(right);
  await runs.reload();
  return () => launcher.destroy();
}

class Launcher {
  constructor(host, scenarios, cals, onLaunched) {
    this.scenarios = scenarios;
    this.cals = cals;
    this.onLaunched = onLaunched;
    const panel = el('section.panel', { 'aria-label': 'Scenario launcher' });
    host.append(panel);
    panel.append(el('div.panel-head', el('h1', 'Launch a simulation')));

    // scenario choice
    const list = el('ul.scenario-list', { role: 'radiogroup', 'aria-label': 'Scenario' });
    const name = uid('scn');
    const opts = [...scenarios.map((s) => ({ id: s.id, title: s.title, description: s.description, s })),
      { id: '__custom', title: 'Custom gradient profile', description: 'draw the road gradient below' }];
    for (const [i, o] of opts.entries()) {
      const r = el('input', { type: 'radio', name, value: o.id, checked: i === 0, 'data-testid': `scenario-${o.id}` });
      r.addEventListener('change', () => this.onScenario());
      list.append(el('li', el('label', { title: o.description || '' }, r, el('div', { style: { minWidth: 0 } }, el('div.title', o.title),
        el('div.muted.small.ellipsis', { style: { maxWidth: '400px' } }, o.s ? `${o.id} · ${fmtNum(o.s.duration_s)} s · ${fmtNum(o.s.default_mass_kg)} kg · ${o.description || ''}` : o.description)))));
    }
    this.list = list;
    panel.append(el('h3', 'Scenario'), list);

    // custom profile drawing pad
    this.custom = el('div', { style: { display: 'none' } });
    this.pad = new DrawPad(this.custom);
    panel.append(this.custom);
    this.preview = el('div.plot', { style: { height: '130px', minHeight: '130px' }, 'data-testid': 'scenario-preview' });
    panel.append(this.preview);

    // parameters
    this.mass = el('input', { type: 'number', min: 1000, max: 40000, step: 100, 'data-testid': 'mass-input' });
    const stratName = uid('strat');
    this.strategy = el('div.segmented', { role: 'radiogroup', 'aria-label': 'Strategy' }, ['baseline', 'adaptive', 'both'].map((s, i) =>
      el('label', el('input', { type: 'radio', name: stratName, value: s, checked: i === 2, 'data-testid': `strategy-${s}` }), el('span', s))));
    this.cal = el('select', { 'data-testid': 'calibration-select' }, this.cals.map((c) => el('option', { value: c.name, selected: c.name === 'paper-default' }, c.name)));
    this.versions = el('select', { multiple: true, size: 3, 'data-testid': 'version-select', style: { width: '250px' } });
    this.cal.addEventListener('change', () => this.loadVersions());
    this.seed = el('input', { type: 'number', value: 0, min: 0, step: 1, style: { width: '70px' } });
    this.noise = el('input', { type: 'checkbox', checked: true, id: uid('noise') });
    // the TCU's longitudinal accelerometer (inclination sensor): production AMTs carry one; off = a truck without
    this.accel = el('input', { type: 'checkbox', checked: true, id: uid('accel'), 'data-testid': 'accel-sensor' });
    this.seed.style.width = '60px';
    this.mass.style.width = '85px';
    panel.append(el('div.inline-fields', { style: { marginTop: '6px' } },
      field('Mass [kg]', this.mass), field('Seed', this.seed),
      el('div.field', el('span.muted.small', 'Strategy'), this.strategy),
      el('div.field', el('label.check', { for: this.noise.id }, this.noise, 'noise')),
      el('div.field', el('label.check', { for: this.accel.id, title: 'a longitudinal accelerometer in the TCU (docs/SENSORS.md)' }, this.accel, 'inclination sensor'))),
    el('div.inline-fields', { style: { marginTop: '8px', alignItems: 'flex-start' } }, field('Calibration', this.cal),
      field('Version(s) — Ctrl+click for several', this.versions)));
    this.launchBtn = el('button.btn.primary', { type: 'button', 'data-testid': 'launch', onclick: () => this.launch() }, '▶ Launch');
    this.status = el('span.muted.small', { 'aria-live': 'polite', 'data-testid': 'launch-status' });
    panel.append(el('div.toolbar', { style: { marginTop: '10px' } }, this.launchBtn, this.status));
    this.loadVersions();
    this.onScenario();
  }

  destroy() { purge(this.preview); }

  selectedScenario() { return this.list.querySelector('input:checked').value; }

  selectedStrategies() {
    const s = this.strategy.querySelector('input:checked').value;
    return s === 'both' ? ['baseline', 'adaptive'] : [s];
  }

  async loadVersions() {
    clear(this.versions);
    try {
      const vs = await api.listVersions(this.cal.value);
      vs.sort((a, b) => b.number - a.number);
      for (const [i, v] of vs.entries()) {
        this.versions.append(el('option', { value: v.number, selected: i === 0 },
          `v${v.number}${i === 0 ? ' (head)' : ''}${v.released ? ' ✓ released' : ''} — ${v.message || ''}`.slice(0, 60)));
      }
    } catch (e) {
      console.warn('versions unavailable', e.message);
      this.versions.append(el('option', { value: '', selected: true }, 'head'));
    }
  }

  async onScenario() {
    const id = this.selectedScenario();
    const s = this.scenarios.find((x) => x.id === id);
    this.custom.style.display = id === '__custom' ? '' : 'none';
    if (s) this.mass.value = s.default_mass_kg;
    else if (!this.mass.value) this.mass.value = 22000;
    if (id === '__custom') { purge(this.preview); this.preview.style.display = 'none'; return; }
    this.preview.style.display = '';
    try {
      const d = await api.getScenario(id);
      if (this.selectedScenario() !== id) return;
      const ax = axisStyle();
      // the gradient is given over time (grade) or over the distance travelled (grade_over_distance: a road,
      // drawn against a distance axis of its own at the top; the driver's profiles stay over time)
      const road = d.grade_over_distance;
      const g = road || d.grade;
      const deg = g.grade_sin.map((v) => Math.asin(Math.max(-1, Math.min(1, v))) / DEG);
      const data = [road
        ? { x: road.x_m, y: deg, name: 'gradient [°] over distance', mode: 'lines', xaxis: 'x2', line: { color: COLORS[3], shape: 'linear' } }
        : { x: d.grade.t_s, y: deg, name: 'gradient [°]', mode: 'lines', line: { color: COLORS[3], shape: 'linear' } }];
      if (d.target_speed) data.push({ x: d.target_speed.t_s, y: d.target_speed.speed_kmh, name: 'target speed [km/h]', mode: 'lines', yaxis: 'y2', line: { color: COLORS[2] } });
      else if (d.pedal) data.push({ x: d.pedal.t_s, y: d.pedal.pedal_pct, name: 'pedal [%]', mode: 'lines', yaxis: 'y2', line: { color: COLORS[0], dash: 'dot' } });
      if (!d.target_speed && d.brake && d.brake.brake_pct && d.brake.brake_pct.some((v) => v > 0)) data.push({ x: d.brake.t_s, y: d.brake.brake_pct, name: 'brake [%]', mode: 'lines', yaxis: 'y2', line: { color: COLORS[1], dash: 'dot' } });
      const lo = Math.min(0, ...deg); const hi = Math.max(1, ...deg);
      // extend the time profiles to the end of the scenario, a road to 1.5 times its last breakpoint
      const xEnd = road ? Math.max(50, 1.5 * road.x_m[road.x_m.length - 1]) : d.duration_s;
      for (const tr of data) {
        const end = tr.xaxis === 'x2' ? xEnd : d.duration_s;
        if (tr.x.length && tr.x[tr.x.length - 1] < end) { tr.x = [...tr.x, end]; tr.y = [...tr.y, tr.y[tr.y.length - 1]]; }
      }
      const degAxis = { ...ax, side: 'left', title: { text: '°' }, range: [lo - 0.05 * (hi - lo), hi * 1.12] };
      const pedalAxis = { ...ax, side: 'right', range: [0, d.target_speed ? Math.max(60, ...d.target_speed.speed_kmh) * 1.1 : 110], tickmode: 'linear', dtick: 25, showgrid: false, title: { text: d.target_speed ? 'km/h' : '%' } };
      let axes;
      if (road) {
        // the road on its own pair of axes (x2: distance at the top, y2: degrees on the left), overlaying the
        // driver's profiles over time (x, y): Plotly draws overlay subplots only above a main one with traces
        for (const tr of data) {
          if (tr.xaxis === 'x2') tr.yaxis = 'y2';
          else delete tr.yaxis;
        }
        axes = { xaxis: { ...ax, title: { text: 't [s]', standoff: 2 } }, yaxis: pedalAxis,
          xaxis2: { ...ax, overlaying: 'x', side: 'top', range: [Math.min(0, road.x_m[0]), xEnd], tickmode: 'auto', nticks: 6, showgrid: false, title: { text: 'x [m] (gradient over distance)', standoff: 2 } },
          yaxis2: { ...degAxis, overlaying: 'y', tickmode: 'auto', nticks: 5 } };
      } else {
        axes = { xaxis: { ...ax, title: { text: 't [s]', standoff: 2 } }, yaxis: degAxis, yaxis2: { ...pedalAxis, overlaying: 'y' } };
      }
      this.preview.dataset.gradeOver = road ? 'distance' : 'time';
      const height = road ? 160 : 130;
      this.preview.style.height = this.preview.style.minHeight = `${height}px`;
      await react(this.preview, data, baseLayout({ height, margin: { l: 40, r: 40, t: road ? 34 : 6, b: 28 }, ...axes,
        legend: { orientation: 'h', y: 1, yanchor: 'top', x: 0.01, font: { size: 10 }, bgcolor: 'rgba(22,27,34,.7)' } }));
    } catch (e) {
      console.warn('scenario preview failed', e);
    }
  }

  scenarioBody() {
    const id = this.selectedScenario();
    if (id !== '__custom') return id;
    return this.pad.scenario(Number(this.mass.value));
  }

  async launch() {
    const versions = [...this.versions.selectedOptions].map((o) => (o.value === '' ? null : Number(o.value)));
    if (!versions.length) { toast('pick at least one calibration version', 'warn'); return; }
    const mass = Number(this.mass.value);
    if (!(mass > 0)) { toast('mass must be a positive number of kg', 'warn'); return; }
    const jobs = [];
    for (const v of versions) for (const s of this.selectedStrategies()) jobs.push({ v, s });
    this.launchBtn.disabled = true;
    const made = [];
    try {
      for (const [i, j] of jobs.entries()) {
        this.status.textContent = `running ${i + 1}/${jobs.length}: ${j.s} on ${j.v === null ? 'head' : `v${j.v}`}…`;
        const run = await api.createSimulation({ scenario: this.scenarioBody(), calibration: this.cal.value, version: j.v ?? undefined,
          strategy: j.s, mass_kg: mass, seed: Number(this.seed.value) || 0, noise: this.noise.checked,
          sensors: this.accel.checked ? undefined : { accel_on: false } });
        made.push(run);
      }
      this.status.textContent = `done: ${made.map((r) => `#${r.id}`).join(', ')}`;
      this.status.append(' ', el('a', { href: href('compare', [], { runs: made.map((r) => r.id).join(',') }), 'data-testid': 'compare-new' }, 'compare these'));
      toast(`${made.length} run(s) finished`, 'ok');
      // what the simulator says about the scenario (e.g. a gradient over time under a standing truck)
      const warned = made.filter((r) => r.summary && Array.isArray(r.summary.warnings) && r.summary.warnings.length);
      if (warned.length) {
        // every warning of the run just made: the scenario's road, and each refutation of the mass
        for (const w of warned[0].summary.warnings) {
          this.status.append(el('div.warn-text.small', { 'data-testid': 'launch-warning', 'data-code': w.code || '' }, w.message || w.code));
        }
        const n = warned[0].summary.warnings.length;
        toast(`the run has ${n === 1 ? 'a warning' : `${n} warnings`}: see below the launch button`, 'warn', 8000);
      }
    } catch (e) {
      this.status.textContent = `failed: ${e.message}`;
      toast(`simulation failed: ${e.message}`, 'error', 8000);
    } finally {
      this.launchBtn.disabled = false;
      this.onLaunched();
    }
  }
}

/** Draw a gradient profile with the mouse: degrees over time (the paper's convention: the road is what the
 * truck is on at that moment) or over distance (a road: the truck sees it where it is, also when it crawls or
 * stands); also the driver (a fixed pedal or a speed to hold) and the duration. */
class DrawPad {
  constructor(host) {
    this.duration = el('input', { type: 'number', value: 60, min: 5, max: 600, step: 5, style: { width: '70px' }, 'data-testid': 'drawpad-duration' });
    this.axis = el('select', { 'data-testid': 'drawpad-axis', 'aria-label': 'Gradient given' },
      el('option', { value: 'time', selected: true }, 'over time'), el('option', { value: 'distance' }, 'over distance'));
    this.length = el('input', { type: 'number', value: 300, min: 10, max: 20000, step: 10, style: { width: '80px' }, 'data-testid': 'drawpad-length' });
    this.pedal = el('input', { type: 'number', value: 80, min: 0, max: 100, step: 5, style: { width: '70px' }, 'data-testid': 'drawpad-pedal' });
    this.driver = el('select', { 'data-testid': 'drawpad-driver', 'aria-label': 'Driver' },
      el('option', { value: 'pedal', selected: true }, 'fixed pedal'), el('option', { value: 'speed' }, 'hold a speed'));
    this.speed = el('input', { type: 'number', value: 40, min: 5, max: 150, step: 5, style: { width: '70px' }, 'data-testid': 'drawpad-speed' });
    this.maxDeg = 15;
    this.n = 61;
    this.deg = new Array(this.n).fill(0);
    this.canvas = el('canvas.drawpad', { width: 500, height: 180, role: 'img', 'data-testid': 'drawpad' });
    const reset = el('button.btn.small', { type: 'button', onclick: () => { this.deg.fill(0); this.draw(); } }, 'Flat');
    const hill = el('button.btn.small', { type: 'button', onclick: () => this.preset() }, '10° hill');
    const pedalField = field('Pedal [%]', this.pedal);
    const speedField = field('Target speed [km/h]', this.speed);
    this.lengthField = field('Road length [m]', this.length);
    const syncDriver = () => {
      pedalField.style.display = this.driver.value === 'pedal' ? '' : 'none';
      speedField.style.display = this.driver.value === 'speed' ? '' : 'none';
    };
    this.driver.addEventListener('change', syncDriver);
    syncDriver();
    this.hint = el('div.muted.small', { 'data-testid': 'drawpad-hint' });
    host.append(el('h3', 'Custom gradient profile'), el('div.inline-fields', field('Duration [s]', this.duration), field('Gradient', this.axis),
      this.lengthField, field('Driver', this.driver), pedalField, speedField, reset, hill),
    el('div', { style: { marginTop: '6px' } }, this.canvas), this.hint);
    this.duration.addEventListener('change', () => this.resize());
    this.length.addEventListener('change', () => this.resize());
    this.axis.addEventListener('change', () => this.resize());
    let down = false;
    const at = (e) => {
      const r = this.canvas.getBoundingClientRect();
      const fx = Math.min(1, Math.max(0, (e.clientX - r.left) / r.width));
      const fy = Math.min(1, Math.max(0, (e.clientY - r.top) / r.height));
      return [Math.round(fx * (this.n - 1)), (1 - fy) * this.maxDeg];
    };
    let last = null;
    const paint = (e) => {
      const [i, d] = at(e);
      if (last) {
        const [i0, d0] = last;
        const lo = Math.min(i0, i); const hi = Math.max(i0, i);
        for (let k = lo; k <= hi; k += 1) this.deg[k] = hi === lo ? d : d0 + ((d - d0) * (k - i0)) / (i - i0);
      } else this.deg[i] = d;
      last = [i, d];
      this.draw();
    };
    this.canvas.addEventListener('pointerdown', (e) => { down = true; last = null; this.canvas.setPointerCapture(e.pointerId); paint(e); });
    this.canvas.addEventListener('pointermove', (e) => { if (down) paint(e); });
    this.canvas.addEventListener('pointerup', () => { down = false; last = null; });
    this.resize();
    requestAnimationFrame(() => this.draw());
  }

  overDistance() { return this.axis.value === 'distance'; }

  /** The pad's horizontal axis: its span, unit and breakpoint spacing (1 s over time, about 5 m over distance). */
  axisSpec() {
    if (this.overDistance()) {
      const len = Math.min(20000, Math.max(10, Number(this.length.value) || 300));
      const n = Math.min(401, Math.max(6, Math.round(len / 5) + 1));
      return { span: len, n, unit: 'm', label: 'distance', step: len / (n - 1) };
    }
    const dur = Math.max(5, Math.round(Number(this.duration.value) || 60));
    return { span: dur, n: dur + 1, unit: 's', label: 'time', step: 1 };
  }

  resize() {
    const a = this.axisSpec();
    const old = this.deg;
    this.deg = Array.from({ length: a.n }, (_, i) => old[Math.min(old.length - 1, Math.round((i * (old.length - 1)) / (a.n - 1)))] || 0);
    this.n = a.n;
    this.lengthField.style.display = this.overDistance() ? '' : 'none';
    const res = a.step >= 10 ? fmtNum(a.step, 3) : fmtNum(Math.round(a.step * 10) / 10, 3);
    this.hint.textContent = this.overDistance()
      ? `Drag on the pad: distance from the start runs left to right (0–${fmtNum(a.span)} m, ${res} m resolution), gradient 0–15° bottom to top. The road is held at its last gradient beyond ${fmtNum(a.span)} m.`
      : `Drag on the pad: time runs left to right (0–${fmtNum(a.span)} s, 1 s resolution), gradient 0–15° bottom to top.`;
    this.canvas.setAttribute('aria-label', `Draw the gradient profile: drag to set the gradient in degrees over ${a.label} (${a.unit})`);
    this.canvas.dataset.axis = this.overDistance() ? 'distance' : 'time';
    this.draw();
  }

  preset() {
    // the paper's 10° hill (5–40 s of 60 s), over the pad's span
    const T = this.n - 1;
    this.deg = this.deg.map((_, i) => {
      const t = (i / T) * 60;
      if (t < 5) return 0;
      if (t < 20) return (10 * (t - 5)) / 15;
      if (t < 25) return 10;
      if (t < 40) return 10 - (10 * (t - 25)) / 15;
      return 0;
    });
    this.draw();
  }

  draw() {
    const c = this.canvas;
    const w = c.clientWidth || 500; const h = c.clientHeight || 180;
    if (c.width !== w) c.width = w;
    if (c.height !== h) c.height = h;
    const g = c.getContext('2d');
    g.fillStyle = '#11161c'; g.fillRect(0, 0, w, h);
    g.strokeStyle = '#2a323d'; g.lineWidth = 1; g.fillStyle = '#8b96a3'; g.font = '10px sans-serif';
    for (let d = 0; d <= this.maxDeg; d += 5) {
      const y = h - (d / this.maxDeg) * h;
      g.beginPath(); g.moveTo(0, y); g.lineTo(w, y); g.stroke(); g.fillText(`${d}°`, 3, Math.max(10, y - 2));
    }
    const a = this.axisSpec();
    const T = this.n - 1;
    // grid lines about every 80 px, at round values of the axis (s or m)
    const raw = a.span / Math.max(1, w / 80);
    const mag = 10 ** Math.floor(Math.log10(raw));
    const tick = [1, 2, 5, 10].map((f) => f * mag).find((v) => v >= raw) || raw;
    for (let v = 0; v <= a.span + 1e-9; v += tick) {
      const x = (v / a.span) * w;
      g.beginPath(); g.moveTo(x, 0); g.lineTo(x, h); g.stroke(); g.fillText(`${fmtNum(v)} ${a.unit}`, x + 2, h - 3);
    }
    g.fillText(this.overDistance() ? 'x [m] →' : 't [s] →', w - 48, 12);
    g.strokeStyle = '#e85d75'; g.lineWidth = 2; g.beginPath();
    this.deg.forEach((d, i) => { const x = (i / T) * w; const y = h - (d / this.maxDeg) * h; if (i) g.lineTo(x, y); else g.moveTo(x, y); });
    g.stroke();
  }

  scenario(massKg) {
    const dur = Math.max(5, Math.round(Number(this.duration.value) || 60));
    const a = this.axisSpec();
    const sin = this.deg.map((d) => Number(Math.sin(d * DEG).toFixed(5)));
    const axis = this.deg.map((_, i) => Number((i * a.step).toFixed(3)));
    const body = { title: this.overDistance() ? 'custom road (gradient over distance)' : 'custom gradient profile', duration_s: dur, dt_s: 0.01, mass_kg: massKg };
    if (this.overDistance()) body.grade_over_distance = { x_m: axis, grade_sin: sin };
    else body.grade = { t_s: axis, grade_sin: sin };
    if (this.driver.value === 'speed') {
      // drive off after 2 s and reach the target speed at 2 km/h per second, then hold it
      const v = Math.min(150, Math.max(0, Number(this.speed.value) || 0));
      const tReach = Math.min(dur, 2 + v / 2);
      body.title = `${body.title}, ${v} km/h`;
      body.target_speed = tReach > 2 ? { t_s: [0, 2, tReach], speed_kmh: [0, 0, v] } : { t_s: [0], speed_kmh: [v] };
    } else {
      body.pedal = { t_s: [0, 2, dur], pedal_pct: [0, Number(this.pedal.value) || 0, Number(this.pedal.value) || 0] };
    }
    return body;
  }
}

class RunsList {
  constructor(host) {
    this.panel = el('section.panel', { 'aria-label': 'Runs' });
    host.append(this.panel);
  }

  async reload() {
    clear(this.panel);
    this.panel.append(spinner('Loading runs…'));
    let runs;
    try { runs = await api.listSimulations(); } catch (e) { clear(this.panel); this.panel.append(errorBox(e, 'Could not list runs')); return; }
    clear(this.panel);
    const tbody = el('tbody');
    for (const r of runs.slice(0, 300)) {
      const m = (r.summary && r.summary.metrics) || {};
      tbody.append(el('tr', { 'data-run': r.id },
        el('td', el('input', { type: 'checkbox', value: r.id, 'aria-label': `Select run ${r.id}` })),
        el('td.num', `#${r.id}`),
        el('td', typeof r.scenario === 'object' && r.scenario ? r.scenario.title || 'custom' : r.scenario),
        el('td', el('span', { class: r.strategy === 'adaptive' ? 'badge info' : 'badge' }, r.strategy)),
        el('td.nowrap', `${r.calibration} v${r.version ?? '?'}`),
        el('td.num', fmtNum(r.mass_kg / 1000, 4)),
        el('td.num', { 'data-metric': 'shift_count' }, m.shift_count ?? '–'),
        el('td.num', { 'data-metric': 'hunting_count' }, m.hunting_count ?? '–'),
        el('td.num', fmtNum(m.min_speed_kmh, 4)),
        el('td.num', fmtNum(m.energy_kwh, 4)),
        el('td.small.nowrap', fmtDate(r.created_at).slice(11)),
        el('td.nowrap', el('a.btn.small', { href: api.traceUrl(r.id, 'csv'), download: '', 'aria-label': `Trace CSV of run ${r.id}` }, 'CSV'), ' ',
          el('a.btn.small', { href: api.traceUrl(r.id, 'mf4'), download: '', 'aria-label': `Trace MDF4 of run ${r.id}` }, 'MF4'))));
    }
    const cmp = el('button.btn.primary', { type: 'button', 'data-testid': 'compare-selected', onclick: () => {
      const ids = [...tbody.querySelectorAll('input:checked')].map((c) => c.value);
      if (ids.length < 1) { toast('select runs to compare', 'warn'); return; }
      navigate('compare', [], { runs: ids.join(',') });
    } }, 'Compare selected');
    this.panel.append(el('div.panel-head', el('h1', 'Runs'), el('span.muted.small', `${runs.length}`), el('span.spacer'), cmp),
      runs.length ? el('div.scroll', { style: { maxHeight: 'calc(100vh - 150px)' } }, el('table.data', { 'data-testid': 'runs-table' },
        el('thead', el('tr', el('th', ''), el('th.num', 'Run'), el('th', 'Scenario'), el('th', 'Strategy'), el('th', 'Calibration'),
          el('th.num', 'Mass t'), el('th.num', 'Shifts'), el('th.num', 'Hunt'), el('th.num', 'Min hill km/h'), el('th.num', 'kWh'),
          el('th', 'Time'), el('th', 'Trace'))), tbody)) : el('div.muted', 'No runs yet: launch one on the left.'));
  }
}
