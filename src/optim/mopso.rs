//! MOPSO-CD (Raquel & Naval 2005): particle swarm with a bounded external archive of feasible
//! non-dominated solutions, pruned and searched by crowding distance. Defaults follow the authors'
//! algorithm: velocity 0 at start; `v = w·v + c1·r1·(pbest − x) + c2·r2·(gbest − x)` with w = 0.4
//! (a setting: `--inertia`, `optimize.inertia`), c1 = c2 = 1 and r drawn per dimension; gbest drawn
//! uniformly from the top 10 % of the archive by crowding distance (the first ⌊(n − 1)/10⌋ + 1 of n
//! members, as the authors' code counts them); a particle leaving the box is put on the bound and
//! its velocity reversed; Coello's mutation only during the first `pm = 0.5` share of the run (one
//! variable of a particle, with probability s = (1 − t/(pm·T))^1.5, redrawn uniformly within ± s/2
//! of its range, as in the authors' code); pbest replaced when dominated, kept when dominating,
//! else a coin flip.
//!
//! Differences from the original, stated: crowding distance is normalised per objective (the
//! suspension objectives span five orders of magnitude, which would otherwise let one
//! objective decide the crowding), and constraints are handled by feasibility first unless
//! the paper's penalty function is asked for.

use super::checkpoint::{self, EvaluationBits};
use super::distinct::DistinctVectors;
use super::pareto::{constrained_dominates, crowding_distance};
use super::sorting::objective_fronts;
use super::{
    ConstraintHandling, Control, Evaluation, Front, GenerationStats, HostSeconds, Problem,
};
use crate::error::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug)]
pub struct MopsoSettings {
    pub pop: usize,
    pub generations: usize,
    pub seed: u64,
    /// Archive capacity. Paper: 100.
    pub archive: usize,
    /// Inertia weight w. Raquel & Naval: 0.4.
    pub inertia: f64,
    /// Cognitive and social coefficients c1, c2. Raquel & Naval: 1.0.
    pub c1: f64,
    pub c2: f64,
    /// Share of the run with mutation. Raquel & Naval: 0.5.
    pub mutation_share: f64,
    pub constraints: ConstraintHandling,
    /// Penalty coefficient C of f_p = f + C·violation (penalty mode).
    pub penalty: f64,
}

impl Default for MopsoSettings {
    fn default() -> Self {
        Self {
            pop: 100,
            generations: 100,
            seed: 1,
            archive: 100,
            inertia: 0.4,
            c1: 1.0,
            c2: 1.0,
            mutation_share: 0.5,
            constraints: ConstraintHandling::Feasibility,
            penalty: 1e6,
        }
    }
}

/// The evaluation the swarm compares by: raw (feasibility first) or penalised.
fn effective(e: &Evaluation, s: &MopsoSettings) -> Evaluation {
    match s.constraints {
        ConstraintHandling::Feasibility => e.clone(),
        ConstraintHandling::Penalty if e.violation.is_finite() => Evaluation {
            objectives: e
                .objectives
                .iter()
                .map(|f| f + s.penalty * e.violation)
                .collect(),
            violation: 0.0,
        },
        ConstraintHandling::Penalty => e.clone(),
    }
}

struct Archive {
    x: Vec<Vec<f64>>,
    /// Evaluations as compared (penalised in penalty mode).
    cmp: Vec<Evaluation>,
    raw: Vec<Evaluation>,
}

impl Archive {
    /// Offers a whole swarm at once: feasible newcomers whose objective vectors are new join,
    /// the archive keeps its non-dominated members (one sort of the union, not a test of each
    /// newcomer against every member), and while it is over capacity a random member of its
    /// most crowded 10 % is dropped, as MOPSO-CD does, in rounds of at most that 10 % with the
    /// crowding recomputed between rounds. Sub-quadratic for any archive and swarm size.
    fn update(
        &mut self,
        x: &[Vec<f64>],
        cmp: &[Evaluation],
        raw: &[Evaluation],
        capacity: usize,
        rng: &mut ChaCha8Rng,
    ) {
        let width = self
            .cmp
            .first()
            .or(cmp.first())
            .map_or(0, |e| e.objectives.len());
        let mut seen = DistinctVectors::with_capacity(width, self.cmp.len() + x.len());
        for e in &self.cmp {
            seen.insert(&e.objectives);
        }
        let before = self.cmp.len();
        for i in 0..x.len() {
            if cmp[i].is_feasible() && seen.insert(&cmp[i].objectives) {
                self.x.push(x[i].clone());
                self.cmp.push(cmp[i].clone());
                self.raw.push(raw[i].clone());
            }
        }
        if self.cmp.len() > before {
            let all: Vec<usize> = (0..self.cmp.len()).collect();
            let mut keep = objective_fronts(&self.cmp, all, 1)
                .into_iter()
                .next()
                .unwrap_or_default();
            keep.sort_unstable();
            self.retain(&keep);
        }
        while self.cmp.len() > capacity {
            let order = self.by_crowding();
            let bottom = (order.len() / 10).max(1);
            let excess = (self.cmp.len() - capacity).min(bottom);
            let mut pool = order[order.len() - bottom..].to_vec();
            // `excess` distinct victims, uniformly from the pool (partial Fisher–Yates).
            for k in 0..excess {
                let j = rng.random_range(k..pool.len());
                pool.swap(k, j);
            }
            let mut victim = vec![false; self.cmp.len()];
            for &v in &pool[..excess] {
                victim[v] = true;
            }
            let keep: Vec<usize> = (0..self.cmp.len()).filter(|&i| !victim[i]).collect();
            self.retain(&keep);
        }
    }

