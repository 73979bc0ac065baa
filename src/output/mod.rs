//! What ridepop writes for people and programs: designs and metrics CSVs ([`table`]), printed
//! tables in CSV, JSON or markdown ([`report`]) and figures ([`plot`]).

pub mod plot;
pub mod report;
pub mod table;
