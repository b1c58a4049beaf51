// The submit page: a sweep as YAML (pasted or from a file) posted to POST /v1/sweeps;
// the server's error is shown beside the field it names, and the sweep opens on success.

import { useRef, useState } from 'preact/hooks';
import { request } from '../api.js';
import { usePoll } from '../poll.js';
import { html } from '../ui.js';

const EXAMPLE = `name: orca-baseline
kind: nav.eval
base:
  policy: orca
  episodes: 50
seeds: [0, 1, 2]
`;

/** The 1-based line of `text` where the last key of the dotted `field` is written, if any. */
export function fieldLine(text, field) {
  if (!field) return null;
  const keys = field.split('.').filter((key) => !/^\d+$/.test(key) && !key.startsWith('['));
  const last = keys[keys.length - 1]?.replace(/\[\d+\]$/, '');
  if (!last) return null;
  const lines = text.split('\n');
  const pattern = new RegExp(`^\\s*(-\\s*)?["']?${last.replace(/[.*+?^${}()|[\]\\]/g, '\\$&')}["']?\\s*:`);
  const index = lines.findIndex((line) => pattern.test(line));
  return index < 0 ? null : index + 1;
}

export function SubmitPage() {
  const [text, setText] = useState(EXAMPLE);
  const [error, setError] = useState(null);
  const [busy, setBusy] = useState(false);
  const editor = useRef(null);
  const kinds = usePoll(() => request('/v1/kinds'), 'kinds', { interval: 60000 });

  const mark = (line) => {
    const area = editor.current;
    if (!area || line === null) return;
    const lines = area.value.split('\n');
    const start = lines.slice(0, line - 1).reduce((sum, l) => sum + l.length + 1, 0);
    area.focus();
    area.setSelectionRange(start, start + lines[line - 1].length);
  };

  const submit = async (event) => {
    event.preventDefault();
    setBusy(true);
    setError(null);
    try {
      const reply = await request('/v1/sweeps', { method: 'POST', body: text, contentType: 'application/yaml' });
      const first = Array.isArray(reply) ? reply[0] : reply;
      location.hash = `#/sweeps/${first.sweep_id}`;
    } catch (err) {
      const line = fieldLine(text, err.field);
      setError({ message: err.message, field: err.field, status: err.status, line });
      mark(line);
    } finally {
      setBusy(false);
    }
  };

  const upload = async (event) => {
    const file = event.target.files[0];
    if (file) setText(await file.text());
  };

  return html`<section>
    <h1>Submit a sweep</h1>
    <form id="submit-form" onSubmit=${submit}>
      <p class="muted">A sweep in YAML (or JSON): <code>name</code>, <code>kind</code>, <code>base</code> (the config),
        <code>grid</code> of dotted config paths, <code>seeds</code>; several sweeps separated by <code>---</code>.</p>
      <label class="file">Or load a file: <input type="file" accept=".yaml,.yml,.json" onChange=${upload} /></label>
      <textarea id="sweep-yaml" ref=${editor} rows="18" spellcheck="false"
        class=${error ? 'invalid' : ''} value=${text} onInput=${(e) => setText(e.target.value)}></textarea>
      ${error && html`<div class="notice error" id="submit-error" role="alert">
        ${error.field
          ? html`<div><span class="muted">field</span> <code class="field">${error.field}</code>${error.line ? html` <span class="muted">(line ${error.line})</span>` : ''}</div>`
          : ''}
        <div>${error.message}</div></div>`}
      <button type="submit" disabled=${busy}>${busy ? 'Submitting…' : 'Submit'}</button>
    </form>
    ${kinds.data && html`<h2>Job kinds</h2><dl class="kinds">${kinds.data.map((kind) => html`<dt><code>${kind.name}</code></dt><dd>${kind.description}</dd>`)}</dl>`}
  </section>`;
}
