//! The 8-DoF quarter-car + seat + driver model (SPEC §1): its 25 named parameters, the
//! reference equations of motion, one RK4 step, and the checks that refuse non-physical
//! parameters or a time step RK4 cannot integrate stably.
//!
//! # State in relative coordinates
//! Every backend integrates the same 16 states: `pos[0] = x_us` (absolute unsprung
//! displacement, m), `pos[i] = x_i − x_{i−1}` for `i = 1..7` (the deflection of the element
//! below body `i`, m) and `vel[i] = v_i` (absolute velocities, m/s). This is a linear change of
//! variables of SPEC §1's absolute displacements, and RK4 commutes with linear changes of
//! variables, so in exact arithmetic the results are identical. It matters in f32: element
//! deflections of ~1e-5 m would otherwise be the difference of two ~5e-2 m road heights.
//! The WGSL twin of [`derivatives`] and [`rk4_step`] lives in `shaders/simulate.wgsl`.

use crate::equations::{self, Coefficients, Motion, Steps};
use crate::error::{number, Error};
use nalgebra::SMatrix;

/// Number of bodies (degrees of freedom).
pub const DOF: usize = 8;
/// Number of named parameters.
pub const PARAM_COUNT: usize = 25;

/// The public names of the 25 parameters, in storage order. These names are the config
/// keys, CSV columns and `--set` names everywhere.
pub const PARAM_NAMES: [&str; PARAM_COUNT] = [
    "m_us", "m_s", "m_f", "m_c", "m_tp", "m_lt", "m_ut", "m_h", "k_t", "k_tnl", "k_s", "k_snl",
    "c_s", "k_f", "c_f", "k_c", "c_c", "k_tp", "c_tp", "k_lt", "c_lt", "k_ut", "c_ut", "k_h",
    "c_h",
];

/// Units of each parameter, in [`PARAM_NAMES`] order.
pub const PARAM_UNITS: [&str; PARAM_COUNT] = [
    "kg", "kg", "kg", "kg", "kg", "kg", "kg", "kg", "N/m", "N/m²", "N/m", "N/m³", "N·s/m", "N/m",
    "N·s/m", "N/m", "N·s/m", "N/m", "N·s/m", "N/m", "N·s/m", "N/m", "N·s/m", "N/m", "N·s/m",
];

/// The physical range of each parameter, `(lowest, highest)`, in [`PARAM_NAMES`] order and
/// its unit. Values outside are refused: no road vehicle, seat or person has them, and past
/// them the stability check's eigenvalues lose all precision. Masses from 1 g (a cushion
/// layer) to 100 t; stiffnesses up to 10⁹ N/m (a steel bump stop is ~10⁸); dampings up to
/// 10⁷ N·s/m; the tyre must have stiffness (k_t ≥ 1 N/m) and its quadratic term hardens
/// (k_tnl ≥ 0) as SPEC §1's model does; the cubic spring k_snl up to 10¹² N/m³ (the paper's is
/// 2.35·10⁶). A test holds the paper's design inside every range.
pub const PARAM_RANGES: [(f64, f64); PARAM_COUNT] = {
    const MASS: (f64, f64) = (1e-3, 1e5);
    const STIFF: (f64, f64) = (0.0, 1e9);
    const DAMP: (f64, f64) = (0.0, 1e7);
    [
        MASS,
        MASS,
        MASS,
        MASS,
        MASS,
        MASS,
        MASS,
        MASS,        // m_us … m_h
        (1.0, 1e9),  // k_t
        (0.0, 1e10), // k_tnl
        STIFF,       // k_s
        (0.0, 1e12), // k_snl
        DAMP,        // c_s
        STIFF,
        DAMP,
        STIFF,
        DAMP,
        STIFF,
        DAMP,
        STIFF,
        DAMP,
        STIFF,
        DAMP,
        STIFF,
        DAMP, // k_f … c_h
    ]
};

