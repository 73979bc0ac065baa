//! The studies a user runs on designs beyond one evaluation: speed sweeps reduced over road
//! seeds ([`sweep`]), ISO 2631-1 health and comfort ([`health`]), and frequency responses
//! ([`response`]). Each takes domain values and returns values; the CLI renders them.

pub mod health;
pub mod response;
pub mod sweep;
