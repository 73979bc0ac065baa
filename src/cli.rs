//! The command line (clap derive): one function per subcommand, turning flags and the config
//! into library calls. No physics lives here.

use crate::config::Config;
use crate::error::Error;
use crate::eval::{self, BackendChoice, Batch, Scenario};
use crate::model::{param_index, Params, PARAM_NAMES, PARAM_UNITS};
use crate::road::RoadProfile;
use crate::table::{self, DesignTable};
use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "ridepop",
    version,
    about = "Evaluate and optimise quarter-car suspension-seat-driver designs by the thousand, on GPU or CPU"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Evaluate every design of a CSV on every speed × road seed; one metrics row each.
    Evaluate(EvaluateArgs),
    /// Simulate one design and print its metrics (optionally its time series).
    Simulate(SimulateArgs),
    /// Export a road profile as CSV (x,z).
    Road(RoadArgs),
    /// Measure evaluator throughput (designs/s) on random designs inside the SPEC §6 bounds.
    Bench(BenchArgs),
    /// List the GPU adapters wgpu finds.
    Devices,
    /// Run NSGA-II or MOPSO-CD on a test problem (constr, tnk, bnh, srn, zdt1–3).
    Problem(ProblemArgs),
    /// Optimise the suspension (SPEC §6); with no arguments, the paper's setting.
    Optimize(OptimizeArgs),
    /// Speed sweep with ISO 2631-1 health and comfort: every design × speed × seed in one batch.
    Sweep(SweepArgs),
    /// Frequency response from road displacement to head, upper torso, sprung mass and deflections.
    Response(ResponseArgs),
}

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
    pub backend: BackendChoice,
    /// Output CSV (one row per design × speed).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Figure of a_wh and vdv_h against speed (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Format of the printed table.
    #[arg(long, value_enum, default_value = "markdown")]
    pub format: crate::report::Format,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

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
    /// Frequencies, log-spaced.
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
    pub format: crate::report::Format,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Algorithm {
    Nsga2,
    #[value(name = "mopso-cd")]
    MopsoCd,
}

/// Optimiser flags shared by `problem` and `optimize`.
#[derive(Args, Debug, Clone)]
pub struct OptimiserArgs {
    /// Algorithm (default: the config's, nsga2).
    #[arg(long, value_enum)]
    pub algorithm: Option<Algorithm>,
    /// Population / swarm size.
    #[arg(long)]
    pub pop: Option<usize>,
    /// Generations / iterations.
    #[arg(long)]
    pub generations: Option<usize>,
    /// Seed of the optimiser's ChaCha stream.
    #[arg(long)]
    pub seed: Option<u64>,
    /// NSGA-II encoding: real (SBX + polynomial mutation) or binary (the paper's 51 bits).
    #[arg(long, value_enum)]
    pub encoding: Option<crate::optim::nsga2::Encoding>,
    /// MOPSO-CD constraint handling: feasibility first, or the paper's penalty function.
    #[arg(long, value_enum, default_value = "feasibility")]
    pub constraints: crate::optim::ConstraintHandling,
    /// Stop once this many evaluations were spent (checked after each generation).
    #[arg(long, value_name = "N")]
    pub max_evaluations: Option<usize>,
    /// Stop once this many seconds of wall time have passed (checked after each generation).
    #[arg(long, value_name = "S")]
    pub max_seconds: Option<f64>,
    /// Write the whole optimiser state here every --checkpoint-every generations and at the end.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Generations between checkpoints.
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub checkpoint_every: usize,
    /// Continue a run from its checkpoint (same problem, algorithm, --pop and --seed); the
    /// result is bit-identical to an uninterrupted run.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// Write per-generation statistics (evaluations, feasible, non-dominated, violation, hypervolume).
    #[arg(long, value_name = "FILE.csv")]
    pub history: Option<PathBuf>,
    /// Output CSV of the final front.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Format of the printed tables.
    #[arg(long, value_enum, default_value = "markdown")]
    pub format: crate::report::Format,
}

#[derive(Args, Debug)]
pub struct ProblemArgs {
    /// constr, tnk, bnh, srn, zdt1, zdt2 or zdt3.
    pub name: String,
    #[command(flatten)]
    pub opt: OptimiserArgs,
}

