//! `ridepop merge`: joins the parts of a sharded `evaluate` or `sweep` (`--shard K/N`) into
//! the file the unsharded command writes, after checking that they are every part of one
//! run, once each.

use crate::output::shard::merge;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The part files, in any order; each has its PART.manifest.json beside it.
    #[arg(required = true, value_name = "PART")]
    pub parts: Vec<PathBuf>,
    /// The merged CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

pub fn run(args: MergeArgs) -> Result<()> {
    let inputs: Vec<Option<&PathBuf>> = args.parts.iter().map(Some).collect();
    super::args::check_outputs(&[("--out", Some(&args.out))], &inputs)?;
    let started = Instant::now();
    let rows = merge(&args.parts, &args.out)?;
    eprintln!(
        "merged {}, {}, into {} in {:.2} s",
        crate::error::count(args.parts.len(), "part"),
        crate::error::count(rows, "row"),
        args.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
