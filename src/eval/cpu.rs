//! The multithreaded CPU backend: [`crate::equations`] run on [`Lanes`], `L` runs per SIMD
//! register, rayon spreading blocks of runs over the cores. The time loop allocates nothing
//! and reads the road from a per-chunk buffer.
//!
//! Runs are taken scenario by scenario, so a block's lanes almost always share one road. Each
//! scenario's road is sampled at every half step once, up front, for all its designs (up to
//! 256 MiB of heights; past that each block samples its own, once for its lanes), and
//! broadcast; a block that straddles two scenarios samples each lane's road.
//!
//! Kernels, compiled once each and chosen at run time: AVX-512 + FMA (f64 × 8, f32 × 16),
//! AVX2 + FMA (f64 × 4, f32 × 8), and a portable build without fused multiply-adds (f64 × 4,
//! f32 × 8). f64 (the default) uses W_k in direct form, as the reference does; f32 uses the
//! delta-operator form the GPU runs (the direct form's coefficients need f64). Every sum is
//! moved into f64 totals every [`crate::equations::FLUSH_STEPS`] steps.

use super::{Batch, Evaluator};
use crate::equations::{
    self, Coefficients, DeltaForm, DirectForm, Lanes, Real, RoadSource, Steps, Weighting,
};
use crate::error::Result;
use crate::metrics::{Metrics, REDUCTION_COUNT};
use crate::model::Params;
use crate::road::RoadProfile;
use rayon::prelude::*;

/// Number type of the CPU kernels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f64 throughout (the default; agrees with the reference to about 1e-12).
    #[default]
    F64,
    /// f32 states and arithmetic, sums kept in f64: twice the lanes, GPU-like accuracy.
    F32,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }
}

/// The roads of one block's lanes.
struct BlockRoads<'a, const L: usize> {
    roads: [&'a RoadProfile; L],
    /// Grid cells per half step, per lane.
    advance: [f64; L],
    /// Every lane runs the same scenario.
    shared: bool,
    /// That scenario's heights at every half step, when the batch sampled them up front.
    sampled: Option<&'a [f64]>,
}

/// Most bytes of road heights sampled up front for a batch (beyond, blocks sample their own).
const MAX_SAMPLED_ROAD_BYTES: usize = 256 << 20;

impl<R: Real, const L: usize> RoadSource<R> for BlockRoads<'_, L> {
    #[inline(always)]
    fn fill(&mut self, first: usize, buf: &mut [R]) {
        if let (true, Some(heights)) = (self.shared, self.sampled) {
            for (z, &h) in buf.iter_mut().zip(&heights[first..]) {
                *z = R::splat(h);
            }
        } else if self.shared {
            for (j, z) in buf.iter_mut().enumerate() {
                *z = R::splat(self.roads[0].at_grid((first + j) as f64 * self.advance[0]));
            }
        } else {
            for (j, z) in buf.iter_mut().enumerate() {
                let m = (first + j) as f64;
                *z = R::from_lanes(|l| self.roads[l].at_grid(m * self.advance[l]));
            }
        }
    }
}

/// One block: `L` runs (`R::LANES == L`) to their f64 reductions, lane by lane.
#[inline(always)]
fn run_block<R: Real, W: Weighting<R>, const L: usize>(
    designs: &[&Params; L],
    roads: &mut BlockRoads<'_, L>,
    weighting: &W,
    steps: usize,
    dt: f64,
) -> [[f64; REDUCTION_COUNT]; L] {
    debug_assert_eq!(R::LANES, L);
    let co: Coefficients<R> = Coefficients::from_fn(|value| R::from_lanes(|l| value(designs[l])));
    let totals = equations::run(
        &co,
        weighting,
        &Steps::new(dt, &co),
        steps,
        roads,
        |_, _, _, _| {},
        |_, _| {},
    );
    std::array::from_fn(|l| std::array::from_fn(|k| totals[k].lane(l)))
}

