//! `relnav bench NAME`: benchmarks that print readable lines and, last, one JSON
//! object of figures. Run them on a release build: `cargo run --release -- bench queue`.
//!
//! `queue`: claim + heartbeat + complete cycles per second with 8 (`--workers`) concurrent
//! gRPC workers on loopback, claiming any run or (`--drain`) only the sweep's. `table`: `GET table` latency on a database of 10,000 runs
//! and 1,000,000 metric points. Both use a fresh SQLite file in a temporary folder.
//! `sim`: environment steps per second of the crowd simulator.
//! `ppo`: env steps per second of whole PPO iterations of the navigator.
//! `predict`: training samples per second of the full predictor on ETH-UCY eth;
//! `--dump-batches PATH` also writes the batches it trained as JSON, for the PyTorch anchor
//! (`experiments/anchors/`).
//! `serve`: Predict latency for N = 20, K = 20 through the serving model.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use relnav_proto::v1::{ClaimRequest, CompleteRequest, HeartbeatRequest, RegisterRequest, RunToken};
use relnav_server::auth::Auth;
use relnav_server::coordinator::{self, CoordinatorConfig, RunningCoordinator};
use relnav_server::predictor::{DEFAULT_INFERENCE_THREADS, DEFAULT_MAX_MESSAGE_BYTES};
use relnav_server::queue::QueueSettings;
use relnav_server::sweep::{Format, SweepSpec};
use relnav_worker::job::Registry;
use relnav_worker::predict::config::Preset;
use relnav_worker::runtime::{ClientAuth, connect};
use relnav_worker::sim::bench::{SimBenchOptions, bench_env};
use serde_json::json;

/// Which benchmark.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// queue, table, sim, ppo, predict or serve.
    name: String,
    /// Concurrent workers (queue).
    #[arg(long, default_value_t = 8)]
    workers: usize,
    /// Runs to cycle through (queue).
    #[arg(long, default_value_t = 4000)]
    runs: usize,
    /// Workers claim as `relnav worker --sweep ID` does: the sweep's runs and their dependencies (queue).
    #[arg(long)]
    drain: bool,
    /// Table requests to time (table).
    #[arg(long, default_value_t = 200)]
    requests: usize,
    /// Root of the real datasets (predict: ETH-UCY eth).
    #[arg(long, env = "RELNAV_DATA", default_value = "../shared/data")]
    data: PathBuf,
    /// Compute threads (predict, ppo).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// ppo: only this network preset (compact or crowdnav; default: both). predict: the
    /// variant to time (scg, shg, scg_shg, dcg_dhg, dcg_dhg_sm, dcg_dhg_sm_sh,
    /// equal_attention or full; default full).
    #[arg(long)]
    preset: Option<String>,
    /// predict: train each batch in one pass (`train.split_batches: false`) instead of
    /// splitting crowded batches.
    #[arg(long)]
    one_pass: bool,
    /// predict: also write every batch trained (warm-up ones marked), the model's config
    /// and its parameter shapes to this JSON file, for `experiments/anchors/torch_scg.py`.
    #[arg(long, value_name = "PATH")]
    dump_batches: Option<PathBuf>,
    /// A `checkpoint.best.bpk` to time (serve; default: an untrained full model of ETH-UCY size).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
}

/// Runs the named benchmark.
pub async fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.name.as_str() {
        "queue" => queue(&args).await,
        "table" => table(&args).await,
        "sim" => tokio::task::spawn_blocking(sim).await?,
        "ppo" => {
            let (threads, preset) = (args.threads, args.preset.clone());
            tokio::task::spawn_blocking(move || ppo(threads, preset.as_deref())).await?
        }
        "predict" => {
            let preset = predictor_preset(args.preset.as_deref())?;
            let (data, threads, one_pass) = (args.data.clone(), args.threads, args.one_pass);
            let dump = args.dump_batches.clone();
            tokio::task::spawn_blocking(move || predict(data, threads, preset, one_pass, dump)).await?
        }
        "serve" => {
            let checkpoint = args.checkpoint.clone();
            tokio::task::spawn_blocking(move || serve(checkpoint)).await?
        }
        other => anyhow::bail!("unknown benchmark `{other}`; known: queue, table, sim, ppo, predict, serve"),
    }
}

