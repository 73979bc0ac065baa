//! ISO 2631-1 frequency weighting W_k (SPEC §4): the analog definition as four second-order
//! sections, and their bilinear-transform biquads at `fs = 1/dt`, computed once in f64 and
//! handed to every backend.

use nalgebra::Complex;
use std::f64::consts::{PI, SQRT_2};

/// Number of second-order sections in W_k (high-pass, low-pass, transition, step).
pub const SECTIONS: usize = 4;

/// One analog section `(b0 s² + b1 s + b2) / (a0 s² + a1 s + a2)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalogSection {
    pub b: [f64; 3],
    pub a: [f64; 3],
}

impl AnalogSection {
    fn response(&self, s: Complex<f64>) -> Complex<f64> {
        (self.b[0] * s * s + self.b[1] * s + self.b[2])
            / (self.a[0] * s * s + self.a[1] * s + self.a[2])
    }
}

/// The four analog sections of W_k with SPEC §4's corner frequencies (Hz) and Q's.
pub fn wk_analog() -> [AnalogSection; SECTIONS] {
    let w = |f: f64| 2.0 * PI * f;
    let (w1, w2, w3, w4, w5, w6) = (w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35));
    let (q4, q5, q6) = (0.63, 0.91, 0.91);
    [
        // H_h: band-limiting high-pass at f1.
        AnalogSection {
            b: [1.0, 0.0, 0.0],
            a: [1.0, SQRT_2 * w1, w1 * w1],
        },
        // H_l: band-limiting low-pass at f2.
        AnalogSection {
            b: [0.0, 0.0, w2 * w2],
            a: [1.0, SQRT_2 * w2, w2 * w2],
        },
        // H_t: acceleration–velocity transition.
        AnalogSection {
            b: [0.0, 1.0 / w3, 1.0],
            a: [1.0 / (w4 * w4), 1.0 / (q4 * w4), 1.0],
        },
        // H_s: upward step.
        AnalogSection {
            b: [1.0, w5 / q5, w5 * w5],
            a: [1.0, w6 / q6, w6 * w6],
        },
    ]
}

/// `|W_k(f)|` of the analog filter at frequency `f` (Hz).
pub fn wk_gain(f: f64) -> f64 {
    wk_response(f).norm()
}

/// Complex analog `W_k(i·2πf)`.
pub fn wk_response(f: f64) -> Complex<f64> {
    let s = Complex::new(0.0, 2.0 * PI * f);
    wk_analog().iter().map(|sec| sec.response(s)).product()
}

/// A digital biquad `y = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²) x`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    pub b0: f64,
    pub b1: f64,
    pub b2: f64,
    pub a1: f64,
    pub a2: f64,
}

impl Biquad {
    /// Bilinear transform `s = 2·fs·(1 − z⁻¹)/(1 + z⁻¹)` of an analog section, no pre-warping.
    pub fn bilinear(sec: &AnalogSection, fs: f64) -> Self {
        let k = 2.0 * fs;
        let k2 = k * k;
        let poly = |c: &[f64; 3]| {
            [
                c[0] * k2 + c[1] * k + c[2],
                2.0 * (c[2] - c[0] * k2),
                c[0] * k2 - c[1] * k + c[2],
            ]
        };
        let nb = poly(&sec.b);
        let na = poly(&sec.a);
        Self {
            b0: nb[0] / na[0],
            b1: nb[1] / na[0],
            b2: nb[2] / na[0],
            a1: na[1] / na[0],
            a2: na[2] / na[0],
        }
    }

    /// Complex response at frequency `f` (Hz) for sampling rate `fs` (Hz).
    pub fn response(&self, f: f64, fs: f64) -> Complex<f64> {
        let z1 = Complex::from_polar(1.0, -2.0 * PI * f / fs);
        (self.b0 + self.b1 * z1 + self.b2 * z1 * z1) / (1.0 + self.a1 * z1 + self.a2 * z1 * z1)
    }
}

/// A biquad realised in delta-operator form, `δ = (z − 1)/T`: the form the f32 GPU kernel
/// runs. The direct forms are hopeless in f32 at fs = 2 kHz: W_k's 0.4 Hz high-pass has poles
/// so close to z = 1 that `1 + a1 + a2 ≈ 1.6e-6`, and rounding a1, a2 to f32 moves its corner by
/// several percent. In delta form the coefficients are `α1 ≈ √2·ω`, `α0 ≈ ω²`: no cancellation.
///
/// With `H = d + (g1·δ + g0)/(δ² + α1·δ + α0)` and states ξ1, ξ2:
/// `y = d·u + g0·ξ1 + g1·ξ2`, `ξ1 += T·ξ2`, `ξ2 += T·(u − α0·ξ1 − α1·ξ2)` (old ξ on the right).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaBiquad {
    pub d: f64,
    pub g0: f64,
    pub g1: f64,
    pub alpha0: f64,
    pub alpha1: f64,
    /// Sample period T (s).
    pub t: f64,
}

