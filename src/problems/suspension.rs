//! The suspension problem of SPEC §6: design variables are named parameters of a base design,
//! objectives are named metrics (all minimised), constraints are SPEC §5's. A population is
//! evaluated over every scenario in **one** backend call; a design's objective is the mean or
//! the worst over scenarios, its violation the worst.

use crate::error::{Error, Result};
use crate::eval::{Batch, Evaluator, RunSettings};
use crate::fingerprint::Fingerprint;
use crate::metrics::{metric_index, Metrics, METRIC_COUNT, METRIC_NAMES};
use crate::model::{param_index, Params, PARAM_NAMES};
use crate::optim::{Evaluation, Front, Problem};

/// How a design's objectives combine its scenarios (`scenarios.aggregate`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// The mean over scenarios (peaks, `max_*`, are still the worst).
    #[default]
    Mean,
    /// The worst scenario of every metric.
    Worst,
}

/// What the suspension problem varies, within which bounds, and what it minimises.
#[derive(Clone, Debug, PartialEq)]
pub struct SuspensionSpec {
    /// The design every variable vector starts from.
    pub base: Params,
    /// Design variables as parameter indices ([`PARAM_NAMES`]).
    pub variables: Vec<usize>,
    /// Lower and upper bound of each variable, in its parameter's unit.
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// Objectives as metric indices ([`METRIC_NAMES`]), all minimised.
    pub objectives: Vec<usize>,
    pub aggregate: Aggregate,
    /// Switch the nonlinear terms off in every design (k_tnl = k_snl = 0).
    pub linear: bool,
}

impl SuspensionSpec {
    /// SPEC §6: k_s, c_s, k_c, c_c within Table 3's bounds; the seven objectives.
    pub fn paper() -> Self {
        let index = |n: &str| param_index(n).expect("paper variables are parameters");
        let metric = |n: &str| metric_index(n).expect("paper objectives are metrics");
        Self {
            base: Params::default(),
            variables: ["k_s", "c_s", "k_c", "c_c"].map(index).to_vec(),
            lower: vec![11_750.0, 350.0, 2_500.0, 131.59],
            upper: vec![35_250.0, 1_050.0, 20_000.0, 1_649.03],
            objectives: [
                "vdv_h", "a_wh", "cf", "ar_h", "ar_ut", "rms_susp", "rms_tyre",
            ]
            .map(metric)
            .to_vec(),
            aggregate: Aggregate::Mean,
            linear: false,
        }
    }

    /// The first thing wrong with the spec, as `(field, value, what would be valid)`: one
    /// finite bound pair with lower < upper per variable, at least one variable and objective,
    /// none of them twice.
    pub fn check(&self) -> Option<(&'static str, String, String)> {
        let n = self.variables.len();
        if n == 0 {
            return Some((
                "variables",
                "[]".into(),
                "at least one parameter name".into(),
            ));
        }
        if self.objectives.is_empty() {
            return Some(("objectives", "[]".into(), "at least one metric name".into()));
        }
        // A repeated variable would be two genes setting one parameter (the last wins); a
        // repeated objective would weigh one metric twice in every dominance test.
        let lists: [(&'static str, &[usize], &[&str], &str); 2] = [
            ("variables", &self.variables, &PARAM_NAMES, "parameter"),
            ("objectives", &self.objectives, &METRIC_NAMES, "metric"),
        ];
        for (field, ids, names, what) in lists {
            let named: Vec<&str> = ids.iter().map(|&i| names[i]).collect();
            if let Some(k) = (0..ids.len()).find(|&k| ids[..k].contains(&ids[k])) {
                return Some((
                    field,
                    format!("{named:?}"),
                    format!("each {what} once ({} is listed twice)", named[k]),
                ));
            }
        }
        // On the linear model a nonlinear stiffness is 0 whatever the variable says: the
        // front would report values that never acted.
        let nonlinear = |i: &&usize| crate::model::NONLINEAR_PARAMS.contains(i);
        if let Some(&i) = self
            .variables
            .iter()
            .find(nonlinear)
            .filter(|_| self.linear)
        {
            return Some((
                "variables",
                format!("{:?}", self.variables.iter().map(|&i| PARAM_NAMES[i]).collect::<Vec<_>>()),
                format!(
                    "parameters the linear model uses: it sets k_tnl and k_snl to 0, so {} cannot vary (drop it or the linear switch)",
                    PARAM_NAMES[i]
                ),
            ));
        }
        if self.lower.len() != n || self.upper.len() != n {
            return Some((
                "lower/upper",
                format!("{} / {} values", self.lower.len(), self.upper.len()),
                format!("one bound per variable ({n})"),
            ));
        }
        for (k, &i) in self.variables.iter().enumerate() {
            let (lo, hi) = (self.lower[k], self.upper[k]);
            if !(lo < hi) || !lo.is_finite() || !hi.is_finite() {
                return Some((
                    "lower/upper",
                    format!("[{lo}, {hi}] for {}", PARAM_NAMES[i]),
                    "finite bounds with lower < upper".into(),
                ));
            }
        }
        None
    }

    /// The variables' parameter names, in the order of a variable vector.
    pub fn variable_names(&self) -> Vec<&'static str> {
        self.variables.iter().map(|&i| PARAM_NAMES[i]).collect()
    }

