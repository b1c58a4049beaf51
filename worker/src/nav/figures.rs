//! The navigator's learning curves (Section V's training; CrowdNav++'s progress plots):
//! return, success / collision / timeout rates, PPO's losses and diagnostics over env steps.
//!
//! Drawn from `nav.train`'s metric points, from the coordinator or from a local run's
//! `metrics.tsv` (`relnav run --out`), with the predictor's chart types.

use std::collections::BTreeMap;

use crate::predict::plots::{ChartGrid, Corner, LineChart, Series};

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

/// The charts: metric, title, where the legend goes.
const CHARTS: [(&str, &str, Corner); 9] = [
    ("train_return", "mean return, last 100 episodes", Corner::UpperLeft),
    ("train_sr_pct", "success rate %, last 100 episodes", Corner::UpperLeft),
    ("train_cr_pct", "collision rate %, last 100 episodes", Corner::UpperRight),
    ("train_tr_pct", "timeout rate %, last 100 episodes", Corner::UpperRight),
    ("policy_loss", "policy loss", Corner::UpperRight),
    ("value_loss", "value loss", Corner::UpperRight),
    ("approx_kl", "approx KL", Corner::UpperRight),
    ("entropy", "entropy", Corner::UpperRight),
    ("explained_variance", "explained variance", Corner::UpperLeft),
];

/// One chart per metric, one line per run, against env steps.
pub fn learning_curves(runs: &[CurveRecord]) -> ChartGrid {
    let charts = CHARTS
        .iter()
        .map(|&(metric, title, legend)| LineChart {
            title: title.to_owned(),
            x_label: "env steps".into(),
            y_label: metric.to_owned(),
            series: runs
                .iter()
                .filter_map(|run| {
                    let points = run.metrics.get(metric).filter(|p| !p.is_empty())?.clone();
                    Some(Series { label: run.label.clone(), points, ..Series::default() })
                })
                .collect(),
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
}
