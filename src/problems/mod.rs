//! The optimisation problems: the paper's constrained test problems (CONSTR, TNK, BNH, SRN),
//! ZDT1–ZDT3 and the scalable DTLZ1/DTLZ2 (any number of objectives), each with a reference
//! front built here, and the suspension problem of SPEC §6 that evaluates a population in one
//! backend call.

pub mod suspension;

use crate::error::{Error, Result};
use crate::optim::pareto::non_dominated_2d;
use crate::optim::{Evaluation, Problem};
use std::f64::consts::PI;

/// A test problem with known bounds, constraints and front.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TestProblem {
    Constr,
    Tnk,
    Bnh,
    Srn,
    Zdt1,
    Zdt2,
    Zdt3,
    /// DTLZ1 with M objectives and M + 4 variables: linear front Σ f = 1/2.
    Dtlz1(usize),
    /// DTLZ2 with M objectives and M + 9 variables: spherical front Σ f² = 1.
    Dtlz2(usize),
}

pub const TEST_PROBLEMS: [&str; 9] = [
    "constr", "tnk", "bnh", "srn", "zdt1", "zdt2", "zdt3", "dtlz1", "dtlz2",
];

/// The most objectives a DTLZ problem may have here.
pub const MAX_DTLZ_OBJECTIVES: usize = 30;

impl TestProblem {
    /// The problem called `name`; `objectives` is for the scalable DTLZ problems (default 3)
    /// and must be 2 or absent for the others.
    pub fn from_name(name: &str, objectives: Option<usize>) -> Result<Self> {
        let scalable = |make: fn(usize) -> Self| -> Result<Self> {
            let m = objectives.unwrap_or(3);
            if !(2..=MAX_DTLZ_OBJECTIVES).contains(&m) {
                return Err(Error::Invalid(format!(
                    "--objectives {m} is not valid for {name}: expected 2 to {MAX_DTLZ_OBJECTIVES}"
                )));
            }
            Ok(make(m))
        };
        let fixed = |p: Self| -> Result<Self> {
            match objectives {
                Some(m) if m != 2 => Err(Error::Invalid(format!(
                    "--objectives {m} is not valid for {name}, which has 2 objectives; dtlz1 and dtlz2 take any number"
                ))),
                _ => Ok(p),
            }
        };
        match name.to_ascii_lowercase().as_str() {
            "constr" => fixed(Self::Constr),
            "tnk" => fixed(Self::Tnk),
            "bnh" => fixed(Self::Bnh),
            "srn" => fixed(Self::Srn),
            "zdt1" => fixed(Self::Zdt1),
            "zdt2" => fixed(Self::Zdt2),
            "zdt3" => fixed(Self::Zdt3),
            "dtlz1" => scalable(Self::Dtlz1),
            "dtlz2" => scalable(Self::Dtlz2),
            other => Err(Error::Invalid(format!(
                "unknown problem `{other}`: expected one of {}",
                TEST_PROBLEMS.join(", ")
            ))),
        }
    }

    /// Number of objectives.
    pub fn objectives(self) -> usize {
        match self {
            Self::Dtlz1(m) | Self::Dtlz2(m) => m,
            _ => 2,
        }
    }

    fn n_var(self) -> usize {
        match self {
            Self::Zdt1 | Self::Zdt2 | Self::Zdt3 => 30,
            Self::Dtlz1(m) => m + 4,
            Self::Dtlz2(m) => m + 9,
            _ => 2,
        }
    }

    /// Hypervolume reference point (issue #4's fixed points; for DTLZ just beyond the front's
    /// nadir, 1/2 and 1).
    pub fn reference_point(self) -> Vec<f64> {
        match self {
            Self::Bnh => vec![150.0, 55.0],
            Self::Tnk => vec![1.2, 1.2],
            Self::Srn => vec![250.0, 20.0],
            Self::Constr => vec![1.1, 10.0],
            Self::Dtlz1(m) => vec![0.6; m],
            Self::Dtlz2(m) => vec![1.1; m],
            _ => vec![1.1, 1.1],
        }
    }

    /// Objectives and constraints `g_i ≤ 0` at `x`.
    pub fn eval(self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        if let Self::Dtlz1(m) | Self::Dtlz2(m) = self {
            return (dtlz(self, m, x), Vec::new());
        }
        let ([a, b], g) = self.eval2(x);
        (vec![a, b], g)
    }

