//! `ridepop evaluate`: every design of a CSV on every speed × road seed, one metrics row each.

use super::args::{resolve_config, BackendArg, ScenarioArgs};
use super::progress::spinner;
use crate::atomic::AtomicFile;
use crate::error::Error;
use crate::model::Params;
use crate::output::table::{self, DesignTable};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Designs CSV: a header of parameter names (any subset); other columns are carried through.
    #[arg(long, value_name = "FILE.csv")]
    pub designs: PathBuf,
    /// Output CSV (stdout when absent).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Backend: cpu, gpu, or auto (a real GPU if present, else the CPU).
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendArg,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: EvaluateArgs) -> Result<()> {
    let [config, road_file] = args.scenario.inputs();
    super::args::check_outputs(
        &[("--out", args.out.as_ref())],
        &[Some(&args.designs), config, road_file],
    )?;
    let cfg = resolve_config(&args.scenario)?;
    let mut table = DesignTable::read(&args.designs, &cfg.base_design())?;
    if cfg.simulation.linear {
        table.designs = table.designs.into_iter().map(Params::linearised).collect();
    }
    let scen = cfg.scenario_list();
    let batch = cfg
        .batch(table.designs.clone(), scen.clone())
        .map_err(|e| match e {
            // Design d (1-based) is on CSV row d + 1, below the header.
            Error::Design { row, inner } => {
                anyhow::anyhow!("{}: row {}: {inner}", args.designs.display(), row + 1)
            }
            other => anyhow::anyhow!(other),
        })?;
    let evaluator = super::make_evaluator(args.backend.into())?;
    let bar = spinner(
        args.quiet,
        format!(
            "evaluating {} runs on {}",
            batch.len(),
            evaluator.describe()
        ),
    );
    let rows = evaluator.evaluate(&batch)?;
    bar.finish_and_clear();
    match &args.out {
        Some(path) => {
            let mut f = AtomicFile::create(path)?;
            table::write_metrics(&mut f, &table, &scen, &rows)
                .with_context(|| format!("cannot write {}", path.display()))?;
            f.commit()?;
            let feasible = rows.iter().filter(|m| m.feasible).count();
            eprintln!(
                "wrote {} rows ({} feasible) to {}",
                rows.len(),
                feasible,
                path.display()
            );
        }
        None => table::write_metrics(std::io::stdout().lock(), &table, &scen, &rows)
            .context("cannot write to standard output")?,
    }
    Ok(())
}