/// The seed paper's values (SPEC §1), in [`PARAM_NAMES`] order.
pub const PAPER_VALUES: [f64; PARAM_COUNT] = [
    40.0,      // m_us: unsprung mass (kg)
    290.0,     // m_s: sprung mass, a quarter of the body (kg)
    15.0,      // m_f: seat frame (kg)
    1.0,       // m_c: seat cushion, "the seat" of every metric (kg)
    12.78,     // m_tp: thigh and pelvis (kg)
    8.62,      // m_lt: lower torso (kg)
    28.49,     // m_ut: upper torso and chest (kg)
    5.31,      // m_h: head and neck (kg)
    190_000.0, // k_t: tyre stiffness (N/m)
    285_000.0, // k_tnl: quadratic tyre stiffness, 1.5·k_t (N/m²)
    23_500.0,  // k_s: suspension stiffness (N/m)
    2.35e6,    // k_snl: cubic suspension stiffness, 100·k_s (N/m³)
    700.0,     // c_s: suspension damping (N·s/m)
    31_000.0,  // k_f: seat frame stiffness (N/m)
    830.0,     // c_f: seat frame damping (N·s/m)
    18_000.0,  // k_c: cushion stiffness (N/m)
    200.0,     // c_c: cushion damping (N·s/m)
    90_000.0,  // k_tp: thigh/pelvis stiffness (N/m)
    2_064.0,   // c_tp: thigh/pelvis damping (N·s/m)
    162_800.0, // k_lt: lumbar spine stiffness (N/m)
    4_585.0,   // c_lt: lumbar spine damping (N·s/m)
    183_000.0, // k_ut: thoracic spine stiffness (N/m)
    4_750.0,   // c_ut: thoracic spine damping (N·s/m)
    310_000.0, // k_h: cervical spine stiffness (N/m)
    400.0,     // c_h: cervical spine damping (N·s/m)
];

/// Index of a parameter in [`Params::values`]. Named after the public names.
pub mod p {
    pub const M_US: usize = 0;
    pub const M_S: usize = 1;
    pub const M_F: usize = 2;
    pub const M_C: usize = 3;
    pub const M_TP: usize = 4;
    pub const M_LT: usize = 5;
    pub const M_UT: usize = 6;
    pub const M_H: usize = 7;
    pub const K_T: usize = 8;
    pub const K_TNL: usize = 9;
    pub const K_S: usize = 10;
    pub const K_SNL: usize = 11;
    pub const C_S: usize = 12;
    pub const K_F: usize = 13;
    pub const C_F: usize = 14;
    pub const K_C: usize = 15;
    pub const C_C: usize = 16;
    pub const K_TP: usize = 17;
    pub const C_TP: usize = 18;
    pub const K_LT: usize = 19;
    pub const C_LT: usize = 20;
    pub const K_UT: usize = 21;
    pub const C_UT: usize = 22;
    pub const K_H: usize = 23;
    pub const C_H: usize = 24;
}

/// Index of each body in the state vectors, bottom to top.
pub mod body {
    pub const UNSPRUNG: usize = 0;
    pub const SPRUNG: usize = 1;
    pub const FRAME: usize = 2;
    /// The cushion: "the seat" of every metric.
    pub const SEAT: usize = 3;
    pub const THIGH_PELVIS: usize = 4;
    pub const LOWER_TORSO: usize = 5;
    pub const UPPER_TORSO: usize = 6;
    pub const HEAD: usize = 7;
}

/// Index of the masses in storage order (bodies `us, s, f, c, tp, lt, ut, h`).
pub const MASS_INDEX: [usize; DOF] = [
    p::M_US,
    p::M_S,
    p::M_F,
    p::M_C,
    p::M_TP,
    p::M_LT,
    p::M_UT,
    p::M_H,
];
/// Linear stiffness of the element below body `i` (`i = 0` is the tyre).
pub const STIFFNESS_INDEX: [usize; DOF] = [
    p::K_T,
    p::K_S,
    p::K_F,
    p::K_C,
    p::K_TP,
    p::K_LT,
    p::K_UT,
    p::K_H,
];
/// Damping of the element below body `i`; the tyre (`i = 0`) has none.
pub const DAMPING_INDEX: [Option<usize>; DOF] = [
    None,
    Some(p::C_S),
    Some(p::C_F),
    Some(p::C_C),
    Some(p::C_TP),
    Some(p::C_LT),
    Some(p::C_UT),
    Some(p::C_H),
];

/// Index of a parameter by its public name.
pub fn param_index(name: &str) -> Option<usize> {
    PARAM_NAMES.iter().position(|n| *n == name)
}

/// One design: the 25 parameters in [`PARAM_NAMES`] order, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub values: [f64; PARAM_COUNT],
}

impl Default for Params {
    /// The paper's design (SPEC §1), the "classical" design of Table 4.
    fn default() -> Self {
        Self {
            values: PAPER_VALUES,
        }
    }
}

