//! ridepop evaluates thousands of quarter-car suspension + seat + driver designs at once, on
//! the GPU (WGSL through wgpu) or a multithreaded f64 CPU backend that gives the same
//! numbers, and optimises them with NSGA-II, NSGA-III and MOPSO-CD.
//!
//! ```
//! use ridepop::eval::{cpu::CpuEvaluator, Batch, Evaluator, RunSettings, Scenario};
//! use ridepop::model::Params;
//! use ridepop::road::RoadSpec;
//!
//! // The paper's design on a class-C road at 80 km/h, 2 s simulated.
//! let road = RoadSpec::Iso8608 { gd_n0: 256e-6, n0: 0.1, n00: 0.011 };
//! let settings = RunSettings { duration: 2.0, ..Default::default() };
//! let batch = Batch::new(vec![Params::default()], vec![Scenario { speed_kmh: 80.0, road_seed: 0 }], &road, 0.005, settings)?;
//! let rows = CpuEvaluator::new().evaluate(&batch)?;
//! assert!(rows[0].get("a_wh").unwrap() > 0.0);
//! # Ok::<(), ridepop::error::Error>(())
//! ```
// `!(x > 0.0)` is deliberate throughout: it rejects NaN along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the WGSL kernel and the equations' body numbering.
#![allow(clippy::needless_range_loop)]
#![allow(clippy::too_many_arguments)]

// Layers, top to bottom; each uses only the ones below it (tests/layers.rs checks the rule):
// cli → config → studies / optim / problems / output → eval → model / road / weighting / metrics.
pub mod atomic;
pub mod cli;
pub mod config;
pub mod equations;
pub mod error;
pub mod eval;
pub mod fingerprint;
pub mod metrics;
pub mod model;
pub mod optim;
pub mod output;
pub mod problems;
pub mod road;
pub mod studies;
pub mod weighting;
