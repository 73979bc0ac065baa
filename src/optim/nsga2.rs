//! NSGA-II (Deb, Pratap, Agarwal & Meyarivan 2002): fast non-dominated sorting, crowding
//! distance, binary tournament on (rank, crowding), elitist (μ+λ) survival and Deb's
//! constraint-domination. Real-coded SBX + polynomial mutation by default; the paper's binary
//! encoding (two-point crossover, bit-flip mutation) as an option. One `Problem::evaluate`
//! call per generation.

use super::checkpoint::{self, EvaluationBits};
use super::pareto::crowding_distance;
use super::sorting::sort_fronts;
use super::variation::{offspring, Offspring, Operators};
use super::{Control, Evaluation, Front, GenerationStats, HostSeconds, Problem};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Variation operators.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Real-coded: SBX crossover and polynomial mutation.
    #[default]
    Real,
    /// Binary chromosome (the paper's 15+10+15+11 = 51 bits for k_s, c_s, k_c, c_c).
    Binary,
}

/// NSGA-II settings; defaults are Deb's.
#[derive(Clone, Debug)]
pub struct Nsga2Settings {
    pub pop: usize,
    pub generations: usize,
    pub seed: u64,
    pub encoding: Encoding,
    /// SBX crossover probability. Deb: 0.9.
    pub crossover_prob: f64,
    /// SBX distribution index η_c. Deb: 15 (pymoo's default too).
    pub eta_c: f64,
    /// Polynomial mutation probability per variable; `None` = 1/n_var.
    pub mutation_prob: Option<f64>,
    /// Polynomial mutation distribution index η_m. Deb: 20.
    pub eta_m: f64,
}

impl Default for Nsga2Settings {
    fn default() -> Self {
        Self {
            pop: 100,
            generations: 100,
            seed: 1,
            encoding: Encoding::Real,
            crossover_prob: 0.9,
            eta_c: 15.0,
            mutation_prob: None,
            eta_m: 20.0,
        }
    }
}

/// The bit string whose decoding is nearest to `x`: each variable's value in `lo..=hi`
/// rounded to the nearest of its 2^bits grid values, most significant bit first.
fn encode(x: &[f64], lo: &[f64], hi: &[f64], bits: &[usize]) -> Vec<bool> {
    let mut chrom = Vec::with_capacity(bits.iter().sum());
    for (k, &nb) in bits.iter().enumerate() {
        let top = ((1u64 << nb) - 1) as f64;
        let share = if hi[k] > lo[k] {
            (x[k] - lo[k]) / (hi[k] - lo[k])
        } else {
            0.0
        };
        let v = (share * top).round().clamp(0.0, top) as u64;
        chrom.extend((0..nb).rev().map(|b| v >> b & 1 == 1));
    }
    chrom
}

/// The whole state of a run between generations (what a checkpoint holds).
#[derive(Serialize, Deserialize)]
struct Snapshot {
    #[serde(flatten)]
    header: checkpoint::Header,
    encoding: String,
    #[serde(flatten)]
    progress: checkpoint::Progress,
    xs: Vec<Vec<u64>>,
    chroms: Vec<Vec<bool>>,
    evals: Vec<EvaluationBits>,
    /// Tournament keys of the population: rank and crowding distance from the last survival.
    rank: Vec<usize>,
    crowd: Vec<u64>,
}

