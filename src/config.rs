//! TOML configuration → typed [`Config`]. Every key has a default (the paper's value, see
//! `configs/paper.toml`, which a test holds equal to [`Config::default`]); unknown keys and
//! out-of-range values are refused with the key's name and what would be valid.

use crate::error::{Error, Result};
use crate::eval::RunSettings;
use crate::metrics::Limits;
use crate::model::{param_index, Params, PARAM_NAMES};
use crate::road::{iso8608_class_gd, RoadSpec, ISO_N0, ISO_N00};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The whole configuration.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Parameter values by public name (SPEC §1); missing ones are the paper's.
    pub model: BTreeMap<String, f64>,
    pub simulation: SimulationConfig,
    pub road: RoadConfig,
    pub scenarios: ScenarioConfig,
    pub constraints: Limits,
    pub optimize: OptimizeConfig,
    pub health: HealthConfig,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationConfig {
    /// RK4 step (s). 0.5 ms: half the ≈ 1.1 ms stability limit of the paper's design.
    pub dt: f64,
    /// Simulated duration per run (s). 10 s: 222 m of road at 80 km/h, enough to average
    /// the class-C road's response while keeping a 10 000-evaluation optimisation fast.
    pub duration: f64,
    /// Switch the tyre and suspension nonlinearities off (k_tnl = k_snl = 0).
    pub linear: bool,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        Self {
            dt: 0.5e-3,
            duration: 10.0,
            linear: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadConfig {
    /// `iso8608` | `paper` | `step` | `bump` | `file`.
    pub kind: String,
    /// ISO 8608 class letter A–H. Class C: G_d(n0) = 256e-6 m³.
    pub class: String,
    /// Explicit G_d(n0) (m³); overrides `class` when set.
    pub gd_n0: Option<f64>,
    /// Reference spatial frequency n0 (cycle/m). ISO 8608: 0.1.
    pub n0: f64,
    /// Low cut-off n00 (cycle/m) keeping the variance finite. 0.011.
    pub n00: f64,
    /// Road grid step (m). 5 mm resolves 1.2 kHz at 80 km/h, far above W_k's band.
    pub dx: f64,
    /// The paper road's S_q (m³). Paper: 512e-6.
    pub paper_sq: f64,
    /// Step height (m) and position (m).
    pub step_height: f64,
    pub step_x0: f64,
    /// Bump height (m), length (m) and start (m).
    pub bump_height: f64,
    pub bump_length: f64,
    pub bump_x0: f64,
    /// Road CSV (`x,z`) for `kind = "file"`.
    pub file: Option<PathBuf>,
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            kind: "iso8608".into(),
            class: "C".into(),
            gd_n0: None,
            n0: ISO_N0,
            n00: ISO_N00,
            dx: 0.005,
            paper_sq: 512e-6,
            step_height: 0.1,
            step_x0: 20.0,
            bump_height: 0.1,
            bump_length: 2.0,
            bump_x0: 20.0,
            file: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    /// Speeds (km/h). Paper: 80.
    pub speeds_kmh: Vec<f64>,
    /// Road realisations.
    pub road_seeds: Vec<u64>,
    /// How an optimisation objective combines scenarios: `mean` or `worst`.
    pub aggregate: String,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            speeds_kmh: vec![80.0],
            road_seeds: vec![0],
            aggregate: "mean".into(),
        }
    }
}

/// Optimisation settings (SPEC §6). Defaults are the paper's.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimizeConfig {
    /// `nsga2` or `mopso-cd`.
    pub algorithm: String,
    /// Population / swarm size. Paper: 100.
    pub pop: usize,
    /// Generations / iterations. Paper: 100.
    pub generations: usize,
    /// Seed of the optimiser's ChaCha stream.
    pub seed: u64,
    /// Design variables by parameter name, with bounds.
    pub variables: Vec<String>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// Objectives by metric name, all minimised.
    pub objectives: Vec<String>,
    /// NSGA-II encoding: `real` (SBX + polynomial mutation) or `binary` (the paper's 51 bits).
    pub encoding: String,
    /// Archive size of MOPSO-CD. Paper: 100.
    pub archive: usize,
}