/// The inputs of one block, as every compiled kernel takes them.
struct Block<'a, const L: usize> {
    designs: [&'a Params; L],
    roads: BlockRoads<'a, L>,
    steps: usize,
    dt: f64,
    filter: &'a crate::weighting::WkFilter,
}

type Reductions<const L: usize> = [[f64; REDUCTION_COUNT]; L];

/// Independent multiply-add chains per thread in the peak measurement: enough to cover the
/// FMA latency (4 cycles) on two ports.
const PEAK_CHAINS: usize = 12;

/// `iters` rounds of [`PEAK_CHAINS`] independent multiply-adds on lane type `R`.
#[inline(always)]
fn fma_chains<R: Real>(iters: usize) -> f64 {
    // Distinct starts, so the chains cannot be merged; a, b opaque, so nothing folds.
    let mut acc: [R; PEAK_CHAINS] = std::array::from_fn(|k| R::splat(1.0 + 1e-3 * k as f64));
    let (a, b) = std::hint::black_box((R::splat(0.999_999), R::splat(1e-7)));
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = x.mad(a, b);
        }
    }
    acc.iter().map(|x| x.lane(0)).sum()
}

/// Declares a kernel, `run_block` on lane type `$r` (`$l` lanes) with W_k in `$form`, and
/// `$peak`, the peak-measurement loop on the same lane type, both compiled with the given
/// target features (stated once, so the peak is measured on the kernel's own instructions).
macro_rules! kernel {
    ($name:ident, $peak:ident, $r:ty, $l:literal, $form:ident, $($feature:literal)?) => {
        $(#[target_feature(enable = $feature)])?
        fn $name(mut b: Block<'_, $l>) -> Reductions<$l> {
            let w = kernel!(@form $form, b);
            run_block::<$r, _, $l>(&b.designs, &mut b.roads, &w, b.steps, b.dt)
        }
        $(#[target_feature(enable = $feature)])?
        fn $peak(iters: usize) -> f64 {
            fma_chains::<$r>(iters)
        }
    };
    (@form direct, $b:ident) => { DirectForm::new($b.filter) };
    (@form delta, $b:ident) => { DeltaForm::new($b.filter, $b.dt) };
}

#[cfg(target_arch = "x86_64")]
use crate::equations::x86::{F32x16, F32x8, F64x4, F64x8};
#[cfg(target_arch = "x86_64")]
kernel!(
    avx512_f64,
    peak_avx512_f64,
    F64x8,
    8,
    direct,
    "avx512f,avx512dq,avx512vl,avx2,fma"
);
#[cfg(target_arch = "x86_64")]
kernel!(
    avx512_f32,
    peak_avx512_f32,
    F32x16,
    16,
    delta,
    "avx512f,avx512dq,avx512vl,avx2,fma"
);
#[cfg(target_arch = "x86_64")]
kernel!(avx2_f64, peak_avx2_f64, F64x4, 4, direct, "avx2,fma");
#[cfg(target_arch = "x86_64")]
kernel!(avx2_f32, peak_avx2_f32, F32x8, 8, delta, "avx2,fma");
kernel!(portable_f64, peak_portable_f64, Lanes<f64, 4, false>, 4, direct,);
kernel!(portable_f32, peak_portable_f32, Lanes<f32, 8, false>, 8, delta,);

/// Which compiled kernel this CPU runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelChoice {
    Avx512,
    Avx2,
    Portable,
}

impl KernelChoice {
    /// The fastest kernel the running CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// Lanes per block at `precision`.
    pub fn lanes(self, precision: Precision) -> usize {
        match (self, precision) {
            (Self::Avx512, Precision::F64) => 8,
            (Self::Avx512, Precision::F32) => 16,
            (_, Precision::F64) => 4,
            (_, Precision::F32) => 8,
        }
    }

    fn label(self) -> &'static str {
        match self {
            Self::Avx512 => "AVX-512 FMA",
            Self::Avx2 => "AVX2 FMA",
            Self::Portable => "portable",
        }
    }
}

