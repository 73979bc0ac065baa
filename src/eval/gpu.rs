//! The wgpu backend (placeholder while the core lands).
use super::{Batch, Evaluator};
use crate::error::{Error, Result};
use crate::metrics::Metrics;

pub struct GpuEvaluator;

impl GpuEvaluator {
    pub fn new(_allow_cpu_adapter: bool) -> Result<Self> {
        Err(Error::NoGpu("the GPU backend is not built yet".into()))
    }
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        "gpu".into()
    }
    fn evaluate(&self, _batch: &Batch) -> Result<Vec<Metrics>> {
        Err(Error::NoGpu("the GPU backend is not built yet".into()))
    }
}

pub fn last_kernel_seconds(_e: &dyn Evaluator) -> Option<f64> {
    None
}

pub fn list_adapters() -> Vec<String> {
    Vec::new()
}
