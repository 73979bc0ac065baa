//! Progress on stderr: where it is a file (a batch job's log), plain lines at most every
//! `--log-every` seconds ([`LogLines`], which `optimize`'s bar uses too), and a batch's runs
//! done (`evaluate`, `sweep`: [`RunProgress`]), a bar on a terminal. `--quiet` hides both.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// When a plain progress line is due: never on a terminal (a bar shows there) or with
/// `--quiet`, else at most once per `--log-every` seconds (0: every time it is asked).
pub struct LogLines {
    every: Option<Duration>,
    /// When the last line was due (the start before the first).
    last: Mutex<Instant>,
}

impl LogLines {
    pub fn new(quiet: bool, every_seconds: f64) -> Self {
        Self {
            every: (!quiet && !std::io::stderr().is_terminal())
                .then(|| Duration::from_secs_f64(every_seconds)),
            last: Mutex::new(Instant::now()),
        }
    }

    /// Whether a line is to be written now (and, if so, the interval starts again).
    pub fn due(&self) -> bool {
        let Some(every) = self.every else {
            return false;
        };
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        if last.elapsed() < every {
            return false;
        }
        *last = Instant::now();
        true
    }
}

/// The runs of one batch done so far: a bar with the count and an estimate of the time left
/// on a terminal, else plain lines (`what: 40000 of 100000 runs (40 %), 12.1 s, about 18 s
/// left`) at most one per `log_every` (s, 0: after every part of the batch).
pub struct RunProgress {
    bar: ProgressBar,
    what: String,
    total: usize,
    start: Instant,
    log: LogLines,
}

impl RunProgress {
    /// Progress of `total` runs, described as `what` (e.g. `evaluating on cpu (…)`).
    pub fn new(quiet: bool, log_every: f64, total: usize, what: String) -> Self {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(total as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:30} {pos}/{len} runs, {msg} [{elapsed_precise}, about {eta} left]",
            )
            .expect("valid template"),
        );
        bar.set_message(what.clone());
        bar.enable_steady_tick(Duration::from_millis(120));
        Self {
            bar,
            what,
            total,
            start: Instant::now(),
            log: LogLines::new(quiet, log_every),
        }
    }

    /// `done` of the runs have finished.
    pub fn update(&self, done: usize) {
        self.bar.set_position(done as u64);
        if !self.log.due() {
            return;
        }
        let elapsed = self.start.elapsed().as_secs_f64();
        let share = done as f64 / self.total.max(1) as f64;
        let left = if done == 0 || done >= self.total {
            String::new()
        } else {
            format!(", about {:.0} s left", elapsed * (1.0 - share) / share)
        };
        eprintln!(
            "{}: {done} of {} runs ({:.0} %), {elapsed:.1} s{left}",
            self.what,
            self.total,
            100.0 * share
        );
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
