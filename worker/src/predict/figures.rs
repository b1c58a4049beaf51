//! The figures of trained `predict.train` runs, composed from what the coordinator stores
//! (per-epoch metrics, the result, the best checkpoint): the paper's Fig. 7 (a)-(c), Fig. 8 and Fig. 9.
//!
//! [`RunRecord`] is a run's stored curves; [`val_curves`], [`loss_curves`] and
//! [`horizon_curves`] turn records into [`LineChart`]s; [`window_figures`] runs a
//! loaded checkpoint on test windows and gives a [`SceneFigure`] (samples, ground
//! truth, hyperedges as ellipses) and, with a group branch, the incidence heat map.

use std::collections::BTreeMap;

use super::PredictError;
use super::data::WindowSet;
use super::inference::{PredictionRequest, TrajectoryModel};
use super::serving::TrainedModel;
use crate::figure::{ChartGrid, Corner, Heatmap, LineChart, SceneFigure, Series};

/// Per-epoch metrics drawn as the loss chart.
pub const LOSS_METRICS: [&str; 7] = ["loss", "loss_rec", "loss_kl", "loss_sm", "loss_sh", "loss_sp", "loss_im"];

/// A run's stored curves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunRecord {
    /// The legend's text (run id, preset, split).
    pub label: String,
    /// Per-epoch metric points by name, `(epoch, value)` in epoch order.
    pub metrics: BTreeMap<String, Vec<(f64, f64)>>,
    /// Test minADE_K at each predicted step (1-based in the chart).
    pub ade_by_horizon: Vec<Option<f64>>,
}

impl RunRecord {
    fn series(&self, metric: &str, label: String) -> Option<Series> {
        let points = self.metrics.get(metric)?.clone();
        (!points.is_empty()).then_some(Series { label, points, ..Series::default() })
    }

    /// Test minADE_K by predicted step (1-based), gaps skipped.
    fn horizon_points(&self) -> Vec<(f64, f64)> {
        self.ade_by_horizon.iter().enumerate().filter_map(|(t, v)| Some(((t + 1) as f64, (*v)?))).collect()
    }
}

/// Runs of one configuration under different seeds, drawn as one line (Fig. 7 a, b).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SeedGroup {
    /// The legend's text.
    pub label: String,
    /// The runs, one per seed.
    pub runs: Vec<RunRecord>,
}

/// [`val_curves`] with one line per seed group: the mean over its seeds and their spread.
pub fn val_curves_over_seeds(groups: &[SeedGroup], k: usize) -> LineChart {
    let curve = |run: &RunRecord| run.metrics.get("val_min_ade").cloned();
    let series = groups.iter().filter_map(|group| Series::mean_over(&group.label, &curves(group, curve))).collect();
    LineChart { series, ..val_curves(&[], k) }
}

/// [`horizon_curves`] with one line per seed group: the mean over its seeds and their spread.
pub fn horizon_curves_over_seeds(groups: &[SeedGroup], k: usize) -> LineChart {
    let curve = |run: &RunRecord| Some(run.horizon_points());
    let series = groups.iter().filter_map(|group| Series::mean_over(&group.label, &curves(group, curve))).collect();
    LineChart { series, ..horizon_curves(&[], k) }
}

/// The group's non-empty curves.
fn curves(group: &SeedGroup, curve: impl Fn(&RunRecord) -> Option<Vec<(f64, f64)>>) -> Vec<Vec<(f64, f64)>> {
    group.runs.iter().filter_map(curve).filter(|points| !points.is_empty()).collect()
}

/// Validation minADE_K per epoch, one line per run (Fig. 7 a).
pub fn val_curves(runs: &[RunRecord], k: usize) -> LineChart {
    LineChart {
        title: format!("validation minADE{k} per epoch"),
        x_label: "epoch".into(),
        y_label: format!("minADE{k}"),
        series: runs.iter().filter_map(|run| run.series("val_min_ade", run.label.clone())).collect(),
        legend: Corner::UpperRight,
    }
}

