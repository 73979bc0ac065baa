//! The one definition of the model's arithmetic, generic over the number type: SPEC §1's
//! accelerations, §3's RK4 step, §4's W_k filter step and §5's running reductions. The f64
//! scalar instance (unfused, two roundings per multiply-add) is the reference
//! ([`crate::model::rk4_step`], [`crate::metrics::Accumulator`]); the CPU backend runs the
//! same functions several runs per SIMD register, on the x86 register types of [`x86`]
//! (written with the `core::arch` intrinsics, so every operation is one instruction) or on
//! the portable [`Lanes`] arrays elsewhere. The WGSL in
//! `shaders/simulate.wgsl` is the only other copy of these equations.
//!
//! Units: positions in m, velocities in m/s, accelerations in m/s², dt in s.

use crate::metrics::{r, REDUCTION_COUNT};
use crate::model::{body, p, Params, DAMPING_INDEX, DOF, MASS_INDEX, STIFFNESS_INDEX};
use crate::weighting::{Biquad, DeltaBiquad, WkFilter, SECTIONS};
use std::ops::{Add, Mul, Neg, Sub};

pub mod count;
#[cfg(target_arch = "x86_64")]
pub mod x86;

/// A number the equations run on: f64 (the reference) or a lane vector of f64 or f32.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// Every lane set to `v` (rounded to the lane type).
    fn splat(v: f64) -> Self;
    /// `self·b + c`: one rounding in the FMA lane kernels, two in the scalar reference.
    fn mad(self, b: Self, c: Self) -> Self;
    /// `max(acc, |self|)` lane by lane; a NaN in `self` gives NaN. A NaN `acc` stays NaN in
    /// the scalar and in [`Lanes`]; the x86 lane types let a finite `self` replace it (one
    /// instruction fewer), which no kernel meets: a quantity that turned NaN stays NaN.
    fn max_abs(self, acc: Self) -> Self;
    /// A force over a mass: `self / m` in the reference, `self · inv_m` in the lane kernels
    /// (a SIMD division costs some 30 multiplies).
    fn per_mass(self, m: Self, inv_m: Self) -> Self;
    /// `scale · (self / m) + c`, a force's acceleration scaled and added: the reference
    /// divides, multiplies and adds (as the RK4 formula reads), the lane kernels do one
    /// multiply-add by `scaled_inv_m` = scale/m, formed once per run.
    fn per_mass_mad(self, scale: Self, m: Self, scaled_inv_m: Self, c: Self) -> Self;
    /// The f64 counterpart the totals are kept in (itself for f64).
    type Wide: Real;
    fn widen(self) -> Self::Wide;
    /// Lane `l` as f64 (the scalar has one lane, 0).
    fn lane(self, l: usize) -> f64;
    /// Runs side by side (1 for the scalar).
    const LANES: usize;
    /// Whether sums and polynomials may be regrouped for the fewest operations (the
    /// kernels: the force laws in Horner form, a stage's spring forces from the step's
    /// (`stage_springs`), W_k's state updates as multiply-adds), or are evaluated term by
    /// term as SPEC writes them (the f64 reference, which the golden table pins to 1e-12).
    /// The two differ by rounding only.
    const REASSOCIATE: bool;
    /// Whether a regrouping kernel builds its velocity sum from the step's velocities
    /// (`s.vel + dt/6·(a1 + 2·a2 + 2·a3)`), so that the update adds dt/6·a4 in one
    /// multiply-add: true for f64 lanes. False for f32 lanes, where the sum's three more
    /// roundings at the velocities' magnitude doubled the error against f64 (vdv_h 2.8e-6
    /// against 1.5e-6 on 200 designs) and saved no time; false for the reference.
    const SUM_FROM_STATE: bool;
    /// Lane l set to `value(l)` (rounded to the lane type).
    fn from_lanes(value: impl Fn(usize) -> f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn mad(self, b: Self, c: Self) -> Self {
        self * b + c
    }
    #[inline(always)]
    fn max_abs(self, acc: Self) -> Self {
        let m = self.abs();
        if m > acc || m.is_nan() {
            m
        } else {
            acc
        }
    }
    #[inline(always)]
    fn per_mass(self, m: Self, _: Self) -> Self {
        self / m
    }
    #[inline(always)]
    fn per_mass_mad(self, scale: Self, m: Self, _: Self, c: Self) -> Self {
        scale.mad(self / m, c)
    }
    type Wide = f64;
    #[inline(always)]
    fn widen(self) -> f64 {
        self
    }
    fn lane(self, _: usize) -> f64 {
        self
    }
    const LANES: usize = 1;
    const REASSOCIATE: bool = false;
    const SUM_FROM_STATE: bool = false;
    fn from_lanes(value: impl Fn(usize) -> f64) -> Self {
        value(0)
    }
}

