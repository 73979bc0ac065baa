//! TOML configuration → typed [`Config`] → the domain specs the layers below take
//! ([`RoadSpec`], [`RunSettings`], [`SuspensionSpec`], [`HealthBoundaries`], batches). Every
//! key has a default (the paper's value, see `configs/paper.toml`, which a test holds equal to
//! [`Config::default`]); closed sets are enums, so a misspelt value is refused with the valid
//! ones; unknown keys and out-of-range values are refused with the key's name and what would
//! be valid. Only the CLI reads a `Config`: nothing below it sees one.

use crate::error::{did_you_mean, edit_distance, number, Error, Result};
use crate::eval::{speed_is_valid, Batch, RunSettings, Scenario, MAX_SPEED_KMH};
use crate::metrics::{metric_index, Limits, METRIC_NAMES};
use crate::model::{param_index, Params, PARAM_NAMES};
use crate::optim::directions::Partitions;
use crate::optim::{nsga2::Encoding, Algorithm, ConstraintHandling};
use crate::problems::suspension::{Aggregate, SuspensionSpec};
use crate::road::{iso8608_class_gd, RoadKind, RoadSpec, ISO_N0, ISO_N00};
use crate::studies::health::HealthBoundaries;
use serde::de::Unexpected;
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
    pub health: HealthBoundaries,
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
    pub kind: RoadKind,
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
            kind: RoadKind::Iso8608,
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
    pub aggregate: Aggregate,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            speeds_kmh: vec![80.0],
            road_seeds: vec![0],
            aggregate: Aggregate::Mean,
        }
    }
}

/// Optimisation settings (SPEC §6). Defaults are the paper's.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimizeConfig {
    /// `nsga2`, `nsga3` or `mopso-cd`.
    pub algorithm: Algorithm,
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
    pub encoding: Encoding,
    /// Archive size of MOPSO-CD. Paper: 100.
    pub archive: usize,
    /// MOPSO-CD's inertia weight w, from 0 to below 1. Raquel & Naval: 0.4.
    pub inertia: f64,
    /// MOPSO-CD constraint handling: `feasibility` (feasible first) or `penalty` (the paper's).
    pub constraint_handling: ConstraintHandling,
    /// NSGA-III's reference directions: `P` or `[P1, P2]` (Deb & Jain's two layers); unset,
    /// the most directions that fit `pop`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub partitions: Option<PartitionsSetting>,
}

impl Default for OptimizeConfig {
    fn default() -> Self {
        let paper = SuspensionSpec::paper();
        Self {
            algorithm: Algorithm::Nsga2,
            pop: 100,
            generations: 100,
            seed: 1,
            variables: paper
                .variables
                .iter()
                .map(|&i| PARAM_NAMES[i].to_string())
                .collect(),
            lower: paper.lower,
            upper: paper.upper,
            objectives: paper
                .objectives
                .iter()
                .map(|&k| METRIC_NAMES[k].to_string())
                .collect(),
            encoding: Encoding::Real,
            archive: 100,
            inertia: crate::optim::mopso::MopsoSettings::default().inertia,
            constraint_handling: ConstraintHandling::Feasibility,
            partitions: None,
        }
    }
}

/// A TOML error as one line naming the dotted key and its line where the error sits on a
/// `key = value` line (an unknown enum value, a wrong type), else toml's own report.
fn describe_toml_error(text: &str, e: &toml::de::Error) -> Error {
    let located = e.span().and_then(|span| {
        let line_no = text[..span.start.min(text.len())].matches('\n').count();
        let lines: Vec<&str> = text.lines().collect();
        let (key, value) = lines.get(line_no)?.split_once('=')?;
        let key = key.trim();
        let section = lines[..line_no].iter().rev().find_map(|l| {
            let l = l.trim();
            l.strip_prefix('[')
                .and_then(|r| r.split(']').next())
                .map(|t| t.trim().to_string())
        });
        let dotted = section.map_or(key.to_string(), |t| format!("{t}.{key}"));
        let value = value.split('#').next().unwrap_or("").trim();
        Some(format!(
            "line {}: `{dotted}` = {value}: {}{}",
            line_no + 1,
            e.message(),
            typo_hint(e.message())
        ))
    });
    Error::Invalid(located.unwrap_or_else(|| {
        format!(
            "invalid config: {}{}",
            e.to_string().trim_end(),
            typo_hint(e.message())
        )
    }))
}

/// For serde's "unknown field `x`, expected one of `a`, `b`, …": "; did you mean `a`?" where
/// `x` is a small edit away from exactly one of the names (`simulaton`, `durtion`), else "".
fn typo_hint(message: &str) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return String::new();
    };
    let Some((unknown, expected)) = rest.split_once('`') else {
        return String::new();
    };
    let names: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    let allowed = if unknown.chars().count() >= 6 { 2 } else { 1 };
    let near: Vec<&str> = names
        .into_iter()
        .filter(|n| edit_distance(unknown, n) <= allowed)
        .collect();
    match near.as_slice() {
        [one] => format!("; {}", did_you_mean(&[one]).expect("one name")),
        _ => String::new(),
    }
}