/// The parameters the linear model sets to 0 whatever they are given ([`Params::linearised`]).
pub const NONLINEAR_PARAMS: [usize; 2] = [p::K_TNL, p::K_SNL];

/// The refusal of `what` (a `--set`, a designs column, a key) that gives one of
/// [`NONLINEAR_PARAMS`] to the linear model, where it would be silently lost.
pub fn lost_on_the_linear_model(what: &str) -> Error {
    Error::Invalid(format!(
        "{what} has no effect on the linear model (--linear, or `simulation.linear` in the \
         config), which sets k_tnl and k_snl to 0: drop one"
    ))
}

impl Params {
    pub fn get(&self, index: usize) -> f64 {
        self.values[index]
    }

    pub fn set(&mut self, index: usize, value: f64) {
        self.values[index] = value;
    }

    /// The same design with the tyre and suspension nonlinearities switched off.
    pub fn linearised(mut self) -> Self {
        for i in NONLINEAR_PARAMS {
            self.values[i] = 0.0;
        }
        self
    }

    /// Refuses values outside [`PARAM_RANGES`] (NaN and infinities included), naming the
    /// parameter and its range.
    pub fn validate(&self) -> Result<(), Error> {
        for (i, &v) in self.values.iter().enumerate() {
            let (lo, hi) = PARAM_RANGES[i];
            if !(v >= lo && v <= hi) {
                return Err(Error::Param {
                    name: PARAM_NAMES[i].into(),
                    value: v,
                    valid: format!(
                        "{} to {} {} (the physical range of this parameter)",
                        number(lo),
                        number(hi),
                        PARAM_UNITS[i]
                    ),
                });
            }
        }
        Ok(())
    }
}

/// The integrator state in f64 (see the module doc for the coordinates):
/// `pos = [x_us, x_s − x_us, x_f − x_s, x_c − x_f, x_tp − x_c, x_lt − x_tp, x_ut − x_lt,
/// x_h − x_ut]` (m) and the absolute vertical velocities `vel = v_us … v_h` (m/s). At rest on
/// the road (SPEC §3) is [`Motion::at_rest`].
pub type State = Motion<f64>;

impl State {
    /// Absolute displacements `x_us … x_h` (m).
    pub fn displacements(&self) -> [f64; DOF] {
        let mut x = [0.0; DOF];
        let mut acc = 0.0;
        for i in 0..DOF {
            acc += self.pos[i];
            x[i] = acc;
        }
        x
    }
}

/// Accelerations `a_us … a_h` (m/s²) for the state and the road height `road` (m): SPEC §1's
/// equations, the f64 instance of [`crate::equations::accelerations`].
pub fn derivatives(params: &Params, state: &State, road: f64) -> [f64; DOF] {
    equations::accelerations(&Coefficients::of(params), &state.pos, &state.vel, road)
}

/// One classical RK4 step of length `dt` (s). `road` holds the road height (m) at `t_n`,
/// `t_n + dt/2` and `t_n + dt`. Returns the new state and the k1 accelerations, which are
/// sample n's accelerations (SPEC §3): the f64 instance of [`crate::equations::rk4_step`].
pub fn rk4_step(params: &Params, state: &State, road: [f64; 3], dt: f64) -> (State, [f64; DOF]) {
    let mut next = *state;
    let mut k1 = [0.0; DOF];
    let co = Coefficients::of(params);
    equations::rk4_step(&co, &mut next, road, &Steps::new(dt, &co), |_, a| k1 = *a);
    (next, k1)
}

/// Mass, damping and stiffness matrices `(M, C, K)` of the model linearised about a
/// deflection of `d_t` (tyre, m) and `d_s` (suspension, m), in absolute coordinates. The tyre's
/// road coupling is `K[0][0] = k_t,eff` times the road height on the right-hand side.
pub fn linear_matrices(
    params: &Params,
    d_t: f64,
    d_s: f64,
) -> (
    SMatrix<f64, DOF, DOF>,
    SMatrix<f64, DOF, DOF>,
    SMatrix<f64, DOF, DOF>,
) {
    let v = &params.values;
    let mut m = SMatrix::<f64, DOF, DOF>::zeros();
    let mut c = SMatrix::<f64, DOF, DOF>::zeros();
    let mut k = SMatrix::<f64, DOF, DOF>::zeros();
    for i in 0..DOF {
        m[(i, i)] = v[MASS_INDEX[i]];
    }
    // Tyre: restoring force −(k_t − 2·k_tnl·d_t)·d_t to first order.
    k[(0, 0)] += v[p::K_T] - 2.0 * v[p::K_TNL] * d_t;
    for i in 1..DOF {
        let ki = if i == 1 {
            v[p::K_S] + 3.0 * v[p::K_SNL] * d_s * d_s
        } else {
            v[STIFFNESS_INDEX[i]]
        };
        let ci = v[DAMPING_INDEX[i].expect("body elements are damped")];
        for (mat, val) in [(&mut k, ki), (&mut c, ci)] {
            mat[(i, i)] += val;
            mat[(i - 1, i - 1)] += val;
            mat[(i, i - 1)] -= val;
            mat[(i - 1, i)] -= val;
        }
    }
    (m, c, k)
}