    /// [`Self::check`] as an error.
    fn checked(&self) -> Result<()> {
        match self.check() {
            Some((field, value, valid)) => Err(Error::Invalid(format!(
                "suspension problem: {field} = {value} is not valid: expected {valid}"
            ))),
            None => Ok(()),
        }
    }

    /// Checks the bounds box before generation 0, under `settings` (the dt and duration of
    /// the run): every corner (or, past 10 variables, 1 024 of them) and 64 seeded points
    /// inside must be designs the model accepts. The error names `optimize.lower/upper` and
    /// the design refused. Needs no backend, so a caller can refuse a bad box before opening
    /// one.
    pub fn check_bounds(&self, settings: &RunSettings) -> Result<()> {
        use rand::{Rng, SeedableRng};
        self.checked()?;
        let n = self.variables.len();
        let corners = if n <= 10 { 1usize << n } else { 1024 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut points: Vec<Vec<f64>> = (0..corners)
            .map(|c| {
                (0..n)
                    .map(|k| {
                        let upper = if n <= 10 {
                            c >> k & 1 == 1
                        } else {
                            rng.random_bool(0.5)
                        };
                        if upper {
                            self.upper[k]
                        } else {
                            self.lower[k]
                        }
                    })
                    .collect()
            })
            .collect();
        points.extend((0..64).map(|_| {
            (0..n)
                .map(|k| rng.random_range(self.lower[k]..=self.upper[k]))
                .collect()
        }));
        let describe = |x: &[f64]| -> String {
            self.variables
                .iter()
                .map(|&i| PARAM_NAMES[i])
                .zip(x)
                .map(|(name, v)| format!("{name} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        // A parameter out of its range is refused at once; for a dt too large, the least
        // stable point is named, so that the step suggested suits the whole box at once.
        let mut least_stable: Option<(f64, &Vec<f64>)> = None;
        for x in &points {
            match crate::eval::validate_design(&self.design(x), settings) {
                Ok(()) => {}
                Err(Error::UnstableDt { max_stable, .. }) => {
                    if least_stable.is_none_or(|(m, _)| max_stable < m) {
                        least_stable = Some((max_stable, x));
                    }
                }
                Err(e) => {
                    return Err(Error::Config {
                        key: "optimize.lower/upper".into(),
                        value: format!("a box containing {}", describe(x)),
                        valid: format!(
                            "bounds inside which every design can be simulated; that one is refused: {e}"
                        ),
                    })
                }
            }
        }
        match least_stable {
            Some((max_stable, x)) => Err(Error::Invalid(format!(
                "dt = {} s is too large for the bound box `optimize.lower/upper`: the least \
                 stable of its corners and sample points, {}, is stable only below {max_stable:.3e} s \
                 (use --dt {:.1e} or smaller, or narrow the box)",
                crate::error::number(settings.dt),
                describe(x),
                crate::error::suggested_dt(max_stable)
            ))),
            None => Ok(()),
        }
    }

    /// The design a variable vector describes: the base design with each variable set, and
    /// linearised when the spec asks for it.
    pub fn design(&self, x: &[f64]) -> Params {
        let mut d = self.base;
        for (k, &i) in self.variables.iter().enumerate() {
            d.set(i, x[k]);
        }
        if self.linear {
            d = d.linearised();
        }
        d
    }
}

/// `n` designs drawn uniformly inside the paper's bounds of [`SuspensionSpec::paper`]
/// (seeded ChaCha8): the benchmarks' workload.
pub fn random_designs(n: usize, seed: u64) -> Vec<Params> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let spec = SuspensionSpec::paper();
    (0..n)
        .map(|_| {
            let mut d = spec.base;
            for (k, &i) in spec.variables.iter().enumerate() {
                d.set(i, rng.random_range(spec.lower[k]..=spec.upper[k]));
            }
            d
        })
        .collect()
}

pub struct SuspensionProblem<'a> {
    evaluator: &'a dyn Evaluator,
    /// The evaluator of the generations' populations, where it is not `evaluator`: the same
    /// backend in a [`crate::eval::Stoppable`] ([`Self::stop_generations_with`]).
    generations: Option<&'a dyn Evaluator>,
    spec: SuspensionSpec,
    /// Scenarios, roads and settings, built once; each population is put into it.
    template: Batch,
    /// Backend calls made (one per population).
    pub calls: usize,
    /// Wall time spent inside those calls (s): the evaluation share of a run.
    pub eval_seconds: f64,
    /// Designs refused during the run (scored infeasible), and the first one's reason.
    pub refused: usize,
    pub first_refusal: Option<String>,
    /// Designs passed to [`Problem::evaluate`] by this process (a resumed run's earlier
    /// generations are not among them).
    pub evaluated: usize,
    /// Of those, the designs with a run that diverged (NaN metrics, scored infeasible).
    pub diverged: usize,
}

impl<'a> SuspensionProblem<'a> {
    /// The problem `spec` over the scenarios, roads and settings of `template` (whose designs
    /// are ignored).
    pub fn new(
        spec: SuspensionSpec,
        template: Batch,
        evaluator: &'a dyn Evaluator,
    ) -> Result<Self> {
        spec.checked()?;
        Ok(Self {
            evaluator,
            generations: None,
            spec,
            template,
            calls: 0,
            eval_seconds: 0.0,
            refused: 0,
            first_refusal: None,
            evaluated: 0,
            diverged: 0,
        })
    }

    /// Evaluates the generations' populations through `stoppable` (this problem's backend
    /// in a [`crate::eval::Stoppable`]), so that a stop request ends a long generation
    /// between its parts with [`crate::error::Error::Stopped`], which the optimiser treats as
    /// a failed generation: the run keeps the last finished one. The final front's metrics
    /// still go to the plain backend, never stopped.
    pub fn stop_generations_with(&mut self, stoppable: &'a dyn Evaluator) {
        self.generations = Some(stoppable);
    }

    /// How many of the designs this process evaluated had a run that diverged, for the
    /// run's report; `None` when none did.
    pub fn divergence_summary(&self) -> Option<String> {
        (self.diverged > 0).then(|| {
            format!(
                "{} of the {} evaluated had a run that diverged (NaN metrics) and scored \
                 infeasible",
                crate::error::count(self.diverged, "design"),
                self.evaluated
            )
        })
    }

    /// Whether every design this process evaluated had a run that diverged (and at least
    /// one was evaluated): then no bound or limit is to blame, but the road and speed.
    pub fn every_run_diverged(&self) -> bool {
        self.evaluated > 0 && self.diverged == self.evaluated
    }

    /// The problem's spec.
    pub fn spec(&self) -> &SuspensionSpec {
        &self.spec
    }

    /// The design a variable vector describes.
    pub fn design(&self, x: &[f64]) -> Params {
        self.spec.design(x)
    }

    pub fn variable_names(&self) -> Vec<&'static str> {
        self.spec.variable_names()
    }

    pub fn objective_names(&self) -> Vec<&'static str> {
        self.spec
            .objectives
            .iter()
            .map(|&i| METRIC_NAMES[i])
            .collect()
    }

