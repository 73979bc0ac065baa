//! The optimisers against known fronts and their contracts: IGD on ZDT1, seeded
//! reproducibility, feasibility of returned fronts, NaN evaluations kept out, and one backend
//! call per generation for the suspension problem.

use ridepop::error::Result;
use ridepop::optim::pareto::igd;
use ridepop::optim::{mopso, nsga2, Evaluation, Front, Problem};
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
    let mut p = SuspensionProblem::new(&cfg, scenarios, &cpu).unwrap();
    let front = nsga(&mut p, 8, 3, 1);
    assert_eq!(p.calls, 4, "initial population + 3 generations");
    assert_eq!(front.evaluations_used, 32);
    assert!(front
        .evaluations
        .iter()
        .all(|e| e.is_feasible() && e.objectives.len() == 7));
}
