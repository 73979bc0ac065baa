//! The command line, the only layer that knows clap or prints: it parses flags, reads the
//! config, calls the library and renders what comes back (tables, CSVs, figures, progress,
//! messages). One file per subcommand; shared flags in [`args`].

pub mod args;
mod bench;
mod evaluate;
pub mod interrupt;
mod merge;
mod optimize;
mod progress;
mod response;
mod road;
mod simulate;
mod slurm;
mod sweep;

pub use args::{apply_sets, parse_seeds, parse_speeds, resolve_config};

use crate::error::Error;
use crate::eval::{self, Backend, Evaluator};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "ridepop",
    version,
    about = "Evaluate and optimise quarter-car suspension-seat-driver designs by the thousand, on GPU or CPU"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// GPU adapters to use, by their index in `ridepop devices` (e.g. 0,2; an index may
    /// repeat); default: every adapter of the best kind.
    #[arg(long, global = true, value_delimiter = ',', value_name = "I,J")]
    pub devices: Option<Vec<usize>>,
    /// Number type of the CPU backend: f64 (default) or f32 (twice the SIMD lanes, the GPU's
    /// accuracy). The GPU backend always computes in f32.
    #[arg(long, global = true, value_enum, value_name = "P")]
    pub precision: Option<args::PrecisionArg>,
}

impl Cli {
    /// Parses the process's arguments. Every command takes an argument that looks like a
    /// negative number as a value, so `--duration -1` reaches the check that says what is
    /// valid instead of clap's "unexpected argument '-1' found".
    pub fn from_env() -> Self {
        use clap::{CommandFactory, FromArgMatches};
        fn negatives_as_values(command: clap::Command) -> clap::Command {
            command
                .allow_negative_numbers(true)
                .mut_subcommands(negatives_as_values)
        }
        let matches = negatives_as_values(Self::command()).get_matches();
        Self::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
    }
}

/// `--devices`, set once by [`run`] before any evaluator is made.
static DEVICES: std::sync::OnceLock<Option<Vec<usize>>> = std::sync::OnceLock::new();
/// `--precision`, likewise.
static PRECISION: std::sync::OnceLock<Option<eval::cpu::Precision>> = std::sync::OnceLock::new();

/// The `--precision` given, if any.
pub(crate) fn precision() -> Option<eval::cpu::Precision> {
    PRECISION.get().copied().flatten()
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Evaluate every design of a CSV on every speed × road seed; one metrics row each.
    Evaluate(evaluate::EvaluateArgs),
    /// Simulate one design and print its metrics (optionally its time series).
    Simulate(simulate::SimulateArgs),
    /// Export a road profile as CSV (x,z).
    Road(road::RoadArgs),
    /// Measure evaluator throughput (designs/s) on random designs inside the SPEC §6 bounds.
    Bench(bench::BenchArgs),
    /// List the GPU adapters wgpu finds.
    Devices,
    /// Run NSGA-II, NSGA-III or MOPSO-CD on a test problem (constr, tnk, bnh, srn, zdt1–3, dtlz1–2).
    Problem(optimize::ProblemArgs),
    /// Optimise the suspension (SPEC §6); with no arguments, the paper's setting.
    Optimize(optimize::OptimizeArgs),
    /// Speed sweep with ISO 2631-1 health and comfort: every design × speed × seed in one batch.
    Sweep(sweep::SweepArgs),
    /// Frequency response from road displacement to head, upper torso, sprung mass and deflections.
    Response(response::ResponseArgs),
    /// Join the parts of a sharded evaluate or sweep (--shard K/N) into one CSV, identical to
    /// the unsharded output.
    Merge(merge::MergeArgs),
    /// Write (and with --submit, submit) a Slurm job array of a sharded evaluate or sweep,
    /// and the merge job after it.
    Slurm(slurm::SlurmArgs),
}

/// Set when an output file is standard output (`--out -`): the reports [`emit`] writes then
/// go to standard error, so that standard output holds the data alone.
pub(crate) static STDOUT_IS_DATA: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// Writes `text` to standard output (to standard error when an output file is standard
/// output, [`STDOUT_IS_DATA`]). A failure (a full disk behind `>`) is an error that says so,
/// not a panic; a closed pipe (`| head`) ends the process quietly through SIGPIPE.
pub(crate) fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    if STDOUT_IS_DATA.load(std::sync::atomic::Ordering::Relaxed) {
        let mut err = std::io::stderr().lock();
        return err
            .write_all(text.as_bytes())
            .and_then(|()| err.flush())
            .context("cannot write to standard error");
    }
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to standard output")
}

/// The evaluator for `backend`, with `auto`'s choice said on stderr; a `gpu` request that no
/// adapter can serve says how to use the CPU instead.
fn make_evaluator(backend: Backend) -> Result<Box<dyn Evaluator>> {
    let devices = DEVICES.get().and_then(|d| d.as_deref());
    let selected = eval::make_evaluator_on(backend, devices, precision()).map_err(|e| {
        let hint = matches!(e, Error::NoGpu(_));
        let err = anyhow::Error::new(e);
        if hint {
            err.context("--backend gpu found no GPU to run on (--backend cpu runs on the CPU)")
        } else {
            err
        }
    })?;
    if let Some(choice) = selected.choice {
        eprintln!("{choice}");
    }
    Ok(selected.evaluator)
}

/// Opens the evaluator for a backend (in a real run, the one `--backend` and `--devices` name).
pub type OpenEvaluator<'a> = dyn Fn(Backend) -> Result<Box<dyn Evaluator>> + 'a;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    run_with(cli, &make_evaluator)
}

/// As [`run`], with `evaluate`, `sweep` and `optimize` evaluating on what `open` returns
/// (tests drive whole commands on a backend that fails partway); the other commands open the
/// real backends.
pub fn run_with(cli: Cli, open: &OpenEvaluator<'_>) -> Result<()> {
    // Set again by this command's outputs, if one is standard output.
    STDOUT_IS_DATA.store(false, std::sync::atomic::Ordering::Relaxed);
    let _ = DEVICES.set(cli.devices.clone());
    let _ = PRECISION.set(cli.precision.map(Into::into));
    match cli.command {
        Command::Evaluate(a) => evaluate::run(a, open),
        Command::Simulate(a) => simulate::run(a),
        Command::Road(a) => road::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Devices => devices(),
        Command::Problem(a) => optimize::problem(a),
        Command::Optimize(a) => optimize::optimize(a, open),
        Command::Sweep(a) => sweep::run(a, open),
        Command::Response(a) => response::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Slurm(a) => slurm::run(a),
    }
}

/// `ridepop devices`.
fn devices() -> Result<()> {
    let list = eval::gpu::list_adapters();
    if list.is_empty() {
        // Both variables narrow the search; a filter that matches nothing reads like "no GPU".
        let filter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(n) => format!(
                ", WGPU_ADAPTER_NAME={n}: only adapters whose name contains it are listed; unset it to see every adapter"
            ),
            Err(_) => String::new(),
        };
        emit(&format!(
            "no GPU adapters found (WGPU_BACKEND={}{filter})\n",
            std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "unset".into())
        ))?;
    }
    for line in list {
        emit(&format!("{line}\n"))?;
    }
    Ok(())
}
