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

// ---- leaving a view with unsaved edits ----
// A view with edits registers a guard: guard(targetHash) returns null (nothing to lose, or the target is
// the same document) or {message, discard()}. The router then asks before it leaves: stay, leave (the
// draft stays in local storage and is offered back), or discard the edits and leave.
let leaveGuard = null;
let shownHash = null;
let asking = false;

export function setLeaveGuard(fn) { leaveGuard = fn; }

/** A view changed the address itself (history.replaceState, e.g. ?param=): the guard reverts to it. */
export function noteHash(h = location.hash) { shownHash = h; }

async function askLeave(info) {
  const { modal, el } = await import('./util.js');
  return modal('Leave with unsaved edits?', [
    el('p', info.message),
    el('p.small.muted', 'Leaving keeps them as a draft in this browser, offered back when you return.'),
  ], [
    { label: 'Discard edits and leave', value: 'discard', testid: 'leave-discard' },
    { label: 'Leave (keep draft)', value: 'leave', testid: 'leave-keep' },
    { label: 'Stay', value: 'stay', primary: true, testid: 'leave-stay' },
  ]);
}

/** Starts routing: `routes` maps a view name to an async loader returning {render}. */
export function startRouter(routes, mount) {
  let cleanup = null;
  let seq = 0;
  async function go() {
    const target = location.hash;
    if (leaveGuard && shownHash !== null && target !== shownHash) {
      if (asking) return;
      const info = leaveGuard(target);
      if (info) {
        const back = shownHash;
        history.replaceState(null, '', back);
        asking = true;
        let choice;
        try { choice = await askLeave(info); } finally { asking = false; }
        if (choice !== 'leave' && choice !== 'discard') {
          const app = document.getElementById('app');
          if (app && app.dataset.route === back) app.dataset.ready = '1';
          return;
        }
        if (choice === 'discard' && info.discard) info.discard();
        history.replaceState(null, '', target);
      }
    }
    leaveGuard = null;
    shownHash = target;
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
