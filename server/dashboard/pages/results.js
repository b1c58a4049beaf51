// A sweep's result table (GET /v1/sweeps/{id}/table): rows, columns and metrics picked
// from what the runs have (GET .../fields) and their seeds, mean ± std with n, copied or saved as md, csv, tex.

import { useEffect, useState } from 'preact/hooks';
import { query, request } from '../api.js';
import { FINISHED, download, html, number } from '../ui.js';

const EXTENSIONS = { md: 'md', csv: 'csv', tex: 'tex' };

export function ResultTable({ sweep }) {
  // Fields and the table change only when runs end: refetch on the finished counts.
  const ended = FINISHED.map((s) => sweep.counts[s] ?? 0).join('/');
  const [fields, setFields] = useState(null);
  const [choice, setChoice] = useState(null);
  const [table, setTable] = useState(null);
  const [error, setError] = useState(null);
  const [note, setNote] = useState('');

  useEffect(() => {
    request(`/v1/sweeps/${sweep.id}/fields`).then((got) => {
      setFields(got);
      // Until the user picks, the table shows every row path and every metric so far.
      setChoice((old) => (old?.picked ? old : { rows: got.config_paths, cols: '', metrics: got.metrics, digits: 3 }));
    }, setError);
  }, [sweep.id, ended]);

  const params = choice && {
    rows: choice.rows.join(','), cols: choice.cols, metric: choice.metrics.join(','), digits: choice.digits,
  };
  const path = (format) => `/v1/sweeps/${sweep.id}/table${query({ ...params, format })}`;
  useEffect(() => {
    if (!choice?.metrics.length) return;
    request(path('json')).then((got) => { setTable(got); setError(null); }, setError);
  }, [sweep.id, ended, JSON.stringify(choice)]);

  useEffect(() => {
    if (table && !performance.getEntriesByName('relnav:table-drawn').length) {
      performance.mark('relnav:table-drawn', { detail: { rows: table.row_labels.length, cells: table.cells.length } });
    }
  }, [table]);

  if (!fields) return error ? html`<div class="notice error">${error.message}</div>` : html`<p class="muted">Loading…</p>`;
  if (!fields.metrics.length) return html`<p class="muted" id="no-results">No results yet: the table fills in as runs succeed.</p>`;

  const exported = async (format, copy) => {
    const text = await request(path(format), { as: 'text' });
    if (copy) {
      await navigator.clipboard.writeText(text).then(() => setNote('Copied as Markdown.'), () => setNote('The browser refused the clipboard; use Download.'));
    } else {
      download(`sweep-${sweep.id}.${EXTENSIONS[format]}`, text);
    }
  };
  const toggle = (list, item) => (list.includes(item) ? list.filter((x) => x !== item) : [...list, item]);
  const pick = (change) => setChoice({ ...choice, ...change, picked: true });
  // `seed` (the runs' seed, not a config path) can label rows or columns too.
  const labels = [...fields.config_paths, 'seed'];
  return html`<div class="results">
    <div class="controls">
      <fieldset><legend>rows</legend>${labels.map((p) => html`<label>
        <input type="checkbox" checked=${choice.rows.includes(p)} onChange=${() => pick({ rows: toggle(choice.rows, p), cols: choice.cols === p ? '' : choice.cols })} />${p}</label>`)}
        ${fields.config_paths.length === 0 && html`<span class="muted">no grid: one row</span>`}</fieldset>
      <fieldset><legend>columns</legend><select value=${choice.cols} onChange=${(e) => pick({ cols: e.target.value, rows: choice.rows.filter((r) => r !== e.target.value) })}>
        <option value="">none</option>${labels.map((p) => html`<option value=${p}>${p}</option>`)}</select></fieldset>
      <fieldset><legend>metrics</legend>${fields.metrics.map((m) => html`<label>
        <input type="checkbox" checked=${choice.metrics.includes(m)} onChange=${() => pick({ metrics: toggle(choice.metrics, m) })} />${m}</label>`)}</fieldset>
      <fieldset><legend>export</legend>
        <button onClick=${() => exported('md', true)}>copy Markdown</button>
        ${Object.keys(EXTENSIONS).map((f) => html` <button onClick=${() => exported(f, false)}>${f}</button>`)}
        <span class="muted">${note}</span></fieldset>
    </div>
    ${error && html`<div class="notice error">${error.field ? html`<code>${error.field}</code>: ` : ''}${error.message}</div>`}
    ${table && choice.metrics.length ? html`<${Grid} table=${table} />` : html`<p class="muted">Pick at least one metric.</p>`}
  </div>`;
}

/** The table as HTML: a row per row label, a column per (column label, metric). */
function Grid({ table }) {
  const index = new Map(table.cells.map((cell) => [`${cell.row.join('\u0000')}\u0001${cell.col ?? ''}\u0001${cell.metric}`, cell]));
  const columns = table.col_labels.flatMap((col) => table.metrics.map((metric) => ({ col, metric })));
  const heads = table.rows.length ? table.rows : ['runs'];
  return html`<div class="scroll"><table class="grid results-table" id="results-table">
    <thead><tr>${heads.map((head) => html`<th>${head}</th>`)}${columns.map(({ col, metric }) => html`<th>${col === null ? metric : `${metric} (${table.cols}=${col})`}</th>`)}</tr></thead>
    <tbody>${table.row_labels.map((row) => html`<tr>
      ${(row.length ? row : ['all']).map((label) => html`<td>${label}</td>`)}
      ${columns.map(({ col, metric }) => html`<${CellView} cell=${index.get(`${row.join('\u0000')}\u0001${col ?? ''}\u0001${metric}`)} />`)}
    </tr>`)}</tbody></table></div>`;
}

function CellView({ cell }) {
  if (!cell) return html`<td class="muted">-</td>`;
  const notes = [
    cell.failed ? `${cell.failed} failed` : '',
    cell.cancelled ? `${cell.cancelled} cancelled` : '',
    cell.pending ? `${cell.pending} pending` : '',
  ].filter(Boolean).join(', ');
  return html`<td class="num">${cell.mean === null ? '-' : number(cell.mean)}${cell.std !== null ? html` <span class="pm">± ${number(cell.std)}</span>` : ''}
    <span class="n">(n=${cell.n})</span>${notes ? html` <span class="warn">${notes}</span>` : ''}</td>`;
}