/// Validation ARI of the hyperedges against the true groups per epoch, one line per
/// run that has groups to score.
pub fn ari_curves(runs: &[RunRecord]) -> LineChart {
    LineChart {
        title: "validation ARI, hyperedges vs groups, per epoch".into(),
        x_label: "epoch".into(),
        y_label: "ARI".into(),
        series: runs.iter().filter_map(|run| run.series("val_ari", run.label.clone())).collect(),
        legend: Corner::UpperLeft,
    }
}

/// Every loss term of one run per epoch, one chart each (their scales differ by orders of magnitude).
pub fn loss_curves(run: &RunRecord) -> ChartGrid {
    let charts = LOSS_METRICS
        .iter()
        .filter_map(|&metric| run.series(metric, run.label.clone()).map(|series| (metric, series)))
        .map(|(metric, series)| LineChart {
            title: metric.to_owned(),
            x_label: "epoch".into(),
            y_label: "epoch mean".into(),
            series: vec![series],
            legend: Corner::UpperRight,
        })
        .collect();
    ChartGrid { charts, columns: 3 }
}

/// Test minADE_K against the prediction step, one line per run (Fig. 7 b).
pub fn horizon_curves(runs: &[RunRecord], k: usize) -> LineChart {
    LineChart {
        title: format!("test minADE{k} vs prediction horizon"),
        x_label: "predicted step".into(),
        y_label: format!("minADE{k}"),
        series: runs
            .iter()
            .map(|run| Series { label: run.label.clone(), points: run.horizon_points(), ..Series::default() })
            .filter(|series| !series.points.is_empty())
            .collect(),
        legend: Corner::UpperLeft,
    }
}

/// The `count` windows of `set` with the most agents (ties: the earlier window).
pub fn busiest_windows(set: &WindowSet, count: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..set.len()).collect();
    order.sort_by_key(|&index| (std::cmp::Reverse(set.window(index).n_agents()), index));
    order.truncate(count);
    order
}

/// One window's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowFigures {
    /// The window's index in the set.
    pub index: usize,
    /// Samples, ground truth and hyperedges (Fig. 8 / 9).
    pub scene: SceneFigure,
    /// I_PIM as rows hyperedges, columns agents (Fig. 7 c); `None` without a group branch.
    pub incidence: Option<Heatmap>,
}

