//! The suspension problem of SPEC §6: design variables are named parameters of a base design,
//! objectives are named metrics (all minimised), constraints are SPEC §5's. A population is
//! evaluated over every scenario in **one** backend call; a design's objective is the mean or
//! the worst over scenarios, its violation the worst.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::{Batch, Evaluator, Scenario};
use crate::metrics::{Metrics, METRIC_NAMES};
use crate::model::{param_index, Params, PARAM_NAMES};
use crate::optim::{Evaluation, Problem};

pub struct SuspensionProblem<'a> {
    evaluator: &'a dyn Evaluator,
    base: Params,
    variables: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    objectives: Vec<usize>,
    worst_case: bool,
    /// Scenarios, roads and settings, built once; each population is put into it.
    template: Batch,
    cfg: Config,
    /// Backend calls made (one per population).
    pub calls: usize,
}

impl<'a> SuspensionProblem<'a> {
    pub fn new(
        cfg: &Config,
        scenarios: Vec<Scenario>,
        evaluator: &'a dyn Evaluator,
    ) -> Result<Self> {
        let o = &cfg.optimize;
        let bad = |key: &str, v: String, valid: &str| Error::Config {
            key: key.into(),
            value: v,
            valid: valid.into(),
        };
        let variables = o
            .variables
            .iter()
            .map(|n| {
                param_index(n).ok_or_else(|| {
                    bad(
                        "optimize.variables",
                        n.clone(),
                        &format!("parameter names: {}", PARAM_NAMES.join(", ")),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        if variables.is_empty()
            || o.lower.len() != variables.len()
            || o.upper.len() != variables.len()
        {
            return Err(bad(
                "optimize.lower/upper",
                format!("{} / {} values", o.lower.len(), o.upper.len()),
                &format!("one bound per variable ({})", variables.len()),
            ));
        }
        for (k, name) in o.variables.iter().enumerate() {
            if !(o.lower[k] < o.upper[k]) || !o.lower[k].is_finite() || !o.upper[k].is_finite() {
                return Err(bad(
                    "optimize.lower/upper",
                    format!("[{}, {}] for {name}", o.lower[k], o.upper[k]),
                    "finite bounds with lower < upper",
                ));
            }
        }
        let objectives = o
            .objectives
            .iter()
            .map(|n| {
                METRIC_NAMES.iter().position(|m| m == n).ok_or_else(|| {
                    bad(
                        "optimize.objectives",
                        n.clone(),
                        &format!("metric names: {}", METRIC_NAMES.join(", ")),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        if objectives.is_empty() {
            return Err(bad(
                "optimize.objectives",
                "[]".into(),
                "at least one metric name",
            ));
        }
        Ok(Self {
            evaluator,
            base: cfg.base_design(),
            variables,
            lower: o.lower.clone(),
            upper: o.upper.clone(),
            objectives,
            worst_case: cfg.scenarios.aggregate == "worst",
            template: Batch::new(
                Vec::new(),
                scenarios,
                &cfg.road_spec()?,
                cfg.road.dx,
                cfg.run_settings(),
            )?,
            cfg: cfg.clone(),
            calls: 0,
        })
    }

    /// The design a variable vector describes.
    pub fn design(&self, x: &[f64]) -> Params {
        let mut d = self.base;
        for (k, &i) in self.variables.iter().enumerate() {
            d.set(i, x[k]);
        }
        if self.cfg.simulation.linear {
            d = d.linearised();
        }
        d
    }

    pub fn variable_names(&self) -> Vec<&'static str> {
        self.variables.iter().map(|&i| PARAM_NAMES[i]).collect()
    }

    pub fn objective_names(&self) -> Vec<&'static str> {
        self.objectives.iter().map(|&i| METRIC_NAMES[i]).collect()
    }

    /// Metric rows of designs over every scenario (one backend call).
    pub fn metrics(&mut self, designs: Vec<Params>) -> Result<Vec<Metrics>> {
        let batch = self.template.with_designs(designs)?;
        self.calls += 1;
        self.evaluator.evaluate(&batch)
    }

    /// Mean (or worst) of the metrics of one design over the scenarios.
    pub fn aggregate(&self, rows: &[Metrics]) -> Metrics {
        let n = rows.len() as f64;
        let mut values = [0.0; 12];
        for (k, v) in values.iter_mut().enumerate() {
            *v = if self.worst_case || METRIC_NAMES[k].starts_with("max_") {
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
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.lower.clone(), self.upper.clone())
    }
    fn objective_count(&self) -> usize {
        self.objectives.len()
    }
    /// The paper's binary encoding: 15, 10, 15 and 11 bits for k_s, c_s, k_c, c_c (one bit
    /// step per unit of range, Table 3); 20 bits for any other variable.
    fn bits(&self) -> Vec<usize> {
        self.variables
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
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>> {
        let designs: Vec<Params> = xs.iter().map(|x| self.design(x)).collect();
        let rows = self.metrics(designs)?;
        let s = self.template.scenarios.len();
        let out = rows
            .chunks(s)
            .map(|per_design| {
                let m = self.aggregate(per_design);
                Evaluation::new(
                    self.objectives.iter().map(|&k| m.values[k]).collect(),
                    m.violation,
                )
            })
            .collect();
        Ok(out)
    }
}
