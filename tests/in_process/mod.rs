//! Whole commands run in-process (`cli::run_with`) on a backend a test supplies, and the
//! lines of the files they write.

use clap::Parser;
use ridepop::cli::{run_with, Cli};
use ridepop::eval::{Backend, Evaluator};
use std::fs;
use std::path::Path;

/// Runs `args` (after `ridepop`) and then `--quiet --out out`, with every backend replaced
/// by `evaluator`.
pub fn run(
    args: &[&str],
    out: &Path,
    evaluator: impl Fn() -> Box<dyn Evaluator>,
) -> anyhow::Result<()> {
    let out = out.display().to_string();
    let words = std::iter::once("ridepop")
        .chain(args.iter().copied())
        .chain(["--quiet", "--out", &out]);
    let cli = Cli::try_parse_from(words).expect("a valid command line");
    run_with(cli, &|_: Backend| Ok(evaluator()))
}

pub fn lines(path: &Path) -> Vec<String> {
    fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(str::to_string)
        .collect()
}
