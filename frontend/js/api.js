// REST client for the ShiftCal API (docs/API.md). Every network access of the UI goes through here.

/** Error raised for a non-2xx response; `status` and the FastAPI `detail` are kept. */
export class ApiError extends Error {
  constructor(status, detail, url) {
    super(ApiError.describe(status, detail));
    this.status = status;
    this.detail = detail;
    this.url = url;
  }
  static describe(status, detail) {
    if (detail == null) return `HTTP ${status}`;
    if (typeof detail === 'string') return detail;
    if (typeof detail.message === 'string') return detail.message;
    if (Array.isArray(detail)) {
      // FastAPI request-validation errors: [{loc, msg}]
      return detail.map((d) => `${(d.loc || []).join('.')}: ${d.msg}`).join('; ');
    }
    return JSON.stringify(detail);
  }
}

// The session's CSRF token (from /api/auth/me or the login answer): every state-changing request sends it.
let csrfToken = null;
export function setCsrfToken(token) { csrfToken = token || null; }
/** Headers a state-changing request of this session must carry (for callers that use fetch directly). */
export function writeHeaders() { return csrfToken ? { 'X-CSRF-Token': csrfToken } : {}; }

// Called when the server answers 401 (session expired or revoked): main.js shows the sign-in page.
let onUnauthorized = null;
export function setUnauthorizedHandler(fn) { onUnauthorized = fn; }

async function request(method, url, body) {
  const opts = { method, headers: { Accept: 'application/json' }, credentials: 'same-origin' };
  if (method !== 'GET' && method !== 'HEAD') Object.assign(opts.headers, writeHeaders());
  if (body instanceof FormData) {
    opts.body = body;
  } else if (body !== undefined) {
    opts.headers['Content-Type'] = 'application/json';
    opts.body = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(url, opts);
  } catch (e) {
    throw new ApiError(0, `server unreachable (${e.message})`, url);
  }
  const text = await res.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!res.ok) {
    const detail = data && typeof data === 'object' && 'detail' in data ? data.detail : data;
    if (res.status === 401 && onUnauthorized && !url.startsWith('/api/auth/')) onUnauthorized(detail);
    throw new ApiError(res.status, detail, url);
  }
  return data;
}

const enc = encodeURIComponent;
const qs = (params) => {
  const u = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) if (v !== undefined && v !== null && v !== '') u.set(k, v);
  const s = u.toString();
  return s ? `?${s}` : '';
};

export const api = {
  health: () => request('GET', '/api/health'),

  // sign-in, the signed-in user, personal API tokens
  authConfig: () => request('GET', '/api/auth/config'),
  me: () => request('GET', '/api/auth/me'),
  login: (name, password) => request('POST', '/api/auth/login', { name, password }),
  logout: () => request('POST', '/api/auth/logout'),
  listTokens: () => request('GET', '/api/auth/tokens'),
  createToken: (body) => request('POST', '/api/auth/tokens', body),
  revokeToken: (id) => request('DELETE', `/api/auth/tokens/${enc(id)}`),

  // accounts (admin) and the audit log (releaser, admin)
  listUsers: () => request('GET', '/api/users'),
  createUser: (body) => request('POST', '/api/users', body),
  updateUser: (name, body) => request('PATCH', `/api/users/${enc(name)}`, body),
  listAudit: (params = {}) => request('GET', `/api/audit${qs(params)}`),
  verifyAudit: () => request('GET', '/api/audit/verify'),
  auditCsvUrl: () => '/api/audit/export',
  deleteCalibration: (name, reason) => request('DELETE', `/api/calibrations/${enc(name)}${qs({ reason })}`),

  // import a calibration file (multipart form: file, base_version[, message]); the preview writes nothing
  importPreview: (name, form) => request('POST', `/api/calibrations/${enc(name)}/import/preview`, form),
  importFile: (name, form) => request('POST', `/api/calibrations/${enc(name)}/import`, form),

  // calibrations
  listCalibrations: () => request('GET', '/api/calibrations'),
  getCalibration: (name) => request('GET', `/api/calibrations/${enc(name)}`),
  createCalibration: (body) => request('POST', '/api/calibrations', body),
  listVersions: (name) => request('GET', `/api/calibrations/${enc(name)}/versions`),
  getVersion: (name, n) => request('GET', `/api/calibrations/${enc(name)}/versions/${n}`),
  createVersion: (name, body) => request('POST', `/api/calibrations/${enc(name)}/versions`, body),
  releaseVersion: (name, n) => request('POST', `/api/calibrations/${enc(name)}/versions/${n}/release`),
  diff: (name, from, to) => request('GET', `/api/calibrations/${enc(name)}/diff${qs({ from, to })}`),
  parameterHistory: (name, p) => request('GET', `/api/calibrations/${enc(name)}/parameters/${enc(p)}/history`),
  parameterValues: (name, p) => request('GET', `/api/calibrations/${enc(name)}/parameters/${enc(p)}/values`),
  versionRelease: (name, n) => request('GET', `/api/calibrations/${enc(name)}/versions/${n}/release`),
  exportUrl: (name, n, format) => `/api/calibrations/${enc(name)}/versions/${n}/export?format=${enc(format)}`,

  // scenarios & simulations
  listScenarios: () => request('GET', '/api/scenarios'),
  getScenario: (id) => request('GET', `/api/scenarios/${enc(id)}`),
  createSimulation: (body) => request('POST', '/api/simulations', body),
  listSimulations: (params = {}) => request('GET', `/api/simulations${qs(params)}`),
  getSimulation: (id) => request('GET', `/api/simulations/${enc(id)}`),
  traceUrl: (id, format) => `/api/simulations/${enc(id)}/trace?format=${enc(format)}`,
  compare: (ids, columns = null) => request('GET', `/api/comparisons?runs=${ids.map(enc).join(',')}${columns ? `&columns=${columns.map(enc).join(',')}` : ''}`),
  channels: (id) => request('GET', `/api/simulations/${enc(id)}/channels`),

  // sweeps
  createSweep: (body) => request('POST', '/api/sweeps', body),
  listSweeps: (params = {}) => request('GET', `/api/sweeps${qs(params)}`),
  getSweep: (id) => request('GET', `/api/sweeps/${enc(id)}`),
  sweepEventsUrl: (id) => `/api/sweeps/${enc(id)}/events`,
};
