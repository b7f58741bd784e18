// Shift-schedule editor: the four up/downshift lines in one table and one graph. Points are dragged in the
// graph or typed in the table; the hysteresis band of each gear pair is shaded; the order and minimum-
// hysteresis rules (schedule-model.js) are checked on every change, before anything is saved.
import { el, clear, fmtNum, toast, deepCopy } from '../util.js';
import { react, purge, baseLayout, axisStyle } from './plots.js';
import { parseNumber, roundSig } from './grid-model.js';
import { LINES, PAIRS, MIN_HYSTERESIS, checkSchedule, scheduleTable, bandPolygon } from '../schedule-model.js';

const LINE_STYLE = {
  SHFT_Up12_kmh: { color: '#4fa3ff', dash: 'solid' },
  SHFT_Dn21_kmh: { color: '#4fa3ff', dash: 'dash' },
  SHFT_Up23_kmh: { color: '#ff9f43', dash: 'solid' },
  SHFT_Dn32_kmh: { color: '#ff9f43', dash: 'dash' },
};
const BAND_FILL = { '1↔2': 'rgba(79,163,255,0.16)', '2↔3': 'rgba(255,159,67,0.16)' };
const DRAG_PX = 12;

export class ScheduleEditor {
  /**
   * `opts`: {work, base, onChange(names), readonly}. `work`/`base` are the editor's parameter dicts; the
   * schedule edits `work[line]` in place and reports the lines it changed.
   */
  constructor(host, opts) {
    this.host = host;
    this.opts = opts;
    this.undo = [];
    this.redo = [];
    this.plot = el('div.plot', { 'data-testid': 'schedule-plot', style: { height: '330px' } });
    this.tableHost = el('div.scroll', { 'data-testid': 'schedule-table' });
    this.problemsHost = el('div', { 'data-testid': 'schedule-problems', 'aria-live': 'polite' });
    this.undoBtn = el('button.btn', { type: 'button', onclick: () => this.step(this.undo, this.redo) }, '↶ Undo');
    this.redoBtn = el('button.btn', { type: 'button', onclick: () => this.step(this.redo, this.undo) }, '↷ Redo');
    this.side = el('div.schedule-side', this.problemsHost, this.tableHost);
    host.append(
      el('div.toolbar', this.undoBtn, this.redoBtn, el('span.sep'),
        el('span.muted.small', 'Drag a point in the graph or type in the table · up lines solid, down lines dashed · shaded: hysteresis band')),
      el('div.schedule-body', el('div.schedule-graph', this.plot), this.side));
    this.onDown = (e) => this.mouseDown(e);
    this.plot.addEventListener('mousedown', this.onDown, true);
    this.render();
  }

  destroy() { purge(this.plot); }

  get work() { return this.opts.work; }

  minHysteresis() {
    const p = this.work[MIN_HYSTERESIS];
    return p && Number.isFinite(p.values) ? p.values : null;
  }

  snapshot() { return Object.fromEntries(LINES.map((l) => [l.name, deepCopy(this.work[l.name].values)])); }

  restore(s) { for (const [n, v] of Object.entries(s)) this.work[n].values = v; }

  push() { this.undo.push(this.snapshot()); if (this.undo.length > 200) this.undo.shift(); this.redo = []; }

  step(from, to) {
    if (!from.length) return;
    to.push(this.snapshot());
    this.restore(from.pop());
    this.changed(LINES.map((l) => l.name));
  }

  changed(names) {
    this.render();
    if (this.opts.onChange) this.opts.onChange(names);
  }

  problems() { return checkSchedule(this.work, this.minHysteresis()); }

  render() {
    this.undoBtn.disabled = !this.undo.length;
    this.redoBtn.disabled = !this.redo.length;
    const probs = this.problems();
    this.renderTable(probs);
    this.renderProblems(probs);
    this.drawPlot(probs);
  }

