//! Pareto tools shared by both optimisers: (constrained) dominance, fast non-dominated
//! sorting, crowding distance, hypervolume and IGD. All objectives are minimised.

use super::Evaluation;
use rand::Rng;

/// `a` dominates `b`: no worse in every objective and better in one.
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    let mut better = false;
    for (x, y) in a.iter().zip(b) {
        if x > y {
            return false;
        }
        if x < y {
            better = true;
        }
    }
    better
}

/// Deb's constraint-domination: a feasible solution beats an infeasible one, the smaller
/// violation wins between infeasible ones, and plain dominance decides between feasible ones.
pub fn constrained_dominates(a: &Evaluation, b: &Evaluation) -> bool {
    match (a.is_feasible(), b.is_feasible()) {
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.violation < b.violation,
        (true, true) => dominates(&a.objectives, &b.objectives),
    }
}

/// Constraint-domination both ways in one pass: `1` if `a` dominates `b`, `-1` if `b`
/// dominates `a`, `0` if neither.
pub fn constrained_compare(a: &Evaluation, b: &Evaluation) -> i8 {
    match (a.is_feasible(), b.is_feasible()) {
        (true, false) => 1,
        (false, true) => -1,
        (false, false) => match a.violation.partial_cmp(&b.violation) {
            Some(std::cmp::Ordering::Less) => 1,
            Some(std::cmp::Ordering::Greater) => -1,
            _ => 0,
        },
        (true, true) => {
            let (mut a_better, mut b_better) = (false, false);
            for (x, y) in a.objectives.iter().zip(&b.objectives) {
                if x < y {
                    a_better = true;
                } else if y < x {
                    b_better = true;
                }
                if a_better && b_better {
                    return 0;
                }
            }
            match (a_better, b_better) {
                (true, false) => 1,
                (false, true) => -1,
                _ => 0,
            }
        }
    }
}

/// Fast non-dominated sort (Deb et al. 2002) under constraint-domination: the fronts, best
/// first, as indices into `pop`. O(N²) time and memory: the oracle that
/// [`super::sorting::sort_fronts`], which the optimisers use, is tested against.
pub fn non_dominated_sort(pop: &[Evaluation]) -> Vec<Vec<usize>> {
    let n = pop.len();
    let mut dominated_by_me: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    for i in 0..n {
        for j in i + 1..n {
            match constrained_compare(&pop[i], &pop[j]) {
                1 => {
                    dominated_by_me[i].push(j);
                    count[j] += 1;
                }
                -1 => {
                    dominated_by_me[j].push(i);
                    count[i] += 1;
                }
                _ => {}
            }
        }
    }
    let mut fronts = Vec::new();
    let mut current: Vec<usize> = (0..n).filter(|&i| count[i] == 0).collect();
    while !current.is_empty() {
        let mut next = Vec::new();
        for &i in &current {
            for &j in &dominated_by_me[i] {
                count[j] -= 1;
                if count[j] == 0 {
                    next.push(j);
                }
            }
        }
        fronts.push(current);
        current = next;
    }
    fronts
}

/// Crowding distance of each member of `front` (indices into `pop`), each objective
/// normalised by its range over the front, boundary members infinite.
pub fn crowding_distance(pop: &[Evaluation], front: &[usize]) -> Vec<f64> {
    let n = front.len();
    let mut dist = vec![0.0; n];
    if n <= 2 {
        return vec![f64::INFINITY; n];
    }
    let m = pop[front[0]].objectives.len();
    // The objectives copied once into one matrix, so that the sorts read keys in order
    // instead of chasing each member's allocation.
    let flat: Vec<f64> = front
        .iter()
        .flat_map(|&i| pop[i].objectives.iter().copied())
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    let mut previous: Vec<usize> = Vec::with_capacity(n);
    let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(n);
    for k in 0..m {
        let obj = |i: usize| flat[i * m + k];
        // A stable sort by value (ties keep the previous objective's order), as
        // (value's total-order bits, place in the previous order) sorted unstably.
        keyed.clear();
        keyed.extend(
            order
                .iter()
                .enumerate()
                .map(|(place, &i)| (super::sorting::total_order_key(obj(i)), place as u32)),
        );
        keyed.sort_unstable();
        std::mem::swap(&mut previous, &mut order);
        order.clear();
        order.extend(keyed.iter().map(|&(_, place)| previous[place as usize]));
        let (lo, hi) = (obj(order[0]), obj(order[n - 1]));
        dist[order[0]] = f64::INFINITY;
        dist[order[n - 1]] = f64::INFINITY;
        let range = hi - lo;
        if !(range > 0.0) {
            continue;
        }
        for w in 1..n - 1 {
            dist[order[w]] += (obj(order[w + 1]) - obj(order[w - 1])) / range;
        }
    }
    dist
}

