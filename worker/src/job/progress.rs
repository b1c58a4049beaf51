//! How far a run has come: the phase it is in (generate, warm-start, train, validate,
//! test) and the fraction of that phase done, shared by the job and the worker's heartbeat.
//!
//! Phase and fraction live in one atomic word, so a reader never pairs a new phase
//! with the last phase's fraction: what the heartbeat reports advances in the
//! order the job set it.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A stage of a run, in the order a run passes through them. Every kind uses the
/// stages it has: `predict.train` generates, trains (each epoch's validation scoring
/// included), validates (picks the output noise on validation windows) and tests;
/// `nav.train` warm-starts, trains and then scores its evaluation cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Phase {
    /// Making the run's data (synthetic crowds).
    Generate,
    /// Imitating teachers before reinforcement learning.
    WarmStart,
    /// Fitting the model.
    Train,
    /// Scoring on validation data (cases or windows).
    Validate,
    /// Scoring on the test split.
    Test,
}

impl Phase {
    /// Every phase, in order.
    pub const ALL: [Phase; 5] = [Phase::Generate, Phase::WarmStart, Phase::Train, Phase::Validate, Phase::Test];

    /// The name the heartbeat sends and the coordinator shows.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Generate => "generate",
            Phase::WarmStart => "warm-start",
            Phase::Train => "train",
            Phase::Validate => "validate",
            Phase::Test => "test",
        }
    }

    /// The phase called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Phase> {
        Phase::ALL.into_iter().find(|phase| phase.name() == name)
    }

    fn code(self) -> u64 {
        self as u64 + 1
    }

    fn from_code(code: u64) -> Option<Phase> {
        code.checked_sub(1).and_then(|index| Phase::ALL.get(index as usize).copied())
    }
}

/// A run's phase and the fraction of it done, shared with whoever reports it.
/// A run that never names a phase reports its fraction of the whole run.
#[derive(Clone, Default)]
pub struct Progress(Arc<Cell>);

/// Called with every phase and fraction a job sets, on the job's thread.
pub type Watcher = Box<dyn Fn(Option<Phase>, f64) + Send + Sync>;

#[derive(Default)]
struct Cell {
    word: AtomicU64,
    watcher: Option<Watcher>,
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Progress").field(&self.snapshot()).finish()
    }
}

/// The fraction's resolution: the low 32 bits hold `fraction * FULL` (a power of two,
/// so halves and quarters read back exactly).
const FULL: u64 = 1 << 31;
/// The low 32 bits.
const FRACTION_BITS: u64 = u32::MAX as u64;

impl Progress {
    /// A cell that also tells `watcher` of every change (a test's record, say).
    #[cfg(test)]
    pub fn watched(watcher: Watcher) -> Self {
        Self(Arc::new(Cell { word: AtomicU64::new(0), watcher: Some(watcher) }))
    }

    /// Enters `phase` with nothing of it done yet.
    pub fn begin(&self, phase: Phase) {
        self.0.word.store(phase.code() << 32, Ordering::Relaxed);
        self.tell();
    }

    /// Sets the fraction of the current phase to `done / total` (clamped to [0, 1];
    /// `total == 0` means 0), keeping the phase.
    pub fn set(&self, done: u64, total: u64) {
        let fraction = if total == 0 { 0.0 } else { (done as f64 / total as f64).clamp(0.0, 1.0) };
        let fixed = (fraction * FULL as f64).round() as u64;
        let _ = self.0.word.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |word| Some((word >> 32) << 32 | fixed));
        self.tell();
    }

    fn tell(&self) {
        if let Some(watcher) = &self.0.watcher {
            let (phase, fraction) = self.snapshot();
            watcher(phase, fraction);
        }
    }

    /// The current phase (if the run named one) and the fraction of it done, read together.
    pub fn snapshot(&self) -> (Option<Phase>, f64) {
        let word = self.0.word.load(Ordering::Relaxed);
        (Phase::from_code(word >> 32), (word & FRACTION_BITS) as f64 / FULL as f64)
    }
}

/// Counts the units of work of one phase (batches, windows, episodes) and sets the
/// run's fraction of the phase after each.
#[derive(Debug)]
pub struct Tally<'a> {
    progress: &'a Progress,
    done: u64,
    total: u64,
}

impl<'a> Tally<'a> {
    /// Enters `phase` of `progress`, which will take `total` units.
    pub fn begin(progress: &'a Progress, phase: Phase, total: u64) -> Self {
        progress.begin(phase);
        Self { progress, done: 0, total }
    }

    /// Counts one more unit done.
    pub fn add(&mut self) {
        self.add_units(1);
    }

    /// Counts `units` more done (what an earlier attempt did, say).
    pub fn add_units(&mut self, units: u64) {
        self.done += units;
        self.progress.set(self.done, self.total);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_phase_starts_at_nothing_done_and_keeps_its_name_while_the_fraction_moves() {
        let progress = Progress::default();
        assert_eq!(progress.snapshot(), (None, 0.0));
        progress.set(1, 4);
        assert_eq!(progress.snapshot(), (None, 0.25));
        progress.begin(Phase::Test);
        assert_eq!(progress.snapshot(), (Some(Phase::Test), 0.0));
        progress.set(3, 4);
        assert_eq!(progress.snapshot().0, Some(Phase::Test));
        assert!((progress.snapshot().1 - 0.75).abs() < 1e-9);
        progress.set(9, 4);
        assert_eq!(progress.snapshot().1, 1.0, "clamped");
        progress.set(1, 0);
        assert_eq!(progress.snapshot().1, 0.0, "nothing of nothing");
    }

    #[test]
    fn every_phase_has_one_name_that_reads_back() {
        for phase in Phase::ALL {
            assert_eq!(Phase::from_name(phase.name()), Some(phase));
            assert_eq!(Phase::from_code(phase.code()), Some(phase));
        }
        assert!(Phase::ALL.windows(2).all(|pair| pair[0] < pair[1]), "ALL is in the order a run passes");
        assert_eq!(Phase::from_name("Train"), None);
    }

    #[test]
    fn a_tally_moves_its_phase_from_nothing_to_all_of_it() {
        let progress = Progress::default();
        progress.begin(Phase::Train);
        progress.set(1, 1);
        let mut tally = Tally::begin(&progress, Phase::Test, 2);
        assert_eq!(progress.snapshot(), (Some(Phase::Test), 0.0));
        tally.add();
        assert_eq!(progress.snapshot(), (Some(Phase::Test), 0.5));
        tally.add();
        assert_eq!(progress.snapshot(), (Some(Phase::Test), 1.0));
    }
}
