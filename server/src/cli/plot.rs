//! `relnav plot`: the figures of stored `predict.train` runs (the paper's Fig. 7 (a)-(c),
//! 8 and 9) and the learning curves of `nav.train` runs (Section V), as PNG and SVG.
//!
//! Curves come from the runs' metric points and results over REST (or, for runs
//! trained locally with `relnav run --out DIR`, from its `metrics.tsv`, `output.json` and
//! `checkpoint.best.bpk`); scenes and incidence
//! heat maps from each predictor run's best checkpoint, run here on the busiest windows
//! of its test split (read from `--data`, or regenerated into `--cache` for runs that
//! generate their synthetic crowds).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use relnav_server::auth::Auth;
use relnav_server::bundle::local::LocalBundles;
use relnav_server::client::ApiClient;
use relnav_server::predictor::CHECKPOINT;
use relnav_server::queue::SERVED_KIND;
use relnav_worker::figure::save;
use relnav_worker::job::{JobContext, JobKind as _};
use relnav_worker::nav::figures::{
    CurveGroup, CurveRecord, Curves, curves, learning_curves, learning_curves_over_seeds, read_tsv,
};
use relnav_worker::nav::kinds::NavTrainKind;
use relnav_worker::nav::network::PolicyConfig;
use relnav_worker::predict::data::Part;
use relnav_worker::predict::figures::{
    RunRecord, SeedGroup, ari_curves, busiest_windows, horizon_curves, horizon_curves_over_seeds, loss_curves,
    val_curves, val_curves_over_seeds, window_figures,
};
use relnav_worker::predict::kinds::TrainJobConfig;
use relnav_worker::predict::serving::load_trained;
use serde_json::Value;

/// Options of `relnav plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// The predict.train runs (succeeded) and nav.train runs (any state) to draw; the
    /// curves of runs of one kind share charts.
    runs: Vec<i64>,
    /// A local nav.train run's `metrics.tsv` (`relnav run nav.train --out DIR`), drawn
    /// with the nav.train runs; repeatable.
    #[arg(long)]
    tsv: Vec<PathBuf>,
    /// A finished local predict.train run's folder (`relnav run predict.train --out DIR`):
    /// its config and test result from `output.json`, curves from `metrics.tsv`, scenes
    /// and incidence maps from `checkpoint.best.bpk`; repeatable.
    #[arg(long)]
    dir: Vec<PathBuf>,
    /// A result bundle's folder (`relnav export --out`), read without a coordinator: the
    /// runs named are then the bundle's run ids (none named: every run it holds); repeatable.
    #[arg(long)]
    bundle: Vec<PathBuf>,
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
    /// Draw the validation and horizon curves (Fig. 7 a, b) and nav.train's learning
    /// curves as one line per config: the mean over the runs that differ only in their
    /// seed, shaded one sample standard deviation either side.
    #[arg(long)]
    over_seeds: bool,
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

/// One predict.train run, stored by the coordinator or in a local folder.
struct StoredRun {
    record: RunRecord,
    config: TrainJobConfig,
    seed: u64,
    eval_samples: usize,
    /// The start of its figures' file names (`run7`, or the local folder's name).
    stem: String,
    /// Its best checkpoint.
    checkpoint: Vec<u8>,
}

/// Draws every figure and prints the files written.
pub async fn run(args: PlotArgs) -> anyhow::Result<()> {
    anyhow::ensure!(0 < args.samples && args.samples <= 100, "--samples: must be 1 to 100, not {}", args.samples);
    anyhow::ensure!(
        !args.runs.is_empty() || !args.tsv.is_empty() || !args.dir.is_empty() || !args.bundle.is_empty(),
        "name runs to draw, or --tsv files, --dir folders or --bundle folders"
    );
    if args.bundle.is_empty() {
        let client = ApiClient::new(&args.server, Auth::new(args.token.clone()).context("--token")?);
        let runs = args.runs.clone();
        return draw(&args, &client, &runs).await;
    }
    let local = LocalBundles::open(&args.bundle, relnav_worker::job::Registry::standard()).await?;
    let runs = match args.runs.is_empty() {
        true => local.runs(),
        false => args
            .runs
            .iter()
            .map(|&id| local.run_id(id).with_context(|| format!("run {id} is in none of the bundles")))
            .collect::<anyhow::Result<_>>()?,
    };
    let drawn = draw(&args, &local.client, &runs).await;
    local.close().await?;
    drawn
}

