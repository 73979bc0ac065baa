//! What ridepop writes for people and programs: designs and metrics CSVs ([`table`]), printed
//! tables in CSV, JSON or markdown ([`report`]), figures ([`plot`]), and sharded outputs with
//! their merge ([`shard`]).

pub mod plot;
pub mod report;
pub mod shard;
pub mod table;
