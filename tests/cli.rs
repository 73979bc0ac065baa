//! The CLI as a user runs it: `evaluate` on a small CSV, the header snapshot, and every
//! bad-input case exiting non-zero with a message naming what was wrong.

use assert_cmd::Command;
use predicates::prelude::*;
use std::fs;

fn ridepop() -> Command {
    Command::cargo_bin("ridepop").unwrap()
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.path().join(name);
    fs::write(&p, text).unwrap();
    p
}

#[test]
fn evaluate_writes_one_row_per_design_speed_and_seed() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(
        &dir,
        "d.csv",
        "label,k_s,c_c\nclassical,23500,200\nsoft,11750,1500\n",
    );
    let out = dir.path().join("m.csv");
    ridepop()
        .args(["evaluate", "--designs"])
        .arg(&designs)
        .args([
            "--speed",
            "50,80",
            "--road-seed",
            "0..1",
            "--duration",
            "1",
            "--backend",
            "cpu",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let text = fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "label,k_s,c_c,speed_kmh,road_seed,vdv_h,a_wh,cf,ar_h,ar_ut,rms_susp,rms_tyre,a_w_spr,max_a_wh,max_a_seat,max_susp,max_tyre,violation,feasible"
    );
    assert_eq!(lines.len(), 1 + 2 * 2 * 2);
    assert!(lines[1].starts_with("classical,23500,200,50,0,"));
    assert!(lines[8].starts_with("soft,11750,1500,80,1,"));
    // Floats round-trip: parse one back.
    let a_wh: f64 = lines[1].split(',').nth(6).unwrap().parse().unwrap();
    assert!(a_wh > 0.1 && a_wh < 5.0);
}

#[test]
fn evaluate_prints_to_stdout_without_out() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n20000\n");
    ridepop()
        .args([
            "evaluate",
            "--backend",
            "cpu",
            "--duration",
            "0.5",
            "--road",
            "bump",
            "--designs",
        ])
        .arg(&designs)
        .assert()
        .success()
        .stdout(predicate::str::starts_with("k_s,speed_kmh,road_seed,vdv_h"));
}

fn evaluate_fails(csv: &str, extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", csv);
    let mut assert = ridepop()
        .args([
            "evaluate",
            "--backend",
            "cpu",
            "--duration",
            "0.5",
            "--designs",
        ])
        .arg(&designs)
        .args(extra)
        .assert()
        .failure()
        .stderr(predicate::str::starts_with("error: "))
        .stderr(predicate::str::contains("panicked").not());
    for n in needles {
        assert = assert.stderr(predicate::str::contains(*n));
    }
}

#[test]
fn non_numeric_cell_names_row_and_column() {
    evaluate_fails(
        "k_s,c_s\n23500,700\n23500,abc\n",
        &[],
        &["row 3", "c_s", "abc"],
    );
}

#[test]
fn a_spreadsheet_number_says_what_to_change() {
    evaluate_fails(
        "k_s,c_s\n\"23,500\",700\n",
        &[],
        &["row 2", "`23,500`", "no thousands separators"],
    );
    evaluate_fails(
        "k_s,c_s\n23500,\"700,5\"\n",
        &[],
        &["`700,5`", "decimal point"],
    );
}

#[test]
fn malformed_csv_names_the_row() {
    evaluate_fails("k_s,c_s\n23500,700\n23500\n", &[], &["d.csv", "row 3"]);
}

#[test]
fn an_empty_file_is_named_as_empty() {
    evaluate_fails("", &[], &["d.csv", "the file is empty", "k_s,c_s,k_c,c_c"]);
}

#[test]
fn unknown_parameter_column_lists_valid_names() {
    evaluate_fails("k_ss\n23500\n", &[], &["k_ss", "k_s", "c_h"]);
}

#[test]
fn a_semicolon_or_tab_separated_file_is_named_as_such() {
    evaluate_fails(
        "k_s;c_s\n23500;700\n",
        &[],
        &[
            "no column is a parameter",
            "`k_s;c_s`",
            "semicolon-separated",
        ],
    );
    evaluate_fails("k_s\tc_s\n23500\t700\n", &[], &["tab-separated"]);
}

#[test]
fn out_of_range_value_names_bound() {
    evaluate_fails(
        "m_c\n-1\n",
        &[],
        &["row 2", "column `m_c`", "0.001 to 100000 kg"],
    );
    evaluate_fails("k_s\n-5\n", &[], &["column `k_s`", "0 to 1e9 N/m"]);
    // Values no vehicle has, once accepted silently or hanging the stability check.
    evaluate_fails(
        "k_s\n1e150\n",
        &[],
        &["column `k_s`", "k_s` = 1e150", "physical range"],
    );
    evaluate_fails("m_c\n1e-100\n", &[], &["column `m_c`", "physical range"]);
    evaluate_fails("k_t\n0\n", &[], &["column `k_t`", "1 to 1e9 N/m"]);
    evaluate_fails("k_tnl\n-1\n", &[], &["column `k_tnl`"]);
}

#[test]
fn unstable_dt_is_refused_with_the_stable_bound() {
    evaluate_fails(
        "k_s\n23500\n",
        &["--dt", "0.002"],
        &["row 2", "unstable", "largest stable step", "--dt"],
    );
}

#[test]
fn missing_file_is_named() {
    ridepop()
        .args([
            "evaluate",
            "--designs",
            "/nonexistent/designs.csv",
            "--backend",
            "cpu",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains("/nonexistent/designs.csv"));
}

#[test]
fn bad_lists_and_config_keys_are_explained() {
    evaluate_fails(
        "k_s\n23500\n",
        &["--speed", "50:x:10"],
        &["--speed", "50:120:10"],
    );
    evaluate_fails("k_s\n23500\n", &["--road-seed", "5..2"], &["--road-seed"]);
    // 200 000 roads of 0.5 s at 80 km/h (11.1 m, 2 224 heights each) are 4.4e8 heights
    // (3.6 GB): refused before any is built, instead of running out of memory.
    evaluate_fails(
        "k_s\n23500\n",
        &["--road-seed", "0..199999"],
        &[
            "200000 road seeds",
            "more than the limit",
            "fewer road seeds",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "c.toml", "[simulation]\ndtt = 0.001\n");
    evaluate_fails(
        "k_s\n23500\n",
        &["--config", cfg.to_str().unwrap()],
        &["c.toml", "dtt"],
    );
}

#[test]
fn negative_numbers_reach_the_checks_that_explain_them() {
    // As separate arguments (not `--dt=-0.001`), which clap would otherwise take for a flag.
    evaluate_fails(
        "k_s\n23500\n",
        &["--dt", "-0.001"],
        &["--dt -0.001 is not valid", "expected > 0 s"],
    );
    // Named as the flag the user wrote, not as the config key it sets.
    evaluate_fails(
        "k_s\n23500\n",
        &["--class", "Z"],
        &["--class Z is not valid", "one letter A–H"],
    );
    evaluate_fails(
        "k_s\n23500\n",
        &["--speed", "-5"],
        &["--speed", "-5 km/h", "(0, 1000]"],
    );
    ridepop()
        .args(["optimize", "--backend", "cpu", "--duration", "-0.5"])
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("--duration -0.5 is not valid")
                .and(predicate::str::contains("unexpected argument").not()),
        );
}

/// Runs `args` in-process with a backend opener that records being called, and returns
/// whether it was, with the command's error.
fn refusal_and_whether_a_backend_opened(args: &[&str]) -> (bool, String) {
    use clap::Parser;
    let words = std::iter::once("ridepop").chain(args.iter().copied());
    let cli = ridepop::cli::Cli::try_parse_from(words).unwrap();
    let opened = std::cell::Cell::new(false);
    let err = ridepop::cli::run_with(cli, &|_| {
        opened.set(true);
        anyhow::bail!("this test opens no backend")
    })
    .unwrap_err();
    (opened.get(), format!("{err:#}"))
}

/// Inputs the model cannot simulate are refused before a backend is opened: opening a GPU
/// takes time, and its note ("backend: CPU, because …") would stand before the error.
#[test]
fn bad_designs_are_refused_before_a_backend_opens() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(
        &dir,
        "c.toml",
        "[optimize]\nupper = [35250.0, 1050.0, 20000.0, 3350.0]\n",
    );
    let designs = write(&dir, "d.csv", "k_s\n23500\n");
    let cases: [(Vec<&str>, &str); 3] = [
        (
            vec!["optimize", "--config", cfg.to_str().unwrap()],
            "optimize.lower/upper",
        ),
        (vec!["sweep", "--dt", "0.01", "--duration", "1"], "unstable"),
        (
            vec![
                "evaluate",
                "--designs",
                designs.to_str().unwrap(),
                "--dt",
                "0.01",
            ],
            "unstable",
        ),
    ];
    for (args, needle) in cases {
        let mut args = args;
        args.push("--quiet");
        let (opened, text) = refusal_and_whether_a_backend_opened(&args);
        assert!(!opened, "{args:?}: a backend was opened before the check");
        assert!(text.contains(needle), "{args:?}: {text}");
    }
}

