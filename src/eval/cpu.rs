//! The multithreaded f64 CPU backend. Runs are packed [`LANES`] at a time into structure-of-
//! arrays blocks (`[f64; LANES]` per state, parameter and accumulator) so that the compiler
//! vectorises the RK4 arithmetic across runs; rayon spreads blocks over the cores. The time
//! loop allocates nothing. The arithmetic is [`crate::model`]'s, lane by lane; a unit test
//! holds it to the scalar reference.

use super::{Batch, Evaluator};
use crate::error::Result;
use crate::metrics::{r, Metrics, REDUCTION_COUNT};
use crate::model::{p, Params, DAMPING_INDEX, DOF, MASS_INDEX, STIFFNESS_INDEX};
use crate::road::RoadProfile;
use crate::weighting::{WkFilter, SECTIONS};
use rayon::prelude::*;

/// Runs per SIMD block. 4 f64 fill one AVX2 register; wider blocks run out of registers and
/// spill. Measured on the 2-core Xeon (AVX-512) with `ridepop bench --designs 2000`: 2 lanes
/// 2 247/s, 4 lanes 3 549/s, 8 lanes 1 441/s, 16 lanes 1 841/s.
pub const LANES: usize = 4;

type Lane = [f64; LANES];
const ZERO: Lane = [0.0; LANES];

/// Per-lane parameters, pre-digested for the inner loop.
struct LaneParams {
    inv_m: [Lane; DOF],
    /// Linear stiffness of the element below body i (i = 0: tyre).
    k: [Lane; DOF],
    /// Damping of the element below body i (i = 0 unused: the tyre is undamped).
    c: [Lane; DOF],
    k_tnl: Lane,
    k_snl: Lane,
}

