//! `ridepop evaluate`: every design of a CSV on every speed × road seed, one metrics row each.

use super::args::{resolve_config, write_part_manifest, BackendArg, ScenarioArgs};
use super::progress::spinner;
use crate::atomic::AtomicFile;
use crate::error::Error;
use crate::model::Params;
use crate::output::shard::{items_for, Shard};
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
    /// Evaluate only part K of N of the rows (1-based), for a job array: writes that part to
    /// --out with a manifest beside it; `ridepop merge` joins the parts.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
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
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let total = table.designs.len() * scen.len();
    let rows_wanted = shard.map_or(0..total, |s| s.rows(total));
    let designs = items_for(&rows_wanted, scen.len());
    let plain_out = args
        .out
        .as_deref()
        .is_some_and(crate::atomic::is_plain_file_output);
    if shard.is_some() && !plain_out {
        anyhow::bail!(
            "--shard needs --out naming a file (not a device or pipe): each part goes to its \
             own file, with a manifest beside it"
        );
    }
    let batch = cfg
        .batch(table.designs[designs.clone()].to_vec(), scen.clone())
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
            if shard.is_some() {
                f = f.fingerprinted();
            }
            table::write_metrics_rows(
                &mut f,
                &table,
                &scen,
                &rows,
                designs.start,
                rows_wanted.clone(),
            )
            .with_context(|| format!("cannot write {}", path.display()))?;
            let part = f.fingerprint();
            f.commit()?;
            if let (Some(s), Some(part)) = (shard, part) {
                let designs_bytes = std::fs::read(&args.designs)
                    .with_context(|| format!("cannot read {}", args.designs.display()))?;
                write_part_manifest(
                    path,
                    part,
                    "evaluate",
                    s,
                    &rows_wanted,
                    total,
                    &designs_bytes,
                    &cfg,
                    args.backend.into(),
                )?;
            }
            let first = (rows_wanted.start - designs.start * scen.len()).min(rows.len());
            let mine = &rows[first..first + rows_wanted.len()];
            let feasible = mine.iter().filter(|m| m.feasible).count();
            eprintln!(
                "wrote {} rows ({} feasible) to {}",
                mine.len(),
                feasible,
                path.display()
            );
        }
        None => table::write_metrics(std::io::stdout().lock(), &table, &scen, &rows)
            .context("cannot write to standard output")?,
    }
    Ok(())
}
