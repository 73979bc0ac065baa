//! Ride metrics (SPEC §5): the twelve reductions every backend accumulates while it
//! integrates, and their conversion to the public metric columns, constraint violation and
//! feasibility. The reductions are the whole interface between a backend's time loop and the
//! metrics, so CPU and GPU finish identically (in f64, here).

use crate::equations::{DirectForm, Reductions};
use crate::weighting::WkFilter;

/// Number of running reductions per run.
pub const REDUCTION_COUNT: usize = 12;

/// Index of each running reduction. Sums are over samples n = 0 … N−1.
pub mod r {
    /// Σ a_wh² (m²/s⁴), a_wh = W_k(a_h).
    pub const SUM_AWH2: usize = 0;
    /// Σ a_wh⁴ (m⁴/s⁸).
    pub const SUM_AWH4: usize = 1;
    /// Σ a_h² (unweighted head acceleration).
    pub const SUM_AH2: usize = 2;
    /// Σ a_ut² (unweighted upper-torso acceleration).
    pub const SUM_AUT2: usize = 3;
    /// Σ a_seat² (cushion acceleration).
    pub const SUM_ASEAT2: usize = 4;
    /// Σ (x_s − x_us)² (m²).
    pub const SUM_SUSP2: usize = 5;
    /// Σ (x_us − x_r)² (m²).
    pub const SUM_TYRE2: usize = 6;
    /// Σ W_k(a_s)² (sprung mass).
    pub const SUM_AWS2: usize = 7;
    /// max |a_wh| (m/s²).
    pub const MAX_AWH: usize = 8;
    /// max |a_seat| (m/s²).
    pub const MAX_ASEAT: usize = 9;
    /// max |x_s − x_us| (m).
    pub const MAX_SUSP: usize = 10;
    /// max |x_us − x_r| (m).
    pub const MAX_TYRE: usize = 11;
}

/// Number of public metrics per run.
pub const METRIC_COUNT: usize = 12;

/// Index of each public metric in [`METRIC_NAMES`], [`METRIC_UNITS`] and [`Metrics::values`]
/// (a test holds each to its name).
pub mod m {
    /// Vibration dose value of the weighted head acceleration (m/s^1.75).
    pub const VDV_H: usize = 0;
    /// Weighted RMS head acceleration a_wh (m/s²).
    pub const A_WH: usize = 1;
    /// Crest factor of a_wh (–).
    pub const CF: usize = 2;
    /// Head-to-seat RMS acceleration ratio (–).
    pub const AR_H: usize = 3;
    /// Upper-torso-to-seat RMS acceleration ratio (–).
    pub const AR_UT: usize = 4;
    /// RMS suspension travel (m).
    pub const RMS_SUSP: usize = 5;
    /// RMS tyre deflection (m).
    pub const RMS_TYRE: usize = 6;
    /// Weighted RMS sprung-mass acceleration (m/s²).
    pub const A_W_SPR: usize = 7;
    /// Peak |a_wh| (m/s²).
    pub const MAX_A_WH: usize = 8;
    /// Peak |a_seat| (m/s²).
    pub const MAX_A_SEAT: usize = 9;
    /// Peak suspension travel (m).
    pub const MAX_SUSP: usize = 10;
    /// Peak tyre deflection (m).
    pub const MAX_TYRE: usize = 11;
}

/// Public metric column names, in CSV order (SPEC §5).
pub const METRIC_NAMES: [&str; METRIC_COUNT] = [
    "vdv_h",
    "a_wh",
    "cf",
    "ar_h",
    "ar_ut",
    "rms_susp",
    "rms_tyre",
    "a_w_spr",
    "max_a_wh",
    "max_a_seat",
    "max_susp",
    "max_tyre",
];

/// Units of each metric, in [`METRIC_NAMES`] order.
pub const METRIC_UNITS: [&str; METRIC_COUNT] = [
    "m/s^1.75", "m/s²", "–", "–", "–", "m", "m", "m/s²", "m/s²", "m/s²", "m", "m",
];

/// Constraint limits of SPEC §5 (paper values as defaults).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Largest allowed |a_seat| (m/s²). Paper: 4.5.
    pub max_a_seat: f64,
    /// Largest allowed suspension travel |x_s − x_us| (m). Paper: 0.125.
    pub max_susp: f64,
    /// Largest allowed tyre deflection |x_us − x_r| (m). Paper: 0.058.
    pub max_tyre: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_a_seat: 4.5,
            max_susp: 0.125,
            max_tyre: 0.058,
        }
    }
}

