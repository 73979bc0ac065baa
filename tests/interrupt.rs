//! Ctrl-C or SIGTERM (Slurm at a job's time limit) during `evaluate` and `sweep`, run
//! in-process: the signal is raised by the backend during its first part of the batch. It
//! ended the process and lost every finished run; the command now stops before the next
//! part, keeps the finished rows beside `--out` as a whole run writes them, and ends with the
//! signal's status. The oracle is the same command run to its end. (A file of its own: the
//! handled signal is process-wide.)
#![cfg(unix)]

use ridepop::cli::interrupt;
use ridepop::eval::cpu::CpuEvaluator;
use ridepop::eval::{Batch, Evaluator};
use ridepop::metrics::Metrics;
use std::fs;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

mod in_process;
use in_process::{lines, run};

/// The CPU backend, raising SIGTERM at this process during its first call.
struct SignalledDuringFirstCall(AtomicBool);

impl Evaluator for SignalledDuringFirstCall {
    fn describe(&self) -> String {
        "cpu, signalled".into()
    }
    fn evaluate(&self, batch: &Batch) -> ridepop::error::Result<Vec<Metrics>> {
        if !self.0.swap(true, Ordering::SeqCst) {
            // SAFETY: raising a signal whose handler the command installed before evaluating.
            unsafe {
                libc::raise(libc::SIGTERM);
            }
        }
        CpuEvaluator::new().evaluate(batch)
    }
}

fn signalled() -> Box<dyn Evaluator> {
    Box::new(SignalledDuringFirstCall(AtomicBool::new(false)))
}

/// The status and note the interrupted command ended with.
fn interruption(result: anyhow::Result<()>) -> (i32, String) {
    let err = result.unwrap_err();
    let note = err
        .downcast_ref::<interrupt::Interrupted>()
        .unwrap_or_else(|| panic!("not an interruption: {err:#}"));
    (note.status(), note.to_string())
}

#[test]
fn a_signal_stops_evaluate_and_sweep_between_parts_and_keeps_the_finished_rows() {
    let dir = tempfile::tempdir().unwrap();
    // 3 400 designs × 2 speeds × 10 s (20 000 steps): more than a batch run in one part
    // (2^27 steps), so it runs in parts, the first of 2^22 steps (104 designs); the signal
    // keeps the second from starting.
    let mut text = String::from("k_s\n");
    for i in 0..3400 {
        text.push_str(&format!("{}\n", 15_000 + 7 * i));
    }
    let designs = dir.path().join("d.csv");
    fs::write(&designs, text).unwrap();
    let designs = designs.to_str().unwrap();
    let args = [
        "evaluate",
        "--designs",
        designs,
        "--speed",
        "60,90",
        "--backend",
        "cpu",
    ];
    let (whole, out) = (dir.path().join("whole.csv"), dir.path().join("res.csv"));
    run(&args, &whole, || Box::new(CpuEvaluator::new())).unwrap();
    let (status, note) = interruption(run(&args, &out, signalled));
    assert_eq!(status, 143, "SIGTERM's status");
    assert!(
        note.starts_with("interrupted (SIGTERM) after 208 of 6800 runs")
            && note.contains("rows 1–208 of the output")
            && note.contains("res.partial.csv"),
        "{note}"
    );
    assert!(!out.exists(), "nothing at --out looks complete");
    assert_eq!(
        lines(&dir.path().join("res.partial.csv")),
        lines(&whole)[..209]
    );

    interrupt::forget_request();
    let args = [
        "sweep",
        "--designs",
        designs,
        "--speed",
        "60,90",
        "--road-seed",
        "0",
        "--backend",
        "cpu",
    ];
    let (whole, out) = (
        dir.path().join("whole-sweep.csv"),
        dir.path().join("sweep.csv"),
    );
    run(&args, &whole, || Box::new(CpuEvaluator::new())).unwrap();
    let (status, note) = interruption(run(&args, &out, signalled));
    assert_eq!(status, 143);
    assert!(
        note.contains("the 208 design × speed rows whose every seed finished are in")
            && note.contains("sweep.partial.csv"),
        "{note}"
    );
    assert!(!out.exists());
    assert_eq!(
        lines(&dir.path().join("sweep.partial.csv")),
        lines(&whole)[..209]
    );

    // optimize: 240 designs of 300 s (600 000 steps) run in parts, the first of 6 designs,
    // so the signal ends the initial population's evaluation, and no generation finished
    // to keep.
    interrupt::forget_request();
    let front = dir.path().join("front.csv");
    let history = dir.path().join("history.csv");
    let history = history.to_str().unwrap();
    let args = [
        "optimize",
        "--pop",
        "240",
        "--generations",
        "2",
        "--duration",
        "300",
        "--history",
        history,
    ];
    let (status, note) = interruption(run(&args, &front, signalled));
    assert_eq!(status, 143);
    assert!(
        note.contains("during the initial population's evaluation")
            && note.contains("nothing was written"),
        "{note}"
    );
    assert!(!front.exists() && !Path::new(history).exists());
}
