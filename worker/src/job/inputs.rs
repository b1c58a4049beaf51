//! Runs that read another run's output: a config field naming a file, a run's artifact
//! or an alias's, checked at submission and fetched (checksummed, cached by hash) at run time.
//!
//! The pipeline of Section V needs it: a `nav.train` run reads a trained predictor, a
//! `nav.eval` of a learned policy reads a `nav.train` checkpoint. A kind lists its inputs
//! ([`super::JobKind::inputs`]); the coordinator resolves aliases to run ids before
//! storing the config (so a moved alias never changes a stored run), checks the named
//! run's kind and state, and makes the reading run depend on it. A worker may fetch
//! only the artifacts of runs its run depends on.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{JobContext, JobError};

/// Where a config's input file comes from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ArtifactRef {
    /// An artifact of a run: `{ "run": 17, "artifact": "policy.final.bpk" }`.
    Run {
        /// The run's id.
        run: i64,
        /// The artifact's name.
        artifact: String,
    },
    /// An artifact of the run an alias names at submission:
    /// `{ "alias": "eth-full", "artifact": "checkpoint.best.bpk" }`; stored as a [`ArtifactRef::Run`].
    Alias {
        /// The alias.
        alias: String,
        /// The artifact's name.
        artifact: String,
    },
    /// A file on the worker (a relative path is under its data directory).
    File(PathBuf),
}

impl ArtifactRef {
    /// Whether it names nothing (an empty path or artifact name).
    pub fn is_empty(&self) -> bool {
        match self {
            Self::File(path) => path.as_os_str().is_empty(),
            Self::Run { artifact, .. } | Self::Alias { artifact, .. } => artifact.is_empty(),
        }
    }
}

/// An input a config names, as the coordinator checks it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArtifactInput {
    /// The dotted config path of the field (its errors name it).
    pub field: String,
    /// What it names.
    pub reference: ArtifactRef,
    /// The job kinds a named run may be of.
    pub kinds: &'static [&'static str],
}

impl JobContext {
    /// The local path of `reference`'s bytes: a file as it is (relative: under the data
    /// directory), or a run's artifact fetched from the coordinator, its checksum checked,
    /// and cached under `cache_dir/artifacts/` by hash.
    pub fn input_path(&self, reference: &ArtifactRef) -> Result<PathBuf, JobError> {
        match reference {
            ArtifactRef::File(path) if path.is_absolute() => Ok(path.clone()),
            ArtifactRef::File(path) => Ok(self.data_dir()?.join(path)),
            ArtifactRef::Run { run, artifact } => self.fetch_cached(*run, artifact),
            ArtifactRef::Alias { alias, .. } => Err(JobError::Input(format!(
                "alias {alias:?} was not resolved to a run at submission (run it through a coordinator)"
            ))),
        }
    }

    /// The bytes of `reference`.
    pub fn read_input(&self, reference: &ArtifactRef) -> Result<Vec<u8>, JobError> {
        let path = self.input_path(reference)?;
        std::fs::read(&path).map_err(|err| JobError::Input(format!("{}: {err}", path.display())))
    }

    /// The cache is by content alone: the coordinator names the artifact's sha256 first,
    /// and only bytes not cached under that hash are fetched. (An index by run id would
    /// go stale: another coordinator, or a fresh database, numbers its runs from 1 again.)
    fn fetch_cached(&self, run: i64, name: &str) -> Result<PathBuf, JobError> {
        let missing = || JobError::Input(format!("run {run} has no artifact {name:?}"));
        let dir = self.cache_dir().join("artifacts");
        let sha256 = self.artifacts().sha256_from(run, name)?.ok_or_else(missing)?;
        if let Some(path) = cached_blob(&dir, &sha256) {
            return Ok(path);
        }
        let (bytes, served) = self.artifacts().get_from(run, name)?.ok_or_else(missing)?;
        let actual = hex::encode(Sha256::digest(&bytes));
        if actual != served || actual != sha256 {
            return Err(JobError::Failed(format!(
                "artifact {name:?} of run {run}: sha256 {actual}, expected {sha256}"
            )));
        }
        let blob = dir.join(&actual);
        write_atomically(&blob, &bytes)?;
        Ok(blob)
    }
}

/// The cached blob of `sha256`, when it is there and still has that hash.
fn cached_blob(dir: &Path, sha256: &str) -> Option<PathBuf> {
    // A name the coordinator sent: only a hex digest may become a path.
    if sha256.len() != 64 || !sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let blob = dir.join(sha256);
    let bytes = std::fs::read(&blob).ok()?;
    (hex::encode(Sha256::digest(&bytes)) == sha256).then_some(blob)
}

