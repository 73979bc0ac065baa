//! Frequency response of the linear model: the complex transfer functions from road
//! displacement to every body, solved from `(−ω²M + iωC + K)·X = F` with nalgebra, and the
//! spectral integrals that give the RMS of a response to a random road (the frequency-domain
//! oracle the time-domain backends are tested against).

use crate::model::{linear_matrices, Params, DOF};
use crate::road::RoadSpec;
use crate::weighting::wk_response;
use nalgebra::{Complex, SMatrix, SVector};
use std::f64::consts::PI;

/// Transfer functions at one frequency, per metre of road displacement.
#[derive(Clone, Copy, Debug)]
pub struct Transfer {
    /// Frequency (Hz).
    pub f: f64,
    /// Absolute displacements X_us … X_h (m/m).
    pub x: [Complex<f64>; DOF],
}

impl Transfer {
    /// Acceleration of body `i` ((m/s²)/m): −ω²·X_i.
    pub fn accel(&self, i: usize) -> Complex<f64> {
        let w = 2.0 * PI * self.f;
        -w * w * self.x[i]
    }
    /// Suspension deflection X_s − X_us (m/m).
    pub fn susp(&self) -> Complex<f64> {
        self.x[1] - self.x[0]
    }
    /// Tyre deflection X_us − 1 (m/m).
    pub fn tyre(&self) -> Complex<f64> {
        self.x[0] - 1.0
    }
}

/// Solves the linear model (k_tnl and k_snl are ignored) at frequency `f` (Hz).
pub fn transfer(params: &Params, f: f64) -> Transfer {
    let (m, c, k) = linear_matrices(&params.linearised(), 0.0, 0.0);
    let w = 2.0 * PI * f;
    let mut a = SMatrix::<Complex<f64>, DOF, DOF>::zeros();
    for i in 0..DOF {
        for j in 0..DOF {
            a[(i, j)] = Complex::new(-w * w * m[(i, j)] + k[(i, j)], w * c[(i, j)]);
        }
    }
    // The road acts through the (undamped) tyre spring only: F_us = k_t·x_r.
    let mut rhs = SVector::<Complex<f64>, DOF>::zeros();
    rhs[0] = Complex::new(params.values[crate::model::p::K_T], 0.0);
    let x = a
        .lu()
        .solve(&rhs)
        .expect("the damped linear system is regular for f > 0");
    Transfer {
        f,
        x: std::array::from_fn(|i| x[i]),
    }
}

/// Mean squares of a linear model's responses to a random road at speed `v` (m/s).
#[derive(Clone, Copy, Debug)]
pub struct SpectralMoments {
    /// E\[a_wh²\] (m²/s⁴), head acceleration weighted by the analog W_k.
    pub a_wh2: f64,
    /// E\[(x_s − x_us)²\] (m²).
    pub susp2: f64,
    /// E\[(x_us − x_r)²\] (m²).
    pub tyre2: f64,
}

/// `∫ |H(f)|² G_t(f) df` with the temporal road PSD `G_t(f) = G_d(f/v)/v`, integrated on a
/// logarithmic grid from `1e-3` to `1e4` Hz (the road's energy above that is < 1e-9 m²).
pub fn spectral_moments(params: &Params, road: &RoadSpec, v: f64) -> Option<SpectralMoments> {
    road.psd(1.0)?;
    let (f_lo, f_hi, n) = (1e-3_f64, 1e4_f64, 40_000);
    let step = (f_hi / f_lo).ln() / n as f64;
    let mut out = SpectralMoments {
        a_wh2: 0.0,
        susp2: 0.0,
        tyre2: 0.0,
    };
    for i in 0..=n {
        let f = f_lo * (step * i as f64).exp();
        let weight = if i == 0 || i == n { 0.5 } else { 1.0 } * step * f; // df = f·d(ln f)
        let g = road.psd(f / v).expect("random road") / v;
        let h = transfer(params, f);
        out.a_wh2 += (h.accel(DOF - 1) * wk_response(f)).norm_sqr() * g * weight;
        out.susp2 += h.susp().norm_sqr() * g * weight;
        out.tyre2 += h.tyre().norm_sqr() * g * weight;
    }
    Some(out)
}

/// The outputs of a frequency response, per metre of road displacement.
pub const RESPONSE_OUTPUTS: [(&str, &str); 5] = [
    ("head_acc", "(m/s²)/m"),
    ("ut_acc", "(m/s²)/m"),
    ("sprung_acc", "(m/s²)/m"),
    ("susp_defl", "m/m"),
    ("tyre_defl", "m/m"),
];

/// Exact gains of the linear model at `f` (Hz), in [`RESPONSE_OUTPUTS`] order.
pub fn linear_gains(params: &Params, f: f64) -> [f64; 5] {
    let h = transfer(params, f);
    [
        h.accel(DOF - 1).norm(),
        h.accel(DOF - 2).norm(),
        h.accel(1).norm(),
        h.susp().norm(),
        h.tyre().norm(),
    ]
}