    /// Metric rows of designs over every scenario (one backend call).
    pub fn metrics(&mut self, designs: Vec<Params>) -> Result<Vec<Metrics>> {
        self.backend_call(|p| {
            let batch = p.template.with_designs(designs)?;
            p.evaluator.evaluate(&batch)
        })
    }

    /// [`Self::metrics`] of the designs of `front` after the run that ended with it. A run
    /// whose backend failed ([`Front::backend_failed`]) does not ask it again: the CPU
    /// backend computes the same metrics (not counted in `calls`).
    pub fn front_metrics(&mut self, front: &Front, designs: Vec<Params>) -> Result<Vec<Metrics>> {
        if !front.backend_failed() {
            return self.metrics(designs);
        }
        let batch = self.template.with_designs(designs)?;
        crate::eval::cpu::CpuEvaluator::new().evaluate(&batch)
    }

    /// One backend call, counted in `calls` and timed in `eval_seconds` together with the
    /// batch's validation (part of what a generation's evaluation costs).
    fn backend_call<T>(&mut self, work: impl FnOnce(&Self) -> T) -> T {
        let started = std::time::Instant::now();
        self.calls += 1;
        let out = work(self);
        self.eval_seconds += started.elapsed().as_secs_f64();
        out
    }

    /// Mean (or worst) of the metrics of one design over the scenarios.
    pub fn aggregate(&self, rows: &[Metrics]) -> Metrics {
        let n = rows.len() as f64;
        let mut values = [0.0; METRIC_COUNT];
        for (k, v) in values.iter_mut().enumerate() {
            *v = if self.spec.aggregate == Aggregate::Worst || METRIC_NAMES[k].starts_with("max_") {
                rows.iter()
                    .map(|r| r.values[k])
                    .fold(f64::NEG_INFINITY, |a, b| {
                        if b.is_nan() {
                            f64::NAN
                        } else {
                            a.max(b)
                        }
                    })
            } else {
                rows.iter().map(|r| r.values[k]).sum::<f64>() / n
            };
        }
        let violation = rows.iter().map(|r| r.violation).fold(0.0, |a: f64, b| {
            if b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        });
        Metrics {
            values,
            violation,
            feasible: rows.iter().all(|r| r.feasible),
        }
    }
}

