//! The navigator's learning curves (Section V's training; CrowdNav++'s progress plots): return,
//! rates, PPO's diagnostics, sigma, speed and each reward term's episode mean over env steps.
//!
//! Drawn from `nav.train`'s metric points, from the coordinator or from a local run's
//! `metrics.tsv` (`relnav run --out`), with the predictor's chart types.

use std::collections::BTreeMap;

use crate::figure::{ChartGrid, Corner, LineChart, Series};

/// Per-metric points `(env steps, value)` of one run, in step order.
pub type Curves = BTreeMap<String, Vec<(f64, f64)>>;

/// One training run's curves and its legend text.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveRecord {
    /// The legend's text.
    pub label: String,
    /// Its metric points.
    pub metrics: Curves,
}

/// Runs of one config under different seeds, drawn as one line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CurveGroup {
    /// The legend's text.
    pub label: String,
    /// Each seed's metric points.
    pub runs: Vec<Curves>,
}

/// The charts: metric, title, where the legend goes.
const CHARTS: [(&str, &str, Corner); 22] = [
    ("train_return", "mean return, last 100 episodes", Corner::UpperLeft),
    ("train_sr_pct", "success rate %, last 100 episodes", Corner::UpperLeft),
    ("train_cr_pct", "collision rate %, last 100 episodes", Corner::UpperRight),
    ("train_tr_pct", "timeout rate %, last 100 episodes", Corner::UpperRight),
    ("val_sr_pct", "validation success rate %, mean actions", Corner::UpperLeft),
    ("val_cr_pct", "validation collision rate %, mean actions", Corner::UpperRight),
    ("val_tr_pct", "validation timeout rate %, mean actions", Corner::UpperRight),
    ("lr", "learning rate", Corner::UpperRight),
    ("policy_loss", "policy loss", Corner::UpperRight),
    ("value_loss", "value loss", Corner::UpperRight),
    ("approx_kl", "approx KL", Corner::UpperRight),
    ("entropy", "entropy", Corner::UpperRight),
    ("explained_variance", "explained variance", Corner::UpperLeft),
    ("sigma", "policy sigma, m/s", Corner::UpperRight),
    ("action_norm", "mean action norm (unclipped), m/s", Corner::UpperRight),
    ("speed_mps", "mean commanded speed, m/s", Corner::UpperLeft),
    ("train_reward_goal", "r_goal, episode mean", Corner::UpperLeft),
    ("train_reward_prediction", "r_pred_h, episode mean", Corner::UpperRight),
    ("train_reward_obstacle_distance", "r_dist_o, episode mean", Corner::UpperRight),
    ("train_reward_group", "r_group, episode mean", Corner::UpperRight),
    ("train_reward_group_inside", "group-inside penalty, episode mean", Corner::UpperRight),
    ("train_reward_terminal", "terminal reward, episode mean", Corner::UpperLeft),
];

/// One chart per metric, one line per run, against env steps.
pub fn learning_curves(runs: &[CurveRecord]) -> ChartGrid {
    grid(|metric| {
        runs.iter()
            .filter_map(|run| {
                let points = run.metrics.get(metric).filter(|p| !p.is_empty())?.clone();
                Some(Series { label: run.label.clone(), points, ..Series::default() })
            })
            .collect()
    })
}

/// [`learning_curves`] with one line per group: the mean over its seeds at the env
/// steps all of them logged, one sample standard deviation shaded either side (how the
/// networks' return and SR curves are compared).
pub fn learning_curves_over_seeds(groups: &[CurveGroup]) -> ChartGrid {
    grid(|metric| {
        groups
            .iter()
            .filter_map(|group| {
                let curves: Vec<Vec<(f64, f64)>> =
                    group.runs.iter().filter_map(|run| run.get(metric).filter(|p| !p.is_empty()).cloned()).collect();
                Series::mean_over(&group.label, &curves)
            })
            .collect()
    })
}

/// The charts of [`CHARTS`] with the lines `series` gives for each metric; a chart
/// with none is left out.
fn grid(series: impl Fn(&str) -> Vec<Series>) -> ChartGrid {
    let charts = CHARTS
        .iter()
        .map(|&(metric, title, legend)| LineChart {
            title: title.to_owned(),
            x_label: "env steps".into(),
            y_label: metric.to_owned(),
            series: series(metric),
            legend,
        })
        .filter(|chart| !chart.series.is_empty())
        .collect();
    ChartGrid { charts, columns: 3 }
}

