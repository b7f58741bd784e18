// Sweeps: launch a mass × peak-gradient sweep of the 10° hill, follow its progress (SSE), then heat maps
// of a chosen metric per strategy.
import { api } from '../api.js';
import { navigate } from '../router.js';
import { el, clear, field, fmtNum, toast, errorBox, extent } from '../util.js';
import { react, purge, baseLayout, axisStyle, HEAT_SCALE } from '../components/plots.js';

const parseList = (s) => String(s).split(/[\s,;]+/).filter(Boolean).map(Number);

export async function render(root, route) {
  const id = route.query.get('id');
  const form = el('section.panel', { 'aria-label': 'Launch a sweep' });
  const status = el('section.panel', { 'aria-label': 'Sweep status' });
  const maps = el('div', { 'data-testid': 'sweep-heatmaps' });
  root.append(el('div.row', el('div', { style: { flex: '0 0 380px' } }, form), el('div.col', status, maps)));
  let cals = [];
  try { cals = await api.listCalibrations(); } catch (e) { form.append(errorBox(e, 'Could not list calibrations')); }
  buildForm(form, cals);
  let es = null;
  if (id) es = follow(id, status, maps);
  else status.append(el('div.muted', 'No sweep selected: launch one on the left.'));
  return () => { if (es) es.close(); for (const d of maps.querySelectorAll('.plot')) purge(d); };
}

function buildForm(panel, cals) {
  const cal = el('select', { 'data-testid': 'sweep-calibration' }, cals.map((c) => el('option', { value: c.name, selected: c.name === 'paper-default' }, c.name)));
  const version = el('input', { type: 'number', min: 1, step: 1, placeholder: 'head', 'data-testid': 'sweep-version' });
  const masses = el('input', { type: 'text', value: '6800, 14400, 22000', 'data-testid': 'sweep-masses' });
  const grades = el('input', { type: 'text', value: '4, 7, 10', 'data-testid': 'sweep-grades' });
  const base = el('input', { type: 'checkbox', checked: true, id: 'sw-base' });
  const adap = el('input', { type: 'checkbox', checked: true, id: 'sw-adap' });
  const noise = el('input', { type: 'checkbox', checked: true, id: 'sw-noise' });
  const btn = el('button.btn.primary', { type: 'submit', 'data-testid': 'sweep-launch' }, '▶ Launch sweep');
  const count = el('div.muted.small');
  const upd = () => {
    const n = parseList(masses.value).length * parseList(grades.value).length * (Number(base.checked) + Number(adap.checked));
    count.textContent = `${n} simulations of the 10° hill profile (peak gradient replaced)`;
  };
  [masses, grades, base, adap].forEach((x) => x.addEventListener('input', upd));
  upd();
  const f = el('form', {
    onsubmit: async (e) => {
      e.preventDefault();
      const body = {
        scenario: 'hill-10deg', calibration: cal.value, masses_kg: parseList(masses.value), peak_grades_deg: parseList(grades.value),
        strategies: [base.checked && 'baseline', adap.checked && 'adaptive'].filter(Boolean), seed: 0, noise: noise.checked,
      };
      if (version.value) body.version = Number(version.value);
      if (!body.masses_kg.length || !body.peak_grades_deg.length || !body.strategies.length || [...body.masses_kg, ...body.peak_grades_deg].some((v) => !Number.isFinite(v))) {
        toast('masses, gradients and at least one strategy are needed (numbers separated by commas)', 'warn'); return;
      }
      btn.disabled = true;
      try {
        const s = await api.createSweep(body);
        navigate('sweeps', [], { id: s.id });
      } catch (err) { toast(`sweep rejected: ${err.message}`, 'error', 8000); } finally { btn.disabled = false; }
    },
  }, field('Calibration', cal), field('Version', version, 'empty = head'), field('Masses [kg]', masses, 'comma separated'),
  field('Peak gradients [°]', grades, 'comma separated'),
  el('div.field', el('span.muted.small', 'Strategies'), el('div', el('label.check', { for: 'sw-base' }, base, 'baseline'), ' ',
    el('label.check', { for: 'sw-adap' }, adap, 'adaptive'))),
  el('div.field', el('label.check', { for: 'sw-noise' }, noise, 'sensor noise')), count, el('div.toolbar', { style: { marginTop: '8px' } }, btn));
  panel.append(el('div.panel-head', el('h1', 'Mass × gradient sweep')), f);
}

