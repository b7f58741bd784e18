// The sign-in page: name and password, or the company's identity provider (OpenID Connect).
import { api } from '../api.js';
import { el, clear, field } from '../util.js';

export async function renderLogin(app) {
  clear(app);
  app.dataset.view = 'login';
  let cfg = { password_login: true, oidc: false };
  try { cfg = await api.authConfig(); } catch (e) { console.warn(e); }
  const name = el('input#login-name', { type: 'text', autocomplete: 'username', required: true, spellcheck: 'false',
    autocapitalize: 'none', 'data-testid': 'login-name' });
  const password = el('input#login-password', { type: 'password', autocomplete: 'current-password', required: true,
    'data-testid': 'login-password' });
  const error = el('div.errorbox', { role: 'alert', hidden: true, 'data-testid': 'login-error' });
  const submit = el('button.btn.primary', { type: 'submit', 'data-testid': 'login-submit' }, 'Sign in');
  const form = el('form', {
    onsubmit: async (ev) => {
      ev.preventDefault();
      submit.disabled = true;
      error.hidden = true;
      try {
        await api.login(name.value.trim(), password.value);
        location.reload();
      } catch (e) {
        error.textContent = e.status === 429 ? e.message : (e.status === 401 ? 'Wrong name or password.' : e.message);
        error.hidden = false;
        submit.disabled = false;
        password.select();
      }
    },
  }, field('Name', name), field('Password', password), error, submit);
  const card = el('div.login-card', el('h1', 'Sign in to ShiftCal'),
    cfg.password_login ? form : null,
    cfg.oidc ? el('p', el('a.btn', { href: '/api/auth/oidc/login', 'data-testid': 'login-oidc' },
      'Sign in with your company account')) : null,
    el('p.small.muted', 'Every change is recorded under your name in the version history and the audit log.'));
  app.append(card);
  app.dataset.route = location.hash;
  app.dataset.ready = '1';
  name.focus();
}
