//! The optimisers against known fronts and their contracts: IGD on ZDT1, seeded
//! reproducibility, feasibility of returned fronts, NaN evaluations kept out, and one backend
//! call per generation for the suspension problem.

use ridepop::error::Result;
use ridepop::optim::pareto::igd;
use ridepop::optim::{
    mopso, nsga2, nsga3, Algorithm, Control, Evaluation, Front, GenerationStats, Plan, Problem,
};
use ridepop::problems::TestProblem;

fn nsga(p: &mut dyn Problem, pop: usize, generations: usize, seed: u64) -> Front {
    nsga2::run(
        p,
        &nsga2::Nsga2Settings {
            pop,
            generations,
            seed,
            ..Default::default()
        },
        &Control::default(),
        |_| {},
    )
    .unwrap()
}

fn pso(p: &mut dyn Problem, pop: usize, generations: usize, seed: u64) -> Front {
    mopso::run(
        p,
        &mopso::MopsoSettings {
            pop,
            generations,
            seed,
            ..Default::default()
        },
        &Control::default(),
        |_| {},
    )
    .unwrap()
}

#[test]
fn nsga2_reaches_zdt1_front() {
    let front = nsga(&mut TestProblem::Zdt1, 100, 250, 3);
    let d = igd(&front.objectives(), &TestProblem::Zdt1.reference_front());
    assert!(d < 0.01, "IGD {d}");
}

#[test]
fn mopso_cd_reaches_zdt1_front() {
    // MOPSO-CD converges more slowly on 30-variable ZDT1 than NSGA-II (IGD 0.079 at 250
    // iterations, 0.011 at 1 000), so it gets a larger fixed budget.
    let front = pso(&mut TestProblem::Zdt1, 100, 1500, 3);
    let d = igd(&front.objectives(), &TestProblem::Zdt1.reference_front());
    assert!(d < 0.01, "IGD {d}");
}

#[test]
fn same_seed_reproduces_the_front_and_another_seed_does_not() {
    for run in [
        nsga as fn(&mut dyn Problem, usize, usize, u64) -> Front,
        pso,
    ] {
        let a = run(&mut TestProblem::Tnk, 40, 30, 9);
        let b = run(&mut TestProblem::Tnk, 40, 30, 9);
        let c = run(&mut TestProblem::Tnk, 40, 30, 10);
        assert_eq!(a.x, b.x);
        assert_ne!(a.x, c.x);
    }
}

#[test]
fn fronts_of_constrained_problems_are_feasible() {
    for p in [
        TestProblem::Constr,
        TestProblem::Tnk,
        TestProblem::Bnh,
        TestProblem::Srn,
    ] {
        for front in [
            nsga(&mut p.clone(), 60, 40, 1),
            pso(&mut p.clone(), 60, 40, 1),
        ] {
            assert!(!front.x.is_empty(), "{p:?}");
            for x in &front.x {
                let (_, g) = p.eval(x);
                assert!(g.iter().all(|v| *v <= 0.0), "{p:?}: {x:?} violates {g:?}");
            }
        }
    }
}

/// BNH, except that a band of designs "blows up" (returns NaN objectives).
struct NanBand;

impl Problem for NanBand {
    fn name(&self) -> String {
        "nan band".into()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.0, 0.0], vec![5.0, 3.0])
    }
    fn objective_count(&self) -> usize {
        2
    }
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>> {
        let mut out = TestProblem::Bnh.evaluate(xs)?;
        for (x, e) in xs.iter().zip(out.iter_mut()) {
            if x[0] < 1.0 {
                *e = Evaluation::new(vec![f64::NAN, 0.0], 0.0);
            }
        }
        Ok(out)
    }
}

#[test]
fn nan_evaluations_never_enter_the_front() {
    for front in [nsga(&mut NanBand, 40, 30, 2), pso(&mut NanBand, 40, 30, 2)] {
        assert!(!front.x.is_empty());
        for (x, e) in front.x.iter().zip(&front.evaluations) {
            assert!(x[0] >= 1.0 && e.objectives.iter().all(|v| v.is_finite()));
        }
    }
}

