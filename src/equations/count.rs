//! Counting the arithmetic of one RK4 step: [`Counted`] is an f64 [`Real`] whose every
//! operation adds its flops to a per-thread counter (add, subtract, multiply: 1; multiply-add:
//! 2; negation and the maxima's comparisons: 0), so [`flops_per_step`] counts what the
//! kernels execute from the same source, for `ridepop bench`'s share of peak.

use super::{
    Coefficients, DeltaForm, DirectForm, Motion, Real, RoadSource, Steps, Weighting, FLUSH_STEPS,
};
use crate::model::Params;
use crate::weighting::WkFilter;
use std::cell::Cell;
use std::ops::{Add, Mul, Neg, Sub};

thread_local! {
    static FLOPS: Cell<u64> = const { Cell::new(0) };
}

fn count(n: u64) {
    FLOPS.with(|f| f.set(f.get() + n));
}

/// An f64 that counts the flops done with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Counted(pub f64);

impl Add for Counted {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        count(1);
        Self(self.0 + o.0)
    }
}
impl Sub for Counted {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        count(1);
        Self(self.0 - o.0)
    }
}
impl Mul for Counted {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        count(1);
        Self(self.0 * o.0)
    }
}
impl Neg for Counted {
    type Output = Self;
    fn neg(self) -> Self {
        Self(-self.0)
    }
}

impl Real for Counted {
    fn splat(v: f64) -> Self {
        Self(v)
    }
    fn mad(self, b: Self, c: Self) -> Self {
        count(2);
        Self(self.0 * b.0 + c.0)
    }
    fn max_abs(self, acc: Self) -> Self {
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
    fn from_lanes(value: impl Fn(usize) -> f64) -> Self {
        Self(value(0))
    }
}

struct FlatRoad;
impl RoadSource<Counted> for FlatRoad {
    fn fill(&mut self, first: usize, buf: &mut [Counted]) {
        for (j, z) in buf.iter_mut().enumerate() {
            *z = Counted(1e-3 * ((first + j) as f64).sin());
        }
    }
}

/// Flops of one RK4 step with its W_k filtering and reductions, per run (lane), with W_k in
/// direct form (the f64 kernels) or in delta form (`delta`: the f32 kernels).
pub fn flops_per_step(delta: bool) -> f64 {
    fn count_run<W: Weighting<Counted>>(w: &W) -> f64 {
        let params = Params::default();
        let co: Coefficients<Counted> = Coefficients::from_fn(|v| Counted(v(&params)));
        // The per-run set-up (the scaled inverse masses) is not a step's work.
        let steps = Steps::new(0.5e-3, &co);
        let before = FLOPS.with(Cell::get);
        super::run(
            &co,
            w,
            &steps,
            FLUSH_STEPS,
            &mut FlatRoad,
            |_, _: &Motion<Counted>, _, _| {},
            |_, _| {},
        );
        (FLOPS.with(Cell::get) - before) as f64 / FLUSH_STEPS as f64
    }
    let filter = WkFilter::new(2000.0);
    if delta {
        count_run(&DeltaForm::new(&filter, 0.5e-3))
    } else {
        count_run(&DirectForm::new(&filter))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn one_step_is_about_460_flops() {
        // By hand, per step: k1 70 (position rates 7, springs 6, net forces 29, 8 multiplies
        // by 1/m, the next stage's velocities and two deflections 20), k2 and k3 100 each
        // (rates 7, springs 12, forces 29, sums 32, next stage 20), k4 and the update 104;
        // two W_k cascades (36 each in direct form, 52 in delta form) and the reductions
        // (17): 463, and 495 in delta form.
        let f = super::flops_per_step(false);
        assert!((450.0..475.0).contains(&f), "{f}");
        let g = super::flops_per_step(true);
        assert!((g - f - 32.0).abs() < 1.0, "{g} vs {f}");
    }
}
