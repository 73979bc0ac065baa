//! The scalar reference simulation: one run of a batch with [`crate::equations`] in
//! f64, optionally reporting every sample. It is the truth the backends are tested against,
//! and what `simulate --series` writes. [`divergence`] replays a run whose metrics are not
//! finite and says how it got there.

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

/// How a run whose metrics are not finite got there, from the reference simulation
/// ([`divergence`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence {
    /// When the state stopped being finite (s), if it did.
    pub blown_at: Option<f64>,
    /// When the wheel first rose more than `tyre_turn` above the road, and how far (s, m).
    pub lifted: Option<(f64, f64)>,
    /// k_t/k_tnl (m): beyond this extension SPEC §1's tyre force −k_t·d + k_tnl·d² stops
    /// pulling the wheel back.
    pub tyre_turn: f64,
    /// The largest suspension deflection |x_s − x_us| while the state was finite (m).
    pub widest_susp: f64,
    /// The run's step (s).
    pub dt: f64,
}

/// Runs `(design, scenario)` of `batch` again on the reference and says how it diverged.
pub fn divergence(batch: &Batch, design: usize, scenario: usize) -> Divergence {
    let mut seen = Divergence::watching(&batch.designs()[design], batch.settings().dt);
    simulate_reference(batch, design, scenario, Some(&mut |row| seen.see(row)));
    seen
}

impl Divergence {
    /// Nothing seen yet of a run of `design` at step `dt` (s); [`Self::see`] takes its
    /// samples in order (a caller that has the series already needs no second run).
    pub fn watching(design: &crate::model::Params, dt: f64) -> Self {
        Self {
            blown_at: None,
            lifted: None,
            tyre_turn: design.get(crate::model::p::K_T) / design.get(crate::model::p::K_TNL),
            widest_susp: 0.0,
            dt,
        }
    }

    /// Takes the next sample of the run.
    pub fn see(&mut self, row: &SeriesRow) {
        if self.blown_at.is_some() {
            return;
        }
        if row.x.iter().any(|v| !v.is_finite()) {
            self.blown_at = Some(row.t);
            return;
        }
        let tyre = row.x[0] - row.road;
        if self.lifted.is_none() && tyre > self.tyre_turn {
            self.lifted = Some((row.t, tyre));
        }
        self.widest_susp = self.widest_susp.max((row.x[1] - row.x[0]).abs());
    }
}

impl std::fmt::Display for Divergence {
    /// What happened and what would keep the model in range, in one paragraph.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let end = match self.blown_at {
            Some(t) => format!("its state stopped being finite at t = {t} s"),
            None => "its metrics are not finite".into(),
        };
        match self.lifted {
            Some((t, tyre)) => write!(
                f,
                "the run diverged: at t = {t} s the wheel was {tyre:.3} m above the road, past \
                 k_t/k_tnl = {:.3} m, where the tyre force −k_t·d + k_tnl·d² stops pulling it \
                 back (the model has no lift-off), and {end}. This road and speed take the \
                 model outside the range of its tyre law: a smoother road or a lower speed \
                 stays inside it",
                self.tyre_turn
            ),
            None => write!(
                f,
                "the run diverged: {end}, with suspension deflections up to {:.3} m. The cubic \
                 suspension spring stiffens at large deflections, which can make dt = {} s \
                 unstable although the design is stable at rest: try a smaller --dt",
                self.widest_susp, self.dt
            ),
        }
    }
}
