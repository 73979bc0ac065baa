//! Multi-objective optimisation over batch evaluation: the [`Problem`] interface (a whole
//! population per call, so one backend call per generation), the optimisers' shared result
//! and per-generation statistics, and the algorithms (NSGA-II, NSGA-III, MOPSO-CD).

/// Declares `static $name: LazyLock<fn(..) -> ..>` holding `$body` (an `#[inline(always)]`
/// function) compiled for the widest vector unit this CPU has: AVX-512, else AVX2, else the
/// library's baseline build (128-bit SSE2 on x86-64); both wide builds also use BMI1/2 and
/// POPCNT (one instruction for the sort's bit counts), and are picked only where the CPU has
/// them. For the few loops in the optimisers that run over long arrays and pay for wider
/// registers.
macro_rules! widest_build {
    ($(#[$doc:meta])* static $name:ident: fn($($arg:ident: $t:ty),*) $(-> $ret:ty)? = $body:path;) => {
        $(#[$doc])*
        static $name: std::sync::LazyLock<fn($($t),*) $(-> $ret)?> =
            std::sync::LazyLock::new(|| {
                #[cfg(target_arch = "x86_64")]
                {
                    #[target_feature(enable = "avx512f,avx2,bmi1,bmi2,popcnt")]
                    unsafe fn avx512($($arg: $t),*) $(-> $ret)? {
                        $body($($arg),*)
                    }
                    #[target_feature(enable = "avx2,bmi1,bmi2,popcnt")]
                    unsafe fn avx2($($arg: $t),*) $(-> $ret)? {
                        $body($($arg),*)
                    }
                    let scalar = is_x86_feature_detected!("bmi1")
                        && is_x86_feature_detected!("bmi2")
                        && is_x86_feature_detected!("popcnt");
                    if scalar && is_x86_feature_detected!("avx512f") {
                        // SAFETY: the feature was just detected.
                        return |$($arg),*| unsafe { avx512($($arg),*) };
                    }
                    if scalar && is_x86_feature_detected!("avx2") {
                        // SAFETY: as above.
                        return |$($arg),*| unsafe { avx2($($arg),*) };
                    }
                }
                $body
            });
    };
}

pub mod association;
pub mod checkpoint;
pub mod directions;
mod distinct;
pub mod mopso;
pub mod nsga2;
pub mod nsga3;
pub mod pareto;
pub mod sorting;
mod variation;

use crate::error::Result;

/// One evaluated solution: objectives (minimised) and total constraint violation (≥ 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    pub objectives: Vec<f64>,
    /// 0 when feasible; +∞ when any objective is not finite (a blown-up run).
    pub violation: f64,
}

impl Evaluation {
    /// Builds an evaluation; a non-finite objective or violation makes it infinitely
    /// infeasible, so it can never enter a front.
    pub fn new(objectives: Vec<f64>, violation: f64) -> Self {
        let bad =
            objectives.iter().any(|v| !v.is_finite()) || !violation.is_finite() || violation < 0.0;
        Self {
            objectives,
            violation: if bad { f64::INFINITY } else { violation },
        }
    }

    pub fn is_feasible(&self) -> bool {
        self.violation == 0.0
    }

    /// Moves the evaluation out of a candidate list that is about to be dropped, leaving
    /// one with no objectives in its place: survivors are taken, not cloned.
    pub(crate) fn take(&mut self) -> Self {
        std::mem::replace(
            self,
            Self {
                objectives: Vec::new(),
                violation: 0.0,
            },
        )
    }
}

/// A problem evaluated a population at a time.
pub trait Problem {
    fn name(&self) -> String;
    /// What a checkpoint records of the problem's definition, beyond its name, so that a
    /// run is resumed only on the problem it was saved on: a fingerprint of whatever a
    /// config decides (nothing for the fixed test problems).
    fn definition(&self) -> String {
        String::new()
    }
    /// Lower and upper bounds of each variable.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    fn objective_count(&self) -> usize;
    /// Evaluates every row of `xs` in one call.
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>>;
    /// Bits per variable for the binary encoding (default 20).
    fn bits(&self) -> Vec<usize> {
        vec![20; self.bounds().0.len()]
    }
    /// Hypervolume reference point, where the problem has one (for `--history`).
    fn reference_point(&self) -> Option<Vec<f64>> {
        None
    }
}

/// How long a run goes on, and where its state is saved or restored.
#[derive(Clone, Debug, Default)]
pub struct Control {
    /// Stop once this many evaluations were spent (checked after each generation).
    pub max_evaluations: Option<usize>,
    /// Stop once this much wall time (s) has passed (checked after each generation).
    pub max_seconds: Option<f64>,
    /// Write the whole optimiser state here every `checkpoint_every` generations and when
    /// the run stops.
    pub checkpoint: Option<std::path::PathBuf>,
    /// Generations between checkpoints (0 means 10).
    pub checkpoint_every: usize,
    /// Continue the run saved in this checkpoint.
    pub resume: Option<std::path::PathBuf>,
    /// Compute each generation's hypervolume for [`GenerationStats`] (exact, up to 3
    /// objectives; `--history` asks for it). Off, a generation does no work for it.
    pub track_hypervolume: bool,
    /// Stop after the generation in progress once this is set (the CLI sets it on Ctrl-C or
    /// SIGTERM); the run ends as at any other limit, its last state checkpointed.
    pub interrupt: Option<&'static std::sync::atomic::AtomicBool>,
    /// Designs that take the first places of a new run's starting population (or swarm):
    /// one value per variable, each inside its bounds, at most the population. The other
    /// places are drawn as without them, from the same random stream. Empty: every place is
    /// drawn. A resumed run continues its saved population, so it takes none.
    pub initial: Vec<Vec<f64>>,
}

impl Control {
    /// The hypervolume reference point the statistics should use, if tracking is on.
    pub fn hypervolume_reference(&self, problem: &dyn Problem) -> Option<Vec<f64>> {
        if self.track_hypervolume {
            problem.reference_point()
        } else {
            None
        }
    }

    /// Whether a limit other than the generation count has been reached. An optimiser asks
    /// once per generation and keeps the answer, so the generation it checkpoints as its last
    /// is the one it stops after.
    pub fn should_stop(&self, evaluations: usize, started: std::time::Instant) -> bool {
        self.interrupt
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
            || self.max_evaluations.is_some_and(|m| evaluations >= m)
            || self
                .max_seconds
                .is_some_and(|s| started.elapsed().as_secs_f64() >= s)
    }

    /// Whether a fresh run that `stop`s before its first generation (a limit or a signal
    /// reached during the initial evaluation, or no generations asked for) checkpoints its
    /// initial population, so that `--resume` goes on from that evaluation instead of
    /// naming a file that was never written.
    pub fn checkpoint_initial(&self, stop: bool, generations: usize) -> bool {
        self.checkpoint.is_some() && self.resume.is_none() && (stop || generations == 0)
    }

    /// Whether to write a checkpoint after `generation`.
    pub fn checkpoint_due(&self, generation: usize, last: bool) -> bool {
        let every = if self.checkpoint_every == 0 {
            10
        } else {
            self.checkpoint_every
        };
        self.checkpoint.is_some() && (last || generation.is_multiple_of(every))
    }
}

/// The largest population, swarm or archive an optimiser takes (each member holds its
/// variables, objectives and bookkeeping, and survival sorts twice as many).
pub const MAX_POPULATION: usize = 2_000_000;

/// Refuses a population, swarm or archive size of 0 or above [`MAX_POPULATION`], as the
/// config error of `key` (`optimize.pop`, `optimize.archive`), which callers name as their
/// flag or keyword ([`crate::error::Error::as_given`]).
pub(crate) fn check_size(key: &str, n: usize) -> Result<()> {
    if n == 0 || n > MAX_POPULATION {
        return Err(size_error(key, n, format!("1 to {MAX_POPULATION}")));
    }
    Ok(())
}

/// Refuses an inertia weight outside [0, 1) or not a number, as the config error of
/// `optimize.inertia`: at w >= 1 a particle's velocity never decays, and a negative w
/// reverses it every iteration.
pub(crate) fn check_inertia(w: f64) -> Result<()> {
    if !(0.0..1.0).contains(&w) {
        return Err(crate::error::Error::Config {
            key: "optimize.inertia".to_string(),
            value: w.to_string(),
            valid: "a number from 0 to below 1 (Raquel & Naval's MOPSO-CD: 0.4)".to_string(),
        });
    }
    Ok(())
}

/// Refuses initial designs that a run of `pop` in the box `lo..=hi` cannot start from: more
/// than `pop`, a wrong length, a value outside its bounds or not finite (design k is the
/// k-th, 1-based), or any with `resume`.
pub(crate) fn check_initial(control: &Control, lo: &[f64], hi: &[f64], pop: usize) -> Result<()> {
    use crate::error::Error;
    let initial = &control.initial;
    if initial.is_empty() {
        return Ok(());
    }
    if control.resume.is_some() {
        return Err(Error::Invalid(
            "initial designs start a new run, and a resumed run continues its saved population: \
             give one or the other"
                .into(),
        ));
    }
    if initial.len() > pop {
        return Err(Error::Invalid(format!(
            "{} initial designs are more than the population of {pop}: give at most {pop}, or a \
             larger population",
            initial.len()
        )));
    }
    for (k, x) in initial.iter().enumerate() {
        if x.len() != lo.len() {
            return Err(Error::Invalid(format!(
                "initial design {} has {} values where the problem has {} variables",
                k + 1,
                x.len(),
                lo.len()
            )));
        }
        for (j, &v) in x.iter().enumerate() {
            if !(lo[j]..=hi[j]).contains(&v) {
                return Err(Error::Invalid(format!(
                    "initial design {}, variable {}: {v} is not inside its bounds [{}, {}]",
                    k + 1,
                    j + 1,
                    lo[j],
                    hi[j]
                )));
            }
        }
    }
    Ok(())
}

fn size_error(key: &str, n: usize, valid: String) -> crate::error::Error {
    crate::error::Error::Config {
        key: key.to_string(),
        value: n.to_string(),
        valid,
    }
}

/// Per-generation statistics for progress bars and `--history`.
#[derive(Clone, Debug)]
pub struct GenerationStats {
    pub generation: usize,
    pub evaluations: usize,
    pub feasible: usize,
    pub non_dominated: usize,
    pub min_violation: f64,
    pub mean_violation: f64,
    /// Best (smallest) value of each objective among feasible solutions so far.
    pub best: Vec<f64>,
    /// Hypervolume of the current feasible front, where the problem has a reference point
    /// and at most 3 objectives.
    pub hypervolume: Option<f64>,
    /// A generation from before a resume, reported again from its checkpoint (so that the
    /// history is whole) rather than run now.
    pub replayed: bool,
}

impl GenerationStats {
    /// Statistics of `pop`, whose feasible front is `front` (indices).
    pub fn of(
        generation: usize,
        evaluations: usize,
        pop: &[Evaluation],
        front: &[usize],
        reference: Option<&[f64]>,
        best: &mut Vec<f64>,
    ) -> Self {
        let hypervolume = reference.and_then(|r| {
            let front_objectives: Vec<Vec<f64>> =
                front.iter().map(|&i| pop[i].objectives.clone()).collect();
            pareto::hypervolume(&front_objectives, r)
        });
        let finite: Vec<f64> = pop
            .iter()
            .map(|e| e.violation)
            .filter(|v| v.is_finite())
            .collect();
        for e in pop.iter().filter(|e| e.is_feasible()) {
            if best.is_empty() {
                *best = e.objectives.clone();
            }
            for (b, v) in best.iter_mut().zip(&e.objectives) {
                *b = b.min(*v);
            }
        }
        Self {
            generation,
            evaluations,
            feasible: pop.iter().filter(|e| e.is_feasible()).count(),
            non_dominated: front.len(),
            min_violation: finite.iter().copied().fold(f64::INFINITY, f64::min),
            mean_violation: if finite.is_empty() {
                f64::NAN
            } else {
                finite.iter().sum::<f64>() / finite.len() as f64
            },
            best: best.clone(),
            hypervolume,
            replayed: false,
        }
    }
}

/// The final set an optimiser returns: feasible, non-dominated, finite.
#[derive(Clone, Debug, Default)]
pub struct Front {
    pub x: Vec<Vec<f64>>,
    pub evaluations: Vec<Evaluation>,
    /// Problem evaluations spent.
    pub evaluations_used: usize,
    /// Why the run ended early, if an evaluation failed (a GPU lost partway): the front is
    /// then the last finished generation's, and its checkpoint was written.
    pub failure: Option<Failure>,
    /// Where this process's run spent its time outside the problem's evaluations.
    pub host: HostSeconds,
}

/// Wall time (s) an optimiser spent in its own steps, outside the problem's evaluations:
/// what an evaluator waits through between two of its calls. A resumed run counts this
/// process only.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HostSeconds {
    /// Ranking and survival: non-dominated sorting, crowding or niching, and truncation
    /// (NSGA-II, NSGA-III); the archive's update and its crowding order (MOPSO-CD).
    pub selection: f64,
    /// Making the next candidates: tournaments, crossover, mutation and the duplicate
    /// checks (NSGA-II, NSGA-III); the particles' moves and mutation (MOPSO-CD).
    pub variation: f64,
}

