//! The multithreaded f64 CPU backend. Runs are packed `L` at a time into structure-of-arrays
//! blocks (`[f64; L]` per state, parameter and accumulator) so that the compiler vectorises the
//! RK4 arithmetic across runs; rayon spreads blocks over the cores. The time loop allocates
//! nothing. The arithmetic is [`crate::model`]'s, lane by lane; a unit test holds it to the
//! scalar reference.
//!
//! The kernel is compiled three times and chosen at run time: AVX-512 + FMA with 8 lanes,
//! AVX2 + FMA with 4 lanes, and a portable build with 4 lanes and unfused arithmetic.
//! Measured on the 2-core AVX-512 Xeon with `ridepop bench --designs 2000` (designs/s):
//! unfused 2 lanes 2 247, 4 lanes 3 549, 8 lanes 1 441, 16 lanes 1 841; fused 4 lanes
//! 3 686–3 802, **8 lanes 5 145–5 258**, 16 lanes 2 017–2 055 (16 spills registers).

use super::{Batch, Evaluator};
use crate::error::Result;
use crate::metrics::{r, Metrics, REDUCTION_COUNT};
use crate::model::{p, Params, DAMPING_INDEX, DOF, MASS_INDEX, STIFFNESS_INDEX};
use crate::road::RoadProfile;
use crate::weighting::{WkFilter, SECTIONS};
use rayon::prelude::*;

type Lane<const L: usize> = [f64; L];

/// Per-lane parameters, pre-digested for the inner loop.
struct LaneParams<const L: usize> {
    inv_m: [Lane<L>; DOF],
    /// Linear stiffness of the element below body i (i = 0: tyre).
    k: [Lane<L>; DOF],
    /// Damping of the element below body i (i = 0 unused: the tyre is undamped).
    c: [Lane<L>; DOF],
    k_tnl: Lane<L>,
    k_snl: Lane<L>,
}

impl<const L: usize> LaneParams<L> {
    fn new(designs: &[&Params; L]) -> Self {
        let mut lp = Self {
            inv_m: [[0.0; L]; DOF],
            k: [[0.0; L]; DOF],
            c: [[0.0; L]; DOF],
            k_tnl: [0.0; L],
            k_snl: [0.0; L],
        };
        for (l, d) in designs.iter().enumerate() {
            for i in 0..DOF {
                lp.inv_m[i][l] = 1.0 / d.get(MASS_INDEX[i]);
                lp.k[i][l] = d.get(STIFFNESS_INDEX[i]);
                lp.c[i][l] = DAMPING_INDEX[i].map_or(0.0, |j| d.get(j));
            }
            lp.k_tnl[l] = d.get(p::K_TNL);
            lp.k_snl[l] = d.get(p::K_SNL);
        }
        lp
    }
}

/// The 16 states of L runs (coordinates as in [`crate::model`]).
#[derive(Clone, Copy)]
struct LaneState<const L: usize> {
    pos: [Lane<L>; DOF],
    vel: [Lane<L>; DOF],
}

/// How `a·b + c` is computed: fused where the CPU has FMA (one rounding, half the
/// instructions), plain otherwise (a software `fma` call would be far slower).
trait MulAdd {
    fn mad(a: f64, b: f64, c: f64) -> f64;
}