/// Indices of the feasible, finite, non-dominated members of `pop`, ascending.
pub fn feasible_front(pop: &[Evaluation]) -> Vec<usize> {
    let ok: Vec<usize> = (0..pop.len()).filter(|&i| pop[i].is_feasible()).collect();
    let mut front = super::sorting::objective_fronts(pop, ok, 1)
        .into_iter()
        .next()
        .unwrap_or_default();
    front.sort_unstable();
    front
}

/// Hypervolume of `points` (minimisation) dominated up to `reference`. Exact for 1–3
/// objectives; returns `None` for more (see [`hypervolume_monte_carlo`]). Points that do not
/// strictly dominate the reference point contribute nothing.
pub fn hypervolume(points: &[Vec<f64>], reference: &[f64]) -> Option<f64> {
    let pts: Vec<&Vec<f64>> = points
        .iter()
        .filter(|p| p.iter().zip(reference).all(|(x, r)| x < r))
        .collect();
    match reference.len() {
        1 => Some(pts.iter().map(|p| reference[0] - p[0]).fold(0.0, f64::max)),
        2 => Some(hv2(
            pts.iter().map(|p| [p[0], p[1]]).collect(),
            [reference[0], reference[1]],
        )),
        3 => Some(hv3(
            pts.iter().map(|p| [p[0], p[1], p[2]]).collect(),
            [reference[0], reference[1], reference[2]],
        )),
        _ => None,
    }
}

/// Volume dominated by 3-D points up to `r`, in O(n log n): a sweep up the third objective
/// (Beume et al. 2009) that keeps the 2-D staircase of the points below the sweep in an
/// ordered map and its dominated area up to date as each point is inserted. Between
/// consecutive levels the volume grows by that area times the gap. (Recomputing each slice's
/// area from scratch, as the test oracle does, is O(n² log n): 16 000 front points took
/// seconds per generation's statistics.)
fn hv3(mut pts: Vec<[f64; 3]>, r: [f64; 3]) -> f64 {
    use std::collections::BTreeMap;
    // f64 → u64 that orders as the numbers do (sign bit flipped, negatives inverted).
    let key = |x: f64| {
        let b = x.to_bits();
        if b >> 63 == 1 {
            !b
        } else {
            b | 1 << 63
        }
    };
    pts.sort_by(|a, b| a[2].total_cmp(&b[2]));
    // x → y of the staircase: x ascending, y strictly descending.
    let mut stairs: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    let (mut area, mut volume) = (0.0, 0.0);
    for (i, p) in pts.iter().enumerate() {
        let (px, py) = (p[0], p[1]);
        let covered = stairs
            .range(..=key(px))
            .next_back()
            .is_some_and(|(_, &(_, y))| y <= py);
        if !covered {
            // The staircase's height over [px, …) before p: the last step left of px.
            let mut upper = stairs
                .range(..key(px))
                .next_back()
                .map_or(r[1], |(_, &(_, y))| y);
            let mut from = px;
            // Steps at or right of px and not below p are dominated by p: each adds the
            // strip between it and the previous step, and goes.
            while let Some((&k, &(x, y))) = stairs.range(key(px)..).next() {
                if y < py {
                    break;
                }
                area += (x - from) * (upper - py);
                (from, upper) = (x, y);
                stairs.remove(&k);
            }
            let to = stairs
                .range(key(px)..)
                .next()
                .map_or(r[0], |(_, &(x, _))| x);
            area += (to - from) * (upper - py);
            stairs.insert(key(px), (px, py));
        }
        let next = pts.get(i + 1).map_or(r[2], |q| q[2]);
        volume += area * (next - p[2]);
    }
    volume
}