    /// The two-objective problems.
    fn eval2(self, x: &[f64]) -> ([f64; 2], Vec<f64>) {
        match self {
            Self::Constr => (
                [x[0], (1.0 + x[1]) / x[0]],
                vec![6.0 - (9.0 * x[0] + x[1]), 1.0 - (9.0 * x[0] - x[1])],
            ),
            Self::Tnk => (
                [x[0], x[1]],
                vec![
                    -(x[0] * x[0] + x[1] * x[1] - 1.0 - 0.1 * (16.0 * x[0].atan2(x[1])).cos()),
                    (x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2) - 0.5,
                ],
            ),
            Self::Bnh => (
                [
                    4.0 * x[0] * x[0] + 4.0 * x[1] * x[1],
                    (x[0] - 5.0).powi(2) + (x[1] - 5.0).powi(2),
                ],
                vec![
                    (x[0] - 5.0).powi(2) + x[1] * x[1] - 25.0,
                    7.7 - ((x[0] - 8.0).powi(2) + (x[1] + 3.0).powi(2)),
                ],
            ),
            // Standard SRN (Srinivas & Deb 1994): f1 uses (x2 − 1)², not the paper's (x2 − 2)².
            Self::Srn => (
                [
                    2.0 + (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
                    9.0 * x[0] - (x[1] - 1.0).powi(2),
                ],
                vec![x[0] * x[0] + x[1] * x[1] - 225.0, x[0] - 3.0 * x[1] + 10.0],
            ),
            Self::Zdt1 | Self::Zdt2 | Self::Zdt3 => {
                let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64;
                let r = x[0] / g;
                let h = match self {
                    Self::Zdt1 => 1.0 - r.sqrt(),
                    Self::Zdt2 => 1.0 - r * r,
                    _ => 1.0 - r.sqrt() - r * (10.0 * PI * x[0]).sin(),
                };
                ([x[0], g * h], Vec::new())
            }
            Self::Dtlz1(_) | Self::Dtlz2(_) => unreachable!("eval handles DTLZ"),
        }
    }

    /// The Pareto front: analytic for ZDT (g = 1), otherwise a dense grid of the decision
    /// space filtered to its feasible non-dominated points, which also captures fronts that
    /// lie on a constraint boundary (as part of SRN's does on g2).
    pub fn reference_front(self) -> Vec<Vec<f64>> {
        if let Self::Dtlz1(m) | Self::Dtlz2(m) = self {
            return dtlz_front(self, m);
        }
        if let Some(front) = self.analytic_front() {
            return front;
        }
        self.grid_front()
    }

    /// The analytic Pareto front where it is textbook (Deb 2001): BNH's set is x1 = x2 ∈ [0, 3]
    /// then x2 = 3, x1 ∈ [3, 5]; CONSTR's lies on g1 (x2 = 6 − 9x1, x1 ∈ [7/18, 2/3]) then
    /// on x2 = 0 (x1 ∈ [2/3, 1]). A test holds both to the grid front.
    pub fn analytic_front(self) -> Option<Vec<Vec<f64>>> {
        let n = 2000;
        let t = |i: usize| i as f64 / n as f64;
        let xs: Vec<[f64; 2]> = match self {
            Self::Bnh => (0..=n)
                .map(|i| [3.0 * t(i), 3.0 * t(i)])
                .chain((1..=n).map(|i| [3.0 + 2.0 * t(i), 3.0]))
                .collect(),
            Self::Constr => (0..=n)
                .map(|i| {
                    let x1 = 7.0 / 18.0 + (2.0 / 3.0 - 7.0 / 18.0) * t(i);
                    [x1, 6.0 - 9.0 * x1]
                })
                .chain((1..=n).map(|i| [2.0 / 3.0 + t(i) / 3.0, 0.0]))
                .collect(),
            _ => return None,
        };
        Some(
            non_dominated_2d(xs.iter().map(|x| self.eval2(x).0).collect())
                .into_iter()
                .map(|p| p.to_vec())
                .collect(),
        )
    }

    /// The front from a dense grid of the decision space (see [`TestProblem::reference_front`]).
    pub fn grid_front(self) -> Vec<Vec<f64>> {
        let pts: Vec<[f64; 2]> = match self {
            Self::Zdt1 | Self::Zdt2 | Self::Zdt3 => {
                let mut x = vec![0.0; self.n_var()];
                (0..=2000)
                    .map(|i| {
                        x[0] = i as f64 / 2000.0;
                        self.eval2(&x).0
                    })
                    .collect()
            }
            _ => {
                // A 1001² grid of the decision space; feasible points are binned by f1 keeping
                // the lowest f2 per bin (only that one can be non-dominated within its bin),
                // which keeps the filter linear in the grid size.
                let (lo, hi) = self.bounds();
                let n = 1000;
                let bins = 20_000;
                let mut best: Vec<Option<[f64; 2]>> = vec![None; bins];
                let mut feasible = Vec::new();
                for i in 0..=n {
                    for j in 0..=n {
                        let x = [
                            lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64,
                            lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64,
                        ];
                        let (f, g) = self.eval2(&x);
                        if g.iter().all(|v| *v <= 0.0) {
                            feasible.push(f);
                        }
                    }
                }
                let (f_lo, f_hi) = feasible
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                        (a.min(p[0]), b.max(p[0]))
                    });
                let width = ((f_hi - f_lo) / bins as f64).max(f64::MIN_POSITIVE);
                for p in feasible {
                    let k = (((p[0] - f_lo) / width) as usize).min(bins - 1);
                    if best[k].is_none_or(|b| p[1] < b[1] || (p[1] == b[1] && p[0] < b[0])) {
                        best[k] = Some(p);
                    }
                }
                best.into_iter().flatten().collect()
            }
        };
        non_dominated_2d(pts)
            .into_iter()
            .map(|p| p.to_vec())
            .collect()
    }

    fn bounds(self) -> (Vec<f64>, Vec<f64>) {
        match self {
            Self::Constr => (vec![0.1, 0.0], vec![1.0, 5.0]),
            Self::Tnk => (vec![0.0, 0.0], vec![PI, PI]),
            Self::Bnh => (vec![0.0, 0.0], vec![5.0, 3.0]),
            Self::Srn => (vec![-20.0, -20.0], vec![20.0, 20.0]),
            _ => (vec![0.0; self.n_var()], vec![1.0; self.n_var()]),
        }
    }
}

