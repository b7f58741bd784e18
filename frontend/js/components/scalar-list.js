// Scalars as one editable list (a group's scalars with value, unit, limits, description), checked while
// typing. Used by the editor view; edits go straight into the working copy `work[name].values`.
import { el, fmtNum, toast } from '../util.js';
import { parseNumber } from './grid-model.js';

/**
 * Renders the scalar list into `host`. `opts`: {work, base, names, focus, baseVersion, problems,
 * onEdit(name), onFocus(name), onHistory(name)}. Returns the table body.
 */
export function scalarList(host, opts) {
  const { work, base, names, focus, baseVersion } = opts;
  const tbody = el('tbody');
  const lim = (v) => (v === null || v === undefined ? '–' : fmtNum(v, 6));
  for (const n of names) {
    const p = work[n];
    const b = base[n];
    const input = el('input.scalar-input', { type: 'text', inputmode: 'decimal', value: String(p.values), 'data-testid': `scalar-${n}`,
      'aria-label': `${n} [${p.unit || '-'}]`, disabled: !!p.derived });
    const msg = el('span.small', { 'data-testid': `scalar-msg-${n}` });
    const revert = el('button.btn.small', { type: 'button', title: `back to v${baseVersion}: ${b ? fmtNum(b.values, 8) : ''}`, 'aria-label': `Revert ${n}`,
      onclick: () => { if (b) { p.values = b.values; input.value = String(b.values); paint(); opts.onEdit(n); } } }, '↺');
    const paint = () => {
      const changed = b && b.values !== p.values;
      input.classList.toggle('changed', !!changed);
      revert.disabled = !changed;
      const srv = (opts.problems || []).find((x) => x.parameter === n);
      let text = '';
      if (srv) text = srv.message;
      else if (p.min !== null && p.min !== undefined && p.values < p.min) text = `below the limit ${p.min}`;
      else if (p.max !== null && p.max !== undefined && p.values > p.max) text = `above the limit ${p.max}`;
      input.classList.toggle('invalid', !!srv);
      input.classList.toggle('outoflimits', !srv && !!text);
      msg.textContent = text;
      msg.className = `small ${text ? 'bad-text' : 'muted'}`;
      if (!text && changed) msg.textContent = `was ${fmtNum(b.values, 8)}`;
    };
    input.addEventListener('change', () => {
      const v = parseNumber(input.value);
      if (!Number.isFinite(v)) { toast(`${n}: "${input.value}" is not a number`, 'error'); input.value = String(p.values); return; }
      p.values = v;
      paint();
      opts.onEdit(n);
    });
    input.addEventListener('keydown', (e) => {
      if (e.key === 'Enter' || e.key === 'ArrowDown' || e.key === 'ArrowUp') {
        e.preventDefault();
        input.dispatchEvent(new Event('change'));
        const all = [...tbody.querySelectorAll('input.scalar-input')];
        const i = all.indexOf(input) + (e.key === 'ArrowUp' ? -1 : 1);
        if (all[i]) { all[i].focus(); all[i].select(); }
      }
    });
    input.addEventListener('focus', () => opts.onFocus(n));
    const tr = el('tr', { 'data-param': n, class: n === focus ? 'selected' : '' },
      el('td.mono.small', { title: p.description || '' }, n, p.derived ? el('span.badge', { style: { marginLeft: '4px' } }, 'RO') : null),
      el('td', input), el('td.small', p.unit || '–'), el('td.num.small.muted.nowrap', `${lim(p.min)} … ${lim(p.max)}`),
      el('td.nowrap', revert, ' ', el('button.btn.small', { type: 'button', 'data-testid': `scalar-history-${n}`, title: `value history of ${n}`,
        onclick: () => opts.onHistory(n) }, 'history')),
      el('td.small', el('div.muted.ellipsis-wide', { title: p.description || '' }, p.description || ''), msg));
    tbody.append(tr);
    paint();
  }
  host.append(el('div.muted.small', { style: { marginBottom: '6px' } }, 'Type a value and press Enter (↑/↓ move between rows). Limits are checked as you type; the server checks again on save.'),
    el('div.scroll', { style: { maxHeight: 'calc(100vh - 230px)' } }, el('table.data.scalars', el('thead', el('tr', el('th', 'Parameter'), el('th', 'Value'), el('th', 'Unit'),
      el('th.num', 'Limits'), el('th', ''), el('th', 'Description'))), tbody)));
  return tbody;
}
