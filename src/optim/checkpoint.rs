//! Optimiser checkpoints: the whole state of a run (population or swarm, archive, personal
//! bests, velocities, RNG position, counters) as JSON, with every float stored by its bit
//! pattern so that a resumed run continues bit-identically to an uninterrupted one.

use super::{Evaluation, GenerationStats};
use crate::error::{Error, Result};
use rand_chacha::ChaCha8Rng;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::Path;

/// Floats by bit pattern (JSON has no NaN or ∞, and decimal text could round).
pub fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

pub fn from_bits(v: &[u64]) -> Vec<f64> {
    v.iter().map(|&b| f64::from_bits(b)).collect()
}

pub fn matrix_bits(m: &[Vec<f64>]) -> Vec<Vec<u64>> {
    m.iter().map(|r| bits(r)).collect()
}

pub fn matrix_from_bits(m: &[Vec<u64>]) -> Vec<Vec<f64>> {
    m.iter().map(|r| from_bits(r)).collect()
}

/// An [`Evaluation`] by bit pattern.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvaluationBits {
    pub objectives: Vec<u64>,
    pub violation: u64,
}

pub fn evals_bits(e: &[Evaluation]) -> Vec<EvaluationBits> {
    e.iter()
        .map(|e| EvaluationBits {
            objectives: bits(&e.objectives),
            violation: e.violation.to_bits(),
        })
        .collect()
}

pub fn evals_from_bits(e: &[EvaluationBits]) -> Vec<Evaluation> {
    e.iter()
        .map(|e| Evaluation {
            objectives: from_bits(&e.objectives),
            violation: f64::from_bits(e.violation),
        })
        .collect()
}

/// A generation's [`GenerationStats`] by bit pattern.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct StatsBits {
    generation: usize,
    evaluations: usize,
    feasible: usize,
    non_dominated: usize,
    min_violation: u64,
    mean_violation: u64,
    best: Vec<u64>,
    hypervolume: Option<u64>,
}

/// The statistics of every generation so far. A checkpoint keeps them, so that a resumed
/// run reports the generations before the resume too: its `--history` is the uninterrupted
/// run's, not the generations after the resume alone. Checkpoints from before they were
/// kept hold none.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct History(Vec<StatsBits>);

impl History {
    /// Reports `stats` and keeps it.
    pub fn record(
        &mut self,
        stats: GenerationStats,
        on_generation: &mut impl FnMut(&GenerationStats),
    ) {
        on_generation(&stats);
        self.0.push(StatsBits {
            generation: stats.generation,
            evaluations: stats.evaluations,
            feasible: stats.feasible,
            non_dominated: stats.non_dominated,
            min_violation: stats.min_violation.to_bits(),
            mean_violation: stats.mean_violation.to_bits(),
            best: bits(&stats.best),
            hypervolume: stats.hypervolume.map(f64::to_bits),
        });
    }

    /// Reports the kept generations again, marked [`GenerationStats::replayed`].
    pub fn replay(&self, on_generation: &mut impl FnMut(&GenerationStats)) {
        for s in &self.0 {
            on_generation(&GenerationStats {
                generation: s.generation,
                evaluations: s.evaluations,
                feasible: s.feasible,
                non_dominated: s.non_dominated,
                min_violation: f64::from_bits(s.min_violation),
                mean_violation: f64::from_bits(s.mean_violation),
                best: from_bits(&s.best),
                hypervolume: s.hypervolume.map(f64::from_bits),
                replayed: true,
            });
        }
    }

    /// Refuses a history that is not generations 0 to `generation` in order (a hand-edited
    /// file); an empty one is a checkpoint from before histories were kept.
    pub fn check(&self, path: &Path, generation: usize) -> Result<()> {
        let whole = self.0.len() == generation + 1
            && self.0.iter().enumerate().all(|(g, s)| s.generation == g);
        expect(
            path,
            "history",
            self.0.is_empty() || whole,
            format!("the statistics of generations 0 to {generation}"),
        )
    }
}

/// The exact position of a ChaCha stream.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    /// Word position (a u128, as decimal text).
    pub word_pos: String,
}

impl RngState {
    pub fn save(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng> {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().map_err(|_| {
            Error::Invalid(format!(
                "checkpoint: bad RNG word position `{}`",
                self.word_pos
            ))
        })?);
        Ok(rng)
    }
}

