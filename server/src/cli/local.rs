//! `relnav run` and `relnav render`: a job kind or one navigation episode run in
//! this process, without a coordinator, for looking at things before sweeping them.
//!
//! `run` goes through the same registry validation as a sweep does.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context as _;
use relnav_worker::job::{DirArtifacts, JobContext, Registry, TsvMetrics};
use relnav_worker::nav::navigator;
use relnav_worker::sim::eval::NavEvalConfig;
use relnav_worker::sim::render::{RenderOptions, episode_title, render_episode, trace_episode};
use serde_json::Value;

use super::progress_bar::PhaseBar;

/// Options of `relnav run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The job kind, e.g. nav.eval.
    kind: String,
    /// The config: a JSON or YAML file, or inline JSON/YAML (default: all defaults).
    #[arg(long)]
    config: Option<String>,
    /// The seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Compute threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Keep the run's artifacts (checkpoints) as files here, append its metric points to
    /// `metrics.tsv` and write `output.json`; run again with the same folder to resume.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Root of the real datasets (ETH-UCY, SDD, NBA), for predict.train and predict.eval.
    #[arg(long, env = "RELNAV_DATA")]
    data: Option<PathBuf>,
}

/// Options of `relnav render`.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// The `nav.eval` config (file or inline JSON/YAML), whose episode is drawn.
    #[arg(long)]
    config: Option<String>,
    /// The robot policy, overriding the config's: orca, dsoa or rl.
    #[arg(long)]
    policy: Option<String>,
    /// A navigator checkpoint of `nav.train` (`policy.final.bpk`): draws its episode (policy rl).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// The run seed, as in the sweep.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The episode (test case) number.
    #[arg(long, default_value_t = 0)]
    episode: u64,
    /// Output folder for the PNG and the GIF.
    #[arg(long, default_value = "render")]
    out: PathBuf,
    /// Picture size in pixels.
    #[arg(long, default_value_t = 720)]
    pixels: u32,
    /// Skip the animated GIF.
    #[arg(long)]
    no_gif: bool,
}

fn read_config(config: Option<&str>) -> anyhow::Result<Value> {
    let Some(config) = config else { return Ok(Value::Object(Default::default())) };
    let text = match std::path::Path::new(config).is_file() {
        true => std::fs::read_to_string(config).with_context(|| format!("reading {config}"))?,
        false => config.to_owned(),
    };
    serde_yaml_ng::from_str(&text).with_context(|| format!("--config: not JSON or YAML: {config}"))
}

/// Runs one job in this process and prints its metrics as JSON.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let registry = Registry::standard();
    let kind = registry
        .get(&args.kind)
        .with_context(|| format!("unknown job kind `{}`; known: {}", args.kind, registry.names().join(", ")))?;
    let prepared = kind.prepare(&read_config(args.config.as_deref())?).context("--config")?;
    let ctx = match &args.out {
        Some(dir) => context_in(dir, args.seed, args.threads)?,
        None => JobContext::local_with_threads(args.seed, args.threads),
    };
    let ctx = match args.data.clone() {
        Some(dir) => ctx.with_data_dir(dir),
        None => ctx,
    };
    let started = Instant::now();
    let bar = PhaseBar::start(&args.kind, ctx.progress().clone());
    let output = kind.run(&prepared.canonical, &ctx);
    drop(bar);
    let output = output?;
    eprintln!("{} finished in {:.2} s", args.kind, started.elapsed().as_secs_f64());
    if let Some(dir) = &args.out {
        let record =
            serde_json::json!({ "kind": args.kind, "seed": args.seed, "config": prepared.canonical, "output": output });
        std::fs::write(dir.join("output.json"), serde_json::to_vec_pretty(&record)?)
            .with_context(|| format!("writing {}", dir.join("output.json").display()))?;
    }
    println!("{}", serde_json::to_string_pretty(&output.metrics)?);
    Ok(())
}

/// A local context whose artifacts and metric points live in `dir`.
fn context_in(dir: &std::path::Path, seed: u64, threads: usize) -> anyhow::Result<JobContext> {
    let artifacts = DirArtifacts::new(dir.to_path_buf()).with_context(|| format!("--out {}", dir.display()))?;
    let metrics = TsvMetrics::append(&dir.join("metrics.tsv")).with_context(|| format!("--out {}", dir.display()))?;
    Ok(JobContext::local_with_stores(seed, threads, Arc::new(metrics), Arc::new(artifacts)))
}

/// Draws one `nav.eval` episode as a PNG of the paths and an animated GIF, and prints
/// the pictures' title (outcome and metrics) and paths.
pub fn render(args: RenderArgs) -> anyhow::Result<()> {
    let mut config = read_config(args.config.as_deref())?;
    if let Some(policy) = &args.policy {
        config["policy"] = Value::String(policy.clone());
    }
    if let Some(path) = &args.checkpoint {
        let path = std::path::absolute(path).with_context(|| format!("--checkpoint {}", path.display()))?;
        config["checkpoint"] = Value::String(path.display().to_string());
        if args.policy.is_none() {
            config["policy"] = Value::String("rl".into());
        }
    }
    // Validate through the registry so errors name fields the way sweeps do.
    let registry = Registry::standard();
    let kind = registry.get("nav.eval").context("nav.eval is registered")?;
    let prepared = kind.prepare(&config).context("--config")?;
    let config: NavEvalConfig = serde_json::from_value(prepared.canonical)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let navigator = navigator::for_eval(&config, &JobContext::local(args.seed))?;
    let trace = trace_episode(&config, &navigator, args.seed, args.episode)?;
    let stem = format!("{}-seed{}-episode{}", prepared_policy(&config), args.seed, args.episode);
    let png = args.out.join(format!("{stem}.png"));
    let gif = (!args.no_gif).then(|| args.out.join(format!("{stem}.gif")));
    let options = RenderOptions { pixels: args.pixels, ..RenderOptions::default() };
    render_episode(&trace, &png, gif.as_deref(), &options)?;
    println!("{}", episode_title(&trace).replace('\n', "; "));
    println!("{}", png.display());
    if let Some(gif) = gif {
        println!("{}", gif.display());
    }
    Ok(())
}

fn prepared_policy(config: &NavEvalConfig) -> String {
    serde_json::to_value(config).ok().and_then(|v| v["policy"].as_str().map(str::to_owned)).unwrap_or_default()
}