impl Limits {
    /// The constrained metrics (column names) with their limits, in SPEC §5 order.
    pub fn constraints(&self) -> [(&'static str, f64); 3] {
        [
            ("max_a_seat", self.max_a_seat),
            ("max_susp", self.max_susp),
            ("max_tyre", self.max_tyre),
        ]
    }

    /// The largest value each limit may take: beyond these no seat, suspension or tyre is
    /// described, and the stability check linearises the springs at the limits.
    pub const MAX: [(&'static str, f64); 3] =
        [("max_a_seat", 1e3), ("max_susp", 10.0), ("max_tyre", 10.0)];

    /// The first limit outside (0, [`Limits::MAX`]], as `(name, value, largest)`.
    pub fn check(&self) -> Option<(&'static str, f64, f64)> {
        self.constraints()
            .into_iter()
            .zip(Self::MAX)
            .find(|((_, v), (_, max))| !(*v > 0.0 && v <= max))
            .map(|((name, v), (_, max))| (name, v, max))
    }

    /// The limit on metric `name`, if it is constrained.
    pub fn limit_of(&self, name: &str) -> Option<f64> {
        self.constraints()
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, l)| *l)
    }
}

/// The metric row of one design × scenario run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Metric values in [`METRIC_NAMES`] order; all NaN when the run blew up.
    pub values: [f64; METRIC_COUNT],
    /// Σ max(0, g_i/limit_i − 1) over the three constraints (dimensionless); NaN if blown up.
    pub violation: f64,
    /// `violation == 0` and every value finite.
    pub feasible: bool,
}

/// Ratio that is 0 when both parts are 0 (a flat road has zero metrics, not NaN).
fn ratio(num: f64, den: f64) -> f64 {
    if num == 0.0 && den == 0.0 {
        0.0
    } else {
        num / den
    }
}

/// Index of a metric by its column name.
pub fn metric_index(name: &str) -> Option<usize> {
    METRIC_NAMES.iter().position(|n| *n == name)
}

impl Metrics {
    pub fn get(&self, name: &str) -> Option<f64> {
        metric_index(name).map(|i| self.values[i])
    }

    /// Whether the run diverged: its metrics are not finite ([`Self::blown_up`]).
    pub fn diverged(&self) -> bool {
        self.values.iter().any(|v| !v.is_finite())
    }

    /// A blown-up run: NaN everywhere, infeasible.
    pub fn blown_up() -> Self {
        Self {
            values: [f64::NAN; METRIC_COUNT],
            violation: f64::NAN,
            feasible: false,
        }
    }

    /// Finishes the reductions of `samples` samples at step `dt` (s).
    pub fn from_reductions(
        red: &[f64; REDUCTION_COUNT],
        samples: usize,
        dt: f64,
        limits: &Limits,
    ) -> Self {
        if red.iter().any(|v| !v.is_finite()) || samples == 0 {
            return Self::blown_up();
        }
        let n = samples as f64;
        let a_wh = (red[r::SUM_AWH2] / n).sqrt();
        // In [`m`] order.
        let values = [
            (red[r::SUM_AWH4] * dt).powf(0.25),
            a_wh,
            ratio(red[r::MAX_AWH], a_wh),
            ratio(red[r::SUM_AH2], red[r::SUM_ASEAT2]).sqrt(),
            ratio(red[r::SUM_AUT2], red[r::SUM_ASEAT2]).sqrt(),
            (red[r::SUM_SUSP2] / n).sqrt(),
            (red[r::SUM_TYRE2] / n).sqrt(),
            (red[r::SUM_AWS2] / n).sqrt(),
            red[r::MAX_AWH],
            red[r::MAX_ASEAT],
            red[r::MAX_SUSP],
            red[r::MAX_TYRE],
        ];
        if values.iter().any(|v| !v.is_finite()) {
            return Self::blown_up();
        }
        let violation = limits
            .constraints()
            .iter()
            .map(|(name, limit)| {
                (values[metric_index(name).expect("constraints are metrics")] / limit - 1.0)
                    .max(0.0)
            })
            .sum::<f64>();
        Self {
            values,
            violation,
            feasible: violation == 0.0,
        }
    }
}

/// One sample's signals at t_n, in f64 ([`crate::equations::Sample`]).
pub type Sample = crate::equations::Sample<f64>;

/// Streaming accumulator of the reductions for one run in f64: the scalar instance of
/// [`crate::equations::Reductions`] with W_k in direct form, for signals that do not come
/// from the model (the ISO test signals of the tests below).
#[derive(Clone, Debug)]
pub struct Accumulator {
    form: DirectForm<f64>,
    running: Reductions<f64, DirectForm<f64>>,
    pub samples: usize,
}