impl Default for OptimizeConfig {
    fn default() -> Self {
        Self {
            algorithm: "nsga2".into(),
            pop: 100,
            generations: 100,
            seed: 1,
            variables: ["k_s", "c_s", "k_c", "c_c"].map(String::from).to_vec(),
            lower: vec![11_750.0, 350.0, 2_500.0, 131.59],
            upper: vec![35_250.0, 1_050.0, 20_000.0, 1_649.03],
            objectives: [
                "vdv_h", "a_wh", "cf", "ar_h", "ar_ut", "rms_susp", "rms_tyre",
            ]
            .map(String::from)
            .to_vec(),
            encoding: "real".into(),
            archive: 100,
        }
    }
}

/// ISO 2631-1 health guidance caution zone boundaries (SPEC §8).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HealthConfig {
    /// Eq. B.1 lower and upper boundary at 8 h (m/s²). ISO 2631-1: 0.43 and 0.86.
    pub b1_lower: f64,
    pub b1_upper: f64,
    /// Eq. B.2 lower and upper VDV boundary (m/s^1.75). ISO 2631-1: 8.5 and 17.
    pub b2_lower: f64,
    pub b2_upper: f64,
}

impl Default for HealthConfig {
    fn default() -> Self {
        Self {
            b1_lower: 0.43,
            b1_upper: 0.86,
            b2_lower: 8.5,
            b2_upper: 17.0,
        }
    }
}

fn bad(key: &str, value: impl std::fmt::Display, valid: &str) -> Error {
    Error::Config {
        key: key.into(),
        value: value.to_string(),
        valid: valid.into(),
    }
}