/// A population, archive, inertia or set of reference directions the algorithm cannot run
/// is refused before a backend opens (and so before the run's notes and banner), named as
/// the flag or config key that set it.
#[test]
fn populations_an_algorithm_cannot_run_are_refused_first_and_named_as_set() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "pop.toml", "[optimize]\npop = 5\n");
    let cfg = cfg.to_str().unwrap();
    let swarm = write(
        &dir,
        "swarm.toml",
        "[optimize]\nalgorithm = \"mopso-cd\"\ninertia = -0.25\n",
    );
    let swarm = swarm.to_str().unwrap();
    let inertia = "expected a number from 0 to below 1 (Raquel & Naval's MOPSO-CD: 0.4)";
    let inertia_1 = format!("--inertia 1 is not valid: {inertia}");
    let inertia_nan = format!("--inertia NaN is not valid: {inertia}");
    let inertia_key =
        format!("swarm.toml: config key `optimize.inertia` = -0.25 is not valid: {inertia}");
    let cases: [(&[&str], &str); 11] = [
        (
            &["--algorithm", "nsga3", "--partitions", "30"],
            "--partitions 30 is not valid: expected at most 1000000 reference directions, and \
             in 7 objectives it gives 1947792: use fewer partitions",
        ),
        (
            &["--pop", "3"],
            "--pop 3 is not valid: expected an even number from 4 to 2000000 for NSGA-II",
        ),
        (
            &["--pop", "0"],
            "--pop 0 is not valid: expected an even number from 4 to 2000000 for NSGA-II",
        ),
        (
            &["--pop", "2000002", "--algorithm", "nsga3"],
            "--pop 2000002 is not valid: expected a number from 4 to 2000000 for NSGA-III",
        ),
        (
            &["--pop", "0", "--algorithm", "mopso-cd"],
            "--pop 0 is not valid: expected 1 to 2000000",
        ),
        (
            &["--pop", "2", "--algorithm", "nsga3"],
            "--pop 2 is not valid: expected a number from 4 to 2000000 for NSGA-III",
        ),
        (
            &["--algorithm", "mopso-cd", "--archive", "0"],
            "--archive 0 is not valid: expected 1 to 2000000",
        ),
        (
            &["--config", cfg],
            "pop.toml: config key `optimize.pop` = 5 is not valid: expected an even number",
        ),
        (&["--algorithm", "mopso-cd", "--inertia", "1"], &inertia_1),
        (
            &["--algorithm", "mopso-cd", "--inertia", "nan"],
            &inertia_nan,
        ),
        (&["--config", swarm], &inertia_key),
    ];
    for (flags, needle) in cases {
        let mut args = vec!["optimize", "--quiet"];
        args.extend(flags);
        let (opened, text) = refusal_and_whether_a_backend_opened(&args);
        assert!(!opened, "{args:?}: a backend was opened before the check");
        assert!(text.contains(needle), "{args:?}: {text}");
    }
    // `problem` checks before its notes (which count NSGA-III's directions) and its run.
    ridepop()
        .args(["problem", "dtlz2", "--algorithm", "nsga3", "--pop", "2"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("--pop 2 is not valid"))
        .stderr(predicate::str::contains("note:").not());
    // Before, the note on a population smaller than the directions came first.
    ridepop()
        .args([
            "problem",
            "dtlz2",
            "--objectives",
            "7",
            "--algorithm",
            "nsga3",
        ])
        .args(["--pop", "50", "--partitions", "30"])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "--partitions 30 is not valid: expected at most 1000000 reference directions",
        ))
        .stderr(predicate::str::contains("note:").not());
}

#[test]
fn outputs_that_would_overwrite_each_other_or_cannot_be_drawn_are_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let front = dir.path().join("front.csv");
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["--history", "front.csv"],
            &["--history and --out name the same file"],
        ),
        // A CSV output named as another format would only seem to be one.
        (
            &["--history", "history.json"],
            &["history.json", "--history is written as CSV, not .json"],
        ),
        (
            &["--history", "history.png"],
            &["--history is written as CSV", "figures go to --plot"],
        ),
        (
            &["--checkpoint", "./front.csv"],
            &["--checkpoint and --out name the same file"],
        ),
        (
            &["--plot", "front.xyz"],
            &["front.xyz", "--plot", ".png or .svg"],
        ),
    ];
    for (extra, needles) in cases {
        let mut assert = ridepop()
            .current_dir(dir.path())
            .args([
                "optimize",
                "--backend",
                "cpu",
                "--pop",
                "4",
                "--generations",
                "1",
            ])
            .args(["--duration", "0.01", "--out", "front.csv"])
            .args(extra)
            .assert()
            .failure()
            .stderr(predicate::str::starts_with("error: "));
        for n in needles {
            assert = assert.stderr(predicate::str::contains(*n));
        }
        assert!(!front.exists(), "{extra:?}: the run went ahead");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0, "{extra:?}");
    }
}

#[test]
fn road_file_that_is_too_short_or_uneven_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let short = write(&dir, "short.csv", "x,z\n0,0\n0.005,0.001\n0.01,0\n");
    evaluate_fails(
        "k_s\n23500\n",
        &["--road-file", short.to_str().unwrap()],
        &["long", "--duration"],
    );
    let uneven = write(
        &dir,
        "uneven.csv",
        "x,z\n0,0\n0.005,0.001\n0.02,0\n0.025,0\n",
    );
    evaluate_fails(
        "k_s\n23500\n",
        &["--road-file", uneven.to_str().unwrap()],
        &["uneven.csv", "uniform"],
    );
    // `--road file` without the file names the flag that gives it.
    evaluate_fails(
        "k_s\n23500\n",
        &["--road", "file"],
        &["road.file", "--road-file FILE.csv"],
    );
}

#[test]
fn road_export_round_trips_through_road_file() {
    let dir = tempfile::tempdir().unwrap();
    let road = dir.path().join("road.csv");
    ridepop()
        .args(["road", "--road-seed", "3", "--length", "30", "--out"])
        .arg(&road)
        .assert()
        .success();
    let text = fs::read_to_string(&road).unwrap();
    assert!(text.starts_with("x,z\n0,"));
    let designs = write(&dir, "d.csv", "k_s\n23500\n");
    let run = |extra: &[&str]| {
        let out = ridepop()
            .args([
                "evaluate",
                "--backend",
                "cpu",
                "--duration",
                "1",
                "--designs",
            ])
            .arg(&designs)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let from_file = run(&["--road-file", road.to_str().unwrap()]);
    let generated = run(&["--road-seed", "3"]);
    // Same profile, so the same metrics (the file's x values round-trip exactly).
    let metrics = |s: &str| {
        s.lines()
            .nth(1)
            .unwrap()
            .split(',')
            .skip(3)
            .take(12)
            .map(|c| c.parse::<f64>().unwrap())
            .collect::<Vec<_>>()
    };
    for (a, b) in metrics(&from_file).iter().zip(metrics(&generated)) {
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{a} vs {b}");
    }
}

#[test]
fn simulate_prints_units_and_constraint_check_and_writes_series() {
    let dir = tempfile::tempdir().unwrap();
    let series = dir.path().join("s.csv");
    ridepop()
        .args([
            "simulate",
            "--set",
            "k_s=11750",
            "--duration",
            "1",
            "--series",
        ])
        .arg(&series)
        .assert()
        .success()
        .stdout(
            predicate::str::contains("a_wh")
                .and(predicate::str::contains("m/s²"))
                .and(predicate::str::contains("<= 4.5")),
        );
    let text = fs::read_to_string(&series).unwrap();
    assert!(text.starts_with("t,road,x_us,x_s,x_f,x_c,x_tp,x_lt,x_ut,x_h,a_us,"));
    assert_eq!(text.lines().count(), 1 + 2000);
}

#[test]
fn simulate_refuses_a_series_too_long_to_write_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let series = dir.path().join("s.csv");
    // 1.2e7 samples: within the per-run step limit, over the series limit.
    ridepop()
        .args(["simulate", "--speed", "20", "--duration", "6000"])
        .arg("--series")
        .arg(&series)
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "is 12000000 samples, about 4 GB of CSV, more than the limit of 10000000: use a \
             shorter --duration or a larger --dt",
        ));
    assert!(!series.exists());
}

#[test]
fn simulate_refuses_unknown_set() {
    ridepop()
        .args(["simulate", "--set", "k_q=5"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("k_q").and(predicate::str::contains("k_s")));
}

/// `--set` overrides that would be silently lost are refused: a parameter set twice (the
/// last would win), two pairs in one flag, and a nonlinear stiffness on the linear model.
#[test]
fn set_overrides_that_would_be_lost_are_refused() {
    for (args, needle) in [
        (
            &["simulate", "--set", "k_s=1e4", "--set", "k_s=2e4"][..],
            "k_s is given twice",
        ),
        (
            &["simulate", "--set", "k_s=1e4,c_s=700"][..],
            "one NAME=VALUE per --set",
        ),
        (
            &["simulate", "--linear", "--set", "k_tnl=5"][..],
            "no effect on the linear model",
        ),
        (
            &["response", "--linear", "--set", "k_snl=5"][..],
            "no effect on the linear model",
        ),
        (
            &["sweep", "--linear", "--set", "k_snl=5"][..],
            "no effect on the linear model",
        ),
    ] {
        ridepop()
            .args(args)
            .assert()
            .code(1)
            .stderr(predicate::str::contains(needle));
    }
    // And a designs column of one.
    evaluate_fails(
        "k_s,k_tnl\n23500,1000\n",
        &["--linear"],
        &["column `k_tnl`", "no effect on the linear model"],
    );
}

#[test]
fn gpu_backend_without_a_usable_adapter_exits_2_and_suggests_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n23500\n");
    ridepop()
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .args([
            "evaluate",
            "--backend",
            "gpu",
            "--duration",
            "0.5",
            "--designs",
        ])
        .arg(&designs)
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("no-such-adapter-anywhere")
                .and(predicate::str::contains("--backend cpu")),
        );
}

