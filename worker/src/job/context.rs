//! The context a running job sees: seeded randomness, a compute pool, and
//! sinks for metrics, artifacts and progress, plus the cancel flag.
//!
//! The worker runtime implements the sinks over gRPC; [`JobContext::local`] keeps
//! everything in memory for tests, benchmarks and command-line tools.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::JobError;
use super::progress::{Phase, Progress, Tally};

/// Receives metric points as a job produces them. Implementations buffer and must
/// not block for long: the job calls this from its compute loop.
pub trait MetricSink: Send + Sync {
    /// Records `value` of metric `name` at `step` (an epoch, an update, an episode).
    fn record(&self, step: u64, name: &str, value: f64);
}

/// Keeps named artifacts of a run (checkpoints, trajectories, plots).
pub trait ArtifactStore: Send + Sync {
    /// Stores `bytes` under `name`, replacing an earlier artifact of that name.
    fn put(&self, name: &str, bytes: &[u8]) -> Result<(), JobError>;
    /// The bytes of an artifact stored earlier by this run (also in an earlier
    /// attempt, so a resumed run finds its checkpoint), if any.
    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, JobError>;
    /// The bytes and hex sha256 of artifact `name` of another run `run` that this run
    /// depends on ([`super::inputs`]), if stored. Only a coordinator's store has them.
    fn get_from(&self, run: i64, name: &str) -> Result<Option<(Vec<u8>, String)>, JobError> {
        let _ = name;
        Err(JobError::Input(format!("run {run}'s artifacts come from a coordinator; this run has none")))
    }
    /// The hex sha256 of artifact `name` of run `run` (as [`get_from`](Self::get_from)
    /// would return it) without its bytes, so a cache by content can skip the transfer.
    fn sha256_from(&self, run: i64, name: &str) -> Result<Option<String>, JobError> {
        Ok(self.get_from(run, name)?.map(|(_, sha256)| sha256))
    }
}

/// Why a job was asked to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The run ends here: a user cancelled it, or its lease was lost.
    Cancelled,
    /// The worker is stopping (SIGTERM, a batch scheduler's limit) and gives the run
    /// back: another attempt resumes it from what the job stored.
    WorkerStopping,
}

/// A shared flag that asks a running job to stop, and says why.
#[derive(Debug, Clone, Default)]
pub struct CancelFlag(Arc<AtomicU8>);

const RUNNING: u8 = 0;
const CANCELLED: u8 = 1;
const WORKER_STOPPING: u8 = 2;

impl CancelFlag {
    /// Asks the job to stop for good (this wins over a worker's stop).
    pub fn cancel(&self) {
        self.0.store(CANCELLED, Ordering::Release);
    }

    /// Asks the job to stop because the worker is stopping, unless it was cancelled.
    pub fn stop_worker(&self) {
        let _ = self.0.compare_exchange(RUNNING, WORKER_STOPPING, Ordering::AcqRel, Ordering::Acquire);
    }

    /// Whether stopping was asked for, for either reason.
    pub fn is_cancelled(&self) -> bool {
        self.reason().is_some()
    }

    /// Why stopping was asked for, if it was.
    pub fn reason(&self) -> Option<StopReason> {
        match self.0.load(Ordering::Acquire) {
            RUNNING => None,
            WORKER_STOPPING => Some(StopReason::WorkerStopping),
            _ => Some(StopReason::Cancelled),
        }
    }
}

/// Everything a job may use while it runs.
pub struct JobContext {
    seed: u64,
    attempt: u32,
    pool: Arc<rayon::ThreadPool>,
    metrics: Arc<dyn MetricSink>,
    artifacts: Arc<dyn ArtifactStore>,
    cancel: CancelFlag,
    progress: Progress,
    data_dir: Option<PathBuf>,
    cache_dir: PathBuf,
}

/// The parts of a [`JobContext`] the worker runtime provides.
pub struct ContextParts {
    /// The run's seed.
    pub seed: u64,
    /// The attempt number, starting at 1.
    pub attempt: u32,
    /// The compute pool (the worker's `--threads`).
    pub pool: Arc<rayon::ThreadPool>,
    /// Where metric points go.
    pub metrics: Arc<dyn MetricSink>,
    /// Where artifacts go.
    pub artifacts: Arc<dyn ArtifactStore>,
    /// The cancel flag.
    pub cancel: CancelFlag,
    /// The progress cell.
    pub progress: Progress,
    /// The root of the real benchmark datasets, when the worker has one.
    pub data_dir: Option<PathBuf>,
    /// A directory for regenerable files (synthetic datasets), keyed by config hash.
    pub cache_dir: PathBuf,
}

impl JobContext {
    /// Builds a context from the runtime's parts.
    pub fn new(parts: ContextParts) -> Self {
        let ContextParts { seed, attempt, pool, metrics, artifacts, cancel, progress, data_dir, cache_dir } = parts;
        Self { seed, attempt, pool, metrics, artifacts, cancel, progress, data_dir, cache_dir }
    }

