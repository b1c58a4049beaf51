//! How the argmax hyperedge memberships (Section IV-C's I_PIM) partition a window's agents,
//! scored against the true groups of the synthetic crowds: ARI, the groups on each side,
//! and the share of the largest found group (all agents in one hyperedge scores ARI 0).

use super::ari::adjusted_rand_index;

/// One window's found groups against its true ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowGroups {
    /// The adjusted Rand index of the two partitions.
    pub ari: f64,
    /// Distinct argmax hyperedges among the window's agents.
    pub found: usize,
    /// Distinct true groups among them.
    pub truth: usize,
    /// The largest found group's share of the agents.
    pub largest_share: f64,
}

/// Means over windows of [`WindowGroups`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupSummary {
    /// Mean ARI.
    pub ari: f64,
    /// Mean found groups per window.
    pub found: f64,
    /// Mean true groups per window.
    pub truth: f64,
    /// Mean share of the largest found group.
    pub largest_share: f64,
}

/// Sums of [`WindowGroups`] over the windows scored so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct GroupTally {
    sums: [f64; 4],
    windows: usize,
}

impl GroupTally {
    /// Adds the windows of one batch: `probs` is `[windows, n, M]`, `truth[w]` the groups
    /// of window w's real agents, which come first (the padded rows after them are not read).
    pub fn add_batch(&mut self, probs: &[f32], n: usize, m: usize, truth: &[Vec<i64>]) {
        for (w, groups) in truth.iter().enumerate() {
            let rows = &probs[w * n * m..(w * n + groups.len()) * m];
            let window = score_window(rows, m, groups);
            let values = [window.ari, window.found as f64, window.truth as f64, window.largest_share];
            for (sum, value) in self.sums.iter_mut().zip(values) {
                *sum += value;
            }
            self.windows += 1;
        }
    }

    /// The means, `None` before any window.
    pub fn summary(&self) -> Option<GroupSummary> {
        let n = self.windows as f64;
        let [ari, found, truth, largest_share] = self.sums.map(|sum| sum / n);
        (0 < self.windows).then_some(GroupSummary { ari, found, truth, largest_share })
    }
}

/// One window: `rows` is `[agents, M]`, each agent's membership of each hyperedge.
pub fn score_window(rows: &[f32], m: usize, truth: &[i64]) -> WindowGroups {
    let predicted: Vec<i64> = rows.chunks_exact(m.max(1)).map(|row| argmax(row) as i64).collect();
    let mut sizes = vec![0usize; m.max(1)];
    for &label in &predicted {
        sizes[label as usize] += 1;
    }
    let mut true_labels = truth.to_vec();
    true_labels.sort_unstable();
    true_labels.dedup();
    let largest = sizes.iter().copied().max().unwrap_or(0);
    WindowGroups {
        ari: adjusted_rand_index(truth, &predicted),
        found: sizes.iter().filter(|&&size| 0 < size).count(),
        truth: true_labels.len(),
        largest_share: largest as f64 / truth.len().max(1) as f64,
    }
}

/// The index of the largest value, the first of equal ones.
fn argmax(row: &[f32]) -> usize {
    row.iter().enumerate().fold((0, f32::NEG_INFINITY), |best, (i, &v)| if best.1 < v { (i, v) } else { best }).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memberships_are_scored_per_window_on_real_agents_only() {
        let (n, m) = (3, 2);
        #[rustfmt::skip]
        let probs = [
            // Window 0: agents 0 and 1 in hyperedge 1, agent 2 in hyperedge 0.
            0.2, 0.8,  0.1, 0.9,  0.7, 0.3,
            // Window 1: both real agents in hyperedge 0; the padded row says otherwise.
            0.6, 0.4,  0.9, 0.1,  0.0, 1.0,
        ];
        let truth = [vec![7, 7, 9], vec![1, 2]];
        // Window 0's groups match up to the labels: ARI 1. Window 1's two people are in
        // two groups but predicted together: a single cluster scores 0.
        let first = score_window(&probs[..6], m, &truth[0]);
        assert_eq!(first, WindowGroups { ari: 1.0, found: 2, truth: 2, largest_share: 2.0 / 3.0 });
        let second = score_window(&probs[6..10], m, &truth[1]);
        assert_eq!(second, WindowGroups { ari: 0.0, found: 1, truth: 2, largest_share: 1.0 });
        let mut tally = GroupTally::default();
        assert_eq!(tally.summary(), None);
        tally.add_batch(&probs, n, m, &truth);
        let summary = tally.summary().expect("two windows");
        assert!((summary.ari - 0.5).abs() < 1e-12 && summary.found == 1.5 && summary.truth == 2.0, "{summary:?}");
        assert!((summary.largest_share - (2.0 / 3.0 + 1.0) / 2.0).abs() < 1e-12, "{summary:?}");
        // Relabelled hyperedges score the same.
        let swapped: Vec<f32> = probs.chunks(2).flat_map(|row| [row[1], row[0]]).collect();
        let mut relabelled = GroupTally::default();
        relabelled.add_batch(&swapped, n, m, &truth);
        assert_eq!(relabelled.summary(), Some(summary));
    }

    #[test]
    fn argmax_takes_the_first_of_equal_maxima() {
        assert_eq!(argmax(&[0.1, 0.7, 0.7]), 1);
        assert_eq!(argmax(&[0.5]), 0);
    }
}