impl Config {
    /// Reads and validates a TOML file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::File {
            path: path.into(),
            message: format!("cannot read config: {e}"),
        })?;
        Self::parse(&text).map_err(|e| match e {
            Error::Invalid(message) => Error::File {
                path: path.into(),
                message,
            },
            other => Error::File {
                path: path.into(),
                message: other.to_string(),
            },
        })
    }

    /// Parses and validates TOML text.
    pub fn parse(text: &str) -> Result<Self> {
        let cfg: Config =
            toml::from_str(text).map_err(|e| Error::Invalid(format!("invalid config: {e}")))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks names and ranges of everything a run depends on.
    pub fn validate(&self) -> Result<()> {
        for name in self.model.keys() {
            if param_index(name).is_none() {
                return Err(Error::UnknownParam {
                    name: format!("model.{name}"),
                    valid: PARAM_NAMES.join(", "),
                });
            }
        }
        self.base_design().validate()?;
        let s = &self.simulation;
        if !(s.dt > 0.0 && s.dt.is_finite()) {
            return Err(bad("simulation.dt", s.dt, "> 0 s (default 0.0005)"));
        }
        if !(s.duration > 0.0 && s.duration.is_finite()) {
            return Err(bad("simulation.duration", s.duration, "> 0 s"));
        }
        self.road_spec()?;
        if !(self.road.dx > 0.0 && self.road.dx.is_finite()) {
            return Err(bad("road.dx", self.road.dx, "> 0 m (default 0.005)"));
        }
        if self.scenarios.speeds_kmh.is_empty()
            || self
                .scenarios
                .speeds_kmh
                .iter()
                .any(|v| !(*v > 0.0 && *v <= 1000.0))
        {
            return Err(bad(
                "scenarios.speeds_kmh",
                format!("{:?}", self.scenarios.speeds_kmh),
                "a non-empty list of speeds in (0, 1000] km/h",
            ));
        }
        if self.scenarios.road_seeds.is_empty() {
            return Err(bad(
                "scenarios.road_seeds",
                "[]",
                "a non-empty list of seeds",
            ));
        }
        if !["mean", "worst"].contains(&self.scenarios.aggregate.as_str()) {
            return Err(bad(
                "scenarios.aggregate",
                &self.scenarios.aggregate,
                "`mean` or `worst`",
            ));
        }
        for (name, v) in self.constraints.constraints() {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(&format!("constraints.{name}"), v, "> 0"));
            }
        }
        let h = &self.health;
        if !(h.b1_lower > 0.0 && h.b1_upper > h.b1_lower) {
            return Err(bad(
                "health.b1_upper",
                h.b1_upper,
                "> health.b1_lower > 0 m/s²",
            ));
        }
        if !(h.b2_lower > 0.0 && h.b2_upper > h.b2_lower) {
            return Err(bad(
                "health.b2_upper",
                h.b2_upper,
                "> health.b2_lower > 0 m/s^1.75",
            ));
        }
        Ok(())
    }

    /// The base design: paper values overridden by `[model]`, linearised if asked.
    pub fn base_design(&self) -> Params {
        let mut d = Params::default();
        for (name, v) in &self.model {
            if let Some(i) = param_index(name) {
                d.set(i, *v);
            }
        }
        if self.simulation.linear {
            d = d.linearised();
        }
        d
    }

    /// The road described by `[road]`.
    pub fn road_spec(&self) -> Result<RoadSpec> {
        let r = &self.road;
        Ok(match r.kind.as_str() {
            "iso8608" => {
                let gd_n0 = match r.gd_n0 {
                    Some(g) if g > 0.0 && g.is_finite() => g,
                    Some(g) => return Err(bad("road.gd_n0", g, "> 0 m³ (class C: 256e-6)")),
                    None => iso8608_class_gd(&r.class)
                        .map_err(|_| bad("road.class", &r.class, "one letter A–H"))?,
                };
                if !(r.n0 > 0.0) {
                    return Err(bad("road.n0", r.n0, "> 0 cycle/m (ISO 8608: 0.1)"));
                }
                if !(r.n00 > 0.0) {
                    return Err(bad("road.n00", r.n00, "> 0 cycle/m (default 0.011)"));
                }
                RoadSpec::Iso8608 {
                    gd_n0,
                    n0: r.n0,
                    n00: r.n00,
                }
            }
            "paper" => {
                if !(r.paper_sq > 0.0) {
                    return Err(bad("road.paper_sq", r.paper_sq, "> 0 m³ (paper: 512e-6)"));
                }
                RoadSpec::Paper {
                    sq: r.paper_sq,
                    n0: r.n0,
                }
            }
            "step" => RoadSpec::Step {
                height: r.step_height,
                x0: r.step_x0,
            },
            "bump" => {
                if !(r.bump_length > 0.0) {
                    return Err(bad("road.bump_length", r.bump_length, "> 0 m"));
                }
                RoadSpec::Bump {
                    height: r.bump_height,
                    length: r.bump_length,
                    x0: r.bump_x0,
                }
            }
            "file" => match &r.file {
                Some(path) => RoadSpec::File { path: path.clone() },
                None => {
                    return Err(bad(
                        "road.file",
                        "(missing)",
                        "a CSV path with header x,z when road.kind = \"file\"",
                    ))
                }
            },
            other => {
                return Err(bad(
                    "road.kind",
                    other,
                    "one of iso8608, paper, step, bump, file",
                ))
            }
        })
    }

    /// Integration settings and constraint limits.
    pub fn run_settings(&self) -> RunSettings {
        RunSettings {
            dt: self.simulation.dt,
            duration: self.simulation.duration,
            limits: self.constraints,
        }
    }
}

/// The contents of `configs/paper.toml`, compiled in.
pub const PAPER_TOML: &str = include_str!("../configs/paper.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_toml_holds_every_default() {
        let cfg = Config::parse(PAPER_TOML).unwrap();
        let expected = Config {
            model: PARAM_NAMES
                .iter()
                .zip(crate::model::PAPER_VALUES)
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
            ..Config::default()
        };
        assert_eq!(cfg, expected);
    }

    #[test]
    fn unknown_key_and_parameter_are_named() {
        let e = Config::parse("[simulation]\ndtt = 1e-3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dtt") && e.contains("dt"), "{e}");
        let e = Config::parse("[model]\nk_x = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("k_x") && e.contains("k_s"), "{e}");
    }

    #[test]
    fn out_of_range_value_names_key_and_range() {
        let e = Config::parse("[simulation]\ndt = -1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("simulation.dt") && e.contains("> 0"), "{e}");
        let e = Config::parse("[road]\nclass = \"Q\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("road.class") && e.contains("A–H"), "{e}");
    }
}