/// Iterations the eigenvalue solver may take before a design is refused: far more than any
/// physical design needs (the paper's converges in well under 100), so the check ends in
/// bounded time whatever the input.
const MAX_EIGEN_ITERATIONS: usize = 2_000;

/// The eigenvalues λ that bound RK4's step: those of the system linearised at rest and at the
/// constraint limits (`max_tyre`, `max_susp`, m), so a design that stays inside its limits stays
/// stable, without the physically growing modes (Re λ > 0, a softening spring past its limit),
/// which no dt can fix and which a diverging run reports as NaN. Computed once per design.
pub fn stability_eigenvalues(
    params: &Params,
    max_tyre: f64,
    max_susp: f64,
) -> Result<Vec<nalgebra::Complex<f64>>, Error> {
    let refuse = |why: &str| {
        Error::Invalid(format!(
            "the RK4 stability check cannot judge this design ({why}): its parameters are outside what the model integrates"
        ))
    };
    let mut out = Vec::with_capacity(3 * 2 * DOF);
    for (d_t, d_s) in [(0.0, 0.0), (-max_tyre, max_susp), (max_tyre, max_susp)] {
        let (m, c, k) = linear_matrices(params, d_t, d_s);
        let m_inv = m
            .try_inverse()
            .ok_or_else(|| refuse("the mass matrix is singular"))?;
        let mut a = SMatrix::<f64, 16, 16>::zeros();
        for i in 0..DOF {
            a[(i, DOF + i)] = 1.0;
        }
        let mk = -m_inv * k;
        let mc = -m_inv * c;
        for i in 0..DOF {
            for j in 0..DOF {
                a[(DOF + i, j)] = mk[(i, j)];
                a[(DOF + i, DOF + j)] = mc[(i, j)];
            }
        }
        if a.iter().any(|v| !v.is_finite()) {
            return Err(refuse("the linearised system overflows"));
        }
        let schur = nalgebra::linalg::Schur::try_new(a, f64::EPSILON, MAX_EIGEN_ITERATIONS)
            .ok_or_else(|| refuse("the eigenvalue iteration did not converge"))?;
        for lambda in schur.complex_eigenvalues().iter() {
            if !(lambda.re.is_finite() && lambda.im.is_finite()) {
                return Err(refuse("an eigenvalue is not finite"));
            }
            if lambda.re <= 0.0 {
                out.push(*lambda);
            }
        }
    }
    Ok(out)
}

/// Radius r of the left half-disc `{|z| ≤ r, Re z ≤ 0}` inside RK4's stability region
/// `|R(z)| ≤ 1`; the largest such r is 2.6156… (found numerically; a test samples the disc).
const RK4_HALF_DISC_RADIUS: f64 = 2.6;

