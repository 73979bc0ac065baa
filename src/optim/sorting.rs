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
//!   search as in ENS-BS (Zhang, Tian, Cheng & Jin 2015). Solutions are placed a batch at a
//!   time. Each earlier solution finds the batch members it dominates as one bit mask, the
//!   AND of one precomputed mask per objective picked by its rank in that objective, and
//!   each front ORs its members' masks into one (in parallel over pieces of the fronts); a
//!   member then joins the first front whose mask lacks it. O(M·N²/64) word operations
//!   whatever the front structure, over tables of a few MB that are read again for every
//!   solution. A front's members are kept in Z-order, so that each run of 8 (and of 64) lies
//!   close together, and a run is skipped when its least ranks, a point no worse than any of
//!   its members, dominate nothing that the front's mask lacks: the fronts stay exact, and on
//!   an optimiser's populations most runs are skipped. ENS's member-by-member test degrades to O(M·N²) comparisons when a few fronts
//!   hold everything, which is what random many-objective populations look like (40 000
//!   points in 7 objectives make 9 fronts).
//! - Identical objective vectors never dominate each other and so share a front.

use super::Evaluation;
use std::cmp::Ordering;

/// The fronts of `pop` under constraint-domination, best first, as indices into `pop`, each
/// front in ascending index order: the first fronts until they hold at least `keep`
/// solutions (every front when `keep` ≥ `pop.len()`). A survival selection of `keep` needs
/// no more, and the sort skips work for the fronts after them.
pub fn sort_fronts(pop: &[Evaluation], keep: usize) -> Vec<Vec<usize>> {
    let (feasible, infeasible): (Vec<usize>, Vec<usize>) =
        (0..pop.len()).partition(|&i| pop[i].is_feasible());
    let mut fronts = objective_fronts(pop, feasible, keep);
    let held: usize = fronts.iter().map(Vec::len).sum();
    fronts.extend(first_fronts(
        violation_fronts(pop, infeasible),
        keep.saturating_sub(held),
    ));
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

/// The first of `fronts` until they hold at least `keep` solutions.
fn first_fronts(mut fronts: Vec<Vec<usize>>, keep: usize) -> Vec<Vec<usize>> {
    let mut held = 0;
    let wanted = fronts
        .iter()
        .take_while(|f| {
            let before = held;
            held += f.len();
            before < keep
        })
        .count();
    fronts.truncate(wanted);
    fronts
}

/// Non-dominated fronts of `idx` by plain Pareto dominance of the objectives, best first:
/// the first fronts until they hold at least `keep` solutions (as [`sort_fronts`]).
pub fn objective_fronts(pop: &[Evaluation], idx: Vec<usize>, keep: usize) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    if idx.is_empty() {
        return Vec::new();
    }
    let m = pop[idx[0]].objectives.len();
    // The objectives copied once into one contiguous matrix (-0.0 made 0.0, as `<=` in
    // dominance has it): every later pass reads rows in order instead of chasing each
    // solution's own allocation, a cache miss per comparison at 10⁵ solutions.
    let flat = matrix_by_rows(idx.len(), m, |t, row| {
        for (x, &v) in row.iter_mut().zip(&pop[idx[t]].objectives) {
            *x = v + 0.0;
        }
    });
    let row = |r: u32| &flat[r as usize * m..(r as usize + 1) * m];
    // Lexicographic order, stable (identical vectors keep their order in `idx`): sorted by
    // the first objective's bits and the row index, then runs with equal first objectives by
    // the rest (rare in continuous objectives). With a comparison sort over whole rows, the
    // copy and the sort of a real 200 000-candidate generation took 66 ms; now 17–36 ms.
    let mut keyed: Vec<(u64, u32)> = (0..idx.len())
        .map(|r| (total_order_key(flat[r * m]), r as u32))
        .collect();
    keyed.par_sort_unstable();
    let mut perm: Vec<u32> = keyed.iter().map(|&(_, r)| r).collect();
    let mut t = 0;
    while t < keyed.len() {
        let run = keyed[t..]
            .iter()
            .take_while(|&&(k, _)| k == keyed[t].0)
            .count();
        if run > 1 {
            perm[t..t + run].sort_by(|&a, &b| lexicographic(&row(a)[1..], &row(b)[1..]));
        }
        t += run;
    }
    let sorted = matrix_by_rows(perm.len(), m, |t, out| out.copy_from_slice(row(perm[t])));
    let ids: Vec<usize> = perm.iter().map(|&r| idx[r as usize]).collect();
    if m <= 2 {
        first_fronts(sweep_2d(&sorted, m, &ids), keep)
    } else {
        first_fronts(bitset_fronts(&sorted, m, &ids, keep), keep)
    }
}

