//! x86 lane types for [`super::Real`]: one SIMD register per quantity, every operation one
//! instruction — f64 × 8 and f32 × 16 in AVX-512 registers, f64 × 4 and f32 × 8 in AVX2
//! registers, always with fused multiply-adds.
//!
//! Why not arrays: with `[f64; 8]` per quantity LLVM vectorised the loops over the bodies
//! instead of the lanes and emitted gathers, a third of the speed of these types (measured
//! with `ridepop bench --designs 2000`: 1 950 against the figures in docs/BENCHMARKS.md).
//!
//! Safety: the methods use intrinsics of AVX-512F/DQ or AVX2 + FMA. They are only reached
//! from the kernels in [`crate::eval::cpu`] compiled with those target features, which run
//! only after `is_x86_feature_detected!` found them.

use super::{Element, Lanes, Real};
use std::arch::x86_64::*;
use std::ops::{Add, Mul, Neg, Sub};

macro_rules! simd_type {
    (
        $name:ident, $reg:ty, $elem:ty, $lanes:literal,
        set1 = $set1:ident, add = $add:ident, sub = $sub:ident, mul = $mul:ident,
        fmadd = $fmadd:ident, xor = $xor:ident, loadu = $loadu:ident, storeu = $storeu:ident,
        max_abs = $max_abs:expr
    ) => {
        #[doc = concat!(stringify!($lanes), " × ", stringify!($elem), " in one register.")]
        #[derive(Clone, Copy, Debug)]
        pub struct $name(pub $reg);

        impl $name {
            #[inline(always)]
            fn to_array(self) -> [$elem; $lanes] {
                let mut out = [0.0; $lanes];
                // SAFETY: see the module doc; `out` holds exactly one register.
                unsafe { $storeu(out.as_mut_ptr(), self.0) };
                out
            }
        }

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                // SAFETY: see the module doc.
                Self(unsafe { $add(self.0, o.0) })
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                // SAFETY: see the module doc.
                Self(unsafe { $sub(self.0, o.0) })
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                // SAFETY: see the module doc.
                Self(unsafe { $mul(self.0, o.0) })
            }
        }
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                // Flip the sign bit (exactly −x, also for zeros and NaN).
                // SAFETY: see the module doc.
                Self(unsafe { $xor(self.0, $set1(-0.0)) })
            }
        }

        impl Real for $name {
            #[inline(always)]
            fn splat(v: f64) -> Self {
                // SAFETY: see the module doc.
                Self(unsafe { $set1(v as $elem) })
            }
            #[inline(always)]
            fn mad(self, b: Self, c: Self) -> Self {
                // SAFETY: see the module doc.
                Self(unsafe { $fmadd(self.0, b.0, c.0) })
            }
            #[inline(always)]
            fn max_abs(self, acc: Self) -> Self {
                // SAFETY: see the module doc.
                Self(unsafe { $max_abs(self.0, acc.0) })
            }
            #[inline(always)]
            fn per_mass(self, _: Self, inv_m: Self) -> Self {
                self * inv_m
            }
            #[inline(always)]
            fn per_mass_mad(self, _: Self, _: Self, scaled_inv_m: Self, c: Self) -> Self {
                self.mad(scaled_inv_m, c)
            }
            type Wide = Lanes<f64, $lanes, true>;
            #[inline(always)]
            fn widen(self) -> Self::Wide {
                Lanes(self.to_array().map(|v| v as f64))
            }
            fn lane(self, l: usize) -> f64 {
                self.to_array()[l] as f64
            }
            const LANES: usize = $lanes;
            const REASSOCIATE: bool = true;
            const SUM_FROM_STATE: bool = <$elem as Element>::IS_F64;
            #[inline(always)]
            fn from_lanes(value: impl Fn(usize) -> f64) -> Self {
                let v: [$elem; $lanes] = std::array::from_fn(|l| value(l) as $elem);
                // SAFETY: see the module doc; `v` holds exactly one register.
                Self(unsafe { $loadu(v.as_ptr()) })
            }
        }
    };
}

/// `max(acc, |x|)` in two instructions: MAXPD/MAXPS returns its second operand when either
/// is NaN, so a NaN x gives NaN (as in the scalar reference). A NaN `acc` is not kept
/// against a finite x; no kernel meets one, since a quantity that turned NaN stays NaN
/// and its sum of squares, NaN too, makes [`crate::metrics::Metrics::from_reductions`]
/// refuse the run. (VRANGE would take one instruction, but it drops a NaN in either
/// operand.)
macro_rules! max_abs_avx512 {
    ($abs:ident, $max:ident) => {
        |x, acc| $max(acc, $abs(x))
    };
}
macro_rules! max_abs_avx2 {
    ($andnot:ident, $set1:ident, $max:ident) => {
        |x, acc| $max(acc, $andnot($set1(-0.0), x))
    };
}

