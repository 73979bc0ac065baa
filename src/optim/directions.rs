//! Reference directions for NSGA-III: Das & Dennis's (1998) simplex-lattice points — every
//! vector of multiples of 1/P on the unit simplex — and Deb & Jain's (2014) two-layer scheme
//! for many objectives, whose inner layer is shrunk halfway towards the simplex centre so that
//! a few partitions still give interior directions.

use crate::error::{Error, Result};

/// How the directions are laid out: `--partitions P` or `--partitions P1,P2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
pub enum Partitions {
    /// One Das–Dennis layer with P partitions per objective.
    One(usize),
    /// Deb & Jain's two layers: P1 on the boundary, P2 shrunk by 1/2 towards the centre.
    Two(usize, usize),
}

impl Partitions {
    /// The partitions of each layer, boundary layer first: `[P]` or `[P1, P2]`, the list form
    /// a config or a Python call writes.
    pub fn per_layer(self) -> Vec<usize> {
        layers(self).iter().map(|&(parts, _)| parts).collect()
    }
}

impl std::fmt::Display for Partitions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::One(p) => write!(f, "{p}"),
            Self::Two(p1, p2) => write!(f, "{p1},{p2}"),
        }
    }
}

/// Directions the lattice would have, C(P + M − 1, M − 1), saturating on overflow.
pub fn lattice_size(m: usize, p: usize) -> usize {
    // C(n, k) by the multiplicative formula, exact at every step in u128.
    let (n, k) = ((p + m - 1) as u128, (m - 1).min(p) as u128);
    let mut c: u128 = 1;
    for i in 0..k {
        c = c * (n - i) / (i + 1);
        if c > usize::MAX as u128 {
            return usize::MAX;
        }
    }
    c as usize
}

/// Directions `partitions` gives in `m` objectives.
pub fn count(m: usize, partitions: Partitions) -> usize {
    match partitions {
        Partitions::One(p) => lattice_size(m, p),
        Partitions::Two(p1, p2) => lattice_size(m, p1).saturating_add(lattice_size(m, p2)),
    }
}

/// The most directions that fit a population of `pop`: the single layer with the largest P,
/// or for M ≥ 6 the two layers (P, P − 1) when they give more.
pub fn default_partitions(m: usize, pop: usize) -> Partitions {
    let mut best = Partitions::One(1);
    let mut p = 1;
    while lattice_size(m, p + 1) <= pop {
        p += 1;
        best = Partitions::One(p);
    }
    if m >= 6 {
        let mut q = 2;
        while count(m, Partitions::Two(q, q - 1)) <= pop {
            if count(m, Partitions::Two(q, q - 1)) >= count(m, best) {
                best = Partitions::Two(q, q - 1);
            }
            q += 1;
        }
    }
    best
}

/// The most directions any run may ask for (each costs M floats and an association test per
/// candidate per generation).
pub const MAX_DIRECTIONS: usize = 1_000_000;

/// The number of directions `partitions` gives in `m` objectives, or why a run cannot use
/// them: fewer than 2 objectives, a layer of 0 partitions, or more than [`MAX_DIRECTIONS`].
pub fn checked_count(m: usize, partitions: Partitions) -> Result<usize> {
    if m < 2 {
        return Err(Error::Invalid(format!(
            "reference directions need at least 2 objectives, not {m}"
        )));
    }
    // Named by the config key; the CLI and Python name their flag or keyword instead.
    let refused = |valid: String| Error::Config {
        key: "optimize.partitions".into(),
        value: partitions.to_string(),
        valid,
    };
    if layers(partitions).iter().any(|&(parts, _)| parts == 0) {
        return Err(refused("P >= 1 (or P1,P2 >= 1)".into()));
    }
    let n = count(m, partitions);
    if n > MAX_DIRECTIONS {
        return Err(refused(format!(
            "at most {MAX_DIRECTIONS} reference directions, and in {m} objectives it gives {n}: \
             use fewer partitions"
        )));
    }
    Ok(n)
}

