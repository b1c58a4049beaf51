//! Times the predictor's training step and optionally runs a short `predict.train`.
//!
//! `RELNAV_DATA=../shared/data cargo run --release -p relnav-worker --example predict_bench -- [threads] [train-config.json]`
//! prints `bench_train`'s figures for the full model on ETH-UCY eth as JSON, then,
//! when a config file is given, runs `predict.train` with it and prints its result.
//! Until `relnav bench predict` is wired, this is how the figures are produced.

use std::path::PathBuf;

use relnav_worker::job::{JobContext, Registry};
use relnav_worker::predict::bench::{BenchOptions, bench_train};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let threads: usize = args.next().map(|t| t.parse()).transpose()?.unwrap_or(2);
    let config = args.next();
    let root = PathBuf::from(std::env::var_os("RELNAV_DATA").ok_or("set RELNAV_DATA to the data root")?);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let figures = bench_train(&root, &pool, &BenchOptions::default())?;
    println!("{}", serde_json::to_string_pretty(&figures)?);
    if let Some(path) = config {
        let value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path)?)?;
        let registry = Registry::standard();
        let kind = registry.get("predict.train").ok_or("predict.train is registered")?;
        let prepared = kind.prepare(&value)?;
        let ctx = JobContext::local_with_threads(0, threads);
        let output = kind.run(&prepared.canonical, &ctx)?;
        println!("{}", serde_json::to_string_pretty(&output)?);
    }
    Ok(())
}
