//! Non-dominated sorting that scales: O(N·M) memory and, under Deb's constraint-domination,
//! the same fronts as the pairwise fast non-dominated sort ([`super::pareto::non_dominated_sort`],
//! kept as the test oracle).
//!
//! - Feasible solutions are ranked by their objectives, infeasible ones after them by
//!   violation (equal violations share a front), as constraint-domination orders them.
//! - Two objectives: a sweep in lexicographic order with a binary search over the fronts'
//!   last members, O(N log N) (Jensen 2003).
//! - More objectives: in lexicographic order no solution can dominate one before it, so each
//!   solution joins the first front none of whose members dominates it, found by binary
//!   search as in ENS-BS (Zhang, Tian, Cheng & Jin 2015). The dominators of each solution are
//!   found word-parallel as bit sets (intersections of per-objective prefixes), in batches and
//!   in parallel, while one core places the previous batches' solutions into fronts:
//!   O(M·N²/64) word operations whatever the front structure. ENS's member-by-
//!   member test degrades to O(M·N²) comparisons when a few fronts hold everything, which is
//!   what random many-objective populations look like (40 000 points in 7 objectives make 3
//!   fronts).
//! - Identical objective vectors never dominate each other and so share a front.

use super::Evaluation;
use std::cmp::Ordering;

/// The fronts of `pop` under constraint-domination, best first, as indices into `pop`, each
/// front in ascending index order.
pub fn sort_fronts(pop: &[Evaluation]) -> Vec<Vec<usize>> {
    let (feasible, infeasible): (Vec<usize>, Vec<usize>) =
        (0..pop.len()).partition(|&i| pop[i].is_feasible());
    let mut fronts = objective_fronts(pop, feasible);
    fronts.extend(violation_fronts(pop, infeasible));
    for f in &mut fronts {
        f.sort_unstable();
    }
    fronts
}

/// The front index (rank) of every member of `pop`, 0 best, from [`sort_fronts`].
pub fn ranks(fronts: &[Vec<usize>], n: usize) -> Vec<usize> {
    let mut rank = vec![0; n];
    for (r, front) in fronts.iter().enumerate() {
        for &i in front {
            rank[i] = r;
        }
    }
    rank
}

/// Fronts of infeasible solutions: ascending violation, equal violations together.
fn violation_fronts(pop: &[Evaluation], mut idx: Vec<usize>) -> Vec<Vec<usize>> {
    idx.sort_by(|&a, &b| pop[a].violation.total_cmp(&pop[b].violation));
    let mut fronts: Vec<Vec<usize>> = Vec::new();
    let mut last = f64::NAN;
    for i in idx {
        let v = pop[i].violation;
        // total_cmp keeps NaN after +∞; equal bit patterns (∞ with ∞) share a front.
        if fronts.is_empty() || v.total_cmp(&last) != Ordering::Equal {
            fronts.push(Vec::new());
            last = v;
        }
        fronts.last_mut().expect("pushed above").push(i);
    }
    fronts
}

fn lexicographic(a: &[f64], b: &[f64]) -> Ordering {
    for (x, y) in a.iter().zip(b) {
        // + 0.0 makes -0.0 equal to 0.0, as `<=` in dominance has it.
        match (x + 0.0).total_cmp(&(y + 0.0)) {
            Ordering::Equal => continue,
            other => return other,
        }
    }
    Ordering::Equal
}

/// Non-dominated fronts of `idx` by plain Pareto dominance of the objectives.
pub fn objective_fronts(pop: &[Evaluation], idx: Vec<usize>) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    if idx.is_empty() {
        return Vec::new();
    }
    let m = pop[idx[0]].objectives.len();
    // The objectives copied once into one contiguous matrix (-0.0 made 0.0, as `<=` in
    // dominance has it): every later pass reads rows in order instead of chasing each
    // solution's own allocation, a cache miss per comparison at 10⁵ solutions.
    let flat: Vec<f64> = idx
        .iter()
        .flat_map(|&i| pop[i].objectives.iter().map(|v| v + 0.0))
        .collect();
    let row = |r: u32| &flat[r as usize * m..(r as usize + 1) * m];
    let mut perm: Vec<u32> = (0..idx.len() as u32).collect();
    // Stable: identical vectors keep their order in `idx`.
    perm.par_sort_by(|&a, &b| lexicographic(row(a), row(b)));
    let sorted: Vec<f64> = perm.iter().flat_map(|&r| row(r).iter().copied()).collect();
    let ids: Vec<usize> = perm.iter().map(|&r| idx[r as usize]).collect();
    if m <= 2 {
        sweep_2d(&sorted, m, &ids)
    } else {
        bitset_fronts(&sorted, m, &ids)
    }
}

