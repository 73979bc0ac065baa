//! How NSGA-II and NSGA-III make a generation's children: the duplicate check that admits
//! them ([`Offspring`]), and real-coded variation, SBX crossover (Deb & Agrawal 1995, bounded
//! as in Deb's NSGA-II code) and polynomial mutation (Deb & Goyal 1996, bounded), in two
//! steps: the random choices of each pair, drawn serially in the order one loop over the
//! pairs draws them, and the arithmetic, pure given those choices and so run in parallel over
//! the pairs. A generation's children, and the stream after them, are bit for bit those of
//! the serial loop (`tests` keeps that loop as the oracle), on any number of threads. The
//! `powf` calls and the duplicate-check hashes are spread over the cores; the draws and the
//! probes of the duplicate check stay serial, and bound the gain (15–25 % of the variation on
//! two cores for ZDT1's 30 variables at pop 16 000, 5–15 % at 100 000, none for 4 variables).
//!
//! No draw depends on a child's values: which variables cross depends on the draws and on
//! the parents, and which mutate on the draws and the bounds. Only the duplicate check does,
//! so children are checked in order once made. A round draws just enough pairs to fill the
//! generation if every child is taken, so it never draws a pair the serial loop would not:
//! rejected children make another round.

use super::distinct::DistinctVectors;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

/// Items (pairs, parents) from which [`map_in_order`] works on every core: below it, handing
/// the work to the thread pool cost more than it saved (NSGA-III at pop 92 ran 10 % slower).
const PARALLEL_ITEMS: usize = 1024;

/// Most pairs drawn in one round, so that the draws held at once stay small beside the
/// population (at most some 24 bytes a variable of a pair: 12 MB for 30 variables).
const ROUND_PAIRS: usize = 16384;

/// The operators' settings.
pub(super) struct Operators<'a> {
    pub lo: &'a [f64],
    pub hi: &'a [f64],
    /// SBX distribution index η_c.
    pub eta_c: f64,
    /// Probability that a pair crosses at all.
    pub crossover_prob: f64,
    /// Polynomial mutation's distribution index η_m.
    pub eta_m: f64,
    /// Probability that a child's variable mutates.
    pub mutation_prob: f64,
    /// Probability that a child is mutated at all (NSGA-III's share, drawn per child); `None`
    /// mutates every child without a draw (NSGA-II).
    pub mutation_share: Option<f64>,
}

/// A pair's random choices: ranges into a [`Draws`]' lists.
struct PairDraws {
    parents: [usize; 2],
    crossed: Range<usize>,
    mutated: [Range<usize>; 2],
}

/// The random choices of a run of pairs, in the order the stream gave them.
#[derive(Default)]
struct Draws {
    pairs: Vec<PairDraws>,
    /// (variable, u, swap) of each crossed variable, pair after pair.
    crossed: Vec<(usize, f64, bool)>,
    /// (variable, u) of each mutated variable, child after child.
    mutated: Vec<(usize, f64)>,
}

impl Draws {
    /// Draws the choices of one pair of `parents` (indices into `xs`), as SBX and then the
    /// mutation of each child draw them.
    fn pair(
        &mut self,
        rng: &mut ChaCha8Rng,
        parents: [usize; 2],
        xs: &[Vec<f64>],
        ops: &Operators,
    ) {
        let (p1, p2) = (&xs[parents[0]], &xs[parents[1]]);
        let start = self.crossed.len();
        if rng.random_bool(ops.crossover_prob) {
            for k in 0..p1.len() {
                if !rng.random_bool(0.5) || (p1[k] - p2[k]).abs() <= 1e-14 {
                    continue;
                }
                let u: f64 = rng.random();
                self.crossed.push((k, u, rng.random_bool(0.5)));
            }
        }
        let crossed = start..self.crossed.len();
        let mutation_prob = ops.mutation_prob.clamp(0.0, 1.0);
        let mut mutated = [0..0, 0..0];
        for range in &mut mutated {
            let start = self.mutated.len();
            if ops
                .mutation_share
                .is_none_or(|share| rng.random_bool(share))
            {
                for k in 0..p1.len() {
                    if !rng.random_bool(mutation_prob) {
                        continue;
                    }
                    if ops.hi[k] - ops.lo[k] <= 0.0 {
                        continue;
                    }
                    self.mutated.push((k, rng.random()));
                }
            }
            *range = start..self.mutated.len();
        }
        self.pairs.push(PairDraws {
            parents,
            crossed,
            mutated,
        });
    }

