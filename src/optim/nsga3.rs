//! NSGA-III (Deb & Jain 2014) with the constraint handling of Jain & Deb 2014: NSGA-II's
//! elitist (μ+λ) loop, with the last front that does not fit chosen by niching around
//! reference directions instead of by crowding distance.
//!
//! Each generation (as pymoo's `ReferenceDirectionSurvival`, whose details we follow):
//! - the ideal point is the running minimum of every feasible objective vector seen, the worst
//!   point the running maximum;
//! - extreme points minimise the achievement scalarising function with weights 1 on the axis
//!   and 10⁶ elsewhere over the first front and the previous extreme points (differences
//!   below 10⁻³ count as 0);
//! - the intercepts of the hyperplane through them give the nadir point, capped at the worst
//!   point; if the system is singular, not solved to tolerance or an intercept is ≤ 10⁻⁶, the
//!   worst of the first front is used, and any axis whose range is still ≤ 10⁻⁶ takes the
//!   worst of the feasible candidates;
//! - objectives are normalised by ideal and nadir, each member is associated with the
//!   reference line of least perpendicular distance, and the last front fills the population
//!   niche by niche: among the niches with the fewest members so far (random order), an empty
//!   niche takes its closest candidate, others a random one.
//!
//! Constraints: feasible solutions survive first, by the above; the rest are filled by
//! smallest violation. Mating is a binary tournament in which the smaller violation wins when
//! either is infeasible, and a coin decides between feasible ones. Variation: SBX (η = 30,
//! probability 1) and polynomial mutation (η = 20, 1/n per variable, of 90 % of the children,
//! as pymoo); offspring that repeat a
//! parent or another child are redrawn, as in our NSGA-II.

use super::association::ReferenceLines;
use super::checkpoint::{self, EvaluationBits};
use super::directions::{default_partitions, Partitions};
use super::pareto::feasible_front;
use super::sorting::objective_fronts;
use super::variation::{offspring, Offspring, Operators};
use super::{Control, Evaluation, Front, GenerationStats, HostSeconds, Problem};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// NSGA-III settings; defaults are Deb & Jain's (and pymoo's).
#[derive(Clone, Debug)]
pub struct Nsga3Settings {
    pub pop: usize,
    pub generations: usize,
    pub seed: u64,
    /// Reference directions; `None` picks the most that fit the population.
    pub partitions: Option<Partitions>,
    /// SBX crossover probability. Deb & Jain: 1.
    pub crossover_prob: f64,
    /// SBX distribution index η_c. Deb & Jain: 30.
    pub eta_c: f64,
    /// Polynomial mutation probability per variable; `None` = 1/n_var.
    pub mutation_prob: Option<f64>,
    /// Polynomial mutation distribution index η_m. Deb & Jain: 20.
    pub eta_m: f64,
    /// Probability that a child is mutated at all. pymoo: 0.9.
    pub mutation_share: f64,
}

impl Default for Nsga3Settings {
    fn default() -> Self {
        Self {
            pop: 92,
            generations: 100,
            seed: 1,
            partitions: None,
            crossover_prob: 1.0,
            eta_c: 30.0,
            mutation_prob: None,
            eta_m: 20.0,
            mutation_share: 0.9,
        }
    }
}

/// The normalisation carried from generation to generation.
#[derive(Clone, Debug, PartialEq)]
pub struct Normalisation {
    /// Running minimum of each objective over feasible solutions.
    pub ideal: Vec<f64>,
    /// Running maximum of each objective over feasible solutions.
    pub worst: Vec<f64>,
    /// The last generation's extreme points (one per axis).
    pub extremes: Option<Vec<Vec<f64>>>,
}

impl Normalisation {
    pub fn new(m: usize) -> Self {
        Self {
            ideal: vec![f64::INFINITY; m],
            worst: vec![f64::NEG_INFINITY; m],
            extremes: None,
        }
    }