impl Accumulator {
    pub fn new(filter: WkFilter) -> Self {
        let form = DirectForm::new(&filter);
        Self {
            running: Reductions::new(&form),
            form,
            samples: 0,
        }
    }

    /// Adds one sample; returns the weighted head acceleration a_wh (m/s²).
    pub fn push(&mut self, s: &Sample) -> f64 {
        self.samples += 1;
        self.running.push(&self.form, s)
    }

    /// Zeroes the reductions and the sample count, keeping the filters' state.
    pub fn restart(&mut self) {
        self.running.values = [0.0; REDUCTION_COUNT];
        self.samples = 0;
    }

    pub fn reductions(&self) -> &[f64; REDUCTION_COUNT] {
        &self.running.values
    }

    pub fn finish(&self, dt: f64, limits: &Limits) -> Metrics {
        Metrics::from_reductions(&self.running.values, self.samples, dt, limits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weighting::wk_gain;
    use std::f64::consts::PI;

    fn run_sine(amplitude: f64, f: f64, seconds: f64, dt: f64) -> (Metrics, f64) {
        let mut acc = Accumulator::new(WkFilter::new(1.0 / dt));
        // Let the filter settle for 10 s before counting, as the formulas assume steady state.
        let settle = (10.0 / dt) as usize;
        let n = (seconds / dt) as usize;
        for i in 0..settle + n {
            if i == settle {
                acc.restart();
            }
            let a = amplitude * (2.0 * PI * f * i as f64 * dt).sin();
            acc.push(&Sample {
                a_h: a,
                a_ut: 0.5 * a,
                a_seat: a,
                a_s: a,
                susp: 0.0,
                tyre: 0.0,
            });
        }
        (acc.finish(dt, &Limits::default()), n as f64 * dt)
    }

    #[test]
    fn metric_indices_match_their_names() {
        let table = [
            (m::VDV_H, "vdv_h"),
            (m::A_WH, "a_wh"),
            (m::CF, "cf"),
            (m::AR_H, "ar_h"),
            (m::AR_UT, "ar_ut"),
            (m::RMS_SUSP, "rms_susp"),
            (m::RMS_TYRE, "rms_tyre"),
            (m::A_W_SPR, "a_w_spr"),
            (m::MAX_A_WH, "max_a_wh"),
            (m::MAX_A_SEAT, "max_a_seat"),
            (m::MAX_SUSP, "max_susp"),
            (m::MAX_TYRE, "max_tyre"),
        ];
        assert_eq!(table.len(), METRIC_COUNT);
        for (i, name) in table {
            assert_eq!(metric_index(name), Some(i), "{name}");
        }
    }

    #[test]
    fn sine_gives_iso_rms_vdv_and_crest_factor() {
        for f in [1.0, 4.0, 8.0, 16.0] {
            let (amp, dt) = (2.0, 0.5e-3);
            let (m, t) = run_sine(amp, f, 20.0, dt);
            let g = amp * wk_gain(f);
            let a_w = g / 2f64.sqrt();
            let vdv = g * (3.0 * t / 8.0).powf(0.25);
            assert!(
                (m.get("a_wh").unwrap() / a_w - 1.0).abs() < 5e-3,
                "f {f}: {} vs {a_w}",
                m.values[m::A_WH]
            );
            assert!(
                (m.get("vdv_h").unwrap() / vdv - 1.0).abs() < 5e-3,
                "f {f}: {} vs {vdv}",
                m.values[0]
            );
            assert!(
                (m.get("cf").unwrap() - 2f64.sqrt()).abs() < 5e-3,
                "f {f}: {}",
                m.values[2]
            );
            assert!((m.get("ar_ut").unwrap() - 0.5).abs() < 1e-12);
        }
    }

    #[test]
    fn violation_sums_relative_excess() {
        let mut red = [0.0; REDUCTION_COUNT];
        red[r::SUM_AWH2] = 1.0;
        red[r::MAX_ASEAT] = 9.0; // 2× the 4.5 limit → +1
        red[r::MAX_SUSP] = 0.1; // inside
        red[r::MAX_TYRE] = 0.058 * 1.5; // +0.5
        let m = Metrics::from_reductions(&red, 10, 1e-3, &Limits::default());
        assert!((m.violation - 1.5).abs() < 1e-12);
        assert!(!m.feasible);
    }

    #[test]
    fn nan_reduction_marks_the_run_blown_up() {
        let mut red = [0.0; REDUCTION_COUNT];
        red[r::SUM_AH2] = f64::NAN;
        let m = Metrics::from_reductions(&red, 10, 1e-3, &Limits::default());
        assert!(m.values.iter().all(|v| v.is_nan()) && !m.feasible);
    }
}
