// A parameter's value history: its value in every version that changed it (GET …/parameters/{p}/values),
// newest first, released versions marked, a diff link to the previous change and "use" for a scalar.
import { href } from '../router.js';
import { el, fmtNum, fmtDate } from '../util.js';

function summary(q) {
  if (!q) return el('span.muted', 'removed');
  const u = q.unit && q.unit !== '-' ? ` ${q.unit}` : '';
  if (q.kind === 'scalar') return el('b.mono', `${fmtNum(q.values, 8)}${u}`);
  if (q.kind === 'map') {
    let lo = Infinity; let hi = -Infinity;
    for (const row of q.values) for (const v of row) { if (v < lo) lo = v; if (v > hi) hi = v; }
    return el('span.mono', `${q.y.length}×${q.x.length} · ${fmtNum(lo)} … ${fmtNum(hi)}${u}`);
  }
  const vals = q.values.slice(0, 8).map((v) => fmtNum(v, 4)).join(', ');
  return el('span.mono', `[${vals}${q.values.length > 8 ? ', …' : ''}]${u}`);
}

/** `h`: the endpoint's rows (oldest first). `opts`: {name, param, current, baseVersion, onUse(value)}. */
export function valueHistory(h, { name, param, current, baseVersion, onUse }) {
  const rows = h.slice().reverse();
  const tbody = el('tbody');
  rows.forEach((e, i) => {
    const prev = rows[i + 1];
    tbody.append(el('tr', { 'data-version': e.version },
      el('td.num', el('b', `v${e.version}`), e.version === baseVersion ? el('div.muted.small', 'on screen') : null),
      el('td', summary(e.parameter), e.released ? [' ', el('span.badge.ok', 'released')] : null,
        el('div.muted.small', `${e.change} · ${e.author} · ${fmtDate(e.created_at)}`),
        e.message ? el('div.small.ellipsis-wide', { title: e.message }, e.message) : null),
      el('td.nowrap', prev ? el('a.btn.small', { href: href('calibrations', [name], { from: prev.version, to: e.version }),
        title: `diff v${prev.version} → v${e.version}` }, 'diff') : null,
      e.parameter && current && e.parameter.kind === 'scalar' && e.parameter.values !== current.values && !current.derived
        ? [' ', el('button.btn.small', { type: 'button', title: `use the value of v${e.version} (an edit you can save)`, 'data-testid': `use-v${e.version}`,
          onclick: () => onUse(e.parameter.values) }, 'use')] : null)));
  });
  return el('div', el('div.muted.small', `${h.length} version(s) set ${param}; newest first`),
    el('div.scroll', { style: { maxHeight: '300px' } }, el('table.data.history', { 'data-testid': 'value-history' }, tbody)));
}