/// Draws the figures of `runs` (stored by the coordinator `client` reaches) and of the
/// local folders and files `args` names.
async fn draw(args: &PlotArgs, client: &ApiClient, runs: &[i64]) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut stored = Vec::with_capacity(runs.len());
    let mut navigators = Vec::new();
    for &id in runs {
        let detail = client.get_json(&format!("/v1/runs/{id}")).await.with_context(|| format!("run {id}"))?;
        match detail["kind"].as_str() {
            Some(NavTrainKind::NAME) => {
                navigators.push(nav_run(client, id, &detail).await.with_context(|| format!("run {id}"))?)
            }
            _ => stored.push(fetch(client, id, &detail).await.with_context(|| format!("run {id}"))?),
        }
    }
    for dir in &args.dir {
        stored.push(local_run(dir).with_context(|| format!("--dir {}", dir.display()))?);
    }
    for path in &args.tsv {
        let text = std::fs::read_to_string(path).with_context(|| format!("--tsv {}", path.display()))?;
        let metrics =
            read_tsv(&text).map_err(anyhow::Error::msg).with_context(|| format!("--tsv {}", path.display()))?;
        let label = path
            .parent()
            .and_then(|dir| dir.file_name())
            .map_or_else(|| path.display().to_string(), |name| name.to_string_lossy().into_owned());
        navigators.push(NavRun { record: CurveRecord { label, metrics }, config: None });
    }
    let mut written = Vec::new();
    if !navigators.is_empty() {
        let grid = match args.over_seeds {
            true => learning_curves_over_seeds(&nav_seed_groups(&navigators)),
            false => learning_curves(&navigators.iter().map(|run| run.record.clone()).collect::<Vec<_>>()),
        };
        written.extend(save(&grid, &args.out.join("nav-learning-curves"))?);
    }
    let records: Vec<RunRecord> = stored.iter().map(|run| run.record.clone()).collect();
    let k = stored.first().map_or(20, |run| run.eval_samples);
    let (val, horizon) = if args.over_seeds {
        let groups = seed_groups(&stored)?;
        (val_curves_over_seeds(&groups, k), horizon_curves_over_seeds(&groups, k))
    } else {
        (val_curves(&records, k), horizon_curves(&records, k))
    };
    if !val.series.is_empty() && !stored.is_empty() {
        written.extend(save(&val, &args.out.join("val-min-ade"))?);
    }
    let ari = ari_curves(&records);
    if !ari.series.is_empty() {
        written.extend(save(&ari, &args.out.join("val-ari"))?);
    }
    if !horizon.series.is_empty() && !stored.is_empty() {
        written.extend(save(&horizon, &args.out.join("min-ade-by-horizon"))?);
    }
    for run in stored {
        let losses = loss_curves(&run.record);
        if !losses.charts.is_empty() {
            written.extend(save(&losses, &args.out.join(format!("{}-losses", run.stem)))?);
        }
        let (config, seed, label, stem, bytes) = (run.config, run.seed, run.record.label, run.stem, run.checkpoint);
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
                let scene = out.join(format!("{stem}-window{}", figure.index));
                files.extend(save(&figure.scene, &scene)?);
                if let Some(heatmap) = &figure.incidence {
                    files.extend(save(heatmap, &out.join(format!("{stem}-window{}-incidence", figure.index)))?);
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

/// The runs grouped by their config (so by everything but the seed), each group in the
/// order of its first run and labelled with its preset and dataset.
fn seed_groups(stored: &[StoredRun]) -> anyhow::Result<Vec<SeedGroup>> {
    let mut keyed = Vec::with_capacity(stored.len());
    for run in stored {
        let config = serde_json::to_value(&run.config).context("a stored config")?;
        keyed.push((config.to_string(), (config, &run.record)));
    }
    Ok(in_order_groups(keyed)
        .into_iter()
        .map(|(_, runs)| SeedGroup {
            label: config_label(&runs[0].0),
            runs: runs.into_iter().map(|(_, record)| record.clone()).collect(),
        })
        .collect())
}

/// `items` grouped by their keys, the groups in the order of their first item and each
/// group's items in their order (the seed groups of both run kinds).
fn in_order_groups<T>(items: impl IntoIterator<Item = (String, T)>) -> Vec<(String, Vec<T>)> {
    let mut groups: Vec<(String, Vec<T>)> = Vec::new();
    for (key, item) in items {
        match groups.iter_mut().find(|(seen, _)| *seen == key) {
            Some((_, members)) => members.push(item),
            None => groups.push((key, vec![item])),
        }
    }
    groups
}

/// `preset dataset split` of a predict.train config (a generated dataset's cache path is
/// left out of the legend).
fn config_label(config: &Value) -> String {
    let preset = config["model"]["preset"].as_str().unwrap_or("?");
    let dataset = &config["dataset"];
    let split = dataset["split"].as_str().filter(|split| !split.contains('/')).map(|split| format!(" {split}"));
    format!("{preset} {}{}", dataset["name"].as_str().unwrap_or("?"), split.unwrap_or_default())
}

/// A nav.train run's curves and, for a run the coordinator stores, its config (what
/// `--over-seeds` groups by; a local `--tsv` run is a group of its own).
struct NavRun {
    record: CurveRecord,
    config: Option<Value>,
}

/// A `nav.train` run's metric points, labelled with its id, forecast and seed.
async fn nav_run(client: &ApiClient, id: i64, detail: &Value) -> anyhow::Result<NavRun> {
    let metrics = metric_points(client, id).await?;
    let forecast = detail["config"]["forecast"]["kind"].as_str().unwrap_or("?");
    let label = format!("run {id} {forecast} seed {}", detail["seed"]);
    Ok(NavRun { record: CurveRecord { label, metrics }, config: Some(detail["config"].clone()) })
}

/// The runs grouped by their config (everything but the seed), in the order of each
/// group's first run, labelled with what their configs differ in.
fn nav_seed_groups(runs: &[NavRun]) -> Vec<CurveGroup> {
    let keyed = runs.iter().map(|run| {
        let key = run.config.as_ref().map_or_else(|| format!("tsv {}", run.record.label), Value::to_string);
        (key, run)
    });
    let groups = in_order_groups(keyed);
    let configs: Vec<&Value> = groups.iter().filter_map(|(_, runs)| runs[0].config.as_ref()).collect();
    let mut labels = nav_config_labels(&configs).into_iter();
    groups
        .into_iter()
        .map(|(_, runs)| CurveGroup {
            label: match runs[0].config {
                Some(_) => labels.next().unwrap_or_default(),
                None => runs[0].record.label.clone(),
            },
            runs: runs.iter().map(|run| run.record.metrics.clone()).collect(),
        })
        .collect()
}

/// Each config's legend: the values in which the configs differ, `path value` joined by
/// commas (a network that is a preset by its name); where nothing differs, the network
/// and the forecast.
fn nav_config_labels(configs: &[&Value]) -> Vec<String> {
    let leaves: Vec<BTreeMap<String, String>> = configs
        .iter()
        .map(|config| {
            // The network is one value: its preset's name, or its sizes as JSON.
            let mut named = (*config).clone();
            let policy = &named["policy"];
            let preset = PolicyConfig::try_from(policy.clone()).ok().and_then(|p| p.preset_name());
            named["policy"] = Value::from(preset.map_or_else(|| policy.to_string(), str::to_owned));
            let mut out = BTreeMap::new();
            flatten("", &named, &mut out);
            out
        })
        .collect();
    let paths: std::collections::BTreeSet<&String> = leaves.iter().flat_map(BTreeMap::keys).collect();
    let differing: Vec<&String> =
        paths.into_iter().filter(|path| leaves.iter().any(|l| l.get(*path) != leaves[0].get(*path))).collect();
    let shown: Vec<String> = match differing.is_empty() {
        true => vec!["policy".into(), "forecast.kind".into()],
        false => differing.into_iter().cloned().collect(),
    };
    leaves
        .iter()
        .map(|leaf| {
            let value = |path: &String| leaf.get(path).map_or("-", String::as_str).to_owned();
            shown.iter().map(|path| format!("{path} {}", value(path))).collect::<Vec<_>>().join(", ")
        })
        .collect()
}

/// Every scalar of `value` by its dotted path.
fn flatten(prefix: &str, value: &Value, out: &mut BTreeMap<String, String>) {
    match value {
        Value::Object(fields) => {
            for (key, field) in fields {
                let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
                flatten(&path, field, out);
            }
        }
        Value::String(text) => {
            out.insert(prefix.to_owned(), text.clone());
        }
        other => {
            out.insert(prefix.to_owned(), other.to_string());
        }
    }
}

/// A run's metric points by name, `(step, value)` in step order; a step reported twice
/// (a resumed run) keeps the latest attempt's value. The points come a page at a time,
/// in report order, following the reply's cursor while it says `more`.
async fn metric_points(client: &ApiClient, id: i64) -> anyhow::Result<Curves> {
    let mut points = Vec::new();
    let mut after = 0;
    loop {
        let page = client.get_json(&format!("/v1/runs/{id}/metrics?after={after}&limit=100000")).await?;
        points.extend(page["points"].as_array().into_iter().flatten().filter_map(|point| {
            Some((point["name"].as_str()?.to_owned(), point["step"].as_u64()?, point["value"].as_f64()?))
        }));
        let next = page["cursor"].as_i64().context("a metrics page without a cursor")?;
        if page["more"] != Value::Bool(true) {
            break;
        }
        anyhow::ensure!(after < next, "the metrics cursor of run {id} did not advance past {after}");
        after = next;
    }
    Ok(curves(points.iter().map(|(name, step, value)| (name.as_str(), *step, *value))))
}

/// A succeeded `predict.train` run's config, curves and result from the coordinator.
async fn fetch(client: &ApiClient, id: i64, detail: &Value) -> anyhow::Result<StoredRun> {
    let status = detail["status"].as_str().unwrap_or_default();
    anyhow::ensure!(status == "succeeded", "the run is {status}; plots need a succeeded run");
    let (config, seed, ade_by_horizon) = training_run(detail, &detail["result"])?;
    let metrics = metric_points(client, id).await?;
    let label = format!("run {id} {}", config_label(&detail["config"]));
    let checkpoint = client
        .get_bytes(&format!("/v1/runs/{id}/artifacts/{CHECKPOINT}"))
        .await
        .with_context(|| format!("fetching {CHECKPOINT}"))?;
    Ok(StoredRun {
        record: RunRecord { label, metrics, ade_by_horizon },
        eval_samples: config.eval.samples,
        config,
        seed,
        stem: format!("run{id}"),
        checkpoint,
    })
}

/// What a coordinator's run and a local run's `output.json` both hold: the kind (which
/// must be predict.train), config and seed in `record`, and the test error by horizon
/// in its `result` (`{metrics, details}`).
fn training_run(record: &Value, result: &Value) -> anyhow::Result<(TrainJobConfig, u64, Vec<Option<f64>>)> {
    let kind = record["kind"].as_str().unwrap_or_default();
    anyhow::ensure!(kind == SERVED_KIND, "a {kind} run; plots are drawn for {SERVED_KIND} runs");
    let config: TrainJobConfig =
        serde_json::from_value(record["config"].clone()).context("the config is not a predict.train config")?;
    let seed = record["seed"].as_u64().context("the run has no seed")?;
    let test = &result["details"]["test"];
    let ade_by_horizon = test["min_ade_by_horizon"].as_array().into_iter().flatten().map(Value::as_f64).collect();
    Ok((config, seed, ade_by_horizon))
}

/// A finished `relnav run predict.train --out DIR`: `output.json` (kind, seed, config,
/// output), `metrics.tsv` and the best checkpoint.
fn local_run(dir: &Path) -> anyhow::Result<StoredRun> {
    let read = |name: &str| std::fs::read(dir.join(name)).with_context(|| format!("reading {name}"));
    let record: Value = serde_json::from_slice(&read("output.json")?).context("output.json is not JSON")?;
    let (config, seed, ade_by_horizon) = training_run(&record, &record["output"]).context("output.json")?;
    let text = String::from_utf8(read("metrics.tsv")?).context("metrics.tsv is not UTF-8")?;
    let metrics = read_tsv(&text).map_err(anyhow::Error::msg).context("metrics.tsv")?;
    let stem = dir.file_name().map_or_else(|| "local".to_owned(), |name| name.to_string_lossy().into_owned());
    let preset = record["config"]["model"]["preset"].as_str().unwrap_or("?");
    Ok(StoredRun {
        record: RunRecord { label: format!("{stem} {preset}"), metrics, ade_by_horizon },
        eval_samples: config.eval.samples,
        config,
        seed,
        checkpoint: read(CHECKPOINT)?,
        stem,
    })
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn config(policy: Value, forecast: &str, use_group: bool) -> Value {
        json!({"policy": policy, "forecast": {"kind": forecast}, "env": {"reward": {"use_group": use_group}}})
    }

    #[test]
    fn nav_legends_name_what_the_configs_differ_in() {
        let compact = serde_json::to_value(PolicyConfig::compact()).expect("serialises");
        let crowdnav = serde_json::to_value(PolicyConfig::crowdnav()).expect("serialises");
        let (a, b) = (config(compact.clone(), "constant_velocity", true), config(crowdnav, "constant_velocity", true));
        assert_eq!(nav_config_labels(&[&a, &b]), ["policy compact", "policy crowdnav"]);
        let c = config(compact.clone(), "oracle", false);
        assert_eq!(
            nav_config_labels(&[&a, &c]),
            [
                "env.reward.use_group true, forecast.kind constant_velocity",
                "env.reward.use_group false, forecast.kind oracle"
            ]
        );
        assert_eq!(nav_config_labels(&[&a]), ["policy compact, forecast.kind constant_velocity"]);
        let mut custom = compact;
        custom["gru_hidden"] = json!(64);
        let d = config(custom.clone(), "constant_velocity", true);
        assert_eq!(nav_config_labels(&[&a, &d])[1], format!("policy {custom}"), "other sizes spelled out");
    }

    #[test]
    fn nav_runs_group_by_config_and_keep_local_runs_apart() {
        let run = |label: &str, config: Option<Value>| NavRun {
            record: CurveRecord { label: label.into(), metrics: Curves::new() },
            config,
        };
        let compact = serde_json::to_value(PolicyConfig::compact()).expect("serialises");
        let crowdnav = serde_json::to_value(PolicyConfig::crowdnav()).expect("serialises");
        let runs = [
            run("run 1", Some(config(compact.clone(), "constant_velocity", true))),
            run("run 4", Some(config(crowdnav, "constant_velocity", true))),
            run("run 2", Some(config(compact, "constant_velocity", true))),
            run("cv-local", None),
        ];
        let groups = nav_seed_groups(&runs);
        let summary: Vec<(&str, usize)> = groups.iter().map(|g| (g.label.as_str(), g.runs.len())).collect();
        assert_eq!(summary, [("policy compact", 2), ("policy crowdnav", 1), ("cv-local", 1)]);
    }
}
