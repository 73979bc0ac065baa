//! The studies a user runs, as the CLI starts them: `simulate` (one design, its metrics, time
//! series and time-response figure), `sweep` (speed sweep with ISO 2631-1 health and
//! comfort) and `response` (frequency response), with their tables, CSVs and figures.

use crate::cli::{apply_sets, resolve_config, scenarios, ResponseArgs, SimulateArgs, SweepArgs};
use crate::config::Config;
use crate::error::Error;
use crate::eval;
use crate::eval::{BackendChoice, Batch, Evaluator, SeriesRow};
use crate::metrics::Metrics;
use crate::metrics::{METRIC_NAMES, METRIC_UNITS};
use crate::model::Params;
use crate::plot::{self, ResponseFigure, ResponseLine, SweepFigure, SweepSeries};
use crate::report::Table;
use crate::response::{linear_gains, log_frequencies, peaks, stepped_sine_gains, RESPONSE_OUTPUTS};
use crate::sweep::{sweep_cells, sweep_header, SweepSpec};
use crate::table::DesignTable;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// A spinner on stderr while one long call runs (hidden off a terminal or with --quiet).
pub fn spinner(quiet: bool, msg: String) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{elapsed_precise}]")
            .expect("valid template"),
    );
    bar.set_message(msg);
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

fn hours(h: f64) -> String {
    if h.is_infinite() {
        "∞".into()
    } else {
        format!("{h:.1}")
    }
}

