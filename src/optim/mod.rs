//! Multi-objective optimisation over batch evaluation: the [`Problem`] interface (a whole
//! population per call, so one backend call per generation), the optimisers' shared result
//! and per-generation statistics, and the two algorithms.

pub mod mopso;
pub mod nsga2;
pub mod pareto;

use crate::error::Result;

/// One evaluated solution: objectives (minimised) and total constraint violation (≥ 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    pub objectives: Vec<f64>,
    /// 0 when feasible; +∞ when any objective is not finite (a blown-up run).
    pub violation: f64,
}

impl Evaluation {
    /// Builds an evaluation; a non-finite objective or violation makes it infinitely
    /// infeasible, so it can never enter a front.
    pub fn new(objectives: Vec<f64>, violation: f64) -> Self {
        let bad =
            objectives.iter().any(|v| !v.is_finite()) || !violation.is_finite() || violation < 0.0;
        Self {
            objectives,
            violation: if bad { f64::INFINITY } else { violation },
        }
    }

    pub fn is_feasible(&self) -> bool {
        self.violation == 0.0
    }
}

/// A problem evaluated a population at a time.
pub trait Problem {
    fn name(&self) -> String;
    /// Lower and upper bounds of each variable.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    fn objective_count(&self) -> usize;
    /// Evaluates every row of `xs` in one call.
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>>;
    /// Bits per variable for the binary encoding (default 20).
    fn bits(&self) -> Vec<usize> {
        vec![20; self.bounds().0.len()]
    }
}

/// Per-generation statistics for progress bars and `--history`.
#[derive(Clone, Debug)]
pub struct GenerationStats {
    pub generation: usize,
    pub evaluations: usize,
    pub feasible: usize,
    pub non_dominated: usize,
    pub min_violation: f64,
    pub mean_violation: f64,
    /// Best (smallest) value of each objective among feasible solutions so far.
    pub best: Vec<f64>,
}

impl GenerationStats {
    pub fn of(
        generation: usize,
        evaluations: usize,
        pop: &[Evaluation],
        front_len: usize,
        best: &mut Vec<f64>,
    ) -> Self {
        let finite: Vec<f64> = pop
            .iter()
            .map(|e| e.violation)
            .filter(|v| v.is_finite())
            .collect();
        for e in pop.iter().filter(|e| e.is_feasible()) {
            if best.is_empty() {
                *best = e.objectives.clone();
            }
            for (b, v) in best.iter_mut().zip(&e.objectives) {
                *b = b.min(*v);
            }
        }
        Self {
            generation,
            evaluations,
            feasible: pop.iter().filter(|e| e.is_feasible()).count(),
            non_dominated: front_len,
            min_violation: finite.iter().copied().fold(f64::INFINITY, f64::min),
            mean_violation: if finite.is_empty() {
                f64::NAN
            } else {
                finite.iter().sum::<f64>() / finite.len() as f64
            },
            best: best.clone(),
        }
    }
}

/// The final set an optimiser returns: feasible, non-dominated, finite.
#[derive(Clone, Debug, Default)]
pub struct Front {
    pub x: Vec<Vec<f64>>,
    pub evaluations: Vec<Evaluation>,
    /// Problem evaluations spent.
    pub evaluations_used: usize,
}

impl Front {
    pub fn objectives(&self) -> Vec<Vec<f64>> {
        self.evaluations
            .iter()
            .map(|e| e.objectives.clone())
            .collect()
    }
}

/// Which constraint handling MOPSO-CD uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ConstraintHandling {
    /// Feasible beats infeasible, smaller violation wins (default).
    Feasibility,
    /// The paper's penalty f_p = f + C·violation.
    Penalty,
}