simd_type!(
    F64x8,
    __m512d,
    f64,
    8,
    set1 = _mm512_set1_pd,
    add = _mm512_add_pd,
    sub = _mm512_sub_pd,
    mul = _mm512_mul_pd,
    fmadd = _mm512_fmadd_pd,
    xor = _mm512_xor_pd,
    loadu = _mm512_loadu_pd,
    storeu = _mm512_storeu_pd,
    max_abs = max_abs_avx512!(_mm512_abs_pd, _mm512_max_pd)
);
simd_type!(
    F32x16,
    __m512,
    f32,
    16,
    set1 = _mm512_set1_ps,
    add = _mm512_add_ps,
    sub = _mm512_sub_ps,
    mul = _mm512_mul_ps,
    fmadd = _mm512_fmadd_ps,
    xor = _mm512_xor_ps,
    loadu = _mm512_loadu_ps,
    storeu = _mm512_storeu_ps,
    max_abs = max_abs_avx512!(_mm512_abs_ps, _mm512_max_ps)
);
simd_type!(
    F64x4,
    __m256d,
    f64,
    4,
    set1 = _mm256_set1_pd,
    add = _mm256_add_pd,
    sub = _mm256_sub_pd,
    mul = _mm256_mul_pd,
    fmadd = _mm256_fmadd_pd,
    xor = _mm256_xor_pd,
    loadu = _mm256_loadu_pd,
    storeu = _mm256_storeu_pd,
    max_abs = max_abs_avx2!(_mm256_andnot_pd, _mm256_set1_pd, _mm256_max_pd)
);
simd_type!(
    F32x8,
    __m256,
    f32,
    8,
    set1 = _mm256_set1_ps,
    add = _mm256_add_ps,
    sub = _mm256_sub_ps,
    mul = _mm256_mul_ps,
    fmadd = _mm256_fmadd_ps,
    xor = _mm256_xor_ps,
    loadu = _mm256_loadu_ps,
    storeu = _mm256_storeu_ps,
    max_abs = max_abs_avx2!(_mm256_andnot_ps, _mm256_set1_ps, _mm256_max_ps)
);

#[cfg(test)]
mod tests {
    use super::*;

    const XS: [f64; 8] = [0.5, -3.0, f64::NAN, 2.0, -0.0, f64::INFINITY, -1e-300, 7.0];
    const ACCS: [f64; 8] = [1.0, 1.0, 1.0, f64::NAN, 0.0, 2.0, 0.0, 7.0];

    /// What every lane type's `max_abs` gives: the reference's maximum, except that a NaN
    /// `acc` (lane 3) yields to a finite x (see `max_abs_avx512`).
    fn expected(l: usize) -> f64 {
        if ACCS[l].is_nan() {
            XS[l].abs()
        } else {
            XS[l].max_abs(ACCS[l])
        }
    }

    fn check(got: impl Fn(usize) -> f64, lanes: usize, name: &str) {
        for l in 0..lanes {
            let (g, e) = (got(l), expected(l % 8));
            // f32 rounds -1e-300 to -0.0, whose maximum with 0 is 0 either way.
            assert!(
                g == e || (g.is_nan() && e.is_nan()) || (e.abs() < 1e-30 && g == 0.0),
                "{name} lane {l}: {g} against {e}"
            );
        }
    }

    #[test]
    fn maxima_are_the_reference_s_and_a_nan_sample_gives_nan() {
        assert!(XS[2].max_abs(ACCS[2]).is_nan());
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq") {
            // SAFETY: the features were detected just above.
            unsafe { avx512_maxima() };
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected just above.
            unsafe { avx2_maxima() };
        }
    }

    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn avx512_maxima() {
        let d = F64x8::from_lanes(|l| XS[l]).max_abs(F64x8::from_lanes(|l| ACCS[l]));
        check(|l| d.lane(l), 8, "f64x8");
        let s = F32x16::from_lanes(|l| XS[l % 8]).max_abs(F32x16::from_lanes(|l| ACCS[l % 8]));
        check(|l| s.lane(l), 16, "f32x16");
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2_maxima() {
        let halves: Vec<F64x4> = (0..2)
            .map(|h| {
                F64x4::from_lanes(|l| XS[4 * h + l]).max_abs(F64x4::from_lanes(|l| ACCS[4 * h + l]))
            })
            .collect();
        check(|l| halves[l / 4].lane(l % 4), 8, "f64x4");
        let s = F32x8::from_lanes(|l| XS[l]).max_abs(F32x8::from_lanes(|l| ACCS[l]));
        check(|l| s.lane(l), 8, "f32x8");
    }
}
