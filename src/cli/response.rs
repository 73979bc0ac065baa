//! `ridepop response`: frequency response gains, their peaks, CSV and figure.

use super::args::{apply_sets, resolve_config, FormatArg, ScenarioArgs};
use super::emit;
use crate::atomic::CsvOut;
use crate::output::plot::{self, ResponseFigure, ResponseLine};
use crate::output::report::{Format, Table};
use crate::studies::response::{
    linear_gains, log_frequencies, peaks, stepped_sine_gains, RESPONSE_OUTPUTS,
};
use anyhow::{bail, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ResponseArgs {
    /// TOML config (defaults: configs/paper.toml).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Override a parameter, e.g. `--set k_s=11750` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Linear model (exact transfer functions only).
    #[arg(long)]
    pub linear: bool,
    /// Lowest frequency (Hz).
    #[arg(long, default_value_t = 0.5)]
    pub fmin: f64,
    /// Highest frequency (Hz).
    #[arg(long, default_value_t = 30.0)]
    pub fmax: f64,
    /// Frequencies, log-spaced (3 to 10 000).
    #[arg(long, default_value_t = 80)]
    pub points: usize,
    /// Road sine amplitude for the nonlinear stepped-sine estimate (m).
    #[arg(long, default_value_t = 0.05)]
    pub amplitude: f64,
    /// Output CSV (f, then each gain).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Figure of the gains (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Format of the printed peak table.
    #[arg(long, value_enum, default_value = "markdown")]
    pub format: FormatArg,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The most frequencies a response may have: 100 per octave over 0.5–30 Hz is about 600.
const MAX_POINTS: usize = 10_000;

/// `ridepop response`.
pub fn run(args: ResponseArgs) -> Result<()> {
    let scenario = ScenarioArgs {
        config: args.config.clone(),
        linear: args.linear,
        ..Default::default()
    };
    super::args::check_outputs(
        &[("--out", args.out.as_ref()), ("--plot", args.plot.as_ref())],
        &[args.config.as_ref()],
    )?;
    let cfg = resolve_config(&scenario)?;
    let mut design = cfg.base_design();
    apply_sets(&mut design, &args.set, cfg.simulation.linear)?;
    if !(args.fmin > 0.0 && args.fmax > args.fmin && args.fmax.is_finite()) {
        bail!(
            "--fmin {} / --fmax {} are not valid: expected 0 < fmin < fmax (Hz)",
            args.fmin,
            args.fmax
        );
    }
    if !(3..=MAX_POINTS).contains(&args.points) {
        bail!(
            "--points {} is not valid: expected 3 to {MAX_POINTS} log-spaced frequencies (the \
             nonlinear model's estimate runs one simulation per frequency)",
            args.points
        );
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
    let nyquist = 0.5 / dt;
    let nonlinear = !cfg.simulation.linear
        && (design.get(crate::model::p::K_TNL) != 0.0 || design.get(crate::model::p::K_SNL) != 0.0);
    if nonlinear && args.fmax >= nyquist {
        bail!(
            "--fmax {} Hz is at or above the Nyquist frequency {nyquist} Hz of dt = {dt} s: the stepped-sine estimate would alias; use a smaller --dt or --fmax below {nyquist}",
            args.fmax
        );
    }
    let f = log_frequencies(args.fmin, args.fmax, args.points);
    let exact: Vec<[f64; 5]> = f.iter().map(|&x| linear_gains(&design, x)).collect();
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
    // The frequencies whose nonlinear run diverged (a gain not finite): said, not left blank.
    let diverged: Vec<f64> = estimate.as_ref().map_or_else(Vec::new, |e| {
        f.iter()
            .zip(e)
            .filter(|(_, g)| g.iter().any(|v| !v.is_finite()))
            .map(|(&x, _)| x)
            .collect()
    });
    if let (Some(&first), Some(&last)) = (diverged.first(), diverged.last()) {
        let (k_t, k_tnl) = (
            design.get(crate::model::p::K_T),
            design.get(crate::model::p::K_TNL),
        );
        let why = if k_tnl > 0.0 {
            format!(
                "; SPEC's quadratic tyre force stops pulling the wheel back once the tyre is \
                 k_t/k_tnl = {:.3} m off the road, and the model has no lift-off, so a smaller \
                 --amplitude keeps it in range",
                k_t / k_tnl
            )
        } else {
            "; a smaller --amplitude keeps the stiffening suspension in range".to_string()
        };
        eprintln!(
            "note: the nonlinear model diverged at {} of the {} frequencies \
             ({first:.2}–{last:.2} Hz) with a {} m road amplitude: their gains are NaN and give \
             no peak{why}",
            diverged.len(),
            f.len(),
            args.amplitude
        );
    }
    let method = if nonlinear {
        format!("nonlinear model: stepped sine in the time domain (RK4, dt = {dt} s), road amplitude {} m, fundamental by single-bin DFT; linearised model: exact", args.amplitude)
    } else {
        "linear model: exact complex transfer function".to_string()
    };
    if let Some(path) = &args.out {
        let mut w = CsvOut::create(path)?;
        let mut header = vec!["f_hz".to_string()];
        header.extend(RESPONSE_OUTPUTS.iter().map(|(n, _)| format!("{n}_linear")));
        if estimate.is_some() {
            header.extend(
                RESPONSE_OUTPUTS
                    .iter()
                    .map(|(n, _)| format!("{n}_nonlinear")),
            );
        }
        w.record(&header)?;
        for (i, &x) in f.iter().enumerate() {
            let mut rec = vec![format!("{x}")];
            rec.extend(exact[i].iter().map(|v| format!("{v}")));
            if let Some(e) = &estimate {
                rec.extend(e[i].iter().map(|v| format!("{v}")));
            }
            w.record(&rec)?;
        }
        w.commit()?;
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
            .map(|e| {
                let gains: Vec<f64> = e.iter().map(|g| g[k]).collect();
                let lost = gains.iter().filter(|g| !g.is_finite()).count();
                match (fmt(&gains), lost) {
                    (found, 0) => found,
                    (found, _) if found.is_empty() => format!("diverged at {lost} frequencies"),
                    (found, _) => format!("{found} (diverged at {lost} frequencies)"),
                }
            })
            .unwrap_or_else(|| "–".into());
        t.push(vec![name.to_string(), unit.to_string(), fmt(&lin), non]);
    }
    emit(&t.render(Format::from(args.format)))?;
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