/// Two objectives, rows of `obj` (`m` wide, solution `ids[r]`) in lexicographic order: front k
/// dominates p iff its last member q (the smallest f2 so far) has q.f2 < p.f2, or q.f2 == p.f2
/// with q.f1 < p.f1.
fn sweep_2d(obj: &[f64], m: usize, ids: &[usize]) -> Vec<Vec<usize>> {
    let mut fronts: Vec<Vec<usize>> = Vec::new();
    let mut last: Vec<[f64; 2]> = Vec::new();
    for (r, &i) in ids.iter().enumerate() {
        let p = [obj[r * m], if m > 1 { obj[r * m + 1] } else { 0.0 }];
        let dominated_by = |q: &[f64; 2]| q[1] < p[1] || (q[1] == p[1] && q[0] < p[0]);
        // First front whose last member does not dominate p.
        let k = last.partition_point(dominated_by);
        if k == fronts.len() {
            fronts.push(vec![i]);
            last.push(p);
        } else {
            fronts[k].push(i);
            last[k] = p;
        }
    }
    fronts
}

/// A u64 that orders as `f64::total_cmp` does.
fn total_order_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// Bits per word of the dominator sets.
const WORD: usize = 64;

#[inline(always)]
fn and_into_generic(a: &mut [u64], b: &[u64]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x &= *y;
    }
}

#[inline(always)]
fn intersects_generic(a: &[u64], b: &[u64]) -> bool {
    // In blocks of 8 words, so that the test vectorises and still stops early.
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        if x.iter().zip(y).fold(0, |acc, (p, q)| acc | (p & q)) != 0 {
            return true;
        }
    }
    ca.remainder()
        .iter()
        .zip(cb.remainder())
        .any(|(p, q)| p & q != 0)
}

widest_build! {
    /// `a[i] &= b[i]` over the shorter length: one of the two word loops the bit-set sort
    /// spends its time in.
    static AND_INTO: fn(a: &mut [u64], b: &[u64]) = and_into_generic;
}

widest_build! {
    /// Whether `a[i] & b[i] != 0` for some i: the other word loop.
    static INTERSECTS: fn(a: &[u64], b: &[u64]) -> bool = intersects_generic;
}

/// Dominator sets of `b` consecutive solutions (in lexicographic order) at a time: `b·N/64`
/// words (half that on average: only earlier solutions can dominate), so memory stays O(N)
/// however large N grows. About 8 MB of sets per batch, so that with two chunks alive at
/// once (placement runs one chunk behind) a core holds 16 MB at most, and at least four
/// batches. Large enough that each batch's prefix sweeps (O(N) per objective) stay cheap.
/// Measured on 200 000 suspension candidates: in session 3 (two sorts), 4 096 rows a batch
/// (the old cap) 3.6 s, 1 024 3.1 s, 512 3.4 s; in session 5 (one sort), budgets of 4, 8
/// and 16 MB 0.97–0.99, 0.88–0.95 and 0.92–0.98 s.
fn batch_size(n: usize) -> usize {
    const BUDGET_BYTES: usize = 8 << 20;
    // At least four batches, so that the cores share the work.
    (BUDGET_BYTES * 16 / n.max(1)).min(n / 4).clamp(256, 4096)
}

