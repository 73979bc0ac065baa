//! A backend that a stop request ends between parts of a batch: the batch runs as
//! consecutive ranges of designs, and once the caller's `stop` says so no further range
//! starts. The runs that finished are then a prefix of the batch, as a backend that fails
//! partway keeps them, so a long `evaluate` or `sweep` cut short by Ctrl-C or Slurm's
//! SIGTERM writes them instead of losing them, the Python module's `evaluate` returns them
//! with its KeyboardInterrupt, and `optimize` ends a long generation within a part's time.

use super::{Batch, Evaluator};
use crate::error::{Error, Result};
use crate::metrics::Metrics;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::Instant;

/// RK4 steps (runs × steps per run) in the first part: about 20 ms on a 2-core CPU. Later
/// parts are sized from the rate measured so far to take about [`PART_SECONDS`], growing
/// at most 8× a part, and the size learnt carries over to the next call (an optimiser's
/// next generation).
pub const FIRST_PART_STEPS: usize = 1 << 22;

/// A timed batch of at most this many steps (about 0.6 s on a 2-core CPU) runs as one
/// part: splitting it would cost more than the wait for a stop it saves.
pub const ONE_PART_STEPS: usize = 1 << 27;

/// Wall time a part after the first aims at (s): a stop waits at most about this long,
/// and a GPU's parts grow large enough that the calls' overhead does not count.
pub const PART_SECONDS: f64 = 1.0;

/// `inner`, with the batch split into parts (whole designs, every scenario of each) and
/// `stop` asked before each part.
pub struct Stoppable<'a> {
    inner: &'a dyn Evaluator,
    stop: &'a (dyn Fn() -> bool + Sync),
    /// Steps of the next part: the first part's, then as learnt from the rate.
    part_steps: AtomicUsize,
    /// Whether later parts are sized to take [`PART_SECONDS`]; if not, every part has
    /// `part_steps`.
    timed: bool,
    /// Told the runs finished so far after each part (a progress display).
    progress: Option<&'a (dyn Fn(usize) + Sync)>,
}

impl<'a> Stoppable<'a> {
    /// Parts timed to take about `PART_SECONDS` (1 s) each, after a first of
    /// `FIRST_PART_STEPS` (2^22); a batch of up to `ONE_PART_STEPS` (2^27) in one.
    pub fn new(inner: &'a dyn Evaluator, stop: &'a (dyn Fn() -> bool + Sync)) -> Self {
        Self {
            inner,
            stop,
            part_steps: AtomicUsize::new(FIRST_PART_STEPS),
            timed: true,
            progress: None,
        }
    }

    /// Parts of `part_steps` steps each (rounded down to whole designs, at least one).
    pub fn with_part_steps(
        inner: &'a dyn Evaluator,
        stop: &'a (dyn Fn() -> bool + Sync),
        part_steps: usize,
    ) -> Self {
        Self {
            inner,
            stop,
            part_steps: AtomicUsize::new(part_steps),
            timed: false,
            progress: None,
        }
    }

    /// The same, telling `progress` the runs finished so far (a prefix of the batch) after
    /// each part.
    pub fn with_progress(self, progress: &'a (dyn Fn(usize) + Sync)) -> Self {
        Self {
            progress: Some(progress),
            ..self
        }
    }
}

