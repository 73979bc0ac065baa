//! Progress of a batch on stderr (`evaluate`, `sweep`): the runs done so far, as a bar on a
//! terminal, or where stderr is a file (a batch job's log) as a plain line at most every
//! `--log-every` seconds; `--quiet` hides both.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The runs of one batch done so far: a bar with the count and an estimate of the time left
/// on a terminal, else plain lines (`what: 40000 of 100000 runs (40 %), 12.1 s, about 18 s
/// left`) at most one per `log_every` (s, 0: after every part of the batch).
pub struct RunProgress {
    bar: ProgressBar,
    what: String,
    total: usize,
    start: Instant,
    /// The plain lines' interval and when the last was written, off a terminal only.
    log: Option<(Duration, Mutex<Instant>)>,
}

impl RunProgress {
    /// Progress of `total` runs, described as `what` (e.g. `evaluating 3 runs on cpu`).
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
        let start = Instant::now();
        let log = (!quiet && !std::io::stderr().is_terminal())
            .then(|| (Duration::from_secs_f64(log_every), Mutex::new(start)));
        Self {
            bar,
            what,
            total,
            start,
            log,
        }
    }

    /// `done` of the runs have finished.
    pub fn update(&self, done: usize) {
        self.bar.set_position(done as u64);
        let Some((every, last)) = &self.log else {
            return;
        };
        let mut last = last.lock().unwrap_or_else(|p| p.into_inner());
        if last.elapsed() < *every {
            return;
        }
        *last = Instant::now();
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
