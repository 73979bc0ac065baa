//! Batch evaluation: the [`Batch`] of designs × scenarios every backend takes, the
//! [`Evaluator`] trait they implement (one call per batch, argmin's `bulk_cost` shape), the
//! scalar reference simulation the backends are tested against, and backend selection.

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};
use crate::metrics::{Accumulator, Limits, Metrics, Sample};
use crate::model::{self, Params, State, DOF};
use crate::road::{RoadProfile, RoadSpec};
use crate::weighting::WkFilter;
use rayon::prelude::*;
use std::sync::Arc;

/// One driving condition: a speed on one realisation of the road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scenario {
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Road realisation (ignored by deterministic roads, but still reported).
    pub road_seed: u64,
}

/// Time-integration settings shared by every run of a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSettings {
    /// RK4 step (s). Default 0.5 ms; RK4 is stable for the paper's design up to ≈ 1.1 ms.
    pub dt: f64,
    /// Simulated duration T (s); N = round(T/dt) samples.
    pub duration: f64,
    /// Constraint limits for `violation` and `feasible`.
    pub limits: Limits,
}

impl RunSettings {
    /// The duration actually simulated, N·dt (s).
    pub fn steps_duration(&self) -> f64 {
        (self.duration / self.dt).round() * self.dt
    }
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            dt: 0.5e-3,
            duration: 10.0,
            limits: Limits::default(),
        }
    }
}

/// A validated batch: every design × every scenario, the road profiles they drive on, and
/// the W_k coefficients at `fs = 1/dt`. Results come back design-major:
/// row `d·scenarios.len() + s`.
#[derive(Clone, Debug)]
pub struct Batch {
    pub designs: Vec<Params>,
    pub scenarios: Vec<Scenario>,
    /// One profile per distinct road seed, all on the same grid step; shared by batches made
    /// with [`Batch::with_designs`].
    pub roads: Arc<Vec<RoadProfile>>,
    /// For each scenario, the index of its profile in `roads`.
    pub scenario_road: Vec<usize>,
    pub settings: RunSettings,
    /// Number of samples (and RK4 steps) N = round(T/dt).
    pub steps: usize,
    pub filter: WkFilter,
}

impl Batch {
    /// Builds roads for every seed and validates everything a run could trip on: each
    /// design's parameters and RK4 stability at `dt` (errors name the design row), speeds,
    /// dt, duration and road length.
    pub fn new(
        designs: Vec<Params>,
        scenarios: Vec<Scenario>,
        road: &RoadSpec,
        dx: f64,
        settings: RunSettings,
    ) -> Result<Self> {
        let RunSettings {
            dt,
            duration,
            limits,
        } = settings;
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::Invalid(format!(
                "dt = {dt} s is not valid: expected > 0 s (default 0.0005)"
            )));
        }
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(Error::Invalid(format!(
                "duration = {duration} s is not valid: expected > 0 s"
            )));
        }
        for (name, v) in limits.constraints() {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::Invalid(format!(
                    "constraint limit {name} = {v} is not valid: expected > 0"
                )));
            }
        }
        if scenarios.is_empty() {
            return Err(Error::Invalid(
                "no scenarios: give at least one speed and one road seed".into(),
            ));
        }
        for s in &scenarios {
            if !(s.speed_kmh > 0.0 && s.speed_kmh.is_finite() && s.speed_kmh <= 1000.0) {
                return Err(Error::Invalid(format!(
                    "speed {} km/h is not valid: expected 0 < speed <= 1000 km/h",
                    s.speed_kmh
                )));
            }
        }
        let steps = (duration / dt).round() as usize;
        if steps == 0 {
            return Err(Error::Invalid(format!(
                "duration {duration} s is shorter than one step of {dt} s"
            )));
        }
        validate_designs(&designs, &settings)?;

        let max_speed = scenarios.iter().map(|s| s.speed_kmh).fold(0.0, f64::max) / 3.6;
        let needed = max_speed * steps as f64 * dt;
        let mut seeds: Vec<u64> = Vec::new();
        let mut roads = Vec::new();
        let mut scenario_road = Vec::with_capacity(scenarios.len());
        for s in &scenarios {
            // Deterministic roads are the same for every seed: build them once.
            let key = if road.is_random() { s.road_seed } else { 0 };
            let idx = match seeds.iter().position(|&k| k == key) {
                Some(i) => i,
                None => {
                    let profile = RoadProfile::generate(road, key, needed, dx)?;
                    if profile.length() < needed {
                        return Err(Error::Road(format!(
                            "the road is {:.3} m long but a run of {duration} s at {:.1} km/h drives {needed:.3} m: use a longer road file or a shorter --duration",
                            profile.length(),
                            max_speed * 3.6
                        )));
                    }
                    seeds.push(key);
                    roads.push(profile);
                    roads.len() - 1
                }
            };
            scenario_road.push(idx);
        }
        let dx_used = roads[0].dx;
        if roads.iter().any(|r| r.dx != dx_used) {
            return Err(Error::Road(
                "all road profiles of a batch must share one grid step".into(),
            ));
        }
        Ok(Self {
            designs,
            scenarios,
            roads: Arc::new(roads),
            scenario_road,
            settings,
            steps,
            filter: WkFilter::new(1.0 / dt),
        })
    }

    /// The same scenarios, roads and settings with other designs, validated like
    /// [`Batch::new`]'s: an optimiser builds its roads once, not once per generation.
    pub fn with_designs(&self, designs: Vec<Params>) -> Result<Self> {
        validate_designs(&designs, &self.settings)?;
        Ok(Self {
            designs,
            scenarios: self.scenarios.clone(),
            roads: Arc::clone(&self.roads),
            scenario_road: self.scenario_road.clone(),
            settings: self.settings,
            steps: self.steps,
            filter: self.filter,
        })
    }

    /// Number of runs (designs × scenarios).
    pub fn len(&self) -> usize {
        self.designs.len() * self.scenarios.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Road advance per half step in grid units: `v·dt / (2·dx)`. Road reads happen at half
    /// steps m = 2n, 2n+1, 2n+2, at grid position `m · half_step_advance`.
    pub fn half_step_advance(&self, scenario: usize) -> f64 {
        let road = &self.roads[self.scenario_road[scenario]];
        self.scenarios[scenario].speed_kmh / 3.6 * self.settings.dt / (2.0 * road.dx)
    }
}

