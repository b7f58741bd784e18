// Editors of the text kinds of a calibration parameter (text, enum with its verbal table, boolean), and the
// description of a table's shared axes.  Used by the table editor view next to the numeric grid.
import { el, field } from '../util.js';

export const TEXT_KINDS = ['text', 'enum', 'boolean'];
export const isTextKind = (p) => !!p && TEXT_KINDS.includes(p.kind);
const TEXT_MAX = 4096;
// control characters the server refuses in texts (tab allowed)
const CONTROL = /[\u0000-\u0008\u000a-\u001f\u007f]/; // eslint-disable-line no-control-regex

/**
 * The editor of a text, enum or boolean parameter `p`; `onChange(value)` gets each new value (a string or a
 * boolean) after the input validated it.  `readonly` shows the value without an input.
 */
export function valueEditor(p, onChange, { readonly = false } = {}) {
  const box = el('div.value-editor', { 'data-testid': 'value-editor' });
  const note = el('div.small.muted', { 'data-testid': 'value-note' });
  if (p.kind === 'boolean') {
    const cb = el('input', { type: 'checkbox', checked: p.values === true, disabled: readonly, 'data-testid': 'value-boolean' });
    const label = el('span.mono', p.values === true ? 'true' : 'false');
    cb.addEventListener('change', () => { label.textContent = cb.checked ? 'true' : 'false'; onChange(cb.checked); });
    box.append(el('label.inline', cb, ' ', label));
  } else if (p.kind === 'enum' && (p.verbal || []).length) {
    const sel = el('select', { disabled: readonly, 'data-testid': 'value-enum', 'aria-label': `${p.name} value` },
      p.verbal.map((e) => el('option', { value: e.text, selected: e.text === p.values }, `${e.text} (${e.value})`)));
    sel.addEventListener('change', () => onChange(sel.value));
    box.append(field('Value', sel, 'one of the verbal table (ECU value in brackets)'));
  } else {
    const inp = el('input', { type: 'text', value: String(p.values ?? ''), maxlength: TEXT_MAX, disabled: readonly,
      'data-testid': 'value-text', 'aria-label': `${p.name} value`, style: { minWidth: '24em' } });
    const check = () => {
      if (CONTROL.test(inp.value)) { note.textContent = 'control characters are not allowed (tab is)'; inp.classList.add('invalid'); return false; }
      inp.classList.remove('invalid'); note.textContent = '';
      return true;
    };
    inp.addEventListener('input', () => { if (check()) onChange(inp.value); });
    box.append(field(p.kind === 'enum' ? 'Verbal value (no verbal table in the dataset)' : 'Text', inp));
  }
  box.append(note);
  return box;
}

/** `[dt, dd]` pairs describing the shared axes of a curve or map (empty when it owns its axes). */
export function axisLinks(p, onOpen) {
  const out = [];
  for (const [axis, ref] of [['x', p.x_ref], ['y', p.y_ref]]) {
    if (!ref) continue;
    out.push(el('dt', `Axis ${axis}`), el('dd', { 'data-testid': `shared-axis-${axis}` }, 'shared axis ',
      el('a.mono', { href: '#', onclick: (e) => { e.preventDefault(); if (onOpen) onOpen(ref); } }, ref),
      el('span.muted.small', ' (edit it there: every table that uses it follows)')));
  }
  return out;
}