/// A sufficient condition for [`check_stable_dt`], about a microsecond per design where the
/// eigenvalues cost ~50 µs: true only when every decaying mode at the three linearisation
/// points certainly lies inside RK4's stability region at `dt`.
///
/// Why it holds: M is diagonal and positive, C and K symmetric, so with `y = M^½·x`
/// normalised, an eigenpair of `λ²M + λC + K` satisfies `λ² + γλ + κ = 0` with `γ = y*C̃y`
/// and `κ = y*K̃y` (`C̃ = M^-½·C·M^-½`, likewise K̃), real numbers within the eigenvalue ranges
/// of C̃ and K̃, which Gershgorin's discs bound. A complex root then has `|λ|² = κ ≤ k_hi`; a
/// real root with Re λ ≤ 0 has `|λ| ≤ (c_hi + √(c_hi² + 4·k_neg))/2`. When the larger of the
/// two, times dt, is within `RK4_HALF_DISC_RADIUS` (2.6), every mode with Re λ ≤ 0 is stable.
/// Otherwise (a step near the limit, or a design far from physical) the exact check decides.
pub fn certainly_stable(params: &Params, dt: f64, max_tyre: f64, max_susp: f64) -> bool {
    let v = &params.values;
    let mut inv_sqrt_mass = [0.0; DOF];
    for (w, &i) in inv_sqrt_mass.iter_mut().zip(&MASS_INDEX) {
        if !(v[i] > 0.0 && v[i].is_finite()) {
            return false;
        }
        *w = 1.0 / v[i].sqrt();
    }
    // Gershgorin's bounds on the eigenvalues of the mass-scaled symmetric matrix.
    let bounds = |a: &SMatrix<f64, DOF, DOF>| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..DOF {
            let centre = a[(i, i)] * inv_sqrt_mass[i] * inv_sqrt_mass[i];
            let radius: f64 = (0..DOF)
                .filter(|&j| j != i)
                .map(|j| (a[(i, j)] * inv_sqrt_mass[i] * inv_sqrt_mass[j]).abs())
                .sum();
            lo = lo.min(centre - radius);
            hi = hi.max(centre + radius);
        }
        (lo, hi)
    };
    // C does not depend on the linearisation point; K at rest comes with it.
    let (_, c, k_rest) = linear_matrices(params, 0.0, 0.0);
    let c_hi = bounds(&c).1.max(0.0);
    let (mut k_hi, mut k_neg) = (0.0f64, 0.0f64);
    for k in [
        k_rest,
        linear_matrices(params, -max_tyre, max_susp).2,
        linear_matrices(params, max_tyre, max_susp).2,
    ] {
        let (lo, hi) = bounds(&k);
        k_hi = k_hi.max(hi);
        k_neg = k_neg.max(-lo);
    }
    let radius = k_hi
        .sqrt()
        .max(0.5 * (c_hi + (c_hi * c_hi + 4.0 * k_neg).sqrt()));
    // NaN compares false, so a bound that overflowed leaves the decision to the exact check.
    radius * dt <= RK4_HALF_DISC_RADIUS
}

/// Largest `|R(λ·dt)|` over `eigenvalues`, where `R(z) = 1 + z + z²/2 + z³/6 + z⁴/24` is RK4's
/// amplification factor: RK4 is stable when it is at most 1.
pub fn rk4_amplification(eigenvalues: &[nalgebra::Complex<f64>], dt: f64) -> f64 {
    eigenvalues
        .iter()
        .map(|lambda| {
            let z = lambda * dt;
            let r = nalgebra::Complex::new(1.0, 0.0)
                + z
                + z * z / 2.0
                + z * z * z / 6.0
                + z * z * z * z / 24.0;
            r.norm()
        })
        .fold(0.0, f64::max)
}

