//! Sets of equal-length `f64` vectors that tell whether a vector was seen before, compared by
//! bit pattern (so -0.0 equals 0.0, and a NaN equals a NaN of the same bits): the optimisers'
//! duplicate checks (offspring against parents and earlier children, archive newcomers
//! against members).
//!
//! The members' bit patterns are copied into one flat buffer and the hash table holds only
//! their indices, so a member costs no allocation of its own. A set of boxed keys
//! (`HashSet<Vec<u64>>`) made, filled and freed 200 000 small allocations a generation at
//! pop 100 000 (`ridepop optimize --pop 100000`): building it, admitting the offspring and
//! freeing it took 48–72 ms a generation, and take 11–24 ms with this set.

use foldhash::fast::FixedState;
use hashbrown::HashTable;
use std::hash::{BuildHasher, Hasher};

/// The vectors inserted so far.
pub(super) struct DistinctVectors {
    /// Length of every member.
    width: usize,
    /// The members' bit patterns, `width` per member, in insertion order.
    bits: Vec<u64>,
    /// Member indices, by the hash of their bits (u32: a set holds a population and its
    /// offspring, or an archive and a swarm, a few times `MAX_POPULATION` at most).
    table: HashTable<u32>,
}

/// `v` as the pattern the set compares: -0.0 made 0.0, as `==` has it.
fn pattern(v: f64) -> u64 {
    (v + 0.0).to_bits()
}

impl DistinctVectors {
    /// An empty set for vectors of `width` values, with room for `capacity` members.
    pub(super) fn with_capacity(width: usize, capacity: usize) -> Self {
        Self {
            width,
            bits: Vec::with_capacity(width * capacity),
            table: HashTable::with_capacity(capacity),
        }
    }

    /// The hash of bit patterns, the same in every set (a fixed seed).
    fn hash(bits: impl Iterator<Item = u64>) -> u64 {
        let mut h = FixedState::default().build_hasher();
        for b in bits {
            h.write_u64(b);
        }
        h.finish()
    }

    /// The hash a set files `x` under, the same for every set: computed beforehand (in
    /// parallel, say) and given to [`Self::insert_hashed`].
    pub(super) fn hash_of(x: &[f64]) -> u64 {
        Self::hash(x.iter().map(|&v| pattern(v)))
    }

    fn member(bits: &[u64], width: usize, i: u32) -> &[u64] {
        let at = i as usize * width;
        &bits[at..at + width]
    }

    /// Where `x`, whose hash is `hash`, sits in the table.
    fn find(&self, x: &[f64], hash: u64) -> Option<u32> {
        debug_assert_eq!(x.len(), self.width, "every member has the set's width");
        debug_assert_eq!(hash, Self::hash_of(x), "the hash is x's");
        let found = self.table.find(hash, |&i| {
            Self::member(&self.bits, self.width, i)
                .iter()
                .zip(x)
                .all(|(&b, &v)| b == pattern(v))
        });
        found.copied()
    }

    /// Whether a vector with `x`'s bit pattern is in the set.
    #[cfg(test)]
    fn contains(&self, x: &[f64]) -> bool {
        self.find(x, Self::hash_of(x)).is_some()
    }

    /// Adds `x`; false (and nothing added) when the set holds it already.
    pub(super) fn insert(&mut self, x: &[f64]) -> bool {
        self.insert_hashed(x, Self::hash_of(x))
    }

    /// [`Self::insert`] of `x` whose [`Self::hash_of`] is `hash`.
    pub(super) fn insert_hashed(&mut self, x: &[f64], hash: u64) -> bool {
        if self.find(x, hash).is_some() {
            return false;
        }
        let index = self.bits.len() / self.width.max(1);
        debug_assert!(index < u32::MAX as usize, "member indices fit in u32");
        let index = index as u32;
        self.bits.extend(x.iter().map(|&v| pattern(v)));
        let (bits, width) = (&self.bits, self.width);
        self.table.insert_unique(hash, index, |&i| {
            Self::hash(Self::member(bits, width, i).iter().copied())
        });
        true
    }

    /// Members held.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.table.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashSet;

    #[test]
    fn signed_zeros_are_one_member_and_nan_matches_its_own_bits() {
        let mut set = DistinctVectors::with_capacity(2, 4);
        assert!(set.insert(&[0.0, 1.0]));
        assert!(!set.insert(&[-0.0, 1.0]));
        assert!(set.contains(&[-0.0, 1.0]));
        assert!(set.insert(&[f64::NAN, 1.0]));
        assert!(!set.insert(&[f64::NAN, 1.0]));
        assert!(set.insert(&[1.0, 0.0]));
        assert_eq!(set.len(), 3);
    }

    proptest! {
        /// The same answers as a set of bit-pattern keys, on vectors drawn from a few values
        /// so that repeats are common, past the initial capacity (the table grows).
        #[test]
        fn agrees_with_a_set_of_keys(
            width in 1usize..6,
            draws in proptest::collection::vec(proptest::collection::vec(0usize..4, 6), 0..300),
        ) {
            let values = [0.0, -0.0, 1.5, f64::NAN];
            let mut set = DistinctVectors::with_capacity(width, 8);
            let mut keys: HashSet<Vec<u64>> = HashSet::new();
            for d in &draws {
                let x: Vec<f64> = d[..width].iter().map(|&k| values[k]).collect();
                let key: Vec<u64> = x.iter().map(|&v| pattern(v)).collect();
                prop_assert_eq!(set.contains(&x), keys.contains(&key));
                prop_assert_eq!(set.insert(&x), keys.insert(key));
            }
            prop_assert_eq!(set.len(), keys.len());
        }
    }
}
