//! The job kinds this build offers: the crowd dataset (Section VI-A), the navigator's
//! training and evaluation (Section V), the predictor's training and evaluation (Section IV).
//!
//! They are named here, above [`job`](crate::job), so that the kind contract everything
//! stands on knows no kind.

use crate::job::{Registry, testing};

impl Registry {
    /// The kinds offered to users.
    pub fn standard() -> Self {
        let mut registry = Self::default();
        registry.register::<crate::sim::dataset::CrowdDatasetKind>();
        registry.register::<crate::nav::kinds::NavEvalKind>();
        registry.register::<crate::nav::kinds::NavTrainKind>();
        registry.register::<crate::predict::kinds::PredictTrainKind>();
        registry.register::<crate::predict::kinds::PredictEvalKind>();
        registry
    }

    /// The standard kinds plus the test-only ones of [`testing`].
    pub fn with_test_kinds() -> Self {
        let mut registry = Self::standard();
        registry.register::<testing::SleepKind>();
        registry
    }
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    /// Every `.rs` file under `dir`, recursively.
    fn sources(dir: &Path) -> Vec<PathBuf> {
        let mut files = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap_or_else(|err| panic!("{}: {err}", dir.display())) {
            let path = entry.expect("a directory entry").path();
            match path.is_dir() {
                true => files.extend(sources(&path)),
                false => files.extend(path.extension().is_some_and(|ext| ext == "rs").then_some(path)),
            }
        }
        files
    }

    /// The floors point at nothing above them: no module under `src/job/` (the kind
    /// contract), `src/tensor/` or `src/figure/` (the shared kits) names the simulator, the
    /// navigator, the predictor or this module.
    #[test]
    fn the_floor_modules_name_no_kind() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        for (floor, at_least) in [("job", 5), ("tensor", 8), ("figure", 5)] {
            let files = sources(&root.join(floor));
            for path in &files {
                let text = std::fs::read_to_string(path).expect("a source file");
                for above in ["crate::sim", "crate::nav", "crate::predict", "crate::kinds", "relnav_worker::"] {
                    assert!(!text.contains(above), "{} names {above}", path.display());
                }
            }
            assert!(at_least <= files.len(), "read only {} files under src/{floor}", files.len());
        }
    }
}