/// An element type of [`Lanes`]: f64 or f32.
pub trait Element:
    Copy
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
{
    /// Whether this is f64 (else f32).
    const IS_F64: bool;
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn mul_add(self, b: Self, c: Self) -> Self;
    fn abs(self) -> Self;
    fn is_nan(self) -> bool;
}

macro_rules! element {
    ($t:ty, $is_f64:literal) => {
        impl Element for $t {
            const IS_F64: bool = $is_f64;
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn mul_add(self, b: Self, c: Self) -> Self {
                <$t>::mul_add(self, b, c)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
        }
    };
}
element!(f64, true);
element!(f32, false);

/// `L` runs side by side, one per lane: the compiler maps each operation to SIMD
/// instructions (8 f64 or 16 f32 lanes fill an AVX-512 register). `FUSED` picks fused
/// multiply-adds (only where the CPU has FMA: a software `fma` call is far slower).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<T, const L: usize, const FUSED: bool>(pub [T; L]);

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Element, const L: usize, const F: bool> $tr for Lanes<T, L, F> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut out = self.0;
                for l in 0..L {
                    out[l] = self.0[l] $op o.0[l];
                }
                Self(out)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);

impl<T: Element, const L: usize, const F: bool> Neg for Lanes<T, L, F> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut out = self.0;
        for l in 0..L {
            out[l] = -self.0[l];
        }
        Self(out)
    }
}

impl<T: Element, const L: usize, const F: bool> Real for Lanes<T, L, F> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Self([T::from_f64(v); L])
    }
    #[inline(always)]
    fn mad(self, b: Self, c: Self) -> Self {
        let mut out = self.0;
        for l in 0..L {
            out[l] = if F {
                self.0[l].mul_add(b.0[l], c.0[l])
            } else {
                self.0[l] * b.0[l] + c.0[l]
            };
        }
        Self(out)
    }
    #[inline(always)]
    fn max_abs(self, acc: Self) -> Self {
        let mut out = acc.0;
        for l in 0..L {
            let m = self.0[l].abs();
            if m > acc.0[l] || m.is_nan() {
                out[l] = m;
            }
        }
        Self(out)
    }
    #[inline(always)]
    fn per_mass(self, _: Self, inv_m: Self) -> Self {
        self * inv_m
    }
    #[inline(always)]
    fn per_mass_mad(self, _: Self, _: Self, scaled_inv_m: Self, c: Self) -> Self {
        self.mad(scaled_inv_m, c)
    }
    type Wide = Lanes<f64, L, F>;
    #[inline(always)]
    fn widen(self) -> Self::Wide {
        Lanes(self.0.map(T::to_f64))
    }
    fn lane(self, l: usize) -> f64 {
        self.0[l].to_f64()
    }
    const LANES: usize = L;
    const REASSOCIATE: bool = true;
    const SUM_FROM_STATE: bool = T::IS_F64;
    fn from_lanes(value: impl Fn(usize) -> f64) -> Self {
        Self(std::array::from_fn(|l| T::from_f64(value(l))))
    }
}

/// A design's parameters digested for the time loop (for each lane in a lane type).
#[derive(Clone, Copy, Debug)]
pub struct Coefficients<R> {
    /// Mass of body i (kg).
    pub m: [R; DOF],
    /// 1/m of body i (1/kg).
    pub inv_m: [R; DOF],
    /// Linear stiffness of the element below body i (N/m; i = 0: the tyre).
    pub k: [R; DOF],
    /// Damping of the element below body i (N·s/m; i = 0 unused: the tyre is undamped).
    pub c: [R; DOF],
    /// Quadratic tyre stiffness (N/m²).
    pub k_tnl: R,
    /// Cubic suspension stiffness (N/m³).
    pub k_snl: R,
}

impl<R: Real> Coefficients<R> {
    /// Builds each coefficient from `value(parameter index)`, computed in f64 and then
    /// rounded to `R` (for lanes, `value` assembles one value per lane).
    #[inline(always)]
    pub fn from_fn(value: impl Fn(&dyn Fn(&Params) -> f64) -> R) -> Self {
        Self {
            m: per_body(|i| value(&|d| d.get(MASS_INDEX[i]))),
            inv_m: per_body(|i| value(&|d| 1.0 / d.get(MASS_INDEX[i]))),
            k: per_body(|i| value(&|d| d.get(STIFFNESS_INDEX[i]))),
            c: per_body(|i| value(&|d| DAMPING_INDEX[i].map_or(0.0, |j| d.get(j)))),
            k_tnl: value(&|d| d.get(p::K_TNL)),
            k_snl: value(&|d| d.get(p::K_SNL)),
        }
    }
}

