//! `ridepop sweep`: a speed sweep with ISO 2631-1 health and comfort, its table, CSV and figure.

use super::args::{
    apply_sets, partial_path, resolve_config, write_part_manifest, BackendArg, FormatArg,
    ScenarioArgs,
};
use super::emit;
use super::progress::RunProgress;
use crate::atomic::{AtomicFile, CsvOut};
use crate::eval::Stoppable;
use crate::metrics::{m, METRIC_NAMES, METRIC_UNITS};
use crate::output::plot::{self, SweepFigure, SweepSeries};
use crate::output::report::{Format, Table};
use crate::output::shard::{items_for, Shard};
use crate::output::table::DesignTable;
use crate::studies::sweep::{sweep_cells, sweep_header, SweepSpec};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Designs CSV (parameter columns; others carried through). Without it, one design: the
    /// config's, changed by --set.
    #[arg(long, value_name = "FILE.csv")]
    pub designs: Option<PathBuf>,
    /// Override a parameter of the base design, e.g. `--set k_s=11750` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Backend: cpu, gpu, or auto.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendArg,
    /// Output CSV (one row per design × speed).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Figure of a_wh and vdv_h against speed (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Format of the printed table.
    #[arg(long, value_enum, default_value = "markdown")]
    pub format: FormatArg,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
    /// Where stderr is not a terminal (a batch job's log), a progress line at most every S
    /// seconds (0: after every part of the batch, about 1 s each) in place of the bar.
    #[arg(long, value_name = "S", default_value_t = 10.0, value_parser = super::args::parse_log_every)]
    pub log_every: f64,
    /// Sweep only part K of N of the design × speed rows (1-based), for a job array: writes
    /// that part to --out with a manifest beside it; `ridepop merge` joins the parts.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
}

/// Rows of the markdown table printed when `--out` also writes them all.
const PRINTED_ROWS_WITH_OUT: usize = 100;

fn hours(h: f64) -> String {
    if h.is_infinite() {
        "∞".into()
    } else {
        format!("{h:.1}")
    }
}