struct Fused;
impl MulAdd for Fused {
    #[inline(always)]
    fn mad(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

struct Plain;
impl MulAdd for Plain {
    #[inline(always)]
    fn mad(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// Accelerations of every lane: [`crate::model::derivatives`] across lanes.
#[inline(always)]
fn derivatives<M: MulAdd, const L: usize>(
    lp: &LaneParams<L>,
    s: &LaneState<L>,
    road: &Lane<L>,
    a: &mut [Lane<L>; DOF],
) {
    for l in 0..L {
        let pos = |i: usize| s.pos[i][l];
        let vel = |i: usize| s.vel[i][l];
        let d_t = pos(0) - road[l];
        let d_s = pos(1);
        let f_tyre = M::mad(lp.k_tnl[l] * d_t, d_t, -lp.k[0][l] * d_t);
        let f_susp = M::mad(
            lp.k_snl[l] * d_s * d_s,
            d_s,
            M::mad(lp.c[1][l], vel(1) - vel(0), lp.k[1][l] * d_s),
        );
        let mut f = [0.0; DOF];
        for i in 2..DOF {
            f[i] = M::mad(lp.c[i][l], vel(i) - vel(i - 1), lp.k[i][l] * pos(i));
        }
        a[0][l] = (f_tyre + f_susp) * lp.inv_m[0][l];
        a[1][l] = (f[2] - f_susp) * lp.inv_m[1][l];
        for i in 2..DOF - 1 {
            a[i][l] = (f[i + 1] - f[i]) * lp.inv_m[i][l];
        }
        a[DOF - 1][l] = -f[DOF - 1] * lp.inv_m[DOF - 1][l];
    }
}

/// Position rates: `d pos0/dt = v0`, `d pos_i/dt = v_i − v_{i−1}`.
#[inline(always)]
fn pos_rate<const L: usize>(vel: &[Lane<L>; DOF], out: &mut [Lane<L>; DOF]) {
    for l in 0..L {
        out[0][l] = vel[0][l];
        for i in 1..DOF {
            out[i][l] = vel[i][l] - vel[i - 1][l];
        }
    }
}

/// `base + h·(dpos, dvel)`.
#[inline(always)]
fn offset<M: MulAdd, const L: usize>(
    base: &LaneState<L>,
    h: f64,
    dpos: &[Lane<L>; DOF],
    dvel: &[Lane<L>; DOF],
) -> LaneState<L> {
    let mut out = *base;
    for i in 0..DOF {
        for l in 0..L {
            out.pos[i][l] = M::mad(h, dpos[i][l], out.pos[i][l]);
            out.vel[i][l] = M::mad(h, dvel[i][l], out.vel[i][l]);
        }
    }
    out
}

/// W_k cascade state for L signals.
#[derive(Clone, Copy)]
struct LaneWk<const L: usize> {
    z: [[Lane<L>; 2]; SECTIONS],
}

#[inline(always)]
fn weight<M: MulAdd, const L: usize>(
    filter: &WkFilter,
    st: &mut LaneWk<L>,
    x: &Lane<L>,
) -> Lane<L> {
    let mut y = *x;
    for (b, z) in filter.sections.iter().zip(st.z.iter_mut()) {
        for l in 0..L {
            let out = M::mad(b.b0, y[l], z[0][l]);
            z[0][l] = M::mad(b.b1, y[l], M::mad(-b.a1, out, z[1][l]));
            z[1][l] = M::mad(b.b2, y[l], -b.a2 * out);
            y[l] = out;
        }
    }
    y
}

/// Road heights at half step `m` for every lane.
#[inline(always)]
fn road_at<const L: usize>(roads: &[&RoadProfile; L], adv: &Lane<L>, m: usize) -> Lane<L> {
    let mut z = [0.0; L];
    let mf = m as f64;
    for l in 0..L {
        z[l] = roads[l].at_grid(mf * adv[l]);
    }
    z
}

/// Integrates L runs for `steps` steps and returns their reductions.
#[inline(always)]
fn run_block<M: MulAdd, const L: usize>(
    lp: &LaneParams<L>,
    roads: &[&RoadProfile; L],
    adv: &Lane<L>,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane<L>; REDUCTION_COUNT] {
    let mut state = LaneState {
        pos: [[0.0; L]; DOF],
        vel: [[0.0; L]; DOF],
    };
    let mut z0 = road_at(roads, adv, 0);
    state.pos[0] = z0;
    let mut head = LaneWk {
        z: [[[0.0; L]; 2]; SECTIONS],
    };
    let mut sprung = head;
    let mut red = [[0.0; L]; REDUCTION_COUNT];
    let (mut k1v, mut k2v, mut k3v, mut k4v) = (
        [[0.0; L]; DOF],
        [[0.0; L]; DOF],
        [[0.0; L]; DOF],
        [[0.0; L]; DOF],
    );
    let (mut k1p, mut k2p, mut k3p, mut k4p) = (
        [[0.0; L]; DOF],
        [[0.0; L]; DOF],
        [[0.0; L]; DOF],
        [[0.0; L]; DOF],
    );
    let half = 0.5 * dt;
    let sixth = dt / 6.0;
    for n in 0..steps {
        let z_half = road_at(roads, adv, 2 * n + 1);
        let z1 = road_at(roads, adv, 2 * n + 2);

        derivatives::<M, L>(lp, &state, &z0, &mut k1v);
        pos_rate(&state.vel, &mut k1p);

        // Sample n: k1 accelerations and the state at t_n (SPEC §3).
        let a_wh = weight::<M, L>(filter, &mut head, &k1v[7]);
        let a_ws = weight::<M, L>(filter, &mut sprung, &k1v[1]);
        for l in 0..L {
            let awh2 = a_wh[l] * a_wh[l];
            let susp = state.pos[1][l];
            let tyre = state.pos[0][l] - z0[l];
            let seat = k1v[3][l];
            red[r::SUM_AWH2][l] += awh2;
            red[r::SUM_AWH4][l] = M::mad(awh2, awh2, red[r::SUM_AWH4][l]);
            red[r::SUM_AH2][l] = M::mad(k1v[7][l], k1v[7][l], red[r::SUM_AH2][l]);
            red[r::SUM_AUT2][l] = M::mad(k1v[6][l], k1v[6][l], red[r::SUM_AUT2][l]);
            red[r::SUM_ASEAT2][l] = M::mad(seat, seat, red[r::SUM_ASEAT2][l]);
            red[r::SUM_SUSP2][l] = M::mad(susp, susp, red[r::SUM_SUSP2][l]);
            red[r::SUM_TYRE2][l] = M::mad(tyre, tyre, red[r::SUM_TYRE2][l]);
            red[r::SUM_AWS2][l] = M::mad(a_ws[l], a_ws[l], red[r::SUM_AWS2][l]);
            // A NaN here is caught by the sums, which propagate it.
            let m = |acc: f64, v: f64| if v.abs() > acc { v.abs() } else { acc };
            red[r::MAX_AWH][l] = m(red[r::MAX_AWH][l], a_wh[l]);
            red[r::MAX_ASEAT][l] = m(red[r::MAX_ASEAT][l], seat);
            red[r::MAX_SUSP][l] = m(red[r::MAX_SUSP][l], susp);
            red[r::MAX_TYRE][l] = m(red[r::MAX_TYRE][l], tyre);
        }

        let s2 = offset::<M, L>(&state, half, &k1p, &k1v);
        derivatives::<M, L>(lp, &s2, &z_half, &mut k2v);
        pos_rate(&s2.vel, &mut k2p);
        let s3 = offset::<M, L>(&state, half, &k2p, &k2v);
        derivatives::<M, L>(lp, &s3, &z_half, &mut k3v);
        pos_rate(&s3.vel, &mut k3p);
        let s4 = offset::<M, L>(&state, dt, &k3p, &k3v);
        derivatives::<M, L>(lp, &s4, &z1, &mut k4v);
        pos_rate(&s4.vel, &mut k4p);
        for i in 0..DOF {
            for l in 0..L {
                let dp = M::mad(2.0, k2p[i][l] + k3p[i][l], k1p[i][l] + k4p[i][l]);
                let dv = M::mad(2.0, k2v[i][l] + k3v[i][l], k1v[i][l] + k4v[i][l]);
                state.pos[i][l] = M::mad(sixth, dp, state.pos[i][l]);
                state.vel[i][l] = M::mad(sixth, dv, state.vel[i][l]);
            }
        }
        z0 = z1;
    }
    red
}

/// A compiled kernel: one block of `L` runs to its reductions.
type Kernel<const L: usize> = fn(
    &LaneParams<L>,
    &[&RoadProfile; L],
    &Lane<L>,
    usize,
    f64,
    &WkFilter,
) -> [Lane<L>; REDUCTION_COUNT];

/// The kernel compiled for AVX-512 + FMA, 8 lanes (one zmm register per quantity).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_block_avx512(
    lp: &LaneParams<8>,
    roads: &[&RoadProfile; 8],
    adv: &Lane<8>,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane<8>; REDUCTION_COUNT] {
    run_block::<Fused, 8>(lp, roads, adv, steps, dt, filter)
}

/// The kernel compiled for AVX2 + FMA, 4 lanes (one ymm register per quantity).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_block_avx2(
    lp: &LaneParams<4>,
    roads: &[&RoadProfile; 4],
    adv: &Lane<4>,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane<4>; REDUCTION_COUNT] {
    run_block::<Fused, 4>(lp, roads, adv, steps, dt, filter)
}

/// The portable kernel: 4 lanes, unfused arithmetic.
fn run_block_portable(
    lp: &LaneParams<4>,
    roads: &[&RoadProfile; 4],
    adv: &Lane<4>,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane<4>; REDUCTION_COUNT] {
    run_block::<Plain, 4>(lp, roads, adv, steps, dt, filter)
}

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

    fn label(self) -> &'static str {
        match self {
            Self::Avx512 => "AVX-512 FMA, 8 lanes",
            Self::Avx2 => "AVX2 FMA, 4 lanes",
            Self::Portable => "portable, 4 lanes",
        }
    }
}