impl Coefficients<f64> {
    pub fn of(params: &Params) -> Self {
        Self::from_fn(|f| f(params))
    }
}

/// The 16 states of SPEC §1 (`pos[0] = x_us`, `pos[i] = x_i − x_{i−1}` for i ≥ 1, and their
/// rates). In the kernels ([`Real::REASSOCIATE`]) `pos[i]` for i ≥ 2 is that element's
/// spring force k_i·(x_i − x_{i−1}) (N) instead ([`rk4_step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion<R> {
    pub pos: [R; DOF],
    pub vel: [R; DOF],
}

impl<R: Real> Motion<R> {
    /// At rest on road height `z0`: the unsprung mass on the road, every element unloaded.
    pub fn at_rest(z0: R) -> Self {
        let mut pos = [R::splat(0.0); DOF];
        pos[0] = z0;
        Self {
            pos,
            vel: [R::splat(0.0); DOF],
        }
    }
}

/// `[f(0), …, f(DOF − 1)]`, built by a loop that is always inlined. `std::array::from_fn`
/// is not: where LLVM left it out of line (in a 16-lane f64 kernel tried in session 6), the
/// intrinsics in its closure lost the kernel's target features and became calls, 6× slower.
#[inline(always)]
fn per_body<R: Real>(mut f: impl FnMut(usize) -> R) -> [R; DOF] {
    let mut out = [R::splat(0.0); DOF];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}

/// Net forces on the bodies (N) over road height `road` (m): SPEC §1's right-hand sides
/// before the division by the masses. `deflection` holds the tyre's and the suspension's
/// (`pos[0]`, `pos[1]`, m), `springs[i]` the linear spring force `k_i·pos_i` of element
/// i ≥ 2 (N; entries 0 and 1 unused), and `q` the position rates (from [`position_rates`];
/// `q[i]`, i ≥ 1, is the rate of element i's deflection, m/s).
#[inline(always)]
fn net_forces<R: Real>(
    co: &Coefficients<R>,
    deflection: [R; 2],
    springs: &[R; DOF],
    q: &[R; DOF],
    road: R,
) -> [R; DOF] {
    let d_t = deflection[0] - road;
    let d_s = deflection[1];
    // Tyre −k_t·d + k_tnl·d², suspension k_s·d + c_s·ḋ + k_snl·d³ (upward on the body
    // below); in Horner form d·(k_tnl·d − k_t) and d·(k_snl·d² + k_s) + c_s·ḋ, two
    // operations fewer.
    let (f_tyre, f_susp) = if R::REASSOCIATE {
        (
            co.k_tnl.mad(d_t, -co.k[0]) * d_t,
            (co.k_snl * d_s).mad(d_s, co.k[1]).mad(d_s, co.c[1] * q[1]),
        )
    } else {
        (
            (co.k_tnl * d_t).mad(d_t, -(co.k[0] * d_t)),
            (co.k_snl * d_s * d_s).mad(d_s, co.c[1].mad(q[1], co.k[1] * d_s)),
        )
    };
    // Element forces F_i above the sprung mass.
    let mut f = [R::splat(0.0); DOF];
    for i in 2..DOF {
        f[i] = co.c[i].mad(q[i], springs[i]);
    }
    let mut net = [R::splat(0.0); DOF];
    net[0] = f_tyre + f_susp;
    net[1] = f[2] - f_susp;
    for i in 2..DOF - 1 {
        net[i] = f[i + 1] - f[i];
    }
    net[DOF - 1] = -f[DOF - 1];
    net
}

/// The linear spring forces `k_i·pos_i` (N) of the elements i ≥ 2 at positions `pos`
/// (entries 0 and 1, the tyre and the suspension, are left 0).
#[inline(always)]
fn spring_forces<R: Real>(co: &Coefficients<R>, pos: &[R; DOF]) -> [R; DOF] {
    per_body(|i| {
        if i < 2 {
            R::splat(0.0)
        } else {
            co.k[i] * pos[i]
        }
    })
}

/// Accelerations `a_us … a_h` (m/s²) at `(pos, vel)` over road height `road` (m): SPEC §1.
/// Twin: `derivatives` in `shaders/simulate.wgsl`.
#[inline(always)]
pub fn accelerations<R: Real>(
    co: &Coefficients<R>,
    pos: &[R; DOF],
    vel: &[R; DOF],
    road: R,
) -> [R; DOF] {
    let springs = spring_forces(co, pos);
    let net = net_forces(co, [pos[0], pos[1]], &springs, &position_rates(vel), road);
    per_body(|i| net[i].per_mass(co.m[i], co.inv_m[i]))
}