/// DTLZ1 and DTLZ2 (Deb, Thiele, Laumanns & Zitzler 2002) with k = n − M + 1 distance
/// variables: f_j = (1 + g)·h_j(x_1 … x_{M−1}).
fn dtlz(p: TestProblem, m: usize, x: &[f64]) -> Vec<f64> {
    use std::f64::consts::FRAC_PI_2;
    let tail = &x[m - 1..];
    let linear = matches!(p, TestProblem::Dtlz1(_));
    let g = if linear {
        100.0
            * (tail.len() as f64
                + tail
                    .iter()
                    .map(|v| (v - 0.5).powi(2) - (20.0 * PI * (v - 0.5)).cos())
                    .sum::<f64>())
    } else {
        tail.iter().map(|v| (v - 0.5).powi(2)).sum()
    };
    (0..m)
        .map(|j| {
            // Objective j uses x_1 … x_{M−1−j} whole and x_{M−j} complemented (j ≥ 1).
            let whole = m - 1 - j;
            let mut f = if linear { 0.5 * (1.0 + g) } else { 1.0 + g };
            for &v in &x[..whole] {
                f *= if linear { v } else { (v * FRAC_PI_2).cos() };
            }
            if j > 0 {
                let v = x[whole];
                f *= if linear {
                    1.0 - v
                } else {
                    (v * FRAC_PI_2).sin()
                };
            }
            f
        })
        .collect()
}

/// The analytic DTLZ front at a Das–Dennis lattice of at most 5 000 points: the simplex
/// Σ f = 1/2 (DTLZ1) or the unit sphere's positive orthant (DTLZ2).
fn dtlz_front(p: TestProblem, m: usize) -> Vec<Vec<f64>> {
    use crate::optim::directions::{das_dennis, lattice_size};
    let mut parts = 1;
    while lattice_size(m, parts + 1) <= 5000 {
        parts += 1;
    }
    das_dennis(m, parts)
        .into_iter()
        .map(|d| match p {
            TestProblem::Dtlz1(_) => d.into_iter().map(|v| 0.5 * v).collect(),
            _ => {
                let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                d.into_iter().map(|v| v / norm).collect()
            }
        })
        .collect()
}

