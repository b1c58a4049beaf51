// The dashboard's shell: hash routes to pages, the navigation bar, the token prompt
// (once per tab) and the "disconnected" banner while the server does not answer.

import { render } from 'preact';
import { useEffect, useState } from 'preact/hooks';
import { connection, request, setToken, subscribe, token } from './api.js';
import { html } from './ui.js';
import { ModelsPage } from './pages/models.js';
import { RunPage } from './pages/run.js';
import { SubmitPage } from './pages/submit.js';
import { SweepPage } from './pages/sweep.js';
import { SweepsPage } from './pages/sweeps.js';
import { WorkersPage } from './pages/workers.js';

const ROUTES = [
  [/^#?\/?$/, () => html`<${SweepsPage} />`],
  [/^#\/sweeps$/, () => html`<${SweepsPage} />`],
  [/^#\/sweeps\/(\d+)$/, (id) => html`<${SweepPage} key=${id} id=${Number(id)} />`],
  [/^#\/runs\/(\d+)$/, (id) => html`<${RunPage} key=${id} id=${Number(id)} />`],
  [/^#\/workers$/, () => html`<${WorkersPage} />`],
  [/^#\/submit$/, () => html`<${SubmitPage} />`],
  [/^#\/models$/, () => html`<${ModelsPage} />`],
];

const TABS = [['#/sweeps', 'Sweeps'], ['#/workers', 'Workers'], ['#/models', 'Models'], ['#/submit', 'Submit']];

function page(hash) {
  for (const [pattern, view] of ROUTES) {
    const match = pattern.exec(hash);
    if (match) return view(...match.slice(1));
  }
  return html`<div class="notice not-found"><h2>Page not found</h2><p>Nothing lives at <code>${hash}</code>.</p>
    <p><a href="#/sweeps">All sweeps</a></p></div>`;
}

function useHash() {
  const [hash, setHash] = useState(location.hash);
  useEffect(() => {
    const changed = () => setHash(location.hash);
    addEventListener('hashchange', changed);
    return () => removeEventListener('hashchange', changed);
  }, []);
  return hash;
}

function useConnection() {
  const [state, setState] = useState(connection());
  useEffect(() => subscribe(setState), []);
  return state;
}

/** Asks for the token; checks it against the server before showing anything. */
function Login({ refused }) {
  const [value, setValue] = useState('');
  const [error, setError] = useState(refused && token() ? 'The server refused the token.' : null);
  const submit = async (event) => {
    event.preventDefault();
    const previous = token();
    setToken(value.trim());
    try {
      await request('/v1/kinds');
      location.reload();
    } catch (err) {
      if (previous) setToken(previous);
      setError(err.status === 401 ? 'The server refused this token.' : err.message);
    }
  };
  return html`<form class="login" id="login" onSubmit=${submit}>
    <h1>relnav</h1>
    <p>This coordinator was started with <code>--token</code>. Enter it once for this tab.</p>
    <input type="password" id="token" autocomplete="current-password" placeholder="token" value=${value}
      onInput=${(e) => setValue(e.target.value)} />
    <button type="submit">Open the dashboard</button>
    ${error && html`<p class="error-text" id="login-error">${error}</p>`}
  </form>`;
}

function App() {
  const hash = useHash();
  const { connected, needsToken } = useConnection();
  const [checked, setChecked] = useState(false);
  useEffect(() => {
    // Ask first whether a token is needed: a tab without one then shows the prompt
    // without a refused call.
    request('/ui/session.json').then(
      (session) => (session.token_required && !token() ? Promise.reject(new Error('no token')) : request('/v1/kinds')),
    ).then(() => setChecked('ok'), (err) => setChecked(err.message === 'no token' ? 'login' : 'ok'));
  }, []);
  if (!checked) return html`<p class="muted">Connecting…</p>`;
  if (checked === 'login' || needsToken) return html`<${Login} refused=${needsToken} />`;
  const current = TABS.find(([href]) => hash.startsWith(href))?.[0] ?? (hash.startsWith('#/runs') ? '#/sweeps' : '#/sweeps');
  return html`<div class="shell">
    <header><a class="brand" href="#/sweeps">relnav</a>
      <nav>${TABS.map(([href, label]) => html`<a href=${href} class=${href === current ? 'active' : ''}>${label}</a>`)}</nav>
      <span id="connection" class=${connected ? 'online' : 'offline'}>${connected ? 'connected' : 'disconnected: retrying…'}</span>
    </header>
    ${!connected && html`<div class="notice offline-banner" id="disconnected" role="status">The server does not answer;
      the page keeps what it has and reconnects when the server is back.</div>`}
    <main>${page(hash)}</main>
  </div>`;
}

render(html`<${App} />`, document.getElementById('app'));
