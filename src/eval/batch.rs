//! The validated [`Batch`] of designs × scenarios every backend takes: designs checked for
//! physical values and RK4 stability, one road profile per distinct seed, W_k at fs = 1/dt.
//! Its fields are private so nothing can change a batch after it was validated.

use super::{RunSettings, Scenario};
use crate::error::{number, Error, Result};
use crate::fingerprint::Fingerprint;
use crate::model::{self, Params};
use crate::road::{RoadProfile, RoadSpec};
use crate::weighting::WkFilter;
use rayon::prelude::*;
use std::sync::Arc;

/// A validated batch: every design × every scenario, the road profiles they drive on, and
/// the W_k coefficients at `fs = 1/dt`. Results come back design-major:
/// row `d·scenarios.len() + s`.
#[derive(Clone, Debug)]
pub struct Batch {
    designs: Vec<Params>,
    scenarios: Vec<Scenario>,
    /// One profile per distinct road seed, all on the same grid step; shared by batches made
    /// with [`Batch::with_designs`].
    roads: Arc<Vec<RoadProfile>>,
    /// For each scenario, the index of its profile in `roads`.
    scenario_road: Vec<usize>,
    settings: RunSettings,
    /// Number of samples (and RK4 steps) N = round(T/dt).
    steps: usize,
    filter: WkFilter,
}