#[test]
fn auto_backend_falls_back_to_cpu_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n23500\n");
    ridepop()
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .args(["evaluate", "--duration", "0.5", "--designs"])
        .arg(&designs)
        .assert()
        .success()
        .stderr(predicate::str::contains("backend: CPU"));
}

#[test]
fn problem_writes_front_and_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.csv");
    ridepop()
        .args([
            "problem",
            "srn",
            "--algorithm",
            "mopso-cd",
            "--pop",
            "20",
            "--generations",
            "10",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("hypervolume").and(predicate::str::contains("IGD")));
    assert!(fs::read_to_string(&out)
        .unwrap()
        .starts_with("x1,x2,f1,f2\n"));
}

#[test]
fn optimize_writes_front_tables_and_history() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("front.csv");
    let history = dir.path().join("h.csv");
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
            "--out",
        ])
        .arg(&out)
        .arg("--history")
        .arg(&history)
        .assert()
        .success()
        .stdout(predicate::str::contains("Table 4").and(predicate::str::contains("Table 5")));
    assert!(fs::read_to_string(&out)
        .unwrap()
        .starts_with("k_s,c_s,k_c,c_c,vdv_h,a_wh,"));
    assert_eq!(fs::read_to_string(&history).unwrap().lines().count(), 1 + 3);
}

/// A run without `--out` says, after its tables, that the front was not saved and which flag
/// keeps it; with `--out` or `--quiet` it says nothing of the kind.
#[test]
fn a_front_left_unsaved_is_pointed_out() {
    let hint = "not saved: add --out FILE.csv";
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.csv");
    let problem: Vec<&str> = "problem srn --pop 12 --generations 3".split(' ').collect();
    let optimize: Vec<&str> = "optimize --backend cpu --pop 8 --generations 1 --duration 0.5"
        .split(' ')
        .collect();
    for base in [&problem[..], &optimize[..]] {
        let told = ridepop().args(base).output().unwrap();
        assert!(told.status.success());
        let err = String::from_utf8(told.stderr).unwrap();
        assert!(err.contains("the front's ") && err.contains(hint), "{err}");
        for extra in [vec!["--quiet"], vec!["--out", out.to_str().unwrap()]] {
            let quiet = ridepop().args(base).args(&extra).output().unwrap();
            assert!(quiet.status.success());
            let err = String::from_utf8(quiet.stderr).unwrap();
            assert!(!err.contains(hint), "{extra:?}: {err}");
        }
    }
}

/// The number after `label` (up to the next space) in `line`.
fn number_after(line: &str, label: &str) -> f64 {
    let at = line
        .find(label)
        .unwrap_or_else(|| panic!("no `{label}` in {line}"))
        + label.len();
    let text: String = line[at..].chars().take_while(|c| *c != ' ').collect();
    text.parse()
        .unwrap_or_else(|_| panic!("`{text}` after `{label}` in {line}"))
}

/// The line of `ridepop ARGS`'s output (stdout, then stderr) that holds `marker`.
fn output_line(args: &str, marker: &str) -> String {
    let run = ridepop().args(args.split(' ')).output().unwrap();
    assert!(run.status.success(), "{args}");
    let text = String::from_utf8(run.stdout).unwrap() + &String::from_utf8(run.stderr).unwrap();
    text.lines()
        .find(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("no `{marker}` in the output of {args}: {text}"))
        .to_string()
}

/// The summary says where a run's time went: for `optimize`, evaluation, selection, variation
/// and the rest, which add up to the run's time; for `problem`, the optimiser's selection
/// and variation, inside its elapsed time.
#[test]
fn the_summary_splits_the_run_time() {
    let line = output_line(
        "optimize --backend cpu --pop 40 --generations 3 --duration 0.5",
        "designs/s",
    );
    let whole = number_after(&line, "evaluations in ");
    let parts: Vec<f64> = ["evaluation ", "selection ", "variation ", "other "]
        .iter()
        .map(|label| number_after(&line, label))
        .collect();
    assert!(parts.iter().all(|&p| p >= 0.0), "{line}");
    // Each printed to 0.01 s.
    let sum: f64 = parts.iter().sum();
    assert!(
        (sum - whole).abs() <= 0.025,
        "{sum} against {whole}: {line}"
    );
    let line = output_line("problem dtlz2 --pop 200 --generations 20", "elapsed ");
    let (selection, variation) = (
        number_after(&line, "(selection "),
        number_after(&line, "variation "),
    );
    assert!(selection > 0.0 && variation > 0.0, "{line}");
    assert!(
        selection + variation <= number_after(&line, "elapsed "),
        "{line}"
    );
}

/// `--initial` starts a run from the designs of a CSV. On ZDT1, points of the Pareto front
/// (x1 in [0, 1], the rest 0), which nothing dominates, are all in the front a generation
/// later; a column that is no variable (here `f1`, as in a front `--out` wrote) is ignored.
/// The suspension problem's own front CSV reads back as it is.
#[test]
fn initial_designs_start_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let header: Vec<String> = (1..=30).map(|i| format!("x{i}")).collect();
    let row = |x1: &str| format!("{x1}{},9\n", ",0".repeat(29));
    let seeds = write(
        &dir,
        "seeds.csv",
        &format!(
            "{},f1\n{}{}{}",
            header.join(","),
            row("0"),
            row("0.5"),
            row("1")
        ),
    );
    let out = dir.path().join("f.csv");
    let done = ridepop()
        .args([
            "problem",
            "zdt1",
            "--pop",
            "12",
            "--generations",
            "1",
            "--initial",
        ])
        .arg(&seeds)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8(done.stderr).unwrap();
    assert!(done.status.success(), "{err}");
    assert!(
        err.contains("starting from 3 designs of") && err.contains(", and 9 drawn at random"),
        "{err}"
    );
    let front = fs::read_to_string(&out).unwrap();
    for x1 in ["0", "0.5", "1"] {
        let x = format!("{x1}{},", ",0".repeat(29));
        assert!(
            front.lines().any(|l| l.starts_with(&x)),
            "x1 = {x1} is not in\n{front}"
        );
    }
    let optimize: Vec<&str> =
        "optimize --backend cpu --pop 8 --generations 1 --duration 0.5 --quiet"
            .split(' ')
            .collect();
    let first = dir.path().join("first.csv");
    ridepop()
        .args(&optimize)
        .arg("--out")
        .arg(&first)
        .assert()
        .success();
    let members = fs::read_to_string(&first).unwrap().lines().count() - 1;
    ridepop()
        .args(&optimize)
        .arg("--initial")
        .arg(&first)
        .assert()
        .success()
        .stderr(predicate::str::contains(format!(
            "starting from {} of",
            if members == 1 {
                "1 design".to_string()
            } else {
                format!("{members} designs")
            }
        )));
}

/// Initial designs the run cannot start from are refused before a backend opens, naming the
/// file, row and column.
#[test]
fn initial_designs_are_checked_before_a_backend_opens() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str, text: &str| write(&dir, name, text).to_str().unwrap().to_string();
    let missing = file("missing.csv", "k_s,c_s,k_c\n12000,400,3000\n");
    let extra = file("extra.csv", "k_s,c_s,k_c,c_c,m_s\n12000,400,3000,200,300\n");
    let outside = file(
        "outside.csv",
        "k_s,c_s,k_c,c_c\n12000,400,3000,200\n50000,400,3000,200\n",
    );
    let many = file(
        "many.csv",
        &format!("k_s,c_s,k_c,c_c\n{}", "12000,400,3000,200\n".repeat(5)),
    );
    let cases: [(Vec<&str>, String); 5] = [
        (vec!["--initial", &missing], "no column `c_c`: the initial designs need a column for each variable (k_s, c_s, k_c, c_c)".into()),
        (vec!["--initial", &extra], "row 1, column `m_s`: a parameter, but not one of this optimisation's variables".into()),
        (vec!["--initial", &outside], "row 3, column `k_s`: 50000 is not inside the variable's bounds [11750, 35250]".into()),
        (vec!["--initial", &many, "--pop", "4"], "row 6 is one design more than the population of 4".into()),
        (vec!["--initial", &missing, "--resume", &many], "and --resume cannot be combined".into()),
    ];
    for (flags, needle) in cases {
        let mut args = vec!["optimize", "--quiet"];
        args.extend(flags);
        let (opened, text) = refusal_and_whether_a_backend_opened(&args);
        assert!(!opened, "{args:?}: a backend was opened before the check");
        assert!(text.contains(&needle), "{args:?}: {text}");
    }
    ridepop()
        .args(["optimize", "--initial", &many, "--out", &many])
        .assert()
        .failure()
        .stderr(predicate::str::contains("--out is the input file"));
}

