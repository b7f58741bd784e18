// Entry point: sign-in, routing, the signed-in user and sign-out, server status, performance marks.
import { api, setCsrfToken, setUnauthorizedHandler } from './api.js';
import { startRouter } from './router.js';
import { clear, errorBox, userMay } from './util.js';
import { preloadPlotly } from './components/plots.js';

window.__shiftcal = { firstRender: null, renders: [], ready: false, user: null };

const routes = {
  calibrations: () => import('./views/calibrations.js'),
  edit: () => import('./views/editor.js'),
  fuzzy: () => import('./views/fuzzy.js'),
  run: () => import('./views/run.js'),
  compare: () => import('./views/compare.js'),
  sweeps: () => import('./views/sweeps.js'),
  account: () => import('./views/account.js'),
  audit: () => import('./views/audit.js'),
};

function showUser(me) {
  window.__shiftcal.user = me;
  setCsrfToken(me.csrf_token);
  const name = document.getElementById('user-name');
  name.textContent = me.display_name || me.name;
  name.append(Object.assign(document.createElement('span'), { className: 'role muted small', textContent: me.role }));
  name.title = `signed in as ${me.name} (${me.role}); your account and API tokens`;
  name.hidden = false;
  const out = document.getElementById('sign-out');
  out.hidden = me.via !== 'session';
  out.onclick = async () => {
    try { await api.logout(); } catch (e) { console.warn('sign-out failed', e); }
    location.reload();
  };
  for (const a of document.querySelectorAll('[data-min-role]')) a.hidden = !userMay(a.dataset.minRole);
}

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

async function start() {
  let me = null;
  try {
    me = await api.me();
  } catch (e) {
    if (e.status !== 401) {
      app.append(errorBox(e, 'The server does not answer'));
      return;
    }
  }
  if (!me) {
    const { renderLogin } = await import('./views/login.js');
    await renderLogin(app);
    return;
  }
  showUser(me);
  // a session that expires or is revoked while the page is open: back to the sign-in page
  setUnauthorizedHandler(() => { if (window.__shiftcal.user && window.__shiftcal.user.via === 'session') location.reload(); });
  startRouter(routes, mount);
}
start();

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
