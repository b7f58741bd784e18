// The 3-D view of a map, drawn with Canvas 2D: a shaded, colour-mapped mesh in an orthographic projection
// (painter's algorithm), a floor box with ticks, drag (or the arrow keys) to turn it, double-click to reset.
// No WebGL: with software rendering (SwiftShader, no GPU) plotly's WebGL surface takes seconds to set up its
// scene, this draws a 64 × 64 mesh in a few milliseconds. A map finer than the panel's pixels can show is
// drawn on every k-th breakpoint (the last one kept, so the mesh's corners are real cells), and the note
// says so; the read-out under the mouse names the exact cell of the full grid and its stored value.
import { fmtNum } from '../util.js';
import { HEAT_SCALE, THEME } from './plots.js';

export const SURFACE_MAX_POINTS = 64;
const DEG = Math.PI / 180;
export const DEFAULT_VIEW = { az: -40 * DEG, el: 28 * DEG };

/** Indices 0, k, 2k, … and the last one, with k chosen so that at most `n` remain (the last one included). */
export function every(len, n) {
  const step = Math.max(1, Math.ceil((len - 1) / Math.max(1, n - 1)));
  const idx = [];
  for (let i = 0; i < len; i += step) idx.push(i);
  if (idx[idx.length - 1] !== len - 1) idx.push(len - 1);
  return { idx, step };
}

/** "Nice" tick values (1, 2, 5 × 10^k) covering [lo, hi], about `n` of them. */
export function niceTicks(lo, hi, n = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / Math.max(1, n - 1);
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

function hexRgb(h) { return [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)); }
const STOPS = HEAT_SCALE.map(([t, c]) => [t, hexRgb(c)]);
/** [r, g, b] of the heat scale at t ∈ [0, 1]. */
export function heatRgb(t) {
  const u = Math.max(0, Math.min(1, Number.isFinite(t) ? t : 0.5));
  for (let k = 1; k < STOPS.length; k += 1) {
    if (u <= STOPS[k][0]) {
      const [t0, c0] = STOPS[k - 1]; const [t1, c1] = STOPS[k];
      const f = t1 > t0 ? (u - t0) / (t1 - t0) : 0;
      return c0.map((v, i) => v + (c1[i] - v) * f);
    }
  }
  return STOPS[STOPS.length - 1][1];
}

/** Orthographic projection of normalised (x, y, z) ∈ [-1, 1]³ for a view {az, el}: [sx, sy, depth]. */
export function project(x, y, z, view) {
  const ca = Math.cos(view.az); const sa = Math.sin(view.az);
  const ce = Math.cos(view.el); const se = Math.sin(view.el);
  const xr = x * ca - y * sa;
  const yr = x * sa + y * ca; // away from the viewer
  return [xr, z * ce + yr * se, yr * ce - z * se];
}

/**
 * A Canvas 2D surface of a map in `host` (its height is the panel's). `setMap(p)` shows a parameter
 * ({x, y, values, x_label, y_label, unit, unit_x, unit_y}); `pick(clientX, clientY)` is the read-out under
 * a screen point (null off the surface); `host.dataset` carries mesh, source and drawMs for the tests.
 */
export class SurfaceView {
  constructor(host) {
    this.host = host;
    this.view = { ...DEFAULT_VIEW };
    this.note = document.createElement('div');
    this.note.className = 'surface-note small muted';
    this.note.dataset.testid = 'surface-note';
    this.canvas = document.createElement('canvas');
    this.canvas.className = 'surface-canvas';
    this.canvas.tabIndex = 0;
    this.canvas.setAttribute('role', 'img');
    this.canvas.dataset.testid = 'surface-canvas';
    this.tip = document.createElement('div');
    this.tip.className = 'surface-tip';
    this.tip.dataset.testid = 'surface-readout';
    this.tip.hidden = true;
    host.classList.add('surface-host');
    host.surface = this;
    host.append(this.note, this.canvas, this.tip);
    this.quads = null;
    this.p = null;
    this.drag = null;
    this.frame = 0;
    this.canvas.addEventListener('mousedown', (e) => { this.drag = { x: e.clientX, y: e.clientY, az: this.view.az, el: this.view.el }; e.preventDefault(); });
    this.onMove = (e) => this.mouseMove(e);
    this.onUp = () => { this.drag = null; };
    window.addEventListener('mousemove', this.onMove);
    window.addEventListener('mouseup', this.onUp);
    this.canvas.addEventListener('mouseleave', () => { if (!this.drag) this.tip.hidden = true; });
    this.canvas.addEventListener('dblclick', () => { this.view = { ...DEFAULT_VIEW }; this.request(); });
    this.canvas.addEventListener('keydown', (e) => {
      const d = { ArrowLeft: [-5, 0], ArrowRight: [5, 0], ArrowUp: [0, 5], ArrowDown: [0, -5] }[e.key];
      if (!d) return;
      e.preventDefault();
      this.turn(d[0] * DEG, d[1] * DEG);
    });
    this.resizer = typeof ResizeObserver === 'function' ? new ResizeObserver(() => this.request()) : null;
    if (this.resizer) this.resizer.observe(host);
  }

