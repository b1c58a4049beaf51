// A run's page: status and progress, config, attempts with their errors, dependencies,
// result metrics, metric curves (other runs of its sweep overlaid) and artifacts.

import { useEffect, useRef, useState } from 'preact/hooks';
import { request } from '../api.js';
import { usePoll } from '../poll.js';
import { FINISHED, Json, Pending, Progress, RunLink, Status, SweepLink, Time, download, html, number } from '../ui.js';
import { RunActions } from './actions.js';
import { RunCharts } from './charts.js';

const IMAGE_TYPES = { png: 'image/png', gif: 'image/gif', svg: 'image/svg+xml', jpg: 'image/jpeg', jpeg: 'image/jpeg', webp: 'image/webp' };

export function RunPage({ id }) {
  const { data: run, error, reload } = usePoll(() => request(`/v1/runs/${id}`), `run-${id}`);
  const live = useRef(true);
  const [overlay, setOverlay] = useState([]);
  if (run === undefined) return html`<${Pending} error=${error} what=${`Run ${id}`} />`;
  live.current = !FINISHED.includes(run.status);
  return html`<section class="run">
    <h1>Run ${run.id} <${Status} status=${run.status} /></h1>
    <p class="meta"><code>${run.kind}</code> · seed ${run.seed} · <${Progress} value=${run.progress} phase=${run.phase} /> ${(100 * run.progress).toFixed(0)} %
      · queued <${Time} ms=${run.created_at} />${run.finished_at ? html` · ended <${Time} ms=${run.finished_at} />` : ''}
      · attempts ${run.attempts} / ${run.max_attempts}</p>
    <p class="meta">sweeps: ${run.sweeps.map((sweep) => html`<${SweepLink} id=${sweep} /> `)}
      ${run.depends_on.length ? html` · depends on: ${run.depends_on.map((dep) => html`<${RunLink} id=${dep} /> `)}` : ''}</p>
    <${RunActions} run=${run} onDone=${reload} />
    ${run.last_error && html`<div class="notice error"><strong>last error:</strong> <span class="error-text">${run.last_error}</span></div>`}
    ${run.result?.metrics && html`<h2>Result</h2><${ResultMetrics} metrics=${run.result.metrics} />`}
    <h2>Metrics</h2>
    <${OverlayPicker} run=${run} overlay=${overlay} setOverlay=${setOverlay} />
    <${RunCharts} runId=${run.id} overlay=${overlay} live=${live} />
    <h2>Artifacts</h2>
    <${Artifacts} runId=${run.id} names=${run.artifacts} />
    <h2>Attempts</h2>
    <${Attempts} attempts=${run.attempts_log} />
    <h2>Config</h2>
    <p class="muted">hash <code>${run.config_hash}</code> · built by <code>${run.code_version}</code></p>
    <${Json} value=${run.config} />
  </section>`;
}

function ResultMetrics({ metrics }) {
  const entries = Object.entries(metrics);
  return html`<table class="grid compact" id="result"><tbody>${entries.map(([name, value]) => html`<tr>
    <th>${name}</th><td class="num">${typeof value === 'number' ? number(value) : JSON.stringify(value)}</td></tr>`)}</tbody></table>`;
}

function Attempts({ attempts }) {
  if (!attempts.length) return html`<p class="muted">No attempt yet.</p>`;
  return html`<table class="grid" id="attempts">
    <thead><tr><th>#</th><th>worker</th><th>build</th><th>outcome</th><th>started</th><th>ended</th><th>error</th></tr></thead>
    <tbody>${attempts.map((attempt) => html`<tr key=${attempt.number}>
      <td>${attempt.number}</td>
      <td title=${attempt.worker_id}>${attempt.worker_name ?? attempt.worker_id}</td>
      <td><code>${attempt.code_version.slice(0, 12)}</code></td>
      <td><span class=${`outcome outcome-${attempt.outcome}`}>${attempt.outcome}</span></td>
      <td><${Time} ms=${attempt.started_at} /></td>
      <td><${Time} ms=${attempt.ended_at} /></td>
      <td class="error-text">${attempt.error ?? ''}</td>
    </tr>`)}</tbody></table>`;
}

/** Other runs of this run's first sweep to draw beside it (at most 8). */
function OverlayPicker({ run, overlay, setOverlay }) {
  const sweep = run.sweeps[0];
  const [siblings, setSiblings] = useState(null);
  useEffect(() => {
    if (sweep === undefined) return;
    request(`/v1/runs?sweep=${sweep}&limit=200`).then((page) => setSiblings(page.runs.filter((r) => r.id !== run.id)), () => setSiblings([]));
  }, [sweep, run.id]);
  if (!siblings?.length) return null;
  const toggle = (id) => setOverlay(overlay.includes(id) ? overlay.filter((x) => x !== id) : [...overlay, id].slice(-8));
  return html`<details class="overlay"><summary>Compare with other runs of sweep ${sweep} (${overlay.length} shown)</summary>
    <div class="overlay-list">${siblings.map((sibling) => html`<label key=${sibling.id}>
      <input type="checkbox" checked=${overlay.includes(sibling.id)} onChange=${() => toggle(sibling.id)} />
      run ${sibling.id} <span class="muted">seed ${sibling.seed}, ${sibling.status}</span></label>`)}</div></details>`;
}

function Artifacts({ runId, names }) {
  if (!names.length) return html`<p class="muted">No artifacts.</p>`;
  return html`<div class="artifacts">${names.map((name) => {
    const extension = name.split('.').pop().toLowerCase();
    return IMAGE_TYPES[extension]
      ? html`<${ImageArtifact} key=${name} runId=${runId} name=${name} type=${IMAGE_TYPES[extension]} />`
      : html`<${FileArtifact} key=${name} runId=${runId} name=${name} />`;
  })}</div>`;
}

function artifactPath(runId, name) {
  return `/v1/runs/${runId}/artifacts/${encodeURIComponent(name)}`;
}

/** An image fetched with the token (an <img src> cannot send one), shown from a blob URL. */
function ImageArtifact({ runId, name, type }) {
  const [url, setUrl] = useState(null);
  const [error, setError] = useState(null);
  useEffect(() => {
    let objectUrl = null;
    let stopped = false;
    request(artifactPath(runId, name), { as: 'blob' }).then((blob) => {
      if (stopped) return;
      objectUrl = URL.createObjectURL(new Blob([blob], { type }));
      setUrl(objectUrl);
    }, setError);
    return () => {
      stopped = true;
      if (objectUrl) URL.revokeObjectURL(objectUrl);
    };
  }, [runId, name]);
  return html`<figure class="artifact">
    ${url ? html`<img src=${url} alt=${name} data-artifact=${name} />` : error ? html`<div class="notice error">${error.message}</div>` : html`<div class="muted">loading…</div>`}
    <figcaption><${FileArtifact} runId=${runId} name=${name} /></figcaption></figure>`;
}

function FileArtifact({ runId, name }) {
  const save = async () => {
    const blob = await request(artifactPath(runId, name), { as: 'blob' });
    download(name, blob, blob.type);
  };
  return html`<button class="link" onClick=${save} title="download">${name}</button>`;
}