#[test]
fn binary_encoding_runs_on_the_paper_grid() {
    let f = nsga2::run(
        &mut TestProblem::Bnh,
        &nsga2::Nsga2Settings {
            pop: 40,
            generations: 30,
            encoding: nsga2::Encoding::Binary,
            ..Default::default()
        },
        &Control::default(),
        |_| {},
    )
    .unwrap();
    assert!(!f.x.is_empty());
}

#[test]
fn suspension_problem_makes_one_backend_call_per_generation() {
    use ridepop::eval::{cpu::CpuEvaluator, Scenario};
    use ridepop::problems::suspension::SuspensionProblem;
    let mut cfg = ridepop::config::Config::default();
    cfg.simulation.duration = 0.5;
    let cpu = CpuEvaluator::new();
    let scenarios = vec![
        Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        },
        Scenario {
            speed_kmh: 60.0,
            road_seed: 1,
        },
    ];
    let mut p = SuspensionProblem::new(
        cfg.suspension_spec().unwrap(),
        cfg.batch(Vec::new(), scenarios).unwrap(),
        &cpu,
    )
    .unwrap();
    let front = nsga(&mut p, 8, 3, 1);
    assert_eq!(p.calls, 4, "initial population + 3 generations");
    assert_eq!(front.evaluations_used, 32);
    assert!(front
        .evaluations
        .iter()
        .all(|e| e.is_feasible() && e.objectives.len() == 7));
}

/// Designs the model refuses (non-physical, or unstable at the run's dt) are scored
/// infeasible where they stand, counted, and the first reason kept; the designs around them
/// get exactly the evaluations they get alone.
#[test]
fn refused_designs_are_scored_infeasible_in_place() {
    use ridepop::eval::{cpu::CpuEvaluator, Scenario};
    use ridepop::problems::suspension::SuspensionProblem;
    let mut cfg = ridepop::config::Config::default();
    cfg.simulation.duration = 0.2;
    let cpu = CpuEvaluator::new();
    let scenarios = vec![Scenario {
        speed_kmh: 80.0,
        road_seed: 0,
    }];
    let problem = || {
        SuspensionProblem::new(
            cfg.suspension_spec().unwrap(),
            cfg.batch(Vec::new(), scenarios.clone()).unwrap(),
            &cpu,
        )
        .unwrap()
    };
    let good = [
        vec![20_000.0, 600.0, 5_000.0, 400.0],
        vec![30_000.0, 900.0, 15_000.0, 1_200.0],
    ];
    let xs = vec![
        good[0].clone(),
        vec![20_000.0, -1.0, 5_000.0, 400.0], // negative damping: non-physical
        good[1].clone(),
        vec![1e12, 600.0, 5_000.0, 400.0], // far too stiff for dt = 0.5 ms
    ];
    let mut p = problem();
    let evals = p.evaluate(&xs).unwrap();
    assert_eq!(evals.len(), 4);
    assert_eq!(p.refused, 2);
    assert!(p.first_refusal.is_some());
    for e in [&evals[1], &evals[3]] {
        assert!(!e.is_feasible() && e.violation == f64::INFINITY);
        assert!(e.objectives.len() == 7 && e.objectives.iter().all(|v| v.is_nan()));
    }
    let alone = problem().evaluate(&good).unwrap();
    for (e, a) in [&evals[0], &evals[2]].into_iter().zip(&alone) {
        assert!(e.is_feasible());
        assert_eq!(e.violation.to_bits(), a.violation.to_bits());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&e.objectives), bits(&a.objectives));
    }
}

/// A test problem that counts its batch evaluations, fails the call numbered `fail_at`
/// (1-based: call 1 is the initial population) as a lost GPU would, takes at least `delay`
/// a call, and keeps the rows of its first call (the starting population) in `first`.
struct Counting {
    problem: TestProblem,
    calls: usize,
    fail_at: Option<usize>,
    delay: std::time::Duration,
    first: Option<Vec<Vec<f64>>>,
}