    /// Keeps the members at `keep` (ascending indices).
    fn retain(&mut self, keep: &[usize]) {
        self.x = keep
            .iter()
            .map(|&i| std::mem::take(&mut self.x[i]))
            .collect();
        self.cmp = keep.iter().map(|&i| self.cmp[i].take()).collect();
        self.raw = keep.iter().map(|&i| self.raw[i].take()).collect();
    }

    /// Archive indices, least crowded (largest distance) first.
    fn by_crowding(&self) -> Vec<usize> {
        let all: Vec<usize> = (0..self.cmp.len()).collect();
        let d = crowding_distance(&self.cmp, &all);
        let mut order = all;
        order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
        order
    }
}

/// How many of the archive's `n` members, least crowded first, a leader is drawn from: the
/// top 10 %, counted as the authors' code counts it (⌊(n − 1)/10⌋ + 1, at least one).
fn leader_pool(n: usize) -> usize {
    n.saturating_sub(1) / 10 + 1
}

/// Coello's mutation, as MOPSO-CD uses it: with probability `strength`, one variable of `x`
/// is redrawn uniformly within ± `strength`/2 of its range around its value, clipped to the
/// bounds. `strength` = (1 − t/(pm·T))^1.5 shrinks the share of particles and the range
/// together over the first `pm` share of the run.
fn mutate(x: &mut [f64], lo: &[f64], hi: &[f64], strength: f64, rng: &mut ChaCha8Rng) {
    if !rng.random_bool(strength.clamp(0.0, 1.0)) {
        return;
    }
    let k = rng.random_range(0..x.len());
    let range = (hi[k] - lo[k]) * strength / 2.0;
    let (a, b) = ((x[k] - range).max(lo[k]), (x[k] + range).min(hi[k]));
    x[k] = if b > a { rng.random_range(a..=b) } else { a };
}

/// The whole state of a swarm between iterations (what a checkpoint holds).
#[derive(Serialize, Deserialize)]
struct Snapshot {
    #[serde(flatten)]
    header: checkpoint::Header,
    #[serde(flatten)]
    progress: checkpoint::Progress,
    x: Vec<Vec<u64>>,
    v: Vec<Vec<u64>>,
    pbest_x: Vec<Vec<u64>>,
    pbest: Vec<EvaluationBits>,
    archive_x: Vec<Vec<u64>>,
    archive_cmp: Vec<EvaluationBits>,
    archive_raw: Vec<EvaluationBits>,
}