/// Position rates: `d pos0/dt = v0`, `d pos_i/dt = v_i − v_{i−1}`.
#[inline(always)]
fn position_rates<R: Real>(vel: &[R; DOF]) -> [R; DOF] {
    let mut q = *vel;
    for i in 1..DOF {
        q[i] = vel[i] - vel[i - 1];
    }
    q
}

/// How far a stage's state lies ahead of the step's start: `ahead` (dt/2 or dt, s), with
/// each body's 1/m and each element's k scaled by it, for the kernels' one-multiply-add
/// stage updates.
#[derive(Clone, Copy, Debug)]
struct Stride<R> {
    /// dt/2 or dt (s).
    ahead: R,
    /// ahead/m_i (s/kg).
    inv_m: [R; DOF],
    /// k_i·ahead (N·s/m).
    k: [R; DOF],
}

impl<R: Real> Stride<R> {
    #[inline(always)]
    fn new(ahead: R, co: &Coefficients<R>) -> Self {
        Self {
            ahead,
            inv_m: per_body(|i| ahead * co.inv_m[i]),
            k: per_body(|i| ahead * co.k[i]),
        }
    }

    /// The tyre's and the suspension's deflections (m) at `s_pos + ahead·q`.
    #[inline(always)]
    fn deflection(&self, s_pos: &[R; DOF], q: &[R; DOF]) -> [R; 2] {
        [
            self.ahead.mad(q[0], s_pos[0]),
            self.ahead.mad(q[1], s_pos[1]),
        ]
    }
}

/// The step sizes an RK4 step uses, formed once per run for the design(s) of its
/// coefficients: dt/6 and its multiples by k and 1/m, the weights of the stages in the
/// velocity sum, and the strides to the half step and to the full step.
#[derive(Clone, Copy, Debug)]
pub struct Steps<R> {
    /// dt/6 (s).
    sixth: R,
    /// The update's factor for each position state: dt/6 (s) for a deflection, and
    /// k_i·dt/6 (N·s/m) for the spring forces the kernels hold as state (i ≥ 2).
    state_sixth: [R; DOF],
    /// The weight of stages 2 and 3's net forces in the velocity sum: 2/m_i (1/kg), or
    /// dt/(3·m_i) (s/kg) where the sum starts from the step's velocities and is scaled by
    /// dt/6 as it goes ([`Real::SUM_FROM_STATE`]). The reference divides by m itself.
    mid_inv_m: [R; DOF],
    /// dt/(6·m_i) (s/kg): the weight of stages 1 and 4 in a velocity sum from the state.
    sixth_inv_m: [R; DOF],
    /// Stages 2 and 3 lie dt/2 ahead.
    to_half: Stride<R>,
    /// Stage 4 lies dt ahead.
    to_end: Stride<R>,
}

impl<R: Real> Steps<R> {
    /// Steps of `dt_s` (s) for the design(s) of `co`. Always inlined, like everything the
    /// kernels call: out of line, its lane arithmetic would lose the kernel's target
    /// features and become calls.
    #[inline(always)]
    pub fn new(dt_s: f64, co: &Coefficients<R>) -> Self {
        let two = R::splat(2.0);
        let sixth = R::splat(dt_s / 6.0);
        let stage_weight = if R::SUM_FROM_STATE { two * sixth } else { two };
        Self {
            sixth,
            state_sixth: per_body(|i| {
                if R::REASSOCIATE && i >= 2 {
                    sixth * co.k[i]
                } else {
                    sixth
                }
            }),
            mid_inv_m: per_body(|i| stage_weight * co.inv_m[i]),
            sixth_inv_m: per_body(|i| sixth * co.inv_m[i]),
            to_half: Stride::new(R::splat(0.5 * dt_s), co),
            to_end: Stride::new(R::splat(dt_s), co),
        }
    }
}

/// The linear spring forces (N) at a stage whose positions are `s_pos + from.ahead·q_prev`.
/// The reference forms each position and multiplies by k_i, as the formula reads; the kernels
/// add `(k_i·ahead)·q_prev` to the step's `k_i·s_pos` (`k_pos`), one multiply-add, and never
/// form the stage's positions above the suspension.
#[inline(always)]
fn stage_springs<R: Real>(
    co: &Coefficients<R>,
    s_pos: &[R; DOF],
    k_pos: &[R; DOF],
    from: &Stride<R>,
    q_prev: &[R; DOF],
) -> [R; DOF] {
    per_body(|i| {
        if i < 2 {
            R::splat(0.0)
        } else if R::REASSOCIATE {
            from.k[i].mad(q_prev[i], k_pos[i])
        } else {
            co.k[i] * from.ahead.mad(q_prev[i], s_pos[i])
        }
    })
}