  destroy() {
    window.removeEventListener('mousemove', this.onMove);
    window.removeEventListener('mouseup', this.onUp);
    if (this.resizer) this.resizer.disconnect();
    cancelAnimationFrame(this.frame);
    this.host.classList.remove('surface-host');
    delete this.host.surface;
    this.note.remove(); this.canvas.remove(); this.tip.remove();
  }

  /** Turns the view by d_az, d_el (radians); the elevation stays within 0…89°. */
  turn(dAz, dEl) {
    this.view.az += dAz;
    this.view.el = Math.max(0, Math.min(89 * DEG, this.view.el + dEl));
    this.request();
  }

  request() {
    cancelAnimationFrame(this.frame);
    this.frame = requestAnimationFrame(() => this.draw());
  }

  /** Shows map `p` (drawn at once). */
  setMap(p, { maxPoints = SURFACE_MAX_POINTS } = {}) {
    this.p = p;
    const ix = every(p.x.length, maxPoints); const iy = every(p.y.length, maxPoints);
    let lo = Infinity; let hi = -Infinity;
    for (const row of p.values) for (const v of row) { if (v < lo) lo = v; if (v > hi) hi = v; }
    if (!(hi >= lo)) { lo = 0; hi = 1; }
    this.mesh = { ix: ix.idx, iy: iy.idx, step: Math.max(ix.step, iy.step), lo, hi };
    const full = `${p.x.length} × ${p.y.length}`;
    const shown = `${ix.idx.length} × ${iy.idx.length}`;
    this.note.textContent = shown === full ? `3-D surface, ${full} breakpoints · drag to turn`
      : `3-D: display decimated from ${full} to ${shown} (every ${this.mesh.step}th breakpoint) · read-out from the full grid · drag to turn`;
    this.host.dataset.source = `${p.x.length}x${p.y.length}`;
    this.host.dataset.mesh = `${ix.idx.length}x${iy.idx.length}`;
    this.host.dataset.zrange = `${lo},${hi}`;
    this.canvas.setAttribute('aria-label', `3-D surface of ${p.name || 'the map'}, ${full} breakpoints`);
    this.draw();
  }

  /** Normalised coordinates of full-grid cell (iy, ix): x, y ∈ [-1, 1], z ∈ [-0.7, 0.7]. */
  norm(iy, ix) {
    const { p } = this; const { lo, hi } = this.mesh;
    const x0 = p.x[0]; const x1 = p.x[p.x.length - 1]; const y0 = p.y[0]; const y1 = p.y[p.y.length - 1];
    const v = p.values[iy][ix];
    return [x1 > x0 ? ((p.x[ix] - x0) / (x1 - x0)) * 2 - 1 : 0, y1 > y0 ? ((p.y[iy] - y0) / (y1 - y0)) * 2 - 1 : 0,
      hi > lo ? ((v - lo) / (hi - lo)) * 1.4 - 0.7 : 0];
  }