#[derive(Args, Debug)]
pub struct OptimizeArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub opt: OptimiserArgs,
    /// Backend: cpu, gpu, or auto.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendChoice,
    /// Figure of the front in key 2-D projections (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Flags that describe the driving scenarios and the integration; they override the config.
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// TOML config (defaults: configs/paper.toml, compiled in).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Road kind.
    #[arg(long, value_parser = ["iso8608", "paper", "step", "bump", "file"])]
    pub road: Option<String>,
    /// Road profile CSV with header x,z (m); implies --road file.
    #[arg(long, value_name = "FILE.csv")]
    pub road_file: Option<PathBuf>,
    /// ISO 8608 class letter A–H.
    #[arg(long)]
    pub class: Option<String>,
    /// Road seeds: `3`, `1,2,5` or an inclusive range `0..9`.
    #[arg(long, value_name = "LIST")]
    pub road_seed: Option<String>,
    /// Speeds (km/h): `80`, `50,80,120` or `start:stop:step` (inclusive), e.g. `50:120:10`.
    #[arg(long, value_name = "LIST")]
    pub speed: Option<String>,
    /// Simulated duration per run (s).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// RK4 step (s).
    #[arg(long, value_name = "S")]
    pub dt: Option<f64>,
    /// Linear model: k_tnl = k_snl = 0.
    #[arg(long)]
    pub linear: bool,
}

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
    pub backend: BackendChoice,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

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
    pub backend: BackendChoice,
    /// Figure of head and upper-torso acceleration, suspension travel and tyre deflection,
    /// this design against the classical one (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Format of the printed metrics table (default: a readable text table).
    #[arg(long, value_enum)]
    pub format: Option<crate::report::Format>,
}

#[derive(Args, Debug)]
pub struct RoadArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Profile length (m).
    #[arg(long, default_value_t = 250.0, value_name = "M")]
    pub length: f64,
    /// Grid step (m); default from the config (5 mm).
    #[arg(long, value_name = "M")]
    pub dx: Option<f64>,
    /// Output CSV (x,z).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Backends to measure, comma-separated: cpu, gpu.
    #[arg(long, default_value = "cpu", value_delimiter = ',')]
    pub backend: Vec<BackendChoice>,
    /// Batch sizes, comma-separated.
    #[arg(long, default_value = "2000", value_delimiter = ',')]
    pub designs: Vec<usize>,
    /// Simulated seconds per design.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// RK4 step (s).
    #[arg(long, default_value_t = 0.5e-3)]
    pub dt: f64,
    /// Timed repetitions per point (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Also write the table as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
}

/// Parses a speed list: `80`, `50,80,120` or `start:stop:step` (inclusive).
pub fn parse_speeds(text: &str) -> Result<Vec<f64>, Error> {
    let bad = |why: &str| {
        Error::Invalid(format!(
            "--speed `{text}`: {why}; expected `80`, `50,80,120` or `50:120:10` (km/h)"
        ))
    };
    let parts: Vec<&str> = text.split(':').collect();
    let num = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("`{s}` is not a number")))
    };
    let speeds = match parts.len() {
        1 => text.split(',').map(num).collect::<Result<Vec<_>, _>>()?,
        3 => {
            let (a, b, step) = (num(parts[0])?, num(parts[1])?, num(parts[2])?);
            if !(step > 0.0) || b < a {
                return Err(bad("a range needs start <= stop and step > 0"));
            }
            let n = ((b - a) / step + 1e-9).floor() as usize;
            (0..=n).map(|i| a + i as f64 * step).collect()
        }
        _ => return Err(bad("a range has three parts")),
    };
    if let Some(v) = speeds.iter().find(|v| !(**v > 0.0 && **v <= 1000.0)) {
        return Err(bad(&format!("{v} km/h is out of range (0, 1000]")));
    }
    Ok(speeds)
}

/// Parses a seed list: `3`, `1,2,5` or an inclusive range `0..9`.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, Error> {
    let bad = |why: &str| {
        Error::Invalid(format!(
            "--road-seed `{text}`: {why}; expected `3`, `1,2,5` or `0..9`"
        ))
    };
    let num = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|_| bad(&format!("`{s}` is not a non-negative integer")))
    };
    if let Some((a, b)) = text.split_once("..") {
        let (a, b) = (num(a)?, num(b.trim_start_matches('='))?);
        if b < a {
            return Err(bad("range end is below its start"));
        }
        if b - a > 1_000_000 {
            return Err(bad("more than a million seeds"));
        }
        return Ok((a..=b).collect());
    }
    text.split(',').map(num).collect()
}

/// The config after the command-line overrides.
pub fn resolve_config(args: &ScenarioArgs) -> Result<Config> {
    let mut cfg = match &args.config {
        Some(path) => Config::load(path)?,
        None => Config::default(),
    };
    if let Some(road) = &args.road {
        cfg.road.kind = road.clone();
    }
    if let Some(file) = &args.road_file {
        cfg.road.kind = "file".into();
        cfg.road.file = Some(file.clone());
    }
    if let Some(class) = &args.class {
        cfg.road.class = class.clone();
        cfg.road.gd_n0 = None;
    }
    if let Some(s) = &args.road_seed {
        cfg.scenarios.road_seeds = parse_seeds(s)?;
    }
    if let Some(s) = &args.speed {
        cfg.scenarios.speeds_kmh = parse_speeds(s)?;
    }
    if let Some(d) = args.duration {
        cfg.simulation.duration = d;
    }
    if let Some(dt) = args.dt {
        cfg.simulation.dt = dt;
    }
    if args.linear {
        cfg.simulation.linear = true;
    }
    cfg.validate()
        .map_err(|e| anyhow::anyhow!(e.to_string().replace("config key", "setting")))?;
    Ok(cfg)
}

