//! Ctrl-C (SIGINT) or SIGTERM (Slurm at a job's time limit, `kill`): the first asks the
//! command to stop after the work in progress, so that nothing evaluated so far is lost.
//! `optimize` and `problem` stop after the generation in progress and write its front,
//! history, figure and checkpoint as at any other end (a generation of `optimize` long
//! enough to run in parts ends at the next part and is dropped, so the run ends with the
//! one before); `evaluate` and `sweep` stop after the part of the batch in progress
//! ([`crate::eval::Stoppable`], which asks [`requested`]) and write the finished rows beside
//! `--out`. A second signal ends the process at once. A signal the process was started with
//! ignored (SIGINT in a background job, `nohup`) stays ignored.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// Set by the first signal once [`install`] has run.
static REQUESTED: AtomicBool = AtomicBool::new(false);
/// That signal's number.
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// Whether the work stops between parts of a batch ([`install_for_batches`]) rather than
/// between generations: which note the first signal prints.
static BATCHES: AtomicBool = AtomicBool::new(false);

/// The error a run that a signal stopped ends with, after its outputs are written: `main`
/// prints it as a note and exits with [`Interrupted::status`].
#[derive(Debug)]
pub struct Interrupted(pub String);

impl Interrupted {
    /// The shell's status for the signal: 128 + its number (130 for SIGINT, 143 for SIGTERM).
    pub fn status(&self) -> i32 {
        128 + SIGNAL.load(Ordering::SeqCst)
    }
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}

#[cfg(unix)]
extern "C" fn on_signal(signal: libc::c_int) {
    if REQUESTED.load(Ordering::SeqCst) {
        // SAFETY: signal and raise are async-signal-safe; the default action ends the process.
        unsafe {
            libc::signal(signal, libc::SIG_DFL);
            libc::raise(signal);
        }
    } else {
        // The number first, so that whoever sees the flag sees which signal set it.
        SIGNAL.store(signal, Ordering::SeqCst);
        REQUESTED.store(true, Ordering::SeqCst);
        let note: &[u8] = if BATCHES.load(Ordering::SeqCst) {
            b"\nstopping after the part of the batch in progress and writing the rows that finished (the same signal again quits at once)\n"
        } else {
            b"\nstopping: the run ends with its last finished generation and writes its outputs (the same signal again quits at once)\n"
        };
        // SAFETY: write(2) is async-signal-safe; a failed write only loses the note.
        unsafe {
            libc::write(2, note.as_ptr().cast(), note.len());
        }
    }
}

/// Routes SIGINT and SIGTERM to the stop flag (once per process) and returns the flag for
/// [`crate::optim::Control::interrupt`].
pub fn install() -> &'static AtomicBool {
    #[cfg(unix)]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            for signal in [libc::SIGINT, libc::SIGTERM] {
                // SAFETY: installing a handler that only touches atomics and async-signal-safe
                // calls; the previous disposition is restored when it was "ignore".
                unsafe {
                    if libc::signal(signal, handler) == libc::SIG_IGN {
                        libc::signal(signal, libc::SIG_IGN);
                    }
                }
            }
        });
    }
    &REQUESTED
}

/// [`install`] for `evaluate` and `sweep`, whose work stops between parts of a batch.
pub fn install_for_batches() {
    BATCHES.store(true, Ordering::SeqCst);
    install();
}

/// The [`Interrupted`] error of a batch that a signal stopped, after its finished rows were
/// kept: "interrupted (SIGTERM) " and `what` (how far it got, where the rows are).
pub fn batch_stopped(what: &str) -> anyhow::Error {
    Interrupted(format!("interrupted ({}) {what}", signal_name())).into()
}

fn signal_name() -> &'static str {
    match SIGNAL.load(Ordering::SeqCst) {
        #[cfg(unix)]
        libc::SIGTERM => "SIGTERM",
        _ => "Ctrl-C",
    }
}

/// Forgets a signal that was handled, so that the next command of a process that runs
/// several in turn (the tests do) starts unstopped, and its first signal stops it again
/// instead of ending the process.
pub fn forget_request() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// Whether a signal asked the run to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// After a run's outputs are written: the [`Interrupted`] error when a signal stopped it,
/// saying how far it got and how to continue.
pub fn check(evaluations: usize, checkpoint: Option<&std::path::Path>) -> anyhow::Result<()> {
    if !requested() {
        return Ok(());
    }
    let resume = match checkpoint {
        Some(p) => format!("; continue it with --resume {}", p.display()),
        None => String::new(),
    };
    let by = signal_name();
    Err(Interrupted(format!(
        "interrupted ({by}) after {evaluations} evaluations: the outputs above hold the run so far{resume}"
    ))
    .into())
}
