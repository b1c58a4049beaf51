//! `relnav plot`: the figures of stored `predict.train` runs (issue 4, point 8), drawn from
//! what the coordinator keeps: the paper's Fig. 7 (a)-(c), 8 and 9 as PNG and SVG.
//!
//! Curves come from the runs' per-epoch metrics and results over REST; scenes and
//! incidence heat maps from each run's best checkpoint, run here on the busiest
//! windows of its test split (read from `--data`, or regenerated into `--cache`
//! for runs that generate their synthetic crowds).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context as _;
use relnav_server::auth::Auth;
use relnav_server::client::ApiClient;
use relnav_server::predictor::CHECKPOINT;
use relnav_server::queue::SERVED_KIND;
use relnav_worker::job::JobContext;
use relnav_worker::predict::data::Part;
use relnav_worker::predict::figures::{
    RunRecord, busiest_windows, horizon_curves, loss_curves, val_curves, window_figures,
};
use relnav_worker::predict::kinds::TrainJobConfig;
use relnav_worker::predict::plots::save;
use relnav_worker::predict::serving::load_trained;
use serde_json::Value;

/// Options of `relnav plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// The succeeded predict.train runs to draw (curves of all of them share charts).
    #[arg(required = true)]
    runs: Vec<i64>,
    /// The coordinator's REST URL.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    server: String,
    /// Bearer token.
    #[arg(long, env = "RELNAV_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// The folder the figures are written to.
    #[arg(long, default_value = "figures")]
    out: PathBuf,
    /// Root of the real datasets, for the test windows.
    #[arg(long, env = "RELNAV_DATA", default_value = "../shared/data")]
    data: PathBuf,
    /// Where generated synthetic crowds are written (or found).
    #[arg(long, default_value = ".relnav/cache")]
    cache: PathBuf,
    /// Test windows drawn per run (the ones with the most agents).
    #[arg(long, default_value_t = 3)]
    windows: usize,
    /// Samples drawn per window.
    #[arg(long, default_value_t = 20)]
    samples: usize,
    /// Seed of the samples' noise (window i uses seed + i).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// One run as the coordinator stores it.
struct StoredRun {
    record: RunRecord,
    config: TrainJobConfig,
    seed: u64,
    eval_samples: usize,
}

/// Draws every figure and prints the files written.
pub async fn run(args: PlotArgs) -> anyhow::Result<()> {
    anyhow::ensure!(0 < args.samples && args.samples <= 100, "--samples: must be 1 to 100, not {}", args.samples);
    let client = ApiClient::new(&args.server, Auth::new(args.token.clone()).context("--token")?);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut stored = Vec::with_capacity(args.runs.len());
    for &id in &args.runs {
        stored.push(fetch(&client, id).await.with_context(|| format!("run {id}"))?);
    }
    let records: Vec<RunRecord> = stored.iter().map(|run| run.record.clone()).collect();
    let k = stored.first().map_or(20, |run| run.eval_samples);
    let mut written = Vec::new();
    let val = val_curves(&records, k);
    if !val.series.is_empty() {
        written.extend(save(&val, &args.out.join("val-min-ade"))?);
    }
    let horizon = horizon_curves(&records, k);
    if !horizon.series.is_empty() {
        written.extend(save(&horizon, &args.out.join("min-ade-by-horizon"))?);
    }
    for run in &stored {
        let losses = loss_curves(&run.record);
        if !losses.charts.is_empty() {
            written.extend(save(&losses, &args.out.join(format!("run{}-losses", run.record.id)))?);
        }
        let bytes = client
            .get_bytes(&format!("/v1/runs/{}/artifacts/{CHECKPOINT}", run.record.id))
            .await
            .with_context(|| format!("run {}: fetching {CHECKPOINT}", run.record.id))?;
        let (config, seed, label, id) = (run.config.clone(), run.seed, run.record.label.clone(), run.record.id);
        let (data, cache, out) = (args.data.clone(), args.cache.clone(), args.out.clone());
        let (windows, samples, noise_seed) = (args.windows, args.samples, args.seed);
        let files = tokio::task::spawn_blocking(move || -> anyhow::Result<Vec<PathBuf>> {
            let model = load_trained(&bytes).context("decoding the checkpoint")?;
            let ctx = JobContext::local_in(seed, 1, Some(data), cache);
            let test = config.load(Part::Test, &ctx).context("loading the test split")?;
            let indices = busiest_windows(&test, windows);
            let figures = window_figures(&model, &test, &indices, samples, noise_seed, &label)?;
            let mut files = Vec::new();
            for figure in figures {
                let stem = out.join(format!("run{id}-window{}", figure.index));
                files.extend(save(&figure.scene, &stem)?);
                if let Some(heatmap) = &figure.incidence {
                    files.extend(save(
                        heatmap,
                        &stem.with_file_name(format!("run{id}-window{}-incidence", figure.index)),
                    )?);
                }
            }
            Ok(files)
        })
        .await??;
        written.extend(files);
    }
    for path in written {
        println!("{}", path.display());
    }
    Ok(())
}

/// A succeeded `predict.train` run's config, curves and result from the coordinator.
async fn fetch(client: &ApiClient, id: i64) -> anyhow::Result<StoredRun> {
    let detail = client.get_json(&format!("/v1/runs/{id}")).await?;
    let kind = detail["kind"].as_str().unwrap_or_default();
    anyhow::ensure!(kind == SERVED_KIND, "a {kind} run; plots are drawn for {SERVED_KIND} runs");
    let status = detail["status"].as_str().unwrap_or_default();
    anyhow::ensure!(status == "succeeded", "the run is {status}; plots need a succeeded run");
    let config: TrainJobConfig =
        serde_json::from_value(detail["config"].clone()).context("the stored config is not a predict.train config")?;
    let seed = detail["seed"].as_u64().context("the run has no seed")?;
    let test = &detail["result"]["details"]["test"];
    let ade_by_horizon = test["min_ade_by_horizon"].as_array().into_iter().flatten().map(Value::as_f64).collect();
    let points = client.get_json(&format!("/v1/runs/{id}/metrics")).await?;
    // A resumed run reports its epochs again; the latest attempt's point wins.
    let mut metrics: BTreeMap<String, BTreeMap<u64, f64>> = BTreeMap::new();
    for point in points.as_array().into_iter().flatten() {
        if let (Some(name), Some(step), Some(value)) =
            (point["name"].as_str(), point["step"].as_u64(), point["value"].as_f64())
        {
            metrics.entry(name.to_owned()).or_default().insert(step, value);
        }
    }
    let metrics = metrics
        .into_iter()
        .map(|(name, points)| (name, points.into_iter().map(|(step, value)| (step as f64, value)).collect()))
        .collect();
    let preset = detail["config"]["model"]["preset"].as_str().unwrap_or("?");
    let dataset = &detail["config"]["dataset"];
    // A generated dataset's split is a cache path: not worth a legend.
    let split = dataset["split"].as_str().filter(|split| !split.contains('/')).map(|split| format!(" {split}"));
    let label = format!("run {id} {preset} {}{}", dataset["name"].as_str().unwrap_or("?"), split.unwrap_or_default());
    Ok(StoredRun {
        record: RunRecord { id, label, metrics, ade_by_horizon },
        eval_samples: config.eval.samples,
        config,
        seed,
    })
}
