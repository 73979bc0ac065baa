//! Speed sweeps: every design × speed × road seed as **one** batch, reduced per design ×
//! speed to the mean and spread over road seeds of every metric, with ISO 2631-1 health
//! exposure times and the comfort label.

use crate::error::Result;
use crate::eval::{Batch, Evaluator, RunSettings, Scenario};
use crate::metrics::{m, Metrics, METRIC_COUNT, METRIC_NAMES};
use crate::model::Params;
use crate::road::RoadSpec;
use crate::studies::health::{comfort_label, exposure, Exposure, HealthBoundaries};

/// One design at one speed, over all road seeds.
#[derive(Clone, Debug)]
pub struct SweepRow {
    /// Index of the design in the sweep's input.
    pub design: usize,
    pub speed_kmh: f64,
    pub n_seeds: usize,
    /// Mean over seeds of each metric, in [`METRIC_NAMES`] order.
    pub mean: [f64; METRIC_COUNT],
    /// Sample standard deviation over seeds (0 for a single seed).
    pub std: [f64; METRIC_COUNT],
    /// Exposure times from the mean a_wh and mean vdv_h over the run's duration.
    pub exposure: Exposure,
    pub comfort: String,
}

/// What to sweep.
pub struct SweepSpec<'a> {
    pub designs: Vec<Params>,
    pub speeds_kmh: &'a [f64],
    pub road_seeds: &'a [u64],
    pub road: &'a RoadSpec,
    pub dx: f64,
    pub settings: RunSettings,
    pub health: HealthBoundaries,
}

/// Runs the whole grid in one evaluator call and reduces it.
pub fn sweep(spec: SweepSpec<'_>, evaluator: &dyn Evaluator) -> Result<Vec<SweepRow>> {
    let mut rows = Vec::new();
    sweep_into(spec, evaluator, &mut rows)?;
    Ok(rows)
}

/// [`sweep`] into `out`, which on an evaluator error partway ([`Evaluator::evaluate_into`])
/// still holds the rows of the design × speed groups whose every seed had finished.
pub fn sweep_into(
    spec: SweepSpec<'_>,
    evaluator: &dyn Evaluator,
    out: &mut Vec<SweepRow>,
) -> Result<()> {
    spec.prepare()?.run_into(evaluator, out)
}

/// A sweep whose batch is built and checked (every design accepted at this dt, the roads
/// generated), ready to run on an evaluator: a caller can refuse bad designs before it
/// opens one.
pub struct PreparedSweep<'a> {
    batch: Batch,
    n_designs: usize,
    speeds_kmh: &'a [f64],
    road_seeds: &'a [u64],
    settings: RunSettings,
    health: HealthBoundaries,
}

impl<'a> SweepSpec<'a> {
    /// Builds and checks the sweep's one batch: design × speed × seed, seeds innermost.
    pub fn prepare(self) -> Result<PreparedSweep<'a>> {
        let scenarios: Vec<Scenario> = self
            .speeds_kmh
            .iter()
            .flat_map(|&speed_kmh| {
                self.road_seeds.iter().map(move |&road_seed| Scenario {
                    speed_kmh,
                    road_seed,
                })
            })
            .collect();
        let n_designs = self.designs.len();
        let batch = Batch::new(self.designs, scenarios, self.road, self.dx, self.settings)?;
        Ok(PreparedSweep {
            batch,
            n_designs,
            speeds_kmh: self.speeds_kmh,
            road_seeds: self.road_seeds,
            settings: self.settings,
            health: self.health,
        })
    }
}

impl PreparedSweep<'_> {
    /// Runs the batch in one evaluator call and reduces it into `out`, as [`sweep_into`].
    pub fn run_into(&self, evaluator: &dyn Evaluator, out: &mut Vec<SweepRow>) -> Result<()> {
        out.clear();
        let (batch, n_designs) = (&self.batch, self.n_designs);
        let mut rows = Vec::new();
        let evaluated = evaluator.evaluate_into(batch, &mut rows);
        let per_design = batch.scenarios().len();
        let n_seeds = self.road_seeds.len();
        out.reserve(n_designs * self.speeds_kmh.len());
        for d in 0..n_designs {
            for (si, &speed_kmh) in self.speeds_kmh.iter().enumerate() {
                let start = d * per_design + si * n_seeds;
                if start + n_seeds > rows.len() {
                    // A failure partway: the groups before this one are whole.
                    return evaluated.and(Err(crate::error::Error::Invalid(
                        "the evaluator returned fewer rows than the batch has runs".into(),
                    )));
                }
                let group: &[Metrics] = &rows[start..start + n_seeds];
                let mut mean = [0.0; METRIC_COUNT];
                let mut std = [0.0; METRIC_COUNT];
                for k in 0..METRIC_NAMES.len() {
                    let vals: Vec<f64> = group.iter().map(|m| m.values[k]).collect();
                    mean[k] = vals.iter().sum::<f64>() / n_seeds as f64;
                    std[k] = if n_seeds > 1 {
                        (vals.iter().map(|v| (v - mean[k]).powi(2)).sum::<f64>()
                            / (n_seeds - 1) as f64)
                            .sqrt()
                    } else {
                        0.0
                    };
                }
                let (a_wh, vdv) = (mean[m::A_WH], mean[m::VDV_H]);
                out.push(SweepRow {
                    design: d,
                    speed_kmh,
                    n_seeds,
                    mean,
                    std,
                    exposure: exposure(a_wh, vdv, self.settings.steps_duration(), &self.health),
                    comfort: comfort_label(a_wh),
                });
            }
        }
        evaluated
    }
}

/// Column names after the design's columns (issue #5's order).
pub fn sweep_header() -> Vec<String> {
    let mut h = vec!["speed_kmh".to_string(), "n_seeds".to_string()];
    for m in METRIC_NAMES {
        h.push(format!("{m}_mean"));
        h.push(format!("{m}_std"));
    }
    h.extend(
        [
            "hgcz_b1_lower_h",
            "hgcz_b1_upper_h",
            "hgcz_b2_lower_h",
            "hgcz_b2_upper_h",
            "comfort",
        ]
        .map(String::from),
    );
    h
}

/// The cells of a row after the design's columns.
pub fn sweep_cells(r: &SweepRow) -> Vec<String> {
    let mut c = vec![format!("{}", r.speed_kmh), r.n_seeds.to_string()];
    for k in 0..METRIC_NAMES.len() {
        c.push(format!("{}", r.mean[k]));
        c.push(format!("{}", r.std[k]));
    }
    let e = r.exposure;
    c.extend([e.b1_lower_h, e.b1_upper_h, e.b2_lower_h, e.b2_upper_h].map(|v| format!("{v}")));
    c.push(r.comfort.clone());
    c
}
