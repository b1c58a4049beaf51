//! Test fixtures: a tiny synthetic group-crowd dataset in the `relnav-crowd v1` format, and a tiny model config.
//! Lets the Section IV model's tests train on data with ground-truth groups without the simulator.
//!
//! Each case has two or three groups of 1-3 agents; members keep a fixed offset
//! from their group's centre, which moves with its own constant velocity plus
//! small seeded noise, so groups are what the hypergraph should find.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::{ModelConfig, ModelSection, Preset};
use super::data::synthetic::HEADER_PREFIX;
use super::data::{DatasetConfig, DatasetName, Part, WindowSet};

/// Observed and predicted frames of the fixtures.
pub(crate) const OBS: usize = 4;
/// Predicted frames of the fixtures.
pub(crate) const PRED: usize = 4;

/// A fresh directory `<tmp>/relnav-predict-<name>-<pid>` holding the dataset in `tiny/`.
pub(crate) fn dataset_root(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("relnav-predict-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("tiny");
    std::fs::create_dir_all(&dir).expect("temp dir");
    for (part, cases, seed) in [(Part::Train, 10, 1), (Part::Val, 3, 2), (Part::Test, 3, 3)] {
        write_part(&dir, part, cases, seed);
    }
    root
}

/// The dataset section reading the fixtures under a root from [`dataset_root`].
pub(crate) fn dataset() -> DatasetConfig {
    DatasetConfig {
        name: DatasetName::Synthetic,
        split: Some("tiny".into()),
        obs_len: Some(OBS),
        pred_len: Some(PRED),
        ..DatasetConfig::default()
    }
}

/// Loads one part of the fixtures.
pub(crate) fn load(root: &Path, part: Part) -> WindowSet {
    dataset().load(root, part).expect("fixtures load")
}

/// A narrow model (width 16) of `preset` for the fixtures.
pub(crate) fn model_section(preset: Preset) -> ModelSection {
    ModelSection { hidden: Some(16), gru_hidden: Some(16), ..ModelSection::preset(preset) }
}

/// The resolved narrow model of `preset`.
pub(crate) fn model_config(preset: Preset) -> ModelConfig {
    model_section(preset).resolve(DatasetName::Synthetic, OBS, PRED)
}

fn write_part(dir: &Path, part: Part, cases: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut text = format!("{HEADER_PREFIX}0.4\n");
    for case in 0..cases {
        let n_groups = rng.random_range(2..=3);
        let mut agents = Vec::new();
        for group in 0..n_groups {
            let centre = [rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0)];
            let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let speed = rng.random_range(0.2..0.5);
            let velocity = [speed * angle.cos(), speed * angle.sin()];
            for _ in 0..rng.random_range(1..=3) {
                let offset = [rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6)];
                agents.push((group, centre, velocity, offset));
            }
        }
        for frame in 0..(OBS + PRED + 3) {
            for (agent, (group, centre, velocity, offset)) in agents.iter().enumerate() {
                let t = frame as f64;
                let x = centre[0] + velocity[0] * t + offset[0] + rng.random_range(-0.02..0.02);
                let y = centre[1] + velocity[1] * t + offset[1] + rng.random_range(-0.02..0.02);
                writeln!(text, "{case}\t{frame}\t{agent}\t{x:.4}\t{y:.4}\t{group}").expect("string write");
            }
        }
    }
    std::fs::write(dir.join(format!("{}.tsv", part.name())), text).expect("write fixture");
}
