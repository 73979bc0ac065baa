//! NSGA-III's association: for each normalised point, the reference line of least
//! perpendicular distance and that distance.
//!
//! The closest line is the one with the largest projection `z·u` onto its unit direction `u`
//! (d² = |z|² − (z·u)²). Any direction set can be scanned in full. The directions NSGA-III
//! builds are Das–Dennis lattices (one layer, or Deb & Jain's two), and for those a point
//! needs only the lattice points around its own direction: the nearest lattice point of each
//! layer bounds the angle to the best line, that angle bounds the distance on the simplex,
//! and the lattice points within that distance are enumerated. The search computes each
//! candidate's projection exactly as the scan does and breaks ties the same way (first
//! direction of equals), so it returns the scan's line and bits; a test holds it to that.
//! At 93 024 directions (pop 100 000 in 7 objectives) a front-like point takes about 70
//! steps of the walk and 11 projections instead of 93 024. Where the walk is long (10 or
//! more objectives) each association finds that out on its first points and scans.

use super::directions::{self, lattice_size, reference_directions, Partitions};
use crate::error::Result;
use rayon::prelude::*;

/// Directions per block of [`largest_projection`]'s accumulators. Measured on DTLZ2 with
/// 7 objectives, pop 10 000 (8 008 directions): blocks of 256 took the whole run from
/// 2.0–2.3 s to 1.4–1.5 s; blocks of 32 held in registers were slower (1.6 s), since
/// `f64::max` over each block does not vectorise and dominated.
const PROJECTION_BLOCK: usize = 256;

/// The direction with the largest projection `z·u_j` (first of equals) and that projection,
/// over `d` unit directions stored component-major in `units`. Each projection is summed
/// over the components in order, `((0 + z₀u₀) + z₁u₁) + …`, so every build gives the same
/// bits.
#[inline(always)]
fn largest_projection(z: &[f64], units: &[f64], d: usize) -> (usize, f64) {
    let mut best = (0, f64::NEG_INFINITY);
    let mut acc = [0.0f64; PROJECTION_BLOCK];
    for start in (0..d).step_by(PROJECTION_BLOCK) {
        let len = PROJECTION_BLOCK.min(d - start);
        let acc = &mut acc[..len];
        acc.fill(0.0);
        for (k, &zk) in z.iter().enumerate() {
            let column = &units[k * d + start..k * d + start + len];
            for (a, &u) in acc.iter_mut().zip(column) {
                *a += zk * u;
            }
        }
        let top = acc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if top > best.1 {
            let at = acc
                .iter()
                .position(|&a| a == top)
                .expect("top is in the block");
            best = (start + at, top);
        }
    }
    best
}

widest_build! {
    /// [`largest_projection`] on the widest vector unit this CPU has.
    static LARGEST_PROJECTION: fn(z: &[f64], units: &[f64], d: usize) -> (usize, f64) =
        largest_projection;
}

/// `dirs` (each `m` long) scaled to unit length and stored component-major: component k of
/// direction j at `k·D + j`, as [`largest_projection`] reads them.
fn component_major_units(dirs: &[Vec<f64>], m: usize) -> Vec<f64> {
    let d = dirs.len();
    let mut units = vec![0.0; m * d];
    for (j, w) in dirs.iter().enumerate() {
        let n = w.iter().map(|v| v * v).sum::<f64>().sqrt();
        for k in 0..m {
            units[k * d + j] = w[k] / n;
        }
    }
    units
}

/// Fewer directions than this are always scanned.
const LATTICE_SEARCH_FROM: usize = 1_024;

/// Points of each association searched before choosing how to associate the rest.
const SEARCH_PROBE: usize = 32;

/// About how many directions the scan projects in the time the search spends on one node of
/// its walk (measured: 20 ns a node, 0.95 ns a direction, at 93 024 directions in 7
/// objectives).
const WALK_NODE_COST: usize = 24;

/// Lattice searches whose radius exceeds this many lattice steps (or the layer's partitions,
/// where the ball holds the whole layer) scan instead: the number of lattice points in the
/// ball grows as its radius to the power M − 1.
const LATTICE_RADIUS_LIMIT: f64 = 6.0;

/// More objectives than this always scan (the search keeps its coordinates on the stack).
const SEARCH_MAX_OBJECTIVES: usize = 16;