impl HostSeconds {
    /// `work`'s result, its wall time added to `slot` (one of the fields above).
    pub(crate) fn timed<T>(slot: &mut f64, work: impl FnOnce() -> T) -> T {
        let started = std::time::Instant::now();
        let out = work();
        *slot += started.elapsed().as_secs_f64();
        out
    }
}

/// An evaluation that failed in `generation` (1-based) after the earlier ones had finished.
#[derive(Clone, Debug)]
pub struct Failure {
    pub generation: usize,
    pub error: std::sync::Arc<crate::error::Error>,
}

impl Front {
    /// The members `members` of a population (`xs`, `evals`) after `used` evaluations.
    pub(crate) fn of(
        xs: &[Vec<f64>],
        evals: &[Evaluation],
        members: &[usize],
        used: usize,
    ) -> Self {
        Self {
            x: members.iter().map(|&i| xs[i].clone()).collect(),
            evaluations: members.iter().map(|&i| evals[i].clone()).collect(),
            evaluations_used: used,
            failure: None,
            host: HostSeconds::default(),
        }
    }

    /// This front with the run's host time.
    pub(crate) fn with_host(self, host: HostSeconds) -> Self {
        Self { host, ..self }
    }

    /// This front as what remains of a run whose evaluation failed in `generation`.
    pub(crate) fn failed_in(self, generation: usize, error: crate::error::Error) -> Self {
        Self {
            failure: Some(Failure {
                generation,
                error: std::sync::Arc::new(error),
            }),
            ..self
        }
    }

