// The audit log: who changed what, when, from where, with the content hash; chain check and CSV export.
import { api } from '../api.js';
import { el, clear, field, fmtDate, errorBox, spinner } from '../util.js';

const PAGE = 100;

function details(d) {
  const parts = [];
  for (const [k, v] of Object.entries(d || {})) {
    if (k === 'method' || k === 'user_agent') continue;
    parts.push(`${k}=${typeof v === 'object' ? JSON.stringify(v) : v}`);
  }
  return parts.join(' ');
}

export async function render(app, route) {
  app.append(spinner());
  const actor = route.query.get('actor') || '';
  const offset = Math.max(0, Number(route.query.get('offset') || 0));
  let entries, check;
  try {
    [entries, check] = await Promise.all([api.listAudit({ limit: PAGE, offset, actor }), api.verifyAudit()]);
  } catch (e) {
    clear(app);
    app.append(errorBox(e, 'Could not load the audit log'));
    return;
  }
  clear(app);
  const badge = check.ok
    ? el('span.badge.ok', { 'data-testid': 'audit-chain', title: `head ${check.head_hash}` }, `chain intact · ${check.entries} entries`)
    : el('span.badge.bad', { 'data-testid': 'audit-chain' }, `chain broken: ${check.reason}`);
  const who = el('input', { type: 'search', value: actor, placeholder: 'user name', 'data-testid': 'audit-actor' });
  const filter = el('form.row', {
    onsubmit: (ev) => {
      ev.preventDefault();
      const q = new URLSearchParams();
      if (who.value.trim()) q.set('actor', who.value.trim());
      location.hash = `#/audit${q.toString() ? `?${q}` : ''}`;
    },
  }, field('Actor', who), el('button.btn', { type: 'submit' }, 'Filter'));
  const tbody = el('tbody');
  for (const e of entries) {
    tbody.append(el('tr', { 'data-testid': `audit-${e.id}` },
      el('td.num', e.id), el('td.nowrap.small', fmtDate(e.at)), el('td', el('b', e.actor), e.role ? el('span.muted.small', ` ${e.role}`) : null),
      el('td', e.action), el('td.small', e.target),
      el('td', el(`span.badge${e.outcome === 'ok' ? '.ok' : ''}`, e.outcome)),
      el('td.small', e.client), el('td.hash', { title: e.content_hash }, e.content_hash ? `${e.content_hash.slice(0, 12)}…` : ''),
      el('td.small', details(e.details))));
  }
  if (!entries.length) tbody.append(el('tr', el('td.muted', { colspan: 9 }, 'No entries.')));
  const nav = el('div.row',
    offset > 0 ? el('a.btn.small', { href: `#/audit?${new URLSearchParams({ ...(actor ? { actor } : {}), offset: Math.max(0, offset - PAGE) })}` }, 'Newer') : null,
    entries.length === PAGE ? el('a.btn.small', { href: `#/audit?${new URLSearchParams({ ...(actor ? { actor } : {}), offset: offset + PAGE })}` }, 'Older') : null);
  app.append(el('section.panel',
    el('div.panel-head', el('h2', 'Audit log'), el('span.spacer'), badge,
      el('a.btn.small', { href: api.auditCsvUrl(), download: 'shiftcal_audit.csv', 'data-testid': 'audit-csv' }, 'Export CSV')),
    el('p.small.muted', 'Append-only and hash-chained: each entry\'s hash covers the one before, so a changed or removed entry breaks the chain.'),
    filter,
    el('div.scroll', el('table.data.audit-table', { 'data-testid': 'audit-table' },
      el('thead', el('tr', el('th.num', '#'), el('th', 'When'), el('th', 'Who'), el('th', 'What'), el('th', 'Target'),
        el('th', 'Outcome'), el('th', 'From'), el('th', 'Content hash'), el('th', 'Details'))), tbody)),
    nav));
}