fn hv2(mut pts: Vec<[f64; 2]>, r: [f64; 2]) -> f64 {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut area = 0.0;
    let mut best_y = r[1];
    for p in pts {
        if p[1] < best_y {
            area += (r[0] - p[0]) * (best_y - p[1]);
            best_y = p[1];
        }
    }
    area
}

/// Monte Carlo hypervolume for any number of objectives: `(estimate, standard error)` from
/// `samples` uniform points in the box between the ideal point and `reference`.
pub fn hypervolume_monte_carlo(
    points: &[Vec<f64>],
    reference: &[f64],
    samples: usize,
    rng: &mut impl Rng,
) -> (f64, f64) {
    let m = reference.len();
    let ideal: Vec<f64> = (0..m)
        .map(|k| points.iter().map(|p| p[k]).fold(reference[k], f64::min))
        .collect();
    let box_vol: f64 = (0..m).map(|k| reference[k] - ideal[k]).product();
    if points.is_empty() || !(box_vol > 0.0) {
        return (0.0, 0.0);
    }
    let mut hits = 0usize;
    let mut s = vec![0.0; m];
    for _ in 0..samples {
        for k in 0..m {
            s[k] = rng.random_range(ideal[k]..reference[k]);
        }
        if points.iter().any(|p| p.iter().zip(&s).all(|(a, b)| a <= b)) {
            hits += 1;
        }
    }
    let frac = hits as f64 / samples as f64;
    (
        frac * box_vol,
        box_vol * (frac * (1.0 - frac) / samples as f64).sqrt(),
    )
}