    /// Whether the run ended on its backend's failure: a failed generation other than one a
    /// stop request ended ([`crate::error::Error::Stopped`]).
    pub fn backend_failed(&self) -> bool {
        self.failure
            .as_ref()
            .is_some_and(|f| !matches!(*f.error, crate::error::Error::Stopped))
    }

    pub fn objectives(&self) -> Vec<Vec<f64>> {
        self.evaluations
            .iter()
            .map(|e| e.objectives.clone())
            .collect()
    }
}

/// `pop` points drawn uniformly in the box `[lo, hi]`, variable after variable, the first of
/// them then replaced by `initial` (see [`Control::initial`]): the starting population of
/// every optimiser here (the same draws from the same stream, given designs or not).
pub(crate) fn starting_population(
    rng: &mut impl rand::Rng,
    pop: usize,
    (lo, hi): (&[f64], &[f64]),
    initial: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    let mut xs: Vec<Vec<f64>> = (0..pop)
        .map(|_| {
            lo.iter()
                .zip(hi)
                .map(|(&l, &h)| rng.random_range(l..=h))
                .collect()
        })
        .collect();
    for (x, given) in xs.iter_mut().zip(initial) {
        x.clone_from(given);
    }
    xs
}

/// Which optimiser runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
pub enum Algorithm {
    /// NSGA-II (Deb et al. 2002).
    #[serde(rename = "nsga2")]
    Nsga2,
    /// MOPSO-CD (Raquel & Naval 2005).
    #[serde(rename = "mopso-cd")]
    MopsoCd,
    /// NSGA-III (Deb & Jain 2014).
    #[serde(rename = "nsga3")]
    Nsga3,
}

