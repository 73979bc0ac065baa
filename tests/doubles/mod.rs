//! Backends for tests that need an evaluation to fail partway, as a GPU lost in a later
//! chunk does.

use ridepop::error::{Error, Result};
use ridepop::eval::{cpu::CpuEvaluator, Batch, Evaluator};
use ridepop::metrics::Metrics;

/// The CPU backend, except that a call keeps only its first `keep` runs and then fails.
pub struct LostAfter {
    pub keep: usize,
}

impl Evaluator for LostAfter {
    fn describe(&self) -> String {
        "a device lost partway".into()
    }
    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        let mut rows = Vec::new();
        self.evaluate_into(batch, &mut rows)?;
        Ok(rows)
    }
    fn evaluate_into(&self, batch: &Batch, done: &mut Vec<Metrics>) -> Result<()> {
        *done = CpuEvaluator::new().evaluate(batch)?;
        done.truncate(self.keep);
        Err(Error::Gpu("device lost (on purpose)".into()))
    }
}
