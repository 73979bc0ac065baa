//! Flags shared by several subcommands (scenario, optimiser), the command-line spellings of
//! the library's closed sets, the list parsers, `--set`, and the config after the command
//! line's overrides.

use crate::config::Config;
use crate::error::Error;
use crate::eval::cpu::Precision;
use crate::eval::{speed_is_valid, Backend, MAX_SPEED_KMH};
use crate::model::{param_index, Params, PARAM_UNITS};
use crate::optim::{directions::Partitions, nsga2::Encoding, Algorithm, ConstraintHandling};
use crate::output::report::Format;
use crate::road::RoadKind;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Declares a clap value enum that mirrors a library enum variant for variant, so the library
/// stays free of clap while `--help` lists the values with their docs.
macro_rules! value_enum {
    ($(#[$meta:meta])* $name:ident => $domain:ident { $($(#[$vmeta:meta])* $variant:ident),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
        pub enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl From<$name> for $domain {
            fn from(v: $name) -> Self {
                match v {
                    $($name::$variant => $domain::$variant),+
                }
            }
        }
    };
}

value_enum! {
    /// `--backend`.
    BackendArg => Backend {
        /// The multithreaded CPU backend (f64; f32 with --precision f32).
        Cpu,
        /// A GPU adapter through wgpu (fails if none is usable).
        Gpu,
        /// A discrete/integrated GPU if one exists, else the CPU.
        Auto,
    }
}

value_enum! {
    /// `--precision`.
    PrecisionArg => Precision {
        /// f64 throughout (the default).
        F64,
        /// f32 arithmetic with f64 totals: twice the SIMD lanes, GPU-like accuracy.
        F32,
    }
}

value_enum! {
    /// `--algorithm`.
    AlgorithmArg => Algorithm {
        Nsga2,
        #[value(name = "mopso-cd")]
        MopsoCd,
        Nsga3,
    }
}

value_enum! {
    /// `--encoding`.
    EncodingArg => Encoding {
        /// Real-coded: SBX crossover and polynomial mutation.
        Real,
        /// Binary chromosome (the paper's 15+10+15+11 = 51 bits for k_s, c_s, k_c, c_c).
        Binary,
    }
}

value_enum! {
    /// `--constraints`.
    ConstraintsArg => ConstraintHandling {
        /// Feasible beats infeasible, smaller violation wins (default).
        Feasibility,
        /// The paper's penalty f_p = f + C·violation.
        Penalty,
    }
}

value_enum! {
    /// `--format`.
    FormatArg => Format {
        Csv,
        Json,
        Markdown,
    }
}

value_enum! {
    /// `--road`.
    RoadArg => RoadKind {
        Iso8608,
        Paper,
        Step,
        Bump,
        File,
    }
}

impl OptimiserArgs {
    /// [`crate::optim::Plan::check`] for a problem of `objectives` objectives, with a refused
    /// `--pop` or `--archive` named as the flag where one set it, else as its key in the
    /// `config` file.
    pub fn check_plan(
        &self,
        plan: &crate::optim::Plan,
        objectives: usize,
        config: Option<&PathBuf>,
    ) -> anyhow::Result<()> {
        let given = [
            ("optimize.pop", "--pop ", self.pop.is_some()),
            ("optimize.archive", "--archive ", self.archive.is_some()),
            ("optimize.inertia", "--inertia ", self.inertia.is_some()),
            (
                "optimize.partitions",
                "--partitions ",
                self.partitions.is_some(),
            ),
        ];
        plan.check(objectives)
            .map_err(|e| match (e.as_given(&given), config) {
                (Some(message), _) => anyhow::anyhow!(message),
                (None, Some(path)) => anyhow::anyhow!("{}: {e}", path.display()),
                (None, None) => anyhow::anyhow!(e),
            })
    }

    /// Notes for stderr on a run of `plan` on `objectives` objectives: each flag given that
    /// the algorithm has no use for (a note, not an error, so a script passing one set of
    /// flags to every algorithm still runs), and an NSGA-III population smaller than its
    /// reference directions (named as the flags or config keys that set them, or as the
    /// default where neither did).
    pub fn notes(&self, plan: &crate::optim::Plan, objectives: usize) -> Vec<String> {
        let mut notes = self.unused_by(plan.algorithm);
        if plan.algorithm == Algorithm::Nsga3 {
            let pop = plan.pop;
            let parts = crate::optim::nsga3::partitions_for(objectives, pop, plan.partitions);
            let directions = crate::optim::directions::count(objectives, parts);
            if pop < directions {
                let pop_named = match self.pop {
                    Some(_) => format!("--pop {pop}"),
                    None => format!("the population of {pop}"),
                };
                // The flag, else the config key, else neither set them: the default.
                let parts_named = match (self.partitions, plan.partitions) {
                    (Some(_), _) => format!("--partitions {parts}"),
                    (None, Some(Partitions::One(p))) => format!("`optimize.partitions` = {p}"),
                    (None, Some(Partitions::Two(a, b))) => {
                        format!("`optimize.partitions` = [{a}, {b}]")
                    }
                    (None, None) => format!("the default partitions ({parts})"),
                };
                notes.push(format!(
                    "note: {pop_named} is smaller than the {directions} reference directions of \
                     {parts_named}: at most {pop} of them can hold a solution (Deb & Jain use \
                     about one solution per direction)"
                ));
            }
        }
        notes
    }

    fn unused_by(&self, algorithm: Algorithm) -> Vec<String> {
        let only = |flag: &str, given: bool, user: Algorithm| {
            (given && algorithm != user)
                .then(|| format!("note: {flag} applies to {user} only; {algorithm} ignores it"))
        };
        [
            only("--partitions", self.partitions.is_some(), Algorithm::Nsga3),
            only("--archive", self.archive.is_some(), Algorithm::MopsoCd),
            only("--inertia", self.inertia.is_some(), Algorithm::MopsoCd),
            only("--encoding", self.encoding.is_some(), Algorithm::Nsga2),
            only(
                "--constraints",
                self.constraints.is_some(),
                Algorithm::MopsoCd,
            ),
        ]
        .into_iter()
        .flatten()
        .collect()
    }
}

/// Optimiser flags shared by `problem` and `optimize`.
#[derive(Args, Debug, Clone)]
pub struct OptimiserArgs {
    /// Algorithm (default: the config's, nsga2).
    #[arg(long, value_enum)]
    pub algorithm: Option<AlgorithmArg>,
    /// Population / swarm size.
    #[arg(long)]
    pub pop: Option<usize>,
    /// Generations / iterations.
    #[arg(long)]
    pub generations: Option<usize>,
    /// Seed of the optimiser's ChaCha stream.
    #[arg(long)]
    pub seed: Option<u64>,
    /// NSGA-III reference directions: `P` partitions (Das–Dennis), or `P1,P2` for Deb & Jain's
    /// two layers (default: the most directions that fit --pop).
    #[arg(long, value_name = "P[,P2]", value_parser = parse_partitions)]
    pub partitions: Option<Partitions>,
    /// MOPSO-CD archive capacity (default: the config's, 100).
    #[arg(long, value_name = "N")]
    pub archive: Option<usize>,
    /// MOPSO-CD inertia weight w, from 0 to below 1 (default: the config's, Raquel &
    /// Naval's 0.4).
    #[arg(long, value_name = "W")]
    pub inertia: Option<f64>,
    /// NSGA-II encoding: real (SBX + polynomial mutation) or binary (the paper's 51 bits).
    #[arg(long, value_enum)]
    pub encoding: Option<EncodingArg>,
    /// MOPSO-CD constraint handling: feasibility first, or the paper's penalty function
    /// (default: the config's, feasibility).
    #[arg(long, value_enum)]
    pub constraints: Option<ConstraintsArg>,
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
    /// result, and the --history, are those of an uninterrupted run.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// Start from these designs (CSV: a column per variable, named as in the front --out
    /// writes, whose other columns are ignored): they take the first places of the starting
    /// population, at most --pop, and the rest are drawn at random. Not with --resume.
    #[arg(long, value_name = "FILE.csv")]
    pub initial: Option<PathBuf>,
    /// Write per-generation statistics (evaluations, feasible, non-dominated, violation, hypervolume).
    #[arg(long, value_name = "FILE.csv")]
    pub history: Option<PathBuf>,
    /// Output CSV of the final front.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// No progress display (neither the bar nor the lines of --log-every).
    #[arg(long)]
    pub quiet: bool,
    /// Where stderr is not a terminal (a batch job's log), a progress line at most every S
    /// seconds (0: one a generation) in place of the bar.
    #[arg(long, value_name = "S", default_value_t = 10.0, value_parser = parse_log_every)]
    pub log_every: f64,
    /// Format of the printed tables.
    #[arg(long, value_enum, default_value = "markdown")]
    pub format: FormatArg,
}

/// Flags that describe the driving scenarios and the integration; they override the config.
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// TOML config (defaults: configs/paper.toml, compiled in).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Road kind.
    #[arg(long, value_enum)]
    pub road: Option<RoadArg>,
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

/// The most speeds one list may give.
pub const MAX_SPEEDS: usize = 10_000;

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
            let n = ((b - a) / step + 1e-9).floor();
            if n >= MAX_SPEEDS as f64 {
                return Err(bad(&format!(
                    "the range has {:.3e} speeds, more than the limit of {MAX_SPEEDS}",
                    n + 1.0
                )));
            }
            (0..=n as usize).map(|i| a + i as f64 * step).collect()
        }
        _ => return Err(bad("a range has three parts")),
    };
    if speeds.len() > MAX_SPEEDS {
        return Err(bad(&format!("more than {MAX_SPEEDS} speeds")));
    }
    let mut seen: Vec<u64> = speeds.iter().map(|v| (v + 0.0).to_bits()).collect();
    seen.sort_unstable();
    if seen.windows(2).any(|w| w[0] == w[1]) {
        return Err(bad("a speed is listed twice (its rows would repeat)"));
    }
    if let Some(v) = speeds.iter().find(|v| !speed_is_valid(**v)) {
        return Err(bad(&format!(
            "{v} km/h is out of range (0, {MAX_SPEED_KMH}]"
        )));
    }
    Ok(speeds)
}