/// The reference directions of `partitions` in `m` objectives, each on the unit simplex.
pub fn reference_directions(m: usize, partitions: Partitions) -> Result<Vec<Vec<f64>>> {
    let n = checked_count(m, partitions)?;
    let centre = 1.0 / m as f64;
    let mut dirs = Vec::with_capacity(n);
    for (parts, scale) in layers(partitions) {
        // At s = 1 the shift is 0 and each value is kept exactly.
        dirs.extend(das_dennis(m, parts).into_iter().map(|d| {
            d.into_iter()
                .map(|v| scale * v + (1.0 - scale) * centre)
                .collect()
        }));
    }
    Ok(dirs)
}

/// The Das–Dennis layers of `partitions`, in the order [`reference_directions`] lists them:
/// (P, s) each, the layer's directions being s·w + (1 − s)/M for every lattice point w with
/// P partitions. The boundary layer has s = 1; Deb & Jain's inner layer is shrunk halfway
/// towards the centre, s = 1/2.
pub fn layers(partitions: Partitions) -> Vec<(usize, f64)> {
    match partitions {
        Partitions::One(p) => vec![(p, 1.0)],
        Partitions::Two(p1, p2) => vec![(p1, 1.0), (p2, 0.5)],
    }
}

/// Every vector of non-negative multiples of 1/p summing to 1, in lexicographic order of the
/// integer compositions (the first coordinate largest first).
pub fn das_dennis(m: usize, p: usize) -> Vec<Vec<f64>> {
    let mut out = Vec::with_capacity(lattice_size(m, p));
    let mut parts = vec![0usize; m];
    fn fill(k: usize, left: usize, parts: &mut Vec<usize>, p: usize, out: &mut Vec<Vec<f64>>) {
        let m = parts.len();
        if k == m - 1 {
            parts[k] = left;
            out.push(parts.iter().map(|&v| v as f64 / p as f64).collect());
            return;
        }
        for v in (0..=left).rev() {
            parts[k] = v;
            fill(k + 1, left - v, parts, p, out);
        }
    }
    fill(0, p, &mut parts, p, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_sizes_match_deb_and_jain() {
        // Deb & Jain 2014, Table I: M = 3, P = 12: 91; M = 5, P = 6: 210; M = 8, (3, 2): 156;
        // M = 10, (3, 2): 275; M = 15, (2, 1): 135.
        assert_eq!(das_dennis(3, 12).len(), 91);
        assert_eq!(das_dennis(5, 6).len(), 210);
        assert_eq!(das_dennis(7, 4).len(), 210);
        assert_eq!(count(8, Partitions::Two(3, 2)), 156);
        assert_eq!(count(10, Partitions::Two(3, 2)), 275);
        assert_eq!(count(15, Partitions::Two(2, 1)), 135);
        assert_eq!(lattice_size(3, 12), 91);
    }

    #[test]
    fn directions_lie_on_the_simplex_and_are_distinct() {
        let d = reference_directions(8, Partitions::Two(3, 2)).unwrap();
        assert_eq!(d.len(), 156);
        for v in &d {
            assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(v.iter().all(|&x| x >= 0.0));
        }
        let mut keys: Vec<Vec<u64>> = d
            .iter()
            .map(|v| v.iter().map(|x| x.to_bits()).collect())
            .collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), 156);
        // The inner layer never touches the boundary.
        assert!(d[120..].iter().all(|v| v.iter().all(|&x| x >= 0.5 / 8.0)));
    }

    #[test]
    fn defaults_fill_the_population() {
        assert_eq!(default_partitions(3, 92), Partitions::One(12));
        assert_eq!(default_partitions(5, 212), Partitions::One(6));
        assert_eq!(default_partitions(7, 212), Partitions::One(4));
        assert_eq!(default_partitions(8, 156), Partitions::Two(3, 2));
        assert!(reference_directions(3, Partitions::One(0)).is_err());
        assert!(reference_directions(20, Partitions::One(40)).is_err());
    }
}
