// Cancel and retry buttons for a run or a sweep (POST .../cancel, .../retry), with the
// server's refusal shown beside them.

import { useState } from 'preact/hooks';
import { request } from '../api.js';
import { html } from '../ui.js';

const CANCELLABLE = ['queued', 'leased'];
const RETRYABLE = ['failed', 'dead', 'cancelled'];

function useAction(onDone) {
  const [error, setError] = useState(null);
  const act = async (path) => {
    setError(null);
    try {
      await request(path, { method: 'POST' });
      onDone?.();
    } catch (err) {
      setError(err.message);
    }
  };
  return [act, error];
}

export function RunActions({ run, onDone, small }) {
  const [act, error] = useAction(onDone);
  return html`<span class=${small ? 'actions small' : 'actions'}>
    ${CANCELLABLE.includes(run.status) && html`<button class="cancel" onClick=${() => act(`/v1/runs/${run.id}/cancel`)}>cancel</button>`}
    ${RETRYABLE.includes(run.status) && html`<button class="retry" onClick=${() => act(`/v1/runs/${run.id}/retry`)}>retry</button>`}
    ${error && html`<span class="error-text">${error}</span>`}</span>`;
}

export function SweepActions({ sweep, onDone }) {
  const [act, error] = useAction(onDone);
  const open = (sweep.counts.queued ?? 0) + (sweep.counts.leased ?? 0);
  if (!open && !error) return null;
  return html`<span class="actions">
    ${open > 0 && html`<button class="cancel" onClick=${() => act(`/v1/sweeps/${sweep.id}/cancel`)}>cancel sweep (${open} open runs)</button>`}
    ${error && html`<span class="error-text">${error}</span>`}</span>`;
}