/// Runs every block of the batch through `kernel`, in parallel.
fn evaluate_blocks<const L: usize>(batch: &Batch, kernel: Kernel<L>) -> Vec<Metrics> {
    let n_scen = batch.scenarios().len();
    let total = batch.len();
    let adv: Vec<f64> = (0..n_scen).map(|s| batch.half_step_advance(s)).collect();
    let mut out = vec![Metrics::blown_up(); total];
    out.par_chunks_mut(L).enumerate().for_each(|(block, rows)| {
        // A short last block repeats its last run in the spare lanes.
        let job = |l: usize| (block * L + l).min(total - 1);
        let designs: [&Params; L] = std::array::from_fn(|l| &batch.designs()[job(l) / n_scen]);
        let roads: [&RoadProfile; L] = std::array::from_fn(|l| batch.road_of(job(l) % n_scen));
        let adv_lanes: Lane<L> = std::array::from_fn(|l| adv[job(l) % n_scen]);
        let lp = LaneParams::new(&designs);
        let red = kernel(
            &lp,
            &roads,
            &adv_lanes,
            batch.steps(),
            batch.settings().dt,
            batch.filter(),
        );
        for (l, row) in rows.iter_mut().enumerate() {
            let lane_red: [f64; REDUCTION_COUNT] = std::array::from_fn(|k| red[k][l]);
            *row = Metrics::from_reductions(
                &lane_red,
                batch.steps(),
                batch.settings().dt,
                &batch.settings().limits,
            );
        }
    });
    out
}

