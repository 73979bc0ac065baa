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

/// `max(acc, |x|)` keeping NaN: take |x| where `!(|x| <= acc)` (true when x is NaN).
macro_rules! max_abs_avx512 {
    ($abs:ident, $cmp:ident, $blend:ident) => {
        |x, acc| {
            let m = $abs(x);
            $blend($cmp::<_CMP_NLE_UQ>(m, acc), acc, m)
        }
    };
}
macro_rules! max_abs_avx2 {
    ($andnot:ident, $set1:ident, $cmp:ident, $blend:ident) => {
        |x, acc| {
            let m = $andnot($set1(-0.0), x);
            $blend(acc, m, $cmp::<_CMP_NLE_UQ>(m, acc))
        }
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
    max_abs = max_abs_avx512!(_mm512_abs_pd, _mm512_cmp_pd_mask, _mm512_mask_blend_pd)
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
    max_abs = max_abs_avx512!(_mm512_abs_ps, _mm512_cmp_ps_mask, _mm512_mask_blend_ps)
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
    max_abs = max_abs_avx2!(
        _mm256_andnot_pd,
        _mm256_set1_pd,
        _mm256_cmp_pd,
        _mm256_blendv_pd
    )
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
    max_abs = max_abs_avx2!(
        _mm256_andnot_ps,
        _mm256_set1_ps,
        _mm256_cmp_ps,
        _mm256_blendv_ps
    )
);