    /// Updates with the feasible candidates `all` and their first front `first`; returns
    /// the nadir point.
    pub fn update(&mut self, all: &[&[f64]], first: &[&[f64]]) -> Vec<f64> {
        let m = self.ideal.len();
        for f in all {
            for k in 0..m {
                self.ideal[k] = self.ideal[k].min(f[k]);
                self.worst[k] = self.worst[k].max(f[k]);
            }
        }
        // Extreme points by the achievement scalarising function.
        let mut pool: Vec<Vec<f64>> = self.extremes.take().unwrap_or_default();
        pool.extend(first.iter().map(|f| f.to_vec()));
        let asf = |f: &[f64], axis: usize| {
            (0..m)
                .map(|k| {
                    let d = f[k] - self.ideal[k];
                    let d = if d < 1e-3 { 0.0 } else { d };
                    d * if k == axis { 1.0 } else { 1e6 }
                })
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let extremes: Vec<Vec<f64>> = (0..m)
            .map(|axis| {
                let mut best = 0;
                for (i, f) in pool.iter().enumerate() {
                    if asf(f, axis) < asf(&pool[best], axis) {
                        best = i;
                    }
                }
                pool[best].clone()
            })
            .collect();
        let worst_of = |set: &[&[f64]]| -> Vec<f64> {
            (0..m)
                .map(|k| set.iter().map(|f| f[k]).fold(f64::NEG_INFINITY, f64::max))
                .collect()
        };
        let worst_of_front = worst_of(first);
        let worst_of_all = worst_of(all);
        let mut nadir = self
            .intercepts(&extremes)
            .map(|mut nadir| {
                for k in 0..m {
                    nadir[k] = nadir[k].min(self.worst[k]);
                }
                nadir
            })
            .unwrap_or(worst_of_front);
        for k in 0..m {
            if nadir[k] - self.ideal[k] <= 1e-6 {
                nadir[k] = worst_of_all[k];
            }
        }
        self.extremes = Some(extremes);
        nadir
    }

    /// `ideal + intercepts` of the hyperplane through the extreme points, or `None` where the
    /// hyperplane is degenerate.
    fn intercepts(&self, extremes: &[Vec<f64>]) -> Option<Vec<f64>> {
        let m = self.ideal.len();
        let a = nalgebra::DMatrix::from_fn(m, m, |i, j| extremes[i][j] - self.ideal[j]);
        let b = nalgebra::DVector::from_element(m, 1.0);
        let plane = a.clone().lu().solve(&b)?;
        let back = &a * &plane;
        // numpy's allclose: |x − y| ≤ 1e-8 + 1e-5·|y|.
        if (0..m).any(|i| !((back[i] - 1.0).abs() <= 1e-8 + 1e-5)) {
            return None;
        }
        let intercepts: Vec<f64> = plane.iter().map(|p| 1.0 / p).collect();
        if intercepts.iter().any(|&v| !(v > 1e-6) || !v.is_finite()) {
            return None;
        }
        Some((0..m).map(|k| self.ideal[k] + intercepts[k]).collect())
    }
}

/// NSGA-III survival: `n` of `candidates` (indices), updating `norm`, and how many of them,
/// from the first, are the survivors' feasible non-dominated set. That is the candidates'
/// first feasible front, or as much of it as survives: every later feasible survivor is
/// dominated by a member of that front, which survives whole unless it alone fills `n`.
pub fn survival(
    candidates: &[Evaluation],
    n: usize,
    lines: &ReferenceLines,
    norm: &mut Normalisation,
    rng: &mut ChaCha8Rng,
) -> (Vec<usize>, usize) {
    let (feasible, mut infeasible): (Vec<usize>, Vec<usize>) =
        (0..candidates.len()).partition(|&i| candidates[i].is_feasible());
    let mut chosen = Vec::with_capacity(n);
    let mut non_dominated = 0;
    if !feasible.is_empty() {
        let take = n.min(feasible.len());
        let fronts = objective_fronts(candidates, feasible.clone(), take);
        non_dominated = fronts[0].len().min(take);
        let obj = |i: usize| candidates[i].objectives.as_slice();
        let all: Vec<&[f64]> = feasible.iter().map(|&i| obj(i)).collect();
        let first: Vec<&[f64]> = fronts[0].iter().map(|&i| obj(i)).collect();
        let nadir = norm.update(&all, &first);
        // Fronts up to the one that does not fit.
        let mut considered: Vec<usize> = Vec::new();
        let mut last = Vec::new();
        for front in fronts {
            if considered.len() + front.len() <= take {
                considered.extend(front);
                if considered.len() == take {
                    break;
                }
            } else {
                last = front;
                break;
            }
        }
        chosen.extend(&considered);
        if !last.is_empty() {
            let pts: Vec<&[f64]> = considered.iter().chain(&last).map(|&i| obj(i)).collect();
            let assoc = lines.associate(&pts, &norm.ideal, &nadir);
            let mut count = vec![0usize; lines.len()];
            for &(j, _) in &assoc[..considered.len()] {
                count[j] += 1;
            }
            let last_assoc = &assoc[considered.len()..];
            let picks = niching(take - considered.len(), &mut count, last_assoc, rng);
            chosen.extend(picks.into_iter().map(|k| last[k]));
        }
    }
    if chosen.len() < n {
        infeasible.sort_by(|&a, &b| candidates[a].violation.total_cmp(&candidates[b].violation));
        chosen.extend(infeasible.into_iter().take(n - chosen.len()));
    }
    (chosen, non_dominated)
}

/// Picks `k` members of the last front, given as (niche, distance) each: niche by niche
/// among those with the fewest members so far. Returns positions in `members`.
fn niching(
    k: usize,
    count: &mut [usize],
    members: &[(usize, f64)],
    rng: &mut ChaCha8Rng,
) -> Vec<usize> {
    // Each niche's candidates, shuffled once: "random" picks take the next one.
    let mut by_niche: Vec<Vec<usize>> = vec![Vec::new(); count.len()];
    for (pos, &(j, _)) in members.iter().enumerate() {
        by_niche[j].push(pos);
    }
    for list in &mut by_niche {
        for i in (1..list.len()).rev() {
            let j = rng.random_range(0..=i);
            list.swap(i, j);
        }
    }
    let mut active: Vec<usize> = (0..count.len())
        .filter(|&j| !by_niche[j].is_empty())
        .collect();
    let mut picks = Vec::with_capacity(k);
    while picks.len() < k && !active.is_empty() {
        let min = active
            .iter()
            .map(|&j| count[j])
            .min()
            .expect("active is not empty");
        let mut next: Vec<usize> = active
            .iter()
            .copied()
            .filter(|&j| count[j] == min)
            .collect();
        // Random order, truncated to the picks still needed.
        let need = k - picks.len();
        for i in 0..next.len().min(need) {
            let j = rng.random_range(i..next.len());
            next.swap(i, j);
        }
        next.truncate(need);
        for j in next {
            let list = &mut by_niche[j];
            let at = if count[j] == 0 {
                // The closest; the shuffle broke ties.
                (0..list.len())
                    .min_by(|&a, &b| members[list[a]].1.total_cmp(&members[list[b]].1))
                    .expect("active niches have candidates")
            } else {
                list.len() - 1
            };
            picks.push(list.swap_remove(at));
            count[j] += 1;
        }
        active.retain(|&j| !by_niche[j].is_empty());
    }
    picks
}

/// The whole state of a run between generations (what a checkpoint holds).
#[derive(Serialize, Deserialize)]
struct Snapshot {
    #[serde(flatten)]
    header: checkpoint::Header,
    partitions: Partitions,
    #[serde(flatten)]
    progress: checkpoint::Progress,
    xs: Vec<Vec<u64>>,
    evals: Vec<EvaluationBits>,
    ideal: Vec<u64>,
    worst: Vec<u64>,
    extremes: Option<Vec<Vec<u64>>>,
}

/// The partitions a run uses in `objectives` objectives with population `pop`: the ones
/// asked for, else the most directions that fit the population.
pub fn partitions_for(objectives: usize, pop: usize, asked: Option<Partitions>) -> Partitions {
    asked.unwrap_or_else(|| default_partitions(objectives, pop))
}

/// Runs NSGA-III for `s.generations` generations (or until a limit of `control`);
/// `on_generation` sees each generation's statistics.
pub fn run(
    problem: &mut dyn Problem,
    s: &Nsga3Settings,
    control: &Control,
    mut on_generation: impl FnMut(&GenerationStats),
) -> Result<Front> {
    super::Algorithm::Nsga3.check_pop(s.pop)?;
    let started = std::time::Instant::now();
    let (lo, hi) = problem.bounds();
    let n = lo.len();
    let m = problem.objective_count();
    let partitions = partitions_for(m, s.pop, s.partitions);
    let lines = ReferenceLines::new(m, partitions)?;
    let reference = control.hypervolume_reference(problem);
    let run = checkpoint::Run::of(problem, s.pop, s.seed);
    let mut best = Vec::new();
    let mut history = checkpoint::History::default();
    let mut host = HostSeconds::default();
    super::check_initial(control, &lo, &hi, s.pop)?;
    let (mut rng, mut generation, mut used, mut xs, mut evals, mut norm) = match &control.resume {
        Some(path) => {
            let snap: Snapshot = checkpoint::load(path, "nsga3", &run)?;
            checkpoint::expect_matrix(path, "xs", &snap.xs, s.pop, n)?;
            checkpoint::expect_evals(path, "evals", &snap.evals, s.pop, m)?;
            for (field, v) in [("ideal", &snap.ideal), ("worst", &snap.worst)] {
                checkpoint::expect(path, field, v.len() == m, format!("{m} values"))?;
            }
            checkpoint::expect(
                path,
                "extremes",
                snap.extremes
                    .as_ref()
                    .is_none_or(|e| e.len() == m && e.iter().all(|r| r.len() == m)),
                format!("{m} points of {m} objectives"),
            )?;
            if snap.partitions != partitions {
                return Err(Error::Invalid(format!(
                    "the checkpoint uses --partitions {}, not {partitions}",
                    snap.partitions
                )));
            }
            let go_on =
                snap.progress
                    .resume(path, (m, s.generations, s.pop), &mut on_generation)?;
            best = go_on.best;
            history = go_on.history;
            let norm = Normalisation {
                ideal: checkpoint::from_bits(&snap.ideal),
                worst: checkpoint::from_bits(&snap.worst),
                extremes: snap.extremes.as_deref().map(checkpoint::matrix_from_bits),
            };
            (
                go_on.rng,
                go_on.generation,
                go_on.used,
                checkpoint::matrix_from_bits(&snap.xs),
                checkpoint::evals_from_bits(&snap.evals),
                norm,
            )
        }
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
            let xs = super::starting_population(&mut rng, s.pop, (&lo, &hi), &control.initial);
            let evals = problem.evaluate(&xs)?;
            if let Some(e) = evals.iter().find(|e| e.objectives.len() != m) {
                return Err(Error::Invalid(format!(
                    "{} returned {} objectives where it declares {m}",
                    run.problem,
                    e.objectives.len()
                )));
            }
            let mut norm = Normalisation::new(m);
            // pymoo's initial survival, which sets the normalisation from the first population.
            let (keep, non_dominated) = HostSeconds::timed(&mut host.selection, || {
                survival(&evals, s.pop, &lines, &mut norm, &mut rng)
            });
            // Its first `non_dominated` are the feasible front (no second sort for it).
            let mut first = keep[..non_dominated].to_vec();
            first.sort_unstable();
            history.record(
                GenerationStats::of(0, xs.len(), &evals, &first, reference.as_deref(), &mut best),
                &mut on_generation,
            );
            let xs = keep.iter().map(|&i| xs[i].clone()).collect();
            let evals = keep.iter().map(|&i| evals[i].clone()).collect();
            (rng, 0, s.pop, xs, evals, norm)
        }
    };
    let pm = s.mutation_prob.unwrap_or(1.0 / n as f64);
    // The population's feasible non-dominated members, once a survival has said which.
    let mut front: Option<Vec<usize>> = None;
    let save = |generation: usize,
                used: usize,
                xs: &[Vec<f64>],
                evals: &[Evaluation],
                best: &[f64],
                norm: &Normalisation,
                rng: &ChaCha8Rng,
                history: &checkpoint::History|
     -> Result<()> {
        let Some(path) = &control.checkpoint else {
            return Ok(());
        };
        let snap = Snapshot {
            header: checkpoint::Header::new("nsga3", &run),
            partitions,
            progress: checkpoint::Progress::new(generation, used, best, rng, history),
            xs: checkpoint::matrix_bits(xs),
            evals: checkpoint::evals_bits(evals),
            ideal: checkpoint::bits(&norm.ideal),
            worst: checkpoint::bits(&norm.worst),
            extremes: norm.extremes.as_deref().map(checkpoint::matrix_bits),
        };
        checkpoint::save(path, &snap)
    };
    let mut stop = control.should_stop(used, started);
    // Whether the generation just finished (or the initial population) is to be saved.
    let mut save_due = control.checkpoint_initial(stop, s.generations);
    loop {
        if save_due {
            save(generation, used, &xs, &evals, &best, &norm, &rng, &history)?;
        }
        if generation >= s.generations || stop {
            break;
        }
        generation += 1;
        // The stream as the last finished generation left it, for its checkpoint should this
        // generation's evaluation fail.
        let rng_before = rng.clone();
        // Competitors come from concatenated random permutations of the population, as in
        // pymoo's tournament: every member competes equally often.
        let mut competitors: Vec<usize> = Vec::new();
        let mut next_competitor = |rng: &mut ChaCha8Rng| {
            if competitors.is_empty() {
                competitors = (0..s.pop).collect();
                for i in (1..s.pop).rev() {
                    let j = rng.random_range(0..=i);
                    competitors.swap(i, j);
                }
            }
            competitors.pop().expect("refilled above")
        };
        let mut tournament = |rng: &mut ChaCha8Rng, evals: &[Evaluation]| {
            let (a, b) = (next_competitor(rng), next_competitor(rng));
            let (ea, eb) = (&evals[a], &evals[b]);
            if ea.is_feasible() && eb.is_feasible() || ea.violation == eb.violation {
                if rng.random_bool(0.5) {
                    a
                } else {
                    b
                }
            } else if ea.violation < eb.violation {
                a
            } else {
                b
            }
        };
        let ops = Operators {
            lo: &lo,
            hi: &hi,
            eta_c: s.eta_c,
            crossover_prob: s.crossover_prob,
            eta_m: s.eta_m,
            mutation_prob: pm,
            mutation_share: Some(s.mutation_share),
        };
        let pick = |rng: &mut ChaCha8Rng| [tournament(rng, &evals), tournament(rng, &evals)];
        let children = HostSeconds::timed(&mut host.variation, || {
            offspring(&mut rng, &xs, &ops, pick, &mut Offspring::new(&xs, s.pop))
        });
        let child_evals = match problem.evaluate(&children) {
            Ok(e) => e,
            Err(error) => {
                // Keep the last finished generation: its checkpoint and front.
                save(
                    generation - 1,
                    used,
                    &xs,
                    &evals,
                    &best,
                    &norm,
                    &rng_before,
                    &history,
                )?;
                let front = front.unwrap_or_else(|| feasible_front(&evals));
                return Ok(Front::of(&xs, &evals, &front, used)
                    .with_host(host)
                    .failed_in(generation, error));
            }
        };
        used += children.len();
        let mut all_x = std::mem::take(&mut xs);
        all_x.extend(children);
        let mut all_e = std::mem::take(&mut evals);
        all_e.extend(child_evals);
        let (keep, non_dominated) = HostSeconds::timed(&mut host.selection, || {
            survival(&all_e, s.pop, &lines, &mut norm, &mut rng)
        });
        xs = keep
            .iter()
            .map(|&i| std::mem::take(&mut all_x[i]))
            .collect();
        evals = keep.iter().map(|&i| all_e[i].take()).collect();
        let first: Vec<usize> = (0..non_dominated).collect();
        history.record(
            GenerationStats::of(
                generation,
                used,
                &evals,
                &first,
                reference.as_deref(),
                &mut best,
            ),
            &mut on_generation,
        );
        front = Some(first);
        stop = control.should_stop(used, started);
        save_due = control.checkpoint_due(generation, generation == s.generations || stop);
    }
    let front = front.unwrap_or_else(|| feasible_front(&evals));
    Ok(Front::of(&xs, &evals, &front, used).with_host(host))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_recovers_the_intercepts_of_a_simplex_front() {
        // Points on f1 + f2 + f3 = 2 (scaled by 2): the nadir is (2, 2, 2).
        let pts: Vec<Vec<f64>> = crate::optim::directions::das_dennis(3, 6)
            .into_iter()
            .map(|d| d.into_iter().map(|v| 2.0 * v).collect())
            .collect();
        let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        let mut norm = Normalisation::new(3);
        let nadir = norm.update(&refs, &refs);
        assert_eq!(norm.ideal, vec![0.0; 3]);
        for v in nadir {
            assert!((v - 2.0).abs() < 1e-9, "{v}");
        }
    }

    #[test]
    fn degenerate_extremes_fall_back_to_the_worst_of_the_front() {
        // All points on one line: the hyperplane is singular.
        let pts = [
            vec![0.0, 1.0, 1.0],
            vec![1.0, 0.0, 1.0],
            vec![0.5, 0.5, 1.0],
        ];
        let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        let mut norm = Normalisation::new(3);
        let nadir = norm.update(&refs, &refs);
        assert!(nadir.iter().all(|v| v.is_finite()));
        assert_eq!(nadir[0], 1.0);
        assert_eq!(nadir[1], 1.0);
    }

    #[test]
    fn niching_fills_empty_niches_first_with_their_closest_member() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut count = vec![1, 0, 0];
        // Niche 0 (already has one member) has candidates; niches 1 and 2 have two each.
        let members = [(0, 0.1), (1, 0.5), (1, 0.2), (2, 0.3), (2, 0.9)];
        let picks = niching(2, &mut count, &members, &mut rng);
        let mut picks_sorted = picks.clone();
        picks_sorted.sort();
        assert_eq!(picks_sorted, vec![2, 3]);
        assert_eq!(count, vec![1, 1, 1]);
    }
}