async fn start(dir: &tempfile::TempDir) -> anyhow::Result<RunningCoordinator> {
    let loopback: SocketAddr = "127.0.0.1:0".parse().expect("a literal address");
    coordinator::start(CoordinatorConfig {
        db_path: dir.path().join("bench.db"),
        rest_addr: loopback,
        grpc_addr: loopback,
        auth: Auth::default(),
        queue: QueueSettings {
            // A benchmark fills its queue before any worker runs, so the one long
            // transaction of a large submission stalls nothing it measures.
            max_runs_per_request: usize::MAX,
            ..QueueSettings::standard(relnav_server::CODE_VERSION)
        },
        registry: Registry::with_test_kinds(),
        max_body_bytes: 4 << 20,
        max_grpc_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
        reap_interval: Duration::from_secs(1),
        inference_threads: DEFAULT_INFERENCE_THREADS,
        connections: Default::default(),
    })
    .await
}

fn grid_spec(name: &str, values: usize, steps: usize, seeds: usize) -> anyhow::Result<SweepSpec> {
    let spec = json!({
        "name": name,
        "kind": "test.sleep",
        "grid": { "value": (0..values).collect::<Vec<_>>(), "steps": (1..=steps).collect::<Vec<_>>() },
        "seeds": (0..seeds).collect::<Vec<_>>(),
    });
    SweepSpec::parse(spec.to_string().as_bytes(), Format::Json).map_err(|err| anyhow::anyhow!("{err}"))
}

async fn queue(args: &BenchArgs) -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let coordinator = start(&dir).await?;
    let submitted = coordinator.queue().submit(&grid_spec("bench-queue", args.runs, 1, 1)?).await?;
    let drained = if args.drain { vec![submitted.sweep_id] } else { Vec::new() };
    let claims = if args.drain { "the sweep's runs (--sweep)" } else { "any run" };
    println!(
        "queue: {} runs queued, {} workers over gRPC on loopback claiming {claims}",
        submitted.run_ids.len(),
        args.workers
    );
    let url = coordinator.grpc_url();
    let begin = Instant::now();
    let mut tasks = Vec::new();
    for index in 0..args.workers {
        let client = connect(&url, &ClientAuth::anonymous(), 16 << 20)?;
        let sweep_ids = drained.clone();
        tasks.push(tokio::spawn(async move {
            let mut client = client;
            let worker_id = client
                .register(RegisterRequest {
                    host: format!("bench-{index}"),
                    cores: 2,
                    code_version: "bench".into(),
                    kinds: vec!["test.sleep".into()],
                    ..RegisterRequest::default()
                })
                .await?
                .into_inner()
                .worker_id;
            let mut cycles_ms = Vec::new();
            loop {
                let start = Instant::now();
                let request =
                    ClaimRequest { worker_id: worker_id.clone(), cpus: 2, wait_ms: 0, sweep_ids: sweep_ids.clone() };
                let Some(lease) = client.claim(request).await?.into_inner().lease else { break };
                let run = RunToken { run_id: lease.run_id, lease_token: lease.lease_token };
                client
                    .heartbeat(HeartbeatRequest { run: Some(run.clone()), progress: 0.5, phase: "train".into() })
                    .await?;
                let result_json = json!({ "metrics": { "value": 1.0 } }).to_string();
                client.complete(CompleteRequest { run: Some(run), result_json }).await?;
                cycles_ms.push(start.elapsed().as_secs_f64() * 1e3);
            }
            anyhow::Ok(cycles_ms)
        }));
    }
    let mut cycles_ms = Vec::new();
    for task in tasks {
        cycles_ms.extend(task.await.context("a bench worker panicked")??);
    }
    let seconds = begin.elapsed().as_secs_f64();
    coordinator.shutdown().await?;
    let cycles = cycles_ms.len();
    let per_s = cycles as f64 / seconds;
    let (p50, p99) = percentiles(&mut cycles_ms);
    println!("queue: {cycles} claim+heartbeat+complete cycles in {seconds:.2} s = {per_s:.0} cycles/s");
    println!("queue: cycle latency p50 {p50:.2} ms, p99 {p99:.2} ms");
    println!(
        "{}",
        json!({ "workers": args.workers, "drain": args.drain, "cycles": cycles, "cycles_per_s": per_s, "cycle_p50_ms": p50, "cycle_p99_ms": p99 })
    );
    Ok(())
}