    /// The two children of `pair`.
    fn children(&self, pair: &PairDraws, xs: &[Vec<f64>], ops: &Operators) -> [Vec<f64>; 2] {
        let (p1, p2) = (&xs[pair.parents[0]], &xs[pair.parents[1]]);
        let (mut c1, mut c2) = (p1.clone(), p2.clone());
        let eta = ops.eta_c;
        for &(k, u, swap) in &self.crossed[pair.crossed.clone()] {
            let (y1, y2) = (p1[k].min(p2[k]), p1[k].max(p2[k]));
            let (yl, yu) = (ops.lo[k], ops.hi[k]);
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
            if swap {
                std::mem::swap(&mut v1, &mut v2);
            }
            c1[k] = v1;
            c2[k] = v2;
        }
        for (c, range) in [&mut c1, &mut c2].into_iter().zip(&pair.mutated) {
            self.mutate(c, range.clone(), ops);
        }
        [c1, c2]
    }

    /// The bounded polynomial mutation of `x` at the variables `mutated[range]`.
    fn mutate(&self, x: &mut [f64], range: Range<usize>, ops: &Operators) {
        let eta = ops.eta_m;
        let mp = 1.0 / (eta + 1.0);
        for &(k, u) in &self.mutated[range] {
            let (yl, yu) = (ops.lo[k], ops.hi[k]);
            let width = yu - yl;
            let d1 = (x[k] - yl) / width;
            let d2 = (yu - x[k]) / width;
            let dq = if u < 0.5 {
                let v = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0);
                v.powf(mp) - 1.0
            } else {
                let v = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0);
                1.0 - v.powf(mp)
            };
            x[k] = (x[k] + dq * width).clamp(yl, yu);
        }
    }
}

/// Offspring admitted one at a time: a child identical to a parent or to an earlier child is
/// redrawn, up to 100 redraws a generation (then duplicates are let through), as pymoo's
/// NSGA-II does: duplicates waste evaluations and crowd the front. Identity is by bit
/// pattern ([`DistinctVectors`]), O(1) a child.
pub(super) struct Offspring {
    seen: DistinctVectors,
    tries: usize,
    admitted: usize,
    want: usize,
}

impl Offspring {
    pub(super) fn new(parents: &[Vec<f64>], want: usize) -> Self {
        let width = parents.first().map_or(0, Vec::len);
        let mut seen = DistinctVectors::with_capacity(width, parents.len() + want);
        // The hashes in parallel, the table filled in order.
        let hashes = map_in_order(parents, |x| DistinctVectors::hash_of(x));
        for (x, hash) in parents.iter().zip(hashes) {
            seen.insert_hashed(x, hash);
        }
        Self {
            seen,
            tries: 0,
            admitted: 0,
            want,
        }
    }

    /// Whether `x` joins the offspring (and is remembered).
    pub(super) fn admit(&mut self, x: &[f64]) -> bool {
        self.admit_hashed(x, DistinctVectors::hash_of(x))
    }

    /// [`Self::admit`] of `x` whose [`DistinctVectors::hash_of`] is `hash`.
    fn admit_hashed(&mut self, x: &[f64], hash: u64) -> bool {
        if self.full() {
            return false;
        }
        // One probe: `insert` remembers a new vector and says whether it was new.
        if !self.seen.insert_hashed(x, hash) && self.tries < 100 {
            self.tries += 1;
            return false;
        }
        self.admitted += 1;
        true
    }

    pub(super) fn full(&self) -> bool {
        self.admitted >= self.want
    }

    /// How many more it takes.
    pub(super) fn remaining(&self) -> usize {
        self.want.saturating_sub(self.admitted)
    }
}

/// `f` of each of `items`, in order: on the thread pool from [`PARALLEL_ITEMS`] items on, on
/// the calling thread below. The same result either way.
fn map_in_order<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    use rayon::prelude::*;
    if items.len() < PARALLEL_ITEMS {
        items.iter().map(f).collect()
    } else {
        items.par_iter().with_min_len(256).map(f).collect()
    }
}