/// One classic RK4 step of SPEC §3 from `s`, with the road at `t_n`, `t_n + dt/2` and
/// `t_n + dt`: `s + dt/6·(k1 + 2·k2 + 2·k3 + k4)`. The sum of the rates is accumulated as
/// each stage is computed (in that order, so the reference rounds as the formula reads), so
/// no stage's rates outlive the next stage. In the kernels, after k1 a stage's accelerations
/// are never formed on their own: each use of one (`2·a` into the sum, `dt/2·a` or `dt·a`
/// into the next stage, `a` into the last sum) is one multiply-add of the net force by a
/// scaled 1/m ([`Real::per_mass_mad`]); and of a stage's positions only the tyre's and the
/// suspension's are formed (`stage_springs`). And the kernels' state holds, for each
/// element above the suspension (i ≥ 2), its spring force k_i·pos_i (N) in `s.pos[i]` in
/// place of the deflection (zero at rest either way; no sample reads it), so no step
/// multiplies a position by k_i: it moves the force by (k_i·dt/6)·rates. The f64 kernels
/// also build the velocity sum from the step's velocities ([`Real::SUM_FROM_STATE`]).
/// `at_k1(state, k1 accelerations)` sees the sample at t_n before the state moves on; the
/// f64 kernels form only the accelerations a [`Sample`] reads, and pass 0 for the others.
#[inline(always)]
pub fn rk4_step<R: Real>(
    co: &Coefficients<R>,
    s: &mut Motion<R>,
    road: [R; 3],
    h: &Steps<R>,
    mut at_k1: impl FnMut(&Motion<R>, &[R; DOF]),
) {
    let q1 = position_rates(&s.vel);
    // The kernels hold the spring forces k_i·pos_i of the elements above the suspension as
    // their state (see above), so they are not formed again here.
    let k_pos = if R::REASSOCIATE {
        s.pos
    } else {
        spring_forces(co, &s.pos)
    };
    let net = net_forces(co, [s.pos[0], s.pos[1]], &k_pos, &q1, road[0]);
    // Summing from the state, a kernel needs k1's accelerations only for the sample: the
    // other bodies' stay 0.
    let a1 = per_body(|i| {
        if R::SUM_FROM_STATE && !Sample::<R>::READS[i] {
            R::splat(0.0)
        } else {
            net[i].per_mass(co.m[i], co.inv_m[i])
        }
    });
    at_k1(s, &a1);
    // The f64 kernels' velocity sum is s.vel + dt/6·(a1 + 2·a2 + 2·a3) as it goes, so that
    // the update adds dt/6·a4 in one multiply-add ([`Real::SUM_FROM_STATE`]); the others sum
    // the rates and then scale.
    let mut sum = Motion {
        pos: q1,
        vel: if R::SUM_FROM_STATE {
            per_body(|i| net[i].mad(h.sixth_inv_m[i], s.vel[i]))
        } else {
            a1
        },
    };
    // The stage's tyre and suspension deflections and velocities, the stride they were
    // formed with and the rates they were formed from (`s + from.ahead·rates`).
    let mut deflection = h.to_half.deflection(&s.pos, &q1);
    let mut vel =
        per_body(|i| net[i].per_mass_mad(h.to_half.ahead, co.m[i], h.to_half.inv_m[i], s.vel[i]));
    let (mut from, mut q_prev) = (&h.to_half, q1);
    let two = R::splat(2.0);
    for (next, road_at) in [(&h.to_half, road[1]), (&h.to_end, road[1])] {
        let q = position_rates(&vel);
        let springs = stage_springs(co, &s.pos, &k_pos, from, &q_prev);
        let net = net_forces(co, deflection, &springs, &q, road_at);
        for i in 0..DOF {
            sum.pos[i] = two.mad(q[i], sum.pos[i]);
            sum.vel[i] = net[i].per_mass_mad(two, co.m[i], h.mid_inv_m[i], sum.vel[i]);
            vel[i] = net[i].per_mass_mad(next.ahead, co.m[i], next.inv_m[i], s.vel[i]);
        }
        deflection = next.deflection(&s.pos, &q);
        (from, q_prev) = (next, q);
    }
    let q4 = position_rates(&vel);
    let springs = stage_springs(co, &s.pos, &k_pos, from, &q_prev);
    let net4 = net_forces(co, deflection, &springs, &q4, road[2]);
    let one = R::splat(1.0);
    for i in 0..DOF {
        s.pos[i] = h.state_sixth[i].mad(sum.pos[i] + q4[i], s.pos[i]);
        s.vel[i] = if R::SUM_FROM_STATE {
            net4[i].mad(h.sixth_inv_m[i], sum.vel[i])
        } else {
            let rates = net4[i].per_mass_mad(one, co.m[i], co.inv_m[i], sum.vel[i]);
            h.sixth.mad(rates, s.vel[i])
        };
    }
}

