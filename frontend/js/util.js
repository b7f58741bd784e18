// Small DOM and formatting helpers shared by the views.

/** el('div.cls#id', {attrs}, ...children) — tiny hyperscript. */
export function el(spec, attrs = {}, ...children) {
  const m = spec.match(/^([a-z0-9-]+)?((?:[.#][\w-]+)*)$/i);
  const node = document.createElement((m && m[1]) || 'div');
  if (m && m[2]) {
    for (const part of m[2].match(/[.#][\w-]+/g)) {
      if (part[0] === '.') node.classList.add(part.slice(1));
      else node.id = part.slice(1);
    }
  }
  // a first argument that is not an attribute object is a child (0 and '' included)
  if (attrs !== null && attrs !== undefined && attrs !== false
      && (typeof attrs !== 'object' || attrs instanceof Node || Array.isArray(attrs))) {
    children.unshift(attrs);
    attrs = {};
  }
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') node.addEventListener(k.slice(2).toLowerCase(), v);
    else if (k === 'class') node.className = v;
    else if (k === 'dataset') Object.assign(node.dataset, v);
    else if (k === 'style' && typeof v === 'object') Object.assign(node.style, v);
    else if (k === 'value') node.value = v;
    else if (k === 'checked' || k === 'selected' || k === 'disabled' || k === 'multiple') node[k] = !!v;
    else node.setAttribute(k, v === true ? '' : v);
  }
  appendAll(node, children);
  return node;
}

function appendAll(node, children) {
  for (const c of children) {
    if (c === null || c === undefined || c === false) continue;
    if (Array.isArray(c)) appendAll(node, c);
    else node.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
}

export function clear(node) {
  while (node.firstChild) node.removeChild(node.firstChild);
  return node;
}

let idSeq = 0;
export const uid = (p = 'id') => `${p}-${++idSeq}`;

/** A labelled form field: returns [label, control] wrapped in a div.field. */
export function field(labelText, control, hint) {
  if (!control.id) control.id = uid('f');
  return el('div.field', el('label', { for: control.id }, labelText), control,
    hint ? el('span.hint', hint) : null);
}

export function fmtNum(v, digits = 4) {
  if (v === null || v === undefined || v === '') return '–';
  if (typeof v !== 'number') return String(v);
  if (!Number.isFinite(v)) return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return v.toExponential(2);
  return String(Number(v.toPrecision(digits + (a >= 1000 ? 1 : 0))));
}

export function fmtDate(s) {
  if (!s) return '–';
  const d = new Date(s);
  if (Number.isNaN(d.getTime())) return String(s);
  const p = (n) => String(n).padStart(2, '0');
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())} ${p(d.getHours())}:${p(d.getMinutes())}`;
}

export function toast(msg, kind = 'info', ms = 4000) {
  const host = document.getElementById('toasts');
  const t = el(`div.toast.${kind}`, msg);
  host.append(t);
  setTimeout(() => t.remove(), ms);
}

export const deepCopy = (o) => (o === undefined ? undefined : JSON.parse(JSON.stringify(o)));

export const ROLES = ['viewer', 'engineer', 'releaser', 'admin'];
/** Whether the signed-in user acts with at least `role` (the server checks again; this only hides controls). */
export function userMay(role) {
  const u = window.__shiftcal && window.__shiftcal.user;
  return !!u && ROLES.indexOf(u.role) >= ROLES.indexOf(role);
}

/** The signed-in user's name (the server records it with every change; it is never typed). */
export function getAuthor() {
  return (window.__shiftcal && window.__shiftcal.user && window.__shiftcal.user.name) || '';
}

/** Render an error box for a failed load. */
export function errorBox(err, what = 'Request failed') {
  return el('div.errorbox', { role: 'alert' }, el('strong', `${what}: `), err && err.message ? err.message : String(err));
}

export function spinner(text = 'Loading…') {
  return el('div.loading', el('span.spin'), ' ', text);
}

/** A modal <dialog> with title, body nodes and buttons [{label, value, primary}]. Resolves the value. */
export function modal(title, body, buttons) {
  return new Promise((resolve) => {
    const dlg = el('dialog.modal', { 'aria-label': title });
    const form = el('form', { method: 'dialog' });
    form.append(el('h2', title), el('div.modal-body', body),
      el('div.modal-actions', buttons.map((b) => el(`button.btn${b.primary ? '.primary' : ''}`,
        { value: b.value, type: 'submit', 'data-testid': b.testid }, b.label))));
    dlg.append(form);
    dlg.addEventListener('close', () => { resolve(dlg.returnValue || 'cancel'); dlg.remove(); });
    document.body.append(dlg);
    dlg.showModal();
  });
}

export const sum = (a) => a.reduce((s, v) => s + v, 0);
/** [min, max] of the finite numbers of an array (no spread: safe on large tables). */
export function extent(a) {
  let lo = Infinity; let hi = -Infinity;
  for (const v of a) if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
  return [lo, hi];
}
export const range = (n) => Array.from({ length: n }, (_, i) => i);
export const linspace = (a, b, n) => (n === 1 ? [a] : range(n).map((i) => a + ((b - a) * i) / (n - 1)));
