// plotly.js loading (classic <script> from /vendor, on demand) and the shared plot theme.

let loading = null;

/** Loads /vendor/plotly.min.js once with a classic script tag; resolves window.Plotly. */
export function ensurePlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!loading) {
    loading = new Promise((resolve, reject) => {
      const s = document.createElement('script');
      s.src = '/vendor/plotly.min.js';
      s.async = true;
      s.onload = () => resolve(window.Plotly);
      s.onerror = () => { loading = null; reject(new Error('could not load /vendor/plotly.min.js')); };
      document.head.append(s);
    });
  }
  return loading;
}

export function preloadPlotly() {
  ensurePlotly().catch((e) => console.warn(e.message));
}

export const COLORS = ['#4fa3ff', '#ff9f43', '#2ed47a', '#e85d75', '#b48cff', '#f7d154', '#3fd0d4', '#c0c7d1'];

export const THEME = {
  paper_bgcolor: '#1b2129',
  plot_bgcolor: '#161b22',
  font: { family: 'Inter, "Segoe UI", system-ui, sans-serif', size: 11, color: '#c9d1d9' },
  grid: '#2a323d',
  zero: '#3a4452',
};

export function baseLayout(extra = {}) {
  const ax = { gridcolor: THEME.grid, zerolinecolor: THEME.zero, linecolor: '#3a4452', automargin: true };
  return {
    paper_bgcolor: THEME.paper_bgcolor,
    plot_bgcolor: THEME.plot_bgcolor,
    font: THEME.font,
    margin: { l: 55, r: 15, t: 28, b: 40 },
    xaxis: { ...ax, ...(extra.xaxis || {}) },
    yaxis: { ...ax, ...(extra.yaxis || {}) },
    legend: { orientation: 'h', y: 1.12, x: 0, bgcolor: 'rgba(0,0,0,0)' },
    hoverlabel: { bgcolor: '#0d1117', bordercolor: '#3a4452', font: { color: '#e6edf3' } },
    ...Object.fromEntries(Object.entries(extra).filter(([k]) => k !== 'xaxis' && k !== 'yaxis')),
  };
}

export const axisStyle = () => ({ gridcolor: THEME.grid, zerolinecolor: THEME.zero, linecolor: '#3a4452', automargin: true });

export const PLOT_CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ['lasso2d', 'select2d'] };

/** Plotly.react into `div` (loading plotly first). */
export async function react(div, data, layout, config = {}) {
  const Plotly = await ensurePlotly();
  return Plotly.react(div, data, layout, { ...PLOT_CONFIG, ...config });
}

export function purge(div) {
  if (window.Plotly && div) {
    try { window.Plotly.purge(div); } catch { /* already gone */ }
  }
}

/** Diverging-free sequential colourscale for calibration heat maps (readable on dark backgrounds). */
export const HEAT_SCALE = [
  [0, '#313695'], [0.2, '#4575b4'], [0.4, '#74add1'], [0.5, '#abd9e9'],
  [0.6, '#fee090'], [0.75, '#fdae61'], [0.9, '#f46d43'], [1, '#d73027'],
];

let glInfo = null;
/** The WebGL renderer string ("" when WebGL is unavailable); software renderers are flagged. */
export function webglInfo() {
  if (glInfo) return glInfo;
  let renderer = '';
  try {
    const c = document.createElement('canvas');
    const g = c.getContext('webgl');
    if (g) {
      const ext = g.getExtension('WEBGL_debug_renderer_info');
      renderer = ext ? String(g.getParameter(ext.UNMASKED_RENDERER_WEBGL)) : 'webgl';
      const lose = g.getExtension('WEBGL_lose_context');
      if (lose) lose.loseContext();
    }
  } catch { renderer = ''; }
  glInfo = { renderer, software: !renderer || /swiftshader|llvmpipe|software|basic render/i.test(renderer) };
  return glInfo;
}

/**
 * Trace type for long time series: 'scattergl' when the GPU renders WebGL and the traces are long,
 * else SVG 'scatter' (plotly simplifies SVG paths only below one pixel, so no sample that shows —
 * a shift dip, a gear step — is dropped). `pref` = 'auto' | 'svg' | 'webgl'.
 */
export function lineTraceType(samplesPerTrace, totalPoints, pref = 'auto') {
  if (pref === 'svg') return 'scatter';
  if (pref === 'webgl') return 'scattergl';
  const { software } = webglInfo();
  if (software) return 'scatter';
  return samplesPerTrace > 20000 || totalPoints > 400000 ? 'scattergl' : 'scatter';
}