/// `ridepop sweep`.
pub fn run(args: SweepArgs, open: &super::OpenEvaluator<'_>) -> Result<()> {
    let mut scenario = args.scenario.clone();
    // A sweep is about speed and road spread: its defaults are the paper's Table 6 speeds
    // and, on a random road, ten road seeds, not the config's single scenario.
    scenario.speed.get_or_insert_with(|| "50:120:10".into());
    let [config, road_file] = args.scenario.inputs();
    super::args::check_outputs(
        &[("--out", args.out.as_ref()), ("--plot", args.plot.as_ref())],
        &[args.designs.as_ref(), config, road_file],
    )?;
    super::args::check_shard_inputs(
        args.shard.is_some(),
        &[args.designs.as_ref(), config, road_file],
    )?;
    let mut cfg = resolve_config(&scenario)?;
    // A step, a bump or a file is the same road for every seed: ten would be ten copies.
    if scenario.road_seed.is_none() && cfg.road.kind.is_random() {
        cfg.scenarios.road_seeds = (0..10).collect();
    }
    if let Some(note) = cfg.identical_seeds() {
        eprintln!("note: {note}");
    }
    let mut base = cfg.base_design();
    let touched = apply_sets(&mut base, &args.set, cfg.simulation.linear)?;
    let table = match &args.designs {
        Some(path) => {
            let table = DesignTable::read(path, &base)?;
            super::args::check_linear_columns(path, &table.header, cfg.simulation.linear)?;
            table
        }
        None => DesignTable::from_designs(&touched, vec![base]),
    };
    let (speeds, seeds) = (&cfg.scenarios.speeds_kmh, &cfg.scenarios.road_seeds);
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let plain_out = args
        .out
        .as_deref()
        .is_some_and(crate::atomic::is_plain_file_output);
    if shard.is_some() && (!plain_out || args.plot.is_some()) {
        anyhow::bail!(
            "--shard needs --out naming a file (not a device or pipe) and no --plot: each part \
             goes to its own file; plot the merged CSV"
        );
    }
    let total = table.designs.len() * speeds.len();
    let wanted = shard.map_or(0..total, |s| s.rows(total));
    let designs = items_for(&wanted, speeds.len());
    let refusal = |e: crate::error::Error| match (e, &args.designs) {
        // Design d (1-based) is on CSV row d + 1, below the header.
        (crate::error::Error::Design { row, inner }, Some(path)) => {
            anyhow::anyhow!(
                "{}: row {}: {inner}",
                path.display(),
                row + designs.start + 1
            )
        }
        (e, _) => anyhow::anyhow!(e.without_design()),
    };
    // The batch is built, and its designs checked, before a backend (a GPU) is opened.
    let road = cfg.road_spec()?;
    let prepared = SweepSpec {
        designs: table.designs[designs.clone()].to_vec(),
        speeds_kmh: speeds,
        road_seeds: seeds,
        road: &road,
        dx: cfg.road.dx,
        settings: cfg.run_settings(),
        health: cfg.health,
    }
    .prepare()
    .map_err(refusal)?;
    let evaluator = open(args.backend.into())?;
    // The runs of this batch: the designs of this shard's rows (all of them without one).
    let runs = designs.len() * speeds.len() * seeds.len();
    let progress = RunProgress::new(
        args.quiet,
        args.log_every,
        runs,
        format!(
            "sweeping {} × {} × {} on {}",
            crate::error::count(designs.len(), "design"),
            crate::error::count(speeds.len(), "speed"),
            crate::error::count(seeds.len(), "seed"),
            evaluator.describe()
        ),
    );
    let start = Instant::now();
    let mut rows = Vec::new();
    // A signal stops the batch between parts; the whole rows are kept as after a failure.
    super::interrupt::install_for_batches();
    let swept = prepared.run_into(
        &Stoppable::new(evaluator.as_ref(), &super::interrupt::requested)
            .with_progress(&|done| progress.update(done)),
        &mut rows,
    );
    let stopped = matches!(swept, Err(crate::error::Error::Stopped));
    let swept = swept.map_err(refusal);
    // Rows of the designs swept, in design × speed order: keep this shard's, with design
    // indices into the whole table.
    let first = designs.start * speeds.len();
    let rows: Vec<_> = rows
        .into_iter()
        .enumerate()
        .filter(|(i, _)| wanted.contains(&(first + i)))
        .map(|(_, mut r)| {
            r.design += designs.start;
            r
        })
        .collect();
    progress.finish();
    // A failure partway (a GPU lost in a later chunk) keeps the design × speed rows whose
    // every seed finished: they go beside --out, and the figure is not drawn.
    let failure = match swept {
        Ok(()) => None,
        Err(_) if rows.is_empty() && stopped => {
            return Err(super::interrupt::batch_stopped(
                "before any design × speed row had every seed finished; nothing was written",
            ))
        }
        Err(e) if rows.is_empty() => return Err(e),
        Err(e) => Some(e),
    };
    // A sweep cut short did not run all its runs.
    let ran = match failure {
        None => crate::error::count(runs, "run"),
        Some(_) => format!("part of the {runs} runs"),
    };
    eprintln!(
        "{ran} in {:.2} s on {}",
        start.elapsed().as_secs_f64(),
        evaluator.describe()
    );
    let diverged = rows
        .iter()
        .filter(|r| r.mean.iter().any(|v| !v.is_finite()))
        .count();
    if diverged > 0 {
        eprintln!(
            "note: {diverged} of {} design × speed rows hold a run that diverged: their means \
             are NaN (`ridepop simulate --set … --speed …` on one of them says why)",
            rows.len()
        );
    }
    let out = match failure {
        Some(_) => args.out.as_deref().map(partial_path),
        None => args.out.clone(),
    };
    if let Some(path) = &out {
        let mut file = AtomicFile::create(path)?;
        if shard.is_some() && failure.is_none() {
            file = file.fingerprinted();
        }
        let mut w = CsvOut::over(file);
        let mut header = table.header.clone();
        header.extend(sweep_header());
        w.record(&header)?;
        for r in &rows {
            let mut rec = table.cells[r.design].clone();
            for cell in sweep_cells(r) {
                rec.push_field(&cell);
            }
            w.record(&rec)?;
        }
        let part = w.fingerprint()?;
        w.commit()?;
        if let (Some(s), Some(part)) = (shard, part) {
            let designs_bytes = match &args.designs {
                Some(p) => std::fs::read(p)?,
                None => args.set.join(" ").into_bytes(),
            };
            write_part_manifest(
                path,
                part,
                "sweep",
                s,
                &wanted,
                total,
                &designs_bytes,
                &cfg,
                args.backend.into(),
            )?;
        }
        eprintln!(
            "wrote {} to {}",
            crate::error::count(rows.len(), "row"),
            path.display()
        );
    }
    let label = |d: usize| {
        let cells: Vec<String> = table
            .header
            .iter()
            .zip(&table.cells[d])
            .map(|(h, c)| format!("{h}={c}"))
            .collect();
        if cells.is_empty() {
            "paper design".to_string()
        } else {
            cells.join(" ")
        }
    };
    let duration = cfg.run_settings().steps_duration();
    let mut t = Table::new(
        format!(
            "Speed sweep (Table 6 view): {} road, {} × {duration} s; exposure zones from ISO 2631-1 eq. B.1 (NHR below {} m/s²·8 h^½, LHR above {})",
            cfg.road.kind,
            crate::error::count(seeds.len(), "seed"),
            cfg.health.b1_lower,
            cfg.health.b1_upper
        ),
        &["design", "speed_kmh", "a_wh_mean", "a_wh_std", "vdv_h_mean", "NHR_h", "PHR_h", "LHR_h", "B2_lower_h", "comfort"],
    );
    // With --out the file has every row; the printed view of a large sweep stops early, as
    // 200 000 rows of markdown would only scroll past. CSV and JSON stay whole for scripts.
    let format = Format::from(args.format);
    let shown = match (&out, format) {
        (Some(_), Format::Markdown) => rows.len().min(PRINTED_ROWS_WITH_OUT),
        _ => rows.len(),
    };
    for r in &rows[..shown] {
        let e = r.exposure;
        t.push(vec![
            label(r.design),
            format!("{}", r.speed_kmh),
            format!("{:.4}", r.mean[m::A_WH]),
            format!("{:.4}", r.std[1]),
            format!("{:.4}", r.mean[m::VDV_H]),
            format!("0–{}", hours(e.b1_lower_h)),
            format!("{}–{}", hours(e.b1_lower_h), hours(e.b1_upper_h)),
            format!("> {}", hours(e.b1_upper_h)),
            hours(e.b2_lower_h),
            r.comfort.clone(),
        ]);
    }
    let mut text = t.render(format);
    if let (true, Some(path)) = (shown < rows.len(), &out) {
        text.push_str(&format!(
            "\n… and {} more rows in {} (the first {shown} of {} are shown)\n",
            rows.len() - shown,
            path.display(),
            rows.len()
        ));
    }
    emit(&text)?;
    if let Some(e) = failure {
        let kept = out.map_or("the table above".to_string(), |p| p.display().to_string());
        if stopped {
            return Err(super::interrupt::batch_stopped(&format!(
                "partway; the {} design × speed rows whose every seed finished are in {kept} \
                 (no figure was drawn)",
                rows.len()
            )));
        }
        return Err(e.context(format!(
            "the sweep failed partway; the {} design × speed rows whose every seed finished are in {kept} (no figure was drawn), and `--shard` or `--backend cpu` can run the rest",
            rows.len()
        )));
    }
    if let Some(path) = &args.plot {
        let metrics = [m::A_WH, m::VDV_H];
        let designs: Vec<SweepSeries> = (0..table.designs.len())
            .map(|d| {
                let mine: Vec<_> = rows.iter().filter(|r| r.design == d).collect();
                let speeds = mine.iter().map(|r| r.speed_kmh).collect();
                let per_metric = metrics
                    .iter()
                    .map(|&k| {
                        (
                            mine.iter().map(|r| r.mean[k]).collect(),
                            mine.iter().map(|r| r.std[k]).collect(),
                        )
                    })
                    .collect();
                SweepSeries {
                    label: label(d),
                    speeds,
                    metrics: per_metric,
                }
            })
            .collect();
        let title = if designs.len() > SweepFigure::LABELLED_DESIGNS {
            format!(
                "Speed sweep on {} road: {} designs, each the mean over {} road seeds of {duration} s",
                cfg.road.kind,
                designs.len(),
                seeds.len()
            )
        } else {
            format!(
                "Speed sweep on {} road: mean ± 1 std over {} road seeds, {duration} s each",
                cfg.road.kind,
                seeds.len()
            )
        };
        let fig = SweepFigure {
            title,
            metrics: metrics
                .iter()
                .map(|&k| (METRIC_NAMES[k].to_string(), METRIC_UNITS[k].to_string()))
                .collect(),
            designs,
        };
        plot::render(&fig, path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