impl Counting {
    fn new(problem: TestProblem, fail_at: Option<usize>) -> Self {
        Self {
            problem,
            calls: 0,
            fail_at,
            delay: std::time::Duration::ZERO,
            first: None,
        }
    }
}

impl Problem for Counting {
    fn name(&self) -> String {
        self.problem.name()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        Problem::bounds(&self.problem)
    }
    fn objective_count(&self) -> usize {
        self.problem.objectives()
    }
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>> {
        self.calls += 1;
        if self.fail_at == Some(self.calls) {
            return Err(ridepop::error::Error::Gpu(
                "device lost (on purpose)".into(),
            ));
        }
        std::thread::sleep(self.delay);
        self.first.get_or_insert_with(|| xs.to_vec());
        self.problem.evaluate(xs)
    }
}

/// The plan of `algorithm` (by its key) at `pop`, `generations` and `seed`, with the default
/// archive of 100, inertia, encoding, constraint handling and partitions.
fn plan(algorithm: &str, pop: usize, generations: usize, seed: u64) -> Plan {
    Plan {
        algorithm: *Algorithm::ALL
            .iter()
            .find(|a| a.key() == algorithm)
            .expect("an algorithm's name"),
        pop,
        generations,
        seed,
        archive: 100,
        inertia: mopso::MopsoSettings::default().inertia,
        encoding: Default::default(),
        constraints: Default::default(),
        partitions: None,
    }
}

/// `algorithm` on `p` (pop 20, 20 generations, seed 5) under `control`, its evaluation failing
/// at call `fail_at`: the front and the calls made.
fn run_counted(
    algorithm: &str,
    p: TestProblem,
    control: &Control,
    fail_at: Option<usize>,
) -> (Front, usize) {
    let (front, calls, _) = run_recorded(algorithm, p, control, fail_at);
    (front, calls)
}

/// [`run_counted`] with the statistics it reported, generation by generation.
fn run_recorded(
    algorithm: &str,
    p: TestProblem,
    control: &Control,
    fail_at: Option<usize>,
) -> (Front, usize, Vec<GenerationStats>) {
    let mut prob = Counting::new(p, fail_at);
    let mut stats = Vec::new();
    let front = plan(algorithm, 20, 20, 5)
        .run(&mut prob, control, |s| stats.push(s.clone()))
        .unwrap();
    (front, prob.calls, stats)
}

#[test]
fn host_time_counts_selection_and_variation_and_not_the_evaluations() {
    for algorithm in Algorithm::ALL {
        let plan = Plan {
            archive: 200,
            ..plan(algorithm.key(), 200, 10, 3)
        };
        let started = std::time::Instant::now();
        let front = plan
            .run(
                &mut Counting {
                    delay: std::time::Duration::from_millis(10),
                    ..Counting::new(TestProblem::Tnk, None)
                },
                &Control::default(),
                |_| {},
            )
            .unwrap();
        let wall = started.elapsed().as_secs_f64();
        let host = front.host;
        assert!(
            host.selection > 0.0 && host.variation > 0.0,
            "{algorithm}: {host:?}"
        );
        // 11 evaluations of at least 10 ms each lie outside both.
        assert!(
            host.selection + host.variation <= wall - 0.110,
            "{algorithm}: {host:?} in {wall} s"
        );
    }
    // A run that ends on a failed evaluation still says where its time went.
    let (failed, _) = run_counted("nsga2", TestProblem::Bnh, &Control::default(), Some(5));
    assert!(failed.failure.is_some() && failed.host.selection > 0.0);
}

/// A history's rows by bit pattern, and which were replayed from a checkpoint.
fn history_bits(stats: &[GenerationStats]) -> Vec<(Vec<u64>, bool)> {
    stats
        .iter()
        .map(|s| {
            let mut row = vec![
                s.generation as u64,
                s.evaluations as u64,
                s.feasible as u64,
                s.non_dominated as u64,
                s.min_violation.to_bits(),
                s.mean_violation.to_bits(),
                s.hypervolume.map_or(u64::MAX, f64::to_bits),
            ];
            row.extend(s.best.iter().map(|v| v.to_bits()));
            (row, s.replayed)
        })
        .collect()
}

