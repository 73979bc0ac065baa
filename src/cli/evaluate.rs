//! `ridepop evaluate`: every design of a CSV on every speed × road seed, one metrics row each.

use super::args::{partial_path, resolve_config, write_part_manifest, BackendArg, ScenarioArgs};
use super::progress::RunProgress;
use crate::atomic::AtomicFile;
use crate::error::Error;
use crate::eval::{Evaluator, Stoppable};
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
    /// Where stderr is not a terminal (a batch job's log), a progress line at most every S
    /// seconds (0: after every part of the batch, about 1 s each) in place of the bar.
    #[arg(long, value_name = "S", default_value_t = 10.0, value_parser = super::args::parse_log_every)]
    pub log_every: f64,
    /// Evaluate only part K of N of the rows (1-based), for a job array: writes that part to
    /// --out with a manifest beside it; `ridepop merge` joins the parts.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
}

pub fn run(args: EvaluateArgs, open: &super::OpenEvaluator<'_>) -> Result<()> {
    let [config, road_file] = args.scenario.inputs();
    super::args::check_outputs(
        &[("--out", args.out.as_ref())],
        &[Some(&args.designs), config, road_file],
    )?;
    super::args::check_shard_inputs(
        args.shard.is_some(),
        &[Some(&args.designs), config, road_file],
    )?;
    let cfg = resolve_config(&args.scenario)?;
    if let Some(note) = cfg.identical_seeds() {
        eprintln!("note: {note}");
    }
    let scen = cfg.scenario_list();
    // The designs and the roads (a road file can be long) are read on two threads; the
    // designs are then checked against the template's settings.
    let (table, template) = rayon::join(
        || DesignTable::read(&args.designs, &cfg.base_design()),
        || cfg.batch(Vec::new(), scen.clone()),
    );
    let table = table?;
    let template = template?;
    super::args::check_linear_columns(&args.designs, &table.header, cfg.simulation.linear)?;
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
    let batch = template
        .with_designs(table.designs[designs.clone()].to_vec())
        .map_err(|e| match e {
            // Design d (1-based) is on CSV row d + 1, below the header.
            Error::Design { row, inner } => {
                anyhow::anyhow!("{}: row {}: {inner}", args.designs.display(), row + 1)
            }
            other => anyhow::anyhow!(other),
        })?;
    let evaluator = open(args.backend.into())?;
    let progress = RunProgress::new(
        args.quiet,
        args.log_every,
        batch.len(),
        format!("evaluating on {}", evaluator.describe()),
    );
    // A signal stops the batch between parts, and the finished rows are kept as below.
    super::interrupt::install_for_batches();
    let mut rows = Vec::new();
    let evaluated = Stoppable::new(&*evaluator, &super::interrupt::requested)
        .with_progress(&|done| progress.update(done))
        .evaluate_into(&batch, &mut rows);
    progress.finish();
    let output = Output {
        table: &table,
        scen: &scen,
        rows: &rows,
        first_design: designs.start,
    };
    if let Err(e) = evaluated {
        let kept = output.keep_finished(args.out.as_deref(), rows_wanted.clone())?;
        if matches!(e, Error::Stopped) {
            let kept = kept
                .unwrap_or_else(|| "none of the rows had finished, so nothing was written".into());
            return Err(super::interrupt::batch_stopped(&format!(
                "after {} of {} runs; {kept}",
                rows.len(),
                batch.len()
            )));
        }
        let Some(kept) = kept else {
            return Err(e.into());
        };
        return Err(anyhow::anyhow!(e).context(format!(
            "the evaluation failed after {} of its {} runs; {kept}, and `--shard` or `--backend cpu` can run the rest",
            rows.len(),
            batch.len(),
        )));
    }
    let part = output.write(args.out.as_deref(), rows_wanted.clone(), shard.is_some())?;
    let first = (rows_wanted.start - designs.start * scen.len()).min(rows.len());
    let mine = &rows[first..first + rows_wanted.len()];
    let diverged = mine.iter().filter(|m| m.diverged()).count();
    if diverged > 0 {
        eprintln!(
            "note: {diverged} of {} runs diverged: their metrics are NaN and they count as \
             infeasible (`ridepop simulate --set …` on one of them says why)",
            mine.len()
        );
    }
    if let Some(path) = &args.out {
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
        let feasible = mine.iter().filter(|m| m.feasible).count();
        eprintln!(
            "wrote {} ({} feasible) to {}",
            crate::error::count(mine.len(), "row"),
            feasible,
            path.display()
        );
    }
    Ok(())
}

