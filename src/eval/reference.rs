//! The scalar reference simulation: one run of a batch with [`crate::equations`] in
//! f64, optionally reporting every sample. It is the truth the backends are tested against,
//! and what `simulate --series` writes.

use super::Batch;
use crate::equations::{self, Coefficients, DirectForm, RoadSource, Steps};
use crate::metrics::Metrics;
use crate::model::{State, DOF};
use crate::road::RoadProfile;

/// One sample of a time series (for `simulate --series`).
#[derive(Clone, Copy, Debug)]
pub struct SeriesRow {
    /// Time t_n (s).
    pub t: f64,
    /// Road height x_r(t_n) (m).
    pub road: f64,
    /// Absolute displacements x_us … x_h (m).
    pub x: [f64; DOF],
    /// Accelerations a_us … a_h (m/s²), the k1 stage.
    pub a: [f64; DOF],
    /// Weighted head acceleration a_wh (m/s²).
    pub a_wh: f64,
}

/// The road of one scenario as a [`RoadSource`]: the height at half step m is the profile at
/// grid position `m·advance`, interpolated (every backend samples it so).
pub struct ScenarioRoad<'a> {
    pub road: &'a RoadProfile,
    /// Grid cells per half step.
    pub advance: f64,
}

impl RoadSource<f64> for ScenarioRoad<'_> {
    fn fill(&mut self, first: usize, buf: &mut [f64]) {
        for (j, z) in buf.iter_mut().enumerate() {
            *z = self.road.at_grid((first + j) as f64 * self.advance);
        }
    }
}

/// Simulates run `(design, scenario)` of `batch` with the scalar f64 instance of
/// [`crate::equations`], calling `series` for every sample if given. This is the truth the
/// backends are tested against, and what `simulate` uses.
pub fn simulate_reference(
    batch: &Batch,
    design: usize,
    scenario: usize,
    mut series: Option<&mut dyn FnMut(&SeriesRow)>,
) -> Metrics {
    let dt = batch.settings().dt;
    let mut road = ScenarioRoad {
        road: batch.road_of(scenario),
        advance: batch.half_step_advance(scenario),
    };
    // Each chunk's rows wait here for their a_wh, which the reductions compute after the
    // chunk's RK4 steps.
    let pending = std::cell::RefCell::new(std::collections::VecDeque::<SeriesRow>::new());
    let want = series.is_some();
    let co = Coefficients::of(&batch.designs()[design]);
    let totals = equations::run(
        &co,
        &DirectForm::new(batch.filter()),
        &Steps::new(dt, &co),
        batch.steps(),
        &mut road,
        |n, state: &State, a, z| {
            if want {
                pending.borrow_mut().push_back(SeriesRow {
                    t: n as f64 * dt,
                    road: z,
                    x: state.displacements(),
                    a: *a,
                    a_wh: f64::NAN,
                });
            }
        },
        |_, a_wh| {
            let next = pending.borrow_mut().pop_front();
            if let (Some(cb), Some(mut row)) = (series.as_mut(), next) {
                row.a_wh = a_wh;
                cb(&row);
            }
        },
    );
    Metrics::from_reductions(&totals, batch.steps(), dt, &batch.settings().limits)
}
