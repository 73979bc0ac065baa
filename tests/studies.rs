//! The studies: the sweep's one-batch property and its columns, and every `--plot` writing a
//! non-empty image that decodes.

use assert_cmd::Command;
use predicates::prelude::*;
use ridepop::error::Result;
use ridepop::eval::{cpu::CpuEvaluator, Batch, Evaluator, RunSettings};
use ridepop::metrics::Metrics;
use ridepop::model::Params;
use ridepop::road::RoadSpec;
use ridepop::studies::health::HealthBoundaries;
use ridepop::studies::sweep::{sweep, sweep_into, SweepSpec};
use std::fs;
use std::sync::atomic::{AtomicUsize, Ordering};

mod doubles;
use doubles::LostAfter;

/// ISO 8608 class C, the sweeps' road.
const CLASS_C: RoadSpec = RoadSpec::Iso8608 {
    gd_n0: 256e-6,
    n0: 0.1,
    n00: 0.011,
};

/// The CPU backend, counting its calls and the runs per call.
struct Counting {
    inner: CpuEvaluator,
    calls: AtomicUsize,
    runs: AtomicUsize,
}

impl Evaluator for Counting {
    fn describe(&self) -> String {
        "counting cpu".into()
    }
    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        self.runs.store(batch.len(), Ordering::SeqCst);
        self.inner.evaluate(batch)
    }
}

#[test]
fn a_sweep_that_fails_partway_keeps_the_groups_whose_seeds_all_finished() {
    let spec = |designs| SweepSpec {
        designs,
        speeds_kmh: &[50.0, 80.0],
        road_seeds: &[0, 1, 2],
        road: &CLASS_C,
        dx: 0.005,
        settings: RunSettings {
            duration: 0.2,
            ..Default::default()
        },
        health: HealthBoundaries::default(),
    };
    let designs = || vec![Params::default(), Params::default().linearised()];
    let whole = sweep(spec(designs()), &CpuEvaluator::new()).unwrap();
    // 2 designs × 2 speeds × 3 seeds; 7 runs finished: the first two groups of 3, and one
    // seed of the third.
    let failing = LostAfter { keep: 7 };
    let mut rows = Vec::new();
    let err = sweep_into(spec(designs()), &failing, &mut rows).unwrap_err();
    assert!(err.to_string().contains("device lost"), "{err}");
    assert_eq!(rows.len(), 2);
    for (a, b) in rows.iter().zip(&whole) {
        assert_eq!((a.design, a.speed_kmh), (b.design, b.speed_kmh));
        assert_eq!(a.mean, b.mean);
        assert_eq!(a.std, b.std);
    }
}

#[test]
fn sweep_sends_the_whole_grid_as_one_batch() {
    let counting = Counting {
        inner: CpuEvaluator::new(),
        calls: AtomicUsize::new(0),
        runs: AtomicUsize::new(0),
    };
    let mut soft = Params::default();
    soft.values[ridepop::model::p::K_S] = 11_750.0;
    let speeds = [50.0, 80.0, 120.0];
    let seeds = [0, 1, 2, 3];
    let rows = sweep(
        SweepSpec {
            designs: vec![Params::default(), soft],
            speeds_kmh: &speeds,
            road_seeds: &seeds,
            road: &CLASS_C,
            dx: 0.005,
            settings: RunSettings {
                duration: 1.0,
                ..Default::default()
            },
            health: HealthBoundaries::default(),
        },
        &counting,
    )
    .unwrap();
    assert_eq!(counting.calls.load(Ordering::SeqCst), 1);
    assert_eq!(counting.runs.load(Ordering::SeqCst), 2 * 3 * 4);
    assert_eq!(rows.len(), 2 * 3);
    for r in &rows {
        assert_eq!(r.n_seeds, 4);
        assert!(r.std[1] > 0.0, "different seeds give a spread");
        // Exposure from the mean a_wh by eq. B.1.
        assert!((r.exposure.b1_lower_h - 8.0 * (0.43 / r.mean[1]).powi(2)).abs() < 1e-9);
    }
}

fn ridepop() -> Command {
    Command::cargo_bin("ridepop").unwrap()
}

fn assert_image(path: &std::path::Path) {
    let bytes = fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.len() > 1000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    if path.extension().unwrap() == "png" {
        let img = image::load_from_memory(&bytes).expect("the PNG decodes");
        assert!(img.width() >= 800 && img.height() >= 400);
    } else {
        let text = String::from_utf8(bytes).expect("SVG is text");
        assert!(text.contains("<svg") && text.trim_end().ends_with("</svg>"));
    }
}

