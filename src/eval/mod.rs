//! Batch evaluation: the [`Batch`] of designs × scenarios every backend takes, the
//! [`Evaluator`] trait they implement (one call per batch, argmin's `bulk_cost` shape), the
//! scalar reference simulation the backends are tested against, and backend selection.

mod batch;
pub mod cpu;
pub mod gpu;
mod reference;
mod stoppable;

pub use batch::{
    validate_design, Batch, MAX_BATCH_ROAD_SAMPLES, MAX_BATCH_RUNS, MAX_STEPS_PER_RUN,
};
pub use reference::{divergence, simulate_reference, Divergence, SeriesRow};
pub use stoppable::Stoppable;

use crate::error::Result;
use crate::metrics::{Limits, Metrics};

/// One driving condition: a speed on one realisation of the road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scenario {
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Road realisation (ignored by deterministic roads, but still reported).
    pub road_seed: u64,
}

/// The fastest speed a scenario may have (km/h).
pub const MAX_SPEED_KMH: f64 = 1000.0;

/// Whether `speed_kmh` is a speed a scenario may have: in (0, [`MAX_SPEED_KMH`]] (NaN is not).
pub fn speed_is_valid(speed_kmh: f64) -> bool {
    speed_kmh > 0.0 && speed_kmh <= MAX_SPEED_KMH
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

/// A backend that evaluates a whole batch in one call.
pub trait Evaluator: Send + Sync {
    /// A one-line description (backend and device) for logs and bench tables.
    fn describe(&self) -> String;
    /// Metric rows for every design × scenario, design-major.
    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>>;
    /// [`Self::evaluate`] into `done`, which on an error still holds the rows of the runs that
    /// had finished: the first `done.len()` runs of the batch, in its order (a GPU that fails
    /// in its seventh chunk keeps the first six). Backends that cannot fail partway keep none.
    fn evaluate_into(&self, batch: &Batch, done: &mut Vec<Metrics>) -> Result<()> {
        *done = self.evaluate(batch)?;
        Ok(())
    }
    /// Device time of the last `evaluate` (s), where the backend can measure it.
    fn last_kernel_seconds(&self) -> Option<f64> {
        None
    }
}

/// Which backend evaluates a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The multithreaded f64 CPU backend.
    Cpu,
    /// A GPU adapter through wgpu (fails if none is usable).
    Gpu,
    /// A discrete/integrated GPU if one exists, else the CPU.
    Auto,
}

impl Backend {
    /// The name users write (`cpu`, `gpu`, `auto`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Cpu => "cpu",
            Self::Gpu => "gpu",
            Self::Auto => "auto",
        }
    }
}

/// An evaluator and, for [`Backend::Auto`], a sentence saying which backend it chose and why.
pub struct Selected {
    pub evaluator: Box<dyn Evaluator>,
    pub choice: Option<String>,
}

/// Makes the evaluator for `backend`. `gpu` fails with [`crate::error::Error::NoGpu`] when no adapter is
/// usable; `auto` never fails and says in [`Selected::choice`] what it picked.
pub fn make_evaluator(backend: Backend) -> Result<Selected> {
    make_evaluator_on(backend, None, None)
}

/// As [`make_evaluator`]; a GPU backend uses every adapter of the best kind (or the ones
/// `devices` names), splitting each batch across them when there are several. `precision`
/// is the CPU backend's number type (default f64); asking for f64 explicitly makes `auto`
/// choose the CPU and `gpu` an error, since the GPU computes in f32.
pub fn make_evaluator_on(
    backend: Backend,
    devices: Option<&[usize]>,
    precision: Option<cpu::Precision>,
) -> Result<Selected> {
    if backend == Backend::Gpu && precision == Some(cpu::Precision::F64) {
        return Err(crate::error::Error::Invalid(
            "f64 precision is a CPU backend setting: the GPU backend computes in f32 (with f64 totals); choose the CPU backend for f64".into(),
        ));
    }
    let cpu = || cpu::CpuEvaluator::with_precision(precision.unwrap_or_default());
    let gpus = |allow_cpu: bool| -> Result<Box<dyn Evaluator>> {
        let mut parts = gpu::GpuEvaluator::open_devices(allow_cpu, devices)?;
        Ok(if parts.len() == 1 {
            Box::new(parts.remove(0))
        } else {
            Box::new(gpu::MultiGpu::new(parts))
        })
    };
    let (evaluator, choice): (Box<dyn Evaluator>, _) = match backend {
        Backend::Cpu => (Box::new(cpu()), None),
        Backend::Gpu => (gpus(true)?, None),
        // An explicit f64 is a CPU-only number type: auto honours it rather than running f32.
        Backend::Auto if precision == Some(cpu::Precision::F64) => (
            Box::new(cpu()),
            Some("backend: CPU, because f64 precision was asked for and the GPU backend computes in f32".to_string()),
        ),
        Backend::Auto => match gpus(false) {
            Ok(g) => {
                let why = format!(
                    "backend: GPU ({}), the usable GPU adapters of the best kind",
                    g.describe()
                );
                (g, Some(why))
            }
            Err(e) => {
                let why = format!("backend: CPU, because {}", e);
                (Box::new(cpu()), Some(why))
            }
        },
    };
    Ok(Selected { evaluator, choice })
}
