//! Runs that read another run's output: a config field naming a file, a run's artifact
//! or an alias's, checked at submission and fetched (checksummed, cached by hash) at run time.
//!
//! The pipeline of Section V needs it: a `nav.train` run reads a trained predictor, a
//! `nav.eval` of a learned policy reads a `nav.train` checkpoint. A kind lists its inputs
//! ([`super::JobKind::inputs`]); the coordinator resolves aliases to run ids before
//! storing the config (so a moved alias never changes a stored run), checks the named
//! run's kind and state, and makes the reading run depend on it. A worker may fetch
//! only the artifacts of runs its run depends on.

use std::io::Read as _;
use std::path::{Component, Path, PathBuf};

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

/// A directory on the worker's host that a config names (not an artifact: read in place),
/// for the coordinator to confine as it confines file inputs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NamedPath {
    /// The dotted config path of the field.
    pub field: String,
    /// The path as written.
    pub path: std::path::PathBuf,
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
            ArtifactRef::File(path) if path.components().any(|part| part == Component::ParentDir) => {
                Err(JobError::Input(format!("{}: a file reference may not contain `..`", path.display())))
            }
            ArtifactRef::File(path) if path.is_absolute() => Ok(path.clone()),
            ArtifactRef::File(path) => Ok(self.data_dir()?.join(path)),
            ArtifactRef::Run { run, artifact } => self.fetch_cached(*run, artifact),
            ArtifactRef::Alias { alias, .. } => Err(JobError::Input(format!(
                "alias {alias:?} was not resolved to a run at submission (run it through a coordinator)"
            ))),
        }
    }

    /// The bytes of `reference`: a regular file of at most [`MAX_INPUT_FILE_BYTES`].
    pub fn read_input(&self, reference: &ArtifactRef) -> Result<Vec<u8>, JobError> {
        read_regular(&self.input_path(reference)?, MAX_INPUT_FILE_BYTES)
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

/// The largest file a config may name (a checkpoint of the largest network is far smaller).
pub const MAX_INPUT_FILE_BYTES: u64 = 1 << 30;

/// The bytes of the regular file `path`, at most `max`. Anything else (a device, a FIFO, a
/// folder) is refused before it is opened: /dev/zero never ends and a FIFO blocks forever.
fn read_regular(path: &Path, max: u64) -> Result<Vec<u8>, JobError> {
    let refuse = |what: String| JobError::Input(format!("{}: {what}", path.display()));
    let meta = std::fs::metadata(path).map_err(|err| refuse(err.to_string()))?;
    if !meta.is_file() {
        return Err(refuse("not a regular file".into()));
    }
    if max < meta.len() {
        return Err(refuse(format!("{} bytes; a config may name files of at most {max}", meta.len())));
    }
    let file = std::fs::File::open(path).map_err(|err| refuse(err.to_string()))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1).read_to_end(&mut bytes).map_err(|err| refuse(err.to_string()))?;
    match bytes.len() as u64 <= max {
        true => Ok(bytes),
        false => Err(refuse(format!("grew past {max} bytes while read"))),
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

    #[test]
    fn a_file_reference_reads_only_a_bounded_regular_file_and_never_leaves_by_dotdot() {
        let data = tempfile::tempdir().expect("tempdir");
        let mut ctx = context(Arc::new(Remote::serving(b"")), data.path());
        ctx = ctx.with_data_dir(data.path().to_path_buf());
        std::fs::write(data.path().join("w.bpk"), b"weights").expect("written");
        let file = |path: &str| ArtifactRef::File(path.into());
        assert_eq!(ctx.read_input(&file("w.bpk")).expect("a regular file"), b"weights");
        let refused = |path: &str| ctx.read_input(&file(path)).expect_err(path).to_string();
        assert!(refused("../w.bpk").contains("may not contain `..`"));
        assert!(refused("sub/../../etc/passwd").contains("may not contain `..`"));
        assert!(refused("/dev/zero").contains("not a regular file"), "a device would read until memory ran out");
        std::fs::create_dir(data.path().join("folder")).expect("a folder");
        assert!(refused("folder").contains("not a regular file"));
        let fifo = data.path().join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status().expect("mkfifo runs");
        assert!(made.success());
        assert!(refused("fifo").contains("not a regular file"), "a FIFO would block the worker");
        let huge = std::fs::File::create(data.path().join("huge.bpk")).expect("created");
        huge.set_len(MAX_INPUT_FILE_BYTES + 1).expect("a sparse file");
        assert!(refused("huge.bpk").contains("at most"));
    }
}
