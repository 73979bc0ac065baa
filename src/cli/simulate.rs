//! `ridepop simulate`: one design's metrics table, time series and time-response figure.

use super::args::{apply_sets, resolve_config, BackendArg, FormatArg, ScenarioArgs};
use super::emit;
use crate::atomic::CsvOut;
use crate::config::Config;
use crate::error::Error;
use crate::eval::{self, Backend, Batch, Evaluator, SeriesRow};
use crate::metrics::{Limits, Metrics, METRIC_NAMES, METRIC_UNITS};
use crate::model::Params;
use crate::output::plot::{self, TimeFigure};
use crate::output::report::{Format, Table};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Override a parameter, e.g. `--set k_s=11750` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Write the time series (t, road, displacements, accelerations, a_wh) to this CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub series: Option<PathBuf>,
    /// Backend for the metrics: cpu, gpu or auto (the series always comes from the CPU reference).
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: BackendArg,
    /// Figure of head and upper-torso acceleration, suspension travel and tyre deflection,
    /// this design against the classical one (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Format of the printed metrics table (default: a readable text table).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
}

/// The metrics table as aligned text: name, value, unit and the constraint check, one
/// metric a line (the default `simulate` output).
fn aligned_text(t: &Table) -> String {
    let mut s = String::new();
    for row in &t.rows {
        let [name, value, unit, limit, check] = &row[..] else {
            continue;
        };
        match name.as_str() {
            "violation" | "feasible" => {
                let shown = value
                    .parse::<f64>()
                    .map_or(value.clone(), |v| format!("{v:.6}"));
                s.push_str(&format!("  {name:<11} {shown:>12}\n"));
            }
            _ => {
                let v: f64 = value.parse().unwrap_or(f64::NAN);
                let check = match check.as_str() {
                    "ok" => format!("  <= {limit} ok"),
                    "violated" => format!("  >  {limit} VIOLATED"),
                    _ => String::new(),
                };
                s.push_str(&format!("  {name:<11} {v:>12.6} {unit:<9}{check}\n"));
            }
        }
    }
    s
}

/// The most samples `--series` writes: 10⁷ rows of about 375 bytes, some 4 GB of CSV.
const MAX_SERIES_SAMPLES: usize = 10_000_000;

pub fn run(args: SimulateArgs) -> Result<()> {
    super::args::check_outputs(
        &[
            ("--series", args.series.as_ref()),
            ("--plot", args.plot.as_ref()),
        ],
        &args.scenario.inputs(),
    )?;
    let cfg = resolve_config(&args.scenario)?;
    let mut design = cfg.base_design();
    // On the linear model the base design is linear, and apply_sets refuses the nonlinear
    // stiffnesses, so the design stays linear.
    apply_sets(&mut design, &args.set, cfg.simulation.linear)?;
    let scen = cfg.scenario_list();
    let batch = cfg
        .batch(vec![design], scen.clone())
        .map_err(Error::without_design)?;
    if args.series.is_some() && batch.steps() > MAX_SERIES_SAMPLES {
        anyhow::bail!(
            "--series: {} s at dt = {} s is {} samples, about {:.0} GB of CSV, more than the \
             limit of {MAX_SERIES_SAMPLES}: use a shorter --duration or a larger --dt",
            cfg.simulation.duration,
            cfg.simulation.dt,
            batch.steps(),
            batch.steps() as f64 * 375e-9
        );
    }
    let rows = match Backend::from(args.backend) {
        Backend::Cpu => eval::cpu::CpuEvaluator::new().evaluate(&batch)?,
        other => super::make_evaluator(other)?.evaluate(&batch)?,
    };
    let model = if cfg.simulation.linear {
        "linear"
    } else {
        "nonlinear"
    };
    for (s, sc) in scen.iter().enumerate() {
        let title = format!(
            "{model} model, {} road, {} km/h, road seed {}, {} s at dt = {} s",
            cfg.road.kind, sc.speed_kmh, sc.road_seed, cfg.simulation.duration, cfg.simulation.dt
        );
        let table = metrics_table(&title, &rows[s], &cfg.constraints);
        match args.format {
            None => emit(&format!("{title}:\n{}", aligned_text(&table)))?,
            Some(format) => emit(&table.render(Format::from(format)))?,
        }
        if rows[s].diverged() {
            eprintln!("note: {}", eval::divergence(&batch, 0, s));
        }
    }
    if let Some(path) = &args.plot {
        plot_time_responses(&cfg, design, &args.set, path)?;
        eprintln!("wrote {}", path.display());
    }
    if let Some(path) = &args.series {
        if scen.len() > 1 {
            eprintln!(
                "note: --series writes the first scenario ({} km/h, seed {})",
                scen[0].speed_kmh, scen[0].road_seed
            );
        }
        write_series(&batch, path)?;
        eprintln!("wrote {} samples to {}", batch.steps(), path.display());
    }
    Ok(())
}

