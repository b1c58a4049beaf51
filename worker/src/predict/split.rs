//! Crowded training batches cut into sub-batches of similar agent counts: less padded O(N^2) pair work, the same loss.
//! Section IV-F's loss is a sum over windows divided by the batch's real agents, so sub-batch losses add up to it exactly.
//!
//! A batch is padded to its largest window, and every pairwise part of the model
//! (the encoder's pair MLPs, GRU-CG, the decoder's edge functions) runs on
//! `windows x rows^2` pairs, padding included. One crowded window among ordinary
//! ones (ETH-UCY eth: 57 agents beside 34-48) doubles the pair work of its batch.
//! [`plan`] cuts a batch, in its own order, into contiguous runs of windows that
//! minimise the padded pairs plus a fixed cost per run (each run is one more
//! forward and backward pass of many small ops). Training sums the runs' gradients,
//! each loss scaled by its share of the batch's real agents, and steps the
//! optimizer once: the gradient of the whole batch's loss, except that the Gumbel
//! noise is drawn per run (same distribution, other draws).

use std::ops::Range;

/// The fixed cost of one more sub-batch, in padded agent pairs: picked by training
/// speed (`relnav bench predict`, full model, ETH-UCY eth train batches, two runs
/// side by side, AMD EPYC host, 2026-12-16): 0 / 32 / 64 / 128 / 512 / 2,048 gave
/// 41-45 / 49.9 / 51.3 / 51.4-51.6 / 44.9 / 42.7 samples/s.
pub const RUN_COST_PAIRS: usize = 128;

/// Runs per batch at least, where it has the windows: burn-flex runs element-wise ops
/// on one thread, so two runs side by side are what use a second core. A constant,
/// not the thread count, so the cut (and the noise drawn per run) is the same on any machine.
pub const PARALLEL_RUNS: usize = 2;

/// Contiguous runs of windows covering `0..n_agents.len()` that minimise the sum over
/// runs of `run_cost + windows * max_agents^2` (dynamic programming over the cut
/// points; best for windows sorted by agent count, as [`bucketed_batches`] makes
/// them), then the costliest run halved until there are `min_runs` (or every run is
/// one window). An empty batch has no runs.
///
/// [`bucketed_batches`]: super::train::bucketed_batches
pub fn plan(n_agents: &[usize], run_cost: usize, min_runs: usize) -> Vec<Range<usize>> {
    let mut runs = cheapest(n_agents, run_cost);
    while runs.len() < min_runs {
        let Some((at, run)) =
            runs.iter().enumerate().filter(|(_, run)| 1 < run.len()).max_by_key(|(_, run)| padded_pairs(n_agents, run))
        else {
            break;
        };
        let (start, middle, end) = (run.start, run.start + run.len() / 2, run.end);
        runs.splice(at..=at, [start..middle, middle..end]);
    }
    runs
}

/// windows x rows^2 of a run: the agent pairs of its padded sub-batch.
fn padded_pairs(n_agents: &[usize], run: &Range<usize>) -> usize {
    run.len() * n_agents[run.clone()].iter().max().map_or(0, |n| n * n)
}

/// The runs of [`plan`] before any halving.
fn cheapest(n_agents: &[usize], run_cost: usize) -> Vec<Range<usize>> {
    let len = n_agents.len();
    // best[j]: the least cost of windows 0..j, reached by a last run starting at from[j].
    let mut best = vec![0usize; len + 1];
    let mut from = vec![0usize; len + 1];
    for end in 1..=len {
        let mut rows = 0;
        best[end] = usize::MAX;
        for start in (0..end).rev() {
            rows = rows.max(n_agents[start]);
            let cost = best[start].saturating_add(run_cost + (end - start) * rows * rows);
            if cost < best[end] {
                (best[end], from[end]) = (cost, start);
            }
        }
    }
    let mut runs = Vec::new();
    let mut end = len;
    while 0 < end {
        runs.push(from[end]..end);
        end = from[end];
    }
    runs.reverse();
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The padded pairs and run costs of `runs`.
    fn cost(n_agents: &[usize], runs: &[Range<usize>], run_cost: usize) -> usize {
        runs.iter().map(|run| run_cost + padded_pairs(n_agents, run)).sum()
    }

    #[test]
    fn runs_cover_the_batch_in_order() {
        let n = [2, 3, 3, 9, 9, 30, 31, 57];
        for run_cost in [0, 10, RUN_COST_PAIRS, 1 << 20] {
            let runs = plan(&n, run_cost, 1);
            assert_eq!(runs.first().map(|run| run.start), Some(0));
            assert_eq!(runs.last().map(|run| run.end), Some(n.len()));
            assert!(runs.windows(2).all(|pair| pair[0].end == pair[1].start), "{runs:?}");
            assert!(runs.iter().all(|run| !run.is_empty()));
        }
        assert!(plan(&[], RUN_COST_PAIRS, PARALLEL_RUNS).is_empty());
        assert_eq!(plan(&[7], RUN_COST_PAIRS, PARALLEL_RUNS), vec![0..1]);
    }

    #[test]
    fn similar_windows_stay_together_and_a_crowded_one_goes_alone() {
        // Padding one window of 3 to 4 rows costs 7 pairs, far below a run's cost.
        assert_eq!(plan(&[3, 4, 4, 4], RUN_COST_PAIRS, 1), vec![0..4]);
        // Halved for a second core; the halves of a crowded run first.
        assert_eq!(plan(&[3, 4, 4, 4], RUN_COST_PAIRS, 2), vec![0..2, 2..4]);
        assert_eq!(plan(&[2, 2, 9, 9, 9, 9], 1 << 20, 3), vec![0..3, 3..4, 4..6]);
        // 31 windows of 40 padded to 57 cost 31 * (57^2 - 40^2) pairs.
        let mut crowded = vec![40; 31];
        crowded.push(57);
        assert_eq!(plan(&crowded, RUN_COST_PAIRS, PARALLEL_RUNS), vec![0..31, 31..32]);
        // At a tiny run cost every change of agent count is a cut; at a huge one, none.
        assert_eq!(plan(&[2, 2, 5, 7, 7], 1, 1), vec![0..2, 2..3, 3..5]);
        assert_eq!(plan(&[2, 2, 5, 7, 7], 1 << 20, 1), vec![0..5]);
    }

    #[test]
    fn no_other_cut_is_cheaper() {
        // Every partition of a small batch into contiguous runs, by its cut mask.
        let n = [3, 5, 6, 6, 11, 12, 20, 34];
        for run_cost in [0, 16, 100, RUN_COST_PAIRS] {
            let planned = cost(&n, &cheapest(&n, run_cost), run_cost);
            for mask in 0u32..1 << (n.len() - 1) {
                let mut runs = Vec::new();
                let mut start = 0;
                for cut in 1..n.len() {
                    if mask & (1 << (cut - 1)) != 0 {
                        runs.push(start..cut);
                        start = cut;
                    }
                }
                runs.push(start..n.len());
                assert!(planned <= cost(&n, &runs, run_cost), "cost {run_cost}: {runs:?} beats the plan");
            }
        }
    }
}