#[test]
fn unknown_problem_is_refused_with_the_list() {
    ridepop()
        .args(["problem", "zdt9"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("zdt9").and(predicate::str::contains("bnh")));
}

#[test]
fn simulate_states_an_unstable_dt_once() {
    let out = ridepop()
        .args(["simulate", "--dt", "0.01"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.matches("unstable").count(), 1, "{err}");
    assert!(err.contains("--dt 1.0e-3"), "{err}");
}

#[test]
fn nsga3_on_dtlz2_writes_every_objective_and_names_its_directions() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.csv");
    ridepop()
        .args([
            "problem",
            "dtlz2",
            "--objectives",
            "5",
            "--algorithm",
            "nsga3",
            "--pop",
            "40",
            "--generations",
            "10",
            "--partitions",
            "3",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success()
        .stdout(
            predicate::str::contains("NSGA-III, 35 reference directions (--partitions 3)")
                .and(predicate::str::contains("| f5 |")),
        );
    let text = fs::read_to_string(&out).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let expected: Vec<String> = (1..=14)
        .map(|i| format!("x{i}"))
        .chain((1..=5).map(|k| format!("f{k}")))
        .collect();
    assert_eq!(header, expected);
}

#[test]
fn objectives_and_partitions_are_checked() {
    ridepop()
        .args(["problem", "zdt1", "--objectives", "3"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("--objectives 3").and(predicate::str::contains("dtlz")));
    ridepop()
        .args(["problem", "dtlz1", "--objectives", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("expected 2 to"));
    ridepop()
        .args([
            "problem",
            "dtlz2",
            "--algorithm",
            "nsga3",
            "--partitions",
            "0",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains("P1,P2"));
    ridepop()
        .args([
            "problem",
            "dtlz2",
            "--objectives",
            "20",
            "--algorithm",
            "nsga3",
            "--partitions",
            "30",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "--partitions 30 is not valid: expected at most 1000000 reference directions",
        ));
}

#[test]
fn a_misspelt_algorithm_in_a_config_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "c.toml", "[optimize]\nalgorithm = \"nsga-2\"\n");
    ridepop()
        .args(["optimize", "--config"])
        .arg(&cfg)
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("optimize.algorithm")
                .and(predicate::str::contains("nsga3"))
                .and(predicate::str::contains("line 2")),
        );
}

/// Runs ridepop with `args` under a time bound and expects a refusal whose stderr has every
/// needle (no hang, no abort: exit status 1, not a signal).
fn refuses(args: &[&str], needles: &[&str]) {
    let out = ridepop()
        .args(args)
        .timeout(std::time::Duration::from_secs(20))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: `{n}` not in {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn extreme_values_are_refused_quickly_not_hung_on() {
    refuses(
        &["simulate", "--set", "k_s=1e150"],
        &["k_s` = 1e150", "physical range"],
    );
    refuses(
        &["simulate", "--set", "m_c=1e-100"],
        &["m_c", "physical range"],
    );
    refuses(&["simulate", "--set", "m_c=5e-324"], &["m_c"]);
    refuses(&["response", "--set", "k_s=1e150"], &["k_s"]);
    refuses(
        &["simulate", "--dt", "1e-300"],
        &["RK4 steps per run", "--dt"],
    );
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "c.toml", "[constraints]\nmax_tyre = 1e308\n");
    refuses(
        &["simulate", "--config", cfg.to_str().unwrap()],
        &["constraints.max_tyre", "at most 10"],
    );
}

#[test]
fn huge_sizes_are_refused_before_allocating() {
    refuses(
        &["simulate", "--speed", "50:51:1e-300"],
        &["--speed", "limit"],
    );
    refuses(&["simulate", "--duration", "1e9"], &["RK4 steps per run"]);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    refuses(
        &["road", "--length", "1e12", "--out", out.to_str().unwrap()],
        &["road samples", "limit"],
    );
    refuses(
        &["problem", "zdt1", "--pop", "1000000000000"],
        &[
            "--pop",
            "expected an even number from 4 to 2000000 for NSGA-II",
        ],
    );
    refuses(
        &["bench", "--designs", "10000000000"],
        &["--designs", "designs per batch"],
    );
    // It ran the whole default bench once.
    refuses(&["bench", "--repeat", "0"], &["--repeat 0", "at least 1"]);
    // Named as `duration = -1 s`, a config's spelling, before.
    refuses(
        &["bench", "--duration", "-1"],
        &["--duration -1 is not valid", "seconds > 0"],
    );
    refuses(&["bench", "--dt", "0"], &["--dt 0 is not valid"]);
    let cfg = write(&dir, "c.toml", "[road]\ndx = 1e-12\n");
    refuses(
        &["simulate", "--config", cfg.to_str().unwrap()],
        &["road samples"],
    );
}

#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let Ok(full) = fs::File::create("/dev/full") else {
        return;
    };
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ridepop"))
        .args(["simulate", "--duration", "0.5"])
        .stdout(full)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("cannot write to standard output"),
        "{stderr}"
    );
}

/// `--out /dev/stdout` writes to whatever the shell connected standard output to: a file
/// opened for appending (`>> log.csv`) keeps what it held, and no device node is replaced.
#[cfg(target_os = "linux")]
#[test]
fn out_to_standard_output_appends_to_the_redirected_file() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n23500\n20000\n");
    let log = write(&dir, "log.csv", "kept\n");
    let appending = fs::OpenOptions::new().append(true).open(&log).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ridepop"))
        .args(["evaluate", "--backend", "cpu", "--duration", "0.05"])
        .arg("--designs")
        .arg(&designs)
        .args(["--out", "/dev/stdout"])
        .stdout(appending)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let text = fs::read_to_string(&log).unwrap();
    assert!(text.starts_with("kept\nk_s,speed_kmh,"), "{text}");
    assert_eq!(text.lines().count(), 1 + 1 + 2, "{text}");
    // Not replaced by a plain file.
    assert!(!fs::symlink_metadata("/dev/stdout").unwrap().is_file());
}

#[test]
fn silently_accepted_inputs_are_now_refused() {
    let dir = tempfile::tempdir().unwrap();
    evaluate_fails("K_S\n20000\n", &[], &["column `K_S`", "did you mean `k_s`"]);
    evaluate_fails("c_ss\n20000\n", &[], &["`c_s`"]);
    evaluate_fails("label\na\n", &[], &["no column is a parameter"]);
    refuses(&["simulate", "--speed", "80,80"], &["listed twice"]);
    refuses(&["optimize", "--max-seconds", "NaN"], &["--max-seconds"]);
    refuses(
        &["optimize", "--checkpoint-every", "0"],
        &["--checkpoint-every"],
    );
    refuses(&["response", "--fmax", "2000"], &["Nyquist"]);
    let shifted = write(&dir, "r.csv", "x,z\n1,0\n1.005,0\n1.01,0\n");
    refuses(
        &["simulate", "--road-file", shifted.to_str().unwrap()],
        &["x starts at 1 m"],
    );
    let road = write(&dir, "r2.csv", "x,z\n0,0\n0.5,0\n1,0\n");
    refuses(
        &[
            "simulate",
            "--road",
            "step",
            "--road-file",
            road.to_str().unwrap(),
        ],
        &["contradict"],
    );
    let out = dir.path().join("o.csv");
    refuses(
        &[
            "road",
            "--road-file",
            road.to_str().unwrap(),
            "--length",
            "5",
            "--out",
            out.to_str().unwrap(),
        ],
        &["longer than the road file"],
    );
}