fn bits(f: &Front) -> Vec<Vec<u64>> {
    f.x.iter()
        .map(|x| x.iter().map(|v| v.to_bits()).collect())
        .collect()
}

/// Generation `g`'s evaluation fails: the run returns generation g − 1's front with the
/// failure, and the checkpoint it writes of generation g − 1 (none was due) resumes to the
/// uninterrupted run's front, bit for bit.
fn failure_keeps_the_last_generation(algorithm: &str, p: TestProblem, g: usize) {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("run.json");
    let (whole, _) = run_counted(algorithm, p, &Control::default(), None);
    let (before, _) = run_counted(
        algorithm,
        p,
        &Control {
            max_evaluations: Some(20 * g),
            ..Default::default()
        },
        None,
    );
    let (cut, calls) = run_counted(
        algorithm,
        p,
        &Control {
            checkpoint: Some(ck.clone()),
            checkpoint_every: 100,
            ..Default::default()
        },
        Some(g + 1),
    );
    let failure = cut.failure.as_ref().expect("the failure is reported");
    assert_eq!((failure.generation, calls), (g, g + 1), "{algorithm}");
    assert!(failure.error.to_string().contains("device lost"));
    assert_eq!(cut.evaluations_used, 20 * g);
    assert_eq!(
        bits(&cut),
        bits(&before),
        "{algorithm}: generation {}'s front",
        g - 1
    );
    let (resumed, calls) = run_counted(
        algorithm,
        p,
        &Control {
            resume: Some(ck),
            ..Default::default()
        },
        None,
    );
    assert_eq!(
        calls,
        21 - g,
        "{algorithm}: the resumed run evaluates generations {g}-20"
    );
    assert!(resumed.failure.is_none());
    assert_eq!(bits(&resumed), bits(&whole), "{algorithm} on {p:?}");
}

#[test]
fn a_failed_evaluation_keeps_the_last_generation_and_its_checkpoint() {
    for g in [1, 7] {
        failure_keeps_the_last_generation("nsga2", TestProblem::Srn, g);
        failure_keeps_the_last_generation("mopso-cd", TestProblem::Tnk, g);
        failure_keeps_the_last_generation("nsga3", TestProblem::Constr, g);
    }
}

/// Runs to generation 10 of a 20-generation run (stopped by an evaluation budget, as a
/// killed run would be), resumes from the checkpoint, and compares with an uninterrupted run.
fn resume_matches(algorithm: &str, p: TestProblem) {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("run.json");
    let (pop, generations, seed) = (20, 20, 5);
    let run = |control: &Control| run_counted(algorithm, p, control, None);
    let tracked = |control: Control| Control {
        track_hypervolume: true,
        ..control
    };
    let (whole, _, whole_history) = run_recorded(algorithm, p, &tracked(Control::default()), None);
    let (first, _) = run(&tracked(Control {
        max_evaluations: Some(pop * 11),
        checkpoint: Some(ck.clone()),
        checkpoint_every: 3,
        ..Default::default()
    }));
    assert_eq!(
        first.evaluations_used,
        pop * 11,
        "stopped after generation 10"
    );
    let (resumed, calls, history) = run_recorded(
        algorithm,
        p,
        &tracked(Control {
            resume: Some(ck.clone()),
            ..Default::default()
        }),
        None,
    );
    assert_eq!(
        calls, 10,
        "the resumed run evaluates only generations 11-20"
    );
    // Its history is the whole run's: generations 0-10 replayed from the checkpoint.
    let expected: Vec<_> = history_bits(&whole_history)
        .into_iter()
        .map(|(row, _)| {
            let replayed = row[0] <= 10;
            (row, replayed)
        })
        .collect();
    assert_eq!(history_bits(&history), expected, "{algorithm} on {p:?}");
    assert_eq!(resumed.evaluations_used, whole.evaluations_used);
    assert_eq!(bits(&resumed), bits(&whole), "{algorithm} on {p:?}");
    // A checkpoint of another run is refused with a reason.
    let mut other = TestProblem::Bnh;
    let err = nsga2::run(
        &mut other,
        &nsga2::Nsga2Settings {
            pop,
            generations,
            seed: seed + 1,
            ..Default::default()
        },
        &Control {
            resume: Some(ck),
            ..Default::default()
        },
        |_| {},
    );
    let err = err.unwrap_err().to_string();
    // Another optimiser's checkpoint is refused by name, before its fields are read.
    let reason = if algorithm == "nsga2" {
        "resume with the same problem, algorithm, --pop and --seed".to_string()
    } else {
        format!("not nsga2: resume with --algorithm {algorithm}")
    };
    assert!(
        err.contains(&format!("the checkpoint is for {algorithm} on")),
        "{err}"
    );
    assert!(err.contains(&reason), "{err}");
}