/// Extensions of other formats, which a CSV output would only seem to be.
const NOT_CSV: [&str; 11] = [
    "json", "md", "markdown", "html", "toml", "xlsx", "xls", "parquet", "png", "svg", "pdf",
];

/// Refuses a name that promises another format for an output that is always CSV
/// (`--out`, `--history`, `--series`): `--out res.json` would hold CSV.
fn check_csv_name(flag: &str, path: &std::path::Path) -> Result<()> {
    if !matches!(flag, "--out" | "--history" | "--series") {
        return Ok(());
    }
    let Some(ext) = path.extension().and_then(|e| e.to_str()) else {
        return Ok(());
    };
    let ext = ext.to_ascii_lowercase();
    if NOT_CSV.contains(&ext.as_str()) {
        let figures = if matches!(ext.as_str(), "png" | "svg" | "pdf") {
            " (figures go to --plot)"
        } else {
            ""
        };
        anyhow::bail!(
            "{}: {flag} is written as CSV, not .{ext}: give it a .csv name{figures}",
            path.display()
        );
    }
    Ok(())
}

/// Checks every output path before any work (its folder exists and is writable, it is no
/// input file and no other output, a `--plot` names a figure format, and a CSV output no
/// other format), so a long run cannot fail at its end, or lose one output under another,
/// for a bad path.
pub fn check_outputs(
    outputs: &[(&str, Option<&PathBuf>)],
    inputs: &[Option<&PathBuf>],
) -> Result<()> {
    let inputs: Vec<&std::path::Path> = inputs.iter().flatten().map(|p| p.as_path()).collect();
    if inputs
        .iter()
        .filter(|p| crate::error::is_standard_stream(p))
        .count()
        > 1
    {
        anyhow::bail!(
            "two inputs are `-`: only one of them can be standard input; give the others as files"
        );
    }
    let given: Vec<(&str, &PathBuf)> = outputs
        .iter()
        .filter_map(|&(flag, path)| path.map(|p| (flag, p)))
        .collect();
    for (i, &(flag, path)) in given.iter().enumerate() {
        crate::atomic::check_writable(flag, path, &inputs)?;
        if crate::atomic::names_standard_output(path) {
            super::STDOUT_IS_DATA.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        if flag == "--plot" {
            crate::output::plot::check_path(flag, path)?;
        }
        check_csv_name(flag, path)?;
        if let Some((other, _)) = given[..i]
            .iter()
            .find(|(_, p)| crate::atomic::same_file(p, path))
        {
            anyhow::bail!(
                "{}: {flag} and {other} name the same file: one output would overwrite the \
                 other; give each its own name",
                path.display()
            );
        }
    }
    Ok(())
}

/// Refuses `-` (standard input) among a sharded run's `inputs`: every part reads them again,
/// and a part's manifest records the designs' hash.
pub fn check_shard_inputs(sharded: bool, inputs: &[Option<&PathBuf>]) -> Result<()> {
    if let Some(p) = inputs
        .iter()
        .flatten()
        .find(|p| sharded && crate::error::is_standard_stream(p))
    {
        anyhow::bail!(
            "{}: a sharded run reads its inputs in every part, so they must be files, not \
             standard input: save them to a file first",
            p.display()
        );
    }
    Ok(())
}

/// Writes the manifest beside shard part `path` of `command`: a hash of the designs
/// (`designs`: the file's bytes, or the `--set`s), the resolved config, the backend and any
/// `--precision`, with the shard's place in the whole output and `part`, the fingerprint of
/// the part's bytes as written.
#[allow(clippy::too_many_arguments)]
pub fn write_part_manifest(
    path: &std::path::Path,
    part: String,
    command: &str,
    shard: crate::output::shard::Shard,
    rows: &std::ops::Range<usize>,
    total_rows: usize,
    designs: &[u8],
    cfg: &Config,
    backend: Backend,
) -> Result<()> {
    use crate::output::shard::{inputs_hash, write_manifest, Manifest};
    let config = serde_json::to_vec(cfg).expect("a config serialises");
    // The CPU backend's precision changes the rows: parts of an f32 and an f64 run are foreign.
    let backend = match super::precision() {
        Some(p) => format!("{backend:?} {}", p.name()),
        None => format!("{backend:?}"),
    };
    write_manifest(
        path,
        &Manifest {
            ridepop: env!("CARGO_PKG_VERSION").into(),
            command: command.into(),
            inputs: inputs_hash(&[designs, &config, backend.as_bytes()]),
            shard: shard.k,
            shards: shard.n,
            first_row: rows.start,
            end_row: rows.end,
            total_rows,
            part: Some(part),
        },
    )?;
    Ok(())
}

/// The input files a scenario's flags name.
impl ScenarioArgs {
    pub fn inputs(&self) -> [Option<&PathBuf>; 2] {
        [self.config.as_ref(), self.road_file.as_ref()]
    }
}

/// Parses `--log-every`: seconds, 0 or more.
pub fn parse_log_every(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(s) if s >= 0.0 && s.is_finite() => Ok(s),
        _ => Err(format!(
            "`{text}` is not valid: expected seconds, 0 or more (0: every generation)"
        )),
    }
}

