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
    /// The floor points at nothing above it: no module under `src/job/` names the
    /// simulator, the navigator, the predictor or this module.
    #[test]
    fn the_job_modules_name_no_kind() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/job");
        let mut read = 0;
        for entry in std::fs::read_dir(&dir).expect("src/job is readable") {
            let path = entry.expect("a directory entry").path();
            let text = std::fs::read_to_string(&path).expect("a source file");
            for above in ["crate::sim", "crate::nav", "crate::predict", "crate::kinds", "relnav_worker::"] {
                assert!(!text.contains(above), "{} names {above}", path.display());
            }
            read += 1;
        }
        assert!(5 <= read, "read only {read} files of {}", dir.display());
    }
}