/// Writes `bytes` beside `path` and renames, so readers never see half a file.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), JobError> {
    let parent = path.parent().ok_or_else(|| JobError::Failed(format!("{} has no parent", path.display())))?;
    std::fs::create_dir_all(parent)?;
    let partial = parent.join(format!(".partial-{}", std::process::id()));
    std::fs::write(&partial, bytes)?;
    std::fs::rename(&partial, path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use serde_json::json;

    use super::*;
    use crate::job::{ArtifactStore, MemoryMetrics};

    /// A coordinator's store that serves `weights` as run 7's `policy.final.bpk` (and,
    /// as run 8's, bytes whose hash is wrong), counting fetches of bytes.
    struct Remote {
        fetches: std::sync::Mutex<u32>,
        weights: &'static [u8],
    }

    impl Remote {
        fn serving(weights: &'static [u8]) -> Self {
            Self { fetches: Default::default(), weights }
        }

        fn served(&self, run: i64, name: &str) -> Option<(Vec<u8>, String)> {
            let sha = match run {
                7 => hex::encode(Sha256::digest(self.weights)),
                _ => "0".repeat(64),
            };
            (name == "policy.final.bpk").then(|| (self.weights.to_vec(), sha))
        }
    }

    impl ArtifactStore for Remote {
        fn put(&self, _: &str, _: &[u8]) -> Result<(), JobError> {
            Ok(())
        }
        fn get(&self, _: &str) -> Result<Option<Vec<u8>>, JobError> {
            Ok(None)
        }
        fn get_from(&self, run: i64, name: &str) -> Result<Option<(Vec<u8>, String)>, JobError> {
            *self.fetches.lock().expect("lock") += 1;
            Ok(self.served(run, name))
        }
        fn sha256_from(&self, run: i64, name: &str) -> Result<Option<String>, JobError> {
            Ok(self.served(run, name).map(|(_, sha)| sha))
        }
    }

    fn context(remote: Arc<Remote>, cache: &Path) -> JobContext {
        JobContext::new(crate::job::ContextParts {
            seed: 0,
            attempt: 1,
            pool: Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool")),
            metrics: Arc::new(MemoryMetrics::default()),
            artifacts: remote,
            cancel: Default::default(),
            progress: Default::default(),
            data_dir: None,
            cache_dir: cache.to_path_buf(),
        })
    }

    #[test]
    fn references_parse_from_json_and_runs_are_fetched_once_and_checked() {
        let parse = |v: serde_json::Value| serde_json::from_value::<ArtifactRef>(v).expect("parses");
        assert_eq!(parse(json!("a/b.bpk")), ArtifactRef::File("a/b.bpk".into()));
        assert_eq!(parse(json!({ "run": 7, "artifact": "x" })), ArtifactRef::Run { run: 7, artifact: "x".into() });
        let alias = parse(json!({ "alias": "best", "artifact": "x" }));
        assert_eq!(alias, ArtifactRef::Alias { alias: "best".into(), artifact: "x".into() });
        assert!(serde_json::from_value::<ArtifactRef>(json!({ "run": 7 })).is_err());

        let cache = tempfile::tempdir().expect("tempdir");
        let remote = Arc::new(Remote::serving(b"weights"));
        let ctx = context(remote.clone(), cache.path());
        let reference = ArtifactRef::Run { run: 7, artifact: "policy.final.bpk".into() };
        assert_eq!(ctx.read_input(&reference).expect("fetched"), b"weights");
        assert_eq!(ctx.read_input(&reference).expect("cached"), b"weights");
        assert_eq!(*remote.fetches.lock().expect("lock"), 1, "the second read came from the cache");
        // Another coordinator (or a fresh database) numbers its runs from 1 too: its run 7
        // is other bytes, and the shared cache must serve those, not the first run 7's.
        let other = Arc::new(Remote::serving(b"retrained weights"));
        assert_eq!(context(other, cache.path()).read_input(&reference).expect("fetched"), b"retrained weights");
        let corrupt = ArtifactRef::Run { run: 8, artifact: "policy.final.bpk".into() };
        assert!(ctx.read_input(&corrupt).expect_err("bad checksum").to_string().contains("sha256"));
        let missing = ArtifactRef::Run { run: 7, artifact: "nothing".into() };
        assert!(ctx.read_input(&missing).expect_err("missing").to_string().contains("no artifact"));
        assert!(ctx.read_input(&alias).is_err(), "aliases are resolved at submission");
    }
}