/// Word-parallel sort for three or more objectives, `idx` in lexicographic order. Solutions
/// are relabelled by their lexicographic position, so "q precedes p" is "bit q < bit p".
/// For each solution p, `D(p)` = ⋂ₖ {q : q_k ≤ p_k} over objectives k ≥ 1, restricted to the
/// solutions before p's group of identical vectors (only they can dominate p); each
/// {q : q_k ≤ p_k} is a prefix of objective k's order, built by one sweep per batch. Then, in
/// lexicographic order, p joins the first front with no member in `D(p)` (binary search, as
/// in ENS-BS: a dominator in front k+1 implies one in front k). O(M·N²/64) word operations,
/// in parallel over batches; identical vectors share a front.
fn bitset_fronts(obj: &[f64], m: usize, ids: &[usize]) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    let n = ids.len();
    let row = |pos: usize| &obj[pos * m..(pos + 1) * m];
    // First lexicographic position of each solution's group of identical vectors.
    let mut same_start = vec![0usize; n];
    for pos in 1..n {
        let same = row(pos) == row(pos - 1);
        same_start[pos] = if same { same_start[pos - 1] } else { pos };
    }
    // Per objective k ≥ 1: positions sorted by objective k, and for each position the index
    // in that order of the last solution with an equal value (so q_k ≤ p_k ⟺ at[q] ≤ end[p]).
    let orders: Vec<(Vec<u32>, Vec<u32>)> = (1..m)
        .into_par_iter()
        .map(|k| {
            let mut keyed: Vec<(u64, u32)> = (0..n)
                .map(|pos| (total_order_key(obj[pos * m + k]), pos as u32))
                .collect();
            keyed.sort_unstable();
            let mut end = vec![0u32; n];
            let mut t = n;
            while t > 0 {
                let last = t - 1;
                let mut first = last;
                while first > 0 && keyed[first - 1].0 == keyed[last].0 {
                    first -= 1;
                }
                for &(_, p) in &keyed[first..=last] {
                    end[p as usize] = last as u32;
                }
                t = first;
            }
            (keyed.into_iter().map(|(_, p)| p).collect(), end)
        })
        .collect();
    let b = batch_size(n);
    let batches: Vec<(usize, usize)> = (0..n).step_by(b).map(|s| (s, (s + b).min(n))).collect();
    // Chunks of a few batches per core. While the cores form one chunk's dominator sets, one
    // of them places the previous chunk's solutions into fronts (that pass is serial: each
    // placement depends on the ones before it), and steals batches when it is done.
    let group = rayon::current_num_threads().max(1);
    let mut placer = FrontPlacer::new(n);
    let mut pending: Option<FormedChunk> = None;
    for chunk in batches.chunks(group) {
        let previous = pending.take();
        let (dominators, ()) = rayon::join(
            || {
                chunk
                    .par_iter()
                    .map(|&(s, e)| batch_dominators(s, e, &same_start, &orders))
                    .collect()
            },
            || {
                if let Some((done, sets)) = previous {
                    placer.place_chunk(done, &sets, ids);
                }
            },
        );
        pending = Some((chunk, dominators));
    }
    if let Some((done, sets)) = pending {
        placer.place_chunk(done, &sets, ids);
    }
    placer.fronts
}

/// The dominator sets of one batch, one per position.
type BatchSets = Vec<Vec<u64>>;

/// A chunk's batches (start and end positions) and their dominator sets.
type FormedChunk<'a> = (&'a [(usize, usize)], Vec<BatchSets>);

/// The fronts being built, solutions placed one by one in lexicographic order.
struct FrontPlacer {
    fronts: Vec<Vec<usize>>,
    /// Each front's members as a bit set over lexicographic positions.
    members: Vec<Vec<u64>>,
    /// The words of each front's first and latest members: members arrive in increasing
    /// position, so no word outside that span has a bit.
    span: Vec<(usize, usize)>,
    words: usize,
}

impl FrontPlacer {
    fn new(n: usize) -> Self {
        Self {
            fronts: Vec::new(),
            members: Vec::new(),
            span: Vec::new(),
            words: n.div_ceil(WORD),
        }
    }

    /// Places the solutions of `batches` (their dominator sets in `sets`, solution ids by
    /// position in `ids`).
    fn place_chunk(&mut self, batches: &[(usize, usize)], sets: &[BatchSets], ids: &[usize]) {
        for (&(s, e), dom) in batches.iter().zip(sets) {
            for pos in s..e {
                self.place(pos, &dom[pos - s], ids[pos]);
            }
        }
    }

