//! What the parity tests share: the tolerances an f32 backend (the GPU, or the CPU with
//! `--precision f32`) is held to against the f64 CPU backend, and the check itself.

use ridepop::eval::Batch;
use ridepop::metrics::{Metrics, METRIC_NAMES};

/// Relative tolerances (issue #3): RMS/VDV-type metrics 1e-3, max-type metrics 1e-2.
pub fn tolerance(name: &str) -> f64 {
    if name.starts_with("max_") || name == "cf" {
        1e-2
    } else {
        1e-3
    }
}

/// Every metric of `rows` within [`tolerance`] of `reference` (the f64 CPU backend), and
/// feasibility equal unless a run sits on a constraint limit; prints the worst difference of
/// each metric.
pub fn assert_parity(batch: &Batch, rows: &[Metrics], reference: &[Metrics], what: &str) {
    assert_eq!(rows.len(), reference.len(), "{what}: rows");
    let mut worst = vec![0.0f64; METRIC_NAMES.len()];
    for (row, (g, c)) in rows.iter().zip(reference).enumerate() {
        // Feasibility may only differ for a run that sits on a constraint limit.
        assert!(
            g.feasible == c.feasible || g.violation.max(c.violation) < 1e-2,
            "{what} row {row}: feasible {} (violation {}) vs {} ({})",
            g.feasible,
            g.violation,
            c.feasible,
            c.violation
        );
        for (k, name) in METRIC_NAMES.iter().enumerate() {
            let (a, b) = (g.values[k], c.values[k]);
            let rel = (a - b).abs() / b.abs().max(1e-12);
            worst[k] = worst[k].max(rel);
            assert!(
                rel <= tolerance(name),
                "{what} row {row} ({:?}): {name} {a} vs f64 CPU {b} (rel {rel:e})",
                batch.scenarios()[row % batch.scenarios().len()]
            );
        }
    }
    let summary: Vec<String> = METRIC_NAMES
        .iter()
        .zip(&worst)
        .map(|(n, w)| format!("{n} {w:.1e}"))
        .collect();
    eprintln!("{what}: worst relative differences: {}", summary.join(", "));
}