async fn table(args: &BenchArgs) -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let coordinator = start(&dir).await?;
    // 100 values x 25 step counts x 4 seeds = 10,000 runs.
    let submitted = coordinator.queue().submit(&grid_spec("bench-table", 100, 25, 4)?).await?;
    let pool = coordinator.queue().db().pool();
    let setup = Instant::now();
    super::fixture::succeed_sweep(pool, submitted.sweep_id).await?;
    super::fixture::metric_points(pool, submitted.sweep_id, &["loss"], 100).await?;
    println!(
        "table: {} runs, 1,000,000 metric points stored in {:.1} s",
        submitted.run_ids.len(),
        setup.elapsed().as_secs_f64()
    );
    let http = reqwest::Client::new();
    let mut figures = serde_json::Map::new();
    for (label, rows) in [("rows25", "steps"), ("rows2500", "value,steps")] {
        let url = format!(
            "{}/v1/sweeps/{}/table?rows={rows}&metric=value,steps&format=md",
            coordinator.rest_url(),
            submitted.sweep_id
        );
        let mut latencies = Vec::with_capacity(args.requests);
        for _ in 0..args.requests + 5 {
            let start = Instant::now();
            let response = http.get(&url).send().await?.error_for_status()?;
            let body = response.text().await?;
            latencies.push(start.elapsed().as_secs_f64() * 1e3);
            let expected = match label {
                "rows25" => "(n=400)",
                _ => "(n=4)",
            };
            anyhow::ensure!(body.contains(expected), "the table lacks its cells: {}", &body[..body.len().min(200)]);
        }
        latencies.drain(..5);
        let (p50, p99) = percentiles(&mut latencies);
        // Where the time goes: the database read, then grouping and rendering.
        let spec = relnav_server::table::TableSpec {
            rows: rows.split(',').map(str::to_owned).collect(),
            cols: None,
            metrics: vec!["value".into(), "steps".into()],
        };
        let (mut read_ms, mut render_ms) = (Vec::new(), Vec::new());
        for _ in 0..20 {
            let start = Instant::now();
            let runs = coordinator.queue().table_rows(submitted.sweep_id, &spec).await?;
            read_ms.push(start.elapsed().as_secs_f64() * 1e3);
            let start = Instant::now();
            let table = relnav_server::table::compute(&spec, &runs)?;
            std::hint::black_box(table.render(relnav_server::table::TableFormat::Md, 3));
            render_ms.push(start.elapsed().as_secs_f64() * 1e3);
        }
        let (read_p50, _) = percentiles(&mut read_ms);
        let (render_p50, _) = percentiles(&mut render_ms);
        println!(
            "table: ({label}) of which reading the runs p50 {read_p50:.2} ms, grouping and rendering p50 {render_p50:.2} ms"
        );
        println!(
            "table: GET table with rows={rows} ({label}): p50 {p50:.2} ms, p99 {p99:.2} ms over {} requests",
            args.requests
        );
        figures.insert(format!("{label}_p50_ms"), json!(p50));
        figures.insert(format!("{label}_p99_ms"), json!(p99));
    }
    coordinator.shutdown().await?;
    figures.insert("runs".into(), json!(submitted.run_ids.len()));
    figures.insert("metric_points".into(), json!(1_000_000));
    println!("{}", serde_json::Value::Object(figures));
    Ok(())
}