/// How an association finds each point's line.
#[derive(Clone, Copy, Debug, PartialEq)]
enum How {
    /// Scan every direction.
    Scan,
    /// Search the lattice for every point (where the directions are one): the tests' way.
    #[cfg_attr(not(test), allow(dead_code))]
    Search,
    /// Search the first points, then the rest by whichever way was cheaper.
    Choose,
}

/// One Das–Dennis layer of the directions: `scale·k/parts + (1 − scale)/M` for every
/// composition k of `parts` into M non-negative integers, in [`super::directions::das_dennis`]'s
/// order, starting at direction `first`.
#[derive(Clone, Debug)]
struct Layer {
    parts: usize,
    scale: f64,
    first: usize,
}

/// A set of reference directions, ready for association.
#[derive(Clone, Debug)]
pub struct ReferenceLines {
    m: usize,
    d: usize,
    /// Unit directions, component-major ([`component_major_units`]).
    units: Vec<f64>,
    /// The same unit directions direction-major (`rows[j·M + k]`), for the search's
    /// projections one direction at a time; empty when there are no layers.
    rows: Vec<f64>,
    /// The lattice layers the directions come from; empty when they are not known to be a
    /// lattice (then every association scans).
    layers: Vec<Layer>,
    /// `compositions[r][s]`: the compositions of s into r non-negative parts,
    /// C(s + r − 1, r − 1) (r ≤ M, s ≤ the largest layer's parts).
    compositions: Vec<Vec<usize>>,
}

impl ReferenceLines {
    /// The directions of `partitions` in `m` objectives ([`reference_directions`]), searched
    /// as a lattice (up to 16 objectives; more always scan).
    pub fn new(m: usize, partitions: Partitions) -> Result<Self> {
        let dirs = reference_directions(m, partitions)?;
        let mut lines = Self::from_directions(&dirs, m);
        if m > SEARCH_MAX_OBJECTIVES {
            return Ok(lines);
        }
        let layers = directions::layers(partitions);
        let top = layers.iter().map(|&(parts, _)| parts).max().unwrap_or(0);
        let mut first = 0;
        for (parts, scale) in layers {
            lines.layers.push(Layer {
                parts,
                scale,
                first,
            });
            first += lattice_size(m, parts);
        }
        debug_assert_eq!(first, dirs.len());
        lines.rows = (0..lines.d)
            .flat_map(|j| (0..m).map(move |k| (j, k)))
            .map(|(j, k)| lines.units[k * lines.d + j])
            .collect();
        lines.compositions = (0..=m)
            .map(|r| {
                (0..=top)
                    .map(|s| {
                        if r == 0 {
                            usize::from(s == 0)
                        } else {
                            lattice_size(r, s)
                        }
                    })
                    .collect()
            })
            .collect();
        Ok(lines)
    }

    /// Any directions (each `m` long, not all zero); every association scans them all.
    pub fn from_directions(dirs: &[Vec<f64>], m: usize) -> Self {
        Self {
            m,
            d: dirs.len(),
            units: component_major_units(dirs, m),
            rows: Vec::new(),
            layers: Vec::new(),
            compositions: Vec::new(),
        }
    }

    /// How many directions there are.
    pub fn len(&self) -> usize {
        self.d
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.d == 0
    }

    /// Each point's closest reference line (index) and its perpendicular distance, in the
    /// space normalised by `ideal` and `nadir`.
    pub fn associate(&self, points: &[&[f64]], ideal: &[f64], nadir: &[f64]) -> Vec<(usize, f64)> {
        let how = if self.d >= LATTICE_SEARCH_FROM {
            How::Choose
        } else {
            How::Scan
        };
        self.associate_with(points, ideal, nadir, how)
    }