/// The metric rows of an evaluation and what writing them needs: `rows` holds the runs of
/// designs `first_design..` of `table` × `scen`, design-major.
struct Output<'a> {
    table: &'a DesignTable,
    scen: &'a [crate::eval::Scenario],
    rows: &'a [crate::metrics::Metrics],
    first_design: usize,
}

impl Output<'_> {
    /// Writes the header and output rows `range` to `path`, atomically, or to stdout without
    /// one; with `fingerprint`, returns the fingerprint of the file's bytes as written (for a
    /// shard's manifest).
    fn write(
        &self,
        path: Option<&std::path::Path>,
        range: std::ops::Range<usize>,
        fingerprint: bool,
    ) -> Result<Option<String>> {
        let (table, scen, rows, first) = (self.table, self.scen, self.rows, self.first_design);
        let Some(path) = path else {
            table::write_metrics_rows(std::io::stdout().lock(), table, scen, rows, first, range)
                .context("cannot write to standard output")?;
            return Ok(None);
        };
        let mut f = AtomicFile::create(path)?;
        if fingerprint {
            f = f.fingerprinted();
        }
        table::write_metrics_rows(&mut f, table, scen, rows, first, range)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let part = f.fingerprint();
        f.commit()?;
        Ok(part)
    }

    /// After a failed evaluation, where `rows` are the runs that finished: writes the wanted
    /// rows among them to [`partial_path`] of `out`, or to stdout without one, and says where;
    /// `None` when no wanted row finished.
    fn keep_finished(
        &self,
        out: Option<&std::path::Path>,
        wanted: std::ops::Range<usize>,
    ) -> Result<Option<String>> {
        let first = self.first_design * self.scen.len();
        let done = wanted.start..wanted.end.min(first + self.rows.len());
        if done.is_empty() {
            return Ok(None);
        }
        let target = out.map(partial_path);
        self.write(target.as_deref(), done.clone(), false)?;
        let place = target.map_or("standard output".to_string(), |p| p.display().to_string());
        Ok(Some(format!(
            "the rows of those that finished (rows {}–{} of the output) are in {place}",
            done.start + 1,
            done.end
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::Output;
    use crate::cli::args::partial_path;
    use crate::config::Config;
    use crate::eval::{cpu::CpuEvaluator, Evaluator, Scenario};
    use crate::output::table::{self, DesignTable};
    use std::path::Path;

    #[test]
    fn the_rows_that_finished_are_written_beside_the_output_as_a_whole_run_writes_them() {
        let dir = tempfile::tempdir().unwrap();
        let designs = dir.path().join("d.csv");
        std::fs::write(&designs, "k_s,label\n15000,a\n20000,b\n25000,c\n").unwrap();
        let cfg = Config::default();
        let table = DesignTable::read(&designs, &cfg.base_design()).unwrap();
        let scen: Vec<Scenario> = [60.0, 90.0]
            .map(|speed_kmh| Scenario {
                speed_kmh,
                road_seed: 0,
            })
            .to_vec();
        let mut short = cfg.clone();
        short.simulation.duration = 0.1;
        let batch = short.batch(table.designs.clone(), scen.clone()).unwrap();
        let rows = CpuEvaluator::new().evaluate(&batch).unwrap();
        let mut whole = Vec::new();
        table::write_metrics(&mut whole, &table, &scen, &rows).unwrap();
        // Three of the six runs finished: design a at both speeds, b at the first.
        let out = dir.path().join("res.csv");
        let finished = Output {
            table: &table,
            scen: &scen,
            rows: &rows[..3],
            first_design: 0,
        };
        let said = finished
            .keep_finished(Some(&out), 0..6)
            .unwrap()
            .expect("three rows were kept");
        assert!(
            said.contains("rows 1–3") && said.contains("res.partial.csv"),
            "{said}"
        );
        assert!(!out.exists(), "nothing at --out looks complete");
        let kept = std::fs::read_to_string(dir.path().join("res.partial.csv")).unwrap();
        let whole = String::from_utf8(whole).unwrap();
        let first: Vec<&str> = whole.lines().take(4).collect();
        assert_eq!(kept.lines().collect::<Vec<_>>(), first);
        // A shard whose wanted rows start after what finished keeps nothing.
        assert!(finished.keep_finished(Some(&out), 4..6).unwrap().is_none());
    }

    #[test]
    fn partial_rows_go_beside_the_output() {
        assert_eq!(
            partial_path(Path::new("runs/res.csv")),
            Path::new("runs/res.partial.csv")
        );
        assert_eq!(partial_path(Path::new("res")), Path::new("res.partial"));
    }
}