/// A realisation of W_k's four sections for number type `R`, with its running state.
pub trait Weighting<R: Real>: Copy {
    /// Delay line of one cascade.
    type State: Copy;
    fn zero(&self) -> Self::State;
    /// Filters one sample.
    fn step(&self, st: &mut Self::State, x: R) -> R;
}

/// W_k in transposed direct form II (the f64 form: its coefficients need f64's precision).
#[derive(Clone, Copy, Debug)]
pub struct DirectForm<R> {
    /// `(b0, b1, b2, a1, a2)` of each section.
    pub sections: [[R; 5]; SECTIONS],
}

impl<R: Real> DirectForm<R> {
    #[inline(always)]
    pub fn new(filter: &WkFilter) -> Self {
        Self {
            sections: filter
                .sections
                .map(|b: Biquad| [b.b0, b.b1, b.b2, b.a1, b.a2].map(R::splat)),
        }
    }
}

impl<R: Real> Weighting<R> for DirectForm<R> {
    type State = [[R; 2]; SECTIONS];
    fn zero(&self) -> Self::State {
        [[R::splat(0.0); 2]; SECTIONS]
    }
    #[inline(always)]
    fn step(&self, st: &mut Self::State, x: R) -> R {
        let mut y = x;
        for ([b0, b1, b2, a1, a2], z) in self.sections.iter().zip(st.iter_mut()) {
            let out = b0.mad(y, z[0]);
            // z₀ ← b₁·y − a₁·out + z₁, z₁ ← b₂·y − a₂·out. Regrouped, z₁ joins b₁·y first,
            // off the recurrence through `out`, and the update takes one operation fewer.
            z[0] = if R::REASSOCIATE {
                (-*a1).mad(out, b1.mad(y, z[1]))
            } else {
                b1.mad(y, -(*a1 * out)) + z[1]
            };
            z[1] = b2.mad(y, -(*a2 * out));
            y = out;
        }
        y
    }
}

/// W_k in delta-operator form ([`DeltaBiquad`]): the f32 form, as the GPU kernel runs it.
#[derive(Clone, Copy, Debug)]
pub struct DeltaForm<R> {
    /// `(d, g0, g1, α0, α1, T)` of each section.
    pub sections: [[R; 6]; SECTIONS],
}

impl<R: Real> DeltaForm<R> {
    #[inline(always)]
    pub fn new(filter: &WkFilter, dt: f64) -> Self {
        Self {
            sections: filter.sections.map(|b| {
                let d = DeltaBiquad::from_biquad(&b, dt);
                [d.d, d.g0, d.g1, d.alpha0, d.alpha1, d.t].map(R::splat)
            }),
        }
    }
}

impl<R: Real> Weighting<R> for DeltaForm<R> {
    type State = [[R; 2]; SECTIONS];
    fn zero(&self) -> Self::State {
        [[R::splat(0.0); 2]; SECTIONS]
    }
    #[inline(always)]
    fn step(&self, st: &mut Self::State, u: R) -> R {
        let mut v = u;
        for ([d, g0, g1, a0, a1, t], xi) in self.sections.iter().zip(st.iter_mut()) {
            let y = g1.mad(xi[1], g0.mad(xi[0], *d * v));
            let x1 = t.mad(xi[1], xi[0]);
            // The kernels subtract α0·ξ1 and α1·ξ2 with two multiply-adds.
            let drive = if R::REASSOCIATE {
                (-*a1).mad(xi[1], (-*a0).mad(xi[0], v))
            } else {
                v - *a0 * xi[0] - *a1 * xi[1]
            };
            let x2 = t.mad(drive, xi[1]);
            *xi = [x1, x2];
            v = y;
        }
        v
    }
}

