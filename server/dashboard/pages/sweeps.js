// The sweeps page: every sweep, newest first, with its kind, age, run counts by
// status and a progress bar (GET /v1/sweeps, polled).

import { request } from '../api.js';
import { usePoll } from '../poll.js';
import { Counts, Pending, StatusBar, SweepLink, Time, finishedCount, html } from '../ui.js';

export function SweepsPage() {
  const { data, error } = usePoll(() => request('/v1/sweeps'), 'sweeps');
  if (data === undefined) return html`<${Pending} error=${error} what="the sweeps" />`;
  return html`<section>
    <h1>Sweeps</h1>
    ${data.length === 0
      ? html`<p class="muted">No sweeps yet. <a href="#/submit">Submit one</a>, or run <code>relnav quickstart</code>.</p>`
      : html`<table class="grid" id="sweeps">
          <thead><tr><th>id</th><th>name</th><th>kind</th><th>submitted</th><th>runs</th><th>progress</th></tr></thead>
          <tbody>${data.map((sweep) => html`<${SweepRow} key=${sweep.id} sweep=${sweep} />`)}</tbody>
        </table>`}
  </section>`;
}

function SweepRow({ sweep }) {
  const done = finishedCount(sweep.counts);
  return html`<tr>
    <td>${sweep.id}</td>
    <td><${SweepLink} id=${sweep.id} name=${sweep.name} />${sweep.cancelled_at ? html` <span class="muted">(cancelled)</span>` : ''}</td>
    <td><code>${sweep.kind}</code></td>
    <td><${Time} ms=${sweep.created_at} /></td>
    <td><${Counts} counts=${sweep.counts} /></td>
    <td class="progress-cell"><${StatusBar} counts=${sweep.counts} total=${sweep.total} />
      <span class="muted">${done} / ${sweep.total}</span></td>
  </tr>`;
}