    /// A context that keeps metrics and artifacts in memory, with a one-thread pool
    /// and a cache directory under the system's temporary directory.
    pub fn local(seed: u64) -> Self {
        Self::local_with_threads(seed, 1)
    }

    /// [`JobContext::local`] with a pool of `threads` threads.
    ///
    /// # Panics
    /// If the thread pool cannot be built (the OS refuses threads).
    pub fn local_with_threads(seed: u64, threads: usize) -> Self {
        let data_dir = std::env::var_os("RELNAV_DATA").map(PathBuf::from);
        Self::local_in(seed, threads, data_dir, std::env::temp_dir().join("relnav-cache"))
    }

    /// [`JobContext::local_with_threads`] keeping metrics and artifacts in the given stores.
    pub fn local_with_stores(
        seed: u64,
        threads: usize,
        metrics: Arc<dyn MetricSink>,
        artifacts: Arc<dyn ArtifactStore>,
    ) -> Self {
        Self { metrics, artifacts, ..Self::local_with_threads(seed, threads) }
    }

    /// The same context reporting to `progress` (a watched one, say).
    #[must_use]
    #[cfg(test)]
    pub fn with_progress(self, progress: Progress) -> Self {
        Self { progress, ..self }
    }

    /// The same context reading the real datasets under `data_dir`.
    #[must_use]
    pub fn with_data_dir(self, data_dir: PathBuf) -> Self {
        Self { data_dir: Some(data_dir), ..self }
    }

    /// [`JobContext::local_with_threads`] reading data under `data_dir` and caching
    /// under `cache_dir`.
    ///
    /// # Panics
    /// If the thread pool cannot be built (the OS refuses threads).
    pub fn local_in(seed: u64, threads: usize, data_dir: Option<PathBuf>, cache_dir: PathBuf) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()
            .expect("the OS provides threads for a local pool");
        Self::new(ContextParts {
            seed,
            attempt: 1,
            pool: Arc::new(pool),
            metrics: Arc::new(MemoryMetrics::default()),
            artifacts: Arc::new(MemoryArtifacts::default()),
            cancel: CancelFlag::default(),
            progress: Progress::default(),
            data_dir,
            cache_dir,
        })
    }

    /// The same context with another seed, for randomness that must not follow the
    /// run's seed (a dataset shared by every seed of a sweep, say).
    pub fn reseeded(&self, seed: u64) -> Self {
        Self {
            seed,
            attempt: self.attempt,
            pool: self.pool.clone(),
            metrics: self.metrics.clone(),
            artifacts: self.artifacts.clone(),
            cancel: self.cancel.clone(),
            progress: self.progress.clone(),
            data_dir: self.data_dir.clone(),
            cache_dir: self.cache_dir.clone(),
        }
    }

    /// The run's seed, as recorded with the run.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The attempt number of this execution, starting at 1.
    pub fn attempt(&self) -> u32 {
        self.attempt
    }

    /// A generator for one independent stream of the run's randomness. The same
    /// seed and `stream` always give the same sequence.
    pub fn rng(&self, stream: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(stream);
        rng
    }

    /// The compute pool. A kind's run already executes on it (the registry installs it);
    /// code called from elsewhere runs its parallel work with `ctx.pool().install(..)`.
    pub fn pool(&self) -> &rayon::ThreadPool {
        &self.pool
    }

    /// Records one metric point.
    pub fn metric(&self, step: u64, name: &str, value: f64) {
        self.metrics.record(step, name, value);
    }

    /// Stores an artifact.
    pub fn put_artifact(&self, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        self.artifacts.put(name, bytes)
    }

    /// The artifact store (for [`super::inputs`]).
    pub(super) fn artifacts(&self) -> &dyn ArtifactStore {
        self.artifacts.as_ref()
    }

    /// Reads an artifact this run stored before, if any.
    pub fn get_artifact(&self, name: &str) -> Result<Option<Vec<u8>>, JobError> {
        self.artifacts.get(name)
    }

    /// Sets the fraction done of the current phase (of the whole run, when the kind
    /// names no phases) to `done / total`.
    pub fn set_progress(&self, done: u64, total: u64) {
        self.progress.set(done, total);
    }

    /// Enters `phase`, with nothing of it done yet. A kind enters its phases in
    /// [`Phase`]'s order, so what the coordinator shows only moves forward.
    pub fn begin_phase(&self, phase: Phase) {
        self.progress.begin(phase);
    }

    /// The run's progress cell, for showing it while the job runs.
    pub fn progress(&self) -> &Progress {
        &self.progress
    }

    /// Enters `phase`, which will take `total` units of work, each counted on the tally.
    pub fn tally(&self, phase: Phase, total: u64) -> Tally<'_> {
        Tally::begin(&self.progress, phase, total)
    }

    /// The cancel flag's state.
    pub fn is_cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }

    /// `Err(JobError::Cancelled)` once cancelling was asked for.
    pub fn check_cancelled(&self) -> Result<(), JobError> {
        match self.cancel.is_cancelled() {
            true => Err(JobError::Cancelled),
            false => Ok(()),
        }
    }

    /// Why stopping was asked for, if it was.
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.cancel.reason()
    }

    /// The cancel flag itself, for handing to helper threads.
    #[cfg(test)]
    pub fn cancel_flag(&self) -> &CancelFlag {
        &self.cancel
    }

    /// The root of the real datasets, or an input error saying how to give one.
    pub fn data_dir(&self) -> Result<&Path, JobError> {
        self.data_dir.as_deref().ok_or_else(|| {
            JobError::Input(
                "no data directory: give the worker (or `relnav run`) --data DIR, or set RELNAV_DATA".into(),
            )
        })
    }

    /// The cache directory for regenerable files.
    pub fn cache_dir(&self) -> &Path {
        &self.cache_dir
    }
}