/// Runs MOPSO-CD for `s.generations` iterations (or until a limit of `control`);
/// `on_generation` sees each iteration's statistics.
pub fn run(
    problem: &mut dyn Problem,
    s: &MopsoSettings,
    control: &Control,
    mut on_generation: impl FnMut(&GenerationStats),
) -> Result<Front> {
    super::Algorithm::MopsoCd.check_pop(s.pop)?;
    super::check_size("optimize.archive", s.archive)?;
    super::check_inertia(s.inertia)?;
    let started = std::time::Instant::now();
    let (lo, hi) = problem.bounds();
    let n = lo.len();
    let reference = control.hypervolume_reference(problem);
    let run = checkpoint::Run::of(problem, s.pop, s.seed);
    let mut history = checkpoint::History::default();
    let archive_stats = |archive: &Archive, t: usize, used: usize, best: &mut Vec<f64>| {
        let all: Vec<usize> = (0..archive.raw.len())
            .filter(|&i| archive.raw[i].is_feasible())
            .collect();
        GenerationStats::of(t, used, &archive.raw, &all, reference.as_deref(), best)
    };
    let mut host = HostSeconds::default();
    super::check_initial(control, &lo, &hi, s.pop)?;
    let (mut rng, mut t, mut used, mut x, mut v, mut pbest_x, mut pbest, mut archive, mut best) =
        match &control.resume {
            Some(path) => {
                let snap: Snapshot = checkpoint::load(path, "mopso-cd", &run)?;
                let m = problem.objective_count();
                for (field, rows) in [("x", &snap.x), ("v", &snap.v), ("pbest_x", &snap.pbest_x)] {
                    checkpoint::expect_matrix(path, field, rows, s.pop, n)?;
                }
                checkpoint::expect_evals(path, "pbest", &snap.pbest, s.pop, m)?;
                let a = snap.archive_x.len();
                checkpoint::expect(
                    path,
                    "archive_x",
                    a <= s.archive,
                    format!("at most --archive {} members", s.archive),
                )?;
                checkpoint::expect_matrix(path, "archive_x", &snap.archive_x, a, n)?;
                checkpoint::expect_evals(path, "archive_cmp", &snap.archive_cmp, a, m)?;
                checkpoint::expect_evals(path, "archive_raw", &snap.archive_raw, a, m)?;
                let go_on =
                    snap.progress
                        .resume(path, (m, s.generations, s.pop), &mut on_generation)?;
                history = go_on.history;
                let archive = Archive {
                    x: checkpoint::matrix_from_bits(&snap.archive_x),
                    cmp: checkpoint::evals_from_bits(&snap.archive_cmp),
                    raw: checkpoint::evals_from_bits(&snap.archive_raw),
                };
                (
                    go_on.rng,
                    go_on.generation,
                    go_on.used,
                    checkpoint::matrix_from_bits(&snap.x),
                    checkpoint::matrix_from_bits(&snap.v),
                    checkpoint::matrix_from_bits(&snap.pbest_x),
                    checkpoint::evals_from_bits(&snap.pbest),
                    archive,
                    go_on.best,
                )
            }
            None => {
                let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
                let x = super::starting_population(&mut rng, s.pop, (&lo, &hi), &control.initial);
                let v = vec![vec![0.0; n]; s.pop];
                let raw = problem.evaluate(&x)?;
                let cur: Vec<Evaluation> = raw.iter().map(|e| effective(e, s)).collect();
                let mut archive = Archive {
                    x: Vec::new(),
                    cmp: Vec::new(),
                    raw: Vec::new(),
                };
                HostSeconds::timed(&mut host.selection, || {
                    archive.update(&x, &cur, &raw, s.archive, &mut rng)
                });
                let mut best = Vec::new();
                let mut stats = archive_stats(&archive, 0, s.pop, &mut best);
                stats.feasible = raw.iter().filter(|e| e.is_feasible()).count();
                history.record(stats, &mut on_generation);
                (rng, 0, s.pop, x.clone(), v, x, cur, archive, best)
            }
        };
    let t_mut = s.generations as f64 * s.mutation_share;
    let save = |t: usize,
                used: usize,
                swarm: Swarm<'_>,
                archive: &Archive,
                best: &[f64],
                rng: &ChaCha8Rng,
                history: &checkpoint::History|
     -> Result<()> {
        let Some(path) = &control.checkpoint else {
            return Ok(());
        };
        let snap = Snapshot {
            header: checkpoint::Header::new("mopso-cd", &run),
            progress: checkpoint::Progress::new(t, used, best, rng, history),
            x: checkpoint::matrix_bits(swarm.x),
            v: checkpoint::matrix_bits(swarm.v),
            pbest_x: checkpoint::matrix_bits(swarm.pbest_x),
            pbest: checkpoint::evals_bits(swarm.pbest),
            archive_x: checkpoint::matrix_bits(&archive.x),
            archive_cmp: checkpoint::evals_bits(&archive.cmp),
            archive_raw: checkpoint::evals_bits(&archive.raw),
        };
        checkpoint::save(path, &snap)
    };
    let mut stop = control.should_stop(used, started);
    // Whether the iteration just finished (or the initial swarm) is to be saved.
    let mut save_due = control.checkpoint_initial(stop, s.generations);
    loop {
        if save_due {
            let swarm = Swarm {
                x: &x,
                v: &v,
                pbest_x: &pbest_x,
                pbest: &pbest,
            };
            save(t, used, swarm, &archive, &best, &rng, &history)?;
        }
        if t >= s.generations || stop {
            break;
        }
        t += 1;
        // The swarm and stream as the last finished iteration left them, for its checkpoint
        // should this iteration's evaluation fail (the moves below change them in place).
        let before = control
            .checkpoint
            .is_some()
            .then(|| (x.clone(), v.clone(), rng.clone()));
        let order = HostSeconds::timed(&mut host.selection, || archive.by_crowding());
        let top = leader_pool(order.len());
        HostSeconds::timed(&mut host.variation, || {
            // Without a feasible solution yet, every particle follows the least-violating pbest.
            let fallback = (0..s.pop)
                .min_by(|&a, &b| pbest[a].violation.total_cmp(&pbest[b].violation))
                .unwrap_or(0);
            // The mutation's strength this iteration, while it lasts.
            let tt = t as f64;
            let strength = (tt < t_mut).then(|| (1.0 - tt / t_mut).powf(1.5));
            for i in 0..s.pop {
                let guide: &[f64] = if order.is_empty() {
                    &pbest_x[fallback]
                } else {
                    &archive.x[order[rng.random_range(0..top)]]
                };
                for k in 0..n {
                    let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                    v[i][k] = s.inertia * v[i][k]
                        + s.c1 * r1 * (pbest_x[i][k] - x[i][k])
                        + s.c2 * r2 * (guide[k] - x[i][k]);
                    x[i][k] += v[i][k];
                    if x[i][k] < lo[k] {
                        x[i][k] = lo[k];
                        v[i][k] = -v[i][k];
                    } else if x[i][k] > hi[k] {
                        x[i][k] = hi[k];
                        v[i][k] = -v[i][k];
                    }
                }
                if let Some(strength) = strength {
                    mutate(&mut x[i], &lo, &hi, strength, &mut rng);
                }
            }
        });
        let raw = match problem.evaluate(&x) {
            Ok(raw) => raw,
            Err(error) => {
                // Keep the last finished iteration: its checkpoint and archive.
                if let Some((x, v, rng)) = &before {
                    let swarm = Swarm {
                        x,
                        v,
                        pbest_x: &pbest_x,
                        pbest: &pbest,
                    };
                    save(t - 1, used, swarm, &archive, &best, rng, &history)?;
                }
                return Ok(archive_front(&archive, used)
                    .with_host(host)
                    .failed_in(t, error));
            }
        };
        used += s.pop;
        let cur: Vec<Evaluation> = raw.iter().map(|e| effective(e, s)).collect();
        HostSeconds::timed(&mut host.selection, || {
            archive.update(&x, &cur, &raw, s.archive, &mut rng)
        });
        for i in 0..s.pop {
            let replace = if constrained_dominates(&cur[i], &pbest[i]) {
                true
            } else if constrained_dominates(&pbest[i], &cur[i]) {
                false
            } else {
                rng.random_bool(0.5)
            };
            if replace {
                pbest[i] = cur[i].clone();
                pbest_x[i] = x[i].clone();
            }
        }
        let mut stats = archive_stats(&archive, t, used, &mut best);
        stats.feasible = raw.iter().filter(|e| e.is_feasible()).count();
        history.record(stats, &mut on_generation);
        stop = control.should_stop(used, started);
        save_due = control.checkpoint_due(t, t == s.generations || stop);
    }
    Ok(archive_front(&archive, used).with_host(host))
}