#[test]
fn no_work_is_lost_to_a_bad_output_path() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n23500\n");
    // Refused before the run, not after it.
    refuses(
        &[
            "evaluate",
            "--designs",
            designs.to_str().unwrap(),
            "--out",
            designs.to_str().unwrap(),
        ],
        &["input file"],
    );
    refuses(
        &["optimize", "--out", "/no/such/folder/f.csv"],
        &["--out", "does not exist"],
    );
    refuses(
        &["optimize", "--plot", dir.path().to_str().unwrap()],
        &["--plot", "folder"],
    );
    // A bound box with an unsimulatable corner is refused before generation 0.
    let cfg = write(
        &dir,
        "c.toml",
        "[optimize]\nupper = [35250.0, 1050.0, 20000.0, 3350.0]\n",
    );
    refuses(
        &[
            "optimize",
            "--config",
            cfg.to_str().unwrap(),
            "--pop",
            "8",
            "--generations",
            "2",
        ],
        &["optimize.lower/upper", "c_c = 3350", "stable only below"],
    );
    // A dt too large for the box is refused with one step that suits the whole box: the
    // least stable of its corners and samples decides it, so the suggestion runs.
    let args = [
        "optimize",
        "--pop",
        "8",
        "--generations",
        "1",
        "--duration",
        "0.2",
    ];
    let out = ridepop()
        .args(args)
        .args(["--dt", "0.01", "--quiet"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let suggested = stderr
        .split("use --dt ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or_else(|| panic!("no suggested dt in {stderr}"));
    let elsewhere = tempfile::tempdir().unwrap();
    ridepop()
        .args(args)
        .args(["--dt", suggested, "--quiet", "--out"])
        .arg(elsewhere.path().join("suggested.csv"))
        .assert()
        .success();
    // A variable or an objective listed twice.
    for (body, needles) in [
        (
            "variables = [\"k_s\", \"c_s\", \"k_s\"]\nlower = [1e4, 400, 1e4]\nupper = [3e4, 900, 3e4]\n",
            ["optimize.variables", "k_s is listed twice"],
        ),
        (
            "objectives = [\"a_wh\", \"vdv_h\", \"a_wh\"]\n",
            ["optimize.objectives", "a_wh is listed twice"],
        ),
        // A variable the linear model sets to 0 would vary nothing.
        (
            "variables = [\"k_s\", \"k_snl\"]\nlower = [1e4, 1e5]\nupper = [3e4, 1e7]\n[simulation]\nlinear = true\n",
            ["optimize.variables", "k_snl cannot vary"],
        ),
    ] {
        fs::write(&cfg, format!("[optimize]\n{body}")).unwrap();
        refuses(
            &["optimize", "--config", cfg.to_str().unwrap()],
            &needles,
        );
    }
    // Nothing but the input is left behind by the refusals.
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn flags_the_algorithm_ignores_are_noted() {
    ridepop()
        .args(["problem", "zdt1", "--pop", "8", "--generations", "2"])
        .args(["--partitions", "4", "--archive", "50", "--inertia", "0.3"])
        .assert()
        .success()
        .stderr(
            predicate::str::contains("note: --partitions applies to NSGA-III only")
                .and(predicate::str::contains(
                    "note: --archive applies to MOPSO-CD only",
                ))
                .and(predicate::str::contains(
                    "note: --inertia applies to MOPSO-CD only",
                )),
        );
    ridepop()
        .args(["problem", "zdt1", "--pop", "8", "--generations", "2"])
        .args([
            "--algorithm",
            "mopso-cd",
            "--archive",
            "50",
            "--inertia",
            "0.3",
        ])
        .assert()
        .success()
        .stderr(predicate::str::contains("note:").not());
    ridepop()
        .args([
            "problem",
            "dtlz2",
            "--objectives",
            "3",
            "--algorithm",
            "nsga3",
        ])
        .args(["--partitions", "12", "--pop", "8", "--generations", "2"])
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "note: --pop 8 is smaller than the 91 reference directions",
        ));
    // Neither the flag nor a config set the directions: the note names the default, not a
    // key the user never wrote.
    ridepop()
        .args(["problem", "dtlz2", "--objectives", "10", "--algorithm"])
        .args(["nsga3", "--pop", "4", "--generations", "1"])
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "note: --pop 4 is smaller than the 10 reference directions of the default \
             partitions (1)",
        ));
}

/// The config's `optimize.partitions` sets NSGA-III's directions as `--partitions` does (the
/// flag wins over it), and a bad value is named by its key and line, or as the flag.
#[test]
fn nsga3_directions_come_from_the_flag_or_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let front = |args: &[&str]| {
        let out = dir.path().join("front.csv");
        ridepop()
            .args(["optimize", "--backend", "cpu", "--algorithm", "nsga3"])
            .args([
                "--pop",
                "20",
                "--generations",
                "2",
                "--duration",
                "0.1",
                "--quiet",
            ])
            .args(args)
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        fs::read_to_string(&out).unwrap()
    };
    let two = write(&dir, "two.toml", "[optimize]\npartitions = [2, 1]\n");
    let two = two.to_str().unwrap();
    let from_flag = front(&["--partitions", "2,1"]);
    assert_eq!(front(&["--config", two]), from_flag);
    assert_ne!(front(&[]), from_flag, "the default directions differ");
    let one = write(&dir, "one.toml", "[optimize]\npartitions = 1\n");
    assert_eq!(
        front(&["--config", one.to_str().unwrap(), "--partitions", "2,1"]),
        from_flag
    );
    let refused = |toml: &str, needle: &str| {
        let cfg = write(
            &dir,
            "bad.toml",
            &format!("[optimize]\nalgorithm = \"nsga3\"\n{toml}\n"),
        );
        ridepop()
            .args(["optimize", "--quiet", "--config"])
            .arg(&cfg)
            .assert()
            .failure()
            .stderr(predicate::str::contains(needle));
    };
    refused(
        "partitions = 0",
        "line 3: `optimize.partitions` = 0: invalid value: integer `0`, expected P or [P1, P2], \
         integers >= 1",
    );
    refused(
        "partitions = [0, 2]",
        "`optimize.partitions` = [0, 2]: invalid value: integer `0`, expected P or [P1, P2]",
    );
    refused(
        "partitions = [1, 2, 3]",
        "invalid length 3, expected P or [P1, P2]",
    );
    refused(
        "partitions = \"4\"",
        "invalid type: string \"4\", expected P or [P1, P2]",
    );
    refused(
        "partitions = 30",
        "bad.toml: config key `optimize.partitions` = 30 is not valid: expected at most 1000000 \
         reference directions, and in 7 objectives it gives 1947792",
    );
}

/// `--inertia` and the config's `optimize.inertia` reach the swarm: the published 0.4 is the
/// default, bit for bit, and another weight moves the particles differently.
#[test]
fn the_inertia_weight_reaches_the_swarm_from_the_flag_and_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let front = |args: &[&str]| {
        let out = dir.path().join("front.csv");
        ridepop()
            .args(args)
            .args(["--algorithm", "mopso-cd", "--seed", "7", "--quiet"])
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        fs::read_to_string(&out).unwrap()
    };
    let tnk = ["problem", "tnk", "--pop", "20", "--generations", "10"];
    let default = front(&tnk);
    assert_eq!(front(&[&tnk[..], &["--inertia", "0.4"]].concat()), default);
    assert_ne!(front(&[&tnk[..], &["--inertia", "0.3"]].concat()), default);
    let cfg = write(&dir, "w.toml", "[optimize]\ninertia = 0.3\n");
    let optimize: Vec<&str> = "optimize --backend cpu --pop 4 --generations 2 --duration 0.1"
        .split(' ')
        .collect();
    let from_flag = front(&[&optimize[..], &["--inertia", "0.3"]].concat());
    let from_config = front(&[&optimize[..], &["--config", cfg.to_str().unwrap()]].concat());
    assert_eq!(from_config, from_flag);
    assert_ne!(front(&optimize), from_flag);
    // The run says which weight it used: `problem` in its summary, `optimize` in its banner.
    ridepop()
        .args(tnk)
        .args([
            "--algorithm",
            "mopso-cd",
            "--inertia",
            "0.3",
            "--archive",
            "50",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains(
            "TNK with MOPSO-CD, archive 50, inertia 0.3, pop 20",
        ));
    ridepop()
        .args(&optimize)
        .args(["--algorithm", "mopso-cd", "--config", cfg.to_str().unwrap()])
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "with MOPSO-CD, archive 100, inertia 0.3: pop 4",
        ));
}

#[test]
fn a_checkpoint_resumes_only_on_the_problem_it_was_saved_on() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("ck.json");
    let optimize = |extra: &[&str]| {
        let mut c = ridepop();
        c.current_dir(dir.path())
            .args(["optimize", "--backend", "cpu"])
            .args(["--pop", "8", "--generations", "4"])
            .args(["--duration", "0.1", "--quiet", "--out", "front.csv"])
            .args(extra);
        c.assert()
    };
    optimize(&["--max-evaluations", "24", "--checkpoint", "ck.json"]).success();
    assert!(ck.exists());
    // Other scenarios, or other bounds, would mix the saved population's evaluations with
    // evaluations of another problem.
    let bounds = write(
        &dir,
        "bounds.toml",
        "[optimize]\nlower = [20000.0, 350.0, 2500.0, 131.59]\n",
    );
    for extra in [
        &["--speed", "60"][..],
        &["--road-seed", "1"],
        &["--config", bounds.to_str().unwrap()],
    ] {
        // Refused before the run's banner, not after it.
        optimize(&[&["--resume", "ck.json"], extra].concat())
            .failure()
            .stderr(
                predicate::str::contains("another definition of the problem")
                    .and(predicate::str::contains("ck.json"))
                    .and(predicate::str::contains("optimising").not()),
            );
    }
    optimize(&["--resume", "ck.json", "--seed", "2"])
        .failure()
        .stderr(
            predicate::str::contains("ck.json: the checkpoint is for nsga2 on suspension (pop 8, seed 1), not nsga2 on suspension (pop 8, seed 2)")
                .and(predicate::str::contains("optimising").not()),
        );
    // The same settings resume, to the uninterrupted run's front. Its designs/s are of the
    // evaluations since the resume (they were of all 40, over this process's time).
    optimize(&["--resume", "ck.json"])
        .success()
        .stdout(predicate::str::contains(
            "40 evaluations (16 since the resume) in",
        ));
    let resumed = fs::read(dir.path().join("front.csv")).unwrap();
    optimize(&[]).success();
    assert_eq!(resumed, fs::read(dir.path().join("front.csv")).unwrap());
}

