// Metric curves of a run, with other runs of its sweeps overlaid: one uPlot chart per
// metric over the step, fed incrementally from GET /v1/runs/{id}/series?after=CURSOR.

import { useEffect, useRef, useState } from 'preact/hooks';
import { query, request } from '../api.js';
import { POLL_MS } from '../poll.js';
import { html } from '../ui.js';

const COLOURS = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#17becf'];

/** A run's points so far: per metric name, steps ascending (a re-reported step keeps its last value). */
class RunSeries {
  constructor(runId) {
    this.runId = runId;
    this.cursor = 0;
    this.byName = new Map();
  }

  /** Adds one reply's series; returns whether anything changed. */
  add(reply) {
    let changed = false;
    for (const { name, steps, values } of reply.series) {
      if (!steps.length) continue;
      changed = true;
      let series = this.byName.get(name);
      if (!series) this.byName.set(name, (series = { steps: [], values: [] }));
      const last = series.steps.length ? series.steps[series.steps.length - 1] : -Infinity;
      const ordered = steps.every((step, i) => step > (i ? steps[i - 1] : last));
      if (ordered) {
        for (let i = 0; i < steps.length; i += 1) {
          series.steps.push(steps[i]);
          series.values.push(values[i] ?? null);
        }
      } else {
        const merged = new Map(series.steps.map((step, i) => [step, series.values[i]]));
        steps.forEach((step, i) => merged.set(step, values[i] ?? null));
        const sorted = [...merged.keys()].sort((a, b) => a - b);
        series.steps = sorted;
        series.values = sorted.map((step) => merged.get(step));
      }
    }
    this.cursor = reply.cursor;
    return changed;
  }

  /** Fetches everything after the cursor (several pages if the server says `more`). */
  async pull(signal) {
    let changed = false;
    for (;;) {
      const reply = await request(`/v1/runs/${this.runId}/series${query({ after: this.cursor })}`, { signal });
      changed = this.add(reply) || changed;
      if (!reply.more) return changed;
    }
  }
}

/**
 * Curves of run `runId` and of the runs in `overlay`; polls while `live` (the run is
 * not finished), once more after it ends, then stops.
 */
export function RunCharts({ runId, overlay, live }) {
  const store = useRef(new Map());
  const [version, setVersion] = useState(0);
  const [error, setError] = useState(null);
  const [filter, setFilter] = useState('');
  const runs = [runId, ...overlay.filter((id) => id !== runId)];
  const key = runs.join(',');

  useEffect(() => {
    for (const id of runs) if (!store.current.has(id)) store.current.set(id, new RunSeries(id));
    for (const id of [...store.current.keys()]) if (!runs.includes(id)) store.current.delete(id);
    const controller = new AbortController();
    let timer = null;
    let first = true;
    const tick = async () => {
      timer = null;
      if (document.hidden) return (timer = setTimeout(tick, POLL_MS));
      try {
        let changed = false;
        for (const id of runs) changed = (await store.current.get(id).pull(controller.signal)) || changed;
        setError(null);
        if (changed || first) setVersion((v) => v + 1);
        first = false;
      } catch (err) {
        if (err.name === 'AbortError') return;
        setError(err);
      }
      if (live.current) timer = setTimeout(tick, POLL_MS);
    };
    tick();
    return () => {
      controller.abort();
      if (timer !== null) clearTimeout(timer);
    };
  }, [key]);

  // Once a run ends, pull one last time so its final points show.
  const wasLive = useRef(live.current);
  useEffect(() => {
    if (wasLive.current && !live.current) {
      Promise.all(runs.map((id) => store.current.get(id)?.pull())).then(() => setVersion((v) => v + 1), setError);
    }
    wasLive.current = live.current;
  });

  const names = [...new Set(runs.flatMap((id) => [...(store.current.get(id)?.byName.keys() ?? [])]))].sort();
  const shown = names.filter((name) => name.includes(filter));
  useEffect(() => {
    if (version > 0 && !performance.getEntriesByName('relnav:charts-drawn').length) {
      performance.mark('relnav:charts-drawn', { detail: { points: countPoints(store.current) } });
    }
  }, [version]);

  return html`<div class="charts">
    ${error && html`<div class="notice error">Metrics: ${error.message}</div>`}
    ${version === 0 ? html`<p class="muted">Loading metrics…</p>`
      : names.length === 0 ? html`<p class="muted">No metric points yet.</p>`
      : html`<input class="filter" placeholder=${`filter ${names.length} metrics`} value=${filter}
          onInput=${(e) => setFilter(e.target.value)} />
        <div class="chart-grid">${shown.map((name) => html`<${Chart} key=${`${name}|${key}`} name=${name}
          runs=${runs} store=${store.current} version=${version} />`)}</div>`}
  </div>`;
}

function countPoints(store) {
  let points = 0;
  for (const run of store.values()) for (const series of run.byName.values()) points += series.steps.length;
  return points;
}

/** uPlot's aligned data: one x array and one y array per run (null where a run has no point). */
function aligned(name, runs, store) {
  const tables = runs.map((id) => {
    const series = store.get(id)?.byName.get(name);
    return series ? [series.steps, series.values] : [[], []];
  });
  if (tables.length === 1) return tables[0];
  return window.uPlot.join(tables);
}

function Chart({ name, runs, store, version }) {
  const box = useRef(null);
  const plot = useRef(null);
  useEffect(() => {
    const width = Math.max(240, box.current.clientWidth);
    const options = {
      title: name,
      width,
      height: 200,
      scales: { x: { time: false } },
      legend: { show: runs.length > 1 },
      cursor: { drag: { x: true, y: false } },
      series: [{ label: 'step' }, ...runs.map((id, i) => ({
        label: `run ${id}`, stroke: COLOURS[i % COLOURS.length], width: 1.5, spanGaps: true, points: { show: false },
      }))],
      axes: [{}, { size: 60 }],
    };
    plot.current = new window.uPlot(options, aligned(name, runs, store), box.current);
    const resize = new ResizeObserver(() => {
      const w = Math.max(240, box.current?.clientWidth ?? width);
      if (plot.current && Math.abs(plot.current.width - w) > 4) plot.current.setSize({ width: w, height: 200 });
    });
    resize.observe(box.current);
    return () => {
      resize.disconnect();
      plot.current.destroy();
      plot.current = null;
    };
  }, []);
  useEffect(() => {
    if (plot.current && version) plot.current.setData(aligned(name, runs, store));
  }, [version]);
  return html`<div class="chart" data-metric=${name} ref=${box}></div>`;
}