impl Problem for TestProblem {
    fn name(&self) -> String {
        match self {
            Self::Dtlz1(m) => format!("DTLZ1 ({m} objectives)"),
            Self::Dtlz2(m) => format!("DTLZ2 ({m} objectives)"),
            other => format!("{other:?}").to_uppercase(),
        }
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        TestProblem::bounds(*self)
    }
    fn objective_count(&self) -> usize {
        self.objectives()
    }
    fn reference_point(&self) -> Option<Vec<f64>> {
        Some(TestProblem::reference_point(*self))
    }
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>> {
        Ok(xs
            .iter()
            .map(|x| {
                let (f, g) = self.eval(x);
                Evaluation::new(f, g.iter().map(|v| v.max(0.0)).sum())
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_fronts_match_the_grid_fronts() {
        use crate::optim::pareto::igd;
        for p in [TestProblem::Bnh, TestProblem::Constr] {
            let analytic = p.analytic_front().unwrap();
            let grid = p.grid_front();
            // Both ways: the grid finds no front the formula misses, and vice versa.
            let (a, b) = (igd(&analytic, &grid), igd(&grid, &analytic));
            let scale = if p == TestProblem::Bnh { 100.0 } else { 5.0 };
            assert!(a < 2e-3 * scale && b < 2e-3 * scale, "{p:?}: {a} {b}");
        }
    }

    #[test]
    fn dtlz_optima_lie_on_their_analytic_fronts() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for m in [2, 3, 5, 7] {
            for p in [TestProblem::Dtlz1(m), TestProblem::Dtlz2(m)] {
                let n = p.n_var();
                assert_eq!(
                    n,
                    if matches!(p, TestProblem::Dtlz1(_)) {
                        m + 4
                    } else {
                        m + 9
                    }
                );
                for _ in 0..50 {
                    // Distance variables at 0.5 make g = 0: the point is Pareto-optimal.
                    let mut x: Vec<f64> = (0..n).map(|_| rng.random()).collect();
                    x[m - 1..].iter_mut().for_each(|v| *v = 0.5);
                    let (f, g) = p.eval(&x);
                    assert!(g.is_empty() && f.len() == m);
                    let on_front = match p {
                        TestProblem::Dtlz1(_) => f.iter().sum::<f64>() - 0.5,
                        _ => f.iter().map(|v| v * v).sum::<f64>() - 1.0,
                    };
                    assert!(on_front.abs() < 1e-12, "{p:?} {f:?}");
                }
                // Away from 0.5, g > 0 lifts the point off the front.
                let (f, _) = p.eval(&vec![0.3; n]);
                let level = match p {
                    TestProblem::Dtlz1(_) => f.iter().sum::<f64>() / 0.5,
                    _ => f.iter().map(|v| v * v).sum::<f64>().sqrt(),
                };
                assert!(level > 1.0 + 1e-6, "{p:?}");
                for q in p.reference_front() {
                    let on = match p {
                        TestProblem::Dtlz1(_) => q.iter().sum::<f64>() - 0.5,
                        _ => q.iter().map(|v| v * v).sum::<f64>() - 1.0,
                    };
                    assert!(on.abs() < 1e-12);
                }
            }
        }
        assert!(TestProblem::from_name("dtlz2", Some(1)).is_err());
        assert!(TestProblem::from_name("zdt1", Some(3)).is_err());
        assert_eq!(
            TestProblem::from_name("DTLZ1", None).unwrap(),
            TestProblem::Dtlz1(3)
        );
    }

    #[test]
    fn reference_fronts_are_sane() {
        // ZDT1's front ends at (0, 1) and (1, 0).
        let z = TestProblem::Zdt1.reference_front();
        assert_eq!(z.first().unwrap(), &vec![0.0, 1.0]);
        assert!((z.last().unwrap()[1]).abs() < 1e-12);
        // BNH's front runs from (0, 50) to about (136, 4).
        let b = TestProblem::Bnh.reference_front();
        assert!((b[0][1] - 50.0).abs() < 1e-9);
        assert!(b.last().unwrap()[0] > 130.0);
        // SRN's grid front includes the part on the g2 boundary (x1 − 3x2 + 10 = 0).
        let s = TestProblem::Srn.reference_front();
        assert!(s.iter().any(|p| p[1] < -200.0) && s.iter().any(|p| p[1] > 0.0));
    }
}
