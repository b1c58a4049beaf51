// The models page: what the gRPC prediction endpoint serves (built-in models,
// aliases, succeeded predict.train runs; GET /v1/models) and the aliases (GET /v1/aliases).

import { request } from '../api.js';
import { usePoll } from '../poll.js';
import { Pending, RunLink, Time, html, number } from '../ui.js';

export function ModelsPage() {
  const models = usePoll(() => request('/v1/models'), 'models');
  const aliases = usePoll(() => request('/v1/aliases'), 'aliases');
  return html`<section>
    <h1>Models</h1>
    <p class="muted">Served by the gRPC <code>relnav.v1.Predictor</code> endpoint: pass a name as <code>PredictRequest.model</code>.</p>
    ${models.data === undefined
      ? html`<${Pending} error=${models.error} what="the models" />`
      : html`<table class="grid" id="models">
          <thead><tr><th>name</th><th>run</th><th>description</th><th>history</th><th>agents</th><th>horizon</th><th>samples</th><th>test metrics</th></tr></thead>
          <tbody>${models.data.map((model) => html`<tr key=${model.name}>
            <td><code>${model.name}</code></td>
            <td>${model.run_id === null ? html`<span class="muted">built in</span>` : html`<${RunLink} id=${model.run_id} />`}</td>
            <td>${model.description}</td>
            <td>${model.history_len}</td><td>${model.max_agents}</td><td>${model.max_horizon}</td><td>${model.max_samples}</td>
            <td class="small">${Object.entries(model.metrics).slice(0, 6).map(([name, value]) => html`<span class="kv">${name} ${number(value)}</span> `)}</td>
          </tr>`)}</tbody>
        </table>`}
    <h2>Aliases</h2>
    ${aliases.data === undefined
      ? html`<${Pending} error=${aliases.error} what="the aliases" />`
      : aliases.data.length === 0
        ? html`<p class="muted">No aliases. Set one with <code>PUT /v1/aliases/NAME</code>.</p>`
        : html`<table class="grid" id="aliases">
            <thead><tr><th>alias</th><th>run</th><th>set</th><th>last moved</th></tr></thead>
            <tbody>${aliases.data.map((alias) => html`<tr key=${alias.name}>
              <td><code>${alias.name}</code></td><td><${RunLink} id=${alias.run_id} /></td>
              <td><${Time} ms=${alias.created_at_ms} /></td><td><${Time} ms=${alias.updated_at_ms} /></td>
            </tr>`)}</tbody>
          </table>`}
  </section>`;
}