/// The quantities one sample adds to the reductions (SPEC §5), each in its unit.
#[derive(Clone, Copy, Debug)]
pub struct Sample<R> {
    /// Head acceleration a_h (m/s²).
    pub a_h: R,
    /// Upper-torso acceleration a_ut (m/s²).
    pub a_ut: R,
    /// Cushion acceleration a_seat (m/s²).
    pub a_seat: R,
    /// Sprung-mass acceleration a_s (m/s²).
    pub a_s: R,
    /// Suspension travel x_s − x_us (m).
    pub susp: R,
    /// Tyre deflection x_us − x_r (m).
    pub tyre: R,
}

impl<R: Real> Sample<R> {
    /// The bodies whose accelerations [`Sample::of`] reads.
    pub const READS: [bool; DOF] = {
        let mut reads = [false; DOF];
        reads[body::HEAD] = true;
        reads[body::UPPER_TORSO] = true;
        reads[body::SEAT] = true;
        reads[body::SPRUNG] = true;
        reads
    };

    /// The sample at t_n from the state and the k1 accelerations of its step (of the
    /// bodies in [`Sample::READS`]).
    #[inline(always)]
    pub fn of(s: &Motion<R>, a: &[R; DOF], road: R) -> Self {
        Self {
            a_h: a[body::HEAD],
            a_ut: a[body::UPPER_TORSO],
            a_seat: a[body::SEAT],
            a_s: a[body::SPRUNG],
            susp: s.pos[body::SPRUNG],
            tyre: s.pos[body::UNSPRUNG] - road,
        }
    }
}

/// The running reductions of one run (or one per lane), with the two W_k cascades.
#[derive(Clone, Copy, Debug)]
pub struct Reductions<R, W: Weighting<R>>
where
    R: Real,
{
    pub values: [R; REDUCTION_COUNT],
    head: W::State,
    sprung: W::State,
}

impl<R: Real, W: Weighting<R>> Reductions<R, W> {
    pub fn new(w: &W) -> Self {
        Self {
            values: [R::splat(0.0); REDUCTION_COUNT],
            head: w.zero(),
            sprung: w.zero(),
        }
    }

    /// Adds one sample; returns the weighted head acceleration a_wh (m/s²).
    #[inline(always)]
    pub fn push(&mut self, w: &W, s: &Sample<R>) -> R {
        let a_wh = w.step(&mut self.head, s.a_h);
        let a_ws = w.step(&mut self.sprung, s.a_s);
        let v = &mut self.values;
        let awh2 = a_wh * a_wh;
        v[r::SUM_AWH2] = v[r::SUM_AWH2] + awh2;
        v[r::SUM_AWH4] = awh2.mad(awh2, v[r::SUM_AWH4]);
        v[r::SUM_AH2] = s.a_h.mad(s.a_h, v[r::SUM_AH2]);
        v[r::SUM_AUT2] = s.a_ut.mad(s.a_ut, v[r::SUM_AUT2]);
        v[r::SUM_ASEAT2] = s.a_seat.mad(s.a_seat, v[r::SUM_ASEAT2]);
        v[r::SUM_SUSP2] = s.susp.mad(s.susp, v[r::SUM_SUSP2]);
        v[r::SUM_TYRE2] = s.tyre.mad(s.tyre, v[r::SUM_TYRE2]);
        v[r::SUM_AWS2] = a_ws.mad(a_ws, v[r::SUM_AWS2]);
        v[r::MAX_AWH] = a_wh.max_abs(v[r::MAX_AWH]);
        v[r::MAX_ASEAT] = s.a_seat.max_abs(v[r::MAX_ASEAT]);
        v[r::MAX_SUSP] = s.susp.max_abs(v[r::MAX_SUSP]);
        v[r::MAX_TYRE] = s.tyre.max_abs(v[r::MAX_TYRE]);
        a_wh
    }

    /// Moves the sums into `totals` (kept in f64) and restarts them; the maxima go into
    /// `totals` too and keep running. Called every [`FLUSH_STEPS`] steps, so that no sum
    /// runs long in f32.
    #[inline(always)]
    pub fn flush(&mut self, totals: &mut [R::Wide; REDUCTION_COUNT]) {
        for k in 0..REDUCTION_COUNT {
            let v = self.values[k].widen();
            if is_max(k) {
                totals[k] = v.max_abs(totals[k]);
            } else {
                totals[k] = totals[k] + v;
                self.values[k] = R::splat(0.0);
            }
        }
    }
}

/// Steps between flushes of the running sums into f64 totals.
pub const FLUSH_STEPS: usize = 64;

/// Road heights for a run, or for each lane of a block of runs.
pub trait RoadSource<R> {
    /// Fills `buf[j]` with the height (m) at half step `first + j` (time `(first + j)·dt/2`).
    fn fill(&mut self, first: usize, buf: &mut [R]);
}