/// Environment steps per second: one environment with 25 humans and 5 obstacles
/// on one thread, and 16 vectorised environments on 2 threads.
fn sim() -> anyhow::Result<()> {
    let options = SimBenchOptions::default();
    let report = bench_env(&options)?;
    println!(
        "sim: one env ({} humans, {} obstacles), 1 thread: {:.0} steps/s",
        report.n_humans, report.n_obstacles, report.single_env_steps_per_s
    );
    println!(
        "sim: {} vectorised envs, {} threads: {:.0} env steps/s",
        report.n_envs, report.threads, report.vec_env_steps_per_s
    );
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}

/// Env steps per second of whole PPO iterations (rollout with constant-velocity or
/// learned forecasts, update) for the compact and the CrowdNav++-sized network.
fn ppo(threads: usize, only: Option<&str>) -> anyhow::Result<()> {
    use relnav_worker::nav::bench::{PpoBenchOptions, bench_ppo, untrained_learned_forecaster};
    use relnav_worker::nav::network::PolicyConfig;
    use relnav_worker::sim::forecast::ConstantVelocity;
    let options = PpoBenchOptions { threads, ..PpoBenchOptions::default() };
    let mut figures = serde_json::Map::new();
    let learned = untrained_learned_forecaster().context("building the learned forecaster")?;
    let constant_velocity: std::sync::Arc<dyn relnav_worker::sim::forecast::Forecaster> =
        std::sync::Arc::new(ConstantVelocity);
    let lines = [
        ("compact", PolicyConfig::compact(), "constant_velocity", constant_velocity.clone()),
        ("compact", PolicyConfig::compact(), "learned", learned.clone()),
        ("crowdnav", PolicyConfig::crowdnav(), "constant_velocity", constant_velocity),
        ("crowdnav", PolicyConfig::crowdnav(), "learned", learned),
    ];
    if let Some(only) = only {
        anyhow::ensure!(lines.iter().any(|line| line.0 == only), "--preset: `{only}` is not compact or crowdnav");
    }
    for (preset, policy, forecast, forecaster) in
        lines.into_iter().filter(|line| only.is_none_or(|only| line.0 == only))
    {
        let f = bench_ppo(preset, policy, forecast, forecaster, &options)
            .with_context(|| format!("preset {preset}, forecast {forecast}"))?;
        println!(
            "ppo: {preset} network, {} predictor, {} env steps per iteration, {threads} threads: {:.0} env steps/s (rollout {:.2} s, update {:.2} s per iteration)",
            f.predictor,
            f.env_steps_per_iteration,
            f.env_steps_per_s,
            f.rollout_s_per_iteration,
            f.update_s_per_iteration
        );
        figures.insert(format!("{preset}_{forecast}_env_steps_per_s"), json!(f.env_steps_per_s));
        figures.insert(format!("{preset}_{forecast}_rollout_s_per_iteration"), json!(f.rollout_s_per_iteration));
        figures.insert(format!("{preset}_{forecast}_update_s_per_iteration"), json!(f.update_s_per_iteration));
    }
    println!("{}", serde_json::Value::Object(figures));
    Ok(())
}

/// `--preset` of `bench predict`: a predictor variant by its config name (default full).
fn predictor_preset(name: Option<&str>) -> anyhow::Result<Preset> {
    let Some(name) = name else { return Ok(Preset::Full) };
    serde_json::from_value(json!(name)).map_err(|_| {
        anyhow::anyhow!(
            "--preset: `{name}` is not a predictor variant (scg, shg, scg_shg, dcg_dhg, dcg_dhg_sm, dcg_dhg_sm_sh, equal_attention, full)"
        )
    })
}

