//! Prints the simulator's benchmark figures and baseline metrics, and draws episodes,
//! until the `relnav render` and `relnav bench sim` subcommands exist.
//!
//! ```text
//! cargo run --release -p relnav-worker --example sim -- bench
//! cargo run --release -p relnav-worker --example sim -- eval orca 500 [THREADS [JSON overrides]] ['{"dsoa":{"margin":0.3}}']
//! cargo run --release -p relnav-worker --example sim -- dataset [THREADS]   # paper-size crowd.dataset, seed 0
//! cargo run --release -p relnav-worker --example sim -- render dsoa 0 out/   # episode 0, seed 0
//! ```

use std::path::PathBuf;

use relnav_worker::job::{JobContext, Registry};
use relnav_worker::sim::bench::{BenchOptions, bench_env};
use relnav_worker::sim::eval::NavEvalConfig;
use relnav_worker::sim::render::{RenderOptions, render_episode, trace_episode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("bench") => {
            let report = bench_env(&BenchOptions::default())?;
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        Some("eval") => {
            let policy = args.get(1).map_or("orca", String::as_str);
            let episodes: u64 = args.get(2).map_or(Ok(500), |s| s.parse())?;
            let threads: usize = args.get(3).map_or(Ok(2), |s| s.parse())?;
            let mut config = serde_json::json!({ "policy": policy, "episodes": episodes });
            if let Some(extra) = args.get(4) {
                let extra: serde_json::Value = serde_json::from_str(extra)?;
                for (key, value) in extra.as_object().ok_or("overrides must be a JSON object")? {
                    config[key] = value.clone();
                }
            }
            let registry = Registry::standard();
            let kind = registry.get("nav.eval").ok_or("nav.eval is not registered")?;
            let prepared = kind.prepare(&config)?;
            let started = std::time::Instant::now();
            let output = kind.run(
                &prepared.canonical,
                &JobContext::local_with_threads(0, threads),
            )?;
            println!("{}", serde_json::to_string_pretty(&output.metrics)?);
            eprintln!("{:.1} s", started.elapsed().as_secs_f64());
        }
        Some("dataset") => {
            let threads: usize = args.get(1).map_or(Ok(2), |s| s.parse())?;
            let registry = Registry::standard();
            let kind = registry.get("crowd.dataset").ok_or("crowd.dataset is not registered")?;
            let prepared = kind.prepare(&serde_json::json!({}))?;
            let ctx = JobContext::local_with_threads(0, threads);
            let output = kind.run(&prepared.canonical, &ctx)?;
            println!("{}", serde_json::to_string_pretty(&output.metrics)?);
            println!("{}", output.details);
        }
        Some("render") => {
            let policy = args.get(1).map_or("dsoa", String::as_str);
            let episode: u64 = args.get(2).map_or(Ok(0), |s| s.parse())?;
            let out = PathBuf::from(args.get(3).map_or("render", String::as_str));
            std::fs::create_dir_all(&out)?;
            let config: NavEvalConfig =
                serde_json::from_value(serde_json::json!({ "policy": policy }))?;
            let trace = trace_episode(&config, 0, episode)?;
            let (png, gif) = (
                out.join(format!("{policy}-{episode}.png")),
                out.join(format!("{policy}-{episode}.gif")),
            );
            render_episode(&trace, &png, Some(&gif), &RenderOptions::default())?;
            println!(
                "{:?}: {} and {}",
                trace.outcome,
                png.display(),
                gif.display()
            );
        }
        _ => return Err(
            "usage: sim bench | sim eval POLICY EPISODES [THREADS [JSON]] | sim dataset [THREADS] | sim render POLICY EPISODE DIR"
                .into(),
        ),
    }
    Ok(())
}