impl Algorithm {
    /// Refuses a population the algorithm cannot run (config key `optimize.pop`): NSGA-II
    /// pairs its parents and needs an even number of at least 4, NSGA-III at least 4.
    pub fn check_pop(self, pop: usize) -> Result<()> {
        // Each algorithm's own range, so that `--pop 0` gets the same answer as `--pop 1`.
        let (fits, valid) = match self {
            Self::Nsga2 => (pop >= 4 && pop.is_multiple_of(2), "an even number"),
            Self::Nsga3 => (pop >= 4, "a number"),
            Self::MopsoCd => return check_size("optimize.pop", pop),
        };
        if fits && pop <= MAX_POPULATION {
            return Ok(());
        }
        Err(size_error(
            "optimize.pop",
            pop,
            format!("{valid} from 4 to {MAX_POPULATION} for {self}"),
        ))
    }

    /// Every algorithm, in the order the CLI lists them.
    pub const ALL: [Self; 3] = [Self::Nsga2, Self::MopsoCd, Self::Nsga3];

    /// The name users write on the command line and in configs (`nsga2`, `mopso-cd`).
    pub fn key(self) -> &'static str {
        match self {
            Self::Nsga2 => "nsga2",
            Self::MopsoCd => "mopso-cd",
            Self::Nsga3 => "nsga3",
        }
    }
}