/// An `n × m` row-major matrix whose row t is written by `fill(t, row)`, on the thread pool
/// in blocks of rows. Allocated at its size at once: collected through an iterator of unknown
/// length, a 200 000 × 7 matrix grew by doubling and took twice as long.
fn matrix_by_rows(n: usize, m: usize, fill: impl Fn(usize, &mut [f64]) + Sync) -> Vec<f64> {
    use rayon::prelude::*;
    const ROWS: usize = 4096;
    let mut out = vec![0.0; n * m];
    if m > 0 {
        out.par_chunks_mut(m * ROWS)
            .enumerate()
            .for_each(|(block, rows)| {
                for (t, row) in rows.chunks_exact_mut(m).enumerate() {
                    fill(block * ROWS + t, row);
                }
            });
    }
    out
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
pub(super) fn total_order_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// Bits per word of a [`Mask`].
const WORD: usize = 64;

/// Words of a batch's masks: solutions per batch = 64·WIDE = 2 048, four AVX-512 registers.
/// The pass over the earlier solutions costs a few scalar operations per (earlier solution,
/// batch, objective) and B/512 vector ANDs, so wider batches pay until the tables outgrow
/// the cache: they hold (M − 1)·(B + 1) masks (3 MB at M = 7) and (M − 1)·N/64 rank cells
/// (300 KB at N = 200 000). Measured on 200 000 candidates in 7 objectives with 49 fronts
/// (session 8, the pass over earlier solutions alone): B = 512 0.26–0.27 s, 1 024
/// 0.21–0.22 s, 2 048 0.15–0.17 s, 4 096 0.21–0.22 s (and its in-batch placement 0.10 s
/// against 0.05 s).
const WIDE: usize = 32;

/// Words of the masks for populations of at most 64·NARROW = 512, sorted as one batch:
/// smaller tables to build and clear, which a small population's many sorts (one a
/// generation) would otherwise spend their time on.
const NARROW: usize = 8;

/// One bit per member of a batch (bit i: the batch's i-th solution in lexicographic order).
///
/// Aligned to a cache line: in a plain `[u64; W]` (8-byte aligned) every 64-byte load of a
/// mask straddled two lines.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Mask<const W: usize>([u64; W]);

impl<const W: usize> Mask<W> {
    const EMPTY: Self = Self([0; W]);
    const FULL: Self = Self([!0; W]);
}

impl<const W: usize> std::ops::Deref for Mask<W> {
    type Target = [u64; W];
    fn deref(&self) -> &[u64; W] {
        &self.0
    }
}

impl<const W: usize> std::ops::DerefMut for Mask<W> {
    fn deref_mut(&mut self) -> &mut [u64; W] {
        &mut self.0
    }
}

impl<'a, const W: usize> IntoIterator for &'a Mask<W> {
    type Item = &'a u64;
    type IntoIter = std::slice::Iter<'a, u64>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

/// 64 consecutive ranks of one objective's order: which of them are end ranks of a batch's
/// members, and where in [`BatchTables::sets`] the set for the lowest of them lies.
#[derive(Clone, Copy, Default)]
struct Cell {
    ends: u64,
    first_set: u32,
}

/// What a batch needs so that each earlier solution finds the members it dominates in one
/// pass over its ranks. For objective k ≥ 1, set c of k's `sets_per` holds the members whose
/// end rank is at least the batch's c-th distinct end rank (the set after the last is
/// empty). So the members p with rank_k(q) ≤ end_k(p) (q no worse than p in objective k)
/// are set c with c the number of distinct end ranks below rank_k(q), which the cell of
/// rank_k(q) gives in one popcount.
struct BatchTables<const W: usize> {
    objectives: usize,
    cells_per: usize,
    /// `objectives × cells_per`, objective by objective.
    cells: Vec<Cell>,
    /// `objectives × sets_per`, objective by objective.
    sets: Vec<Mask<W>>,
    /// One more than the largest batch.
    sets_per: usize,
    /// Scratch per objective: (end rank, member) pairs in end order.
    by_end: Vec<Vec<(u32, u16)>>,
}

impl<const W: usize> BatchTables<W> {
    /// Tables for batches of at most `batch` of `n` positions.
    fn new(objectives: usize, n: usize, batch: usize) -> Self {
        let cells_per = n.div_ceil(WORD);
        Self {
            objectives,
            cells_per,
            cells: vec![Cell::default(); objectives * cells_per],
            sets: vec![Mask::EMPTY; objectives * (batch + 1)],
            sets_per: batch + 1,
            by_end: vec![Vec::new(); objectives],
        }
    }

    /// Rebuilds the tables for the batch of positions `s..e`, from every position's end
    /// ranks `ends` (`objectives` per position).
    fn fill(&mut self, s: usize, e: usize, ends: &[u32]) {
        use rayon::prelude::*;
        let (j, sets_per) = (self.objectives, self.sets_per);
        self.cells
            .par_chunks_mut(self.cells_per)
            .zip(self.sets.par_chunks_mut(sets_per))
            .zip(&mut self.by_end)
            .enumerate()
            .for_each(|(k, ((cells, sets), by_end))| {
                by_end.clear();
                by_end.extend((s..e).map(|p| (ends[p * j + k], (p - s) as u16)));
                by_end.sort_unstable();
                cells.fill(Cell::default());
                let mut distinct = 0;
                for (i, &(end, _)) in by_end.iter().enumerate() {
                    if i == 0 || by_end[i - 1].0 != end {
                        cells[end as usize / WORD].ends |= 1 << (end as usize % WORD);
                        distinct += 1;
                    }
                }
                let mut first_set = (k * sets_per) as u32;
                for cell in cells.iter_mut() {
                    cell.first_set = first_set;
                    first_set += cell.ends.count_ones();
                }
                // From the highest end rank down, each set adds the members of one end rank.
                sets[distinct] = Mask::EMPTY;
                let mut acc = Mask::EMPTY;
                let mut c = distinct;
                for (i, &(end, member)) in by_end.iter().enumerate().rev() {
                    acc[member as usize / WORD] |= 1 << (member as usize % WORD);
                    if i == 0 || by_end[i - 1].0 != end {
                        c -= 1;
                        sets[c] = acc;
                    }
                }
            });
    }

    /// The members that a solution with ranks `ranks` (objectives 1, 2, …) is no worse than
    /// in every objective k ≥ 1.
    #[inline(always)]
    fn covered(&self, ranks: &[u32]) -> Mask<W> {
        let mut m = Mask::FULL;
        for (k, &r) in ranks.iter().enumerate() {
            let r = r as usize;
            let cell = self.cells[k * self.cells_per + r / WORD];
            let below = (cell.ends & ((1u64 << (r % WORD)) - 1)).count_ones();
            let set = &self.sets[(cell.first_set + below) as usize];
            for (x, y) in m.iter_mut().zip(set) {
                *x &= *y;
            }
        }
        m
    }
}

/// Solutions of a front under one bound of the credit pass, and bounds under one bound of
/// the level above.
const CLUSTER: usize = 8;

/// Whether the members that a solution with ranks `low` is no worse than include any not in
/// `acc`.
#[inline(always)]
fn adds_to<const W: usize>(tables: &BatchTables<W>, low: &[u32], acc: &Mask<W>) -> bool {
    let bound = tables.covered(low);
    let mut new = 0u64;
    for (b, a) in bound.iter().zip(acc) {
        new |= b & !a;
    }
    new != 0
}

/// Adds to `acc` the members that the solutions with ranks `ranks` (`objectives` each) are no
/// worse than in every objective k ≥ 1.
#[inline(always)]
fn credit_all<const W: usize>(tables: &BatchTables<W>, ranks: &[u32], acc: &mut Mask<W>) {
    for r in ranks.chunks_exact(tables.objectives) {
        let m = tables.covered(r);
        for (x, y) in acc.iter_mut().zip(&m) {
            *x |= y;
        }
    }
}

/// The members that any of the solutions with ranks `ranks` (`objectives` each, consecutive
/// solutions of one front's [`Creditors`]) dominates.
///
/// With `bounds` (the least ranks of each [`CLUSTER`] and each `CLUSTER`² of those solutions,
/// from the first on), a group is tested first through its least ranks, a point no worse
/// than each of its solutions: the members that point is no worse than include every member
/// the group dominates, so when they are all in the credit already, the group adds nothing
/// and its solutions are not looked up. In [`z_key`] order a group's solutions lie close in
/// every objective, so the bound is tight, and once a front's first groups have formed most
/// of its credit the rest are mostly skipped: on `optimize`'s real generations (pop 100 000)
/// 78 % of the ordered solutions are.
#[inline(always)]
fn front_credit_generic<const W: usize>(
    tables: &BatchTables<W>,
    ranks: &[u32],
    bounds: [&[u32]; 2],
) -> Mask<W> {
    let j = tables.objectives;
    let mut acc = Mask::EMPTY;
    if bounds[0].is_empty() {
        credit_all(tables, ranks, &mut acc);
        return acc;
    }
    let groups = ranks
        .chunks(j * CLUSTER * CLUSTER)
        .zip(bounds[1].chunks_exact(j));
    for (g, (group, low)) in groups.enumerate() {
        if !adds_to(tables, low, &acc) {
            continue;
        }
        let cluster_bounds = bounds[0][g * CLUSTER * j..].chunks_exact(j);
        for (cluster, low) in group.chunks(j * CLUSTER).zip(cluster_bounds) {
            if adds_to(tables, low, &acc) {
                credit_all(tables, cluster, &mut acc);
            }
        }
    }
    acc
}

/// The position of a solution with ranks `r` (`j` ≤ 16 of them, each below `n`) along a Z-order
/// (Morton) curve: the ranks scaled to `64 / j` bits each, their bits interleaved from the
/// highest. Solutions close on the curve are mostly close in every objective, so a run of them
/// sorted by key has tight least ranks; and keys, unlike a k-d tree, let newly placed
/// solutions be merged into an ordered front in one linear pass.
fn z_key(r: &[u32], n: usize) -> u64 {
    let bits = 64 / r.len() as u32;
    let mut key = 0u64;
    let mut scaled = [0u64; 16];
    for (q, &x) in scaled.iter_mut().zip(r) {
        *q = (x as u64 * (1u64 << bits)) / n as u64;
    }
    for b in (0..bits).rev() {
        for &q in &scaled[..r.len()] {
            key = (key << 1) | ((q >> b) & 1);
        }
    }
    key
}

/// The least ranks of each `size` consecutive solutions of `ranks` (`j` each), from the first.
fn least_ranks(ranks: &[u32], j: usize, size: usize) -> Vec<u32> {
    let mut out = Vec::with_capacity((ranks.len() / j).div_ceil(size) * j);
    for group in ranks.chunks(j * size) {
        let start = out.len();
        out.extend_from_slice(&group[..j]);
        for r in group[j..].chunks_exact(j) {
            for (l, &x) in out[start..].iter_mut().zip(r) {
                *l = (*l).min(x);
            }
        }
    }
    out
}

/// One front's solutions as the credit pass reads them.
#[derive(Default)]
struct Creditors {
    /// [`Sorted::ranks`] of each solution placed while the front was not after the last wanted
    /// one (a front after it never credits again): the first [`Self::ordered`] by [`z_key`],
    /// the rest in placement order.
    ranks: Vec<u32>,
    /// The [`z_key`] of each ordered solution.
    keys: Vec<u64>,
    /// The least ranks of each [`CLUSTER`] and each `CLUSTER`² of the ordered solutions.
    bounds: [Vec<u32>; 2],
}

impl Creditors {
    /// How many of the solutions, from the first, are in [`z_key`] order.
    fn ordered(&self) -> usize {
        self.keys.len()
    }

    /// Merges the solutions placed since the last ordering into the ordered ones, by
    /// [`z_key`] (ranks below `n`), once they are a quarter as many (and at least a
    /// cluster): at most a fifth of the front is credited in placement order, and the merges
    /// move each solution about five times in a sort. (At an eighth the credit pass was no
    /// faster and the merges dearer.) More than 16 objectives after the first leave too few
    /// bits a key, and the front is credited in placement order, unbounded.
    fn order_if_grown(&mut self, j: usize, n: usize) {
        let (len, ordered) = (self.ranks.len() / j, self.ordered());
        if j > 16 || len - ordered < (ordered / 4).max(CLUSTER) {
            return;
        }
        let mut fresh: Vec<(u64, u32)> = (ordered..len)
            .map(|t| (z_key(&self.ranks[t * j..(t + 1) * j], n), t as u32))
            .collect();
        fresh.sort_unstable();
        let mut ranks = Vec::with_capacity(self.ranks.len());
        let mut keys = Vec::with_capacity(len);
        let (mut a, mut f) = (0, 0);
        while a < ordered || f < fresh.len() {
            let (key, t) = if f == fresh.len() || (a < ordered && self.keys[a] <= fresh[f].0) {
                a += 1;
                (self.keys[a - 1], a - 1)
            } else {
                f += 1;
                (fresh[f - 1].0, fresh[f - 1].1 as usize)
            };
            keys.push(key);
            ranks.extend_from_slice(&self.ranks[t * j..(t + 1) * j]);
        }
        self.ranks = ranks;
        self.keys = keys;
        self.bounds[0] = least_ranks(&self.ranks, j, CLUSTER);
        // A group's least ranks are the least of its clusters'.
        self.bounds[1] = least_ranks(&self.bounds[0], j, CLUSTER);
    }
}

/// The sort's inputs by lexicographic position.
struct Sorted<'a> {
    /// `objectives` ranks per position (objectives 1, 2, …).
    ranks: &'a [u32],
    /// `objectives` end ranks per position.
    ends: &'a [u32],
    /// First position of each position's group of identical vectors.
    same_start: &'a [usize],
    /// The solution at each position.
    ids: &'a [usize],
    objectives: usize,
}

/// The fronts so far, and what the credit pass reads of each: its members' ranks.
///
/// Once the first k+1 fronts hold `keep` solutions, nothing after front k is wanted, and
/// fronts only grow, so the sort treats every later front as one: solutions of later fronts
/// credit nothing, and a solution that front k dominates joins front k+1 whatever its true
/// front (whoever dominates it, a dominator in front k+1 or later implies one in front k).
/// Fronts 0..=k stay exact, since their members' dominators all lie in earlier fronts; the
/// fronts after k may not be, and are not returned.
struct Placed {
    fronts: Vec<Vec<usize>>,
    keep: usize,
    /// The front of every position placed so far.
    front_of: Vec<u32>,
    /// Each front's solutions, as the credit pass reads them.
    creditors: Vec<Creditors>,
}

impl Placed {
    /// The last front wanted so far: the first k whose fronts 0..=k hold `keep` solutions
    /// (`u32::MAX` while the fronts hold fewer).
    fn last_wanted(&self) -> u32 {
        let mut held = 0;
        for (k, front) in self.fronts.iter().enumerate() {
            held += front.len();
            if held >= self.keep {
                return k as u32;
            }
        }
        u32::MAX
    }
}

/// `out[i]` = the members that the solution at position `qs.start + i` is no worse than in
/// every objective k ≥ 1 ([`BatchTables::covered`]).
#[inline(always)]
fn covering_generic<const W: usize>(
    tables: &BatchTables<W>,
    ranks: &[u32],
    qs: std::ops::Range<usize>,
    out: &mut [Mask<W>],
) {
    let j = tables.objectives;
    for (q, m) in qs.zip(out) {
        *m = tables.covered(&ranks[q * j..(q + 1) * j]);
    }
}

/// Places the members of `batch` in order, a group of identical vectors at a time: each joins
/// the first front whose credit lacks it (binary search, as in ENS-BS: a dominator in front
/// k+1 implies one in front k), and adds the later members it dominates (from `own`, each
/// member's [`covering_generic`]) to that front's credit. `credit[k]` holds, on entry, the
/// members that front k's earlier solutions dominate. The masks are formed beforehand, in
/// parallel: formed here, their loads from the tables waited behind each binary search's
/// mispredicted branches.
#[inline(always)]
fn place_generic<const W: usize>(
    own: &[Mask<W>],
    sorted: &Sorted<'_>,
    batch: std::ops::Range<usize>,
    credit: &mut Vec<Mask<W>>,
    placed: &mut Placed,
) {
    let (s, len) = (batch.start, batch.len());
    // Fronts after the last wanted one are searched as one, front last_wanted + 1 (see
    // `Placed`).
    let searched = placed.last_wanted().saturating_add(1) as usize;
    let mut i = 0;
    while i < len {
        let group = sorted.same_start[s + i];
        let group_end = (i + 1..len)
            .find(|&t| sorted.same_start[s + t] != group)
            .unwrap_or(len);
        for member in i..group_end {
            let dominated = |k: usize| credit[k][member / WORD] >> (member % WORD) & 1 == 1;
            let (mut lo, mut hi) = (0, placed.fronts.len().min(searched));
            if group < s {
                // Identical to solutions before the batch, whose front it shares. (The credit
                // of those twins holds it, as no worse in every objective, but they do not
                // dominate it.) A twin placed after the last wanted front joins the fronts
                // searched as one.
                lo = (placed.front_of[group] as usize).min(hi);
            } else {
                while lo < hi {
                    let mid = (lo + hi) / 2;
                    if dominated(mid) {
                        lo = mid + 1;
                    } else {
                        hi = mid;
                    }
                }
            }
            if lo == placed.fronts.len() {
                placed.fronts.push(Vec::new());
                placed.creditors.push(Creditors::default());
                credit.push(Mask::EMPTY);
            }
            let pos = s + member;
            placed.fronts[lo].push(sorted.ids[pos]);
            placed.front_of[pos] = lo as u32;
            // A front after the last wanted one never credits again (that front only moves
            // earlier), so its members' ranks are not kept.
            if lo < searched {
                let j = sorted.objectives;
                placed.creditors[lo]
                    .ranks
                    .extend_from_slice(&sorted.ranks[pos * j..(pos + 1) * j]);
            }
            // The later members (after the group) that this one dominates.
            let first_word = group_end / WORD;
            if let Some(x) = credit[lo].get_mut(first_word) {
                *x |= own[member][first_word] & (!0u64 << (group_end % WORD));
            }
            for w in first_word + 1..W {
                credit[lo][w] |= own[member][w];
            }
        }
        i = group_end;
    }
}

widest_build! {
    /// [`front_credit_generic`] in the widest vector build: the loop the sort spends its
    /// time in.
    static FRONT_CREDIT: fn(
        tables: &BatchTables<WIDE>,
        ranks: &[u32],
        bounds: [&[u32]; 2]
    ) -> Mask<WIDE> = front_credit_generic::<WIDE>;
}

widest_build! {
    /// [`covering_generic`] in the widest vector build.
    static COVERING: fn(
        tables: &BatchTables<WIDE>,
        ranks: &[u32],
        qs: std::ops::Range<usize>,
        out: &mut [Mask<WIDE>]
    ) = covering_generic::<WIDE>;
}

widest_build! {
    /// [`place_generic`] in the widest vector build.
    static PLACE: fn(
        own: &[Mask<WIDE>],
        sorted: &Sorted<'_>,
        batch: std::ops::Range<usize>,
        credit: &mut Vec<Mask<WIDE>>,
        placed: &mut Placed
    ) = place_generic::<WIDE>;
}

/// Word-parallel sort for three or more objectives, rows of `obj` in lexicographic order
/// (solution `ids[pos]` at position pos), so that only earlier positions can dominate a
/// solution. q dominates p (q before p, not identical) iff rank_k(q) ≤ end_k(p) for every
/// objective k ≥ 1, where rank_k is the position in objective k's order and end_k the last
/// position of an equal value.
///
/// Solutions are placed a batch at a time. For a batch, each earlier solution q yields the
/// members it dominates as one mask: the AND of one precomputed set per objective, picked by
/// rank_k(q) (see [`BatchTables`]). The masks of a front's members are ORed into the
/// front's mask in registers, in parallel over pieces of the fronts, skipping the groups of
/// members close together whose least ranks show that they add nothing
/// ([`front_credit_generic`], [`Creditors`]).
/// Then, in order, each member joins the first front whose mask lacks it and adds the later
/// members it dominates to that front's mask ([`place_generic`]). O(M·N²/64) word
/// operations, O(N·M) memory; identical vectors share a front.
fn bitset_fronts(obj: &[f64], m: usize, ids: &[usize], keep: usize) -> Vec<Vec<usize>> {
    let n = ids.len();
    let j = m - 1;
    let row = |pos: usize| &obj[pos * m..(pos + 1) * m];
    // First lexicographic position of each solution's group of identical vectors.
    let mut same_start = vec![0usize; n];
    for pos in 1..n {
        let same = row(pos) == row(pos - 1);
        same_start[pos] = if same { same_start[pos - 1] } else { pos };
    }
    let (ranks, ends) = objective_ranks(obj, m);
    let sorted = Sorted {
        ranks: &ranks,
        ends: &ends,
        same_start: &same_start,
        ids,
        objectives: j,
    };
    if n <= NARROW * WORD {
        batched_fronts::<NARROW>(
            &sorted,
            keep,
            front_credit_generic,
            covering_generic,
            place_generic,
        )
    } else {
        batched_fronts::<WIDE>(&sorted, keep, *FRONT_CREDIT, *COVERING, *PLACE)
    }
}

/// rank_k and end_k ([`bitset_fronts`]) of every position of `obj` (rows of `m` objectives)
/// for objectives k = 1…m−1, interleaved so that a position's m−1 ranks are adjacent: the
/// ranks, then the end ranks.
fn objective_ranks(obj: &[f64], m: usize) -> (Vec<u32>, Vec<u32>) {
    use rayon::prelude::*;
    let n = obj.len() / m;
    let j = m - 1;
    let per_objective: Vec<(Vec<u32>, Vec<u32>)> = (1..m)
        .into_par_iter()
        .map(|k| {
            let mut keyed: Vec<(u64, u32)> = (0..n)
                .map(|pos| (total_order_key(obj[pos * m + k]), pos as u32))
                .collect();
            keyed.sort_unstable();
            let (mut rank, mut end) = (vec![0u32; n], vec![0u32; n]);
            let mut t = n;
            while t > 0 {
                let last = t - 1;
                let mut first = last;
                while first > 0 && keyed[first - 1].0 == keyed[last].0 {
                    first -= 1;
                }
                for (r, &(_, p)) in keyed[first..=last].iter().enumerate() {
                    rank[p as usize] = (first + r) as u32;
                    end[p as usize] = last as u32;
                }
                t = first;
            }
            (rank, end)
        })
        .collect();
    let (mut ranks, mut ends) = (vec![0u32; n * j], vec![0u32; n * j]);
    for (k, (rank, end)) in per_objective.iter().enumerate() {
        for pos in 0..n {
            ranks[pos * j + k] = rank[pos];
            ends[pos * j + k] = end[pos];
        }
    }
    drop(per_objective);
    (ranks, ends)
}

/// [`front_credit_generic`]'s signature.
type FrontCreditFn<const W: usize> = fn(&BatchTables<W>, &[u32], [&[u32]; 2]) -> Mask<W>;

/// [`covering_generic`]'s signature.
type CoveringFn<const W: usize> =
    fn(&BatchTables<W>, &[u32], std::ops::Range<usize>, &mut [Mask<W>]);

/// [`place_generic`]'s signature.
type PlaceFn<const W: usize> =
    fn(&[Mask<W>], &Sorted<'_>, std::ops::Range<usize>, &mut Vec<Mask<W>>, &mut Placed);

/// Consecutive members of one front, whose credit one task of the credit pass forms.
struct Piece {
    front: usize,
    /// Indices of solutions in the front's [`Creditors`]: within its ordered ones, from a
    /// multiple of `CLUSTER`², or within the rest.
    members: std::ops::Range<usize>,
}

/// The batches of [`bitset_fronts`], 64·W solutions each, with these builds of its three
/// loops.
fn batched_fronts<const W: usize>(
    sorted: &Sorted<'_>,
    keep: usize,
    front_credit: FrontCreditFn<W>,
    covering: CoveringFn<W>,
    place: PlaceFn<W>,
) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    let (n, j, batch) = (sorted.ids.len(), sorted.objectives, W * WORD);
    let threads = rayon::current_num_threads().max(1);
    let batches: Vec<(usize, usize)> = (0..n)
        .step_by(batch)
        .map(|s| (s, (s + batch).min(n)))
        .collect();
    // Two sets of tables: the next batch's are built while this batch's members are placed.
    let largest = batch.min(n);
    let mut tables = [
        BatchTables::<W>::new(j, n, largest),
        BatchTables::<W>::new(j, n, if n > batch { largest } else { 0 }),
    ];
    tables[0].fill(batches[0].0, batches[0].1, sorted.ends);
    let mut placed = Placed {
        fronts: Vec::new(),
        keep,
        front_of: vec![0; n],
        creditors: Vec::new(),
    };
    for (b, &(s, e)) in batches.iter().enumerate() {
        let [even, odd] = &mut tables;
        let (current, next) = if b % 2 == 0 {
            (&*even, odd)
        } else {
            (&*odd, even)
        };
        // Every placed solution's credit, front by front, in parallel over pieces of the
        // fronts (whole clusters each). Solutions after the last wanted front credit nothing
        // (see `Placed`).
        let piece = s
            .div_ceil(4 * threads)
            .max(4096)
            .next_multiple_of(CLUSTER * CLUSTER);
        let fronts = placed.fronts.len();
        let wanted = fronts.min(placed.last_wanted().saturating_add(1) as usize);
        let mut pieces: Vec<Piece> = Vec::new();
        for (front, c) in placed.creditors[..wanted].iter().enumerate() {
            let len = c.ranks.len() / j;
            for part in [0..c.ordered(), c.ordered()..len] {
                for from in part.clone().step_by(piece) {
                    pieces.push(Piece {
                        front,
                        members: from..(from + piece).min(part.end),
                    });
                }
            }
        }
        let placed_now = &placed;
        let credit_of = |p: &Piece| {
            let c = &placed_now.creditors[p.front];
            let ranks = &c.ranks[p.members.start * j..p.members.end * j];
            let bounds = if p.members.end <= c.ordered() {
                let (a, b) = (p.members.start / CLUSTER, p.members.start / CLUSTER.pow(2));
                [&c.bounds[0][a * j..], &c.bounds[1][b * j..]]
            } else {
                [&[][..], &[][..]]
            };
            (p.front, front_credit(current, ranks, bounds))
        };
        // And, alongside, the members each member dominates, for the serial placement.
        let mut own = vec![Mask::EMPTY; e - s];
        let (mut credit, ()) = rayon::join(
            || {
                let parts: Vec<(usize, Mask<W>)> = pieces.par_iter().map(credit_of).collect();
                let mut credit = vec![Mask::EMPTY; fronts];
                for (f, m) in parts {
                    for (p, q) in credit[f].iter_mut().zip(&m) {
                        *p |= q;
                    }
                }
                credit
            },
            || {
                own.par_chunks_mut(256).enumerate().for_each(|(c, out)| {
                    let from = s + c * 256;
                    covering(current, sorted.ranks, from..from + out.len(), out);
                })
            },
        );
        rayon::join(
            || {
                place(&own, sorted, s..e, &mut credit, &mut placed);
                if b + 1 < batches.len() {
                    placed
                        .creditors
                        .par_iter_mut()
                        .for_each(|c| c.order_if_grown(j, n));
                }
            },
            || {
                if let Some(&(s, e)) = batches.get(b + 1) {
                    next.fill(s, e, sorted.ends);
                }
            },
        );
    }
    placed.fronts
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

    /// Both sorts give every member the same rank; asked for the fronts that hold `keep`
    /// (here a third and a half of the population, and 1), the sort returns exactly the
    /// oracle's first fronts that do.
    fn same_ranks(pop: &[Evaluation]) -> Result<(), TestCaseError> {
        let fast = sort_fronts(pop, pop.len());
        let oracle = non_dominated_sort(pop);
        prop_assert_eq!(fast.len(), oracle.len());
        prop_assert_eq!(ranks(&fast, pop.len()), ranks(&oracle, pop.len()));
        for keep in [1, pop.len() / 3, pop.len() / 2] {
            let mut wanted = first_fronts(oracle.clone(), keep);
            for f in &mut wanted {
                f.sort_unstable();
            }
            prop_assert_eq!(sort_fronts(pop, keep), wanted, "keep {}", keep);
        }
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
        // Two levels in three objectives: groups of hundreds of identical vectors, which span
        // batch boundaries.
        for (n, m, levels) in [
            (5000, 3, 12u32),
            (4500, 5, 4),
            (2500, 7, 1000),
            (5000, 3, 2),
        ] {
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
            assert!(n > WIDE * WORD);
            same_ranks(&pop).unwrap();
        }
        // Many fronts (objectives that move together), so that the fronts wanted fill up
        // while later batches are still to come and the sort stops crediting later fronts.
        let pop: Vec<Evaluation> = (0..12000)
            .map(|_| {
                let t: f64 = rng.random();
                ev((0..4).map(|_| t + 0.2 * rng.random::<f64>()).collect(), 0.0)
            })
            .collect();
        let fronts = non_dominated_sort(&pop).len();
        assert!(fronts > 20, "{fronts} fronts");
        same_ranks(&pop).unwrap();
        // A first front of 5 000 that the credit pass splits into pieces, each of whose members
        // alone dominates one solution of a later batch: (t, u, 1 − u) and its shadow
        // (t + 2, u, 1 − u). A member whose credit were lost would leave its shadow in front 0.
        let front: Vec<[f64; 2]> = (0..5000).map(|_| [rng.random(), rng.random()]).collect();
        let pop: Vec<Evaluation> = front
            .iter()
            .flat_map(|&[t, u]| [[t, u, 1.0 - u], [t + 2.0, u, 1.0 - u]])
            .map(|o| ev(o.to_vec(), 0.0))
            .collect();
        let oracle = non_dominated_sort(&pop);
        assert_eq!((oracle.len(), oracle[0].len()), (2, 5000));
        same_ranks(&pop).unwrap();
    }

    /// The credit pass with its bounds (a front in Z-order and its unordered rest) credits
    /// exactly the members that some solution of the front is no worse than, by a direct
    /// test of ranks against end ranks. Half of the batch are shadows of front members (the
    /// member a little worse in every objective), each dominated by its own member and few
    /// others, so that a group skipped wrongly would lose a shadow; the rest are good enough
    /// in objectives 2… to be dominated rarely.
    #[test]
    fn bounded_credit_is_the_direct_credit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for m in [3, 5, 7] {
            let front: Vec<Vec<f64>> = (0..1000)
                .map(|_| {
                    (0..m)
                        .map(|k| rng.random::<f64>() * if k == 0 { 0.5 } else { 1.0 })
                        .collect()
                })
                .collect();
            let shadows = front[..256].iter().map(|p| {
                let mut q: Vec<f64> = p.iter().map(|x| x + 1e-6).collect();
                q[0] += 1.0;
                q
            });
            let others = (0..256).map(|_| {
                (0..m)
                    .map(|k| {
                        rng.random::<f64>() * if k == 0 { 0.5 } else { 0.05 }
                            + if k == 0 { 1.0 } else { 0.0 }
                    })
                    .collect()
            });
            let mut rows: Vec<Vec<f64>> =
                front.iter().cloned().chain(shadows).chain(others).collect();
            rows.sort_by(|a, b| lexicographic(a, b));
            let (n, j) = (rows.len(), m - 1);
            let obj: Vec<f64> = rows.concat();
            let (ranks, ends) = objective_ranks(&obj, m);
            let (s, e) = (front.len(), n);
            assert_eq!(e - s, NARROW * WORD);
            let mut tables = BatchTables::<NARROW>::new(j, n, e - s);
            tables.fill(s, e, &ends);
            // The front placed in rounds, each followed by an ordering.
            let mut creditors = Creditors::default();
            let mut t = 0;
            for round in [400, 30, 500, 70] {
                for q in t..t + round {
                    creditors
                        .ranks
                        .extend_from_slice(&ranks[q * j..(q + 1) * j]);
                }
                t += round;
                creditors.order_if_grown(j, n);
            }
            let ordered = creditors.ordered();
            assert!(ordered > 0 && ordered < s, "ordered {ordered}");
            let bounds = [&creditors.bounds[0][..], &creditors.bounds[1][..]];
            let mut credit = front_credit_generic(&tables, &creditors.ranks[..ordered * j], bounds);
            let rest = front_credit_generic(&tables, &creditors.ranks[ordered * j..], [&[][..]; 2]);
            for (x, y) in credit.iter_mut().zip(&rest) {
                *x |= y;
            }
            let mut direct = Mask::<NARROW>::EMPTY;
            for p in s..e {
                let no_worse = |q: usize| (0..j).all(|k| ranks[q * j + k] <= ends[p * j + k]);
                if (0..s).any(no_worse) {
                    direct[(p - s) / WORD] |= 1 << ((p - s) % WORD);
                }
            }
            let held = direct.iter().map(|w| w.count_ones()).sum::<u32>();
            assert!(
                (256..400).contains(&held),
                "{held} members dominated (m {m})"
            );
            assert!(credit.iter().zip(&direct).all(|(a, b)| a == b), "m {m}");
        }
    }

    /// Ordering keeps every solution, sorts the ordered ones by key and bounds each group by
    /// its least ranks.
    #[test]
    fn ordering_keeps_the_solutions_and_bounds_them() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (j, n) = (6, 10_000);
        let mut front = Creditors::default();
        let mut all: Vec<Vec<u32>> = Vec::new();
        for round in [100, 7, 30, 200, 1] {
            for _ in 0..round {
                let r: Vec<u32> = (0..j).map(|_| rng.random_range(0..n as u32)).collect();
                front.ranks.extend_from_slice(&r);
                all.push(r);
            }
            front.order_if_grown(j, n);
            let rows: Vec<&[u32]> = front.ranks.chunks_exact(j).collect();
            let mut kept: Vec<Vec<u32>> = rows.iter().map(|r| r.to_vec()).collect();
            let mut expected = all.clone();
            kept.sort();
            expected.sort();
            assert_eq!(kept, expected);
            let keys: Vec<u64> = rows[..front.ordered()]
                .iter()
                .map(|r| z_key(r, n))
                .collect();
            assert_eq!(keys, front.keys);
            assert!(keys.windows(2).all(|w| w[0] <= w[1]));
            for (size, bounds) in [
                (CLUSTER, &front.bounds[0]),
                (CLUSTER * CLUSTER, &front.bounds[1]),
            ] {
                let groups: Vec<_> = rows[..front.ordered()].chunks(size).collect();
                assert_eq!(bounds.len(), groups.len() * j);
                for (group, low) in groups.iter().zip(bounds.chunks_exact(j)) {
                    for k in 0..j {
                        assert_eq!(low[k], group.iter().map(|r| r[k]).min().unwrap());
                    }
                }
            }
        }
        // Rounds too small to reorder leave the newest solutions unordered.
        assert!(front.ordered() < front.ranks.len() / j);
    }

    /// Past 16 objectives after the first a Z-order key has too few bits, and fronts are
    /// credited unordered and unbounded: at 17 objectives (16 after the first, the last count
    /// that is ordered, 4 bits a rank), 18 and 24 the fronts are still the pairwise sort's,
    /// over more than one batch, with ties from values on a grid.
    #[test]
    fn agrees_in_many_objectives() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for m in [17, 18, 24] {
            let pop: Vec<Evaluation> = (0..2600)
                .map(|_| {
                    let t: f64 = rng.random();
                    let o = (0..m)
                        .map(|_| ((t + 0.3 * rng.random::<f64>()) * 20.0).round())
                        .collect();
                    ev(o, 0.0)
                })
                .collect();
            assert!(pop.len() > WIDE * WORD);
            let fronts = non_dominated_sort(&pop).len();
            assert!(fronts > 3, "{fronts} fronts in {m} objectives");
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
        assert_eq!(sort_fronts(&pop, 4), vec![vec![3], vec![1], vec![0, 2]]);
    }
}