/// Parses `--partitions`: `12` or `3,2`.
pub fn parse_partitions(text: &str) -> Result<Partitions, String> {
    let num = |s: &str| {
        s.trim()
            .parse::<usize>()
            .ok()
            .filter(|&p| p >= 1)
            .ok_or_else(|| format!("`{text}` is not valid: expected P or P1,P2 with integers >= 1"))
    };
    match text.split_once(',') {
        Some((a, b)) => Ok(Partitions::Two(num(a)?, num(b)?)),
        None => Ok(Partitions::One(num(text)?)),
    }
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
    if let (Some(road), Some(file)) = (args.road, &args.road_file) {
        if RoadKind::from(road) != RoadKind::File {
            anyhow::bail!(
                "--road {} and --road-file {} contradict each other: --road-file implies --road file; drop one",
                RoadKind::from(road),
                file.display()
            );
        }
    }
    if let Some(road) = args.road {
        cfg.road.kind = road.into();
    }
    if let Some(file) = &args.road_file {
        cfg.road.kind = RoadKind::File;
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
    // A bad value a flag set is named as the flag, as the user wrote it.
    let given = [
        ("simulation.dt", "--dt ", args.dt.is_some()),
        (
            "simulation.duration",
            "--duration ",
            args.duration.is_some(),
        ),
        ("road.class", "--class ", args.class.is_some()),
    ];
    cfg.validate().map_err(|e| match e.as_given(&given) {
        Some(message) => anyhow::anyhow!(message),
        None => anyhow::anyhow!(e.to_string().replace("config key", "setting")),
    })?;
    Ok(cfg)
}

/// Applies `NAME=VALUE` overrides to a design. Refused: a parameter set twice (which would
/// silently keep the last), several pairs in one `--set`, and a nonlinear stiffness on the
/// linear model (`linear`), which sets it to 0 whatever it is given.
pub fn apply_sets(design: &mut Params, sets: &[String], linear: bool) -> Result<Vec<usize>, Error> {
    let mut touched = Vec::new();
    for s in sets {
        let (name, value) = s.split_once('=').ok_or_else(|| {
            Error::Invalid(format!(
                "--set `{s}`: expected NAME=VALUE, e.g. --set k_s=11750"
            ))
        })?;
        let name = name.trim();
        let i = param_index(name)
            .ok_or_else(|| crate::output::table::unknown_parameter(name.into(), name))?;
        if value.contains('=') {
            return Err(Error::Invalid(format!(
                "--set `{s}`: one NAME=VALUE per --set, e.g. --set k_s=11750 --set c_s=700"
            )));
        }
        if touched.contains(&i) {
            return Err(Error::Invalid(format!(
                "--set {name} is given twice: give each parameter once"
            )));
        }
        if linear && crate::model::NONLINEAR_PARAMS.contains(&i) {
            return Err(crate::model::lost_on_the_linear_model(&format!(
                "--set {name}=…"
            )));
        }
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "--set {name}=`{}`: not a finite number; expected a value in {}, e.g. --set {name}={}",
                    value.trim(),
                    PARAM_UNITS[i],
                    crate::model::PAPER_VALUES[i]
                ))
            })?;
        design.set(i, v);
        touched.push(i);
    }
    design.validate()?;
    Ok(touched)
}