impl Batch {
    /// Builds roads for every seed and validates everything a run could trip on: each
    /// design's parameters and RK4 stability at `dt` (errors name the design row), speeds,
    /// dt, duration and road length.
    pub fn new(
        designs: Vec<Params>,
        scenarios: Vec<Scenario>,
        road: &RoadSpec,
        dx: f64,
        settings: RunSettings,
    ) -> Result<Self> {
        let RunSettings {
            dt,
            duration,
            limits,
        } = settings;
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::Invalid(format!(
                "dt = {dt} s is not valid: expected > 0 s (default 0.0005)"
            )));
        }
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(Error::Invalid(format!(
                "duration = {duration} s is not valid: expected > 0 s"
            )));
        }
        if let Some((name, v, max)) = limits.check() {
            return Err(Error::Invalid(format!(
                "constraint limit {name} = {v} is not valid: expected > 0 and at most {max}"
            )));
        }
        if scenarios.is_empty() {
            return Err(Error::Invalid(
                "no scenarios: give at least one speed and one road seed".into(),
            ));
        }
        for s in &scenarios {
            if !super::speed_is_valid(s.speed_kmh) {
                return Err(Error::Invalid(format!(
                    "speed {} km/h is not valid: expected 0 < speed <= {} km/h",
                    s.speed_kmh,
                    super::MAX_SPEED_KMH
                )));
            }
        }
        let steps_f = (duration / dt).round();
        if steps_f > MAX_STEPS_PER_RUN as f64 {
            return Err(Error::Invalid(format!(
                "duration {} s at dt {} s is {steps_f:.3e} RK4 steps per run, more than the limit of {}: use a larger --dt (the default 0.0005 s is stable for the paper's design) or a shorter --duration",
                number(duration),
                number(dt),
                number(MAX_STEPS_PER_RUN as f64)
            )));
        }
        check_runs(designs.len(), scenarios.len())?;
        let steps = steps_f as usize;
        if steps == 0 {
            return Err(Error::Invalid(format!(
                "duration {duration} s is shorter than one step of {dt} s"
            )));
        }
        validate_designs(&designs, &settings)?;

        let max_speed = scenarios.iter().map(|s| s.speed_kmh).fold(0.0, f64::max) / 3.6;
        let needed = max_speed * steps as f64 * dt;
        // Each distinct road seed's profile, built once (deterministic roads are the same for
        // every seed: one profile).
        let mut road_of_key = std::collections::HashMap::<u64, usize>::new();
        let mut keys = Vec::new();
        let scenario_road: Vec<usize> = scenarios
            .iter()
            .map(|s| {
                let key = if road.is_random() { s.road_seed } else { 0 };
                *road_of_key.entry(key).or_insert_with(|| {
                    keys.push(key);
                    keys.len() - 1
                })
            })
            .collect();
        let samples = keys.len() as f64 * (needed / dx + 2.0);
        if road.is_random() && samples > MAX_BATCH_ROAD_SAMPLES as f64 {
            return Err(Error::Road(format!(
                "{} road seeds of {needed:.1} m each at dx = {} m are {samples:.3e} road \
                 samples ({:.1} GB), more than the limit of {} ({} GB): give fewer road seeds \
                 per run (split them over several runs) or a shorter --duration",
                keys.len(),
                number(dx),
                samples * 8e-9,
                number(MAX_BATCH_ROAD_SAMPLES as f64),
                number(MAX_BATCH_ROAD_SAMPLES as f64 * 8e-9)
            )));
        }
        let mut roads = Vec::with_capacity(keys.len());
        for key in keys {
            let profile = RoadProfile::generate(road, key, needed, dx)?;
            if profile.length() < needed {
                return Err(Error::Road(format!(
                    "the road is {:.3} m long but a run of {duration} s at {:.1} km/h drives {needed:.3} m: use a longer road file or a shorter --duration",
                    profile.length(),
                    max_speed * 3.6
                )));
            }
            roads.push(profile);
        }
        let dx_used = roads[0].dx;
        if roads.iter().any(|r| r.dx != dx_used) {
            return Err(Error::Road(
                "all road profiles of a batch must share one grid step".into(),
            ));
        }
        Ok(Self {
            designs,
            scenarios,
            roads: Arc::new(roads),
            scenario_road,
            settings,
            steps,
            filter: WkFilter::new(1.0 / dt),
        })
    }

    /// The same scenarios, roads and settings with other designs, validated like
    /// [`Batch::new`]'s: an optimiser builds its roads once, not once per generation.
    pub fn with_designs(&self, designs: Vec<Params>) -> Result<Self> {
        check_runs(designs.len(), self.scenarios.len())?;
        validate_designs(&designs, &self.settings)?;
        Ok(self.sharing_roads(designs))
    }

    /// The designs `range` of this batch with its scenarios, roads and settings (already
    /// validated): a part for one of several devices.
    pub fn design_range(&self, range: std::ops::Range<usize>) -> Self {
        self.sharing_roads(self.designs[range].to_vec())
    }

    /// This batch's scenarios, roads and settings around `designs` (already validated).
    fn sharing_roads(&self, designs: Vec<Params>) -> Self {
        Self {
            designs,
            scenarios: self.scenarios.clone(),
            roads: Arc::clone(&self.roads),
            scenario_road: self.scenario_road.clone(),
            settings: self.settings,
            steps: self.steps,
            filter: self.filter,
        }
    }

    /// The designs, in row order.
    pub fn designs(&self) -> &[Params] {
        &self.designs
    }

    /// The scenarios each design runs, in column order.
    pub fn scenarios(&self) -> &[Scenario] {
        &self.scenarios
    }

    /// The distinct road profiles (one per road seed of a random road).
    /// The road set, shared between batches made from this one ([`Batch::with_designs`]):
    /// the GPU backend keeps it uploaded while the same set comes back.
    pub fn roads_shared(&self) -> &Arc<Vec<RoadProfile>> {
        &self.roads
    }

    pub fn roads(&self) -> &[RoadProfile] {
        &self.roads
    }

    /// The road profile scenario `s` drives on.
    pub fn road_of(&self, s: usize) -> &RoadProfile {
        &self.roads[self.scenario_road[s]]
    }

    /// For each scenario, the index of its profile in [`Batch::roads`].
    pub fn scenario_roads(&self) -> &[usize] {
        &self.scenario_road
    }

    /// Integration settings and constraint limits.
    pub fn settings(&self) -> &RunSettings {
        &self.settings
    }

    /// Number of samples (and RK4 steps) per run, N = round(T/dt).
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Adds to `h` everything of the batch that decides a design's results apart from the
    /// design: the scenarios, their roads' heights, dt, the duration and the constraint
    /// limits.
    pub fn fingerprint_runs(&self, h: &mut Fingerprint) {
        h.u64(self.scenarios.len() as u64);
        for (s, &road) in self.scenarios.iter().zip(&self.scenario_road) {
            let profile = &self.roads[road];
            h.f64s(&[s.speed_kmh, profile.dx]).u64(s.road_seed);
            h.f64s(&profile.z);
        }
        let RunSettings {
            dt,
            duration,
            limits,
        } = self.settings;
        h.f64s(&[
            dt,
            duration,
            limits.max_a_seat,
            limits.max_susp,
            limits.max_tyre,
        ]);
    }

    /// The W_k coefficients at fs = 1/dt.
    pub fn filter(&self) -> &WkFilter {
        &self.filter
    }

    /// Like [`Batch::with_designs`], but a refused design is left out instead of failing the
    /// batch: returns the batch of the accepted designs and, for every design given, `None`
    /// if it is in the batch or the reason it was refused.
    pub fn with_accepted_designs(&self, designs: Vec<Params>) -> (Self, Vec<Option<Error>>) {
        let verdicts: Vec<Option<Error>> = designs
            .par_iter()
            .map(|d| validate_design(d, &self.settings).err())
            .collect();
        let accepted = designs
            .into_iter()
            .zip(&verdicts)
            .filter(|(_, v)| v.is_none())
            .map(|(d, _)| d)
            .collect();
        (self.sharing_roads(accepted), verdicts)
    }

    /// Number of runs (designs × scenarios).
    pub fn len(&self) -> usize {
        self.designs.len() * self.scenarios.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Road advance per half step in grid units: `v·dt / (2·dx)`. Road reads happen at half
    /// steps m = 2n, 2n+1, 2n+2, at grid position `m · half_step_advance`.
    pub fn half_step_advance(&self, scenario: usize) -> f64 {
        let road = self.road_of(scenario);
        self.scenarios[scenario].speed_kmh / 3.6 * self.settings.dt / (2.0 * road.dx)
    }
}

/// The most RK4 steps one run may take: 10⁸ is 50 000 s at the default dt.
pub const MAX_STEPS_PER_RUN: usize = 100_000_000;