#[test]
fn resume_from_checkpoint_is_bit_identical() {
    resume_matches("nsga2", TestProblem::Srn);
    resume_matches("mopso-cd", TestProblem::Tnk);
    resume_matches("nsga3", TestProblem::Dtlz2(3));
    resume_matches("nsga3", TestProblem::Constr);
}

/// Each algorithm with a test problem it is resumed on.
const EACH_ALGORITHM: [(&str, TestProblem); 3] = [
    ("nsga2", TestProblem::Srn),
    ("mopso-cd", TestProblem::Tnk),
    ("nsga3", TestProblem::Dtlz2(3)),
];

/// A checkpoint that the run refuses reports no generation: its statistics are replayed only
/// once every check has passed, whether the refusal is the counters' that every optimiser
/// shares (a generation past `--generations`) or one of the algorithm's own settings.
#[test]
fn a_refused_checkpoint_replays_nothing() {
    use ridepop::optim::directions::Partitions;
    for (algorithm, p) in EACH_ALGORITHM {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("run.json");
        let stop_at_10 = Control {
            max_evaluations: Some(20 * 11),
            checkpoint: Some(ck.clone()),
            checkpoint_every: 1,
            ..Default::default()
        };
        run_counted(algorithm, p, &stop_at_10, None);
        let mut other = plan(algorithm, 20, 20, 5);
        let own_reason = match algorithm {
            "nsga2" => {
                other.encoding = nsga2::Encoding::Binary;
                "the checkpoint uses the real encoding, not binary"
            }
            "nsga3" => {
                other.partitions = Some(Partitions::One(2));
                "not 2"
            }
            _ => {
                other.archive = 1;
                "at most --archive 1 members"
            }
        };
        for (plan, reason) in [
            (plan(algorithm, 20, 5, 5), "past --generations 5"),
            (other, own_reason),
        ] {
            let mut reported = 0;
            let resume = Control {
                resume: Some(ck.clone()),
                ..Default::default()
            };
            let err = plan
                .run(&mut Counting::new(p, None), &resume, |_| reported += 1)
                .unwrap_err()
                .to_string();
            assert!(err.contains(reason), "{algorithm}: {err}");
            assert_eq!(reported, 0, "{algorithm}: {err}");
        }
    }
}

/// A run stopped by a limit during its initial evaluation (here the evaluation budget; a
/// signal or --max-seconds acts the same) wrote no checkpoint, though `optimize` then said
/// "continue it with --resume FILE". It now checkpoints the initial population, which
/// resumes to the uninterrupted run's front.
#[test]
fn a_run_stopped_after_its_initial_population_checkpoints_it() {
    for (algorithm, p) in EACH_ALGORITHM {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("run.json");
        let (whole, _) = run_counted(algorithm, p, &Control::default(), None);
        let (first, calls) = run_counted(
            algorithm,
            p,
            &Control {
                max_evaluations: Some(20),
                checkpoint: Some(ck.clone()),
                ..Default::default()
            },
            None,
        );
        assert_eq!((first.evaluations_used, calls), (20, 1), "{algorithm}");
        assert!(
            ck.exists(),
            "{algorithm}: the initial population's checkpoint"
        );
        let (resumed, calls) = run_counted(
            algorithm,
            p,
            &Control {
                resume: Some(ck),
                ..Default::default()
            },
            None,
        );
        assert_eq!(
            calls, 20,
            "{algorithm}: the resumed run evaluates generations 1-20"
        );
        assert_eq!(bits(&resumed), bits(&whole), "{algorithm} on {p:?}");
    }
}

