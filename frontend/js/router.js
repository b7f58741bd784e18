// Hash router: "#/edit/<name>/<version>?param=X" → {view: "edit", args: [name, version], query}.

export function parseHash(hash = location.hash) {
  let h = hash.replace(/^#\/?/, '');
  let query = new URLSearchParams();
  const qi = h.indexOf('?');
  if (qi >= 0) {
    query = new URLSearchParams(h.slice(qi + 1));
    h = h.slice(0, qi);
  }
  const parts = h.split('/').filter(Boolean).map(decodeURIComponent);
  return { view: parts[0] || 'calibrations', args: parts.slice(1), query, hash: `#/${h}` };
}

export function href(view, args = [], query = null) {
  let s = `#/${[view, ...args.map((a) => encodeURIComponent(String(a)))].join('/')}`;
  if (query) {
    const q = new URLSearchParams(query).toString();
    if (q) s += `?${q}`;
  }
  return s;
}

export function navigate(view, args = [], query = null, { replace = false } = {}) {
  const h = href(view, args, query);
  // the view on screen is stale from here on, even before the (asynchronous) hashchange event
  document.getElementById('app')?.removeAttribute('data-ready');
  if (replace) {
    history.replaceState(null, '', h);
    window.dispatchEvent(new HashChangeEvent('hashchange'));
  } else {
    location.hash = h;
  }
}

/** Starts routing: `routes` maps a view name to an async loader returning {render}. */
export function startRouter(routes, mount) {
  let cleanup = null;
  let seq = 0;
  async function go() {
    const route = parseHash();
    const my = ++seq;
    document.getElementById('app')?.removeAttribute('data-ready');
    if (typeof cleanup === 'function') {
      try { cleanup(); } catch (e) { console.warn('view cleanup failed', e); }
    }
    cleanup = null;
    const loader = routes[route.view] || routes.calibrations;
    const mod = await loader();
    if (my !== seq) return;
    cleanup = await mount(mod, route, () => my === seq);
  }
  window.addEventListener('hashchange', go);
  return go();
}