/// What every optimiser's checkpoint holds besides its population, swarm or archive: the
/// generation it was taken after, the evaluations spent, the best objectives so far, the
/// random stream's position and every generation's statistics. Flattened into each
/// algorithm's snapshot, so its fields sit at the top level of the file.
#[derive(Serialize, Deserialize)]
pub struct Progress {
    generation: usize,
    used: usize,
    best: Vec<u64>,
    rng: RngState,
    #[serde(default)]
    history: History,
}

/// A checked [`Progress`], to go on from.
pub struct Resumed {
    pub generation: usize,
    pub used: usize,
    pub best: Vec<f64>,
    pub rng: ChaCha8Rng,
    pub history: History,
}

impl Progress {
    /// The progress after `generation`, with `used` evaluations spent.
    pub fn new(
        generation: usize,
        used: usize,
        best: &[f64],
        rng: &ChaCha8Rng,
        history: &History,
    ) -> Self {
        Self {
            generation,
            used,
            best: bits(best),
            rng: RngState::save(rng),
            history: history.clone(),
        }
    }

    /// Checks the progress read from `path` against the run (best values of `m` objectives
    /// or none, a generation no later than `generations`, at least `pop` evaluations spent;
    /// the history, the stream), and only then replays the generations so far to
    /// `on_generation`. An optimiser checks the rest of its snapshot first, so that nothing
    /// is reported from a checkpoint it then refuses.
    pub fn resume(
        self,
        path: &Path,
        (m, generations, pop): (usize, usize, usize),
        on_generation: &mut impl FnMut(&GenerationStats),
    ) -> Result<Resumed> {
        expect_progress(
            path,
            (&self.best, m),
            (self.generation, generations),
            (self.used, pop),
        )?;
        self.history.check(path, self.generation)?;
        let rng = self.rng.restore()?;
        self.history.replay(on_generation);
        Ok(Resumed {
            generation: self.generation,
            used: self.used,
            best: from_bits(&self.best),
            rng,
            history: self.history,
        })
    }
}

/// Writes a checkpoint atomically (temporary file, then rename), so an interrupted write
/// never leaves a torn file behind.
pub fn save<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string(value).map_err(|e| Error::File {
        path: path.into(),
        message: format!("cannot encode checkpoint: {e}"),
    })?;
    crate::atomic::write_file(path, text.as_bytes())
}

/// Refuses a checkpoint whose field does not have the shape this run needs (a truncated or
/// hand-edited file), naming the field.
pub fn expect(path: &Path, field: &str, ok: bool, want: impl std::fmt::Display) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::File {
            path: path.into(),
            message: format!("corrupt checkpoint: field `{field}` should hold {want}"),
        })
    }
}

/// `rows` rows of `width` finite values each.
pub fn expect_matrix(
    path: &Path,
    field: &str,
    m: &[Vec<u64>],
    rows: usize,
    width: usize,
) -> Result<()> {
    let ok = m.len() == rows
        && m.iter()
            .all(|r| r.len() == width && r.iter().all(|&b| f64::from_bits(b).is_finite()));
    expect(
        path,
        field,
        ok,
        format!("{rows} rows of {width} finite numbers"),
    )
}

/// The counters every optimiser's checkpoint has: the best objectives so far (none yet, or
/// `m`), and a generation no later than the run's last with at least a population's worth of
/// evaluations spent.
fn expect_progress(
    path: &Path,
    (best, m): (&[u64], usize),
    (generation, generations): (usize, usize),
    (used, pop): (usize, usize),
) -> Result<()> {
    expect(
        path,
        "best",
        best.is_empty() || best.len() == m,
        format!("0 or {m} values"),
    )?;
    if generation > generations {
        // Not damage: the run asked for fewer generations than the checkpoint already has.
        return Err(Error::File {
            path: path.into(),
            message: format!(
                "the checkpoint is at generation {generation}, past --generations {generations}: \
                 give --generations above {generation} to continue it"
            ),
        });
    }
    expect(
        path,
        "used",
        used >= pop,
        format!("at least --pop ({pop}) evaluations"),
    )
}

/// `n` evaluations of `m` objectives each, with a violation that is not NaN.
pub fn expect_evals(
    path: &Path,
    field: &str,
    e: &[EvaluationBits],
    n: usize,
    m: usize,
) -> Result<()> {
    let ok = e.len() == n
        && e.iter()
            .all(|e| e.objectives.len() == m && !f64::from_bits(e.violation).is_nan());
    expect(
        path,
        field,
        ok,
        format!("{n} evaluations of {m} objectives"),
    )
}