impl Evaluator for Stoppable<'_> {
    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        let mut rows = Vec::new();
        self.evaluate_into(batch, &mut rows)?;
        Ok(rows)
    }

    /// Each part's rows are appended as it finishes; a stop before a part, or the inner
    /// backend's failure in one, leaves `done` holding the runs before it (and whatever the
    /// failing part kept).
    fn evaluate_into(&self, batch: &Batch, done: &mut Vec<Metrics>) -> Result<()> {
        done.clear();
        let n = batch.designs().len();
        let steps_per_design = (batch.scenarios().len() * batch.steps()).max(1);
        let mut part_steps = self.part_steps.load(Relaxed);
        if self.timed && n * steps_per_design <= ONE_PART_STEPS {
            part_steps = ONE_PART_STEPS;
        }
        let mut start = 0;
        while start < n {
            if (self.stop)() {
                return Err(Error::Stopped);
            }
            let count = (part_steps / steps_per_design).clamp(1, n - start);
            let part = (count < n).then(|| batch.design_range(start..start + count));
            let began = Instant::now();
            let mut rows = Vec::new();
            let evaluated = self
                .inner
                .evaluate_into(part.as_ref().unwrap_or(batch), &mut rows);
            done.append(&mut rows);
            evaluated?;
            if let Some(progress) = self.progress {
                progress(done.len());
            }
            if self.timed {
                // The measured rate, times the aim; at most 8× more or less than this part.
                let rate =
                    (count * steps_per_design) as f64 / began.elapsed().as_secs_f64().max(1e-6);
                part_steps = ((rate * PART_SECONDS) as usize)
                    .clamp(part_steps / 8 + 1, part_steps.saturating_mul(8));
                self.part_steps.store(part_steps, Relaxed);
            }
            start += count;
        }
        Ok(())
    }

    fn last_kernel_seconds(&self) -> Option<f64> {
        self.inner.last_kernel_seconds()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::cpu::CpuEvaluator;
    use crate::eval::{RunSettings, Scenario};
    use crate::model::{p, Params};
    use crate::road::RoadSpec;
    use std::sync::atomic::{AtomicBool, Ordering};

    fn batch(designs: usize) -> Batch {
        let designs = (0..designs)
            .map(|i| {
                let mut d = Params::default();
                d.values[p::K_S] = 15_000.0 + 500.0 * i as f64;
                d
            })
            .collect();
        let scenarios = [60.0, 90.0]
            .map(|speed_kmh| Scenario {
                speed_kmh,
                road_seed: 0,
            })
            .to_vec();
        let settings = RunSettings {
            duration: 0.05,
            ..Default::default()
        };
        let road = RoadSpec::Iso8608 {
            gd_n0: 256e-6,
            n0: 0.1,
            n00: 0.011,
        };
        Batch::new(designs, scenarios, &road, 0.005, settings).unwrap()
    }

    /// Split into parts of one, two or three designs, the rows are the whole batch's, bit
    /// for bit; a stop asked for before a part keeps the parts before it.
    #[test]
    fn parts_give_the_whole_batch_s_rows_and_a_stop_keeps_the_finished_prefix() {
        let batch = batch(7);
        let cpu = CpuEvaluator::new();
        let whole = cpu.evaluate(&batch).unwrap();
        let bits = |rows: &[Metrics]| -> Vec<Vec<u64>> {
            rows.iter()
                .map(|m| m.values.iter().map(|v| v.to_bits()).collect())
                .collect()
        };
        let go = || false;
        let per_design = 2 * batch.steps();
        for designs in [1, 2, 3, 100] {
            let told = std::sync::Mutex::new(Vec::new());
            let tell = |done: usize| told.lock().unwrap().push(done);
            let parts =
                Stoppable::with_part_steps(&cpu, &go, designs * per_design).with_progress(&tell);
            assert_eq!(
                bits(&parts.evaluate(&batch).unwrap()),
                bits(&whole),
                "{designs}"
            );
            // After each part, the runs finished so far: whole designs of two scenarios each.
            let expected: Vec<usize> = (1..=7_usize.div_ceil(designs))
                .map(|k| (2 * k * designs).min(14))
                .collect();
            assert_eq!(*told.lock().unwrap(), expected, "{designs}");
        }
        // A backend that sets the stop flag during its second call.
        struct StopOnSecond<'a>(&'a AtomicBool, std::sync::atomic::AtomicUsize);
        impl Evaluator for StopOnSecond<'_> {
            fn describe(&self) -> String {
                "stops".into()
            }
            fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
                if self.1.fetch_add(1, Ordering::SeqCst) == 1 {
                    self.0.store(true, Ordering::SeqCst);
                }
                CpuEvaluator::new().evaluate(batch)
            }
        }
        let stop = AtomicBool::new(false);
        let inner = StopOnSecond(&stop, Default::default());
        let asked = || stop.load(Ordering::SeqCst);
        let parts = Stoppable::with_part_steps(&inner, &asked, 3 * per_design);
        let mut done = Vec::new();
        let err = parts.evaluate_into(&batch, &mut done).unwrap_err();
        assert!(matches!(err, Error::Stopped), "{err}");
        // Two parts of three designs × two scenarios finished; the third never started.
        assert_eq!(bits(&done), bits(&whole[..12]));
    }
}