/// Inverted generational distance: mean over `reference_front` of the Euclidean distance to
/// the nearest point of `points`.
pub fn igd(points: &[Vec<f64>], reference_front: &[Vec<f64>]) -> f64 {
    if points.is_empty() {
        return f64::INFINITY;
    }
    use rayon::prelude::*;
    // Each reference point's distance on the cores, summed in order (the same sum as a
    // serial loop's).
    let nearest: Vec<f64> = reference_front
        .par_iter()
        .map(|r| {
            points
                .iter()
                .map(|p| p.iter().zip(r).map(|(a, b)| (a - b).powi(2)).sum::<f64>())
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .collect();
    nearest.iter().sum::<f64>() / reference_front.len() as f64
}

/// The non-dominated subset of 2-objective points (sorted by f1), for reference fronts.
pub fn non_dominated_2d(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut out: Vec<[f64; 2]> = Vec::new();
    for p in pts {
        if out.last().is_none_or(|l| p[1] < l[1]) {
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ev(obj: Vec<f64>, violation: f64) -> Evaluation {
        Evaluation {
            objectives: obj,
            violation,
        }
    }

    #[test]
    fn constraint_domination_cases() {
        let feasible_bad = ev(vec![10.0, 10.0], 0.0);
        let infeasible_good = ev(vec![0.0, 0.0], 0.5);
        let infeasible_worse = ev(vec![0.0, 0.0], 0.9);
        assert!(constrained_dominates(&feasible_bad, &infeasible_good));
        assert!(!constrained_dominates(&infeasible_good, &feasible_bad));
        assert!(constrained_dominates(&infeasible_good, &infeasible_worse));
        assert!(constrained_dominates(
            &ev(vec![1.0, 1.0], 0.0),
            &ev(vec![1.0, 2.0], 0.0)
        ));
        assert!(!constrained_dominates(
            &ev(vec![1.0, 3.0], 0.0),
            &ev(vec![2.0, 1.0], 0.0)
        ));
        // NaN objectives count as infeasible (violation = ∞) and lose to everything feasible.
        let nan = Evaluation::new(vec![f64::NAN, 0.0], 0.0);
        assert!(!nan.is_feasible() && constrained_dominates(&feasible_bad, &nan));
    }

    #[test]
    fn one_pass_compare_agrees_with_dominates_both_ways() {
        let cases = [
            (ev(vec![1.0, 1.0], 0.0), ev(vec![1.0, 2.0], 0.0)),
            (ev(vec![1.0, 3.0], 0.0), ev(vec![2.0, 1.0], 0.0)),
            (ev(vec![1.0, 1.0], 0.0), ev(vec![1.0, 1.0], 0.0)),
            (ev(vec![5.0, 5.0], 0.0), ev(vec![0.0, 0.0], 0.1)),
            (ev(vec![0.0, 0.0], 0.3), ev(vec![0.0, 0.0], 0.1)),
        ];
        for (a, b) in &cases {
            let expected = if constrained_dominates(a, b) {
                1
            } else if constrained_dominates(b, a) {
                -1
            } else {
                0
            };
            assert_eq!(constrained_compare(a, b), expected, "{a:?} vs {b:?}");
            assert_eq!(constrained_compare(b, a), -expected);
        }
    }

    #[test]
    fn exact_hypervolume_on_hand_computed_sets() {
        // 2-D staircase: (1,3), (2,2), (3,1) to (4,4): 3 + 2 + 1 = 6.
        let pts = vec![vec![1.0, 3.0], vec![2.0, 2.0], vec![3.0, 1.0]];
        assert_eq!(hypervolume(&pts, &[4.0, 4.0]), Some(6.0));
        // A dominated point and one beyond the reference change nothing.
        let more = vec![
            vec![1.0, 3.0],
            vec![2.0, 2.0],
            vec![3.0, 1.0],
            vec![3.0, 3.0],
            vec![5.0, 0.0],
        ];
        assert_eq!(hypervolume(&more, &[4.0, 4.0]), Some(6.0));
        // 3-D: two boxes from (0,0,0)-(2,1,1)... union of [0,2]×[0,1]×[0,2] and [0,1]×[0,2]×[0,2] to (2,2,2): 4 + 4 − 2 = 6.
        let pts3 = vec![vec![0.0, 1.0, 0.0], vec![1.0, 0.0, 0.0]];
        assert!((hypervolume(&pts3, &[2.0, 2.0, 2.0]).unwrap() - 6.0).abs() < 1e-12);
        let pts3b = vec![vec![1.0, 1.0, 1.0]];
        assert!((hypervolume(&pts3b, &[2.0, 2.0, 2.0]).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn monte_carlo_hypervolume_agrees_with_exact_within_its_error() {
        let pts = vec![vec![0.0, 1.0, 0.0], vec![1.0, 0.0, 0.0]];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        use rand::SeedableRng;
        let (hv, se) = hypervolume_monte_carlo(&pts, &[2.0, 2.0, 2.0], 200_000, &mut rng);
        assert!((hv - 6.0).abs() < 4.0 * se + 1e-9, "{hv} ± {se}");
    }

    fn brute_fronts(pop: &[Evaluation]) -> Vec<usize> {
        // rank = 1 + length of the longest chain of dominators (peeling definition).
        let n = pop.len();
        let mut rank = vec![0usize; n];
        let mut remaining: Vec<usize> = (0..n).collect();
        let mut r = 0;
        while !remaining.is_empty() {
            let front: Vec<usize> = remaining
                .iter()
                .copied()
                .filter(|&i| {
                    !remaining
                        .iter()
                        .any(|&j| constrained_dominates(&pop[j], &pop[i]))
                })
                .collect();
            for &i in &front {
                rank[i] = r;
            }
            remaining.retain(|i| !front.contains(i));
            r += 1;
        }
        rank
    }

    /// The slicing the sweep replaced: between consecutive third-objective levels, the 2-D
    /// hypervolume of the points at or below the level, recomputed from scratch.
    fn hv3_by_slices(points: &[[f64; 3]], r: [f64; 3]) -> f64 {
        let mut sorted = points.to_vec();
        sorted.sort_by(|a, b| a[2].total_cmp(&b[2]));
        let mut vol = 0.0;
        for i in 0..sorted.len() {
            let next = sorted.get(i + 1).map_or(r[2], |p| p[2]);
            let slice = sorted[..=i].iter().map(|p| [p[0], p[1]]).collect();
            vol += (next - sorted[i][2]) * hv2(slice, [r[0], r[1]]);
        }
        vol
    }

    proptest! {
        /// The sweep against the slicing on grids (ties, duplicates, points dominated in
        /// 2-D but not in 3-D) and on continuous points, negative coordinates included.
        #[test]
        fn hv3_sweep_matches_the_slicing(
            grid in proptest::collection::vec((0u8..6, 0u8..6, 0u8..6), 1..60),
            real in proptest::collection::vec((-2.0f64..3.0, -2.0f64..3.0, -2.0f64..3.0), 0..60),
        ) {
            let r = [3.5, 3.5, 3.5];
            let pts: Vec<[f64; 3]> = grid
                .iter()
                .map(|&(a, b, c)| [a as f64 * 0.5, b as f64 * 0.5, c as f64 * 0.5])
                .chain(real.iter().map(|&(a, b, c)| [a, b, c]))
                .collect();
            let (fast, slow) = (hv3(pts.clone(), r), hv3_by_slices(&pts, r));
            prop_assert!((fast - slow).abs() <= 1e-12 * slow.abs().max(1.0), "{fast} vs {slow}");
        }
    }

    proptest! {
        #[test]
        fn sort_matches_brute_force(points in proptest::collection::vec((0u8..6, 0u8..6, 0u8..3, 0u8..4), 1..40)) {
            let pop: Vec<Evaluation> = points.iter().map(|&(a, b, c, v)| ev(vec![a as f64, b as f64, c as f64], if v == 0 { 0.0 } else { v as f64 })).collect();
            let fronts = non_dominated_sort(&pop);
            let ranks = brute_fronts(&pop);
            for (r, front) in fronts.iter().enumerate() {
                for &i in front {
                    prop_assert_eq!(ranks[i], r);
                }
            }
            prop_assert_eq!(fronts.iter().map(Vec::len).sum::<usize>(), pop.len());
        }

        /// With ties (coarse values, 2–5 objectives), the crowding distances are bit for bit
        /// those of the plain version: a stable sort per objective, ties kept in the previous
        /// objective's order, reading each member's objectives where they are.
        #[test]
        fn crowding_keeps_the_stable_sort_order_of_ties(
            m in 2usize..=5,
            rows in proptest::collection::vec(proptest::collection::vec(0u8..4, 5), 3..40),
        ) {
            let pop: Vec<Evaluation> = rows
                .iter()
                .map(|o| ev(o[..m].iter().map(|&x| x as f64).collect(), 0.0))
                .collect();
            let front: Vec<usize> = (0..pop.len()).rev().collect();
            let n = front.len();
            let mut plain = vec![0.0; n];
            let mut order: Vec<usize> = (0..n).collect();
            for k in 0..m {
                let obj = |i: usize| pop[front[i]].objectives[k];
                order.sort_by(|&a, &b| obj(a).total_cmp(&obj(b)));
                let (lo, hi) = (obj(order[0]), obj(order[n - 1]));
                plain[order[0]] = f64::INFINITY;
                plain[order[n - 1]] = f64::INFINITY;
                if hi - lo > 0.0 {
                    for w in 1..n - 1 {
                        plain[order[w]] += (obj(order[w + 1]) - obj(order[w - 1])) / (hi - lo);
                    }
                }
            }
            let fast = crowding_distance(&pop, &front);
            prop_assert_eq!(
                fast.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
                plain.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
            );
        }

        #[test]
        fn crowding_matches_brute_force(points in proptest::collection::vec((0.0f64..10.0, 0.0f64..10.0), 3..30)) {
            let pop: Vec<Evaluation> = points.iter().map(|&(a, b)| ev(vec![a, b], 0.0)).collect();
            let front: Vec<usize> = (0..pop.len()).collect();
            let d = crowding_distance(&pop, &front);
            for i in 0..pop.len() {
                let mut expected = 0.0;
                let mut infinite = false;
                for k in 0..2 {
                    let v = pop[i].objectives[k];
                    let (lo, hi) = pop.iter().map(|p| p.objectives[k]).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(x), h.max(x)));
                    // Neighbours in sorted order; ties make the neighbour ambiguous, so skip those cases.
                    let ties = pop.iter().filter(|p| p.objectives[k] == v).count();
                    prop_assume!(ties == 1);
                    let below = pop.iter().map(|p| p.objectives[k]).filter(|&x| x < v).fold(f64::NEG_INFINITY, f64::max);
                    let above = pop.iter().map(|p| p.objectives[k]).filter(|&x| x > v).fold(f64::INFINITY, f64::min);
                    if below == f64::NEG_INFINITY || above == f64::INFINITY { infinite = true; } else { expected += (above - below) / (hi - lo); }
                }
                if infinite { prop_assert!(d[i].is_infinite()); } else { prop_assert!((d[i] - expected).abs() < 1e-9); }
            }
        }
    }
}
