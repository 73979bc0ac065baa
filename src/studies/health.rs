//! ISO 2631-1 health guidance (Annex B) and comfort (Annex C), SPEC §8: exposure times to the
//! boundaries of the health guidance caution zone, and the comfort label of a weighted RMS.

/// ISO 2631-1 health guidance caution zone boundaries (SPEC §8), `[health]` in a config.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HealthBoundaries {
    /// Eq. B.1 lower and upper boundary at 8 h (m/s²). ISO 2631-1: 0.43 and 0.86.
    pub b1_lower: f64,
    pub b1_upper: f64,
    /// Eq. B.2 lower and upper VDV boundary (m/s^1.75). ISO 2631-1: 8.5 and 17.
    pub b2_lower: f64,
    pub b2_upper: f64,
}

impl Default for HealthBoundaries {
    fn default() -> Self {
        Self {
            b1_lower: 0.43,
            b1_upper: 0.86,
            b2_lower: 8.5,
            b2_upper: 17.0,
        }
    }
}

impl HealthBoundaries {
    /// The first boundary that is out of order, as `(field, value, what would be valid)`:
    /// each lower boundary above 0, each upper one above its lower.
    pub fn check(&self) -> Option<(&'static str, f64, &'static str)> {
        if !(self.b1_lower > 0.0 && self.b1_lower.is_finite()) {
            return Some(("b1_lower", self.b1_lower, "> 0 m/s² (ISO 2631-1: 0.43)"));
        }
        if !(self.b1_upper > self.b1_lower && self.b1_upper.is_finite()) {
            return Some((
                "b1_upper",
                self.b1_upper,
                "> health.b1_lower m/s² (ISO 2631-1: 0.86)",
            ));
        }
        if !(self.b2_lower > 0.0 && self.b2_lower.is_finite()) {
            return Some(("b2_lower", self.b2_lower, "> 0 m/s^1.75 (ISO 2631-1: 8.5)"));
        }
        if !(self.b2_upper > self.b2_lower && self.b2_upper.is_finite()) {
            return Some((
                "b2_upper",
                self.b2_upper,
                "> health.b2_lower m/s^1.75 (ISO 2631-1: 17)",
            ));
        }
        None
    }
}

/// Reference exposure of the eq. B.1 boundaries (h).
pub const B1_REFERENCE_HOURS: f64 = 8.0;

/// Exposure times (h) to the lower and upper caution-zone boundaries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// Eq. B.1, `a_w·T^½ = const`: `T = 8 h·(boundary/a_w)²`.
    pub b1_lower_h: f64,
    pub b1_upper_h: f64,
    /// Eq. B.2 through VDV, which grows as `T^¼`: a run of `run_s` seconds with `vdv` reaches
    /// a boundary after `T = run_s·(boundary/vdv)⁴`.
    pub b2_lower_h: f64,
    pub b2_upper_h: f64,
}

/// Exposure times for weighted RMS `a_w` (m/s²) and VDV `vdv` (m/s^1.75) measured over a run
/// of `run_s` seconds. Zero vibration gives infinite times.
pub fn exposure(a_w: f64, vdv: f64, run_s: f64, limits: &HealthBoundaries) -> Exposure {
    let b1 = |boundary: f64| B1_REFERENCE_HOURS * (boundary / a_w).powi(2);
    let b2 = |boundary: f64| run_s * (boundary / vdv).powi(4) / 3600.0;
    Exposure {
        b1_lower_h: b1(limits.b1_lower),
        b1_upper_h: b1(limits.b1_upper),
        b2_lower_h: b2(limits.b2_lower),
        b2_upper_h: b2(limits.b2_upper),
    }
}

/// ISO 2631-1 Annex C comfort bands (m/s²): `(from, to, label)`. The standard's bands
/// overlap; a value inside an overlap carries both labels.
pub const COMFORT_BANDS: [(f64, f64, &str); 6] = [
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, f64::INFINITY, "extremely uncomfortable"),
];

/// The Annex C label of weighted RMS `a_w` (m/s²). Each band is half open, `[from, to)`, so
/// a value on an edge belongs to the band it opens; overlapping bands are joined with " / ".
pub fn comfort_label(a_w: f64) -> String {
    if !a_w.is_finite() {
        return "n/a".into();
    }
    let labels: Vec<&str> = COMFORT_BANDS
        .iter()
        .filter(|(lo, hi, _)| a_w >= *lo && a_w < *hi)
        .map(|b| b.2)
        .collect();
    labels.join(" / ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exposure_times_follow_annex_b_formulas() {
        let h = HealthBoundaries::default();
        // a_w = 0.43 m/s² reaches the lower B.1 boundary in exactly 8 h; the upper in 32 h.
        let e = exposure(0.43, 1.0, 600.0, &h);
        assert!((e.b1_lower_h - 8.0).abs() < 1e-12);
        assert!((e.b1_upper_h - 32.0).abs() < 1e-12);
        // Hand-computed: a_w = 0.5635 (paper Table 6, 120 km/h): 8·(0.43/0.5635)² = 4.658 h.
        let e = exposure(0.5635, 1.0, 600.0, &h);
        assert!((e.b1_lower_h - 4.6584).abs() < 1e-3, "{}", e.b1_lower_h);
        assert!((e.b1_upper_h - 18.634).abs() < 1e-2, "{}", e.b1_upper_h);
        // VDV 1.7 over 600 s reaches 8.5 after 600·5⁴ s = 104.17 h and 17 after 16× that.
        let e = exposure(1.0, 1.7, 600.0, &h);
        assert!((e.b2_lower_h - 104.1667).abs() < 1e-3, "{}", e.b2_lower_h);
        assert!((e.b2_upper_h / e.b2_lower_h - 16.0).abs() < 1e-9);
    }

    #[test]
    fn comfort_labels_at_band_edges() {
        assert_eq!(comfort_label(0.0), "not uncomfortable");
        assert_eq!(comfort_label(0.3149), "not uncomfortable");
        assert_eq!(comfort_label(0.315), "a little uncomfortable");
        assert_eq!(
            comfort_label(0.5),
            "a little uncomfortable / fairly uncomfortable"
        );
        assert_eq!(comfort_label(0.63), "fairly uncomfortable");
        assert_eq!(comfort_label(0.8), "fairly uncomfortable / uncomfortable");
        assert_eq!(comfort_label(1.0), "uncomfortable");
        assert_eq!(comfort_label(1.25), "uncomfortable / very uncomfortable");
        assert_eq!(comfort_label(1.6), "very uncomfortable");
        assert_eq!(
            comfort_label(2.0),
            "very uncomfortable / extremely uncomfortable"
        );
        assert_eq!(comfort_label(2.5), "extremely uncomfortable");
        assert_eq!(comfort_label(f64::NAN), "n/a");
    }
}