  renderProblems(probs) {
    clear(this.problemsHost);
    if (!probs.length) {
      this.problemsHost.append(el('div.small.ok-text', { 'data-state': 'ok' }, '✓ every downshift line lies below its upshift line, with at least the minimum hysteresis'));
      return;
    }
    const order = probs.filter((p) => p.kind === 'order');
    const box = el(order.length ? 'div.errorbox' : 'div.warnbox', { role: 'alert', 'data-state': order.length ? 'bad' : 'warn' },
      el('strong', order.length ? `${order.length} rule(s) broken — the server will refuse this version:` : 'Narrow hysteresis:'),
      el('ul.problems', probs.map((p) => el('li', { 'data-kind': p.kind }, p.message))));
    this.problemsHost.append(box);
  }

  renderTable(probs) {
    const rows = scheduleTable(this.work);
    const bad = new Map();
    for (const p of probs) bad.set(`${p.parameter}:${p.cell[0]}`, p);
    const minH = this.minHysteresis();
    const cols = [LINES[0], LINES[1], '1↔2', LINES[2], LINES[3], '2↔3'];
    const head = el('tr', el('th.num', 'pedal [%]'), cols.map((c) => (typeof c === 'string'
      ? el('th.num', { title: 'upshift − downshift at this pedal' }, `hyst. ${c} [km/h]`)
      : el('th.num', el('span.legend-swatch', { style: { background: LINE_STYLE[c.name].color } }), `${c.label} [km/h]`))));
    const body = el('tbody');
    rows.forEach((row) => {
      const tr = el('tr', { 'data-pedal': row.pedal });
      tr.append(el('td.num.mono', fmtNum(row.pedal, 5)));
      for (const c of cols) {
        if (typeof c === 'string') {
          const h = row.hysteresis[c];
          const narrow = Number.isFinite(minH) && h < minH;
          tr.append(el(`td.num.mono${h <= 0 ? '.bad-text' : narrow ? '.warn-text' : '.muted'}`, { 'data-hyst': c }, fmtNum(h, 4)));
          continue;
        }
        const i = row.index[c.name];
        if (i === null) { tr.append(el('td.num.muted', { title: `${c.name} has no breakpoint at this pedal` }, '·')); continue; }
        const v = row.values[c.name];
        const base = this.opts.base[c.name];
        const changed = base && base.values[i] !== v;
        const prob = bad.get(`${c.name}:${i}`);
        const input = el('input.sched-input', {
          type: 'text', inputmode: 'decimal', value: String(v), 'data-testid': `sched-${c.name}-${i}`,
          'aria-label': `${c.label} at pedal ${row.pedal} %`, disabled: this.opts.readonly,
          class: `sched-input${changed ? ' changed' : ''}${prob ? (prob.kind === 'order' ? ' invalid' : ' narrow') : ''}`,
          title: prob ? prob.message : changed ? `changed: ${fmtNum(base.values[i], 6)} → ${fmtNum(v, 6)}` : c.name,
        });
        input.addEventListener('change', () => {
          const nv = parseNumber(input.value);
          if (!Number.isFinite(nv)) { toast(`"${input.value}" is not a number`, 'error'); input.value = String(v); return; }
          if (nv === this.work[c.name].values[i]) return;
          this.push();
          this.work[c.name].values[i] = roundSig(nv);
          this.changed([c.name]);
        });
        tr.append(el('td.num', input));
      }
      body.append(tr);
    });
    clear(this.tableHost);
    this.tableHost.append(el('table.data.schedule', el('thead', head), body));
  }