/// A config value as an error message shows it (numbers through [`number`]).
trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        number(*self)
    }
}

impl Shown for &str {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl Shown for &String {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl Shown for String {
    fn shown(&self) -> String {
        self.clone()
    }
}

fn bad(key: &str, value: impl Shown, valid: &str) -> Error {
    Error::Config {
        key: key.into(),
        value: value.shown(),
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
        let mut cfg = Self::parse(&text).map_err(|e| match e {
            Error::Invalid(message) => Error::File {
                path: path.into(),
                message,
            },
            other => Error::File {
                path: path.into(),
                message: other.to_string(),
            },
        })?;
        // A relative road file is relative to the config that names it, not to wherever the
        // command runs.
        if let Some(file) = &cfg.road.file {
            if file.is_relative() {
                if let Some(folder) = path.parent() {
                    cfg.road.file = Some(folder.join(file));
                }
            }
        }
        Ok(cfg)
    }

    /// Parses and validates TOML text.
    pub fn parse(text: &str) -> Result<Self> {
        let cfg: Config = toml::from_str(text).map_err(|e| describe_toml_error(text, &e))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks names and ranges of everything a run depends on.
    pub fn validate(&self) -> Result<()> {
        for name in self.model.keys() {
            if param_index(name).is_none() {
                return Err(crate::output::table::unknown_parameter(
                    format!("model.{name}"),
                    name,
                ));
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
            || !self.scenarios.speeds_kmh.iter().all(|v| speed_is_valid(*v))
        {
            return Err(bad(
                "scenarios.speeds_kmh",
                format!("{:?}", self.scenarios.speeds_kmh),
                &format!("a non-empty list of speeds in (0, {MAX_SPEED_KMH}] km/h"),
            ));
        }
        if self.scenarios.road_seeds.is_empty() {
            return Err(bad(
                "scenarios.road_seeds",
                "[]",
                "a non-empty list of seeds",
            ));
        }
        if let Some((name, v, max)) = self.constraints.check() {
            return Err(bad(
                &format!("constraints.{name}"),
                v,
                &format!("> 0 and at most {max}"),
            ));
        }
        if let Some((field, value, valid)) = self.health.check() {
            return Err(bad(&format!("health.{field}"), value, valid));
        }
        self.suspension_spec()?;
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
        Ok(match r.kind {
            RoadKind::Iso8608 => {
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
            RoadKind::Paper => {
                if !(r.paper_sq > 0.0) {
                    return Err(bad("road.paper_sq", r.paper_sq, "> 0 m³ (paper: 512e-6)"));
                }
                RoadSpec::Paper {
                    sq: r.paper_sq,
                    n0: r.n0,
                }
            }
            RoadKind::Step => RoadSpec::Step {
                height: r.step_height,
                x0: r.step_x0,
            },
            RoadKind::Bump => {
                if !(r.bump_length > 0.0) {
                    return Err(bad("road.bump_length", r.bump_length, "> 0 m"));
                }
                RoadSpec::Bump {
                    height: r.bump_height,
                    length: r.bump_length,
                    x0: r.bump_x0,
                }
            }
            RoadKind::File => match &r.file {
                Some(path) => RoadSpec::File { path: path.clone() },
                None => {
                    return Err(bad(
                        "road.file",
                        "(missing)",
                        "a CSV path with header x,z when road.kind = \"file\" (`--road-file FILE.csv` on the command line)",
                    ))
                }
            },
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

    /// Why several of this config's scenarios would be the same run, if they would: road
    /// seeds on a road without randomness (a step, a bump or a file), which every seed
    /// drives alike.
    pub fn identical_seeds(&self) -> Option<String> {
        let seeds = self.scenarios.road_seeds.len();
        (seeds > 1 && !self.road.kind.is_random()).then(|| {
            format!(
                "the {} road is the same for every road seed, so its {seeds} seeds give {seeds} \
                 identical runs per design and speed: one seed does the same work once \
                 (seeds vary the iso8608 and paper roads only)",
                self.road.kind
            )
        })
    }

    /// Every speed × road seed of `[scenarios]`, speed-major.
    pub fn scenario_list(&self) -> Vec<Scenario> {
        let s = &self.scenarios;
        s.speeds_kmh
            .iter()
            .flat_map(|&speed_kmh| {
                s.road_seeds.iter().map(move |&road_seed| Scenario {
                    speed_kmh,
                    road_seed,
                })
            })
            .collect()
    }

    /// A validated batch of `designs` × `scenarios` on this config's road and settings.
    pub fn batch(&self, designs: Vec<Params>, scenarios: Vec<Scenario>) -> Result<Batch> {
        Batch::new(
            designs,
            scenarios,
            &self.road_spec()?,
            self.road.dx,
            self.run_settings(),
        )
    }

    /// The suspension problem of `[optimize]` over the base design, names resolved and
    /// bounds checked (errors name the `optimize.*` key).
    pub fn suspension_spec(&self) -> Result<SuspensionSpec> {
        let o = &self.optimize;
        // Names → indices; an unknown name is refused with the list of valid ones.
        let resolve =
            |key: &str, names: &[String], index: fn(&str) -> Option<usize>, valid: &[&str]| {
                names
                    .iter()
                    .map(|n| {
                        index(n).ok_or_else(|| bad(key, n, &format!("one of {}", valid.join(", "))))
                    })
                    .collect::<Result<Vec<_>>>()
            };
        let variables = resolve(
            "optimize.variables",
            &o.variables,
            param_index,
            &PARAM_NAMES,
        );
        let objectives = resolve(
            "optimize.objectives",
            &o.objectives,
            metric_index,
            &METRIC_NAMES,
        );
        let (variables, objectives) = (variables?, objectives?);
        let spec = SuspensionSpec {
            base: self.base_design(),
            variables,
            lower: o.lower.clone(),
            upper: o.upper.clone(),
            objectives,
            aggregate: self.scenarios.aggregate,
            linear: self.simulation.linear,
        };
        if let Some((field, value, valid)) = spec.check() {
            return Err(bad(&format!("optimize.{field}"), value, &valid));
        }
        Ok(spec)
    }
}

/// `optimize.partitions` in a config: `P` or `[P1, P2]`, as `--partitions P` or `P1,P2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PartitionsSetting(pub Partitions);

impl<'de> serde::Deserialize<'de> for PartitionsSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visit;
        const EXPECTED: &str = "P or [P1, P2], integers >= 1";
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = PartitionsSetting;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(EXPECTED)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Self::Value, E> {
                match usize::try_from(v) {
                    Ok(p) if p >= 1 => Ok(PartitionsSetting(Partitions::One(p))),
                    _ => Err(E::invalid_value(Unexpected::Unsigned(v), &EXPECTED)),
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<Self::Value, E> {
                match u64::try_from(v) {
                    Ok(v) => self.visit_u64(v),
                    Err(_) => Err(E::invalid_value(Unexpected::Signed(v), &EXPECTED)),
                }
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Self::Value, A::Error> {
                let mut layers = Vec::new();
                while let Some(p) = seq.next_element::<usize>()? {
                    if p == 0 {
                        return Err(serde::de::Error::invalid_value(
                            Unexpected::Unsigned(0),
                            &EXPECTED,
                        ));
                    }
                    layers.push(p);
                }
                match layers[..] {
                    [p] => Ok(PartitionsSetting(Partitions::One(p))),
                    [a, b] => Ok(PartitionsSetting(Partitions::Two(a, b))),
                    _ => Err(serde::de::Error::invalid_length(layers.len(), &EXPECTED)),
                }
            }
        }
        d.deserialize_any(Visit)
    }
}

impl serde::Serialize for PartitionsSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_seq(self.0.per_layer())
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
    fn a_misspelt_section_or_key_gets_the_name_it_is_near() {
        for (toml, hint) in [
            ("[simulaton]\nduration = 1\n", "did you mean `simulation`?"),
            ("[simulation]\ndurtion = 1\n", "did you mean `duration`?"),
            ("[constraint]\n", "did you mean `constraints`?"),
            ("[optimize]\nseeed = 3\n", "did you mean `seed`?"),
        ] {
            let e = Config::parse(toml).unwrap_err().to_string();
            assert!(e.contains(hint), "{toml}: {e}");
        }
        // Far from every name, or near two of them: no guess.
        let e = Config::parse("[optimize]\npopulation = 1\n")
            .unwrap_err()
            .to_string();
        assert!(!e.contains("did you mean"), "{e}");
        assert_eq!(
            typo_hint("unknown field `ab`, expected one of `aa`, `bb`"),
            ""
        );
        assert_eq!(
            typo_hint("unknown field `ab`, expected one of `aa`, `cc`"),
            "; did you mean `aa`?"
        );
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "ab"), 2);
    }

    #[test]
    fn misspelt_closed_set_values_name_the_key_and_the_valid_values() {
        for (toml, key, valid) in [
            (
                "[optimize]\nalgorithm = \"bogus\"\n",
                "optimize.algorithm",
                "mopso-cd",
            ),
            (
                "[optimize]\nencoding = \"gray\"\n",
                "optimize.encoding",
                "binary",
            ),
            (
                "[road]\nkind = \"Step\"  # capitalised\n",
                "road.kind",
                "iso8608",
            ),
            (
                "[scenarios]\naggregate = \"median\"\n",
                "scenarios.aggregate",
                "worst",
            ),
            (
                "[optimize]\nconstraint_handling = \"soft\"\n",
                "optimize.constraint_handling",
                "penalty",
            ),
        ] {
            let e = Config::parse(toml).unwrap_err().to_string();
            assert!(
                e.contains(key) && e.contains(valid) && e.contains("line 2"),
                "{e}"
            );
        }
    }

    #[test]
    fn health_boundaries_blame_the_key_that_is_wrong() {
        let e = Config::parse("[health]\nb1_lower = 0.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("health.b1_lower"), "{e}");
        let e = Config::parse("[health]\nb2_upper = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("health.b2_upper"), "{e}");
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