/// Gains estimated in the time domain by a stepped sine: the road is `amplitude·sin(2πft)`
/// (m) from rest, the run settles for max(4 s, 3 periods), then the fundamental of each
/// output is taken by a single-bin DFT over a whole number of periods (at least 2 s and 4
/// periods). Uses the scalar reference RK4 at step `dt` (s), so it works for the nonlinear
/// model, where the gain depends on the amplitude.
pub fn stepped_sine_gains(params: &Params, f: f64, amplitude: f64, dt: f64) -> [f64; 5] {
    let period = 1.0 / f;
    let settle = (4.0f64.max(3.0 * period) / dt).round() as usize;
    let cycles = (2.0f64.max(4.0 * period) / period).ceil();
    let measure = (cycles * period / dt).round() as usize;
    let w = 2.0 * PI * f;
    let road = |t: f64| amplitude * (w * t).sin();
    let mut state = crate::model::State::at_rest(0.0);
    let mut acc = [Complex::new(0.0, 0.0); 5];
    for n in 0..settle + measure {
        let t = n as f64 * dt;
        let (next, a) = crate::model::rk4_step(
            params,
            &state,
            [road(t), road(t + 0.5 * dt), road(t + dt)],
            dt,
        );
        if n >= settle {
            let e = Complex::from_polar(1.0, -w * t);
            let y = [
                a[DOF - 1],
                a[DOF - 2],
                a[1],
                state.pos[1],
                state.pos[0] - road(t),
            ];
            for (s, v) in acc.iter_mut().zip(y) {
                *s += v * e;
            }
        }
        state = next;
    }
    acc.map(|s| 2.0 * s.norm() / measure as f64 / amplitude)
}

/// `n` frequencies spaced logarithmically from `fmin` to `fmax` (Hz).
pub fn log_frequencies(fmin: f64, fmax: f64, n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![fmin];
    }
    (0..n)
        .map(|i| fmin * (fmax / fmin).powf(i as f64 / (n - 1) as f64))
        .collect()
}

/// Least prominence of a peak, as a share of its gain: a local maximum that rises less above
/// the higher of the troughs on its two sides is ripple, not a resonance. On the paper's
/// design at 10 000 frequencies the stepped-sine estimate's ripple rises at most 0.02 % of
/// its gain, and the resonances rise 8–99 %.
const MIN_PROMINENCE: f64 = 0.01;

/// Frequencies (Hz) of the peaks of `gain` sampled at `freqs` (ascending): local maxima
/// whose topographic prominence (the rise above the higher of the lowest points between it
/// and a higher sample, or the end, on either side) is at least 1 % (`MIN_PROMINENCE`) of the
/// gain there.
pub fn peaks(freqs: &[f64], gain: &[f64]) -> Vec<f64> {
    let lowest_before_higher = |i: usize, side: &mut dyn Iterator<Item = f64>| {
        side.take_while(|&g| g <= gain[i]).fold(gain[i], f64::min)
    };
    (1..gain.len().saturating_sub(1))
        .filter(|&i| gain[i] > gain[i - 1] && gain[i] >= gain[i + 1])
        .filter(|&i| {
            let left = lowest_before_higher(i, &mut gain[..i].iter().rev().copied());
            let right = lowest_before_higher(i, &mut gain[i + 1..].iter().copied());
            gain[i] - left.max(right) >= MIN_PROMINENCE * gain[i]
        })
        .map(|i| freqs[i])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stepped_sine_matches_the_exact_linear_gains_from_1_to_20_hz() {
        let d = Params::default().linearised();
        for f in log_frequencies(1.0, 20.0, 12) {
            let exact = linear_gains(&d, f);
            let est = stepped_sine_gains(&d, f, 0.01, 0.5e-3);
            for k in 0..5 {
                assert!(
                    (est[k] / exact[k] - 1.0).abs() < 0.05,
                    "{} at {f:.2} Hz: {} vs {}",
                    RESPONSE_OUTPUTS[k].0,
                    est[k],
                    exact[k]
                );
            }
        }
    }

    #[test]
    fn linear_peaks_are_body_bounce_and_wheel_hop() {
        let d = Params::default().linearised();
        let f = log_frequencies(0.5, 30.0, 400);
        let head: Vec<f64> = f.iter().map(|&x| linear_gains(&d, x)[0]).collect();
        let sprung: Vec<f64> = f.iter().map(|&x| linear_gains(&d, x)[2]).collect();
        let hp = peaks(&f, &head);
        let sp = peaks(&f, &sprung);
        // Paper Fig. 1b: the head's first peak in the ~3 Hz region, wheel hop near 10 Hz.
        assert!(
            hp.iter().any(|&p| (1.0..4.0).contains(&p)),
            "head peaks {hp:?}"
        );
        assert!(
            sp.iter().any(|&p| (8.0..13.0).contains(&p)),
            "sprung-mass peaks {sp:?}"
        );
    }

    #[test]
    fn ripple_is_not_a_peak_but_a_shoulder_resonance_is() {
        // Two resonances (the second a shoulder on the first's flank, rising 6 % above
        // the trough between them) under a ripple of 0.1 % of the gain.
        let f = log_frequencies(0.5, 30.0, 4000);
        let resonance = |x: f64, at: f64, width: f64| 1.0 / (1.0 + ((x - at) / width).powi(2));
        let gain: Vec<f64> = f
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let g = 10.0 * resonance(x, 1.5, 0.4) + 0.8 * resonance(x, 3.0, 0.3);
                g * (1.0 + 1e-3 * (2.1 * i as f64).sin())
            })
            .collect();
        let plain = (1..gain.len() - 1)
            .filter(|&i| gain[i] > gain[i - 1] && gain[i] >= gain[i + 1])
            .count();
        assert!(plain > 20, "the ripple makes many local maxima ({plain})");
        let p = peaks(&f, &gain);
        assert_eq!(p.len(), 2, "{p:?}");
        assert!(
            (p[0] - 1.5).abs() < 0.05 && (p[1] - 3.0).abs() < 0.1,
            "{p:?}"
        );
    }

    #[test]
    fn static_gain_is_one_and_high_frequency_isolated() {
        let d = Params::default();
        let low = transfer(&d, 1e-4);
        for x in low.x {
            assert!((x - 1.0).norm() < 1e-6);
        }
        let high = transfer(&d, 500.0);
        assert!(high.x[7].norm() < 1e-6);
    }
}