#[test]
fn sweep_cli_writes_csv_table_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep.csv");
    let png = dir.path().join("sweep.png");
    ridepop()
        .args([
            "sweep",
            "--set",
            "k_s=11750",
            "--speed",
            "50,100",
            "--road-seed",
            "0..2",
            "--duration",
            "1",
            "--backend",
            "cpu",
            "--out",
        ])
        .arg(&out)
        .arg("--plot")
        .arg(&png)
        .assert()
        .success()
        .stdout(
            predicate::str::contains("| k_s=11750 | 50 |").and(predicate::str::contains("comfort")),
        );
    let text = fs::read_to_string(&out).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("k_s,speed_kmh,n_seeds,vdv_h_mean,vdv_h_std,a_wh_mean,a_wh_std,"),
        "{header}"
    );
    assert!(header.ends_with("max_tyre_mean,max_tyre_std,hgcz_b1_lower_h,hgcz_b1_upper_h,hgcz_b2_lower_h,hgcz_b2_upper_h,comfort"), "{header}");
    assert_eq!(text.lines().count(), 1 + 2);
    assert_image(&png);
}

#[test]
fn a_sweep_of_many_designs_prints_a_short_table_and_draws_its_spread() {
    // 12 designs × 10 speeds: the CSV holds all 120 rows; the printed table stops at 100 and
    // says where the rest are; the figure has no legend entry per design, but their spread.
    let dir = tempfile::tempdir().unwrap();
    let designs = dir.path().join("designs.csv");
    let rows: String = (0..12)
        .map(|i| format!("{}\n", 12_000.0 + 2_000.0 * i as f64))
        .collect();
    fs::write(&designs, format!("k_s\n{rows}")).unwrap();
    let (out, svg) = (dir.path().join("sweep.csv"), dir.path().join("sweep.svg"));
    let sweep = || {
        let mut c = ridepop();
        c.args(["sweep", "--designs"]).arg(&designs).args([
            "--speed",
            "30:120:10",
            "--road-seed",
            "0",
            "--duration",
            "0.2",
            "--backend",
            "cpu",
        ]);
        c
    };
    let run = sweep()
        .arg("--out")
        .arg(&out)
        .arg("--plot")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8(run.stdout).unwrap();
    let table_rows = stdout.lines().filter(|l| l.starts_with("| k_s=")).count();
    assert_eq!(table_rows, 100, "{stdout}");
    assert!(
        stdout.contains(&format!("… and 20 more rows in {}", out.display())),
        "{stdout}"
    );
    assert_eq!(fs::read_to_string(&out).unwrap().lines().count(), 1 + 120);
    assert_image(&svg);
    let figure = fs::read_to_string(&svg).unwrap();
    assert!(
        figure.contains("median of the 12 designs"),
        "no spread legend"
    );
    assert!(!figure.contains("k_s=12000"), "a legend entry per design");
    // Without --out the table is the output, and it is whole.
    let whole = sweep().arg("--quiet").output().unwrap();
    let text = String::from_utf8(whole.stdout).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.starts_with("| k_s=")).count(),
        120
    );
}

#[test]
fn sweep_json_format_parses() {
    let out = ridepop()
        .args([
            "sweep",
            "--speed",
            "80",
            "--road-seed",
            "0",
            "--duration",
            "0.5",
            "--backend",
            "cpu",
            "--format",
            "json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(v[0]["speed_kmh"], 80.0);
}

#[test]
fn response_cli_reports_peaks_and_plots_svg() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("r.svg");
    let csv = dir.path().join("r.csv");
    ridepop()
        .args(["response", "--points", "40", "--out"])
        .arg(&csv)
        .arg("--plot")
        .arg(&svg)
        .assert()
        .success()
        .stdout(
            predicate::str::contains("stepped sine")
                .and(predicate::str::contains("0.05 m"))
                .and(predicate::str::contains("head_acc")),
        );
    assert_image(&svg);
    assert!(fs::read_to_string(&csv)
        .unwrap()
        .starts_with("f_hz,head_acc_linear,"));
    ridepop()
        .args(["response", "--linear", "--fmin", "5", "--fmax", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("--fmin"));
}

/// A config of ISO 8608's roughest road, class H: at 1000 km/h no design's run stays finite.
fn class_h_config(dir: &tempfile::TempDir) -> std::path::PathBuf {
    let cfg = dir.path().join("h.toml");
    fs::write(&cfg, "[road]\nclass = \"H\"\n").unwrap();
    cfg
}

/// A sweep whose runs diverge says so: its NaN means stood in the table with no word why.
#[test]
fn sweep_says_which_rows_hold_a_diverged_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = class_h_config(&dir);
    let one_run = [
        "sweep",
        "--road-seed",
        "0",
        "--duration",
        "1",
        "--backend",
        "cpu",
    ];
    ridepop()
        .args(one_run)
        .args(["--speed", "1000", "--config"])
        .arg(&cfg)
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "note: 1 of 1 design × speed rows hold a run that diverged",
        ))
        .stdout(predicate::str::contains("1 seed × 1 s"));
    ridepop()
        .args(one_run)
        .args(["--speed", "80"])
        .assert()
        .success()
        .stderr(predicate::str::contains("diverged").not());
}