/// Each design's parameters and RK4 stability at `settings.dt`; errors name the design.
fn validate_designs(designs: &[Params], settings: &RunSettings) -> Result<()> {
    let limits = settings.limits;
    designs.par_iter().enumerate().try_for_each(|(i, d)| {
        {
            d.validate()?;
            model::check_stable_dt(d, settings.dt, limits.max_tyre, limits.max_susp)
        }
        .map_err(|e| e.in_design(i))
    })
}

/// A backend that evaluates a whole batch in one call.
pub trait Evaluator: Send + Sync {
    /// A one-line description (backend and device) for logs and bench tables.
    fn describe(&self) -> String;
    /// Metric rows for every design × scenario, design-major.
    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>>;
    /// Device time of the last `evaluate` (s), where the backend can measure it.
    fn last_kernel_seconds(&self) -> Option<f64> {
        None
    }
}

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
    let params = &batch.designs[design];
    let road = &batch.roads[batch.scenario_road[scenario]];
    let adv = batch.half_step_advance(scenario);
    let dt = batch.settings.dt;
    let z_at = |m: usize| road.at_grid(m as f64 * adv);
    let mut state = State::at_rest(z_at(0));
    let mut acc = Accumulator::new(batch.filter);
    for n in 0..batch.steps {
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
    acc.finish(dt, &batch.settings.limits)
}

/// Which backend the user asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    /// The multithreaded f64 CPU backend.
    Cpu,
    /// A GPU adapter through wgpu (fails if none is usable).
    Gpu,
    /// A discrete/integrated GPU if one exists, else the CPU.
    Auto,
}

/// Makes the evaluator for `choice`. `auto` prints one line on stderr saying what it chose.
pub fn make_evaluator(choice: BackendChoice) -> Result<Box<dyn Evaluator>> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(cpu::CpuEvaluator::new())),
        BackendChoice::Gpu => Ok(Box::new(gpu::GpuEvaluator::new(true)?)),
        BackendChoice::Auto => match gpu::GpuEvaluator::new(false) {
            Ok(g) => {
                eprintln!("backend: GPU ({})", g.describe());
                Ok(Box::new(g))
            }
            Err(e) => {
                eprintln!("backend: CPU ({e})");
                Ok(Box::new(cpu::CpuEvaluator::new()))
            }
        },
    }
}