/// A --resume file that does not exist was found missing only inside the optimiser, after
/// the run banner and the backend's start; and `--out` naming the checkpoint resumed from
/// would have overwritten it with the front's CSV.
#[test]
fn a_resume_file_is_checked_before_a_backend_opens() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.json");
    let (opened, text) =
        refusal_and_whether_a_backend_opened(&["optimize", "--resume", missing.to_str().unwrap()]);
    assert!(!opened, "a backend was opened before the check");
    assert!(
        text.contains("none.json: --resume: cannot read checkpoint")
            && text.contains("--checkpoint FILE"),
        "{text}"
    );
    let ck = write(&dir, "ck.csv", "{}");
    let ck = ck.to_str().unwrap();
    let (opened, text) =
        refusal_and_whether_a_backend_opened(&["optimize", "--resume", ck, "--out", ck]);
    assert!(!opened);
    assert!(
        text.contains("--out and --resume name the same file"),
        "{text}"
    );
    refuses(
        &["problem", "bnh", "--resume", missing.to_str().unwrap()],
        &["--resume: cannot read checkpoint"],
    );
}

/// A resumed run's --history held only the generations after the resume, so naming the
/// first run's history file again replaced generations 0 to g with g + 1 onwards. The
/// checkpoint now keeps every generation's statistics, and the resumed history is the
/// uninterrupted run's, byte for byte.
#[test]
fn a_resumed_run_writes_the_whole_history() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        ridepop()
            .current_dir(dir.path())
            .args(["problem", "bnh", "--pop", "8", "--generations", "4"])
            .args(extra)
            .assert()
            .success();
    };
    let read = |name: &str| fs::read_to_string(dir.path().join(name)).unwrap();
    run(&["--history", "whole.csv"]);
    run(&[
        "--max-evaluations",
        "24",
        "--checkpoint",
        "ck.json",
        "--history",
        "h.csv",
    ]);
    assert_eq!(read("h.csv").lines().count(), 4, "generations 0-2");
    run(&["--resume", "ck.json", "--history", "h.csv"]);
    assert_eq!(read("h.csv"), read("whole.csv"));
    // A checkpoint from before histories were kept still resumes; its history starts at
    // the resume.
    let mut old: serde_json::Value = serde_json::from_str(&read("ck.json")).unwrap();
    let saved = old.as_object_mut().unwrap().remove("history").unwrap();
    fs::write(dir.path().join("old.json"), old.to_string()).unwrap();
    run(&["--resume", "old.json", "--history", "after.csv"]);
    let after = read("after.csv");
    let rows: Vec<_> = after.lines().skip(1).map(|l| l.split(',').next()).collect();
    assert_eq!(rows, [Some("3"), Some("4")]);
    // One whose history misses a generation is refused, naming the field.
    let mut gap = old;
    let mut rows = saved.as_array().unwrap().clone();
    rows.remove(1);
    gap["history"] = serde_json::Value::Array(rows);
    fs::write(dir.path().join("gap.json"), gap.to_string()).unwrap();
    let gap = dir.path().join("gap.json");
    refuses(
        &[
            "problem",
            "bnh",
            "--pop",
            "8",
            "--generations",
            "4",
            "--resume",
            gap.to_str().unwrap(),
        ],
        &["corrupt checkpoint", "`history`", "generations 0 to 2"],
    );
}

#[test]
fn a_corrupt_checkpoint_names_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("ck.json");
    ridepop()
        .args([
            "problem",
            "bnh",
            "--pop",
            "8",
            "--generations",
            "2",
            "--checkpoint",
        ])
        .arg(&ck)
        .assert()
        .success();
    let text = fs::read_to_string(&ck).unwrap();
    // Resuming `ck` with `generations`, refused with `needles`.
    let resume = |generations: &str, needles: &[&str]| {
        let ck = ck.to_str().unwrap();
        let args = ["problem", "bnh", "--pop", "8", "--generations", generations];
        refuses(&[&args[..], &["--resume", ck]].concat(), needles);
    };
    // One population member fewer in `rank`.
    let cut = text.replacen("\"rank\":[0,", "\"rank\":[", 1);
    assert_ne!(cut, text);
    fs::write(&ck, cut).unwrap();
    resume("4", &["corrupt checkpoint", "`rank`"]);
    // Fewer generations than the checkpoint has is no damage to it; it was called corrupt.
    fs::write(&ck, &text).unwrap();
    resume("1", &["at generation 2, past --generations 1", "above 2"]);
    fs::write(&ck, &text[..text.len() / 2]).unwrap();
    resume("4", &["checkpoint"]);
}

#[test]
fn messages_name_what_is_wrong() {
    refuses(&["simulate", "--set", "k_s=abc"], &["k_s=`abc`", "N/m"]);
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "c.toml", "[health]\nb1_lower = 0\n");
    refuses(
        &["sweep", "--config", cfg.to_str().unwrap()],
        &["health.b1_lower"],
    );
    // A relative road file resolves against the config's folder.
    let sub = dir.path().join("sub");
    fs::create_dir(&sub).unwrap();
    let mut text = String::from("x,z\n");
    for i in 0..=10_000 {
        text.push_str(&format!("{},0\n", i as f64 * 0.005));
    }
    fs::write(sub.join("road.csv"), text).unwrap();
    let cfg = write(
        &dir,
        "sub/c.toml",
        "[road]\nkind = \"file\"\nfile = \"road.csv\"\n",
    );
    ridepop()
        .current_dir(std::env::temp_dir())
        .args(["simulate", "--duration", "1", "--config"])
        .arg(&cfg)
        .assert()
        .success();
}

/// A step, a bump or a road file is the same road for every seed: `sweep` no longer runs its
/// ten default seeds there (ten identical runs, and a std of 0 that looked measured), and
/// several seeds given for such a road get a note, while a random road keeps them quietly.
#[test]
fn seeds_on_a_road_without_randomness_are_not_run_ten_times_over() {
    let dir = tempfile::tempdir().unwrap();
    let seeds_per_row = |road: &str, extra: &[&str]| {
        let out = dir.path().join(format!("{road}.csv"));
        let run = ridepop()
            .args([
                "sweep",
                "--road",
                road,
                "--duration",
                "0.5",
                "--speed",
                "60,80",
            ])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(run.status.success());
        let text = fs::read_to_string(&out).unwrap();
        let mut rows = csv::Reader::from_reader(text.as_bytes());
        let column = rows.headers().unwrap().iter().position(|h| h == "n_seeds");
        let seeds: Vec<String> = rows
            .records()
            .map(|r| r.unwrap()[column.expect("an n_seeds column")].to_string())
            .collect();
        (seeds, String::from_utf8(run.stderr).unwrap())
    };
    let (seeds, stderr) = seeds_per_row("bump", &[]);
    assert_eq!(seeds, ["1", "1"]);
    assert!(!stderr.contains("note:"), "{stderr}");
    let (seeds, stderr) = seeds_per_row("iso8608", &[]);
    assert_eq!(seeds, ["10", "10"]);
    assert!(!stderr.contains("note:"), "{stderr}");
    let (seeds, stderr) = seeds_per_row("step", &["--road-seed", "0..2"]);
    assert_eq!(seeds, ["3", "3"]);
    assert!(
        stderr.contains(
            "note: the step road is the same for every road seed, so its 3 seeds give 3 \
             identical runs per design and speed"
        ),
        "{stderr}"
    );
    let designs = write(&dir, "d.csv", "k_s\n20000\n");
    for (road, noted) in [("step", true), ("paper", false)] {
        let run = ridepop()
            .args(["evaluate", "--designs"])
            .arg(&designs)
            .args(["--road", road, "--road-seed", "0,1", "--duration", "0.5"])
            .output()
            .unwrap();
        assert!(run.status.success());
        let stderr = String::from_utf8(run.stderr).unwrap();
        assert_eq!(
            stderr.contains("its 2 seeds give 2 identical runs"),
            noted,
            "{stderr}"
        );
    }
}