    /// [`Self::associate`], the way `how` says.
    fn associate_with(
        &self,
        points: &[&[f64]],
        ideal: &[f64],
        nadir: &[f64],
        how: How,
    ) -> Vec<(usize, f64)> {
        let m = self.m;
        let denom: Vec<f64> = (0..m)
            .map(|k| {
                let d = nadir[k] - ideal[k];
                if d == 0.0 {
                    1e-12
                } else {
                    d
                }
            })
            .collect();
        let one = |f: &&[f64], search: bool, nodes: &mut usize| {
            let mut z = [0.0f64; 64];
            let z = if m <= 64 {
                &mut z[..m]
            } else {
                &mut vec![0.0; m][..]
            };
            for k in 0..m {
                z[k] = (f[k] - ideal[k]) / denom[k];
            }
            let norm2: f64 = z.iter().map(|v| v * v).sum();
            let found = if search {
                self.search_lattice(z, norm2, nodes)
            } else {
                None
            };
            let (j, along) = found.unwrap_or_else(|| (*LARGEST_PROJECTION)(z, &self.units, self.d));
            (j, (norm2 - along * along).max(0.0).sqrt())
        };
        // The search pays where a point's walk is short beside the scan: it is tried on the
        // first points, and the rest take whichever way is cheaper. Both give the same answer.
        let mut out = Vec::with_capacity(points.len());
        let probe = match how {
            How::Choose if !self.layers.is_empty() => SEARCH_PROBE.min(points.len()),
            _ => 0,
        };
        let mut nodes = 0;
        for f in &points[..probe] {
            out.push(one(f, true, &mut nodes));
        }
        let search = match how {
            How::Scan => false,
            How::Search => !self.layers.is_empty(),
            How::Choose => probe > 0 && nodes * WALK_NODE_COST < probe * self.d,
        };
        let rest = &points[probe..];
        // Threads pay off only on large populations.
        if rest.len() * self.d.min(1 << 12) * m < 1 << 16 {
            out.extend(rest.iter().map(|f| one(f, search, &mut 0)));
        } else {
            out.par_extend(rest.par_iter().map(|f| one(f, search, &mut 0)));
        }
        out
    }

    /// Direction j's projection `z·u_j`, summed as [`largest_projection`] sums it (lattices
    /// only: it reads `rows`).
    #[inline]
    fn projection(&self, z: &[f64], j: usize) -> f64 {
        let mut a = 0.0f64;
        for (&zk, &u) in z.iter().zip(&self.rows[j * self.m..(j + 1) * self.m]) {
            a += zk * u;
        }
        a
    }

    /// The scan's answer for `z` (|z|² = `norm2`) from the lattice points around z's own
    /// direction, or `None` where the search does not apply (a component negative or not
    /// finite, z = 0, or a ball too large to be worth it).
    ///
    /// Why the ball holds every candidate: let A = z/Σz, z's point on the simplex plane
    /// Σw = 1, and B a direction on it (|B| ≤ 1) at angle θ from z. In the triangle O, A, B
    /// the law of sines gives |AB| = |A|·sin θ / sin∠B, and ∠B, between BO and the in-plane
    /// BA, is at least BO's angle γ with the plane, sin γ = (1/√M)/|B|. So with
    /// a = |A|·√M·sin θ, |AB| ≤ a·|B| ≤ a·(|A| + |AB|), that is |AB| ≤ a·|A|/(1 − a) for
    /// a < 1, and |AB| ≤ a always. Every direction whose projection reaches the best of the
    /// layers' nearest lattice points has θ at most that point's angle, so it lies within
    /// that distance of A; in layer coordinates k = P·(w − (1 − s)/M)/s the ball's radius is
    /// P/s times it.
    fn search_lattice(&self, z: &[f64], norm2: f64, nodes: &mut usize) -> Option<(usize, f64)> {
        let m = self.m;
        // `new` builds no layers beyond this, so the search never runs there.
        debug_assert!(m <= SEARCH_MAX_OBJECTIVES);
        if !z.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return None;
        }
        let total: f64 = z.iter().sum();
        if !(total > 0.0 && norm2 > 0.0) {
            return None;
        }
        let mut a_pt = [0.0f64; SEARCH_MAX_OBJECTIVES];
        for (a, v) in a_pt.iter_mut().zip(z) {
            *a = v / total;
        }
        let a_pt = &a_pt[..m];
        let a_norm = a_pt.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut best = (usize::MAX, f64::NEG_INFINITY);
        let consider = |j: usize, best: &mut (usize, f64)| {
            let p = self.projection(z, j);
            if p > best.1 || (p == best.1 && j < best.0) {
                *best = (j, p);
            }
        };
        // Each layer's lattice point nearest to A's coordinates bounds the angle.
        let mut centres = [[0.0f64; SEARCH_MAX_OBJECTIVES]; 2];
        let mut k = [0usize; SEARCH_MAX_OBJECTIVES];
        for (layer, c) in self.layers.iter().zip(&mut centres) {
            let (parts, shift) = (layer.parts as f64, (1.0 - layer.scale) / m as f64);
            for (ci, v) in c.iter_mut().zip(a_pt) {
                *ci = parts * (v - shift) / layer.scale;
            }
            nearest_composition(&c[..m], layer.parts, &mut k[..m]);
            consider(layer.first + self.rank(&k[..m], layer.parts), &mut best);
        }
        for (layer, c) in self.layers.iter().zip(&centres) {
            // The ball shrinks as the best line found so far improves.
            let radius = ball_radius(best.1, norm2, a_norm, m) * layer.parts as f64 / layer.scale;
            if !(radius <= LATTICE_RADIUS_LIMIT.min(layer.parts as f64)) {
                return None;
            }
            let mut suffix = [0.0f64; SEARCH_MAX_OBJECTIVES + 1];
            for i in (0..m).rev() {
                suffix[i] = suffix[i + 1] + c[i];
            }
            let mut walk = Walk {
                c: &c[..m],
                suffix: &suffix,
                compositions: &self.compositions,
                visit: &mut |rank: usize| consider(layer.first + rank, &mut best),
                nodes: 0,
            };
            walk.enumerate(0, layer.parts, radius * radius, 0);
            *nodes += walk.nodes;
        }
        Some(best)
    }

    /// The position of composition `k` of `parts` in [`super::directions::das_dennis`]'s
    /// order (lexicographic, each coordinate largest first): before it come, at each
    /// coordinate i with `left` units still to place, the compositions with a larger k_i,
    /// C(left − k_i − 1 + M − i − 1, M − i − 1) of them (a hockey-stick sum).
    fn rank(&self, k: &[usize], parts: usize) -> usize {
        let m = self.m;
        let mut left = parts;
        let mut rank = 0;
        for (i, &ki) in k.iter().enumerate().take(m - 1) {
            rank += larger_first(&self.compositions, m - i, left, ki);
            left -= ki;
        }
        rank
    }
}