/// Training samples per second of a predictor variant on ETH-UCY eth (`--preset`),
/// and with `dump` the batches it trained written there as JSON.
fn predict(data: PathBuf, threads: usize, preset: Preset, one_pass: bool, dump: Option<PathBuf>) -> anyhow::Result<()> {
    use relnav_worker::predict::bench::{PredictBenchOptions, bench_train};
    use relnav_worker::predict::train::Passes;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build()?;
    let mut options = PredictBenchOptions { preset, record_batches: dump.is_some(), ..Default::default() };
    if one_pass {
        options.passes = Passes::One;
    }
    let figures = bench_train(&data, &pool, &options).with_context(|| format!("ETH-UCY under {}", data.display()))?;
    if let (Some(path), Some(batches)) = (&dump, &figures.batches) {
        let write = || -> anyhow::Result<()> {
            let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
            serde_json::to_writer(&mut file, batches)?;
            std::io::Write::flush(&mut file)?;
            Ok(())
        };
        write().with_context(|| format!("writing the batches to {}", path.display()))?;
        println!(
            "predict: wrote {} batches ({} warm-up) to {}",
            batches.batches.len(),
            batches.warmup_steps,
            path.display()
        );
    }
    for (index, step) in figures.per_step.iter().enumerate() {
        println!(
            "  step {index:2}: {:3} agent rows, {:6} real / {:6} padded pairs, {:7.0} ms",
            step.rows, step.real_pairs, step.padded_pairs, step.ms
        );
    }
    println!(
        "predict: {preset:?}, ETH-UCY eth train, batch {}, {} threads: {:.1} samples/s overall, {:.0} ms/step median (p10 {:.0}, p90 {:.0})",
        figures.batch_size,
        figures.threads,
        figures.samples_per_second,
        figures.ms_per_step_median,
        figures.ms_per_step_p10,
        figures.ms_per_step_p90
    );
    println!("{}", serde_json::to_string(&figures)?);
    Ok(())
}

/// Predict latency of the serving path for N = 20 agents and K = 20 samples.
fn serve(checkpoint: Option<PathBuf>) -> anyhow::Result<()> {
    use relnav_worker::predict::serving::{BENCH_AGENTS, BENCH_SAMPLES, bench_predict, load_trained, untrained};
    let model = match &checkpoint {
        Some(path) => load_trained(&std::fs::read(path).with_context(|| format!("reading {}", path.display()))?)?,
        None => untrained(relnav_worker::predict::config::Preset::Full, 8, 12)?,
    };
    let what = checkpoint.map_or("untrained full model (ETH-UCY size)".to_owned(), |path| path.display().to_string());
    let figures = bench_predict(&model, BENCH_AGENTS, BENCH_SAMPLES, 50, 0)?;
    println!(
        "serve: {what}, N = {}, K = {}, horizon {}: p50 {:.1} ms, p99 {:.1} ms",
        figures.n_agents, figures.num_samples, figures.horizon, figures.p50_ms, figures.p99_ms
    );
    // The same calls on burn's ops alone, without the host kernels.
    let model = model.with_host_kernels(false);
    let reference = bench_predict(&model, BENCH_AGENTS, BENCH_SAMPLES, 50, 0)?;
    println!("  on burn's ops alone (no host kernels): p50 {:.1} ms, p99 {:.1} ms", reference.p50_ms, reference.p99_ms);
    let mut json = serde_json::to_value(&figures)?;
    json["burn_ops_p50_ms"] = reference.p50_ms.into();
    json["burn_ops_p99_ms"] = reference.p99_ms.into();
    println!("{json}");
    Ok(())
}

fn percentiles(values: &mut [f64]) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values.get(((values.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
    (at(0.5), at(0.99))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_predict_takes_every_variant_by_its_config_name() {
        assert_eq!(predictor_preset(None).unwrap(), Preset::Full);
        assert_eq!(predictor_preset(Some("scg")).unwrap(), Preset::Scg);
        assert_eq!(predictor_preset(Some("equal_attention")).unwrap(), Preset::EqualAttention);
        let err = predictor_preset(Some("fast")).unwrap_err().to_string();
        assert!(err.starts_with("--preset: `fast`"), "{err}");
    }
}