fn nsga3_front(p: TestProblem, pop: usize, generations: usize, seed: u64) -> Front {
    nsga3::run(
        &mut p.clone(),
        &nsga3::Nsga3Settings {
            pop,
            generations,
            seed,
            ..Default::default()
        },
        &Control::default(),
        |_| {},
    )
    .unwrap()
}

/// Deb & Jain's settings (pop 92, 12 partitions): the front lands on the analytic one.
#[test]
fn nsga3_reaches_the_dtlz_fronts() {
    for (p, generations, limit) in [
        (TestProblem::Dtlz1(3), 400, 0.03),
        (TestProblem::Dtlz2(3), 250, 0.06),
    ] {
        let front = nsga3_front(p, 92, generations, 1);
        let d = igd(&front.objectives(), &p.reference_front());
        assert!(d < limit, "{p:?}: IGD {d}");
        // Every member is close to the analytic surface (g ≈ 0).
        for f in front.objectives() {
            let level = match p {
                TestProblem::Dtlz1(_) => f.iter().sum::<f64>() / 0.5,
                _ => f.iter().map(|v| v * v).sum::<f64>().sqrt(),
            };
            assert!((level - 1.0).abs() < 0.02, "{p:?}: {f:?}");
        }
    }
}

/// On a many-objective problem NSGA-III spreads its front over the reference directions
/// better than NSGA-II's crowding does, at the same budget.
#[test]
fn nsga3_beats_nsga2_on_dtlz2_with_five_objectives() {
    let p = TestProblem::Dtlz2(5);
    let reference = p.reference_front();
    let three = igd(&nsga3_front(p, 212, 150, 2).objectives(), &reference);
    let two = igd(&nsga(&mut p.clone(), 212, 150, 2).objectives(), &reference);
    assert!(three < two, "NSGA-III {three} vs NSGA-II {two}");
}

#[test]
fn nsga3_handles_constraints_and_returns_feasible_fronts() {
    for p in [TestProblem::Constr, TestProblem::Tnk, TestProblem::Srn] {
        let front = nsga3_front(p, 100, 100, 1);
        assert!(front.x.len() > 10, "{p:?}");
        assert!(front.evaluations.iter().all(Evaluation::is_feasible));
        let d = igd(&front.objectives(), &p.reference_front());
        let scale = match p {
            TestProblem::Srn => 100.0,
            TestProblem::Constr => 5.0,
            _ => 1.0,
        };
        assert!(d < 0.05 * scale, "{p:?}: IGD {d}");
    }
}

/// Large populations go through without quadratic memory (a 20 000-member NSGA-II
/// generation on 7 objectives, a 5 000-particle swarm with a 5 000 archive).
#[test]
fn large_populations_and_archives_run() {
    let p = TestProblem::Dtlz2(7);
    let front = nsga(&mut p.clone(), 20_000, 2, 1);
    assert!(front.x.len() > 1000);
    let swarm = mopso::run(
        &mut TestProblem::Zdt1,
        &mopso::MopsoSettings {
            pop: 5000,
            archive: 5000,
            generations: 3,
            ..Default::default()
        },
        &Control::default(),
        |_| {},
    )
    .unwrap();
    assert!(!swarm.x.is_empty() && swarm.x.len() <= 5000);
}

#[test]
fn penalty_mode_returns_only_feasible_members() {
    for p in [TestProblem::Constr, TestProblem::Srn] {
        let settings = mopso::MopsoSettings {
            pop: 60,
            generations: 40,
            constraints: ridepop::optim::ConstraintHandling::Penalty,
            ..Default::default()
        };
        let front = mopso::run(&mut p.clone(), &settings, &Control::default(), |_| {}).unwrap();
        assert!(!front.x.is_empty(), "{p:?}");
        assert!(
            front
                .x
                .iter()
                .all(|x| p.eval(x).1.iter().all(|g| *g <= 0.0)),
            "{p:?}"
        );
    }
}