/// One optimiser run as the CLI and the Python module ask for it: the algorithm and the
/// settings that some of the three read; everything else is at its default.
#[derive(Clone, Debug)]
pub struct Plan {
    pub algorithm: Algorithm,
    pub pop: usize,
    pub generations: usize,
    pub seed: u64,
    /// MOPSO-CD's archive capacity.
    pub archive: usize,
    /// MOPSO-CD's inertia weight w (Raquel & Naval: 0.4).
    pub inertia: f64,
    /// NSGA-II's chromosome.
    pub encoding: nsga2::Encoding,
    /// MOPSO-CD's constraint handling.
    pub constraints: ConstraintHandling,
    /// NSGA-III's reference directions (`None`: its default for the objective count).
    pub partitions: Option<directions::Partitions>,
}

impl Plan {
    /// Refuses a population, archive or set of reference directions the plan's algorithm
    /// cannot run on a problem of `objectives` objectives, as each run would: callers check
    /// before they open a backend (a GPU) or print a run's banner.
    pub fn check(&self, objectives: usize) -> Result<()> {
        self.algorithm.check_pop(self.pop)?;
        match self.algorithm {
            Algorithm::MopsoCd => {
                check_size("optimize.archive", self.archive)?;
                check_inertia(self.inertia)?;
            }
            Algorithm::Nsga3 => {
                let parts = nsga3::partitions_for(objectives, self.pop, self.partitions);
                directions::checked_count(objectives, parts)?;
            }
            Algorithm::Nsga2 => {}
        }
        Ok(())
    }

    /// Runs the plan's algorithm on `problem`.
    pub fn run(
        &self,
        problem: &mut dyn Problem,
        control: &Control,
        on_generation: impl FnMut(&GenerationStats),
    ) -> Result<Front> {
        let (pop, generations, seed) = (self.pop, self.generations, self.seed);
        match self.algorithm {
            Algorithm::Nsga2 => nsga2::run(
                problem,
                &nsga2::Nsga2Settings {
                    pop,
                    generations,
                    seed,
                    encoding: self.encoding,
                    ..Default::default()
                },
                control,
                on_generation,
            ),
            Algorithm::MopsoCd => mopso::run(
                problem,
                &mopso::MopsoSettings {
                    pop,
                    generations,
                    seed,
                    archive: self.archive,
                    inertia: self.inertia,
                    constraints: self.constraints,
                    ..Default::default()
                },
                control,
                on_generation,
            ),
            Algorithm::Nsga3 => nsga3::run(
                problem,
                &nsga3::Nsga3Settings {
                    pop,
                    generations,
                    seed,
                    partitions: self.partitions,
                    ..Default::default()
                },
                control,
                on_generation,
            ),
        }
    }
}

/// The name as the literature writes it (`NSGA-II`, `MOPSO-CD`), for logs, tables and titles.
impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Nsga2 => "NSGA-II",
            Self::MopsoCd => "MOPSO-CD",
            Self::Nsga3 => "NSGA-III",
        })
    }
}

/// Which constraint handling MOPSO-CD uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ConstraintHandling {
    /// Feasible beats infeasible, smaller violation wins (default).
    #[default]
    Feasibility,
    /// The paper's penalty f_p = f + C·violation.
    Penalty,
}