/// The metrics of one run as a table (metric, value, unit, limit, check).
fn metrics_table(title: &str, m: &Metrics, limits: &Limits) -> Table {
    let mut t = Table::new(title, &["metric", "value", "unit", "limit", "check"]);
    for (i, name) in METRIC_NAMES.iter().enumerate() {
        let limit = limits.limit_of(name);
        let check = limit.map_or(String::new(), |l| {
            if m.values[i] <= l {
                "ok".into()
            } else {
                "violated".into()
            }
        });
        t.push(vec![
            name.to_string(),
            format!("{}", m.values[i]),
            METRIC_UNITS[i].to_string(),
            limit.map_or(String::new(), |l| l.to_string()),
            check,
        ]);
    }
    t.push(vec![
        "violation".into(),
        format!("{}", m.violation),
        "–".into(),
        String::new(),
        String::new(),
    ]);
    t.push(vec![
        "feasible".into(),
        m.feasible.to_string(),
        String::new(),
        String::new(),
        String::new(),
    ]);
    t
}

/// Time responses of the design (and of the classical design, when `--set` changed it) on
/// the first scenario, like the paper's Fig. 5c.
fn plot_time_responses(
    cfg: &Config,
    design: Params,
    sets: &[String],
    path: &std::path::Path,
) -> Result<()> {
    let classical = cfg.base_design();
    let mut designs = vec![(
        if sets.is_empty() {
            "design".to_string()
        } else {
            sets.join(" ")
        },
        design,
    )];
    if design != classical {
        designs.push(("classical".to_string(), classical));
    }
    let scen = cfg.scenario_list()[0];
    let batch = cfg.batch(designs.iter().map(|d| d.1).collect(), vec![scen])?;
    // At most ~4 000 points per line keeps SVGs small; 10 s at 0.5 ms is 20 000 samples.
    let stride = batch.steps().div_ceil(4000).max(1);
    let mut t = Vec::new();
    let mut lines = Vec::new();
    for (d, _) in designs.iter().enumerate() {
        let mut series = vec![Vec::new(); 4];
        let mut n = 0usize;
        let mut record = |row: &SeriesRow| {
            if n.is_multiple_of(stride) {
                if d == 0 {
                    t.push(row.t);
                }
                series[0].push(row.a[7]);
                series[1].push(row.a[6]);
                series[2].push(row.x[1] - row.x[0]);
                series[3].push(row.x[0] - row.road);
            }
            n += 1;
        };
        eval::simulate_reference(&batch, d, 0, Some(&mut record));
        lines.push(series);
    }
    let fig = TimeFigure {
        title: format!(
            "Time response on {} road at {} km/h (seed {})",
            cfg.road.kind, scen.speed_kmh, scen.road_seed
        ),
        t,
        signals: vec![
            ("head acceleration".into(), "a_h".into(), "m/s²".into()),
            (
                "upper-torso acceleration".into(),
                "a_ut".into(),
                "m/s²".into(),
            ),
            ("suspension travel".into(), "x_s − x_us".into(), "m".into()),
            ("tyre deflection".into(), "x_us − x_r".into(), "m".into()),
        ],
        designs: designs.iter().map(|d| d.0.clone()).zip(lines).collect(),
    };
    plot::render(&fig, path)?;
    Ok(())
}

fn write_series(batch: &Batch, path: &std::path::Path) -> Result<()> {
    let mut w = CsvOut::create(path)?;
    let mut header = vec!["t".to_string(), "road".to_string()];
    let bodies = ["us", "s", "f", "c", "tp", "lt", "ut", "h"];
    header.extend(bodies.iter().map(|b| format!("x_{b}")));
    header.extend(bodies.iter().map(|b| format!("a_{b}")));
    header.push("a_wh".into());
    w.record(&header)?;
    let mut err = None;
    let mut cb = |row: &SeriesRow| {
        let mut rec = vec![format!("{}", row.t), format!("{}", row.road)];
        rec.extend(row.x.iter().map(|v| format!("{v}")));
        rec.extend(row.a.iter().map(|v| format!("{v}")));
        rec.push(format!("{}", row.a_wh));
        if let Err(e) = w.record(&rec) {
            err.get_or_insert(e);
        }
    };
    eval::simulate_reference(batch, 0, 0, Some(&mut cb));
    if let Some(e) = err {
        return Err(e.into());
    }
    w.commit()?;
    Ok(())
}