/// The CPU backend.
#[derive(Clone, Debug)]
pub struct CpuEvaluator {
    kernel: KernelChoice,
}

impl Default for CpuEvaluator {
    fn default() -> Self {
        Self {
            kernel: KernelChoice::detect(),
        }
    }
}

impl CpuEvaluator {
    /// The backend with the fastest kernel this CPU supports.
    pub fn new() -> Self {
        Self::default()
    }

    /// The backend with a given kernel, if this CPU can run it (tests compare kernels).
    pub fn with_kernel(kernel: KernelChoice) -> Option<Self> {
        let best = KernelChoice::detect();
        let ok = match kernel {
            KernelChoice::Portable => true,
            KernelChoice::Avx2 => best != KernelChoice::Portable,
            KernelChoice::Avx512 => best == KernelChoice::Avx512,
        };
        ok.then_some(Self { kernel })
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!(
            "cpu (f64, {} threads, {})",
            rayon::current_num_threads(),
            self.kernel.label()
        )
    }

    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        if batch.is_empty() {
            return Ok(Vec::new());
        }
        Ok(match self.kernel {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `with_kernel`/`detect` chose this kernel only where the CPU has AVX-512 and FMA.
            KernelChoice::Avx512 => evaluate_blocks::<8>(batch, |lp, r, a, n, dt, f| unsafe {
                run_block_avx512(lp, r, a, n, dt, f)
            }),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX2 and FMA.
            KernelChoice::Avx2 => evaluate_blocks::<4>(batch, |lp, r, a, n, dt, f| unsafe {
                run_block_avx2(lp, r, a, n, dt, f)
            }),
            _ => evaluate_blocks::<4>(batch, run_block_portable),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{simulate_reference, RunSettings, Scenario};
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
            let Some(cpu) = CpuEvaluator::with_kernel(kernel) else {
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