/// How many compositions of `left` into `r` parts come before those whose first part is
/// `first` in [`super::directions::das_dennis`]'s order (those with a larger first part):
/// C(left − first − 1 + r − 1, r − 1), from `compositions` ([`ReferenceLines`]'s table).
fn larger_first(compositions: &[Vec<usize>], r: usize, left: usize, first: usize) -> usize {
    if left > first {
        compositions[r][left - first - 1]
    } else {
        0
    }
}

/// How far from A (z's point on the simplex plane, |A| = `a_norm`) a direction can lie whose
/// projection reaches `best` ([`ReferenceLines::search_lattice`] has the argument), with a
/// margin far above the projections' rounding (a few ulps of |z|); infinite (or NaN) where
/// no bound holds.
fn ball_radius(best: f64, norm2: f64, a_norm: f64, m: usize) -> f64 {
    let cos = best / norm2.sqrt() - 1e-10;
    if !(cos > 0.0) {
        return f64::INFINITY;
    }
    let sin = (1.0 - (cos * cos).min(1.0)).sqrt();
    let a = a_norm * (m as f64).sqrt() * sin;
    let dist = if a < 1.0 {
        a.min(a * a_norm / (1.0 - a))
    } else {
        a
    };
    dist * (1.0 + 1e-9) + 1e-12
}

