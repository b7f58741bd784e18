// Your account: who you are, your personal API tokens (create, list, revoke); for administrators, the accounts.
import { api } from '../api.js';
import { el, clear, field, fmtDate, toast, errorBox, spinner, modal, userMay, ROLES } from '../util.js';

function roleSelect(value, max, testid) {
  const top = ROLES.indexOf(max);
  return el('select', { 'data-testid': testid },
    ROLES.filter((_, i) => i <= top).map((r) => el('option', { value: r, selected: r === value }, r)));
}

async function tokensPanel() {
  const me = window.__shiftcal.user;
  const panel = el('section.panel', { 'aria-label': 'API tokens' });
  const tbody = el('tbody');
  const table = el('table.data', { 'data-testid': 'tokens-table' },
    el('thead', el('tr', el('th', 'Token'), el('th', 'Label'), el('th', 'Scope'), el('th', 'Created'),
      el('th', 'Expires'), el('th', 'Last used'), el('th', 'State'), el('th', ''))), tbody);
  async function reload() {
    const tokens = await api.listTokens();
    clear(tbody);
    for (const t of tokens) {
      const state = t.revoked_at ? el('span.badge', 'revoked') : (t.active ? el('span.badge.ok', 'active') : el('span.badge', 'expired'));
      tbody.append(el('tr', { 'data-testid': `token-${t.id}` },
        el('td.mono', `${t.prefix}…`), el('td', t.label || el('span.muted', '–')), el('td', t.scope),
        el('td.nowrap.small', fmtDate(t.created_at)), el('td.nowrap.small', fmtDate(t.expires_at)),
        el('td.nowrap.small', fmtDate(t.last_used_at)), el('td', state),
        el('td', t.active ? el('button.btn.small.danger', {
          type: 'button', 'data-testid': `revoke-${t.id}`,
          onclick: async () => {
            try { await api.revokeToken(t.id); toast('token revoked', 'ok'); await reload(); } catch (e) { toast(e.message, 'error', 6000); }
          },
        }, 'Revoke') : null)));
    }
    if (!tokens.length) tbody.append(el('tr', el('td.muted', { colspan: 8 }, 'No tokens yet.')));
  }
  const label = el('input', { type: 'text', placeholder: 'e.g. CI pipeline', maxlength: 200, 'data-testid': 'token-label' });
  const scope = roleSelect(me.role, me.role, 'token-scope');
  const days = el('input', { type: 'number', min: 1, max: 3650, value: 90, 'data-testid': 'token-days' });
  const form = el('form.row', {
    onsubmit: async (ev) => {
      ev.preventDefault();
      try {
        const t = await api.createToken({ label: label.value.trim(), scope: scope.value, expires_days: Number(days.value) });
        await modal('New API token', [el('p', 'Copy it now: it is shown only this once (the server keeps only its hash).'),
          el('div.token-secret', { 'data-testid': 'new-token' }, t.token),
          el('p.small.muted', `Use it as "Authorization: Bearer ${t.prefix}…"; scope ${t.scope}, expires ${fmtDate(t.expires_at)}.`)],
        [{ label: 'Done', value: 'ok', primary: true, testid: 'token-done' }]);
        label.value = '';
        await reload();
      } catch (e) { toast(e.message, 'error', 6000); }
    },
  }, field('Label', label), field('Scope', scope), field('Days', days),
  el('button.btn.primary', { type: 'submit', 'data-testid': 'create-token' }, 'Create token'));
  panel.append(el('div.panel-head', el('h2', 'Personal API tokens')),
    el('p.small.muted', 'For scripts and CI: send "Authorization: Bearer <token>". A token acts with the lower of its scope and your role.'),
    form, el('div.scroll', table));
  await reload();
  return panel;
}

async function usersPanel() {
  const me = window.__shiftcal.user;
  const panel = el('section.panel', { 'aria-label': 'Accounts' });
  const tbody = el('tbody');
  async function reload() {
    const users = await api.listUsers();
    clear(tbody);
    for (const u of users) {
      const role = roleSelect(u.role, 'admin', `role-${u.name}`);
      role.disabled = u.name === me.name;
      role.addEventListener('change', async () => {
        try { await api.updateUser(u.name, { role: role.value }); toast(`${u.name} is now ${role.value}`, 'ok'); } catch (e) { toast(e.message, 'error', 6000); await reload(); }
      });
      tbody.append(el('tr', { 'data-testid': `user-${u.name}` },
        el('td', el('b', u.name), u.display_name ? el('div.muted.small', u.display_name) : null), el('td', role),
        el('td.small', [u.has_password ? 'password' : null, u.oidc ? 'identity provider' : null].filter(Boolean).join(', ') || '–'),
        el('td', u.disabled ? el('span.badge', 'disabled') : el('span.badge.ok', 'active')),
        el('td', u.name === me.name ? null : el('button.btn.small', {
          type: 'button', 'data-testid': `toggle-${u.name}`,
          onclick: async () => {
            try { await api.updateUser(u.name, { disabled: !u.disabled }); await reload(); } catch (e) { toast(e.message, 'error', 6000); }
          },
        }, u.disabled ? 'Enable' : 'Disable'))));
    }
  }
  const name = el('input', { type: 'text', required: true, maxlength: 64, spellcheck: 'false', 'data-testid': 'new-user-name' });
  const display = el('input', { type: 'text', maxlength: 200 });
  const role = roleSelect('engineer', 'admin', 'new-user-role');
  const pw = el('input', { type: 'password', minlength: 8, autocomplete: 'new-password', 'data-testid': 'new-user-password' });
  const form = el('form.row', {
    onsubmit: async (ev) => {
      ev.preventDefault();
      try {
        await api.createUser({ name: name.value.trim(), display_name: display.value.trim(), role: role.value, password: pw.value || null });
        toast(`account ${name.value.trim()} created`, 'ok');
        name.value = ''; display.value = ''; pw.value = '';
        await reload();
      } catch (e) { toast(e.message, 'error', 6000); }
    },
  }, field('Name', name), field('Display name', display), field('Role', role), field('Password', pw, 'at least 8 characters'),
  el('button.btn.primary', { type: 'submit', 'data-testid': 'create-user' }, 'Create account'));
  panel.append(el('div.panel-head', el('h2', 'Accounts')), form,
    el('div.scroll', el('table.data', { 'data-testid': 'users-table' },
      el('thead', el('tr', el('th', 'Name'), el('th', 'Role'), el('th', 'Sign-in'), el('th', 'State'), el('th', ''))), tbody)));
  await reload();
  return panel;
}

export async function render(app) {
  const me = window.__shiftcal.user;
  app.append(spinner());
  const parts = [el('section.panel', el('h1', 'Your account'),
    el('p', 'Signed in as ', el('b', { 'data-testid': 'account-name' }, me.name), ` · role ${me.role}`,
      me.via === 'local' ? ' · sign-in is off (single-user local use)' : '',
      me.expires_at ? ` · session until ${fmtDate(me.expires_at)}` : ''))];
  try {
    if (me.via !== 'local') parts.push(await tokensPanel());
    if (userMay('admin') && me.via !== 'local') parts.push(await usersPanel());
  } catch (e) {
    parts.push(errorBox(e, 'Could not load your account'));
  }
  clear(app);
  app.append(el('div.stack', parts));
}