/// Four shards of an evaluate, merged in any order, are the single-process file byte for
/// byte; a missing, repeated, foreign or truncated part is refused by name, and rerunning
/// only the missing shard completes the set.
#[test]
fn shards_merge_into_the_single_process_output() {
    let dir = tempfile::tempdir().unwrap();
    let mut designs = String::from("k_s,c_s,label\n");
    for i in 0..11 {
        designs.push_str(&format!("{},{},d{i}\n", 12_000 + 2_000 * i, 400 + 50 * i));
    }
    let designs = write(&dir, "d.csv", &designs);
    let common = [
        "--backend",
        "cpu",
        "--duration",
        "0.3",
        "--speed",
        "60,90",
        "--road-seed",
        "0..1",
        "--quiet",
    ];
    let run = |out: &std::path::Path, shard: Option<&str>| {
        let mut c = ridepop();
        c.args(["evaluate", "--designs"])
            .arg(&designs)
            .args(common)
            .arg("--out")
            .arg(out);
        if let Some(s) = shard {
            c.args(["--shard", s]);
        }
        c.assert().success();
    };
    let full = dir.path().join("full.csv");
    run(&full, None);
    let parts: Vec<_> = (1..=4)
        .map(|k| dir.path().join(format!("p{k}.csv")))
        .collect();
    for (k, p) in parts.iter().enumerate() {
        run(p, Some(&format!("{}/4", k + 1)));
        assert!(dir
            .path()
            .join(format!("p{}.csv.manifest.json", k + 1))
            .exists());
    }
    let merged = dir.path().join("merged.csv");
    let merge = |files: &[&std::path::PathBuf]| {
        let mut c = ridepop();
        c.arg("merge");
        for f in files {
            c.arg(f);
        }
        c.arg("--out").arg(&merged);
        c.assert()
    };
    // A part must be a file with its manifest beside it: not a device or pipe.
    let mut to_device = ridepop();
    to_device
        .args(["evaluate", "--designs"])
        .arg(&designs)
        .args(common)
        .args(["--shard", "1/4", "--out", "/dev/null"]);
    to_device
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .failure()
        .stderr(predicate::str::contains("not a device or pipe"));
    merge(&[&parts[2], &parts[0], &parts[3], &parts[1]]).success();
    assert_eq!(fs::read(&full).unwrap(), fs::read(&merged).unwrap());
    fs::remove_file(&merged).unwrap();
    merge(&[&parts[0], &parts[1], &parts[3]])
        .failure()
        .stderr(predicate::str::contains("shard 3/4").and(predicate::str::contains("missing")));
    merge(&[&parts[0], &parts[0], &parts[1], &parts[2], &parts[3]])
        .failure()
        .stderr(predicate::str::contains("again"));
    // A part of another run (other speeds) is foreign.
    let other = dir.path().join("other.csv");
    ridepop()
        .args(["evaluate", "--designs"])
        .arg(&designs)
        .args([
            "--backend",
            "cpu",
            "--duration",
            "0.3",
            "--quiet",
            "--shard",
            "2/4",
            "--out",
        ])
        .arg(&other)
        .assert()
        .success();
    merge(&[&parts[0], &other, &parts[2], &parts[3]])
        .failure()
        .stderr(predicate::str::contains("other.csv").and(predicate::str::contains("another run")));
    // A truncated part is caught by its row count.
    let text = fs::read_to_string(&parts[1]).unwrap();
    fs::write(
        &parts[1],
        &text[..text.rfind('\n').unwrap()][..text.len() / 2],
    )
    .unwrap();
    merge(&[&parts[0], &parts[1], &parts[2], &parts[3]])
        .failure()
        .stderr(predicate::str::contains("p2.csv").and(predicate::str::contains("rows")));
    // A part edited with its row count kept (one digit of a metric changed) is caught by
    // the hash of its bytes.
    run(&parts[1], Some("2/4"));
    let text = fs::read_to_string(&parts[1]).unwrap();
    let at = text
        .rfind(|c: char| c.is_ascii_digit() && c != '9')
        .unwrap();
    let digit = (text.as_bytes()[at] + 1) as char;
    fs::write(
        &parts[1],
        format!("{}{digit}{}", &text[..at], &text[at + 1..]),
    )
    .unwrap();
    merge(&[&parts[0], &parts[1], &parts[2], &parts[3]])
        .failure()
        .stderr(
            predicate::str::contains("p2.csv")
                .and(predicate::str::contains("not those its manifest recorded"))
                .and(predicate::str::contains("--shard 2/4")),
        );
    assert!(!merged.exists());
    // A part whose manifest is gone (its task stopped early) is a missing shard, named.
    let manifest = dir.path().join("p2.csv.manifest.json");
    fs::rename(&manifest, dir.path().join("kept.json")).unwrap();
    merge(&[&parts[0], &parts[1], &parts[2], &parts[3]])
        .failure()
        .stderr(
            predicate::str::contains("shard 2/4")
                .and(predicate::str::contains("without a manifest"))
                .and(predicate::str::contains("--array=2")),
        );
    // Several missing shards read as runs, and the array line takes Slurm's range form.
    merge(&[&parts[0]]).failure().stderr(
        predicate::str::contains("shards 2–4 of 4").and(predicate::str::contains("--array=2-4 ")),
    );
    // Rerunning only that shard completes the set.
    run(&parts[1], Some("2/4"));
    merge(&[&parts[0], &parts[1], &parts[2], &parts[3]]).success();
    assert_eq!(fs::read(&full).unwrap(), fs::read(&merged).unwrap());
    assert!(!merged.with_extension("csv.manifest.json").exists());
}

#[test]
fn a_slurm_job_refuses_a_device_as_its_merged_output() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n23500\n");
    let work = dir.path().join("w");
    ridepop()
        .args(["slurm", "evaluate", "--shards", "2", "--workdir"])
        .arg(&work)
        .arg("--designs")
        .arg(&designs)
        .args(["--out", "/dev/null"])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "/dev/null: --out is a device or pipe",
        ));
    assert!(!work.exists(), "nothing is written before the refusal");
}

#[test]
fn a_sharded_sweep_merges_into_the_single_process_output() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s,c_s\n12000,500\n20000,700\n30000,900\n");
    let common = [
        "--backend",
        "cpu",
        "--duration",
        "0.3",
        "--speed",
        "50:90:10",
        "--road-seed",
        "0..1",
        "--quiet",
        "--format",
        "csv",
    ];
    let full = dir.path().join("full.csv");
    ridepop()
        .args(["sweep", "--designs"])
        .arg(&designs)
        .args(common)
        .arg("--out")
        .arg(&full)
        .assert()
        .success();
    let mut parts = Vec::new();
    for k in 1..=4 {
        let p = dir.path().join(format!("s{k}.csv"));
        ridepop()
            .args(["sweep", "--designs"])
            .arg(&designs)
            .args(common)
            .args(["--shard", &format!("{k}/4"), "--out"])
            .arg(&p)
            .assert()
            .success();
        parts.push(p);
    }
    let merged = dir.path().join("m.csv");
    ridepop()
        .arg("merge")
        .args(&parts)
        .arg("--out")
        .arg(&merged)
        .assert()
        .success();
    assert_eq!(fs::read(&full).unwrap(), fs::read(&merged).unwrap());
}

/// `--precision`: f32 runs on the CPU and differs from f64 only within the GPU's tolerance;
/// an explicit f64 keeps `auto` on the CPU and is refused for `gpu`.
#[test]
fn precision_picks_the_cpu_number_type() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s,c_c\n20000,300\n30000,900\n");
    let run = |extra: &[&str]| {
        let out = dir.path().join("r.csv");
        let mut c = ridepop();
        c.args(["evaluate", "--designs"])
            .arg(&designs)
            .args(["--duration", "1", "--quiet", "--out"])
            .arg(&out)
            .args(extra);
        let assert = c.assert().success();
        let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
        let text = fs::read_to_string(&out).unwrap();
        let a_wh: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(5).unwrap().parse().unwrap())
            .collect();
        (a_wh, stderr)
    };
    let (f64_rows, _) = run(&["--backend", "cpu"]);
    let (f32_rows, _) = run(&["--backend", "cpu", "--precision", "f32"]);
    for (a, b) in f32_rows.iter().zip(&f64_rows) {
        assert!(a != b && ((a - b) / b).abs() < 1e-3, "{a} vs {b}");
    }
    let (auto_rows, stderr) = run(&["--backend", "auto", "--precision", "f64"]);
    assert_eq!(auto_rows, f64_rows);
    assert!(
        stderr.contains("backend: CPU, because f64 precision"),
        "{stderr}"
    );
    ridepop()
        .args(["evaluate", "--designs"])
        .arg(&designs)
        .args(["--backend", "gpu", "--precision", "f64", "--duration", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("computes in f32"));
}

/// `bench --survival` writes one CSV row per size; `--correlation` near 1 makes the many
/// fronts of an optimiser's population (the cube gives a few), and 1 itself is refused.
#[test]
fn survival_bench_reports_the_fronts_of_its_candidates() {
    let dir = tempfile::tempdir().unwrap();
    let fronts = |correlation: &str| -> usize {
        let out = dir.path().join(format!("s{correlation}.csv"));
        ridepop()
            .args(["bench", "--survival", "2000", "--objectives", "5"])
            .args(["--correlation", correlation, "--repeat", "1", "--out"])
            .arg(&out)
            .assert()
            .success();
        let text = fs::read_to_string(&out).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("candidates,objectives,correlation,survivors,fronts,fronts_used,wall_s")
        );
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(&row[..4], &["2000", "5", correlation, "1000"]);
        row[4].parse().unwrap()
    };
    let (cube, correlated) = (fronts("0"), fronts("0.9"));
    assert!(correlated > 3 * cube, "{cube} fronts, then {correlated}");
    refuses(
        &["bench", "--survival", "100", "--correlation", "1"],
        &["--correlation 1", "[0, 1)"],
    );
}

/// Ctrl-C or SIGTERM (Slurm's time limit) in a long run: it stops after the generation in
/// progress and writes the front, the history and a checkpoint of that generation, then exits
/// with the shell's status for the signal.
#[cfg(unix)]
#[test]
fn ctrl_c_and_sigterm_stop_a_run_after_its_generation_and_keep_its_outputs() {
    stop_by_signal(libc::SIGINT, 130, "Ctrl-C");
    stop_by_signal(libc::SIGTERM, 143, "SIGTERM");
}