/// Metric points kept in memory, in arrival order.
#[derive(Debug, Default)]
pub struct MemoryMetrics(Mutex<Vec<(u64, String, f64)>>);

impl MemoryMetrics {
    /// A copy of every point recorded so far.
    pub fn points(&self) -> Vec<(u64, String, f64)> {
        self.0.lock().expect("metric lock is never poisoned").clone()
    }
}

impl MetricSink for MemoryMetrics {
    fn record(&self, step: u64, name: &str, value: f64) {
        self.0.lock().expect("metric lock is never poisoned").push((step, name.to_owned(), value));
    }
}

/// Artifacts kept as files in a directory (`relnav run --out`): a run pointed at the same
/// directory again sees what the last one stored, so a checkpointing kind resumes.
#[derive(Debug)]
pub struct DirArtifacts(PathBuf);

impl DirArtifacts {
    /// A store in `dir`, created if missing.
    pub fn new(dir: PathBuf) -> Result<Self, JobError> {
        std::fs::create_dir_all(&dir)?;
        Ok(Self(dir))
    }

    fn path(&self, name: &str) -> Result<PathBuf, JobError> {
        let plain = !name.is_empty() && !name.starts_with('.') && !name.contains(['/', '\\', '\0']);
        match plain {
            true => Ok(self.0.join(name)),
            false => Err(JobError::Input(format!("artifact name {name:?} is not a plain file name"))),
        }
    }
}

impl ArtifactStore for DirArtifacts {
    fn put(&self, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        let path = self.path(name)?;
        // Written aside and renamed, so a reader never sees half a checkpoint.
        let partial = self.0.join(format!(".{name}.partial"));
        std::fs::write(&partial, bytes)?;
        std::fs::rename(&partial, &path)?;
        Ok(())
    }

    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, JobError> {
        match std::fs::read(self.path(name)?) {
            Ok(bytes) => Ok(Some(bytes)),
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(err) => Err(err.into()),
        }
    }
}

/// Metric points appended to a tab-separated file (`step`, `name`, `value`) as they come.
#[derive(Debug)]
pub struct TsvMetrics(Mutex<std::fs::File>);

impl TsvMetrics {
    /// Appends to `path`, creating it with a header line if missing.
    pub fn append(path: &Path) -> Result<Self, JobError> {
        use std::io::Write;
        let fresh = !path.exists();
        let mut file = std::fs::OpenOptions::new().create(true).append(true).open(path)?;
        if fresh {
            writeln!(file, "step\tname\tvalue")?;
        }
        Ok(Self(Mutex::new(file)))
    }
}

impl MetricSink for TsvMetrics {
    fn record(&self, step: u64, name: &str, value: f64) {
        use std::io::Write;
        let mut file = self.0.lock().expect("metrics lock is never poisoned");
        // A full disk loses points, not the run.
        let _ = writeln!(file, "{step}\t{name}\t{value}");
    }
}

/// Artifacts kept in memory.
#[derive(Debug, Default)]
pub struct MemoryArtifacts(Mutex<std::collections::BTreeMap<String, Vec<u8>>>);

impl ArtifactStore for MemoryArtifacts {
    fn put(&self, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        self.0.lock().expect("artifact lock is never poisoned").insert(name.to_owned(), bytes.to_vec());
        Ok(())
    }

    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, JobError> {
        Ok(self.0.lock().expect("artifact lock is never poisoned").get(name).cloned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cancel_wins_over_a_workers_stop_whichever_comes_first() {
        let stopped = CancelFlag::default();
        assert_eq!(stopped.reason(), None);
        stopped.stop_worker();
        assert_eq!(stopped.reason(), Some(StopReason::WorkerStopping));
        stopped.cancel();
        assert_eq!(stopped.reason(), Some(StopReason::Cancelled));
        let cancelled = CancelFlag::default();
        cancelled.cancel();
        cancelled.stop_worker();
        assert_eq!(cancelled.reason(), Some(StopReason::Cancelled));
        assert!(cancelled.is_cancelled() && stopped.is_cancelled());
    }
}