/// Runs every block of the batch through `kernel`, in parallel. Runs are taken scenario by
/// scenario (job j is design `j % designs` of scenario `j / designs`); a short last block
/// repeats its last run in the spare lanes.
fn evaluate_blocks<const L: usize>(
    batch: &Batch,
    kernel: impl Fn(Block<'_, L>) -> Reductions<L> + Sync,
) -> Vec<Metrics> {
    let n_scen = batch.scenarios().len();
    let n_designs = batch.designs().len();
    let total = batch.len();
    let advance: Vec<f64> = (0..n_scen).map(|s| batch.half_step_advance(s)).collect();
    let (steps, dt, limits) = (batch.steps(), batch.settings().dt, &batch.settings().limits);
    // Each scenario's road at every half step, once for all its designs (when it fits).
    let half_steps = 2 * steps + 1;
    let sampled: Option<Vec<Vec<f64>>> =
        (n_scen * half_steps * 8 <= MAX_SAMPLED_ROAD_BYTES).then(|| {
            (0..n_scen)
                .into_par_iter()
                .map(|s| {
                    let road = batch.road_of(s);
                    (0..half_steps)
                        .map(|m| road.at_grid(m as f64 * advance[s]))
                        .collect()
                })
                .collect()
        });
    let blocks: Vec<Reductions<L>> = (0..total.div_ceil(L))
        .into_par_iter()
        .map(|block| {
            let job = |l: usize| (block * L + l).min(total - 1);
            let scenario = |l: usize| job(l) / n_designs;
            let roads = BlockRoads {
                roads: std::array::from_fn(|l| batch.road_of(scenario(l))),
                advance: std::array::from_fn(|l| advance[scenario(l)]),
                shared: (0..L).all(|l| scenario(l) == scenario(0)),
                sampled: sampled.as_ref().map(|v| &v[scenario(0)][..]),
            };
            kernel(Block {
                designs: std::array::from_fn(|l| &batch.designs()[job(l) % n_designs]),
                roads,
                steps,
                dt,
                filter: batch.filter(),
            })
        })
        .collect();
    let mut out = vec![Metrics::blown_up(); total];
    for (block, red) in blocks.iter().enumerate() {
        for (l, lane) in red.iter().enumerate() {
            let j = block * L + l;
            if j < total {
                let row = (j % n_designs) * n_scen + j / n_designs;
                out[row] = Metrics::from_reductions(lane, steps, dt, limits);
            }
        }
    }
    out
}

/// The CPU backend.
#[derive(Clone, Debug)]
pub struct CpuEvaluator {
    kernel: KernelChoice,
    precision: Precision,
}

impl Default for CpuEvaluator {
    fn default() -> Self {
        Self {
            kernel: KernelChoice::detect(),
            precision: Precision::F64,
        }
    }
}

impl CpuEvaluator {
    /// The backend with the fastest kernel this CPU supports, in f64.
    pub fn new() -> Self {
        Self::default()
    }

    /// The backend with the fastest kernel this CPU supports, in `precision`.
    pub fn with_precision(precision: Precision) -> Self {
        Self {
            precision,
            ..Self::default()
        }
    }

    /// The backend with a given kernel, if this CPU can run it (tests compare kernels).
    pub fn with_kernel(kernel: KernelChoice, precision: Precision) -> Option<Self> {
        let best = KernelChoice::detect();
        let ok = match kernel {
            KernelChoice::Portable => true,
            KernelChoice::Avx2 => best != KernelChoice::Portable,
            KernelChoice::Avx512 => best == KernelChoice::Avx512,
        };
        ok.then_some(Self { kernel, precision })
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }
}

impl CpuEvaluator {
    /// This machine's measured multiply-add peak (flop/s) for this backend's kernel: every
    /// rayon thread runs independent chains of the kernel's own SIMD multiply-adds for about
    /// 0.3 s. The ceiling the kernel's share of peak is reported against (`ridepop bench`).
    pub fn measured_fma_peak(&self) -> f64 {
        use Precision::{F32, F64};
        let run: fn(usize) -> f64 = match (self.kernel, self.precision) {
            // SAFETY (all four): as in `evaluate`.
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx512, F64) => |n| unsafe { peak_avx512_f64(n) },
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx512, F32) => |n| unsafe { peak_avx512_f32(n) },
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx2, F64) => |n| unsafe { peak_avx2_f64(n) },
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx2, F32) => |n| unsafe { peak_avx2_f32(n) },
            (_, F64) => peak_portable_f64,
            (_, F32) => peak_portable_f32,
        };
        let lanes = self.kernel.lanes(self.precision) as f64;
        let threads = rayon::current_num_threads();
        let timed = |iters: usize| {
            let t = std::time::Instant::now();
            let sink: f64 = (0..threads).into_par_iter().map(|_| run(iters)).sum();
            std::hint::black_box(sink);
            t.elapsed().as_secs_f64()
        };
        let mut iters = 1 << 16;
        while timed(iters) < 0.05 {
            iters *= 2;
        }
        let iters = iters * 4;
        let best = (0..3).map(|_| timed(iters)).fold(f64::INFINITY, f64::min);
        (threads * iters * PEAK_CHAINS) as f64 * lanes * 2.0 / best
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!(
            "cpu ({}, {} threads, {}, {} lanes)",
            self.precision.name(),
            rayon::current_num_threads(),
            self.kernel.label(),
            self.kernel.lanes(self.precision)
        )
    }

    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        if batch.is_empty() {
            return Ok(Vec::new());
        }
        use Precision::{F32, F64};
        Ok(match (self.kernel, self.precision) {
            // SAFETY (all four): `with_kernel`/`detect` chose this kernel only where the CPU
            // has its target features.
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx512, F64) => evaluate_blocks(batch, |b| unsafe { avx512_f64(b) }),
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx512, F32) => evaluate_blocks(batch, |b| unsafe { avx512_f32(b) }),
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx2, F64) => evaluate_blocks(batch, |b| unsafe { avx2_f64(b) }),
            #[cfg(target_arch = "x86_64")]
            (KernelChoice::Avx2, F32) => evaluate_blocks(batch, |b| unsafe { avx2_f32(b) }),
            (_, F64) => evaluate_blocks(batch, portable_f64),
            (_, F32) => evaluate_blocks(batch, portable_f32),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{simulate_reference, RunSettings, Scenario};
    use crate::model::p;
    use crate::road::RoadSpec;

    #[test]
    fn lanes_match_the_scalar_reference() {
        let mut designs = Vec::new();
        for i in 0..11 {
            let mut d = Params::default();
            d.set(p::K_S, 15_000.0 + 1000.0 * i as f64);
            d.set(p::C_C, 150.0 + 100.0 * i as f64);
            designs.push(d);
        }
        let scenarios = vec![
            Scenario {
                speed_kmh: 80.0,
                road_seed: 1,
            },
            Scenario {
                speed_kmh: 50.0,
                road_seed: 2,
            },
        ];
        let road = RoadSpec::Iso8608 {
            gd_n0: 256e-6,
            n0: 0.1,
            n00: 0.011,
        };
        let settings = RunSettings {
            duration: 1.0,
            ..Default::default()
        };
        let batch = Batch::new(designs, scenarios, &road, 0.005, settings).unwrap();
        for kernel in [
            KernelChoice::Portable,
            KernelChoice::Avx2,
            KernelChoice::Avx512,
        ] {
            let Some(cpu) = CpuEvaluator::with_kernel(kernel, Precision::F64) else {
                continue;
            };
            check_against_reference(&batch, &cpu.evaluate(&batch).unwrap());
        }
    }

    fn check_against_reference(batch: &Batch, fast: &[Metrics]) {
        for d in 0..batch.designs().len() {
            for s in 0..2 {
                let reference = simulate_reference(batch, d, s, None);
                let got = fast[d * 2 + s];
                for (a, b) in got.values.iter().zip(reference.values.iter()) {
                    assert!(
                        (a - b).abs() <= 1e-9 * b.abs().max(1e-12),
                        "design {d} scenario {s}: {a} vs {b}"
                    );
                }
            }
        }
    }
}