/// Metric points `(name, step, value)` as curves in step order; a step given twice (a
/// resumed run logs its steps again) keeps the later value.
pub fn curves<'a>(points: impl IntoIterator<Item = (&'a str, u64, f64)>) -> Curves {
    let mut by_name: BTreeMap<String, BTreeMap<u64, f64>> = BTreeMap::new();
    for (name, step, value) in points {
        by_name.entry(name.to_owned()).or_default().insert(step, value);
    }
    by_name
        .into_iter()
        .map(|(name, points)| (name, points.into_iter().map(|(step, value)| (step as f64, value)).collect()))
        .collect()
}

/// Reads `relnav run --out`'s `metrics.tsv` (`step`, `name`, `value` after a header);
/// a step logged twice (a resumed run) keeps its latest value.
pub fn read_tsv(text: &str) -> Result<Curves, String> {
    let mut points = Vec::new();
    for (number, line) in text.lines().enumerate().skip(1) {
        let fields: Vec<&str> = line.split('\t').collect();
        let [step, name, value] = fields[..] else {
            return Err(format!("line {}: expected step, name and value separated by tabs", number + 1));
        };
        let step = step.parse::<u64>().map_err(|err| format!("line {}: step {step:?}: {err}", number + 1))?;
        let value = value.parse::<f64>().map_err(|err| format!("line {}: value {value:?}: {err}", number + 1))?;
        points.push((name, step, value));
    }
    Ok(curves(points))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tsv_curves_keep_the_latest_point_and_draw_one_chart_per_logged_metric() {
        let text = "step\tname\tvalue\n480\ttrain_return\t-3.5\n960\ttrain_return\t-2\n480\ttrain_return\t-4\n480\tapprox_kl\t0.01\n";
        let curves = read_tsv(text).expect("parses");
        assert_eq!(curves["train_return"], vec![(480.0, -4.0), (960.0, -2.0)]);
        let grid = learning_curves(&[CurveRecord { label: "cv".into(), metrics: curves }]);
        let titles: Vec<&str> = grid.charts.iter().map(|c| c.title.as_str()).collect();
        assert_eq!(titles, ["mean return, last 100 episodes", "approx KL"]);
        assert!(read_tsv("step\tname\tvalue\n1\tx\n").is_err());
        assert!(read_tsv("step\tname\tvalue\nten\tx\t1\n").expect_err("bad step").contains("line 2"));
    }

    #[test]
    fn seed_groups_draw_their_mean_and_sample_spread() {
        let run = |values: [f64; 3]| -> Curves {
            let points = [480.0, 960.0, 1440.0].into_iter().zip(values).collect();
            [("train_sr_pct".to_owned(), points)].into_iter().collect()
        };
        let groups = [
            CurveGroup { label: "compact".into(), runs: vec![run([0.0, 2.0, 4.0]), run([2.0, 4.0, 8.0])] },
            CurveGroup { label: "crowdnav".into(), runs: vec![run([1.0, 1.0, 1.0])] },
        ];
        let grid = learning_curves_over_seeds(&groups);
        assert_eq!(grid.charts.len(), 1, "one chart: the only metric logged");
        let [compact, crowdnav] = &grid.charts[0].series[..] else { panic!("one line per group") };
        assert_eq!(compact.label, "compact (2 seeds)");
        assert_eq!(compact.points, [(480.0, 1.0), (960.0, 3.0), (1440.0, 6.0)]);
        let spread = std::f64::consts::SQRT_2; // sample std of {0, 2}, of {2, 4}, and half of {4, 8}'s
        let expected = [
            (480.0, 1.0 - spread, 1.0 + spread),
            (960.0, 3.0 - spread, 3.0 + spread),
            (1440.0, 6.0 - 2.0 * spread, 6.0 + 2.0 * spread),
        ];
        for (got, want) in compact.band.iter().zip(expected) {
            assert!((got.1 - want.1).abs() < 1e-12 && (got.2 - want.2).abs() < 1e-12, "{got:?} against {want:?}");
        }
        assert_eq!(crowdnav.points, [(480.0, 1.0), (960.0, 1.0), (1440.0, 1.0)]);
    }
}