/// Runs `model` on the windows `indices` of `set` with `k` samples each (noise
/// seed `seed + index`) and composes their figures. A hyperedge is drawn around
/// the agents of the first relational step's sampled incidence (sample 0) when it
/// has two members or more.
pub fn window_figures(
    model: &TrainedModel,
    set: &WindowSet,
    indices: &[usize],
    k: usize,
    seed: u64,
    title: &str,
) -> Result<Vec<WindowFigures>, PredictError> {
    let protocol = set.protocol();
    let (obs, pred) = (protocol.obs_len, protocol.pred_len);
    let frames = obs + pred;
    let limits = model.limits();
    let mut figures = Vec::with_capacity(indices.len());
    for &index in indices {
        let window = set.window(index);
        let n = window.n_agents();
        let track = |agent: usize, range: std::ops::Range<usize>| -> Vec<[f32; 2]> {
            let at = |t: usize| (agent * frames + t) * 2;
            range.map(|t| [window.positions[at(t)], window.positions[at(t) + 1]]).collect()
        };
        let observed: Vec<Vec<[f32; 2]>> = (0..n).map(|agent| track(agent, 0..obs)).collect();
        let future: Vec<Vec<[f32; 2]>> = (0..n).map(|agent| track(agent, obs..frames)).collect();
        let samples_u32 = u32::try_from(k).unwrap_or(u32::MAX);
        let horizon = u32::try_from(pred.min(limits.max_horizon)).unwrap_or(u32::MAX);
        let request =
            PredictionRequest::new(&observed, None, samples_u32, horizon, seed.wrapping_add(index as u64), &limits)?;
        let prediction = model.predict(&request)?;
        let steps = horizon as usize;
        let point = |s: usize, agent: usize, t: usize| {
            let at = ((s * n + agent) * steps + t) * 2;
            [prediction.samples[at], prediction.samples[at + 1]]
        };
        let samples: Vec<Vec<Vec<[f32; 2]>>> =
            (0..k).map(|s| (0..n).map(|agent| (0..steps).map(|t| point(s, agent, t)).collect()).collect()).collect();
        let (hyperedges, incidence) = match prediction.relations.first() {
            Some(first) if 0 < first.n_hyperedges && first.incidence.len() == n * first.n_hyperedges => {
                let m = first.n_hyperedges;
                let members = (0..m)
                    .map(|e| (0..n).filter(|&agent| 0.5 <= first.incidence[agent * m + e]).collect::<Vec<_>>())
                    .map(|members| if members.len() < 2 { Vec::new() } else { members })
                    .collect();
                let heatmap = (prediction.membership_probs.len() == n * m).then(|| Heatmap {
                    title: format!("{title}: P(agent in hyperedge), window {index}"),
                    values: (0..m)
                        .flat_map(|e| (0..n).map(move |agent| (agent, e)))
                        .map(|(agent, e)| prediction.membership_probs[agent * m + e])
                        .collect(),
                    rows: m,
                    cols: n,
                    row_prefix: "e".into(),
                    col_prefix: "a".into(),
                });
                (members, heatmap)
            }
            _ => (Vec::new(), None),
        };
        let scene = SceneFigure {
            title: format!("{title}: {} frame {} ({n} agents, {k} samples)", window.source, window.start_frame),
            observed,
            future,
            samples,
            hyperedges,
        };
        figures.push(WindowFigures { index, scene, incidence });
    }
    Ok(figures)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::save;
    use crate::predict::config::Preset;
    use crate::predict::data::Part;
    use crate::predict::fixtures;
    use crate::predict::serving::untrained;

    #[test]
    fn a_checkpoint_draws_its_windows_with_samples_hyperedges_and_incidence() {
        let root = fixtures::dataset_root("figures");
        let set = fixtures::load(&root, Part::Test);
        let protocol = *set.protocol();
        let model = untrained(Preset::Full, protocol.obs_len, protocol.pred_len).expect("model");
        let indices = busiest_windows(&set, 2);
        assert_eq!(indices.len(), 2);
        assert!(set.window(indices[0]).n_agents() >= set.window(indices[1]).n_agents());
        let figures = window_figures(&model, &set, &indices, 3, 7, "untrained full").expect("figures");
        let dir = tempfile::tempdir().expect("temp dir");
        for figure in &figures {
            let n = set.window(figure.index).n_agents();
            assert_eq!((figure.scene.observed.len(), figure.scene.future.len()), (n, n));
            assert_eq!(figure.scene.samples.len(), 3);
            assert!(
                figure.scene.samples.iter().all(|s| s.len() == n && s.iter().all(|t| t.len() == protocol.pred_len))
            );
            assert!(figure.scene.hyperedges.iter().all(|m| m.is_empty() || (2 <= m.len() && m.iter().all(|&a| a < n))));
            let heatmap = figure.incidence.as_ref().expect("the full model has a group branch");
            assert_eq!((heatmap.rows, heatmap.cols), (model.config().max_hyperedges, n));
            assert!(heatmap.values.iter().all(|p| (0.0..=1.0).contains(p)));
            save(&figure.scene, &dir.path().join(format!("scene{}", figure.index))).expect("scene drawn");
            save(heatmap, &dir.path().join(format!("incidence{}", figure.index))).expect("heat map drawn");
        }
        let scg = untrained(Preset::Scg, protocol.obs_len, protocol.pred_len).expect("model");
        let figures = window_figures(&scg, &set, &indices[..1], 2, 7, "scg").expect("figures");
        assert!(figures[0].incidence.is_none() && figures[0].scene.hyperedges.is_empty(), "no group branch");
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    #[test]
    fn records_become_charts_without_missing_points() {
        let mut metrics = BTreeMap::new();
        metrics.insert("val_min_ade".to_owned(), vec![(1.0, 0.9), (2.0, 0.6)]);
        metrics.insert("loss".to_owned(), vec![(1.0, 3.0), (2.0, 2.0)]);
        metrics.insert("loss_kl".to_owned(), vec![(1.0, 0.5)]);
        let run = RunRecord { label: "run 4 full".into(), metrics, ade_by_horizon: vec![Some(0.1), None, Some(0.3)] };
        let empty = RunRecord { label: "run 5".into(), ..RunRecord::default() };
        let val = val_curves(&[run.clone(), empty.clone()], 20);
        assert_eq!(val.series.len(), 1, "a run without the metric draws no line");
        assert_eq!(val.series[0].points, vec![(1.0, 0.9), (2.0, 0.6)]);
        assert!(ari_curves(&[run.clone(), empty.clone()]).series.is_empty(), "no groups, no ARI line");
        let mut grouped = run.clone();
        grouped.metrics.insert("val_ari".to_owned(), vec![(1.0, 0.2), (2.0, 0.5)]);
        assert_eq!(ari_curves(&[grouped, empty.clone()]).series[0].points, vec![(1.0, 0.2), (2.0, 0.5)]);
        let losses = loss_curves(&run);
        assert_eq!(losses.charts.iter().map(|c| c.title.as_str()).collect::<Vec<_>>(), ["loss", "loss_kl"]);
        let horizon = horizon_curves(&[run, empty], 20);
        assert_eq!(horizon.series.len(), 1);
        assert_eq!(horizon.series[0].points, vec![(1.0, 0.1), (3.0, 0.3)], "steps are 1-based, gaps skipped");
    }

    #[test]
    fn seeds_become_a_mean_line_with_a_one_std_band_where_every_seed_has_a_point() {
        let run = |val: Vec<(f64, f64)>, horizon: Vec<Option<f64>>| {
            let metrics = BTreeMap::from([("val_min_ade".to_owned(), val)]);
            RunRecord { label: String::new(), metrics, ade_by_horizon: horizon }
        };
        let runs = vec![
            run(vec![(1.0, 1.0), (2.0, 0.5), (3.0, 0.4)], vec![Some(0.1), Some(0.3)]),
            run(vec![(1.0, 3.0), (2.0, 0.5)], vec![Some(0.3), Some(0.5)]),
        ];
        let groups = [
            SeedGroup { label: "scg".into(), runs },
            SeedGroup { label: "none".into(), runs: vec![RunRecord::default()] },
        ];
        let val = val_curves_over_seeds(&groups, 20);
        assert_eq!(val.series.len(), 1, "a group without curves draws no line");
        let line = &val.series[0];
        assert_eq!(line.label, "scg (2 seeds)");
        assert_eq!(line.points, vec![(1.0, 2.0), (2.0, 0.5)], "epoch 3 is missing from one seed");
        let root2 = 2f64.sqrt();
        assert_eq!(line.band, vec![(1.0, 2.0 - root2, 2.0 + root2), (2.0, 0.5, 0.5)], "sample std: sqrt 2 and 0");
        let horizon = horizon_curves_over_seeds(&groups, 20);
        assert_eq!(horizon.title, horizon_curves(&[], 20).title);
        let means: Vec<(f64, f64)> =
            horizon.series[0].points.iter().map(|&(x, y)| (x, (y * 1e9).round() / 1e9)).collect();
        assert_eq!(means, vec![(1.0, 0.2), (2.0, 0.4)]);
    }
}
