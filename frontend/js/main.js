// Entry point: routing, author field, server status, performance marks.
import { api } from './api.js';
import { startRouter } from './router.js';
import { clear, errorBox } from './util.js';
import { preloadPlotly } from './components/plots.js';

window.__shiftcal = { firstRender: null, renders: [], ready: false };

const routes = {
  calibrations: () => import('./views/calibrations.js'),
  edit: () => import('./views/editor.js'),
  fuzzy: () => import('./views/fuzzy.js'),
  run: () => import('./views/run.js'),
  compare: () => import('./views/compare.js'),
  sweeps: () => import('./views/sweeps.js'),
};

const author = document.getElementById('author-input');
author.value = localStorage.getItem('shiftcal.author') || 'engineer';
author.addEventListener('change', () => localStorage.setItem('shiftcal.author', author.value.trim() || 'engineer'));

const app = document.getElementById('app');

async function mount(mod, route, isCurrent) {
  for (const a of document.querySelectorAll('.mainnav a')) {
    a.classList.toggle('active', a.dataset.nav === route.view);
    if (a.dataset.nav === route.view) a.setAttribute('aria-current', 'page'); else a.removeAttribute('aria-current');
  }
  const t0 = performance.now();
  clear(app);
  app.dataset.view = route.view;
  app.removeAttribute('data-ready');
  let cleanup = null;
  try {
    cleanup = await mod.render(app, route, { isCurrent });
  } catch (e) {
    console.warn(e);
    app.append(errorBox(e, 'Could not show this view'));
  }
  if (!isCurrent()) return cleanup;
  const t1 = performance.now();
  window.__shiftcal.renders.push({ view: route.view, ms: t1 - t0 });
  app.dataset.route = location.hash;
  app.dataset.ready = '1';
  window.__shiftcal.readyAt = t1; // ms since this document's navigation started (bench/ui_speed.py)
  if (window.__shiftcal.firstRender === null) {
    // time from navigation start to the first view painted with its data
    requestAnimationFrame(() => {
      window.__shiftcal.firstRender = performance.now();
      window.__shiftcal.ready = true;
      // fetch plotly in the background once the first view is on screen
      setTimeout(preloadPlotly, 50);
    });
  }
  return cleanup;
}

startRouter(routes, mount);

async function pollHealth() {
  const dot = document.getElementById('server-status');
  try {
    const h = await api.health();
    dot.className = 'status-dot ok';
    dot.title = `server ok, version ${h.version}`;
  } catch (e) {
    dot.className = 'status-dot bad';
    dot.title = `server unreachable: ${e.message}`;
  }
}
pollHealth();
setInterval(pollHealth, 15000);