function follow(id, status, maps) {
  const bar = el('div', { style: { width: '0%' } });
  const label = el('span.mono.small', { 'data-testid': 'sweep-progress-label' }, 'waiting…');
  status.append(el('div.panel-head', el('h2', `Sweep ${id}`), el('span.spacer'), label),
    el('div.progress', { role: 'progressbar', 'aria-label': 'Sweep progress', 'aria-valuemin': 0, 'aria-valuemax': 100, 'data-testid': 'sweep-progress' }, bar));
  const prog = status.querySelector('.progress');
  const setProgress = (done, total) => {
    const pct = total ? (100 * done) / total : 0;
    bar.style.width = `${pct}%`;
    prog.setAttribute('aria-valuenow', String(Math.round(pct)));
    label.textContent = `${done} / ${total}`;
  };
  let finished = false;
  const finish = async () => {
    if (finished) return;
    finished = true;
    es.close();
    try {
      const s = await api.getSweep(id);
      setProgress(s.done, s.total);
      if (s.status === 'failed') { status.append(el('div.errorbox', { role: 'alert', 'data-testid': 'sweep-failed' }, `sweep failed${s.error ? `: ${s.error}` : ''}`)); return; }
      await drawMaps(maps, s);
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

async function drawMaps(host, s) {
  clear(host);
  const cells = s.cells || [];
  if (!cells.length) { host.append(el('div.muted', 'The sweep holds no cells.')); return; }
  const metricNames = Object.keys(cells[0].metrics || {}).filter((k) => typeof cells[0].metrics[k] === 'number' || cells[0].metrics[k] === null);
  const pick = el('select', { id: 'sweep-metric', 'data-testid': 'sweep-metric' }, metricNames.map((m) => el('option', { value: m, selected: m === 'shift_count' }, m)));
  const panels = el('div.heatmaps');
  host.append(el('section.panel', { style: { marginBottom: '12px' } }, el('div.inline-fields', field('Metric', pick),
    el('span.muted.small', `${s.masses_kg.length} masses × ${s.peak_grades_deg.length} peak gradients`))), panels);
  const draw = async () => {
    for (const d of panels.querySelectorAll('.plot')) purge(d);
    clear(panels);
    const m = pick.value;
    const all = cells.map((c) => c.metrics[m]).filter(Number.isFinite);
    const [zmin, zmax] = extent(all);
    // lay out every panel first so that each plot gets its final width
    const divs = s.strategies.map((strat) => {
      const div = el('div.plot', { style: { height: '290px' }, 'data-testid': `sweep-map-${strat}` });
      panels.append(el('section.panel', el('h2', `${strat} — ${m}`), div));
      return div;
    });
    for (const [k, strat] of s.strategies.entries()) {
      const z = s.peak_grades_deg.map((g) => s.masses_kg.map((kg) => {
        const c = cells.find((x) => x.strategy === strat && x.mass_kg === kg && x.peak_grade_deg === g);
        const v = c ? c.metrics[m] : null;
        return Number.isFinite(v) ? v : null;
      }));
      const div = divs[k];
      const ax = axisStyle();
      await react(div, [{ type: 'heatmap', x: s.masses_kg.map(String), y: s.peak_grades_deg.map(String), z, zmin, zmax, colorscale: HEAT_SCALE,
        text: z.map((r) => r.map((v) => fmtNum(v, 4))), texttemplate: '%{text}', hovertemplate: 'mass %{x} kg<br>peak %{y}°<br>%{z}<extra></extra>',
        colorbar: { thickness: 10 } }],
      baseLayout({ margin: { l: 50, r: 10, t: 10, b: 45 }, xaxis: { ...ax, title: { text: 'mass [kg]' }, type: 'category' },
        yaxis: { ...ax, title: { text: 'peak gradient [°]' }, type: 'category' } }));
    }
  };
  pick.addEventListener('change', draw);
  await draw();
}


