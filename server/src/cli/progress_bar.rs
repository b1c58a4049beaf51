//! The phase and progress of a job run in this process, drawn on stderr while it runs:
//! a bar on a terminal, a line per phase entered otherwise (logs, CI).

use std::io::IsTerminal;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use relnav_worker::job::{Phase, Progress};

/// How often the bar reads the run's progress.
const REDRAW: Duration = Duration::from_millis(250);
/// The bar's resolution: a phase's fraction in thousandths.
const STEPS: u64 = 1000;

/// Draws `progress` until dropped.
pub struct PhaseBar {
    stop: Option<mpsc::Sender<()>>,
    drawer: Option<JoinHandle<()>>,
}

impl PhaseBar {
    /// Starts drawing `progress` for the run of `kind`.
    pub fn start(kind: &str, progress: Progress) -> Self {
        let (stop, stopped) = mpsc::channel();
        let kind = kind.to_owned();
        let drawer = std::thread::Builder::new()
            .name("relnav-progress".into())
            .spawn(move || draw(&kind, &progress, &stopped))
            .ok();
        Self { stop: Some(stop), drawer }
    }
}

impl Drop for PhaseBar {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(drawer) = self.drawer.take() {
            let _ = drawer.join();
        }
    }
}

fn draw(kind: &str, progress: &Progress, stopped: &mpsc::Receiver<()>) {
    let terminal = std::io::stderr().is_terminal();
    let bar = match terminal {
        true => ProgressBar::new(STEPS),
        false => ProgressBar::hidden(),
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix} {msg:>10} [{bar:32}] {percent:>3} % ({elapsed})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(kind.to_owned());
    let mut shown: Option<Phase> = None;
    let started = Instant::now();
    loop {
        let (phase, fraction) = progress.snapshot();
        if phase != shown {
            shown = phase;
            let name = phase.map_or("", Phase::name);
            bar.set_message(name);
            if !terminal && phase.is_some() {
                eprintln!("{kind}: {name} (at {:.1} s)", started.elapsed().as_secs_f64());
            }
        }
        bar.set_position((fraction * STEPS as f64).round() as u64);
        match stopped.recv_timeout(REDRAW) {
            Err(RecvTimeoutError::Timeout) => {}
            _ => break,
        }
    }
    bar.finish_and_clear();
}