  figure(probs) {
    const data = [];
    for (const [dn, up, label] of PAIRS) {
      const band = bandPolygon(this.work, dn, up);
      data.push({ x: band.x, y: band.y, fill: 'toself', fillcolor: BAND_FILL[label], line: { width: 0 }, mode: 'lines',
        name: `hysteresis ${label}`, hoverinfo: 'skip', meta: { band: label } });
    }
    const bad = new Set(probs.filter((p) => p.kind === 'order').map((p) => `${p.parameter}:${p.cell[0]}`));
    for (const l of LINES) {
      const p = this.work[l.name];
      const st = LINE_STYLE[l.name];
      data.push({ x: p.x, y: p.values, name: `${l.label} (${l.name})`, mode: 'lines+markers',
        line: { color: st.color, dash: st.dash, width: 2 },
        marker: { size: p.values.map((_, i) => (bad.has(`${l.name}:${i}`) ? 13 : 9)), color: p.values.map((_, i) => (bad.has(`${l.name}:${i}`) ? '#ff5d6c' : st.color)),
          line: { color: '#0d1117', width: 1 } },
        hovertemplate: `${l.label}: %{y:.2f} km/h at %{x} %<extra></extra>`, meta: { line: l.name } });
      const b = this.opts.base[l.name];
      if (b && JSON.stringify(b.values) !== JSON.stringify(p.values)) {
        data.push({ x: b.x, y: b.values, name: `${l.label} saved`, mode: 'lines', line: { color: st.color, dash: 'dot', width: 1 },
          opacity: 0.5, hoverinfo: 'skip', showlegend: false, meta: { base: l.name } });
      }
    }
    const ax = axisStyle();
    const layout = baseLayout({
      margin: { l: 55, r: 12, t: 44, b: 40 },
      xaxis: { ...ax, title: { text: 'pedal [%]' }, fixedrange: true },
      yaxis: { ...ax, title: { text: 'vehicle speed [km/h]' }, fixedrange: true, ...(this.yRange ? { range: this.yRange, autorange: false } : {}) },
      legend: { orientation: 'h', y: 1.01, yanchor: 'bottom', x: 0, font: { size: 10 } },
      dragmode: false,
    });
    return { data, layout };
  }

  async drawPlot(probs = this.problems()) {
    const { data, layout } = this.figure(probs);
    try {
      await react(this.plot, data, layout, { displayModeBar: false, responsive: true });
      this.plot.dataset.rendered = '1';
    } catch (e) { console.warn('schedule plot failed', e); }
  }

  /** The data point under a mouse event (within DRAG_PX): {name, i} or null. */
  pick(e) {
    const fl = this.plot._fullLayout;
    if (!fl || !fl.xaxis || !fl.yaxis) return null;
    const xa = fl.xaxis; const ya = fl.yaxis;
    const box = this.plot.getBoundingClientRect();
    const px = e.clientX - box.left - xa._offset; const py = e.clientY - box.top - ya._offset;
    let best = null;
    for (const l of LINES) {
      const p = this.work[l.name];
      p.x.forEach((x, i) => {
        const d = Math.hypot(xa.l2p(x) - px, ya.l2p(p.values[i]) - py);
        if (d <= DRAG_PX && (!best || d < best.d)) best = { name: l.name, i, d };
      });
    }
    return best;
  }

  mouseDown(e) {
    if (this.opts.readonly || e.button !== 0) return;
    const hit = this.pick(e);
    if (!hit) return;
    e.preventDefault();
    e.stopPropagation();
    const ya = this.plot._fullLayout.yaxis;
    this.yRange = [...ya.range];
    const before = this.snapshot();
    const box = this.plot.getBoundingClientRect();
    let moved = false;
    this.plot.dataset.dragging = hit.name;
    const move = (ev) => {
      const v = roundSig(Math.round(ya.p2l(ev.clientY - box.top - ya._offset) * 10) / 10);
      if (!Number.isFinite(v) || v === this.work[hit.name].values[hit.i]) return;
      this.work[hit.name].values[hit.i] = v;
      moved = true;
      this.drawPlot();
    };
    const up = () => {
      window.removeEventListener('mousemove', move, true);
      window.removeEventListener('mouseup', up, true);
      delete this.plot.dataset.dragging;
      this.yRange = null;
      if (moved) {
        this.undo.push(before); this.redo = [];
        this.changed([hit.name]);
      } else this.drawPlot();
    };
    window.addEventListener('mousemove', move, true);
    window.addEventListener('mouseup', up, true);
  }
}