/// Runs NSGA-II for `s.generations` generations (or until a limit of `control`);
/// `on_generation` sees each generation's statistics.
pub fn run(
    problem: &mut dyn Problem,
    s: &Nsga2Settings,
    control: &Control,
    mut on_generation: impl FnMut(&GenerationStats),
) -> Result<Front> {
    super::Algorithm::Nsga2.check_pop(s.pop)?;
    let started = std::time::Instant::now();
    let (lo, hi) = problem.bounds();
    let n = lo.len();
    let bits = problem.bits();
    let reference = control.hypervolume_reference(problem);
    let encoding_name = format!("{:?}", s.encoding).to_lowercase();
    let decode = |chrom: &[bool]| -> Vec<f64> {
        let mut x = Vec::with_capacity(n);
        let mut at = 0;
        for k in 0..n {
            let nb = bits[k];
            let v = chrom[at..at + nb]
                .iter()
                .fold(0u64, |acc, &b| (acc << 1) | b as u64);
            x.push(lo[k] + (hi[k] - lo[k]) * v as f64 / ((1u64 << nb) - 1) as f64);
            at += nb;
        }
        x
    };
    let total_bits: usize = bits.iter().sum();
    let mut best = Vec::new();
    let mut history = checkpoint::History::default();
    let mut host = HostSeconds::default();
    let run = checkpoint::Run::of(problem, s.pop, s.seed);
    super::check_initial(control, &lo, &hi, s.pop)?;
    // Genotypes: real vectors, or bit strings decoded to real vectors.
    let (mut rng, mut generation, mut used, mut xs, mut chroms, mut evals, mut rank, mut crowd) =
        match &control.resume {
            Some(path) => {
                let snap: Snapshot = checkpoint::load(path, "nsga2", &run)?;
                let m = problem.objective_count();
                checkpoint::expect_matrix(path, "xs", &snap.xs, s.pop, n)?;
                checkpoint::expect_evals(path, "evals", &snap.evals, s.pop, m)?;
                checkpoint::expect(
                    path,
                    "rank",
                    snap.rank.len() == s.pop,
                    format!("{} ranks", s.pop),
                )?;
                checkpoint::expect(
                    path,
                    "crowd",
                    snap.crowd.len() == s.pop,
                    format!("{} distances", s.pop),
                )?;
                if snap.encoding != encoding_name {
                    return Err(Error::Invalid(format!(
                        "the checkpoint uses the {} encoding, not {encoding_name}",
                        snap.encoding
                    )));
                }
                let go_on =
                    snap.progress
                        .resume(path, (m, s.generations, s.pop), &mut on_generation)?;
                best = go_on.best;
                history = go_on.history;
                (
                    go_on.rng,
                    go_on.generation,
                    go_on.used,
                    checkpoint::matrix_from_bits(&snap.xs),
                    snap.chroms,
                    checkpoint::evals_from_bits(&snap.evals),
                    snap.rank,
                    checkpoint::from_bits(&snap.crowd),
                )
            }
            None => {
                let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
                let mut chroms: Vec<Vec<bool>> = Vec::new();
                let xs: Vec<Vec<f64>> = match s.encoding {
                    Encoding::Real => {
                        super::starting_population(&mut rng, s.pop, (&lo, &hi), &control.initial)
                    }
                    Encoding::Binary => {
                        chroms = (0..s.pop)
                            .map(|_| (0..total_bits).map(|_| rng.random_bool(0.5)).collect())
                            .collect();
                        for (chrom, x) in chroms.iter_mut().zip(&control.initial) {
                            *chrom = encode(x, &lo, &hi, &bits);
                        }
                        chroms.iter().map(|c| decode(c)).collect()
                    }
                };
                let evals = problem.evaluate(&xs)?;
                let used = xs.len();
                let (rank, crowd) =
                    HostSeconds::timed(&mut host.selection, || rank_and_crowding(&evals));
                history.record(
                    GenerationStats::of(
                        0,
                        used,
                        &evals,
                        &first_feasible(&rank, &evals),
                        reference.as_deref(),
                        &mut best,
                    ),
                    &mut on_generation,
                );
                (rng, 0, used, xs, chroms, evals, rank, crowd)
            }
        };
    let save = |generation: usize,
                used: usize,
                xs: &[Vec<f64>],
                chroms: &[Vec<bool>],
                evals: &[Evaluation],
                best: &[f64],
                (rank, crowd): (&[usize], &[f64]),
                rng: &ChaCha8Rng,
                history: &checkpoint::History|
     -> Result<()> {
        let Some(path) = &control.checkpoint else {
            return Ok(());
        };
        let snap = Snapshot {
            header: checkpoint::Header::new("nsga2", &run),
            encoding: encoding_name.clone(),
            progress: checkpoint::Progress::new(generation, used, best, rng, history),
            xs: checkpoint::matrix_bits(xs),
            chroms: chroms.to_vec(),
            evals: checkpoint::evals_bits(evals),
            rank: rank.to_vec(),
            crowd: checkpoint::bits(crowd),
        };
        checkpoint::save(path, &snap)
    };
    let pm = s.mutation_prob.unwrap_or(1.0 / n as f64);
    let mut stop = control.should_stop(used, started);
    // Whether the generation just finished (or the initial population) is to be saved.
    let mut save_due = control.checkpoint_initial(stop, s.generations);
    loop {
        if save_due {
            save(
                generation,
                used,
                &xs,
                &chroms,
                &evals,
                &best,
                (&rank, &crowd),
                &rng,
                &history,
            )?;
        }
        if generation >= s.generations || stop {
            break;
        }
        generation += 1;
        // The stream as the last finished generation left it, for its checkpoint should this
        // generation's evaluation fail.
        let rng_before = rng.clone();
        // Binary tournament on (rank, crowding) as SPEC §6 and Deb's paper; ranks already
        // carry constraint-domination.
        let tournament = |rng: &mut ChaCha8Rng| {
            let (a, b) = (rng.random_range(0..s.pop), rng.random_range(0..s.pop));
            if rank[a] < rank[b] || (rank[a] == rank[b] && crowd[a] > crowd[b]) {
                a
            } else if rank[b] < rank[a] || crowd[b] > crowd[a] {
                b
            } else if rng.random_bool(0.5) {
                a
            } else {
                b
            }
        };
        // Offspring identical to a parent or an earlier child are redrawn (up to 100 tries),
        // as pymoo's NSGA-II does: duplicates waste evaluations and crowd the front.
        let (child_x, child_c) = HostSeconds::timed(&mut host.variation, || {
            let mut admit = Offspring::new(&xs, s.pop);
            match s.encoding {
                Encoding::Real => {
                    let ops = Operators {
                        lo: &lo,
                        hi: &hi,
                        eta_c: s.eta_c,
                        crossover_prob: s.crossover_prob,
                        eta_m: s.eta_m,
                        mutation_prob: pm,
                        mutation_share: None,
                    };
                    let pick = |rng: &mut ChaCha8Rng| [tournament(rng), tournament(rng)];
                    (offspring(&mut rng, &xs, &ops, pick, &mut admit), Vec::new())
                }
                Encoding::Binary => {
                    let (mut child_x, mut child_c) = (Vec::with_capacity(s.pop), Vec::new());
                    while !admit.full() {
                        let (p1, p2) = (tournament(&mut rng), tournament(&mut rng));
                        let (mut c1, mut c2) = (chroms[p1].clone(), chroms[p2].clone());
                        if rng.random_bool(s.crossover_prob) {
                            let a = rng.random_range(0..total_bits);
                            let b = rng.random_range(0..total_bits);
                            for i in a.min(b)..a.max(b) {
                                std::mem::swap(&mut c1[i], &mut c2[i]);
                            }
                        }
                        for c in [&mut c1, &mut c2] {
                            for bit in c.iter_mut() {
                                if rng.random_bool(1.0 / total_bits as f64) {
                                    *bit = !*bit;
                                }
                            }
                        }
                        for c in [c1, c2] {
                            let x = decode(&c);
                            if admit.admit(&x) {
                                child_x.push(x);
                                child_c.push(c);
                            }
                        }
                    }
                    (child_x, child_c)
                }
            }
        });
        let child_e = match problem.evaluate(&child_x) {
            Ok(e) => e,
            Err(error) => {
                // Keep the last finished generation: its checkpoint and front.
                save(
                    generation - 1,
                    used,
                    &xs,
                    &chroms,
                    &evals,
                    &best,
                    (&rank, &crowd),
                    &rng_before,
                    &history,
                )?;
                let front = first_feasible(&rank, &evals);
                return Ok(Front::of(&xs, &evals, &front, used)
                    .with_host(host)
                    .failed_in(generation, error));
            }
        };
        used += child_x.len();
        // (μ+λ) survival: parents and children together, best fronts first, the last front
        // that does not fit cut by crowding distance.
        let mut all_x = std::mem::take(&mut xs);
        all_x.extend(child_x);
        let mut all_e = std::mem::take(&mut evals);
        all_e.extend(child_e);
        let mut all_c = std::mem::take(&mut chroms);
        all_c.extend(child_c);
        let Survivors {
            chosen,
            rank: next_rank,
            crowd: next_crowd,
        } = HostSeconds::timed(&mut host.selection, || survival(&all_e, s.pop));
        // Moved out, not cloned (the survivors are distinct).
        xs = chosen
            .iter()
            .map(|&i| std::mem::take(&mut all_x[i]))
            .collect();
        evals = chosen.iter().map(|&i| all_e[i].take()).collect();
        if s.encoding == Encoding::Binary {
            chroms = chosen
                .iter()
                .map(|&i| std::mem::take(&mut all_c[i]))
                .collect();
        }
        (rank, crowd) = (next_rank, next_crowd);
        let front = first_feasible(&rank, &evals);
        history.record(
            GenerationStats::of(
                generation,
                used,
                &evals,
                &front,
                reference.as_deref(),
                &mut best,
            ),
            &mut on_generation,
        );
        stop = control.should_stop(used, started);
        save_due = control.checkpoint_due(generation, generation == s.generations || stop);
    }
    let front = first_feasible(&rank, &evals);
    Ok(Front::of(&xs, &evals, &front, used).with_host(host))
}

