//! Ctrl-C during `optimize` and `problem`: the first SIGINT asks the run to stop after the
//! generation in progress, so that its front, history, figure and checkpoint are written as at
//! any other end and nothing evaluated so far is lost; a second SIGINT ends the process at
//! once. A process started with SIGINT ignored (a background job, `nohup`) keeps ignoring it.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by the first SIGINT once [`install`] has run.
static REQUESTED: AtomicBool = AtomicBool::new(false);

/// The error a run that Ctrl-C stopped ends with, after its outputs are written: `main`
/// prints it as a note and exits with status 130, the shell's status for SIGINT.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}

#[cfg(unix)]
extern "C" fn on_sigint(_: libc::c_int) {
    if REQUESTED.swap(true, Ordering::SeqCst) {
        // SAFETY: signal and raise are async-signal-safe; the default action ends the process.
        unsafe {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::raise(libc::SIGINT);
        }
    } else {
        let note = b"\nCtrl-C: stopping after this generation and writing what it has (Ctrl-C again to quit at once)\n";
        // SAFETY: write(2) is async-signal-safe; a failed write only loses the note.
        unsafe {
            libc::write(2, note.as_ptr().cast(), note.len());
        }
    }
}

/// Routes SIGINT to the stop flag (once per process) and returns the flag for
/// [`crate::optim::Control::interrupt`].
pub fn install() -> &'static AtomicBool {
    #[cfg(unix)]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let handler = on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t;
            // SAFETY: installing a handler that only touches an atomic and async-signal-safe
            // calls; the previous disposition is restored when it was "ignore".
            unsafe {
                if libc::signal(libc::SIGINT, handler) == libc::SIG_IGN {
                    libc::signal(libc::SIGINT, libc::SIG_IGN);
                }
            }
        });
    }
    &REQUESTED
}

/// Whether Ctrl-C asked the run to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// After a run's outputs are written: the [`Interrupted`] error when Ctrl-C stopped it,
/// saying how far it got and how to continue.
pub fn check(evaluations: usize, checkpoint: Option<&std::path::Path>) -> anyhow::Result<()> {
    if !requested() {
        return Ok(());
    }
    let resume = match checkpoint {
        Some(p) => format!("; continue it with --resume {}", p.display()),
        None => String::new(),
    };
    Err(Interrupted(format!(
        "interrupted (Ctrl-C) after {evaluations} evaluations: the outputs above hold the run so far{resume}"
    ))
    .into())
}