/// Refuses a designs file (`path`, with `header`) that gives a nonlinear stiffness to the
/// linear model, which would set it to 0 whatever the file says.
pub fn check_linear_columns(path: &std::path::Path, header: &[String], linear: bool) -> Result<()> {
    if !linear {
        return Ok(());
    }
    let nonlinear = |h: &String| {
        crate::model::param_index(h.trim())
            .is_some_and(|i| crate::model::NONLINEAR_PARAMS.contains(&i))
    };
    match header.iter().find(|h| nonlinear(h)) {
        Some(h) => Err(crate::model::lost_on_the_linear_model(&format!(
            "{}: column `{}`",
            path.display(),
            h.trim()
        ))
        .into()),
        None => Ok(()),
    }
}

/// Where `evaluate` and `sweep` keep the rows that finished before a failure: beside `out`, with
/// `.partial` before its extension (`res.csv` → `res.partial.csv`), so that no file at `out`
/// looks complete; a device or pipe (`--out /dev/stdout`) takes them itself.
pub fn partial_path(out: &std::path::Path) -> PathBuf {
    if !crate::atomic::is_plain_file_output(out) {
        return out.to_path_buf();
    }
    let stem = out.file_stem().map_or_else(
        || std::ffi::OsString::from("out"),
        std::ffi::OsStr::to_os_string,
    );
    let mut name = stem;
    name.push(".partial");
    if let Some(ext) = out.extension() {
        name.push(".");
        name.push(ext);
    }
    out.with_file_name(name)
}