/// Integrates `steps` RK4 steps from rest and returns the reductions, in f64 (SPEC §3, §5).
///
/// It works a chunk of [`FLUSH_STEPS`] steps at a time: the road for the chunk is read into a
/// buffer (so the time loop only indexes an array it can check at compile time), the RK4 loop
/// stores each step's [`Sample`], and a second loop runs W_k and the reductions over them.
/// Split so, each loop's values fit the registers better than the two together (W_k's state
/// and the reductions are off the RK4 critical path anyway).
///
/// `at_sample(n, state, k1, road)` sees the sample at t_n before its step and
/// `at_weighted(n, a_wh)` its weighted head acceleration (the reference's time series; the
/// kernels pass no-ops that compile away).
#[inline(always)]
pub fn run<R: Real, W: Weighting<R>>(
    co: &Coefficients<R>,
    w: &W,
    h: &Steps<R>,
    steps: usize,
    road: &mut impl RoadSource<R>,
    mut at_sample: impl FnMut(usize, &Motion<R>, &[R; DOF], R),
    mut at_weighted: impl FnMut(usize, R),
) -> [R::Wide; REDUCTION_COUNT] {
    let mut buf = [R::splat(0.0); 2 * FLUSH_STEPS + 1];
    road.fill(0, &mut buf[..1]);
    let mut s = Motion::at_rest(buf[0]);
    let zero = R::splat(0.0);
    let mut samples = [Sample {
        a_h: zero,
        a_ut: zero,
        a_seat: zero,
        a_s: zero,
        susp: zero,
        tyre: zero,
    }; FLUSH_STEPS];
    let mut red = Reductions::new(w);
    let mut totals = [<R::Wide as Real>::splat(0.0); REDUCTION_COUNT];
    let mut n = 0;
    while n < steps {
        let len = FLUSH_STEPS.min(steps - n);
        road.fill(2 * n, &mut buf[..2 * len + 1]);
        for (j, sample) in samples.iter_mut().enumerate().take(len) {
            let z = [buf[2 * j], buf[2 * j + 1], buf[2 * j + 2]];
            rk4_step(co, &mut s, z, h, |s, a| {
                *sample = Sample::of(s, a, z[0]);
                at_sample(n + j, s, a, z[0]);
            });
        }
        for (j, sample) in samples.iter().enumerate().take(len) {
            let a_wh = red.push(w, sample);
            at_weighted(n + j, a_wh);
        }
        red.flush(&mut totals);
        n += len;
    }
    totals
}

/// Whether reduction `k` is a running maximum (else a sum).
pub const fn is_max(k: usize) -> bool {
    k >= r::MAX_AWH
}

#[cfg(test)]
mod tests {
    use super::*;

    type F8 = Lanes<f64, 8, true>;

    #[test]
    fn lanes_compute_what_the_scalar_does_lane_by_lane() {
        let a = F8::splat(1.5) * Lanes([1.0, -2.0, 3.0, 0.5, 0.0, -0.0, 7.0, 1e300]);
        let b = a.mad(a, F8::splat(1.0)) - F8::splat(2.0);
        for l in 0..8 {
            let x = 1.5 * [1.0, -2.0, 3.0, 0.5, 0.0, -0.0, 7.0, 1e300][l];
            assert_eq!(b.0[l], x.mul_add(x, 1.0) - 2.0);
        }
    }

    #[test]
    fn a_sample_reads_only_the_accelerations_it_declares() {
        let s = Motion::at_rest(0.0);
        let a: [f64; DOF] = std::array::from_fn(|i| {
            if Sample::<f64>::READS[i] {
                1.0
            } else {
                f64::NAN
            }
        });
        let x = Sample::of(&s, &a, 0.0);
        assert!([x.a_h, x.a_ut, x.a_seat, x.a_s, x.susp, x.tyre]
            .iter()
            .all(|v| v.is_finite()));
    }

    #[test]
    fn maxima_keep_a_nan_in_every_instance() {
        let acc = 1.0f64;
        assert!(f64::NAN.max_abs(acc).is_nan());
        assert!(0.5f64.max_abs(f64::NAN).is_nan());
        assert_eq!((-3.0f64).max_abs(acc), 3.0);
        let lanes = Lanes::<f32, 4, false>([f32::NAN, 0.5, -2.0, 1.0]);
        let got = lanes.max_abs(Lanes([1.0, f32::NAN, 1.0, 1.0]));
        assert!(got.0[0].is_nan() && got.0[1].is_nan());
        assert_eq!(&got.0[2..], &[2.0, 1.0]);
    }
}
