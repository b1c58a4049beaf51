// Small shared pieces of the dashboard's pages: links, status badges, progress
// bars, ages, error and not-found views. Text goes through htm, which never parses HTML.

import { h } from 'preact';
import htm from 'htm';

export const html = htm.bind(h);

export const STATUSES = ['queued', 'leased', 'succeeded', 'failed', 'dead', 'cancelled'];
/** The statuses a run does not leave by itself. */
export const FINISHED = ['succeeded', 'failed', 'dead', 'cancelled'];

/** Runs of a sweep's `counts` that have finished. */
export function finishedCount(counts) {
  return FINISHED.reduce((sum, status) => sum + (counts[status] ?? 0), 0);
}

export function Status({ status }) {
  return html`<span class=${`status status-${status}`}>${status}</span>`;
}

/** A bar of the fraction done; with `phase`, of that phase, named before the bar. */
export function Progress({ value, title, phase }) {
  const pct = Math.max(0, Math.min(1, Number(value) || 0)) * 100;
  const label = `${phase ? `${phase} ` : ''}${pct.toFixed(0)} %`;
  const bar = html`<span class="progress" title=${title ?? label} role="progressbar"
    aria-valuenow=${pct.toFixed(0)} aria-valuemin="0" aria-valuemax="100" aria-valuetext=${label}>
    <span class="progress-fill" style=${{ width: `${pct}%` }}></span></span>`;
  return phase ? html`<span class="phase">${phase}</span> ${bar}` : bar;
}

/** A sweep's progress: the stacked share of each status. */
export function StatusBar({ counts, total }) {
  const parts = STATUSES.filter((status) => counts[status]);
  return html`<span class="statusbar" title=${parts.map((s) => `${s} ${counts[s]}`).join(', ')}>
    ${parts.map((status) => html`<span class=${`bar-${status}`}
      style=${{ width: `${(100 * counts[status]) / Math.max(total, 1)}%` }}></span>`)}</span>`;
}

export function Counts({ counts }) {
  const parts = STATUSES.filter((status) => counts[status]);
  if (!parts.length) return html`<span class="muted">no runs</span>`;
  return html`<span class="counts">${parts.map(
    (status) => html`<span class=${`count status-${status}`}>${counts[status]} ${status}</span> `,
  )}</span>`;
}

/** "3 min ago" from epoch milliseconds. */
export function age(ms) {
  if (ms === null || ms === undefined) return '';
  const seconds = Math.max(0, (Date.now() - ms) / 1000);
  if (seconds < 60) return `${seconds.toFixed(0)} s ago`;
  if (seconds < 3600) return `${(seconds / 60).toFixed(0)} min ago`;
  if (seconds < 86400) return `${(seconds / 3600).toFixed(1)} h ago`;
  return `${(seconds / 86400).toFixed(1)} d ago`;
}

export function Time({ ms }) {
  if (ms === null || ms === undefined) return html`<span class="muted">-</span>`;
  return html`<time datetime=${new Date(ms).toISOString()} title=${new Date(ms).toLocaleString()}>${age(ms)}</time>`;
}

export function RunLink({ id }) {
  return html`<a href=${`#/runs/${id}`}>run ${id}</a>`;
}

export function SweepLink({ id, name }) {
  return html`<a href=${`#/sweeps/${id}`}>${name ?? `sweep ${id}`}</a>`;
}

/** What a failed load shows: "not found" for a 404, else the error. */
export function Failure({ error, what }) {
  if (error.status === 404) {
    return html`<div class="notice not-found"><h2>${what} not found</h2><p>${error.message}</p>
      <p><a href="#/sweeps">All sweeps</a></p></div>`;
  }
  return html`<div class="notice error"><strong>Could not load ${what}:</strong> ${error.message}</div>`;
}

export function Loading() {
  return html`<p class="muted">Loading…</p>`;
}

/** What a view shows before its first reply: the failure, or that it is loading. */
export function Pending({ error, what }) {
  return error ? html`<${Failure} error=${error} what=${what} />` : html`<${Loading} />`;
}

export function Json({ value }) {
  return html`<pre class="json">${JSON.stringify(value, null, 2)}</pre>`;
}

/** A number for a table: up to 4 significant decimals, integers as they are. */
export function number(value) {
  if (value === null || value === undefined) return '-';
  if (Number.isInteger(value)) return String(value);
  return Math.abs(value) >= 1000 ? value.toFixed(1) : value.toPrecision(4);
}

/** Saves `text` as a file named `name`. */
export function download(name, text, type = 'text/plain') {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const link = document.createElement('a');
  link.href = url;
  link.download = name;
  link.click();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