/// `optimize` (pop 8, one generation of 0.5 s runs, CPU) in `dir` with `extra`.
fn small_optimize(dir: &tempfile::TempDir, extra: &[&str]) -> assert_cmd::assert::Assert {
    ridepop()
        .current_dir(dir.path())
        .args(["optimize", "--pop", "8", "--generations", "1"])
        .args(["--duration", "0.5", "--backend", "cpu", "--quiet"])
        .args(extra)
        .assert()
}

/// An optimisation on a road the model cannot follow at any design said only "relax the
/// constraint limits or widen the bounds", which would not have helped.
#[test]
fn optimize_says_when_every_run_diverged() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = class_h_config(&dir);
    let cfg = cfg.to_str().unwrap();
    small_optimize(&dir, &["--speed", "1000", "--config", cfg])
        .success()
        .stdout(predicate::str::contains(
            "no feasible design was found: every run diverged",
        ))
        .stderr(predicate::str::contains(
            "note: 16 designs of the 16 evaluated had a run that diverged",
        ));
    small_optimize(&dir, &[])
        .success()
        .stderr(predicate::str::contains("diverged").not());
}

/// After `--resume`, the divergence count (this process's designs) was set against the
/// whole run's evaluations: the note said "8 designs of the 16 evaluated", and the advice
/// fell back to "relax the constraint limits", though every run had diverged.
#[test]
fn a_resumed_optimisation_says_every_run_diverged() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = class_h_config(&dir);
    let on_class_h = |extra: &[&str]| {
        let args = [
            &["--speed", "1000", "--config", cfg.to_str().unwrap()],
            extra,
        ]
        .concat();
        small_optimize(&dir, &args)
    };
    on_class_h(&["--max-evaluations", "8", "--checkpoint", "ck.json"]).success();
    on_class_h(&["--resume", "ck.json"])
        .success()
        .stdout(predicate::str::contains(
            "no feasible design was found: every run diverged",
        ))
        .stderr(predicate::str::contains(
            "note: 8 designs of the 8 evaluated had a run that diverged",
        ));
}

/// A road amplitude the nonlinear model cannot follow: its cells said nothing (blank), and no
/// message said why.
#[test]
fn response_says_where_the_nonlinear_model_diverged() {
    ridepop()
        .args(["response", "--points", "5", "--amplitude", "5", "--quiet"])
        .assert()
        .success()
        .stdout(predicate::str::contains("| diverged at 5 frequencies |"))
        .stderr(
            predicate::str::contains("diverged at 5 of the 5 frequencies")
                .and(predicate::str::contains("k_t/k_tnl = 0.667 m")),
        );
    // At the default amplitude every frequency gives its gains.
    ridepop()
        .args(["response", "--points", "5", "--quiet"])
        .assert()
        .success()
        .stdout(predicate::str::contains("diverged").not())
        .stderr(predicate::str::contains("diverged").not());
}

#[test]
fn simulate_and_optimize_plots_decode() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim.png");
    ridepop()
        .args([
            "simulate",
            "--set",
            "k_s=11750",
            "--duration",
            "1",
            "--plot",
        ])
        .arg(&sim)
        .assert()
        .success();
    assert_image(&sim);
    let front = dir.path().join("front.svg");
    ridepop()
        .args([
            "optimize",
            "--backend",
            "cpu",
            "--pop",
            "8",
            "--generations",
            "2",
            "--duration",
            "0.5",
            "--quiet",
            "--plot",
        ])
        .arg(&front)
        .assert()
        .success();
    assert_image(&front);
    // The max_a_seat panel draws the constraint's limit (SPEC §6: 4.5 m/s²), with its key.
    let figure = fs::read_to_string(&front).unwrap();
    assert_eq!(figure.matches("limit 4.5 m/s²").count(), 1, "{figure}");
    ridepop()
        .args(["simulate", "--duration", "0.5", "--plot", "x.gif"])
        .assert()
        .failure()
        .stderr(predicate::str::contains(".png or .svg"));
}
