//! Whole commands run in-process (`cli::run_with`) on a backend that fails partway, as a GPU
//! lost in a later chunk does: the runs that finished are kept, beside `--out`, and the error
//! says what was kept. The oracle is the same command on a backend that does not fail.

use ridepop::eval::cpu::CpuEvaluator;
use ridepop::eval::{Batch, Evaluator};
use ridepop::metrics::Metrics;
use std::fs;
use std::path::Path;

mod doubles;
mod in_process;
use doubles::LostAfter;
use in_process::{lines, run};

fn designs(dir: &Path) -> String {
    let path = dir.join("d.csv");
    fs::write(&path, "label,k_s\na,15000\nb,20000\nc,25000\n").unwrap();
    path.display().to_string()
}

#[test]
fn evaluate_keeps_the_finished_rows_beside_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = designs(dir.path());
    let args = [
        "evaluate",
        "--designs",
        &d,
        "--speed",
        "60,90",
        "--duration",
        "0.2",
    ];
    let (whole, out) = (dir.path().join("whole.csv"), dir.path().join("res.csv"));
    run(&args, &whole, || Box::new(CpuEvaluator::new())).unwrap();
    let err = run(&args, &out, || Box::new(LostAfter { keep: 3 })).unwrap_err();
    let said = format!("{err:#}");
    assert!(
        said.contains("failed after 3 of its 6 runs")
            && said.contains("res.partial.csv")
            && said.contains("device lost"),
        "{said}"
    );
    assert!(!out.exists(), "nothing at --out looks complete");
    // The header and the first three runs (design a at both speeds, b at the first), as the
    // whole run wrote them.
    let kept = lines(&dir.path().join("res.partial.csv"));
    assert_eq!(kept, lines(&whole)[..4]);
}

#[test]
fn sweep_keeps_the_design_speed_groups_whose_seeds_all_finished() {
    let dir = tempfile::tempdir().unwrap();
    let d = designs(dir.path());
    let args = [
        "sweep",
        "--designs",
        &d,
        "--speed",
        "50,80",
        "--road-seed",
        "0..2",
        "--duration",
        "0.2",
    ];
    let (whole, out) = (dir.path().join("whole.csv"), dir.path().join("sweep.csv"));
    run(&args, &whole, || Box::new(CpuEvaluator::new())).unwrap();
    // 3 designs × 2 speeds × 3 seeds; 8 runs finish: design a at both speeds (6 runs), then
    // two of design b's first three, which are not kept.
    let err = run(&args, &out, || Box::new(LostAfter { keep: 8 })).unwrap_err();
    assert!(format!("{err:#}").contains("device lost"), "{err:#}");
    assert!(!out.exists(), "nothing at --out looks complete");
    let kept = lines(&dir.path().join("sweep.partial.csv"));
    assert_eq!(kept, lines(&whole)[..3]);
}

/// The CPU backend, except that its call numbered `fail_at` (1-based) fails.
struct LostOnCall {
    calls: std::sync::atomic::AtomicUsize,
    fail_at: usize,
}

impl Evaluator for LostOnCall {
    fn describe(&self) -> String {
        "a device lost on one call".into()
    }
    fn evaluate(&self, batch: &Batch) -> ridepop::error::Result<Vec<Metrics>> {
        let call = 1 + self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        if call == self.fail_at {
            return Err(ridepop::error::Error::Gpu(
                "device lost (on purpose)".into(),
            ));
        }
        CpuEvaluator::new().evaluate(batch)
    }
}

