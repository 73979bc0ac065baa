//! The f64 results, pinned: every metric of 20 fixed designs × 3 roads (step, bump, class C
//! at 80 km/h; 3 s at dt 0.5 ms) in `tests/golden/metrics_f64.csv`.
//!
//! Minted on 2026-12-13, before the kernel rewrite of issue 9, so that the rewrite can be
//! held to it: the scalar reference ([`simulate_reference`], plain f64 arithmetic with no
//! fused multiply-adds, so the same on every machine) must agree to 1e-12 relative, and the
//! CPU backend to the 1e-9 its SIMD kernels are held to (they fuse multiply-adds where the
//! CPU has FMA). Re-mint only when the physics is meant to change, and say why in the commit:
//! `RIDEPOP_MINT_GOLDEN=1 cargo test --release --test golden`.

use ridepop::eval::{
    cpu::CpuEvaluator, simulate_reference, Batch, Evaluator, RunSettings, Scenario,
};
use ridepop::metrics::{Metrics, METRIC_NAMES};
use ridepop::model::Params;
use ridepop::problems::suspension::random_designs;
use ridepop::road::RoadSpec;
use std::path::Path;

fn roads() -> [(&'static str, RoadSpec); 3] {
    [
        (
            "step",
            RoadSpec::Step {
                height: 0.1,
                x0: 20.0,
            },
        ),
        (
            "bump",
            RoadSpec::Bump {
                height: 0.1,
                length: 2.0,
                x0: 20.0,
            },
        ),
        (
            "iso8608-C",
            RoadSpec::Iso8608 {
                gd_n0: 256e-6,
                n0: 0.1,
                n00: 0.011,
            },
        ),
    ]
}

/// The paper's design, the linear model of it, and 18 designs inside SPEC §6's bounds.
fn designs() -> Vec<Params> {
    let mut d = vec![Params::default(), Params::default().linearised()];
    d.extend(random_designs(18, 2026));
    d
}

fn batch(road: &RoadSpec) -> Batch {
    Batch::new(
        designs(),
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        }],
        road,
        0.005,
        RunSettings {
            duration: 3.0,
            ..Default::default()
        },
    )
    .unwrap()
}

fn row(road: &str, d: usize, m: &Metrics) -> String {
    let mut cells = vec![road.to_string(), d.to_string()];
    cells.extend(m.values.iter().map(|v| format!("{v:.17e}")));
    cells.push(format!("{:.17e}", m.violation));
    cells.join(",")
}

#[test]
fn f64_results_match_the_golden_table() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/metrics_f64.csv");
    let mut reference_rows = Vec::new();
    let mut backend_rows = Vec::new();
    for (name, road) in roads() {
        let b = batch(&road);
        let cpu = CpuEvaluator::new().evaluate(&b).unwrap();
        for (d, m) in cpu.into_iter().enumerate() {
            reference_rows.push((name, d, simulate_reference(&b, d, 0, None)));
            backend_rows.push((name, d, m));
        }
    }
    if std::env::var("RIDEPOP_MINT_GOLDEN").is_ok_and(|v| v == "1") {
        let mut text = format!("road,design,{},violation\n", METRIC_NAMES.join(","));
        for (name, d, m) in &reference_rows {
            text.push_str(&row(name, *d, m));
            text.push('\n');
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path).expect("tests/golden/metrics_f64.csv");
    let golden: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(2).map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(golden.len(), reference_rows.len(), "rows");
    let close = |a: f64, b: f64, tol: f64| a == b || (a - b).abs() <= tol * a.abs().max(b.abs());
    for (i, g) in golden.iter().enumerate() {
        for (label, rows, tol) in [
            ("reference", &reference_rows, 1e-12),
            ("cpu backend", &backend_rows, 1e-9),
        ] {
            let (name, d, m) = &rows[i];
            let got: Vec<f64> = m.values.iter().copied().chain([m.violation]).collect();
            for (k, (a, b)) in got.iter().zip(g).enumerate() {
                let metric = METRIC_NAMES.get(k).copied().unwrap_or("violation");
                assert!(
                    close(*a, *b, tol),
                    "{label}: {name} design {d} {metric}: {a:e} vs golden {b:e}"
                );
            }
        }
    }
}
