//! What ridepop writes for people and programs: designs and metrics CSVs ([`table`]), printed
//! tables in CSV, JSON or markdown ([`report`]), figures ([`plot`]), and sharded outputs with
//! their merge ([`shard`]).

/// `n` and its noun, singular for one ("1 row", "2 rows"): the counts of messages.
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

pub mod plot;
pub mod report;
pub mod shard;
pub mod table;

#[cfg(test)]
mod tests {
    #[test]
    fn a_count_of_one_is_singular() {
        assert_eq!(super::count(1, "row"), "1 row");
        assert_eq!(super::count(0, "row"), "0 rows");
        assert_eq!(super::count(3, "front member"), "3 front members");
    }
}