/// The composition of `parts` into `c.len()` non-negative integers nearest to `c` (least
/// Σ(k − c)²), into `k`. Giving units one at a time to the coordinate whose square grows
/// least is optimal for a separable convex cost, but costs `parts` steps (16 000 per point at
/// pop 16 000 in two objectives); this takes the same units in O(M²).
///
/// The j-th unit given to coordinate i lowers the cost by 2·(c_i − j) − 1, so the unit-by-unit
/// order takes the `parts` units of largest c_i − j (ties to the lower i). With μ the level
/// where Σ max(0, c_i − μ) = parts (the continuous water-filling), every unit with
/// c_i − j ≥ μ + 1 is among them: there are Σ max(0, ⌊c_i − μ⌋) ≤ parts of those, all of
/// them taken first. They are placed at once, and the at most M that remain one by one,
/// exactly as before, so `k` is the same composition.
fn nearest_composition(c: &[f64], parts: usize, k: &mut [usize]) {
    let m = c.len();
    let mut sorted = [0.0f64; SEARCH_MAX_OBJECTIVES];
    let sorted = &mut sorted[..m];
    sorted.copy_from_slice(c);
    sorted.sort_unstable_by(|a, b| b.total_cmp(a));
    // The largest r with sorted[r − 1] > μ_r = (Σ of the r largest − parts)/r.
    let (mut sum, mut level) = (0.0, f64::NEG_INFINITY);
    for (r, &v) in sorted.iter().enumerate() {
        sum += v;
        let mu = (sum - parts as f64) / (r + 1) as f64;
        if v > mu {
            level = mu;
        }
    }
    let mut placed = 0usize;
    for (ki, &ci) in k.iter_mut().zip(c) {
        let units = ci - level;
        *ki = if units >= 1.0 { units as usize } else { 0 };
        placed += *ki;
    }
    if placed > parts {
        // Only rounding in `level` can get here; the unit-by-unit order is always right.
        k.fill(0);
        placed = 0;
    }
    for _ in placed..parts {
        let mut at = 0;
        let mut gain = f64::NEG_INFINITY;
        for (i, (&ci, &ki)) in c.iter().zip(k.iter()).enumerate() {
            let g = ci - ki as f64;
            if g > gain {
                (at, gain) = (i, g);
            }
        }
        k[at] += 1;
    }
}

/// A depth-first walk over the compositions within a ball around `c`, passing each one's
/// rank ([`ReferenceLines::rank`]) to `visit`.
struct Walk<'a, F: FnMut(usize)> {
    c: &'a [f64],
    /// `suffix[i]` = c_i + … + c_{M−1}.
    suffix: &'a [f64],
    compositions: &'a [Vec<usize>],
    visit: &'a mut F,
    /// Calls of [`Walk::enumerate`] so far.
    nodes: usize,
}