/// Children of the population `xs` until `admit` is full: parents by `pick` (which draws
/// from the stream too), then SBX and mutation, each child kept if `admit` takes it. Equal,
/// with the stream after it, to the serial loop that makes and offers one pair at a time.
pub(super) fn offspring(
    rng: &mut ChaCha8Rng,
    xs: &[Vec<f64>],
    ops: &Operators,
    mut pick: impl FnMut(&mut ChaCha8Rng) -> [usize; 2],
    admit: &mut Offspring,
) -> Vec<Vec<f64>> {
    let mut children = Vec::with_capacity(admit.remaining());
    while !admit.full() {
        // At most enough pairs to fill it if every child is taken, so never one that the
        // serial loop would not draw; rejected children and the cap make more rounds.
        let mut draws = Draws::default();
        for _ in 0..admit.remaining().div_ceil(2).min(ROUND_PAIRS) {
            let parents = pick(rng);
            draws.pair(rng, parents, xs, ops);
        }
        // The children and their duplicate-check hashes, in parallel.
        let made = map_in_order(&draws.pairs, |pair| {
            draws.children(pair, xs, ops).map(|c| {
                let hash = DistinctVectors::hash_of(&c);
                (c, hash)
            })
        });
        for two in made {
            // At most two children a pair: a round cannot fill the generation before its last
            // pair.
            debug_assert!(
                !admit.full(),
                "a round draws no pair the serial loop would not"
            );
            for (c, hash) in two {
                if admit.admit_hashed(&c, hash) {
                    children.push(c);
                }
            }
        }
    }
    children
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop_assert_eq, prop_oneof, proptest, Just, ProptestConfig};
    use rand::{Rng, SeedableRng};

    /// SBX as one serial function, the form Deb's code has: the oracle.
    fn serial_sbx(p1: &[f64], p2: &[f64], ops: &Operators, rng: &mut ChaCha8Rng) -> [Vec<f64>; 2] {
        let (mut c1, mut c2) = (p1.to_vec(), p2.to_vec());
        if !rng.random_bool(ops.crossover_prob) {
            return [c1, c2];
        }
        let eta = ops.eta_c;
        for k in 0..p1.len() {
            if !rng.random_bool(0.5) || (p1[k] - p2[k]).abs() <= 1e-14 {
                continue;
            }
            let (y1, y2) = (p1[k].min(p2[k]), p1[k].max(p2[k]));
            let (yl, yu) = (ops.lo[k], ops.hi[k]);
            let u: f64 = rng.random();
            let alpha = |beta: f64| 2.0 - beta.powf(-(eta + 1.0));
            let betaq = |alpha: f64| {
                if u <= 1.0 / alpha {
                    (u * alpha).powf(1.0 / (eta + 1.0))
                } else {
                    (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
                }
            };
            let b1 = betaq(alpha(1.0 + 2.0 * (y1 - yl) / (y2 - y1)));
            let b2 = betaq(alpha(1.0 + 2.0 * (yu - y2) / (y2 - y1)));
            let mut v1 = (0.5 * ((y1 + y2) - b1 * (y2 - y1))).clamp(yl, yu);
            let mut v2 = (0.5 * ((y1 + y2) + b2 * (y2 - y1))).clamp(yl, yu);
            if rng.random_bool(0.5) {
                std::mem::swap(&mut v1, &mut v2);
            }
            c1[k] = v1;
            c2[k] = v2;
        }
        [c1, c2]
    }

    /// Polynomial mutation as one serial function: the oracle.
    fn serial_mutation(x: &mut [f64], ops: &Operators, rng: &mut ChaCha8Rng) {
        let eta = ops.eta_m;
        for k in 0..x.len() {
            if !rng.random_bool(ops.mutation_prob.clamp(0.0, 1.0)) {
                continue;
            }
            let (yl, yu) = (ops.lo[k], ops.hi[k]);
            let width = yu - yl;
            if width <= 0.0 {
                continue;
            }
            let (d1, d2) = ((x[k] - yl) / width, (yu - x[k]) / width);
            let u: f64 = rng.random();
            let mp = 1.0 / (eta + 1.0);
            let dq = if u < 0.5 {
                (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0)).powf(mp) - 1.0
            } else {
                1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0)).powf(mp)
            };
            x[k] = (x[k] + dq * width).clamp(yl, yu);
        }
    }

    /// The serial loop: one pair made and offered at a time.
    fn serial_offspring(
        rng: &mut ChaCha8Rng,
        xs: &[Vec<f64>],
        ops: &Operators,
        mut pick: impl FnMut(&mut ChaCha8Rng) -> [usize; 2],
        admit: &mut Offspring,
    ) -> Vec<Vec<f64>> {
        let mut children = Vec::new();
        while !admit.full() {
            let [p1, p2] = pick(rng);
            let mut pair = serial_sbx(&xs[p1], &xs[p2], ops, rng);
            for c in &mut pair {
                if ops
                    .mutation_share
                    .is_none_or(|share| rng.random_bool(share))
                {
                    serial_mutation(c, ops, rng);
                }
            }
            for c in pair {
                if admit.admit(&c) {
                    children.push(c);
                }
            }
        }
        children
    }

    /// The population of `pop` vectors of `n` values, variable 0 fixed at 0.5 (its bounds are
    /// equal) and the others from `distinct` values, so that parents coincide and children
    /// repeat them.
    fn population(seed: u64, pop: usize, n: usize, distinct: u32) -> Vec<Vec<f64>> {
        let mut draw = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        (0..pop)
            .map(|_| {
                (0..n)
                    .map(|k| {
                        if k == 0 {
                            0.5
                        } else {
                            -1.0 + 3.0 * f64::from(draw.random_range(0..distinct))
                                / f64::from(distinct)
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// Whether [`offspring`] and the serial loop make the same children, by bit pattern,
    /// and leave the stream at the same place.
    fn agree(seed: u64, xs: &[Vec<f64>], ops: &Operators) -> Result<(), String> {
        let pop = xs.len();
        let pick = |rng: &mut ChaCha8Rng| [rng.random_range(0..pop), rng.random_range(0..pop)];
        let mut a = ChaCha8Rng::seed_from_u64(seed);
        let mut b = a.clone();
        let want = pop - pop % 2;
        let serial = serial_offspring(&mut a, xs, ops, pick, &mut Offspring::new(xs, want));
        let parallel = offspring(&mut b, xs, ops, pick, &mut Offspring::new(xs, want));
        let bits = |c: &[Vec<f64>]| -> Vec<Vec<u64>> {
            c.iter()
                .map(|x| x.iter().map(|v| v.to_bits()).collect())
                .collect()
        };
        if bits(&serial) != bits(&parallel) {
            return Err(format!(
                "children differ ({} against {})",
                serial.len(),
                parallel.len()
            ));
        }
        if (a.get_word_pos(), a.random::<u64>()) != (b.get_word_pos(), b.random::<u64>()) {
            return Err("the streams differ after the children".into());
        }
        Ok(())
    }

    fn operators<'a>(
        (lo, hi): (&'a [f64], &'a [f64]),
        crossover_prob: f64,
        mutation_prob: f64,
        mutation_share: Option<f64>,
    ) -> Operators<'a> {
        Operators {
            lo,
            hi,
            eta_c: 15.0,
            crossover_prob,
            eta_m: 20.0,
            mutation_prob,
            mutation_share,
        }
    }

    fn bounds(n: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut lo, mut hi) = (vec![-1.0; n], vec![2.0; n]);
        (lo[0], hi[0]) = (0.5, 0.5);
        (lo, hi)
    }

    /// Large enough that the children are made on the thread pool, with duplicates redrawn,
    /// and (at 40 000) in rounds capped at `ROUND_PAIRS`.
    #[test]
    fn equals_the_serial_loop_on_the_thread_pool() {
        let (lo, hi) = bounds(8);
        const { assert!(5000 / 2 > PARALLEL_ITEMS && 40_000 / 2 > ROUND_PAIRS) };
        for (seed, share, pop) in [(1, None, 5000), (2, Some(0.9), 40_000)] {
            let xs = population(seed, pop, 8, 3);
            agree(seed, &xs, &operators((&lo, &hi), 0.9, 0.05, share)).unwrap();
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Children and the stream after them agree bit for bit with the serial loop, on
        /// populations with repeated members and variables (so that duplicates are redrawn,
        /// in more than one round, and SBX skips equal variables), and a variable whose
        /// bounds are equal.
        #[test]
        fn equals_the_serial_loop(
            seed in 0u64..1_000_000,
            pop in 2usize..300,
            n in 1usize..12,
            distinct_values in 1u32..6,
            crossover_prob in prop_oneof![Just(0.9), Just(1.0), Just(0.0)],
            mutation_prob in prop_oneof![Just(0.1), Just(1.0), Just(0.0)],
            share in prop_oneof![Just(None), Just(Some(0.9))],
        ) {
            let (lo, hi) = bounds(n);
            let xs = population(seed, pop, n, distinct_values);
            let ops = operators((&lo, &hi), crossover_prob, mutation_prob, share);
            prop_assert_eq!(agree(seed, &xs, &ops), Ok(()));
        }
    }
}