/// What a checkpoint holds of the swarm.
#[derive(Clone, Copy)]
struct Swarm<'a> {
    x: &'a [Vec<f64>],
    v: &'a [Vec<f64>],
    pbest_x: &'a [Vec<f64>],
    pbest: &'a [Evaluation],
}

/// The archive's truly feasible members (penalty mode can archive infeasible ones).
fn archive_front(archive: &Archive, used: usize) -> Front {
    let keep: Vec<usize> = (0..archive.x.len())
        .filter(|&i| archive.raw[i].is_feasible())
        .collect();
    Front::of(&archive.x, &archive.raw, &keep, used)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leaders_come_from_the_top_tenth_as_the_authors_count_it() {
        for (n, pool) in [
            (0, 1),
            (1, 1),
            (10, 1),
            (11, 2),
            (88, 9),
            (100, 10),
            (10_000, 1_000),
        ] {
            assert_eq!(leader_pool(n), pool, "archive of {n}");
        }
    }

    #[test]
    fn mutation_stays_within_half_the_range_times_the_strength() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (lo, hi) = ([0.0, -10.0], [4.0, 10.0]);
        for strength in [1.0, 0.5, 0.1] {
            let mut widest = [0.0f64; 2];
            let mut mutated = 0;
            for _ in 0..20_000 {
                let before = [2.0, 0.0];
                let mut x = before;
                mutate(&mut x, &lo, &hi, strength, &mut rng);
                for k in 0..2 {
                    let moved = (x[k] - before[k]).abs();
                    let half = (hi[k] - lo[k]) * strength / 2.0;
                    assert!(moved <= half * (1.0 + 1e-12), "moved {moved} > {half}");
                    assert!((lo[k]..=hi[k]).contains(&x[k]));
                    widest[k] = widest[k].max(moved / half);
                }
                mutated += usize::from(x != before);
            }
            // The draws reach the ends of the window, and the share mutated is the strength.
            assert!(widest.iter().all(|&w| w > 0.99), "{widest:?}");
            let share = mutated as f64 / 20_000.0;
            assert!(
                (share - strength).abs() < 0.02,
                "share {share} for strength {strength}"
            );
        }
    }
}