/// What identifies a run besides its optimiser: the problem's name and
/// [`super::Problem::definition`], the population size and the seed.
#[derive(Clone, Serialize, Deserialize)]
pub struct Run {
    pub problem: String,
    /// Empty in checkpoints from before definitions were recorded.
    #[serde(default)]
    pub definition: String,
    pub pop: usize,
    pub seed: u64,
}

impl Run {
    /// The run of population `pop` and seed `seed` on `problem`.
    pub fn of(problem: &dyn super::Problem, pop: usize, seed: u64) -> Self {
        Self {
            problem: problem.name(),
            definition: problem.definition(),
            pop,
            seed,
        }
    }
}

/// Refuses a checkpoint of another run of `algorithm` (which [`load`] checks first):
/// another problem, population or seed, or another definition of the problem (for the
/// suspension problem: other scenarios, roads, run settings, bounds, variables, objectives
/// or base design), whose population would be mixed with evaluations of this one. A
/// checkpoint from before definitions were recorded carries none, and its definition is not
/// checked.
fn expect_same_run(path: &Path, algorithm: &str, want: &Run, saved: Run) -> Result<()> {
    if (&want.problem, want.pop, want.seed) != (&saved.problem, saved.pop, saved.seed) {
        return Err(Error::File {
            path: path.into(),
            message: format!(
                "the checkpoint is for {algorithm} on {} (pop {}, seed {}), not {algorithm} on {} (pop {}, seed {}): resume with the same problem, algorithm, --pop and --seed",
                saved.problem, saved.pop, saved.seed, want.problem, want.pop, want.seed
            ),
        });
    }
    if saved.definition.is_empty() || saved.definition == want.definition {
        return Ok(());
    }
    Err(Error::File {
        path: path.into(),
        message: format!(
            "the checkpoint was saved on another definition of the problem (fingerprint {}, \
             this run's {}): its config, scenarios, roads, run settings or bounds differ; \
             resume with the settings it was saved with",
            saved.definition, want.definition
        ),
    })
}

/// What every optimiser's checkpoint begins with (each snapshot holds it flattened): the
/// optimiser and the [`Run`].
#[derive(Serialize, Deserialize)]
pub struct Header {
    algorithm: String,
    #[serde(flatten)]
    run: Run,
}

impl Header {
    /// The header of a checkpoint of `run`, a run of `algorithm`.
    pub fn new(algorithm: &str, run: &Run) -> Self {
        Self {
            algorithm: algorithm.into(),
            run: run.clone(),
        }
    }
}

/// Reads the checkpoint of `run`, a run of `algorithm`. Another optimiser's checkpoint is
/// refused by name (its fields differ, and serde's complaint about a missing one would not
/// say why), and so is a checkpoint of another run: another problem, population, seed or
/// definition of the problem.
pub fn load<T: DeserializeOwned>(path: &Path, algorithm: &str, run: &Run) -> Result<T> {
    let text = read(path)?;
    check_header(path, &text, algorithm, run)?;
    serde_json::from_str(&text).map_err(|e| Error::File {
        path: path.into(),
        message: format!("not a ridepop {algorithm} checkpoint: {e}"),
    })
}

/// Refuses, as [`load`] would, a checkpoint that `run` (a run of `algorithm`) cannot resume:
/// for callers that check before they open a backend or print a run's banner. It reads the
/// file once more than the run will (a 100 000-design checkpoint, 27 MB, in a few hundredths
/// of a second), only when a run resumes.
pub fn check_resumable(path: &Path, algorithm: &str, run: &Run) -> Result<()> {
    check_header(path, &read(path)?, algorithm, run)
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::File {
        path: path.into(),
        message: format!("cannot read checkpoint: {e}"),
    })
}

/// The checks of [`load`] on the header of checkpoint `text`; a text without one is left to
/// the full parse, which names what is wrong.
fn check_header(path: &Path, text: &str, algorithm: &str, run: &Run) -> Result<()> {
    let Ok(h) = serde_json::from_str::<Header>(text) else {
        return Ok(());
    };
    if h.algorithm != algorithm {
        return Err(Error::File {
            path: path.into(),
            message: format!(
                "the checkpoint is for {} on {} (pop {}, seed {}), not {algorithm}: resume with \
                 --algorithm {}",
                h.algorithm, h.run.problem, h.run.pop, h.run.seed, h.algorithm
            ),
        });
    }
    expect_same_run(path, algorithm, run, h.run)
}
