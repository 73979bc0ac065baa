//! The studies a user runs after optimising, as the CLI starts them: `sweep` (speed sweep with
//! ISO 2631-1 health and comfort) and `response` (frequency response), with their tables,
//! CSVs and figures.

use crate::cli::{apply_sets, parse_seeds, parse_speeds, resolve_config, ResponseArgs, SweepArgs};
use crate::eval;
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
    apply_sets(&mut base, &args.set)?;
    let mut table = match &args.designs {
        Some(path) => DesignTable::read(path, &base)?,
        None => {
            let touched: Vec<usize> = args
                .set
                .iter()
                .filter_map(|s| {
                    s.split_once('=')
                        .and_then(|(n, _)| crate::model::param_index(n.trim()))
                })
                .collect();
            DesignTable::from_designs(&touched, vec![base])
        }
    };
    if cfg.simulation.linear {
        table.designs = table.designs.into_iter().map(Params::linearised).collect();
    }
    let speeds = parse_speeds(scenario.speed.as_deref().unwrap_or("50:120:10"))?;
    let seeds = parse_seeds(scenario.road_seed.as_deref().unwrap_or("0..9"))?;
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
            speeds_kmh: &speeds,
            road_seeds: &seeds,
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
