// The workers page: registered workers, their last heartbeat and the runs each holds
// now (GET /v1/workers, polled).

import { request } from '../api.js';
import { usePoll } from '../poll.js';
import { Pending, RunLink, Time, html } from '../ui.js';

export function WorkersPage() {
  const { data, error } = usePoll(() => request('/v1/workers'), 'workers');
  if (data === undefined) return html`<${Pending} error=${error} what="the workers" />`;
  return html`<section>
    <h1>Workers</h1>
    ${data.length === 0
      ? html`<p class="muted">No worker has registered. Start one with <code>relnav worker --coordinator URL</code>.</p>`
      : html`<table class="grid" id="workers">
          <thead><tr><th>name</th><th>host</th><th>Slurm job</th><th>cores</th><th>build</th><th>registered</th><th>last seen</th><th>running</th></tr></thead>
          <tbody>${data.map((worker) => html`<tr key=${worker.id}>
            <td title=${worker.id}>${worker.name}</td>
            <td>${worker.host}</td>
            <td>${worker.slurm_job ?? html`<span class="muted">-</span>`}</td>
            <td>${worker.cores}</td>
            <td><code>${worker.code_version.slice(0, 12)}</code></td>
            <td><${Time} ms=${worker.registered_at} /></td>
            <td><${Time} ms=${worker.last_seen_at} /></td>
            <td>${worker.leased_runs.length
              ? worker.leased_runs.map((id) => html`<${RunLink} id=${id} /> `)
              : html`<span class="muted">idle</span>`}</td>
          </tr>`)}</tbody>
        </table>`}
  </section>`;
}
