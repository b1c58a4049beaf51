//! The adjusted Rand index between two partitions of the same items (Hubert and Arabie, 1985).
//! Scores the argmax hyperedge membership against ground-truth groups on synthetic data.
//!
//! ARI = (sum_ij C(n_ij, 2) - E) / (max - E), with E = sum_i C(a_i, 2) sum_j C(b_j, 2) / C(n, 2)
//! and max = (sum_i C(a_i, 2) + sum_j C(b_j, 2)) / 2, over the contingency table n_ij of
//! the two labelings and its row and column sums a_i, b_j. Labels are arbitrary
//! integers; only which items share a label matters. Where max = E (both
//! partitions trivial in the same way) the index is 1 for identical partitions
//! and 0 otherwise; fewer than two items give 1 (scikit-learn's conventions).

use std::collections::HashMap;

/// The adjusted Rand index of `truth` and `predicted`.
///
/// # Panics
/// If the two labelings have different lengths.
pub fn adjusted_rand_index(truth: &[i64], predicted: &[i64]) -> f64 {
    assert_eq!(truth.len(), predicted.len(), "labelings must cover the same items");
    let n = truth.len();
    if n < 2 {
        return 1.0;
    }
    let pairs = |count: usize| (count * count.saturating_sub(1) / 2) as f64;
    let mut table: HashMap<(i64, i64), usize> = HashMap::new();
    let mut rows: HashMap<i64, usize> = HashMap::new();
    let mut cols: HashMap<i64, usize> = HashMap::new();
    for (&t, &p) in truth.iter().zip(predicted) {
        *table.entry((t, p)).or_default() += 1;
        *rows.entry(t).or_default() += 1;
        *cols.entry(p).or_default() += 1;
    }
    let index: f64 = table.values().map(|&c| pairs(c)).sum();
    let row_pairs: f64 = rows.values().map(|&c| pairs(c)).sum();
    let col_pairs: f64 = cols.values().map(|&c| pairs(c)).sum();
    let expected = row_pairs * col_pairs / pairs(n);
    let max = (row_pairs + col_pairs) / 2.0;
    if max == expected {
        // Both partitions are all-singletons or one block: identical or not.
        return if index == max { 1.0 } else { 0.0 };
    }
    (index - expected) / (max - expected)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(truth: &[i64], predicted: &[i64], expect: f64) {
        let got = adjusted_rand_index(truth, predicted);
        assert!((got - expect).abs() < 1e-12, "ARI({truth:?}, {predicted:?}) = {got}, expected {expect}");
    }

    #[test]
    fn identical_partitions_score_one_whatever_the_labels() {
        check(&[0, 0, 1, 1], &[0, 0, 1, 1], 1.0);
        check(&[0, 0, 1, 1], &[7, 7, 3, 3], 1.0);
        check(&[5, 5, 5], &[1, 1, 1], 1.0);
        check(&[1, 2, 3], &[4, 5, 6], 1.0);
    }

    #[test]
    fn crossed_pairs_score_minus_one_half() {
        // Contingency all ones: index 0; a = b = (2, 2) give 2 pairs each; C(4, 2) = 6.
        // E = 2 * 2 / 6 = 2/3, max = 2, ARI = (0 - 2/3) / (2 - 2/3) = -1/2.
        check(&[0, 0, 1, 1], &[0, 1, 0, 1], -0.5);
    }

    #[test]
    fn a_split_group_scores_by_hand() {
        // Rows (3, 3) give 6 pairs, columns (2, 2, 2) give 3, cells (2, 1, 1, 2) give 2;
        // C(6, 2) = 15, E = 18 / 15 = 1.2, max = 4.5: ARI = 0.8 / 3.3.
        check(&[0, 0, 0, 1, 1, 1], &[0, 0, 1, 1, 2, 2], 0.8 / 3.3);
    }

    #[test]
    fn trivial_disagreements_score_zero() {
        check(&[0, 0, 0], &[0, 1, 2], 0.0);
        check(&[3], &[4], 1.0);
    }
}
