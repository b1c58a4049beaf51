// Polling without floods or leaks: one call at a time per view, the next one
// `interval` after the last ended, paused while the tab is hidden, stopped on unmount.

import { useEffect, useRef, useState } from 'preact/hooks';

/** Milliseconds between polls: `?poll=MS` in the page's address (tests use it), else 2 s. */
export const POLL_MS = (() => {
  const asked = Number(new URLSearchParams(location.search).get('poll'));
  return Number.isFinite(asked) && asked >= 50 ? asked : 2000;
})();

/** The longest wait between tries while the server does not answer. */
const MAX_BACKOFF_MS = 10000;

/**
 * Runs `load()` now and then again `POLL_MS` after each call ends (doubling up to 10 s
 * after failures), while the component is mounted and `key` is unchanged. Returns
 * `{data, error, reload}`: the last value, the last error (cleared by a success).
 * `load` may return `undefined` to keep the previous value (an incremental poll).
 */
export function usePoll(load, key, { interval = POLL_MS } = {}) {
  const [result, setResult] = useState({ data: undefined, error: null });
  const wake = useRef(() => {});
  useEffect(() => {
    let stopped = false;
    let timer = null;
    let failures = 0;
    setResult({ data: undefined, error: null });
    const tick = async () => {
      timer = null;
      if (stopped) return;
      if (document.hidden) return schedule(interval);
      try {
        const data = await load();
        failures = 0;
        if (!stopped) setResult((old) => ({ data: data === undefined ? old.data : data, error: null }));
      } catch (error) {
        failures += 1;
        if (!stopped) setResult((old) => ({ data: old.data, error }));
        // A missing resource stays missing: stop asking.
        if (error.status === 404 || error.status === 400) return;
      }
      schedule(failures ? Math.min(interval * 2 ** failures, MAX_BACKOFF_MS) : interval);
    };
    const schedule = (ms) => {
      if (!stopped && timer === null) timer = setTimeout(tick, ms);
    };
    wake.current = () => {
      if (timer !== null) {
        clearTimeout(timer);
        timer = null;
        tick();
      }
    };
    tick();
    return () => {
      stopped = true;
      if (timer !== null) clearTimeout(timer);
    };
  }, [key]);
  return { ...result, reload: () => wake.current() };
}