/// Refuses a time step RK4 cannot integrate stably for this design: one whose amplification
/// factor exceeds 1 for some mode (see [`stability_eigenvalues`]). The error names the largest
/// stable dt found by bisection. Bounded in time for any finite input.
pub fn check_stable_dt(
    params: &Params,
    dt: f64,
    max_tyre: f64,
    max_susp: f64,
) -> Result<(), Error> {
    // A hair above 1 tolerates the eigen solver's rounding on modes right at the boundary.
    const TOLERANCE: f64 = 1.0 + 1e-9;
    if certainly_stable(params, dt, max_tyre, max_susp) {
        return Ok(());
    }
    let eigenvalues = stability_eigenvalues(params, max_tyre, max_susp)?;
    if rk4_amplification(&eigenvalues, dt) <= TOLERANCE {
        return Ok(());
    }
    let (mut lo, mut hi) = (0.0, dt);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if rk4_amplification(&eigenvalues, mid) <= TOLERANCE {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Err(Error::UnstableDt { dt, max_stable: lo })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_indices_agree() {
        assert_eq!(param_index("m_us"), Some(p::M_US));
        assert_eq!(param_index("c_c"), Some(p::C_C));
        assert_eq!(param_index("c_h"), Some(p::C_H));
        assert_eq!(param_index("k_x"), None);
    }

    #[test]
    fn paper_design_is_stable_at_default_dt_and_not_at_2ms() {
        let d = Params::default();
        check_stable_dt(&d, 0.5e-3, 0.058, 0.125).unwrap();
        let err = check_stable_dt(&d, 2e-3, 0.058, 0.125).unwrap_err();
        match err {
            // SPEC §1: the fastest mode decays at about 2 400 1/s, so dt ≲ 1.1 ms.
            Error::UnstableDt { max_stable, .. } => {
                assert!((0.9e-3..1.3e-3).contains(&max_stable), "{max_stable}")
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn the_paper_design_is_inside_every_range() {
        Params::default().validate().unwrap();
        for (i, (lo, hi)) in PARAM_RANGES.iter().enumerate() {
            assert!(
                lo <= &PAPER_VALUES[i] && &PAPER_VALUES[i] <= hi,
                "{}",
                PARAM_NAMES[i]
            );
        }
    }

    /// Values that once made the eigenvalue solver run without end are refused quickly.
    #[test]
    fn extreme_values_are_refused_in_bounded_time() {
        let started = std::time::Instant::now();
        for (i, v) in [
            (p::K_S, 1e150),
            (p::M_C, 1e-100),
            (p::M_C, 5e-324),
            (p::K_S, 1e308),
            (p::M_C, 1e308),
            (p::K_T, 0.0),
            (p::K_TNL, -1.0),
        ] {
            let mut d = Params::default();
            d.set(i, v);
            let msg = d.validate().unwrap_err().to_string();
            assert!(
                msg.contains(PARAM_NAMES[i]) && msg.contains("physical range"),
                "{msg}"
            );
        }
        // At the edges of the ranges the check still ends and says something definite.
        for i in 0..PARAM_COUNT {
            for v in [PARAM_RANGES[i].0, PARAM_RANGES[i].1] {
                let mut d = Params::default();
                d.set(i, v);
                let _ = check_stable_dt(&d, 0.5e-3, 1e308, 1e308);
                let _ = check_stable_dt(&d, 0.5e-3, 0.058, 0.125);
            }
        }
        assert!(started.elapsed().as_secs_f64() < 30.0);
    }

    #[test]
    fn the_half_disc_lies_inside_the_rk4_stability_region() {
        for a in 0..=2000 {
            let theta = std::f64::consts::FRAC_PI_2 * (1.0 + a as f64 / 1000.0);
            for r in 0..=400 {
                let z =
                    nalgebra::Complex::from_polar(RK4_HALF_DISC_RADIUS * r as f64 / 400.0, theta);
                let amp = (nalgebra::Complex::new(1.0, 0.0)
                    + z
                    + z * z / 2.0
                    + z * z * z / 6.0
                    + z * z * z * z / 24.0)
                    .norm();
                assert!(amp <= 1.0 + 1e-12, "|R({z})| = {amp}");
            }
        }
    }

    /// The cheap bound never passes a step the eigenvalues refuse, and it passes the paper's
    /// design and almost every random design at the default step.
    #[test]
    fn the_cheap_stability_bound_is_sufficient_and_usually_decides() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        assert!(certainly_stable(&Params::default(), 0.5e-3, 0.058, 0.125));
        let (mut certified, mut tried) = (0, 0);
        for _ in 0..3000 {
            let mut d = Params::default();
            for i in 0..PARAM_COUNT {
                // Within a factor of 20 either way of the paper's values, log-uniform.
                let f: f64 = rng.random_range(-3.0..3.0);
                d.set(i, PAPER_VALUES[i] * f.exp());
            }
            let dt = 1e-4 * rng.random_range(1.0..40.0f64);
            let Ok(eigs) = stability_eigenvalues(&d, 0.058, 0.125) else {
                continue;
            };
            if certainly_stable(&d, dt, 0.058, 0.125) {
                let amp = rk4_amplification(&eigs, dt);
                assert!(amp <= 1.0 + 1e-9, "{d:?} at dt {dt}: |R| = {amp}");
            }
            if rk4_amplification(&eigs, 0.5e-3) <= 1.0 {
                tried += 1;
                certified += certainly_stable(&d, 0.5e-3, 0.058, 0.125) as usize;
            }
        }
        assert!(certified * 10 > tried * 6, "{certified} of {tried}");
    }

    #[test]
    fn negative_mass_is_refused_by_name() {
        let mut d = Params::default();
        d.set(p::M_C, -1.0);
        let msg = d.validate().unwrap_err().to_string();
        assert!(
            msg.contains("m_c") && msg.contains("0.001 to 100000 kg"),
            "{msg}"
        );
    }

    #[test]
    fn static_equilibrium_has_no_acceleration() {
        let s = State::at_rest(0.03);
        let a = derivatives(&Params::default(), &s, 0.03);
        assert!(a.iter().all(|x| *x == 0.0));
    }
}
