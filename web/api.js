// dexrec control page, REST: api() for the daemon's /api/ (Authorization: Bearer <token>), its
// ApiError, the page's token (from this page's URL, /?token=T) and withToken() for the URLs that
// cannot carry a header (the websocket, downloads). A 401 means the token is wrong: api() then
// tells the onTokenRejected() listeners, once (connection.js stops reconnecting and says so).

export const TOKEN = new URLSearchParams(location.search).get('token') || '';

export class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

let rejected = false;
const rejectedListeners = [];

// Whether the daemon has refused this page's token (a 401 from any call).
export function tokenRejected() {
  return rejected;
}

// Calls `fn()` when the daemon first refuses the token.
export function onTokenRejected(fn) {
  rejectedListeners.push(fn);
}

function unauthorized() {
  if (rejected) return;
  rejected = true;
  for (const fn of rejectedListeners) fn();
}

// Calls the REST API; resolves to the parsed JSON (null for an empty body), rejects with an
// ApiError carrying the daemon's `{"error": ...}` text.
export async function api(path, { method = 'GET', body, binary = false } = {}) {
  const headers = { Authorization: `Bearer ${TOKEN}` };
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  let res;
  try {
    res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch (e) {
    throw new ApiError(0, `${method} ${path}: network error (${e.message})`);
  }
  if (!res.ok) {
    let text = `${res.status} ${res.statusText}`;
    try {
      const j = await res.json();
      if (j && j.error) text = j.error;
    } catch {
      // Not JSON: keep the status line.
    }
    if (res.status === 401) {
      text = `${text} — open the URL that \`dexrec serve\` printed (it carries the token)`;
      unauthorized();
    }
    throw new ApiError(res.status, `${method} ${path}: ${text}`);
  }
  if (binary) return res.arrayBuffer();
  if (res.status === 204) return null;
  const text = await res.text();
  return text ? JSON.parse(text) : null;
}

export function withToken(path) {
  return `${path}${path.includes('?') ? '&' : '?'}token=${encodeURIComponent(TOKEN)}`;
}