impl LaneParams {
    fn new(designs: &[&Params; LANES]) -> Self {
        let mut lp = Self {
            inv_m: [ZERO; DOF],
            k: [ZERO; DOF],
            c: [ZERO; DOF],
            k_tnl: ZERO,
            k_snl: ZERO,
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

/// The 16 states of LANES runs (coordinates as in [`crate::model`]).
#[derive(Clone, Copy)]
struct LaneState {
    pos: [Lane; DOF],
    vel: [Lane; DOF],
}

/// Accelerations of every lane: [`crate::model::derivatives`] across lanes.
#[inline(always)]
fn derivatives(lp: &LaneParams, s: &LaneState, road: &Lane, a: &mut [Lane; DOF]) {
    for l in 0..LANES {
        let pos = |i: usize| s.pos[i][l];
        let vel = |i: usize| s.vel[i][l];
        let d_t = pos(0) - road[l];
        let d_s = pos(1);
        let f_tyre = -lp.k[0][l] * d_t + lp.k_tnl[l] * d_t * d_t;
        let f_susp =
            lp.k[1][l] * d_s + lp.c[1][l] * (vel(1) - vel(0)) + lp.k_snl[l] * d_s * d_s * d_s;
        let mut f = [0.0; DOF];
        for i in 2..DOF {
            f[i] = lp.k[i][l] * pos(i) + lp.c[i][l] * (vel(i) - vel(i - 1));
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
fn pos_rate(vel: &[Lane; DOF], out: &mut [Lane; DOF]) {
    for l in 0..LANES {
        out[0][l] = vel[0][l];
        for i in 1..DOF {
            out[i][l] = vel[i][l] - vel[i - 1][l];
        }
    }
}

/// `base + h·(dpos, dvel)`.
#[inline(always)]
fn offset(base: &LaneState, h: f64, dpos: &[Lane; DOF], dvel: &[Lane; DOF]) -> LaneState {
    let mut out = *base;
    for i in 0..DOF {
        for l in 0..LANES {
            out.pos[i][l] += h * dpos[i][l];
            out.vel[i][l] += h * dvel[i][l];
        }
    }
    out
}

/// W_k cascade state for LANES signals.
#[derive(Clone, Copy)]
struct LaneWk {
    z: [[Lane; 2]; SECTIONS],
}

#[inline(always)]
fn weight(filter: &WkFilter, st: &mut LaneWk, x: &Lane) -> Lane {
    let mut y = *x;
    for (b, z) in filter.sections.iter().zip(st.z.iter_mut()) {
        for l in 0..LANES {
            let out = b.b0 * y[l] + z[0][l];
            z[0][l] = b.b1 * y[l] - b.a1 * out + z[1][l];
            z[1][l] = b.b2 * y[l] - b.a2 * out;
            y[l] = out;
        }
    }
    y
}

/// Road heights at half step `m` for every lane.
#[inline(always)]
fn road_at(roads: &[&RoadProfile; LANES], adv: &Lane, m: usize) -> Lane {
    let mut z = ZERO;
    let mf = m as f64;
    for l in 0..LANES {
        z[l] = roads[l].at_grid(mf * adv[l]);
    }
    z
}

/// Integrates LANES runs for `steps` steps and returns their reductions.
#[inline(always)]
fn run_block(
    lp: &LaneParams,
    roads: &[&RoadProfile; LANES],
    adv: &Lane,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane; REDUCTION_COUNT] {
    let mut state = LaneState {
        pos: [ZERO; DOF],
        vel: [ZERO; DOF],
    };
    let mut z0 = road_at(roads, adv, 0);
    state.pos[0] = z0;
    let mut head = LaneWk {
        z: [[ZERO; 2]; SECTIONS],
    };
    let mut sprung = head;
    let mut red = [ZERO; REDUCTION_COUNT];
    let (mut k1v, mut k2v, mut k3v, mut k4v) = ([ZERO; DOF], [ZERO; DOF], [ZERO; DOF], [ZERO; DOF]);
    let (mut k1p, mut k2p, mut k3p, mut k4p) = ([ZERO; DOF], [ZERO; DOF], [ZERO; DOF], [ZERO; DOF]);
    let half = 0.5 * dt;
    let sixth = dt / 6.0;
    for n in 0..steps {
        let z_half = road_at(roads, adv, 2 * n + 1);
        let z1 = road_at(roads, adv, 2 * n + 2);

        derivatives(lp, &state, &z0, &mut k1v);
        pos_rate(&state.vel, &mut k1p);

        // Sample n: k1 accelerations and the state at t_n (SPEC §3).
        let a_wh = weight(filter, &mut head, &k1v[7]);
        let a_ws = weight(filter, &mut sprung, &k1v[1]);
        for l in 0..LANES {
            let awh2 = a_wh[l] * a_wh[l];
            let susp = state.pos[1][l];
            let tyre = state.pos[0][l] - z0[l];
            let seat = k1v[3][l];
            red[r::SUM_AWH2][l] += awh2;
            red[r::SUM_AWH4][l] += awh2 * awh2;
            red[r::SUM_AH2][l] += k1v[7][l] * k1v[7][l];
            red[r::SUM_AUT2][l] += k1v[6][l] * k1v[6][l];
            red[r::SUM_ASEAT2][l] += seat * seat;
            red[r::SUM_SUSP2][l] += susp * susp;
            red[r::SUM_TYRE2][l] += tyre * tyre;
            red[r::SUM_AWS2][l] += a_ws[l] * a_ws[l];
            // A NaN here is caught by the sums, which propagate it.
            let m = |acc: f64, v: f64| if v.abs() > acc { v.abs() } else { acc };
            red[r::MAX_AWH][l] = m(red[r::MAX_AWH][l], a_wh[l]);
            red[r::MAX_ASEAT][l] = m(red[r::MAX_ASEAT][l], seat);
            red[r::MAX_SUSP][l] = m(red[r::MAX_SUSP][l], susp);
            red[r::MAX_TYRE][l] = m(red[r::MAX_TYRE][l], tyre);
        }

        let s2 = offset(&state, half, &k1p, &k1v);
        derivatives(lp, &s2, &z_half, &mut k2v);
        pos_rate(&s2.vel, &mut k2p);
        let s3 = offset(&state, half, &k2p, &k2v);
        derivatives(lp, &s3, &z_half, &mut k3v);
        pos_rate(&s3.vel, &mut k3p);
        let s4 = offset(&state, dt, &k3p, &k3v);
        derivatives(lp, &s4, &z1, &mut k4v);
        pos_rate(&s4.vel, &mut k4p);
        for i in 0..DOF {
            for l in 0..LANES {
                state.pos[i][l] +=
                    sixth * (k1p[i][l] + 2.0 * k2p[i][l] + 2.0 * k3p[i][l] + k4p[i][l]);
                state.vel[i][l] +=
                    sixth * (k1v[i][l] + 2.0 * k2v[i][l] + 2.0 * k3v[i][l] + k4v[i][l]);
            }
        }
        z0 = z1;
    }
    red
}

/// Compiled with AVX-512/AVX2 + FMA enabled; chosen at run time where the CPU has them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_block_avx512(
    lp: &LaneParams,
    roads: &[&RoadProfile; LANES],
    adv: &Lane,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane; REDUCTION_COUNT] {
    run_block(lp, roads, adv, steps, dt, filter)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_block_avx2(
    lp: &LaneParams,
    roads: &[&RoadProfile; LANES],
    adv: &Lane,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane; REDUCTION_COUNT] {
    run_block(lp, roads, adv, steps, dt, filter)
}

fn run_block_dispatch(
    lp: &LaneParams,
    roads: &[&RoadProfile; LANES],
    adv: &Lane,
    steps: usize,
    dt: f64,
    filter: &WkFilter,
) -> [Lane; REDUCTION_COUNT] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the features were detected on this CPU just above.
            return unsafe { run_block_avx512(lp, roads, adv, steps, dt, filter) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected on this CPU just above.
            return unsafe { run_block_avx2(lp, roads, adv, steps, dt, filter) };
        }
    }
    run_block(lp, roads, adv, steps, dt, filter)
}

/// The CPU backend.
#[derive(Clone, Debug, Default)]
pub struct CpuEvaluator {
    _private: (),
}

impl CpuEvaluator {
    pub fn new() -> Self {
        Self::default()
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!(
            "cpu (f64, {} threads, {LANES} lanes)",
            rayon::current_num_threads()
        )
    }

    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        let n_scen = batch.scenarios.len();
        let total = batch.len();
        let adv: Vec<f64> = (0..n_scen).map(|s| batch.half_step_advance(s)).collect();
        let mut out = vec![Metrics::blown_up(); total];
        out.par_chunks_mut(LANES)
            .enumerate()
            .for_each(|(block, rows)| {
                // A short last block repeats its last run in the spare lanes.
                let job = |l: usize| (block * LANES + l).min(total - 1);
                let designs: [&Params; LANES] =
                    std::array::from_fn(|l| &batch.designs[job(l) / n_scen]);
                let roads: [&RoadProfile; LANES] =
                    std::array::from_fn(|l| &batch.roads[batch.scenario_road[job(l) % n_scen]]);
                let adv_lanes: Lane = std::array::from_fn(|l| adv[job(l) % n_scen]);
                let lp = LaneParams::new(&designs);
                let red = run_block_dispatch(
                    &lp,
                    &roads,
                    &adv_lanes,
                    batch.steps,
                    batch.settings.dt,
                    &batch.filter,
                );
                for (l, row) in rows.iter_mut().enumerate() {
                    let lane_red: [f64; REDUCTION_COUNT] = std::array::from_fn(|k| red[k][l]);
                    *row = Metrics::from_reductions(
                        &lane_red,
                        batch.steps,
                        batch.settings.dt,
                        &batch.settings.limits,
                    );
                }
            });
        Ok(out)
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
        let fast = CpuEvaluator::new().evaluate(&batch).unwrap();
        for d in 0..batch.designs.len() {
            for s in 0..2 {
                let reference = simulate_reference(&batch, d, s, None);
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