/// The most runs (designs × scenarios) one batch may hold: each keeps a metrics row and its
/// share of the backend's buffers (about 200 bytes).
pub const MAX_BATCH_RUNS: usize = 50_000_000;

/// Most road heights a batch holds over all its random road seeds: 2.5e8, 2 GB (10 s at
/// 80 km/h on the 5 mm grid is 44 445 heights a seed, so about 5 600 seeds).
pub const MAX_BATCH_ROAD_SAMPLES: usize = 250_000_000;

/// Refuses a batch of more than [`MAX_BATCH_RUNS`] runs.
fn check_runs(designs: usize, scenarios: usize) -> Result<()> {
    let runs = designs as f64 * scenarios as f64;
    if runs > MAX_BATCH_RUNS as f64 {
        return Err(Error::Invalid(format!(
            "{designs} designs × {scenarios} scenarios is {runs:.3e} runs in one batch, more than the limit of {}: split the designs into several files (or shards) and evaluate each",
            number(MAX_BATCH_RUNS as f64)
        )));
    }
    Ok(())
}

/// Designs checked for stability after the first unstable one, to find the least stable:
/// enough for a step that suits a file of designs at once. Each unstable one costs an
/// eigenvalue solve and a bisection (about 0.2 ms on one core), so a huge file at a far too
/// large dt is refused in seconds, not minutes.
const STABILITY_SCAN: usize = 20_000;

/// Each design's parameters and RK4 stability at `settings.dt`; errors name the design.
/// The first design refused is named, whichever thread finds it; when it is refused for
/// its dt, the designs after it are checked too (up to [`STABILITY_SCAN`]) and the error is
/// about the least stable of them, so that its suggested step suits them all.
fn validate_designs(designs: &[Params], settings: &RunSettings) -> Result<()> {
    let first = designs
        .par_iter()
        .enumerate()
        .find_map_first(|(i, d)| validate_design(d, settings).err().map(|e| (i, e)));
    let Some((first, e)) = first else {
        return Ok(());
    };
    let Error::UnstableDt { dt, max_stable } = e else {
        return Err(e.in_design(first));
    };
    let end = designs.len().min(first + 1 + STABILITY_SCAN);
    let later: Vec<(usize, f64)> = designs[first + 1..end]
        .par_iter()
        .enumerate()
        .filter_map(|(k, d)| match validate_design(d, settings) {
            Err(Error::UnstableDt { max_stable, .. }) => Some((first + 1 + k, max_stable)),
            _ => None,
        })
        .collect();
    if later.is_empty() {
        return Err(Error::UnstableDt { dt, max_stable }.in_design(first));
    }
    // The least stable, the earliest of equals.
    let (row, least) = later.iter().fold(
        (first, max_stable),
        |(i, m), &(j, n)| {
            if n < m {
                (j, n)
            } else {
                (i, m)
            }
        },
    );
    Err(Error::UnstableDesigns {
        dt,
        max_stable: least,
        unstable: later.len() + 1,
        checked: end,
    }
    .in_design(row))
}

/// One design's parameters and RK4 stability at `settings.dt`.
pub fn validate_design(d: &Params, settings: &RunSettings) -> Result<()> {
    d.validate()?;
    model::check_stable_dt(
        d,
        settings.dt,
        settings.limits.max_tyre,
        settings.limits.max_susp,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_of_more_runs_than_the_limit_is_refused_by_its_count() {
        assert!(check_runs(MAX_BATCH_RUNS / 2, 2).is_ok());
        let e = check_runs(MAX_BATCH_RUNS / 2 + 1, 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("2 scenarios") && e.contains("more than the limit of 5e7"),
            "{e}"
        );
    }

    /// Of designs unstable at dt, the first is found whichever thread checks it, and the
    /// error is about the least stable one, with a step that suits every design.
    #[test]
    fn unstable_designs_are_refused_by_the_least_stable_with_a_step_for_all() {
        use crate::model::p;
        let settings = RunSettings::default();
        let mut designs = vec![Params::default(); 20_000];
        // Stiffer necks are less stable: design 9 001 (1-based) is refused first, design
        // 10 002 is the least stable.
        designs[9_000].set(p::K_H, 3e8);
        designs[10_001].set(p::K_H, 1e9);
        let e = validate_designs(&designs, &settings).unwrap_err();
        let Error::Design { row, inner } = e else {
            panic!("{e}")
        };
        assert_eq!(row, 10_002);
        let Error::UnstableDesigns {
            max_stable,
            unstable,
            checked,
            ..
        } = *inner
        else {
            panic!("{inner}")
        };
        assert_eq!((unstable, checked), (2, 20_000));
        let suggested = RunSettings {
            dt: crate::error::suggested_dt(max_stable),
            ..settings
        };
        validate_designs(&designs, &suggested).unwrap();
        // One unstable design is named alone.
        designs[10_001].set(p::K_H, 310_000.0);
        let e = validate_designs(&designs, &settings).unwrap_err();
        assert!(
            matches!(&e, Error::Design { row: 9_001, inner } if matches!(**inner, Error::UnstableDt { .. })),
            "{e}"
        );
    }
}