/// The members that survive an NSGA-II generation, with their tournament keys.
#[derive(Clone, Debug, PartialEq)]
pub struct Survivors {
    /// Indices into the candidates, best fronts first.
    pub chosen: Vec<usize>,
    /// Front index of each survivor in the candidates' sort (0 best).
    pub rank: Vec<usize>,
    /// Crowding distance of each survivor within its front.
    pub crowd: Vec<f64>,
}

/// (μ+λ) survival: `n` of `candidates`, best fronts first, the last front that does not fit
/// cut by crowding distance (largest first). Survivors keep the rank and crowding distance of
/// the combined sort (Deb's code and pymoo do the same), so the tournament needs no second
/// sort. O(N·M) memory; the sort is [`sort_fronts`].
pub fn survival(candidates: &[Evaluation], n: usize) -> Survivors {
    let mut out = Survivors {
        chosen: Vec::with_capacity(n),
        rank: Vec::with_capacity(n),
        crowd: Vec::with_capacity(n),
    };
    use rayon::prelude::*;
    let fronts = sort_fronts(candidates, n);
    // Every front returned is used; their crowding distances are independent.
    let crowding: Vec<Vec<f64>> = fronts
        .par_iter()
        .map(|f| crowding_distance(candidates, f))
        .collect();
    for (r, (front, d)) in fronts.into_iter().zip(crowding).enumerate() {
        if out.chosen.len() == n {
            break;
        }
        if out.chosen.len() + front.len() <= n {
            out.chosen.extend(&front);
            out.rank.extend(std::iter::repeat_n(r, front.len()));
            out.crowd.extend(d);
        } else {
            let mut order: Vec<usize> = (0..front.len()).collect();
            order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
            for i in order.into_iter().take(n - out.chosen.len()) {
                out.chosen.push(front[i]);
                out.rank.push(r);
                out.crowd.push(d[i]);
            }
        }
    }
    out
}

/// The feasible non-dominated members of the population from their ranks: rank 0 under
/// constraint-domination is the feasible front whenever any member is feasible, and a
/// survivor of rank 0 in the candidates' sort is non-dominated among the survivors (a
/// survivor of higher rank is dominated by a surviving member of front 0, which survives
/// whole unless it alone fills the population). No second sort.
fn first_feasible(rank: &[usize], evals: &[Evaluation]) -> Vec<usize> {
    (0..evals.len())
        .filter(|&i| rank[i] == 0 && evals[i].is_feasible())
        .collect()
}

/// Every member's rank and crowding distance: a survival that keeps them all.
fn rank_and_crowding(evals: &[Evaluation]) -> (Vec<usize>, Vec<f64>) {
    let mut rank = vec![0; evals.len()];
    let mut crowd = vec![0.0; evals.len()];
    let all = survival(evals, evals.len());
    for ((&i, r), d) in all.chosen.iter().zip(all.rank).zip(all.crowd) {
        rank[i] = r;
        crowd[i] = d;
    }
    (rank, crowd)
}
