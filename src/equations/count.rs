//! Counting the arithmetic of one RK4 step: [`Counted`] is an f64 [`Real`] whose every
//! operation adds its flops to a per-thread counter (add, subtract, multiply: 1; multiply-add:
//! 2; negation and the maxima's comparisons: 0) and its vector instructions to another (each
//! arithmetic operation 1, a running maximum 2: absolute value and maximum; a negation 0,
//! since the kernels fold it into a multiply-add), so [`step_cost`] counts what the kernels
//! execute from the same source, for `ridepop bench`'s share of peak.

use super::{
    Coefficients, DeltaForm, DirectForm, Motion, Real, RoadSource, Steps, Weighting, FLUSH_STEPS,
};
use crate::model::Params;
use crate::weighting::WkFilter;
use std::cell::Cell;
use std::ops::{Add, Mul, Neg, Sub};

thread_local! {
    static FLOPS: Cell<u64> = const { Cell::new(0) };
    static OPS: Cell<u64> = const { Cell::new(0) };
}

/// One arithmetic instruction of `flops` flops.
fn count(flops: u64) {
    FLOPS.with(|f| f.set(f.get() + flops));
    OPS.with(|o| o.set(o.get() + 1));
}

/// An f64 that counts the flops done with it, regrouped as the f64 kernels do (`F32`:
/// as the f32 kernels do, which differ in [`Real::SUM_FROM_STATE`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Counted<const F32: bool>(pub f64);

impl<const F32: bool> Add for Counted<F32> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        count(1);
        Self(self.0 + o.0)
    }
}
impl<const F32: bool> Sub for Counted<F32> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        count(1);
        Self(self.0 - o.0)
    }
}
impl<const F32: bool> Mul for Counted<F32> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        count(1);
        Self(self.0 * o.0)
    }
}
impl<const F32: bool> Neg for Counted<F32> {
    type Output = Self;
    fn neg(self) -> Self {
        Self(-self.0)
    }
}

impl<const F32: bool> Real for Counted<F32> {
    fn splat(v: f64) -> Self {
        Self(v)
    }
    fn mad(self, b: Self, c: Self) -> Self {
        count(2);
        Self(self.0 * b.0 + c.0)
    }
    fn max_abs(self, acc: Self) -> Self {
        OPS.with(|o| o.set(o.get() + 2));
        Self(self.0.max_abs(acc.0))
    }
    fn per_mass(self, _: Self, inv_m: Self) -> Self {
        // As the kernels do it: one multiply by 1/m.
        self * inv_m
    }
    fn per_mass_mad(self, _: Self, _: Self, scaled_inv_m: Self, c: Self) -> Self {
        // As the kernels do it: one multiply-add by scale/m.
        self.mad(scaled_inv_m, c)
    }
    type Wide = f64;
    fn widen(self) -> f64 {
        self.0
    }
    fn lane(self, _: usize) -> f64 {
        self.0
    }
    const LANES: usize = 1;
    const REASSOCIATE: bool = true;
    const SUM_FROM_STATE: bool = !F32;
    fn from_lanes(value: impl Fn(usize) -> f64) -> Self {
        Self(value(0))
    }
}

struct FlatRoad;
impl<const F32: bool> RoadSource<Counted<F32>> for FlatRoad {
    fn fill(&mut self, first: usize, buf: &mut [Counted<F32>]) {
        for (j, z) in buf.iter_mut().enumerate() {
            *z = Counted(1e-3 * ((first + j) as f64).sin());
        }
    }
}

/// The arithmetic of one RK4 step with its W_k filtering and reductions, per run (lane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepCost {
    /// Flops (a multiply-add counts 2).
    pub flops: f64,
    /// Vector arithmetic instructions, each taking one of the FMA units' issue slots.
    pub ops: f64,
}

/// [`StepCost`] of the f64 kernels, or of the f32 kernels (`f32`: W_k in delta form, and the
/// velocity sum from k1's accelerations).
pub fn step_cost(f32: bool) -> StepCost {
    fn count_run<const F32: bool, W: Weighting<Counted<F32>>>(w: &W) -> StepCost {
        let params = Params::default();
        let co: Coefficients<Counted<F32>> = Coefficients::from_fn(|v| Counted(v(&params)));
        // The per-run set-up (the scaled inverse masses) is not a step's work.
        let steps = Steps::new(0.5e-3, &co);
        let before = (FLOPS.with(Cell::get), OPS.with(Cell::get));
        super::run(
            &co,
            w,
            &steps,
            FLUSH_STEPS,
            &mut FlatRoad,
            |_, _: &Motion<Counted<F32>>, _, _| {},
            |_, _| {},
        );
        let per_step = |after: u64, before: u64| (after - before) as f64 / FLUSH_STEPS as f64;
        StepCost {
            flops: per_step(FLOPS.with(Cell::get), before.0),
            ops: per_step(OPS.with(Cell::get), before.1),
        }
    }
    let filter = WkFilter::new(2000.0);
    if f32 {
        count_run::<true, _>(&DeltaForm::new(&filter, 0.5e-3))
    } else {
        count_run::<false, _>(&DirectForm::new(&filter))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn one_step_is_about_460_flops() {
        // By hand, per step in f64: k1 76 (position rates 7, net forces 29, 4 multiplies by
        // 1/m for the sample, the velocity sum's start from the state 16, the next stage's
        // velocities and two deflections 20; the springs above the suspension are the
        // state), k2 and k3 100 each (rates 7, springs 12, forces 29, sums 32, next stage
        // 20), k4 and the update 88; two W_k cascades in direct form (36 each) and the
        // reductions (17): 453. In f32 the velocity sum starts from k1's accelerations (all
        // 8 formed: k1 64) and the update scales it (104), and W_k is in delta form (52 a
        // cascade): 489.
        assert_eq!(super::step_cost(false).flops, 453.0);
        assert_eq!(super::step_cost(true).flops, 489.0);
    }

    #[test]
    fn one_step_is_about_290_vector_instructions() {
        // By hand, in f64: the RK4 step 224 (k1 49, k2 and k3 59 each, k4 and the update
        // 57), W_k 40 (5 per section in direct form) and the reductions 18 (4 maxima of 2):
        // 282. In f32: the RK4 step 228 (k1 45, the update 65), W_k 56 (7 per section in
        // delta form): 302. (The flush into the f64 totals every 64 steps, 0.3 instructions
        // a step, is not counted.)
        assert_eq!(super::step_cost(false).ops, 282.0);
        assert_eq!(super::step_cost(true).ops, 302.0);
    }
}