impl DeltaBiquad {
    /// The same transfer function as `b` at sample period `t` (s), converted in f64.
    pub fn from_biquad(b: &Biquad, t: f64) -> Self {
        // z = 1 + Tδ in numerator b0 z² + b1 z + b2 and denominator z² + a1 z + a2, over T².
        let alpha1 = (2.0 + b.a1) / t;
        let alpha0 = (1.0 + b.a1 + b.a2) / (t * t);
        let n1 = (2.0 * b.b0 + b.b1) / t;
        let n0 = (b.b0 + b.b1 + b.b2) / (t * t);
        Self {
            d: b.b0,
            g0: n0 - b.b0 * alpha0,
            g1: n1 - b.b0 * alpha1,
            alpha0,
            alpha1,
            t,
        }
    }

    /// Filters one sample in f32, exactly as the GPU kernel does (`xi` holds ξ1, ξ2).
    pub fn push_f32(&self, xi: &mut [f32; 2], u: f32) -> f32 {
        let (d, g0, g1, a0, a1, t) = (
            self.d as f32,
            self.g0 as f32,
            self.g1 as f32,
            self.alpha0 as f32,
            self.alpha1 as f32,
            self.t as f32,
        );
        let y = d * u + g0 * xi[0] + g1 * xi[1];
        let x1 = xi[0] + t * xi[1];
        let x2 = xi[1] + t * (u - a0 * xi[0] - a1 * xi[1]);
        *xi = [x1, x2];
        y
    }
}

/// W_k as cascaded biquads at sampling rate `fs = 1/dt` (Hz).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WkFilter {
    pub sections: [Biquad; SECTIONS],
}

impl WkFilter {
    pub fn new(fs: f64) -> Self {
        let analog = wk_analog();
        Self {
            sections: analog.map(|s| Biquad::bilinear(&s, fs)),
        }
    }

    /// `|W_k|` of the digital cascade at `f` (Hz).
    pub fn gain(&self, f: f64, fs: f64) -> f64 {
        self.sections
            .iter()
            .map(|b| b.response(f, fs))
            .product::<Complex<f64>>()
            .norm()
    }
}

/// Running state of one W_k cascade (transposed direct form II, two delays per section).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WkState {
    pub z: [[f64; 2]; SECTIONS],
}

impl WkState {
    /// Filters one sample.
    pub fn push(&mut self, filter: &WkFilter, x: f64) -> f64 {
        let mut y = x;
        for (b, z) in filter.sections.iter().zip(self.z.iter_mut()) {
            let out = b.b0 * y + z[0];
            z[0] = b.b1 * y - b.a1 * out + z[1];
            z[1] = b.b2 * y - b.a2 * out;
            y = out;
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SPEC §4 test vectors: |W_k| of the analog filter.
    pub const TEST_VECTORS: [(f64, f64); 12] = [
        (0.5, 0.418),
        (1.0, 0.482),
        (2.0, 0.531),
        (4.0, 0.967),
        (5.0, 1.039),
        (6.3, 1.054),
        (8.0, 1.036),
        (10.0, 0.988),
        (16.0, 0.768),
        (31.5, 0.405),
        (63.0, 0.186),
        (80.0, 0.132),
    ];

    #[test]
    fn analog_gain_matches_spec_test_vectors() {
        for (f, g) in TEST_VECTORS {
            assert!(
                (wk_gain(f) - g).abs() <= 1e-3,
                "f = {f}: {} vs {g}",
                wk_gain(f)
            );
        }
    }

    #[test]
    fn digital_filter_at_2khz_within_half_percent_up_to_31_5hz() {
        let fs = 2000.0;
        let filter = WkFilter::new(fs);
        let mut f = 0.5;
        while f <= 31.5 {
            let (d, a) = (filter.gain(f, fs), wk_gain(f));
            assert!(
                ((d - a) / a).abs() < 5e-3,
                "f = {f}: digital {d} analog {a}"
            );
            f *= 1.05;
        }
    }

    #[test]
    fn delta_form_in_f32_matches_the_f64_biquads() {
        let fs = 2000.0;
        let filter = WkFilter::new(fs);
        let delta = filter
            .sections
            .map(|b| DeltaBiquad::from_biquad(&b, 1.0 / fs));
        let mut reference = WkState::default();
        let mut xi = [[0f32; 2]; SECTIONS];
        let (mut err2, mut ref2) = (0.0, 0.0);
        for i in 0..40_000 {
            let t = i as f64 / fs;
            let u = (2.0 * PI * 0.7 * t).sin()
                + 0.5 * (2.0 * PI * 4.1 * t).sin()
                + 0.2 * (2.0 * PI * 13.0 * t).cos();
            let y = reference.push(&filter, u);
            let mut v = u as f32;
            for (sec, x) in delta.iter().zip(xi.iter_mut()) {
                v = sec.push_f32(x, v);
            }
            err2 += (v as f64 - y).powi(2);
            ref2 += y * y;
        }
        assert!(
            (err2 / ref2).sqrt() < 1e-5,
            "relative rms error {}",
            (err2 / ref2).sqrt()
        );
    }

    #[test]
    fn time_domain_filter_has_the_frequency_gain() {
        let fs = 2000.0;
        let filter = WkFilter::new(fs);
        let mut state = WkState::default();
        let f = 5.0;
        let n = (20.0 * fs) as usize;
        let mut peak: f64 = 0.0;
        for i in 0..n {
            let y = state.push(&filter, (2.0 * PI * f * i as f64 / fs).sin());
            if i > n / 2 {
                peak = peak.max(y.abs());
            }
        }
        assert!((peak - filter.gain(f, fs)).abs() < 1e-3, "{peak}");
    }
}