    /// Puts the solution at lexicographic position `pos` (dominator set `d`) into the first
    /// front none of whose members is in `d`: binary search, as in ENS-BS (a dominator in
    /// front k+1 implies one in front k).
    fn place(&mut self, pos: usize, d: &[u64], id: usize) {
        let hits = |k: usize| {
            let (first, latest) = self.span[k];
            let to = (latest + 1).min(d.len());
            let from = first.min(to);
            (*INTERSECTS)(&d[from..to], &self.members[k][from..to])
        };
        let (mut lo, mut hi) = (0, self.fronts.len());
        while lo < hi {
            let mid = (lo + hi) / 2;
            if hits(mid) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let word = pos / WORD;
        if lo == self.fronts.len() {
            self.fronts.push(Vec::new());
            self.members.push(vec![0; self.words]);
            self.span.push((word, word));
        }
        self.span[lo].1 = word;
        self.fronts[lo].push(id);
        self.members[lo][word] |= 1 << (pos % WORD);
    }
}

/// `D(p)` for the lexicographic positions `s..e`: one bit set per position, each as long as
/// needed to cover the positions before its group of identical vectors.
fn batch_dominators(
    s: usize,
    e: usize,
    same_start: &[usize],
    orders: &[(Vec<u32>, Vec<u32>)],
) -> BatchSets {
    // Filled by the first objective's pass: a copy of its prefix cut at same_start[p] (the
    // write-only pass saves one read and write of every set against AND-ing into all ones).
    let mut dom: Vec<Vec<u64>> = vec![Vec::new(); e - s];
    // The prefixes hold every solution, also those at or after e: a set ends in the word of
    // its limit (same_start[p] ≤ p < e), the first pass clears its bits from the limit on,
    // and AND keeps them clear. So the sweep below needs no branch per step (whether q < e
    // is a coin flip in the middle batches).
    let words = same_start.len().div_ceil(WORD);
    let mut prefix = vec![0u64; words];
    let mut batch: Vec<(u32, usize)> = Vec::with_capacity(e - s);
    for (k, (order, end)) in orders.iter().enumerate() {
        prefix.iter_mut().for_each(|w| *w = 0);
        batch.clear();
        batch.extend((s..e).filter(|&p| same_start[p] > 0).map(|p| (end[p], p)));
        batch.sort_unstable();
        let mut t = 0usize;
        for &(end_p, p) in &batch {
            // Grow the prefix of objective k's order to its position end[p].
            // (The batch is in increasing end rank, so t never passes end_p + 1.)
            let to = end_p as usize + 1;
            for &q in &order[t..to] {
                prefix[q as usize / WORD] |= 1 << (q as usize % WORD);
            }
            t = to;
            let d = &mut dom[p - s];
            if k == 0 {
                // Bits below same_start[p]: full words, then a partial one.
                let limit = same_start[p];
                d.extend_from_slice(&prefix[..limit.div_ceil(WORD)]);
                if !limit.is_multiple_of(WORD) {
                    *d.last_mut().expect("limit > 0") &= (1u64 << (limit % WORD)) - 1;
                }
            } else {
                (*AND_INTO)(d, &prefix);
            }
        }
    }
    dom
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::pareto::non_dominated_sort;
    use proptest::prelude::*;

    fn ev(obj: Vec<f64>, violation: f64) -> Evaluation {
        Evaluation {
            objectives: obj,
            violation,
        }
    }

    /// Both sorts give every member the same rank.
    fn same_ranks(pop: &[Evaluation]) -> Result<(), TestCaseError> {
        let fast = sort_fronts(pop);
        let oracle = non_dominated_sort(pop);
        prop_assert_eq!(fast.len(), oracle.len());
        prop_assert_eq!(ranks(&fast, pop.len()), ranks(&oracle, pop.len()));
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// Coarse integer objectives give many ties and duplicate vectors; violation 0 on
        /// about half, with repeated violation values among the rest.
        #[test]
        fn agrees_with_the_pairwise_sort(
            m in 2usize..=8,
            rows in proptest::collection::vec((proptest::collection::vec(0u8..5, 8), 0u8..6), 1..120),
        ) {
            let pop: Vec<Evaluation> = rows
                .iter()
                .map(|(o, v)| {
                    let violation = if *v < 3 { 0.0 } else { (*v - 2) as f64 * 0.5 };
                    ev(o[..m].iter().map(|&x| x as f64).collect(), violation)
                })
                .collect();
            same_ranks(&pop)?;
        }

        #[test]
        fn agrees_on_continuous_points(
            m in 2usize..=8,
            rows in proptest::collection::vec(proptest::collection::vec(-1.0f64..1.0, 8), 1..200),
        ) {
            let pop: Vec<Evaluation> = rows.iter().map(|o| ev(o[..m].to_vec(), 0.0)).collect();
            same_ranks(&pop)?;
        }
    }

    /// Populations larger than a batch of dominator sets, with ties and duplicates.
    #[test]
    fn agrees_across_batches() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (n, m, levels) in [(3000, 3, 12u32), (2500, 5, 4), (1200, 7, 1000)] {
            let pop: Vec<Evaluation> = (0..n)
                .map(|_| {
                    let o = (0..m).map(|_| rng.random_range(0..levels) as f64).collect();
                    let v = if rng.random_bool(0.8) {
                        0.0
                    } else {
                        rng.random_range(1..4) as f64
                    };
                    ev(o, v)
                })
                .collect();
            assert!(n > batch_size(n));
            same_ranks(&pop).unwrap();
        }
    }

    #[test]
    fn infinite_violations_share_the_last_front() {
        let pop = vec![
            ev(vec![1.0, 1.0], f64::INFINITY),
            ev(vec![0.0, 0.0], 0.5),
            ev(vec![2.0, 2.0], f64::INFINITY),
            ev(vec![5.0, 5.0], 0.0),
        ];
        assert_eq!(sort_fronts(&pop), vec![vec![3], vec![1], vec![0, 2]]);
    }
}