#[test]
fn paper_binary_encoding_has_51_bits() {
    use ridepop::eval::{cpu::CpuEvaluator, Scenario};
    use ridepop::problems::suspension::SuspensionProblem;
    let cpu = CpuEvaluator::new();
    let cfg = ridepop::config::Config::default();
    let template = cfg
        .batch(
            Vec::new(),
            vec![Scenario {
                speed_kmh: 80.0,
                road_seed: 0,
            }],
        )
        .unwrap();
    let p = SuspensionProblem::new(cfg.suspension_spec().unwrap(), template, &cpu).unwrap();
    assert_eq!(p.bits(), vec![15, 10, 15, 11]);
}

/// Every algorithm (NSGA-II in both encodings) puts `Control::initial` in the first places
/// of its starting population and draws the rest as it does without them; points of ZDT1's
/// Pareto front (x1 in [0, 1], the rest 0), which nothing dominates, are all in the front
/// a generation later.
#[test]
fn initial_designs_start_the_run_and_the_rest_is_drawn_as_before() {
    let n = TestProblem::Zdt1.bounds().0.len();
    let optimal = |x1: f64| {
        let mut x = vec![0.0; n];
        x[0] = x1;
        x
    };
    let initial: Vec<Vec<f64>> = [0.0, 0.25, 0.5, 1.0].map(optimal).to_vec();
    let grid = 1.0 / ((1u64 << 20) - 1) as f64;
    for (algorithm, encoding, tolerance) in [
        ("nsga2", nsga2::Encoding::Real, 0.0),
        ("nsga2", nsga2::Encoding::Binary, grid / 2.0),
        ("nsga3", nsga2::Encoding::Real, 0.0),
        ("mopso-cd", nsga2::Encoding::Real, 0.0),
    ] {
        let run = |control: &Control, generations| {
            let mut p = Counting::new(TestProblem::Zdt1, None);
            let front = Plan {
                encoding,
                ..plan(algorithm, 20, generations, 9)
            }
            .run(&mut p, control, |_| {})
            .unwrap();
            (front, p.first.unwrap())
        };
        let seeded = Control {
            initial: initial.clone(),
            ..Default::default()
        };
        let (_, drawn) = run(&Control::default(), 0);
        let (front, first) = run(&seeded, 1);
        let case = format!("{algorithm} {encoding:?}");
        assert_eq!(first.len(), 20, "{case}");
        for (row, seed) in first.iter().zip(&initial) {
            let off = row
                .iter()
                .zip(seed)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(off <= tolerance, "{case}: {row:?} for {seed:?}");
        }
        assert_eq!(first[4..], drawn[4..], "{case}: the drawn places changed");
        assert_ne!(first[..4], drawn[..4], "{case}");
        for seed in &first[..4] {
            assert!(front.x.contains(seed), "{case}: {seed:?} left the front");
        }
    }
}

#[test]
fn initial_designs_a_run_cannot_start_from_are_refused() {
    let settings = nsga2::Nsga2Settings {
        pop: 4,
        generations: 1,
        ..Default::default()
    };
    let refused = |initial: Vec<Vec<f64>>, resume: Option<&str>| {
        let control = Control {
            initial,
            resume: resume.map(Into::into),
            ..Default::default()
        };
        match nsga2::run(&mut TestProblem::Bnh, &settings, &control, |_| {}) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted"),
        }
    };
    let good = vec![1.0, 1.0];
    assert!(refused(vec![good.clone(); 5], None)
        .contains("5 initial designs are more than the population of 4"));
    assert!(refused(vec![vec![1.0]], None)
        .contains("initial design 1 has 1 values where the problem has 2"));
    let e = refused(vec![good.clone(), vec![1.0, 3.5]], None);
    assert!(
        e.contains("initial design 2, variable 2: 3.5 is not inside its bounds [0, 3]"),
        "{e}"
    );
    assert!(refused(vec![vec![f64::NAN, 1.0]], None).contains("initial design 1, variable 1: NaN"));
    assert!(refused(vec![good], Some("ck.json"))
        .contains("a resumed run continues its saved population"));
}