impl<F: FnMut(usize)> Walk<'_, F> {
    /// Coordinates i.. with `left` units to place and squared distance `budget` to spend;
    /// `rank` counts the compositions before this branch.
    fn enumerate(&mut self, i: usize, left: usize, budget: f64, rank: usize) {
        self.nodes += 1;
        let m = self.c.len();
        let ci = self.c[i];
        if i == m - 1 {
            let cost = (left as f64 - ci) * (left as f64 - ci);
            if cost <= budget {
                (self.visit)(rank);
            }
            return;
        }
        let reach = budget.max(0.0).sqrt();
        // ⌈ci − reach⌉ and ⌊ci + reach⌋ by truncation (`f64::ceil` is a library call in the
        // baseline x86-64 build); both are small, so the casts are exact.
        let (below, above) = (ci - reach, ci + reach);
        let lo = below as isize + isize::from((below as isize as f64) < below);
        let hi = above as isize - isize::from((above as isize as f64) > above);
        let (lo, hi) = (lo.max(0) as usize, hi.min(left as isize));
        let rest = (m - i - 1) as f64;
        let mut v = hi;
        while v >= 0 && v as usize >= lo {
            let vu = v as usize;
            let cost = (vu as f64 - ci) * (vu as f64 - ci);
            // The remaining coordinates sum to left − v: at best (left − v − Σc)²/(M − i − 1).
            let gap = (left - vu) as f64 - self.suffix[i + 1];
            if cost + gap * gap / rest <= budget {
                let before = larger_first(self.compositions, m - i, left, vu);
                self.enumerate(i + 1, left - vu, budget - cost, rank + before);
            }
            v -= 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::directions::das_dennis;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The blocked, vectorised search gives the plain loop's direction and bits, across
    /// several blocks and a partial one, with repeated directions (first of equals wins).
    #[test]
    fn blocked_projection_matches_the_plain_argmax() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (m, d) in [(3, 91), (7, 600), (5, 257)] {
            let mut dirs: Vec<Vec<f64>> = (0..d)
                .map(|_| (0..m).map(|_| rng.random::<f64>()).collect())
                .collect();
            dirs[d - 1] = dirs[d / 2].clone();
            let units = component_major_units(&dirs, m);
            for trial in 0..200 {
                let z: Vec<f64> = if trial == 0 {
                    dirs[d / 2].clone()
                } else {
                    (0..m).map(|_| rng.random::<f64>() * 2.0).collect()
                };
                let mut plain = (0, f64::NEG_INFINITY);
                for j in 0..d {
                    let along: f64 = (0..m).map(|k| z[k] * units[k * d + j]).sum();
                    if along > plain.1 {
                        plain = (j, along);
                    }
                }
                let fast = (*LARGEST_PROJECTION)(&z, &units, d);
                assert_eq!(fast.0, plain.0, "m {m}, d {d}, trial {trial}");
                assert_eq!(fast.1.to_bits(), plain.1.to_bits());
            }
        }
    }

    #[test]
    fn association_picks_the_line_of_least_perpendicular_distance() {
        let lines = ReferenceLines::new(2, Partitions::One(2)).unwrap(); // (1,0), (.5,.5), (0,1)
        let pts = [[0.9, 0.1], [0.5, 0.45], [0.0, 1.0]];
        let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        for how in [How::Scan, How::Search, How::Choose] {
            let a = lines.associate_with(&refs, &[0.0, 0.0], &[1.0, 1.0], how);
            assert_eq!(a.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0, 1, 2]);
            assert!(a[2].1.abs() < 1e-12);
        }
    }

    #[test]
    fn ranks_follow_the_order_of_the_directions() {
        for (m, p) in [(2, 5), (3, 12), (5, 4), (7, 3), (8, 2)] {
            let lines = ReferenceLines::new(m, Partitions::One(p)).unwrap();
            for (j, w) in das_dennis(m, p).iter().enumerate() {
                let k: Vec<usize> = w.iter().map(|v| (v * p as f64).round() as usize).collect();
                assert_eq!(lines.rank(&k, p), j, "m {m}, p {p}, {k:?}");
            }
        }
    }

    /// The unit-by-unit order that [`nearest_composition`] shortcuts: each of the `parts`
    /// units to the coordinate whose square grows least (first of equals).
    fn composition_unit_by_unit(c: &[f64], parts: usize) -> Vec<usize> {
        let mut k = vec![0usize; c.len()];
        for _ in 0..parts {
            let mut at = 0;
            let mut gain = f64::NEG_INFINITY;
            for (i, (&ci, &ki)) in c.iter().zip(&k).enumerate() {
                if ci - (ki as f64) > gain {
                    (at, gain) = (i, ci - ki as f64);
                }
            }
            k[at] += 1;
        }
        k
    }

    proptest! {
        /// The shortcut places the same units as the unit-by-unit order, ties included:
        /// points off the simplex (negative coordinates), on lattice points and halfway
        /// between them, and lattices of up to 20 000 parts.
        #[test]
        fn nearest_composition_is_the_unit_by_unit_composition(
            m in 2usize..=SEARCH_MAX_OBJECTIVES,
            parts in prop_oneof![1usize..12, 12usize..20_000],
            raw in proptest::collection::vec((-0.3f64..1.3, 0u8..4), SEARCH_MAX_OBJECTIVES),
        ) {
            let c: Vec<f64> = raw[..m]
                .iter()
                .map(|&(v, kind)| {
                    let x = v * parts as f64;
                    match kind {
                        0 => x,
                        1 => x.round(),
                        2 => x.floor() + 0.5,
                        _ => -x.abs(),
                    }
                })
                .collect();
            let mut k = vec![0; m];
            nearest_composition(&c, parts, &mut k);
            prop_assert_eq!(k, composition_unit_by_unit(&c, parts), "c = {:?}", c);
        }
    }

    #[test]
    fn nearest_composition_minimises_the_squared_distance() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..300 {
            let m = rng.random_range(2..=5);
            let p = rng.random_range(1..=6);
            let c: Vec<f64> = (0..m)
                .map(|_| rng.random_range(-1.0..p as f64 + 1.0))
                .collect();
            let mut k = vec![0; m];
            nearest_composition(&c, p, &mut k);
            let cost = |k: &[usize]| -> f64 {
                k.iter()
                    .zip(&c)
                    .map(|(&a, &b)| (a as f64 - b).powi(2))
                    .sum()
            };
            let best = das_dennis(m, p)
                .iter()
                .map(|w| {
                    let k: Vec<usize> = w.iter().map(|v| (v * p as f64).round() as usize).collect();
                    cost(&k)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(cost(&k) <= best + 1e-12, "{c:?}: {k:?}");
            assert_eq!(k.iter().sum::<usize>(), p);
        }
    }

    /// Points for the search: random in the positive orthant, on a direction exactly (scaled),
    /// halfway between two directions (ties), with zeros, and a few the search must leave to
    /// the scan (negative, zero).
    fn point(kind: u8, m: usize, dirs: &[Vec<f64>], rng: &mut ChaCha8Rng) -> Vec<f64> {
        let d = dirs.len();
        match kind % 6 {
            0 => (0..m).map(|_| rng.random::<f64>() * 1.5).collect(),
            1 => {
                let s = rng.random_range(0.1..3.0);
                dirs[rng.random_range(0..d)].iter().map(|v| v * s).collect()
            }
            2 => {
                let (a, b) = (&dirs[rng.random_range(0..d)], &dirs[rng.random_range(0..d)]);
                a.iter().zip(b).map(|(x, y)| 0.5 * (x + y)).collect()
            }
            3 => (0..m)
                .map(|_| {
                    if rng.random_bool(0.5) {
                        0.0
                    } else {
                        rng.random::<f64>()
                    }
                })
                .collect(),
            4 => (0..m).map(|_| rng.random_range(1..4) as f64).collect(),
            _ => match rng.random_range(0..3) {
                0 => vec![0.0; m],
                1 => (0..m).map(|_| rng.random_range(-0.2..1.0)).collect(),
                _ => (0..m).map(|_| rng.random::<f64>() * 1e-9).collect(),
            },
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// The lattice search returns the scan's line and distance, bit for bit, for one and
        /// two layers in 2 to 10 objectives.
        #[test]
        fn lattice_search_returns_what_the_scan_returns(
            m in 2usize..=10,
            p1 in 1usize..=9,
            p2 in 0usize..=5,
            seed in any::<u64>(),
        ) {
            let partitions = if p2 == 0 || m < 3 { Partitions::One(p1) } else { Partitions::Two(p1, p2) };
            prop_assume!(crate::optim::directions::count(m, partitions) <= 20_000);
            let lines = ReferenceLines::new(m, partitions).unwrap();
            let dirs = reference_directions(m, partitions).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let pts: Vec<Vec<f64>> = (0..120).map(|i| point(i as u8, m, &dirs, &mut rng)).collect();
            let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
            let (ideal, nadir) = (vec![0.0; m], vec![1.0; m]);
            let scan = lines.associate_with(&refs, &ideal, &nadir, How::Scan);
            let search = lines.associate_with(&refs, &ideal, &nadir, How::Search);
            for (i, (a, b)) in scan.iter().zip(&search).enumerate() {
                prop_assert_eq!(a.0, b.0, "point {:?}", pts[i]);
                prop_assert_eq!(a.1.to_bits(), b.1.to_bits());
            }
        }
    }

    /// At the scale it is for (pop 100 000 in 7 objectives, two layers) the search agrees with
    /// the scan on points spread like a normalised front, and does not fall back.
    #[test]
    fn lattice_search_agrees_at_ninety_thousand_directions() {
        let partitions = Partitions::Two(15, 14);
        let lines = ReferenceLines::new(7, partitions).unwrap();
        assert_eq!(lines.len(), 93_024);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let pts: Vec<Vec<f64>> = (0..300)
            .map(|_| {
                let v: Vec<f64> = (0..7).map(|_| -rng.random::<f64>().ln()).collect();
                let s: f64 = v.iter().sum::<f64>() * rng.random_range(0.8..1.3);
                v.iter().map(|x| x / s).collect()
            })
            .collect();
        let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        let (ideal, nadir) = (vec![0.0; 7], vec![1.0; 7]);
        let scan = lines.associate_with(&refs, &ideal, &nadir, How::Scan);
        let search = lines.associate_with(&refs, &ideal, &nadir, How::Search);
        assert_eq!(scan, search);
        assert_eq!(scan, lines.associate(&refs, &ideal, &nadir));
        let searched = pts
            .iter()
            .filter(|z| {
                lines
                    .search_lattice(z, z.iter().map(|v| v * v).sum(), &mut 0)
                    .is_some()
            })
            .count();
        assert_eq!(searched, pts.len());
    }
}