  draw() {
    const t0 = performance.now();
    const { canvas, p } = this;
    if (!p) return;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(120, this.host.clientWidth || 400);
    const h = Math.max(100, (this.host.clientHeight || 270) - this.note.offsetHeight - 2);
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
      canvas.style.width = `${w}px`; canvas.style.height = `${h}px`;
    }
    const g = canvas.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = THEME.paper_bgcolor;
    g.fillRect(0, 0, w, h);
    const { ix, iy, lo, hi } = this.mesh;
    const view = this.view;
    // scale: the projected box (corners of [-1, 1]² × [-0.7, 0.7]) fits the canvas with room for labels
    let minX = Infinity; let maxX = -Infinity; let minY = Infinity; let maxY = -Infinity;
    for (const cx of [-1, 1]) for (const cy of [-1, 1]) for (const cz of [-0.7, 0.7]) {
      const [sx, sy] = project(cx, cy, cz, view);
      minX = Math.min(minX, sx); maxX = Math.max(maxX, sx); minY = Math.min(minY, sy); maxY = Math.max(maxY, sy);
    }
    const pad = { l: 58, r: 58, t: 22, b: 40 };
    const scale = Math.min((w - pad.l - pad.r) / (maxX - minX), (h - pad.t - pad.b) / (maxY - minY));
    const ox = pad.l + ((w - pad.l - pad.r) - (maxX - minX) * scale) / 2 - minX * scale;
    const oy = pad.t + ((h - pad.t - pad.b) - (maxY - minY) * scale) / 2 + maxY * scale;
    const toScreen = (x, y, z) => { const [sx, sy, d] = project(x, y, z, view); return [ox + sx * scale, oy - sy * scale, d]; };
    this.toScreen = toScreen;
    this.drawBox(g, toScreen, lo, hi);
    // vertices of the mesh on screen
    const nx = ix.length; const ny = iy.length;
    const sx = new Float32Array(nx * ny); const sy = new Float32Array(nx * ny); const dz = new Float32Array(nx * ny);
    const nz = new Float32Array(nx * ny); const ok = new Uint8Array(nx * ny);
    for (let j = 0; j < ny; j += 1) {
      for (let i = 0; i < nx; i += 1) {
        const k = j * nx + i;
        const [x, y, z] = this.norm(iy[j], ix[i]);
        ok[k] = Number.isFinite(z) ? 1 : 0;
        const s = toScreen(x, y, ok[k] ? z : 0);
        sx[k] = s[0]; sy[k] = s[1]; dz[k] = s[2]; nz[k] = z;
      }
    }
    // quads, farthest first
    const quads = [];
    for (let j = 0; j < ny - 1; j += 1) {
      for (let i = 0; i < nx - 1; i += 1) {
        const a = j * nx + i; const b = a + 1; const c = a + nx + 1; const d = a + nx;
        if (!(ok[a] && ok[b] && ok[c] && ok[d])) continue;
        quads.push({ i, j, a, b, c, d, depth: (dz[a] + dz[b] + dz[c] + dz[d]) / 4 });
      }
    }
    quads.sort((u, v) => v.depth - u.depth);
    const light = [-0.35, -0.55, 0.76];
    const cellPx = scale * 2 / Math.max(nx, ny);
    g.lineJoin = 'round';
    for (const q of quads) {
      const [xa, ya, za] = this.norm(iy[q.j], ix[q.i]);
      const [xc, yc, zc] = this.norm(iy[q.j + 1], ix[q.i + 1]);
      const [xb, yb, zb] = this.norm(iy[q.j], ix[q.i + 1]);
      const [xd, yd, zd] = this.norm(iy[q.j + 1], ix[q.i]);
      // normal from the diagonals (a→c) × (b→d), for Lambert shading with a fixed light
      const u = [xc - xa, yc - ya, zc - za]; const v = [xd - xb, yd - yb, zd - zb];
      const n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
      const len = Math.hypot(n[0], n[1], n[2]) || 1;
      const lam = Math.abs((n[0] * light[0] + n[1] * light[1] + n[2] * light[2]) / len);
      const shade = 0.55 + 0.45 * lam;
      const zm = (nz[q.a] + nz[q.b] + nz[q.c] + nz[q.d]) / 4;
      const rgb = heatRgb((zm + 0.7) / 1.4).map((c) => Math.round(c * shade));
      const col = `rgb(${rgb[0]},${rgb[1]},${rgb[2]})`;
      g.beginPath();
      g.moveTo(sx[q.a], sy[q.a]); g.lineTo(sx[q.b], sy[q.b]); g.lineTo(sx[q.c], sy[q.c]); g.lineTo(sx[q.d], sy[q.d]);
      g.closePath();
      g.fillStyle = col;
      g.fill();
      // the mesh lines where cells are large enough to show them, else the fill's own colour (no seams)
      g.strokeStyle = cellPx > 7 ? 'rgba(13,17,23,0.55)' : col;
      g.lineWidth = cellPx > 7 ? 0.6 : 0.5;
      g.stroke();
    }
    this.quads = quads;
    this.screen = { sx, sy, nx };
    const ms = performance.now() - t0;
    this.host.dataset.drawMs = ms.toFixed(1);
    this.host.dataset.quads = String(quads.length);
    this.host.dataset.view = `${(view.az / DEG).toFixed(0)},${(view.el / DEG).toFixed(0)}`;
    this.host.dataset.ready = '1';
  }

  /** Floor, the back walls' edges and ticks with axis values on the three axes. */
  drawBox(g, toScreen, lo, hi) {
    const { p } = this;
    const line = (a, b, color = THEME.grid, width = 1) => {
      const s = toScreen(...a); const t = toScreen(...b);
      g.strokeStyle = color; g.lineWidth = width; g.beginPath(); g.moveTo(s[0], s[1]); g.lineTo(t[0], t[1]); g.stroke();
    };
    const z0 = -0.7; const z1 = 0.7;
    // the floor corner nearest the viewer, and the back corner for the z axis
    const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]];
    const depth = corners.map(([x, y]) => toScreen(x, y, z0)[2]);
    const near = depth.indexOf(Math.min(...depth));
    const far = depth.indexOf(Math.max(...depth));
    for (let k = 0; k < 4; k += 1) line([...corners[k], z0], [...corners[(k + 1) % 4], z0], '#3a4452');
    const [fx, fy] = corners[far];
    line([fx, fy, z0], [fx, fy, z1], '#3a4452');
    for (const [cx, cy] of [corners[(far + 1) % 4], corners[(far + 3) % 4]]) {
      line([cx, cy, z0], [cx, cy, z1], THEME.grid);
      line([fx, fy, z1], [cx, cy, z1], THEME.grid);
    }
    g.font = `10px ${THEME.font.family}`;
    g.fillStyle = '#9aa4ae';
    const label = (pos, text, align = 'center', base = 'top') => {
      const s = toScreen(...pos); g.textAlign = align; g.textBaseline = base; g.fillText(text, s[0], s[1]);
    };
    // x ticks along the floor edge y = ±1 nearer the viewer, y ticks along x = ±1 nearer the viewer
    const [nxC, nyC] = corners[near];
    const x0 = p.x[0]; const x1 = p.x[p.x.length - 1]; const y0 = p.y[0]; const y1 = p.y[p.y.length - 1];
    const nxp = (v) => (x1 > x0 ? ((v - x0) / (x1 - x0)) * 2 - 1 : 0);
    const nyp = (v) => (y1 > y0 ? ((v - y0) / (y1 - y0)) * 2 - 1 : 0);
    for (const v of niceTicks(Math.min(x0, x1), Math.max(x0, x1), 5)) label([nxp(v), nyC * 1.12, z0], fmtNum(v, 4));
    for (const v of niceTicks(Math.min(y0, y1), Math.max(y0, y1), 5)) label([nxC * 1.14, nyp(v), z0], fmtNum(v, 4));
    g.fillStyle = '#c9d1d9';
    label([0, nyC * 1.45, z0], `${p.x_label || 'x'}${p.unit_x ? ` [${p.unit_x}]` : ''}`);
    label([nxC * 1.62, 0, z0], `${p.y_label || 'y'}${p.unit_y ? ` [${p.unit_y}]` : ''}`);
    g.fillStyle = '#9aa4ae';
    const nzp = (v) => (hi > lo ? ((v - lo) / (hi - lo)) * 1.4 - 0.7 : 0);
    const zs = niceTicks(lo, hi, 5).filter((v) => v >= lo - 1e-12 && v <= hi + 1e-12);
    const side = toScreen(fx, fy, z0)[0] < toScreen(0, 0, z0)[0] ? 'right' : 'left';
    const off = side === 'right' ? -6 : 6;
    for (const v of zs) {
      const s = toScreen(fx, fy, nzp(v));
      g.textAlign = side; g.textBaseline = 'middle'; g.fillText(fmtNum(v, 4), s[0] + off, s[1]);
    }
    if (p.unit) label([fx, fy, z1 + 0.12], `[${p.unit}]`, 'center', 'bottom');
  }

  /** The full grid's cell under screen point (clientX, clientY): {iy, ix, x, y, value} or null. */
  pick(clientX, clientY) {
    if (!this.quads) return null;
    const r = this.canvas.getBoundingClientRect();
    const px = clientX - r.left; const py = clientY - r.top;
    const { sx, sy } = this.screen;
    const { ix, iy } = this.mesh;
    // nearest quad first (reverse painter order); inside test on its two triangles with barycentric weights
    for (let k = this.quads.length - 1; k >= 0; k -= 1) {
      const q = this.quads[k];
      for (const [p0, p1, p2, uv] of [[q.a, q.b, q.c, [[0, 0], [1, 0], [1, 1]]], [q.a, q.c, q.d, [[0, 0], [1, 1], [0, 1]]]]) {
        const det = (sy[p1] - sy[p2]) * (sx[p0] - sx[p2]) + (sx[p2] - sx[p1]) * (sy[p0] - sy[p2]);
        if (!det) continue;
        const l0 = ((sy[p1] - sy[p2]) * (px - sx[p2]) + (sx[p2] - sx[p1]) * (py - sy[p2])) / det;
        const l1 = ((sy[p2] - sy[p0]) * (px - sx[p2]) + (sx[p0] - sx[p2]) * (py - sy[p2])) / det;
        const l2 = 1 - l0 - l1;
        if (l0 < -1e-6 || l1 < -1e-6 || l2 < -1e-6) continue;
        const u = l0 * uv[0][0] + l1 * uv[1][0] + l2 * uv[2][0];
        const v = l0 * uv[0][1] + l1 * uv[1][1] + l2 * uv[2][1];
        const gx = Math.round(ix[q.i] + u * (ix[q.i + 1] - ix[q.i]));
        const gy = Math.round(iy[q.j] + v * (iy[q.j + 1] - iy[q.j]));
        return { iy: gy, ix: gx, x: this.p.x[gx], y: this.p.y[gy], value: this.p.values[gy][gx] };
      }
    }
    return null;
  }

  mouseMove(e) {
    if (this.drag) {
      const dx = e.clientX - this.drag.x; const dy = e.clientY - this.drag.y;
      this.view.az = this.drag.az - dx * 0.6 * DEG;
      this.view.el = Math.max(0, Math.min(89 * DEG, this.drag.el + dy * 0.4 * DEG));
      this.request();
      return;
    }
    if (e.target !== this.canvas) return;
    const hit = this.pick(e.clientX, e.clientY);
    if (!hit) { this.tip.hidden = true; return; }
    const { p } = this;
    this.tip.hidden = false;
    this.tip.dataset.cell = `${hit.iy},${hit.ix}`;
    this.tip.textContent = `${p.y_label || 'y'} ${fmtNum(hit.y, 6)}${p.unit_y ? ` ${p.unit_y}` : ''} · ${p.x_label || 'x'} ${fmtNum(hit.x, 6)}${p.unit_x ? ` ${p.unit_x}` : ''}\n`
      + `${fmtNum(hit.value, 8)}${p.unit ? ` ${p.unit}` : ''}   cell [${hit.iy}, ${hit.ix}]`;
    // beside the pointer, kept inside the panel (left of the pointer near the right edge)
    const r = this.host.getBoundingClientRect();
    const x = e.clientX - r.left; const tw = this.tip.offsetWidth;
    this.tip.style.left = `${Math.max(0, x + 12 + tw > r.width ? x - 12 - tw : x + 12)}px`;
    this.tip.style.top = `${e.clientY - r.top + 14}px`;
  }
}
