//! The scalar reference simulation: one run of a batch with [`crate::model`]'s equations in
//! f64, optionally reporting every sample. It is the truth the backends are tested against,
//! and what `simulate --series` writes.

use super::Batch;
use crate::metrics::{Accumulator, Metrics, Sample};
use crate::model::{self, State, DOF};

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

/// Simulates run `(design, scenario)` of `batch` with the scalar reference equations of
/// [`model`], calling `series` for every sample if given. This is the truth the backends
/// are tested against, and what `simulate` uses.
pub fn simulate_reference(
    batch: &Batch,
    design: usize,
    scenario: usize,
    mut series: Option<&mut dyn FnMut(&SeriesRow)>,
) -> Metrics {
    let params = &batch.designs()[design];
    let road = batch.road_of(scenario);
    let adv = batch.half_step_advance(scenario);
    let dt = batch.settings().dt;
    let z_at = |m: usize| road.at_grid(m as f64 * adv);
    let mut state = State::at_rest(z_at(0));
    let mut acc = Accumulator::new(*batch.filter());
    for n in 0..batch.steps() {
        let road_now = [z_at(2 * n), z_at(2 * n + 1), z_at(2 * n + 2)];
        let (next, a) = model::rk4_step(params, &state, road_now, dt);
        let sample = Sample {
            a_h: a[7],
            a_ut: a[6],
            a_seat: a[3],
            a_s: a[1],
            susp: state.pos[1],
            tyre: state.pos[0] - road_now[0],
        };
        let a_wh = acc.push(&sample);
        if let Some(cb) = series.as_mut() {
            cb(&SeriesRow {
                t: n as f64 * dt,
                road: road_now[0],
                x: state.displacements(),
                a,
                a_wh,
            });
        }
        state = next;
    }
    acc.finish(dt, &batch.settings().limits)
}