impl Problem for SuspensionProblem<'_> {
    fn name(&self) -> String {
        "suspension".into()
    }
    fn definition(&self) -> String {
        let SuspensionSpec {
            base,
            variables,
            lower,
            upper,
            objectives,
            aggregate,
            linear,
        } = &self.spec;
        let mut h = Fingerprint::new();
        h.f64s(&base.values).f64s(lower).f64s(upper);
        for list in [variables, objectives] {
            h.u64(list.len() as u64);
            list.iter().for_each(|&i| {
                h.u64(i as u64);
            });
        }
        h.u64(*aggregate as u64).u64(*linear as u64);
        self.template.fingerprint_runs(&mut h);
        h.hex()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.spec.lower.clone(), self.spec.upper.clone())
    }
    fn objective_count(&self) -> usize {
        self.spec.objectives.len()
    }
    /// The paper's binary encoding: 15, 10, 15 and 11 bits for k_s, c_s, k_c, c_c (one bit
    /// step per unit of range, Table 3); 20 bits for any other variable.
    fn bits(&self) -> Vec<usize> {
        self.spec
            .variables
            .iter()
            .map(|&i| match PARAM_NAMES[i] {
                "k_s" => 15,
                "c_s" => 10,
                "k_c" => 15,
                "c_c" => 11,
                _ => 20,
            })
            .collect()
    }
    /// One backend call for the population. A design the model refuses (non-physical, or
    /// unstable at this dt) is scored infeasible instead of failing the run; the count and
    /// the first reason are kept in [`SuspensionProblem::refused`].
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>> {
        use rayon::prelude::*;
        // The designs and the evaluations built in parallel: host time a GPU run waits
        // through (at pop 100 000, 15–21 ms a call on one core, 11–15 ms on this 2-core VM).
        let designs: Vec<Params> = {
            let this = &*self;
            xs.par_iter().map(|x| this.design(x)).collect()
        };
        let (rows, verdicts) = self.backend_call(|p| {
            let (batch, verdicts) = p.template.with_accepted_designs(designs);
            let evaluator = p.generations.unwrap_or(p.evaluator);
            (evaluator.evaluate(&batch), verdicts)
        });
        let rows = rows?;
        let s = self.template.scenarios().len();
        let m = self.spec.objectives.len();
        // Each accepted design's rows (they come in order), none for a refused one.
        let mut groups = rows.chunks(s);
        let per_design: Vec<Option<&[Metrics]>> = verdicts
            .iter()
            .map(|v| {
                v.is_none()
                    .then(|| groups.next().expect("one row group per accepted design"))
            })
            .collect();
        let this = &*self;
        let out = per_design
            .par_iter()
            .map(|rows| match rows {
                Some(rows) => {
                    let agg = this.aggregate(rows);
                    Evaluation::new(
                        this.spec
                            .objectives
                            .iter()
                            .map(|&k| agg.values[k])
                            .collect(),
                        agg.violation,
                    )
                }
                None => Evaluation::new(vec![f64::NAN; m], f64::INFINITY),
            })
            .collect();
        self.evaluated += xs.len();
        self.diverged += per_design
            .iter()
            .flatten()
            .filter(|rows| rows.iter().any(Metrics::diverged))
            .count();
        for reason in verdicts.into_iter().flatten() {
            self.refused += 1;
            self.first_refusal.get_or_insert_with(|| reason.to_string());
        }
        Ok(out)
    }
}