/// `ridepop sweep`.
pub fn sweep(args: SweepArgs) -> Result<()> {
    let mut scenario = args.scenario.clone();
    // A sweep is about speed and road spread: its defaults are the paper's Table 6 speeds
    // and ten road seeds, not the config's single scenario.
    scenario.speed.get_or_insert_with(|| "50:120:10".into());
    scenario.road_seed.get_or_insert_with(|| "0..9".into());
    let cfg = resolve_config(&scenario)?;
    let mut base = cfg.base_design();
    let touched = apply_sets(&mut base, &args.set)?;
    let mut table = match &args.designs {
        Some(path) => DesignTable::read(path, &base)?,
        None => DesignTable::from_designs(&touched, vec![base]),
    };
    if cfg.simulation.linear {
        table.designs = table.designs.into_iter().map(Params::linearised).collect();
    }
    let (speeds, seeds) = (&cfg.scenarios.speeds_kmh, &cfg.scenarios.road_seeds);
    let evaluator = eval::make_evaluator(args.backend)?;
    let runs = table.designs.len() * speeds.len() * seeds.len();
    let bar = spinner(
        args.quiet,
        format!(
            "sweeping {runs} runs ({} designs × {} speeds × {} seeds) on {}",
            table.designs.len(),
            speeds.len(),
            seeds.len(),
            evaluator.describe()
        ),
    );
    let start = Instant::now();
    let rows = crate::sweep::sweep(
        SweepSpec {
            designs: table.designs.clone(),
            speeds_kmh: speeds,
            road_seeds: seeds,
            road: &cfg.road_spec()?,
            dx: cfg.road.dx,
            settings: cfg.run_settings(),
            health: cfg.health,
        },
        evaluator.as_ref(),
    )
    .map_err(|e| match (e, &args.designs) {
        // Design d (1-based) is on CSV row d + 1, below the header.
        (crate::error::Error::Design { row, inner }, Some(path)) => {
            anyhow::anyhow!("{}: row {}: {inner}", path.display(), row + 1)
        }
        (e, _) => anyhow::anyhow!(e.without_design()),
    })?;
    bar.finish_and_clear();
    eprintln!(
        "{runs} runs in {:.2} s on {}",
        start.elapsed().as_secs_f64(),
        evaluator.describe()
    );
    if let Some(path) = &args.out {
        let mut w = csv::Writer::from_path(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut header = table.header.clone();
        header.extend(sweep_header());
        w.write_record(&header)?;
        for r in &rows {
            let mut rec = table.cells[r.design].clone();
            rec.extend(sweep_cells(r));
            w.write_record(&rec)?;
        }
        w.flush()?;
        eprintln!("wrote {} rows to {}", rows.len(), path.display());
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
            "Speed sweep (Table 6 view): {} road, {} seeds × {duration} s; exposure zones from ISO 2631-1 eq. B.1 (NHR below {} m/s²·8 h^½, LHR above {})",
            cfg.road.kind,
            seeds.len(),
            cfg.health.b1_lower,
            cfg.health.b1_upper
        ),
        &["design", "speed_kmh", "a_wh_mean", "a_wh_std", "vdv_h_mean", "NHR_h", "PHR_h", "LHR_h", "B2_lower_h", "comfort"],
    );
    for r in &rows {
        let e = r.exposure;
        t.push(vec![
            label(r.design),
            format!("{}", r.speed_kmh),
            format!("{:.4}", r.mean[1]),
            format!("{:.4}", r.std[1]),
            format!("{:.4}", r.mean[0]),
            format!("0–{}", hours(e.b1_lower_h)),
            format!("{}–{}", hours(e.b1_lower_h), hours(e.b1_upper_h)),
            format!("> {}", hours(e.b1_upper_h)),
            hours(e.b2_lower_h),
            r.comfort.clone(),
        ]);
    }
    print!("{}", t.render(args.format));
    if let Some(path) = &args.plot {
        let metrics = [1usize, 0];
        let designs = (0..table.designs.len())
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
        let fig = SweepFigure {
            title: format!(
                "Speed sweep on {} road: mean ± 1 std over {} road seeds, {duration} s each",
                cfg.road.kind,
                seeds.len()
            ),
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

/// `ridepop response`.
pub fn response(args: ResponseArgs) -> Result<()> {
    let scenario = crate::cli::ScenarioArgs {
        config: args.config.clone(),
        linear: args.linear,
        ..Default::default()
    };
    let cfg = resolve_config(&scenario)?;
    let mut design = cfg.base_design();
    apply_sets(&mut design, &args.set)?;
    if !(args.fmin > 0.0 && args.fmax > args.fmin && args.fmax.is_finite()) {
        bail!(
            "--fmin {} / --fmax {} are not valid: expected 0 < fmin < fmax (Hz)",
            args.fmin,
            args.fmax
        );
    }
    if args.points < 3 {
        bail!("--points {} is not valid: expected at least 3", args.points);
    }
    if !(args.amplitude > 0.0 && args.amplitude.is_finite()) {
        bail!(
            "--amplitude {} is not valid: expected > 0 m",
            args.amplitude
        );
    }
    let dt = cfg.simulation.dt;
    crate::model::check_stable_dt(
        &design,
        dt,
        cfg.constraints.max_tyre,
        cfg.constraints.max_susp,
    )?;
    let f = log_frequencies(args.fmin, args.fmax, args.points);
    let exact: Vec<[f64; 5]> = f.iter().map(|&x| linear_gains(&design, x)).collect();
    let nonlinear = !cfg.simulation.linear
        && (design.get(crate::model::p::K_TNL) != 0.0 || design.get(crate::model::p::K_SNL) != 0.0);
    let estimate: Option<Vec<[f64; 5]>> = if nonlinear {
        let bar = if args.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(f.len() as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:30} {pos}/{len} frequencies (stepped sine) [{elapsed_precise}]",
            )
            .expect("valid template"),
        );
        let est = f
            .par_iter()
            .map(|&x| {
                let g = stepped_sine_gains(&design, x, args.amplitude, dt);
                bar.inc(1);
                g
            })
            .collect();
        bar.finish_and_clear();
        Some(est)
    } else {
        None
    };
    let method = if nonlinear {
        format!("nonlinear model: stepped sine in the time domain (RK4, dt = {dt} s), road amplitude {} m, fundamental by single-bin DFT; linearised model: exact", args.amplitude)
    } else {
        "linear model: exact complex transfer function".to_string()
    };
    if let Some(path) = &args.out {
        let mut w = csv::Writer::from_path(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut header = vec!["f_hz".to_string()];
        header.extend(RESPONSE_OUTPUTS.iter().map(|(n, _)| format!("{n}_linear")));
        if estimate.is_some() {
            header.extend(
                RESPONSE_OUTPUTS
                    .iter()
                    .map(|(n, _)| format!("{n}_nonlinear")),
            );
        }
        w.write_record(&header)?;
        for (i, &x) in f.iter().enumerate() {
            let mut rec = vec![format!("{x}")];
            rec.extend(exact[i].iter().map(|v| format!("{v}")));
            if let Some(e) = &estimate {
                rec.extend(e[i].iter().map(|v| format!("{v}")));
            }
            w.write_record(&rec)?;
        }
        w.flush()?;
        eprintln!("wrote {} frequencies to {}", f.len(), path.display());
    }
    let mut t = Table::new(
        format!(
            "Peak frequencies (Hz) of each gain, {:.2}–{:.1} Hz; {method}",
            args.fmin, args.fmax
        ),
        &["output", "unit", "linear peaks", "nonlinear peaks"],
    );
    for (k, (name, unit)) in RESPONSE_OUTPUTS.iter().enumerate() {
        let fmt = |g: &[f64]| {
            peaks(&f, g)
                .iter()
                .map(|p| format!("{p:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let lin: Vec<f64> = exact.iter().map(|g| g[k]).collect();
        let non = estimate
            .as_ref()
            .map(|e| fmt(&e.iter().map(|g| g[k]).collect::<Vec<_>>()))
            .unwrap_or_else(|| "–".into());
        t.push(vec![name.to_string(), unit.to_string(), fmt(&lin), non]);
    }
    print!("{}", t.render(args.format));
    if let Some(path) = &args.plot {
        // One colour per output; the nonlinear estimate dashed in the same colour.
        let series = |k: usize| -> Vec<ResponseLine> {
            let mut v = vec![ResponseLine {
                label: format!("{} linear", RESPONSE_OUTPUTS[k].0),
                gains: exact.iter().map(|g| g[k]).collect(),
                dashed: false,
                colour: k,
            }];
            if let Some(e) = &estimate {
                v.push(ResponseLine {
                    label: format!(
                        "{} nonlinear, {} m sine",
                        RESPONSE_OUTPUTS[k].0, args.amplitude
                    ),
                    gains: e.iter().map(|g| g[k]).collect(),
                    dashed: true,
                    colour: k,
                });
            }
            v
        };
        let fig = ResponseFigure {
            title: format!(
                "Frequency response, road displacement to body ({})",
                if nonlinear {
                    "linear exact vs nonlinear stepped sine"
                } else {
                    "linear model"
                }
            ),
            f: f.clone(),
            panels: vec![
                (
                    "acceleration gain ((m/s²)/m)".into(),
                    [0, 1, 2].iter().flat_map(|&k| series(k)).collect(),
                ),
                (
                    "deflection gain (m/m)".into(),
                    [3, 4].iter().flat_map(|&k| series(k)).collect(),
                ),
            ],
        };
        plot::render(&fig, path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// A readable metrics table with units and the constraint check.
pub fn format_metrics(m: &Metrics, cfg: &Config) -> String {
    let mut s = String::new();
    for (i, name) in METRIC_NAMES.iter().enumerate() {
        let limit = cfg.constraints.limit_of(name);
        let check = match limit {
            Some(l) if m.values[i] <= l => format!("  <= {l} ok"),
            Some(l) => format!("  >  {l} VIOLATED"),
            None => String::new(),
        };
        s.push_str(&format!(
            "  {name:<11} {:>12.6} {:<9}{check}\n",
            m.values[i], METRIC_UNITS[i]
        ));
    }
    s.push_str(&format!(
        "  {:<11} {:>12.6}\n  {:<11} {:>12}\n",
        "violation", m.violation, "feasible", m.feasible
    ));
    s
}

pub fn simulate(args: SimulateArgs) -> Result<()> {
    let cfg = resolve_config(&args.scenario)?;
    let mut design = cfg.base_design();
    apply_sets(&mut design, &args.set)?;
    if cfg.simulation.linear {
        design = design.linearised();
    }
    let scen = scenarios(&cfg);
    let batch = Batch::new(
        vec![design],
        scen.clone(),
        &cfg.road_spec()?,
        cfg.road.dx,
        cfg.run_settings(),
    )
    .map_err(Error::without_design)?;
    let rows = if args.backend == BackendChoice::Cpu {
        eval::cpu::CpuEvaluator::new().evaluate(&batch)?
    } else {
        eval::make_evaluator(args.backend)?.evaluate(&batch)?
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
        match args.format {
            None => print!("{title}:\n{}", format_metrics(&rows[s], &cfg)),
            Some(format) => print!("{}", metrics_table(&title, &rows[s], &cfg).render(format)),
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
        eprintln!("wrote {} samples to {}", batch.steps, path.display());
    }
    Ok(())
}

/// The metrics of one run as a table (metric, value, unit, limit, check).
pub fn metrics_table(title: &str, m: &Metrics, cfg: &Config) -> crate::report::Table {
    let mut t = crate::report::Table::new(title, &["metric", "value", "unit", "limit", "check"]);
    for (i, name) in METRIC_NAMES.iter().enumerate() {
        let limit = cfg.constraints.limit_of(name);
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
    let classical = if cfg.simulation.linear {
        cfg.base_design().linearised()
    } else {
        cfg.base_design()
    };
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
    let scen = scenarios(cfg)[0];
    let batch = Batch::new(
        designs.iter().map(|d| d.1).collect(),
        vec![scen],
        &cfg.road_spec()?,
        cfg.road.dx,
        cfg.run_settings(),
    )?;
    // At most ~4 000 points per line keeps SVGs small; 10 s at 0.5 ms is 20 000 samples.
    let stride = batch.steps.div_ceil(4000).max(1);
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
    let fig = crate::plot::TimeFigure {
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
    crate::plot::render(&fig, path)?;
    Ok(())
}

fn write_series(batch: &Batch, path: &std::path::Path) -> Result<()> {
    let f =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f));
    let mut header = vec!["t".to_string(), "road".to_string()];
    let bodies = ["us", "s", "f", "c", "tp", "lt", "ut", "h"];
    header.extend(bodies.iter().map(|b| format!("x_{b}")));
    header.extend(bodies.iter().map(|b| format!("a_{b}")));
    header.push("a_wh".into());
    w.write_record(&header)?;
    let mut err = None;
    let mut cb = |row: &SeriesRow| {
        let mut rec = vec![format!("{}", row.t), format!("{}", row.road)];
        rec.extend(row.x.iter().map(|v| format!("{v}")));
        rec.extend(row.a.iter().map(|v| format!("{v}")));
        rec.push(format!("{}", row.a_wh));
        if let Err(e) = w.write_record(&rec) {
            err.get_or_insert(e);
        }
    };
    eval::simulate_reference(batch, 0, 0, Some(&mut cb));
    if let Some(e) = err {
        bail!("cannot write {}: {e}", path.display());
    }
    w.flush()?;
    Ok(())
}
