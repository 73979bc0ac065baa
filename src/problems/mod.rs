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
                let (lo, hi) = self.bounds();
                let n = 1200;
                let mut pts = Vec::with_capacity(n * n);
                for i in 0..=n {
                    for j in 0..=n {
                        let x = [
                            lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64,
                            lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64,
                        ];
                        let (f, g) = self.eval(&x);
                        if g.iter().all(|v| *v <= 0.0) {
                            pts.push(f);
                        }
                    }
                }
                pts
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
