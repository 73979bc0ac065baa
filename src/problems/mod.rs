//! The optimisation problems: the paper's constrained test problems (CONSTR, TNK, BNH, SRN)
//! and ZDT1–ZDT3, each with a reference front built here, and the suspension problem of
//! SPEC §6 that evaluates a population in one backend call.

pub mod suspension;

use crate::error::{Error, Result};
use crate::optim::pareto::non_dominated_2d;
use crate::optim::{Evaluation, Problem};
use std::f64::consts::PI;

/// A two-objective test problem with known bounds, constraints and front.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TestProblem {
    Constr,
    Tnk,
    Bnh,
    Srn,
    Zdt1,
    Zdt2,
    Zdt3,
}

pub const TEST_PROBLEMS: [&str; 7] = ["constr", "tnk", "bnh", "srn", "zdt1", "zdt2", "zdt3"];

impl TestProblem {
    pub fn from_name(name: &str) -> Result<Self> {
        Ok(match name.to_ascii_lowercase().as_str() {
            "constr" => Self::Constr,
            "tnk" => Self::Tnk,
            "bnh" => Self::Bnh,
            "srn" => Self::Srn,
            "zdt1" => Self::Zdt1,
            "zdt2" => Self::Zdt2,
            "zdt3" => Self::Zdt3,
            other => {
                return Err(Error::Invalid(format!(
                    "unknown problem `{other}`: expected one of {}",
                    TEST_PROBLEMS.join(", ")
                )))
            }
        })
    }

    fn n_var(self) -> usize {
        match self {
            Self::Zdt1 | Self::Zdt2 | Self::Zdt3 => 30,
            _ => 2,
        }
    }

    /// Hypervolume reference point (issue #4's fixed points).
    pub fn reference_point(self) -> [f64; 2] {
        match self {
            Self::Bnh => [150.0, 55.0],
            Self::Tnk => [1.2, 1.2],
            Self::Srn => [250.0, 20.0],
            Self::Constr => [1.1, 10.0],
            _ => [1.1, 1.1],
        }
    }

    /// Objectives and constraints `g_i ≤ 0` at `x`.
    pub fn eval(self, x: &[f64]) -> ([f64; 2], Vec<f64>) {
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
        }
    }

    /// The Pareto front: analytic for ZDT (g = 1), otherwise a dense grid of the decision
    /// space filtered to its feasible non-dominated points, which also captures fronts that
    /// lie on a constraint boundary (as part of SRN's does on g2).
    pub fn reference_front(self) -> Vec<Vec<f64>> {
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
            non_dominated_2d(xs.iter().map(|x| self.eval(x).0).collect())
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
                        self.eval(&x).0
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
                        let (f, g) = self.eval(&x);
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
            _ => (vec![0.0; 30], vec![1.0; 30]),
        }
    }
}

impl Problem for TestProblem {
    fn name(&self) -> String {
        format!("{self:?}").to_uppercase()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        TestProblem::bounds(*self)
    }
    fn objective_count(&self) -> usize {
        2
    }
    fn reference_point(&self) -> Option<Vec<f64>> {
        Some(TestProblem::reference_point(*self).to_vec())
    }
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>> {
        Ok(xs
            .iter()
            .map(|x| {
                let (f, g) = self.eval(x);
                Evaluation::new(f.to_vec(), g.iter().map(|v| v.max(0.0)).sum())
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
