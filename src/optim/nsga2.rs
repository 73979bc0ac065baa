//! NSGA-II (Deb, Pratap, Agarwal & Meyarivan 2002): fast non-dominated sorting, crowding
//! distance, binary tournament on (rank, crowding), elitist (μ+λ) survival and Deb's
//! constraint-domination. Real-coded SBX + polynomial mutation by default; the paper's binary
//! encoding (two-point crossover, bit-flip mutation) as an option. One `Problem::evaluate`
//! call per generation.

use super::pareto::{crowding_distance, feasible_front, non_dominated_sort};
use super::{Evaluation, Front, GenerationStats, Problem};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Variation operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Encoding {
    /// Real-coded: SBX crossover and polynomial mutation.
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

/// Runs NSGA-II; `on_generation` sees each generation's statistics.
pub fn run(
    problem: &mut dyn Problem,
    s: &Nsga2Settings,
    mut on_generation: impl FnMut(&GenerationStats),
) -> Result<Front> {
    if s.pop < 4 || !s.pop.is_multiple_of(2) {
        return Err(Error::Invalid(format!(
            "--pop {} is not valid for NSGA-II: expected an even number >= 4",
            s.pop
        )));
    }
    let (lo, hi) = problem.bounds();
    let n = lo.len();
    let bits = problem.bits();
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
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
    // Genotypes: real vectors, or bit strings decoded to real vectors.
    let mut chroms: Vec<Vec<bool>> = Vec::new();
    let mut xs: Vec<Vec<f64>> = match s.encoding {
        Encoding::Real => (0..s.pop)
            .map(|_| (0..n).map(|k| rng.random_range(lo[k]..=hi[k])).collect())
            .collect(),
        Encoding::Binary => {
            chroms = (0..s.pop)
                .map(|_| (0..total_bits).map(|_| rng.random_bool(0.5)).collect())
                .collect();
            chroms.iter().map(|c| decode(c)).collect()
        }
    };
    let mut evals = problem.evaluate(&xs)?;
    let mut used = xs.len();
    let mut best = Vec::new();
    let (mut rank, mut crowd) = rank_and_crowding(&evals);
    on_generation(&GenerationStats::of(
        0,
        used,
        &evals,
        feasible_front(&evals).len(),
        &mut best,
    ));
    let pm = s.mutation_prob.unwrap_or(1.0 / n as f64);
    for generation in 1..=s.generations {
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
        let mut child_x = Vec::with_capacity(s.pop);
        let mut child_c = Vec::new();
        while child_x.len() < s.pop {
            let (p1, p2) = (tournament(&mut rng), tournament(&mut rng));
            match s.encoding {
                Encoding::Real => {
                    let (mut c1, mut c2) = sbx(
                        &xs[p1],
                        &xs[p2],
                        &lo,
                        &hi,
                        s.eta_c,
                        s.crossover_prob,
                        &mut rng,
                    );
                    polynomial_mutation(&mut c1, &lo, &hi, s.eta_m, pm, &mut rng);
                    polynomial_mutation(&mut c2, &lo, &hi, s.eta_m, pm, &mut rng);
                    child_x.push(c1);
                    child_x.push(c2);
                }
                Encoding::Binary => {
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
                    child_x.push(decode(&c1));
                    child_x.push(decode(&c2));
                    child_c.push(c1);
                    child_c.push(c2);
                }
            }
        }
        let child_e = problem.evaluate(&child_x)?;
        used += child_x.len();
        // (μ+λ) survival: parents and children together, best fronts first, the last front
        // that does not fit cut by crowding distance.
        let mut all_x = std::mem::take(&mut xs);
        all_x.extend(child_x);
        let mut all_e = std::mem::take(&mut evals);
        all_e.extend(child_e);
        let mut all_c = std::mem::take(&mut chroms);
        all_c.extend(child_c);
        let mut chosen = Vec::with_capacity(s.pop);
        for front in non_dominated_sort(&all_e) {
            if chosen.len() + front.len() <= s.pop {
                chosen.extend(front);
            } else {
                let d = crowding_distance(&all_e, &front);
                let mut order: Vec<usize> = (0..front.len()).collect();
                order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
                chosen.extend(
                    order
                        .into_iter()
                        .take(s.pop - chosen.len())
                        .map(|i| front[i]),
                );
                break;
            }
        }
        xs = chosen.iter().map(|&i| all_x[i].clone()).collect();
        evals = chosen.iter().map(|&i| all_e[i].clone()).collect();
        if s.encoding == Encoding::Binary {
            chroms = chosen.iter().map(|&i| all_c[i].clone()).collect();
        }
        (rank, crowd) = rank_and_crowding(&evals);
        on_generation(&GenerationStats::of(
            generation,
            used,
            &evals,
            feasible_front(&evals).len(),
            &mut best,
        ));
    }
    let front = feasible_front(&evals);
    Ok(Front {
        x: front.iter().map(|&i| xs[i].clone()).collect(),
        evaluations: front.iter().map(|&i| evals[i].clone()).collect(),
        evaluations_used: used,
    })
}

fn rank_and_crowding(evals: &[Evaluation]) -> (Vec<usize>, Vec<f64>) {
    let mut rank = vec![0; evals.len()];
    let mut crowd = vec![0.0; evals.len()];
    for (r, front) in non_dominated_sort(evals).iter().enumerate() {
        let d = crowding_distance(evals, front);
        for (k, &i) in front.iter().enumerate() {
            rank[i] = r;
            crowd[i] = d[k];
        }
    }
    (rank, crowd)
}

/// Simulated binary crossover (Deb & Agrawal 1995) with bounds, as in Deb's NSGA-II code.
fn sbx(
    p1: &[f64],
    p2: &[f64],
    lo: &[f64],
    hi: &[f64],
    eta: f64,
    prob: f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<f64>, Vec<f64>) {
    let (mut c1, mut c2) = (p1.to_vec(), p2.to_vec());
    if !rng.random_bool(prob) {
        return (c1, c2);
    }
    for k in 0..p1.len() {
        if !rng.random_bool(0.5) || (p1[k] - p2[k]).abs() <= 1e-14 {
            continue;
        }
        let (y1, y2) = (p1[k].min(p2[k]), p1[k].max(p2[k]));
        let (yl, yu) = (lo[k], hi[k]);
        let u: f64 = rng.random();
        let betaq = |beta: f64| {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            if u <= 1.0 / alpha {
                (u * alpha).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
            }
        };
        let b1 = betaq(1.0 + 2.0 * (y1 - yl) / (y2 - y1));
        let b2 = betaq(1.0 + 2.0 * (yu - y2) / (y2 - y1));
        let mut v1 = (0.5 * ((y1 + y2) - b1 * (y2 - y1))).clamp(yl, yu);
        let mut v2 = (0.5 * ((y1 + y2) + b2 * (y2 - y1))).clamp(yl, yu);
        if rng.random_bool(0.5) {
            std::mem::swap(&mut v1, &mut v2);
        }
        c1[k] = v1;
        c2[k] = v2;
    }
    (c1, c2)
}

/// Polynomial mutation (Deb & Goyal 1996), bounded variant.
fn polynomial_mutation(
    x: &mut [f64],
    lo: &[f64],
    hi: &[f64],
    eta: f64,
    prob: f64,
    rng: &mut ChaCha8Rng,
) {
    for k in 0..x.len() {
        if !rng.random_bool(prob.clamp(0.0, 1.0)) {
            continue;
        }
        let (yl, yu) = (lo[k], hi[k]);
        let range = yu - yl;
        if range <= 0.0 {
            continue;
        }
        let d1 = (x[k] - yl) / range;
        let d2 = (yu - x[k]) / range;
        let u: f64 = rng.random();
        let mp = 1.0 / (eta + 1.0);
        let dq = if u < 0.5 {
            let v = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0);
            v.powf(mp) - 1.0
        } else {
            let v = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0);
            1.0 - v.powf(mp)
        };
        x[k] = (x[k] + dq * range).clamp(yl, yu);
    }
}
