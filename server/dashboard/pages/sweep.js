// A sweep's page: its counts and progress, the result table, its runs (status,
// progress, attempts, worker, cancel / retry) a page at a time, and the spec as submitted.

import { useState } from 'preact/hooks';
import { query, request } from '../api.js';
import { usePoll } from '../poll.js';
import { Counts, Json, Pending, Progress, RunLink, STATUSES, Status, StatusBar, Time, finishedCount, html } from '../ui.js';
import { RunActions, SweepActions } from './actions.js';
import { ResultTable } from './results.js';

const PAGE = 100;

export function SweepPage({ id }) {
  const { data: sweep, error, reload } = usePoll(() => request(`/v1/sweeps/${id}`), `sweep-${id}`);
  if (sweep === undefined) return html`<${Pending} error=${error} what=${`Sweep ${id}`} />`;
  const finished = finishedCount(sweep.counts);
  return html`<section class="sweep">
    <h1 id="sweep-name">${sweep.name}</h1>
    <p class="meta">sweep ${sweep.id} · <code>${sweep.kind}</code> · submitted <${Time} ms=${sweep.created_at} />
      ${sweep.cancelled_at ? html` · cancelled <${Time} ms=${sweep.cancelled_at} />` : ''}</p>
    <p class="meta"><${StatusBar} counts=${sweep.counts} total=${sweep.total} /> ${finished} / ${sweep.total} finished ·
      <${Counts} counts=${sweep.counts} /> <${SweepActions} sweep=${sweep} onDone=${reload} /></p>
    <h2>Results</h2>
    <${ResultTable} sweep=${sweep} />
    <h2>Runs</h2>
    <${RunList} sweep=${sweep} />
    <h2>Spec</h2>
    <details><summary>as submitted</summary><${Json} value=${sweep.spec} /></details>
  </section>`;
}

function RunList({ sweep }) {
  const [status, setStatus] = useState('');
  const [pages, setPages] = useState([0]);
  const after = pages[pages.length - 1];
  const path = `/v1/runs${query({ sweep: sweep.id, status, after: after || undefined, limit: PAGE })}`;
  const runs = usePoll(() => request(path), path);
  const workers = usePoll(() => request('/v1/workers'), 'workers');
  const names = new Map((workers.data ?? []).map((worker) => [worker.id, worker.name]));
  const choose = (value) => {
    setStatus(value);
    setPages([0]);
  };
  return html`<div>
    <p class="controls">
      <label>status <select value=${status} onChange=${(e) => choose(e.target.value)}>
        <option value="">any</option>${STATUSES.map((s) => html`<option value=${s}>${s}</option>`)}</select></label>
      <button disabled=${pages.length === 1} onClick=${() => setPages(pages.slice(0, -1))}>previous</button>
      <button disabled=${!runs.data?.more} onClick=${() => setPages([...pages, runs.data.cursor])}>next</button>
      <span class="muted">page ${pages.length}</span>
    </p>
    ${runs.data === undefined
      ? html`<${Pending} error=${runs.error} what="the runs" />`
      : html`<table class="grid" id="runs">
          <thead><tr><th>run</th><th>seed</th><th>status</th><th>progress</th><th>attempts</th><th>worker</th><th>ended</th><th>last error</th><th></th></tr></thead>
          <tbody>${runs.data.runs.map((run) => html`<tr key=${run.id} data-run=${run.id}>
            <td><${RunLink} id=${run.id} /></td>
            <td>${run.seed}</td>
            <td><${Status} status=${run.status} /></td>
            <td><${Progress} value=${run.progress} phase=${run.phase} /></td>
            <td>${run.attempts} / ${run.max_attempts}</td>
            <td>${run.worker_id ? names.get(run.worker_id) ?? run.worker_id.slice(0, 8) : ''}</td>
            <td><${Time} ms=${run.finished_at} /></td>
            <td class="error-text small">${run.last_error ?? ''}</td>
            <td><${RunActions} run=${run} small onDone=${runs.reload} /></td>
          </tr>`)}</tbody></table>`}
  </div>`;
}