#[cfg(unix)]
fn stop_by_signal(signal: libc::c_int, status: i32, named: &str) {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let (front, history, checkpoint) = (
        dir.path().join("front.csv"),
        dir.path().join("history.csv"),
        dir.path().join("ck.json"),
    );
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_ridepop"))
        .args([
            "problem",
            "zdt1",
            "--pop",
            "1000",
            "--generations",
            "100000000",
        ])
        .arg("--out")
        .arg(&front)
        .arg("--history")
        .arg(&history)
        .arg("--checkpoint")
        .arg(&checkpoint)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first checkpoint (generation 10) means the handler is in place.
    let waited = std::time::Instant::now();
    while !checkpoint.exists() {
        assert!(waited.elapsed().as_secs() < 60, "no checkpoint after 60 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: signalling our own child by its pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(status),
        "{:?}: {stderr}",
        out.status.signal()
    );
    let used: usize = stderr
        .split(&format!("interrupted ({named}) after "))
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no interruption note: {stderr}"));
    assert!(stderr.contains(&format!("--resume {}", checkpoint.display())));
    assert!(fs::read_to_string(&front).unwrap().lines().count() > 1);
    let saved: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&checkpoint).unwrap()).unwrap();
    assert_eq!(
        saved["used"], used,
        "the checkpoint is of the last generation"
    );
    let last = fs::read_to_string(&history).unwrap();
    let last = last.lines().last().unwrap();
    assert_eq!(last.split(',').nth(1).unwrap(), used.to_string(), "{last}");
}

#[test]
fn devices_with_a_name_filter_that_matches_nothing_says_so() {
    // It said only "no GPU adapters found (WGPU_BACKEND=unset)", which read like no GPU.
    ridepop()
        .arg("devices")
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-name")
        .assert()
        .success()
        .stdout(predicate::str::contains(
            "WGPU_ADAPTER_NAME=no-such-adapter-name: only adapters whose name contains it",
        ));
}

#[test]
fn a_dash_output_is_standard_output_and_the_report_moves_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let out = ridepop()
        .current_dir(dir.path())
        .args(["road", "--length", "2", "--dx", "1", "--out", "-"])
        .assert()
        .success()
        .get_output()
        .clone();
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 5, "the header and 4 points: {text}");
    assert!(text.starts_with("x,z\n0,"), "{text}");
    assert!(!dir.path().join("-").exists(), "no file named `-`");
    // A sweep's markdown report would corrupt the CSV on stdout: it goes to stderr.
    let out = ridepop()
        .current_dir(dir.path())
        .args([
            "sweep",
            "--speed",
            "50,80",
            "--road-seed",
            "0",
            "--duration",
            "0.2",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            "-",
        ])
        .assert()
        .success()
        .get_output()
        .clone();
    let csv = String::from_utf8(out.stdout).unwrap();
    let widths: Vec<usize> = csv.lines().map(|l| l.split(',').count()).collect();
    assert_eq!(widths.len(), 3, "the header and two speeds: {csv}");
    assert!(widths.iter().all(|&w| w == widths[0]), "{csv}");
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("| speed_kmh |"));
    // Two outputs on standard output would interleave.
    ridepop()
        .current_dir(dir.path())
        .args([
            "optimize",
            "--pop",
            "8",
            "--generations",
            "1",
            "--duration",
            "0.2",
            "--out",
            "-",
            "--history",
            "-",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains("name the same file"));
}

#[test]
fn a_dash_input_is_standard_input() {
    let dir = tempfile::tempdir().unwrap();
    let designs = "label,k_s\na,15000\nb,25000\n";
    let file = write(&dir, "d.csv", designs);
    let args = ["--duration", "0.2", "--backend", "cpu", "--out", "-"];
    let from_file = ridepop()
        .args(["evaluate", "--designs"])
        .arg(&file)
        .args(args)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let from_stdin = ridepop()
        .args(["evaluate", "--designs", "-"])
        .args(args)
        .write_stdin(designs)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert_eq!(
        String::from_utf8(from_stdin).unwrap(),
        String::from_utf8(from_file).unwrap()
    );
    // A road profile piped in drives the run as the same file does.
    let road = ridepop()
        .args(["road", "--length", "40", "--out", "-"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let road_file = write(&dir, "road.csv", std::str::from_utf8(&road).unwrap());
    let run = |road_arg: &std::path::Path, stdin: &[u8]| {
        ridepop()
            .args([
                "simulate",
                "--speed",
                "36",
                "--duration",
                "1",
                "--road-file",
            ])
            .arg(road_arg)
            .write_stdin(stdin.to_vec())
            .assert()
            .success()
            .get_output()
            .stdout
            .clone()
    };
    assert_eq!(run(std::path::Path::new("-"), &road), run(&road_file, b""));
    // A sharded run reads its inputs in every part; two inputs cannot share stdin.
    ridepop()
        .args(["evaluate", "--designs", "-", "--shard", "1/2", "--out"])
        .arg(dir.path().join("p.csv"))
        .write_stdin(designs)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "must be files, not standard input",
        ));
    ridepop()
        .args(["evaluate", "--designs", "-", "--road-file", "-"])
        .write_stdin(designs)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "only one of them can be standard input",
        ));
}

#[test]
fn a_run_that_diverges_says_why() {
    // Class H at 1000 km/h: the road drops away faster than the wheel follows, past the point
    // where the quadratic tyre law stops pulling it back, and the state blows up.
    ridepop()
        .args([
            "simulate",
            "--class",
            "H",
            "--speed",
            "1000",
            "--duration",
            "0.5",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("NaN"))
        .stderr(
            predicate::str::contains("the run diverged").and(predicate::str::contains(
                "past k_t/k_tnl = 0.667 m, where the tyre force",
            )),
        );
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n15000\n30000\n");
    ridepop()
        .args(["evaluate", "--designs"])
        .arg(&designs)
        .args([
            "--class",
            "H",
            "--speed",
            "1000,50",
            "--duration",
            "0.5",
            "--backend",
            "cpu",
        ])
        .assert()
        .success()
        .stderr(predicate::str::contains("2 of 4 runs diverged"));
}

/// Where stderr is no terminal (a batch job's log, as here), `--log-every 0` writes one plain
/// progress line a generation, named as the banner counts them; by default a short run writes
/// none, and `--quiet` silences them.
#[test]
fn a_log_gets_plain_progress_lines_at_the_interval_asked_for() {
    let stderr = |extra: &[&str]| {
        let mut args = vec!["problem", "zdt1", "--pop", "20", "--generations", "3"];
        args.extend(extra);
        let out = ridepop().args(&args).output().unwrap();
        assert!(out.status.success(), "{args:?}");
        String::from_utf8(out.stderr).unwrap()
    };
    let every = stderr(&["--log-every", "0"]);
    let lines: Vec<&str> = every
        .lines()
        .filter(|l| l.starts_with("initial population:") || l.starts_with("generation "))
        .collect();
    assert_eq!(lines.len(), 4, "{every}");
    assert!(
        lines[0].starts_with("initial population: 20 feasible"),
        "{every}"
    );
    assert!(lines[3].starts_with("generation 3 of 3: "), "{every}");
    assert!(lines[3].ends_with(" s)"), "{every}");
    for quiet in [stderr(&[]), stderr(&["--log-every", "0", "--quiet"])] {
        assert!(!quiet.contains("generation 1 of 3"), "{quiet}");
    }
    let refused = ridepop()
        .args(["problem", "zdt1", "--log-every", "-1"])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let text = String::from_utf8(refused.stderr).unwrap();
    assert!(text.contains("expected seconds, 0 or more"), "{text}");
}

/// `evaluate` and `sweep` in a log: with `--log-every 0` a line after each part of the batch,
/// the last with every run counted; none with `--quiet`.
#[test]
fn a_batch_in_a_log_reports_the_runs_done() {
    let dir = tempfile::tempdir().unwrap();
    let designs = write(&dir, "d.csv", "k_s\n20000\n25000\n");
    let run = |command: &str, extra: &[&str]| {
        let out = ridepop()
            .arg(command)
            .arg("--designs")
            .arg(&designs)
            .args(["--backend", "cpu", "--duration", "1", "--road-seed", "0..2"])
            .arg("--out")
            .arg(dir.path().join(format!("{command}.csv")))
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{command} {extra:?}");
        String::from_utf8(out.stderr).unwrap()
    };
    let text = run("evaluate", &["--log-every", "0"]);
    assert!(
        text.contains("evaluating on cpu") && text.contains(": 6 of 6 runs (100 %), "),
        "{text}"
    );
    let text = run("sweep", &["--log-every", "0", "--speed", "60,80"]);
    assert!(
        text.contains("sweeping 2 designs × 2 speeds × 3 seeds on cpu")
            && text.contains(": 12 of 12 runs (100 %), "),
        "{text}"
    );
    let quiet = run("evaluate", &["--log-every", "0", "--quiet"]);
    assert!(!quiet.contains(" runs (100 %)"), "{quiet}");
}