#[test]
fn optimize_keeps_the_last_finished_generation_and_resumes_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str| dir.path().join(name).display().to_string();
    let (ck, history) = (file("run.json"), file("history.csv"));
    let base = ["optimize", "--pop", "8", "--duration", "0.2", "--seed", "3"];
    let with = |extra: &[&'static str]| -> Vec<String> {
        base.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let cpu = || -> Box<dyn Evaluator> { Box::new(CpuEvaluator::new()) };
    let run_words = |words: Vec<String>, out: &str, open: &dyn Fn() -> Box<dyn Evaluator>| {
        let words: Vec<&str> = words.iter().map(String::as_str).collect();
        run(&words, Path::new(out), open)
    };
    run_words(with(&["--generations", "4"]), &file("whole.csv"), &cpu).unwrap();
    run_words(with(&["--generations", "1"]), &file("one.csv"), &cpu).unwrap();
    // Calls: the initial population, generation 1, then generation 2, which fails.
    let mut words = with(&["--generations", "4", "--checkpoint-every", "100"]);
    words.extend([
        "--checkpoint".into(),
        ck.clone(),
        "--history".into(),
        history.clone(),
    ]);
    let lost = || -> Box<dyn Evaluator> {
        Box::new(LostOnCall {
            calls: Default::default(),
            fail_at: 3,
        })
    };
    let err = run_words(words, &file("cut.csv"), &lost).unwrap_err();
    let said = format!("{err:#}");
    assert!(
        said.contains("failed in generation 2")
            && said.contains("up to generation 1 (16 evaluations)")
            && said.contains(&format!("--resume {ck}"))
            && said.contains("device lost"),
        "{said}"
    );
    // The outputs of generation 1: its front as a one-generation run gives it, and its history.
    assert_eq!(
        lines(Path::new(&file("cut.csv"))),
        lines(Path::new(&file("one.csv")))
    );
    assert_eq!(
        lines(Path::new(&history)).len(),
        3,
        "header, generations 0 and 1"
    );
    // Its checkpoint (none was due) continues to the uninterrupted run's front.
    let mut words = with(&["--generations", "4"]);
    words.extend(["--resume".into(), ck]);
    run_words(words, &file("resumed.csv"), &cpu).unwrap();
    assert_eq!(
        lines(Path::new(&file("resumed.csv"))),
        lines(Path::new(&file("whole.csv")))
    );
}

/// A stop request (a signal, in `optimize`) during a generation whose batch runs in parts
/// ends it between two parts: the run returns the generation before it with the stop as
/// its failure, checkpointed, and that checkpoint resumes to the uninterrupted run's front.
/// The final front's metrics still come from the backend, which did not fail.
#[test]
fn a_stop_between_parts_of_a_generation_keeps_the_generation_before_it() {
    use ridepop::optim::{Algorithm, Control, Plan};
    use ridepop::problems::suspension::SuspensionProblem;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("run.json");
    let mut cfg = ridepop::config::Config::default();
    cfg.simulation.duration = 0.2;
    let plan = Plan {
        algorithm: Algorithm::Nsga2,
        pop: 8,
        generations: 4,
        seed: 3,
        archive: 100,
        inertia: ridepop::optim::mopso::MopsoSettings::default().inertia,
        encoding: Default::default(),
        constraints: Default::default(),
        partitions: None,
    };
    let cpu = CpuEvaluator::new();
    let problem = || {
        let template = cfg.batch(Vec::new(), cfg.scenario_list()).unwrap();
        SuspensionProblem::new(cfg.suspension_spec().unwrap(), template, &cpu).unwrap()
    };
    let whole = plan
        .run(&mut problem(), &Control::default(), |_| {})
        .unwrap();
    // Parts of three designs (three per generation); the stop is asked for once the
    // seventh part has run: the first of generation 2, which then ends there.
    let parts = AtomicUsize::new(0);
    let counting = Counting(&cpu, &parts);
    let asked = || parts.load(Ordering::SeqCst) >= 7;
    let per_design = 400;
    let stoppable = ridepop::eval::Stoppable::with_part_steps(&counting, &asked, 3 * per_design);
    let mut cut_problem = problem();
    cut_problem.stop_generations_with(&stoppable);
    let control = Control {
        checkpoint: Some(ck.clone()),
        checkpoint_every: 100,
        ..Default::default()
    };
    let cut = plan.run(&mut cut_problem, &control, |_| {}).unwrap();
    let failure = cut.failure.as_ref().expect("the stop ends the run");
    assert!(matches!(*failure.error, ridepop::error::Error::Stopped));
    assert_eq!((failure.generation, cut.evaluations_used), (2, 16));
    assert!(!cut.backend_failed(), "a stop is no failure of the backend");
    let resumed = plan
        .run(
            &mut problem(),
            &Control {
                resume: Some(ck),
                ..Default::default()
            },
            |_| {},
        )
        .unwrap();
    assert_eq!(resumed.x, whole.x);
}

/// An evaluator that counts its calls.
struct Counting<'a>(&'a dyn Evaluator, &'a std::sync::atomic::AtomicUsize);

impl Evaluator for Counting<'_> {
    fn describe(&self) -> String {
        self.0.describe()
    }
    fn evaluate(&self, batch: &Batch) -> ridepop::error::Result<Vec<Metrics>> {
        self.1.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        self.0.evaluate(batch)
    }
}
