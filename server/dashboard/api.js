// The dashboard's REST client: the tab's bearer token, JSON calls with the server's
// error bodies, and the connection state ("disconnected" while the server is away).

const TOKEN_KEY = 'relnav.token';

/**
 * Counters the browser test reads: requests sent, those that failed to connect, calls
 * in flight, and per path (query left out) the requests and the most in flight at once.
 */
export const stats = { requests: 0, unreachable: 0, inFlight: 0, maxInFlight: 0, byPath: {} };
window.relnavStats = stats;

/** A reply with an error status: the server's `{error, field}` body. */
export class ApiError extends Error {
  constructor(status, message, field) {
    super(message);
    this.status = status;
    this.field = field ?? null;
  }
}

/** The server could not be reached at all. */
export class Unreachable extends Error {}

const listeners = new Set();
let state = { connected: true, needsToken: false };

/** Calls `listener(state)` on every change of the connection state; returns the unsubscriber. */
export function subscribe(listener) {
  listeners.add(listener);
  return () => listeners.delete(listener);
}

export function connection() {
  return state;
}

function update(change) {
  const next = { ...state, ...change };
  if (next.connected !== state.connected || next.needsToken !== state.needsToken) {
    state = next;
    listeners.forEach((listener) => listener(state));
  }
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

/** Keeps `value` for this tab only (sessionStorage), and asks again on the next 401. */
export function setToken(value) {
  sessionStorage.setItem(TOKEN_KEY, value);
  update({ needsToken: false });
}

/**
 * One call. `as` picks what the reply becomes: json, text or blob. Errors: ApiError
 * (the server answered with an error status) or Unreachable (no answer).
 */
export async function request(path, { method = 'GET', body, contentType, as = 'json', signal } = {}) {
  const headers = {};
  const bearer = token();
  if (bearer) headers.Authorization = `Bearer ${bearer}`;
  if (contentType) headers['Content-Type'] = contentType;
  stats.requests += 1;
  stats.inFlight += 1;
  stats.maxInFlight = Math.max(stats.maxInFlight, stats.inFlight);
  const perPath = (stats.byPath[path.split('?')[0]] ??= { requests: 0, inFlight: 0, maxInFlight: 0 });
  perPath.requests += 1;
  perPath.inFlight += 1;
  perPath.maxInFlight = Math.max(perPath.maxInFlight, perPath.inFlight);
  try {
    let response;
    try {
      response = await fetch(path, { method, headers, body, signal, cache: 'no-store' });
    } catch (err) {
      if (err.name === 'AbortError') throw err;
      stats.unreachable += 1;
      update({ connected: false });
      throw new Unreachable(`the server at ${location.host} does not answer`);
    }
    update({ connected: true });
    if (!response.ok) {
      const reply = await response.json().catch(() => null);
      if (response.status === 401) update({ needsToken: true });
      throw new ApiError(response.status, reply?.error ?? response.statusText, reply?.field);
    }
    if (as === 'text') return await response.text();
    if (as === 'blob') return await response.blob();
    return await response.json();
  } finally {
    stats.inFlight -= 1;
    perPath.inFlight -= 1;
  }
}

/** A query string from an object, leaving out empty values. */
export function query(params) {
  const search = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value !== undefined && value !== null && value !== '') search.set(key, String(value));
  }
  const text = search.toString();
  return text ? `?${text}` : '';
}