/// Every speed × road seed of the config, speed-major.
pub fn scenarios(cfg: &Config) -> Vec<Scenario> {
    let mut out = Vec::new();
    for &speed_kmh in &cfg.scenarios.speeds_kmh {
        for &road_seed in &cfg.scenarios.road_seeds {
            out.push(Scenario {
                speed_kmh,
                road_seed,
            });
        }
    }
    out
}

/// Applies `NAME=VALUE` overrides to a design.
pub fn apply_sets(design: &mut Params, sets: &[String]) -> Result<Vec<usize>, Error> {
    let mut touched = Vec::new();
    for s in sets {
        let (name, value) = s.split_once('=').ok_or_else(|| {
            Error::Invalid(format!(
                "--set `{s}`: expected NAME=VALUE, e.g. --set k_s=11750"
            ))
        })?;
        let name = name.trim();
        let i = param_index(name).ok_or_else(|| Error::UnknownParam {
            name: name.into(),
            valid: PARAM_NAMES.join(", "),
        })?;
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| Error::Param {
                name: name.into(),
                value: f64::NAN,
                valid: format!("a number in {}, got `{}`", PARAM_UNITS[i], value.trim()),
            })?;
        design.set(i, v);
        touched.push(i);
    }
    design.validate()?;
    Ok(touched)
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Evaluate(a) => evaluate(a),
        Command::Simulate(a) => crate::studies::simulate(a),
        Command::Road(a) => road(a),
        Command::Bench(a) => crate::bench::bench(a),
        Command::Devices => devices(),
        Command::Problem(a) => crate::optimize::problem(a),
        Command::Optimize(a) => crate::optimize::optimize(a),
        Command::Sweep(a) => crate::studies::sweep(a),
        Command::Response(a) => crate::studies::response(a),
    }
}

fn evaluate(args: EvaluateArgs) -> Result<()> {
    let cfg = resolve_config(&args.scenario)?;
    let mut table = DesignTable::read(&args.designs, &cfg.base_design())?;
    if cfg.simulation.linear {
        table.designs = table.designs.into_iter().map(Params::linearised).collect();
    }
    let scen = scenarios(&cfg);
    let batch = Batch::new(
        table.designs.clone(),
        scen.clone(),
        &cfg.road_spec()?,
        cfg.road.dx,
        cfg.run_settings(),
    )
    .map_err(|e| match e {
        // Design d (1-based) is on CSV row d + 1, below the header.
        Error::Design { row, inner } => {
            anyhow::anyhow!("{}: row {}: {inner}", args.designs.display(), row + 1)
        }
        other => anyhow::anyhow!(other),
    })?;
    let evaluator = eval::make_evaluator(args.backend)?;
    let bar = crate::studies::spinner(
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
            let f = std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?;
            table::write_metrics(std::io::BufWriter::new(f), &table, &scen, &rows)?;
            let feasible = rows.iter().filter(|m| m.feasible).count();
            eprintln!(
                "wrote {} rows ({} feasible) to {}",
                rows.len(),
                feasible,
                path.display()
            );
        }
        None => table::write_metrics(std::io::stdout().lock(), &table, &scen, &rows)?,
    }
    Ok(())
}

fn road(args: RoadArgs) -> Result<()> {
    let mut cfg = resolve_config(&args.scenario)?;
    if let Some(dx) = args.dx {
        cfg.road.dx = dx;
    }
    if !(args.length > 0.0 && args.length.is_finite()) {
        bail!("--length {} is not valid: expected > 0 m", args.length);
    }
    let spec = cfg.road_spec()?;
    let seed = cfg.scenarios.road_seeds[0];
    if cfg.scenarios.road_seeds.len() > 1 {
        eprintln!("note: `road` exports one profile; using road seed {seed}");
    }
    let profile = RoadProfile::generate(&spec, seed, args.length, cfg.road.dx)?;
    profile.write_csv(&args.out)?;
    let rms = (profile.z.iter().map(|z| z * z).sum::<f64>() / profile.z.len() as f64).sqrt();
    eprintln!(
        "wrote {} points ({} m, rms {:.4e} m) to {}",
        profile.z.len(),
        profile.length(),
        rms,
        args.out.display()
    );
    Ok(())
}

fn devices() -> Result<()> {
    let list = eval::gpu::list_adapters();
    if list.is_empty() {
        println!(
            "no GPU adapters found (WGPU_BACKEND={})",
            std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "unset".into())
        );
    }
    for line in list {
        println!("{line}");
    }
    Ok(())
}
