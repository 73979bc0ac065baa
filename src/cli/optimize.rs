//! `ridepop problem` and `ridepop optimize`: settings from the config and flags, the
//! progress bar and `--history` log, the output CSVs, and the paper's report tables (Table 2
//! for test problems, Tables 4 and 5 for the suspension).

use super::args::{resolve_config, BackendArg, OptimiserArgs, ScenarioArgs};
use super::emit;
use super::progress::LogLines;
use crate::atomic::CsvOut;
use crate::eval::Stoppable;
use crate::metrics::{m, metric_index, METRIC_NAMES, METRIC_UNITS};
use crate::optim::nsga2::Encoding;
use crate::optim::pareto::{hypervolume, igd};
use crate::optim::{
    directions, nsga3, Algorithm, ConstraintHandling, Control, Front, GenerationStats, Plan,
    Problem,
};
use crate::output::plot::{self, FrontFigure};
use crate::output::report::{render_all, Format, Table};
use crate::output::table::read_initial;
use crate::problems::suspension::SuspensionProblem;
use crate::problems::TestProblem;
use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

/// Progress on stderr (a bar on a terminal, else a plain line every `--log-every` seconds;
/// nothing with `--quiet`) and the optional history log.
struct Monitor {
    bar: ProgressBar,
    history: Option<crate::atomic::AtomicFile>,
    history_path: Option<PathBuf>,
    /// The first failed history write, reported when the run ends.
    history_error: Option<anyhow::Error>,
    start: Instant,
    /// Evaluations of the generations replayed from a checkpoint, which this process did
    /// not run (left out of its rate).
    evaluations_before: usize,
    /// Which objective the bar reports as "best" (a_wh for the suspension).
    best_index: Option<(usize, &'static str)>,
    /// The run's generations, not counting the initial population.
    generations: usize,
    /// Plain progress lines, where stderr is no terminal (`--log-every`).
    log: LogLines,
    /// Evaluations when the last generation finished, from which the bar counts the designs
    /// of the generation in progress ([`Self::within_generation`]).
    evaluated: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    /// Whether the bar redraws by itself (from the first generation this process ran).
    ticking: bool,
}

impl Monitor {
    /// A bar of the run's evaluations: `pop` for the initial population and for each of the
    /// `generations`.
    fn new(
        opt: &OptimiserArgs,
        generations: usize,
        pop: usize,
        best_index: Option<(usize, &'static str)>,
    ) -> Result<Self> {
        let bar = if opt.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new((generations as u64 + 1) * pop as u64)
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {msg} [{elapsed_precise}, about {eta} left]")
                .expect("valid template"),
        );
        let history = match &opt.history {
            Some(path) => {
                let mut f = crate::atomic::AtomicFile::create(path)?;
                writeln!(f, "generation,evaluations,feasible,non_dominated,min_violation,mean_violation,hypervolume,best_objectives")?;
                Some(f)
            }
            None => None,
        };
        Ok(Self {
            bar,
            history,
            history_path: opt.history.clone(),
            history_error: None,
            start: Instant::now(),
            evaluations_before: 0,
            best_index,
            generations,
            log: LogLines::new(opt.quiet, opt.log_every),
            evaluated: Default::default(),
            ticking: false,
        })
    }

    /// What the backend's parts report during a generation (runs finished, `scenarios` a
    /// design): the bar moves with them, so a long generation shows its progress.
    fn within_generation(&self, scenarios: usize) -> impl Fn(usize) + Sync + use<> {
        let (bar, evaluated) = (self.bar.clone(), self.evaluated.clone());
        move |runs| {
            let designs = runs / scenarios.max(1);
            bar.set_position(
                (evaluated.load(std::sync::atomic::Ordering::Relaxed) + designs) as u64,
            );
        }
    }

    fn update(&mut self, s: &GenerationStats) {
        if s.replayed {
            self.evaluations_before = s.evaluations;
        }
        let rate = (s.evaluations - self.evaluations_before) as f64
            / self.start.elapsed().as_secs_f64().max(1e-9);
        let best = match (self.best_index, s.best.is_empty()) {
            (Some((k, name)), false) => format!("best {name} {:.4}, ", s.best[k]),
            _ => String::new(),
        };
        // Generations named as the banner and `--history` count them (0: the initial
        // population).
        let done = match s.generation {
            0 => "initial population".to_string(),
            g => format!("generation {g} of {}", self.generations),
        };
        let message = format!(
            "{done}: {best}{} feasible, {:.0} designs/s",
            s.feasible, rate
        );
        if !s.replayed && self.log.due() {
            eprintln!("{message} ({:.1} s)", self.start.elapsed().as_secs_f64());
        }
        self.bar.set_message(message);
        self.evaluated
            .store(s.evaluations, std::sync::atomic::Ordering::Relaxed);
        self.bar.set_position(s.evaluations as u64);
        if s.replayed {
            // The generations replayed from a checkpoint took no time now: the estimate of
            // the time left starts from the last of them.
            self.bar.reset_eta();
        } else if !self.ticking {
            // Ticking from here, so that the elapsed time moves during a long generation.
            self.bar
                .enable_steady_tick(std::time::Duration::from_millis(500));
            self.ticking = true;
        }
        if let Some(h) = self.history.as_mut() {
            let best = s
                .best
                .iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
                .join(";");
            let written = writeln!(
                h,
                "{},{},{},{},{},{},{},{}",
                s.generation,
                s.evaluations,
                s.feasible,
                s.non_dominated,
                s.min_violation,
                s.mean_violation,
                s.hypervolume.map(|v| v.to_string()).unwrap_or_default(),
                best
            );
            if let (Err(e), None) = (written, &self.history_error) {
                let path = self.history_path.clone().unwrap_or_default();
                self.history_error = Some(anyhow::anyhow!("cannot write {}: {e}", path.display()));
            }
        }
    }

    /// Clears the bar and leaves the history unwritten (a run that kept nothing).
    fn abandon(self) {
        self.bar.finish_and_clear();
    }

    fn finish(mut self) -> Result<()> {
        self.bar.finish_and_clear();
        if let Some(e) = self.history_error.take() {
            return Err(e);
        }
        if let Some(h) = self.history.take() {
            h.commit()?;
        }
        Ok(())
    }
}

/// What a MOPSO-CD run's summary and banner add: its archive capacity and inertia weight
/// (nothing for the other algorithms, whose settings here are their defaults).
fn swarm_settings(plan: &Plan) -> String {
    match plan.algorithm {
        Algorithm::MopsoCd => format!(", archive {}, inertia {}", plan.archive, plan.inertia),
        _ => String::new(),
    }
}

/// Runs `plan` on `problem` under the limits, checkpointing and history of `opt`, with the
/// first SIGINT or SIGTERM stopping it after the generation in progress.
fn run_plan(
    problem: &mut dyn Problem,
    plan: &Plan,
    opt: &OptimiserArgs,
    initial: Vec<Vec<f64>>,
    monitor: &mut Monitor,
) -> crate::error::Result<Front> {
    let control = Control {
        max_evaluations: opt.max_evaluations,
        max_seconds: opt.max_seconds,
        checkpoint: opt.checkpoint.clone(),
        checkpoint_every: opt.checkpoint_every,
        resume: opt.resume.clone(),
        track_hypervolume: opt.history.is_some(),
        interrupt: Some(super::interrupt::install()),
        initial,
    };
    // The bar's first text, while the first population (or the resumed one) is evaluated.
    monitor.bar.set_message(match &control.resume {
        Some(_) => "resuming",
        None => "evaluating the initial population",
    });
    plan.run(problem, &control, |s| monitor.update(s))
}

/// `--out`, `--history`, `--plot` and `--checkpoint` are checked before generation 0
/// (`--checkpoint` may be the `--resume` file: a resumed run carries on writing it).
fn check_optimiser_outputs(
    opt: &OptimiserArgs,
    plot: Option<&PathBuf>,
    inputs: &[Option<&PathBuf>],
) -> Result<()> {
    if let Some(s) = opt.max_seconds {
        if !(s > 0.0 && s.is_finite()) {
            anyhow::bail!("--max-seconds {s} is not valid: expected a number of seconds > 0");
        }
    }
    if opt.max_evaluations == Some(0) {
        anyhow::bail!("--max-evaluations 0 is not valid: expected at least 1");
    }
    if opt.checkpoint_every == 0 {
        anyhow::bail!("--checkpoint-every 0 is not valid: expected at least 1 generation");
    }
    let outputs = [
        ("--out", opt.out.as_ref()),
        ("--history", opt.history.as_ref()),
        ("--plot", plot),
        ("--checkpoint", opt.checkpoint.as_ref()),
    ];
    let mut inputs = inputs.to_vec();
    inputs.push(opt.initial.as_ref());
    super::args::check_outputs(&outputs, &inputs)?;
    let Some(resume) = &opt.resume else {
        return Ok(());
    };
    if let Some(initial) = &opt.initial {
        anyhow::bail!(
            "--initial {} and --resume cannot be combined: a resumed run continues its saved \
             population; drop --initial, or start a new run without --resume",
            initial.display()
        );
    }
    // Read before any backend opens; what it holds is checked against the problem later.
    if let Err(e) = std::fs::File::open(resume) {
        return Err(crate::error::Error::File {
            path: resume.clone(),
            message: format!(
                "--resume: cannot read checkpoint: {e} (a run writes one with --checkpoint FILE)"
            ),
        }
        .into());
    }
    // --checkpoint may name the same file, to go on saving the run where it was saved.
    if let Some((flag, _)) = outputs[..3]
        .iter()
        .find(|(_, p)| p.is_some_and(|p| crate::atomic::same_file(p, resume)))
    {
        anyhow::bail!(
            "{}: {flag} and --resume name the same file: the output would overwrite the \
             checkpoint; give {flag} another name",
            resume.display()
        );
    }
    Ok(())
}

/// Prints the summary line and the tables: all on stdout as markdown; for CSV and JSON the
/// summary goes to stderr so stdout parses.
fn print_report(summary: &str, tables: &[Table], format: Format) -> Result<()> {
    if format == Format::Markdown {
        emit(&format!("{summary}\n\n"))?;
    } else {
        eprintln!("{summary}");
    }
    emit(&render_all(tables, format))
}

/// Refuses a `--resume` checkpoint that `plan` on `problem` cannot continue (another
/// algorithm, population, seed or problem definition) before the run's notes and banner, as
/// the optimiser itself would after them.
fn check_resumable(opt: &OptimiserArgs, plan: &Plan, problem: &dyn Problem) -> Result<()> {
    let Some(path) = &opt.resume else {
        return Ok(());
    };
    let run = crate::optim::checkpoint::Run::of(problem, plan.pop, plan.seed);
    crate::optim::checkpoint::check_resumable(path, plan.algorithm.key(), &run)?;
    Ok(())
}

/// `ridepop problem NAME`.
pub fn problem(args: ProblemArgs) -> Result<()> {
    check_optimiser_outputs(&args.opt, None, &[])?;
    let mut p = TestProblem::from_name(&args.name, args.objectives)?;
    let m = p.objectives();
    let opt = &args.opt;
    let (pop, generations, seed) = (
        opt.pop.unwrap_or(100),
        opt.generations.unwrap_or(100),
        opt.seed.unwrap_or(1),
    );
    let algorithm = opt.algorithm.map_or(Algorithm::Nsga2, Algorithm::from);
    let plan = Plan {
        algorithm,
        pop,
        generations,
        seed,
        archive: opt.archive.unwrap_or(100),
        inertia: opt
            .inertia
            .unwrap_or(crate::optim::mopso::MopsoSettings::default().inertia),
        encoding: opt.encoding.map_or(Encoding::Real, Encoding::from),
        constraints: opt
            .constraints
            .map_or(ConstraintHandling::Feasibility, Into::into),
        partitions: opt.partitions,
    };
    opt.check_plan(&plan, m, None)?;
    let (lo, hi) = p.bounds();
    // The variables' columns, in the front --out writes and in the --initial it reads back.
    let variables: Vec<String> = (1..=lo.len()).map(|i| format!("x{i}")).collect();
    let names: Vec<&str> = variables.iter().map(String::as_str).collect();
    let initial = initial_designs(opt, &names, (&lo, &hi), pop, false)?;
    check_resumable(opt, &plan, &p)?;
    for note in opt.notes(&plan, m) {
        eprintln!("{note}");
    }
    let mut monitor = Monitor::new(opt, generations, pop, None)?;
    let start = Instant::now();
    // The reference front (a dense grid for the constrained problems) is built on the other
    // core while the optimiser runs.
    let fixed = p;
    let (front, reference) = rayon::join(
        || {
            let front = run_plan(&mut p, &plan, opt, initial, &mut monitor);
            (front, start.elapsed().as_secs_f64())
        },
        || fixed.reference_front(),
    );
    let (front, elapsed) = (front.0?, front.1);
    monitor.finish()?;
    let objs = front.objectives();
    let hv = hypervolume(&objs, &p.reference_point()).unwrap_or(f64::NAN);
    let igd_value = igd(&objs, &reference);
    if let Some(path) = &opt.out {
        let mut w = CsvOut::create(path)?;
        let mut header = variables;
        header.extend((1..=m).map(|k| format!("f{k}")));
        w.record(&header)?;
        for (x, e) in front.x.iter().zip(&front.evaluations) {
            w.record(x.iter().chain(&e.objectives).map(|v| format!("{v}")))?;
        }
        w.commit()?;
    }
    let r = p.reference_point();
    let hv_text = if hv.is_nan() {
        format!("hypervolume – (exact for at most 3 objectives, here {m})")
    } else {
        let r: Vec<String> = r.iter().map(|v| v.to_string()).collect();
        format!("hypervolume {hv:.6} (reference ({}))", r.join(", "))
    };
    let directions = match algorithm {
        Algorithm::Nsga3 => {
            let parts = nsga3::partitions_for(m, pop, opt.partitions);
            format!(
                ", {} reference directions (--partitions {parts})",
                directions::count(m, parts)
            )
        }
        _ => String::new(),
    };
    let summary = format!(
        "{} with {}{directions}{}, pop {pop} × {}, seed {seed}: front size {}, {hv_text}, IGD {igd_value:.6}, evaluations {}, elapsed {:.4} s (selection {:.4} s, variation {:.4} s)",
        p.name(),
        algorithm,
        swarm_settings(&plan),
        crate::error::count(generations, "generation"),
        objs.len(),
        front.evaluations_used,
        elapsed,
        front.host.selection,
        front.host.variation
    );
    let mut t = Table::new(
        format!("Table 2 view: {} objectives over the final front", p.name()),
        &["objective", "min", "max", "mean"],
    );
    for k in 0..m {
        let v: Vec<f64> = objs.iter().map(|o| o[k]).collect();
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        t.push(vec![
            format!("f{}", k + 1),
            format!("{lo:.6}"),
            format!("{hi:.6}"),
            format!("{:.6}", v.iter().sum::<f64>() / v.len().max(1) as f64),
        ]);
    }
    print_report(&summary, &[t], opt.format.into())?;
    note_unsaved_front(opt, objs.len());
    ended(&front, opt.checkpoint.as_deref())
}

/// Says on stderr, after the tables, that the front was printed only as a summary and how to
/// keep it, when a run without `--out` (and without `--quiet`) found one.
fn note_unsaved_front(opt: &OptimiserArgs, members: usize) {
    if opt.out.is_none() && !opt.quiet && members > 0 {
        eprintln!(
            "the front's {} are not saved: add --out FILE.csv to keep them",
            crate::error::count(members, "member")
        );
    }
}

/// `--initial`'s designs for variables `names` in the box `bounds` (none without the flag),
/// read before any backend opens. `parameters`: the variables are model parameters (see
/// [`read_initial`]).
fn initial_designs(
    opt: &OptimiserArgs,
    names: &[&str],
    bounds: (&[f64], &[f64]),
    pop: usize,
    parameters: bool,
) -> Result<Vec<Vec<f64>>> {
    let Some(path) = &opt.initial else {
        return Ok(Vec::new());
    };
    let initial = read_initial(path, names, bounds, pop, parameters)?;
    eprintln!(
        "starting from {} of {}{}",
        crate::error::count(initial.len(), "design"),
        path.display(),
        match pop - initial.len() {
            0 => String::new(),
            drawn => format!(", and {drawn} drawn at random"),
        }
    );
    Ok(initial)
}

/// After a run's outputs are written: a run that an evaluation failure or a signal cut short
/// is an error that says what the outputs hold and how to go on.
fn ended(front: &Front, checkpoint: Option<&std::path::Path>) -> Result<()> {
    let Some(failure) = &front.failure else {
        return super::interrupt::check(front.evaluations_used, checkpoint);
    };
    let g = failure.generation;
    if matches!(*failure.error, crate::error::Error::Stopped) {
        // A signal ended generation g between its parts: the run is generation g − 1's.
        let resume = match checkpoint {
            Some(p) => format!("; continue it with --resume {}", p.display()),
            None => String::new(),
        };
        return Err(super::interrupt::batch_stopped(&format!(
            "during generation {g}, which is dropped: the outputs above hold the run up to \
             generation {} ({} evaluations){resume}",
            g - 1,
            front.evaluations_used
        )));
    }
    let resume = match checkpoint {
        Some(p) => format!(
            "; its checkpoint is {}: --resume {} continues the run on a working backend",
            p.display(),
            p.display()
        ),
        None => "; with --checkpoint FILE it would also have been kept to resume".into(),
    };
    Err(anyhow::anyhow!("{}", failure.error).context(format!(
        "the evaluation failed in generation {g}: the outputs above hold the run up to \
         generation {} ({} evaluations){resume}",
        g - 1,
        front.evaluations_used
    )))
}

/// `ridepop optimize`.
pub fn optimize(args: OptimizeArgs, open: &super::OpenEvaluator<'_>) -> Result<()> {
    check_optimiser_outputs(&args.opt, args.plot.as_ref(), &args.scenario.inputs())?;
    let cfg = resolve_config(&args.scenario)?;
    let opt = &args.opt;
    let o = &cfg.optimize;
    let algorithm = opt.algorithm.map_or(o.algorithm, Algorithm::from);
    let encoding = opt.encoding.map_or(o.encoding, Encoding::from);
    let constraints = opt.constraints.map_or(o.constraint_handling, Into::into);
    let (pop, generations, seed) = (
        opt.pop.unwrap_or(o.pop),
        opt.generations.unwrap_or(o.generations),
        opt.seed.unwrap_or(o.seed),
    );
    let scen = cfg.scenario_list();
    let spec = cfg.suspension_spec()?;
    let template = cfg.batch(Vec::new(), scen.clone())?;
    let plan = Plan {
        algorithm,
        pop,
        generations,
        seed,
        archive: opt.archive.unwrap_or(o.archive),
        inertia: opt.inertia.unwrap_or(o.inertia),
        encoding,
        constraints,
        partitions: opt.partitions.or(o.partitions.map(|p| p.0)),
    };
    // A population the algorithm cannot run, or a box the model cannot simulate, is refused
    // before a backend (a GPU) is opened.
    opt.check_plan(&plan, spec.objectives.len(), args.scenario.inputs()[0])?;
    spec.check_bounds(template.settings())?;
    let initial = initial_designs(
        opt,
        &spec.variable_names(),
        (&spec.lower, &spec.upper),
        pop,
        true,
    )?;
    let evaluator = open(args.backend.into())?;
    // A signal ends a long generation between parts of its batch (the run then keeps the
    // generation before it), not only after it: at pop 10^6 a generation can outlast the
    // grace Slurm gives between SIGTERM and SIGKILL (`run_plan` installs the handler).
    let mut monitor = Monitor::new(opt, generations, pop, None)?;
    let within_generation = monitor.within_generation(scen.len());
    let stoppable = Stoppable::new(evaluator.as_ref(), &super::interrupt::requested)
        .with_progress(&within_generation);
    let mut problem = SuspensionProblem::new(spec, template, evaluator.as_ref())?;
    problem.stop_generations_with(&stoppable);
    check_resumable(opt, &plan, &problem)?;
    for note in opt.notes(&plan, problem.objective_count()) {
        eprintln!("{note}");
    }
    if let Some(note) = cfg.identical_seeds() {
        eprintln!("note: {note}");
    }
    let best_index = problem
        .objective_names()
        .iter()
        .position(|n| *n == "a_wh")
        .map(|k| (k, "a_wh"));
    eprintln!(
        "optimising {} over {} with {}{}: pop {pop} × {}, {}, {} s each",
        problem.objective_names().join(", "),
        problem.variable_names().join(", "),
        algorithm,
        swarm_settings(&plan),
        crate::error::count(generations, "generation"),
        crate::error::count(scen.len(), "scenario"),
        cfg.simulation.duration
    );
    monitor.best_index = best_index;
    let start = Instant::now();
    let front = match run_plan(&mut problem, &plan, opt, initial, &mut monitor) {
        Err(crate::error::Error::Stopped) => {
            monitor.abandon();
            return Err(super::interrupt::batch_stopped(
                "during the initial population's evaluation: no generation had finished, so \
                 nothing was written",
            ));
        }
        front => front?,
    };
    let elapsed = start.elapsed().as_secs_f64();
    let eval_seconds = problem.eval_seconds;
    monitor.finish()?;
    if let Some(summary) = problem.divergence_summary() {
        eprintln!("note: {summary} (`ridepop simulate --set … --speed …` on one of them says why)");
    }
    if let Some(reason) = &problem.first_refusal {
        eprintln!(
            "note: {} {} refused during the run and scored infeasible; the first: {reason}",
            crate::error::count(problem.refused, "design"),
            if problem.refused == 1 { "was" } else { "were" }
        );
    }
    // Every metric of the front and of the classical design, in one more backend call.
    let mut designs: Vec<_> = front.x.iter().map(|x| problem.design(x)).collect();
    designs.push(cfg.base_design());
    if front.backend_failed() {
        eprintln!(
            "the front's metrics are computed on the CPU backend, since {} failed",
            evaluator.describe()
        );
    }
    let rows = problem.front_metrics(&front, designs)?;
    let s = scen.len();
    let metrics: Vec<_> = rows.chunks(s).map(|r| problem.aggregate(r)).collect();
    let (front_metrics, classical_metrics) = metrics.split_at(metrics.len() - 1);
    let classical_metrics = classical_metrics[0];
    let names = problem.variable_names();
    if let Some(path) = &opt.out {
        let mut w = CsvOut::create(path)?;
        let mut header: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        header.extend(METRIC_NAMES.iter().map(|s| s.to_string()));
        header.extend(["violation".to_string(), "feasible".to_string()]);
        w.record(&header)?;
        for (x, m) in front.x.iter().zip(front_metrics) {
            let mut rec: Vec<String> = x.iter().map(|v| format!("{v}")).collect();
            rec.extend(m.values.iter().map(|v| format!("{v}")));
            rec.push(format!("{}", m.violation));
            rec.push(m.feasible.to_string());
            w.record(&rec)?;
        }
        w.commit()?;
        eprintln!(
            "wrote {} to {}",
            crate::error::count(front.x.len(), "front member"),
            path.display()
        );
    }
    // A resumed run's count includes the checkpoint's evaluations; its rate is this process's.
    let evaluations = if opt.resume.is_none() {
        format!("{} evaluations", front.evaluations_used)
    } else {
        format!(
            "{} evaluations ({} since the resume)",
            front.evaluations_used, problem.evaluated
        )
    };
    let summary = format!(
        "{} on {} ({}), {evaluations} in {elapsed:.2} s ({:.0} designs/s; evaluation {eval_seconds:.2} s, selection {:.2} s, variation {:.2} s, other {:.2} s), {} backend calls, front of {}",
        algorithm,
        evaluator.describe(),
        cfg.road.kind,
        problem.evaluated as f64 * s as f64 / elapsed,
        front.host.selection,
        front.host.variation,
        // Building the designs and reading back their metrics, statistics, checkpoints.
        (elapsed - eval_seconds - front.host.selection - front.host.variation).max(0.0),
        problem.calls,
        front.x.len()
    );
    if front.x.is_empty() {
        let advice = if problem.every_run_diverged() {
            "every run diverged, so the model cannot follow this road at any design tried: \
             use a smoother road class or a lower speed"
        } else {
            "relax the constraint limits or widen the bounds"
        };
        emit(&format!(
            "{summary}\nno feasible design was found: {advice}\n"
        ))?;
        return ended(&front, opt.checkpoint.as_deref());
    }
    let mut table4 = Table::new("Table 4 view: minimum of each objective over the front, and the constraint values (max over the front)", &["metric", "unit", "front", "classical"]);
    for name in problem.objective_names() {
        let k = metric_index(name).expect("objective is a metric");
        let min = front_metrics
            .iter()
            .map(|m| m.values[k])
            .fold(f64::INFINITY, f64::min);
        table4.push(vec![
            name.to_string(),
            METRIC_UNITS[k].to_string(),
            format!("{min:.5}"),
            format!("{:.5}", classical_metrics.values[k]),
        ]);
    }
    for (name, limit) in cfg.constraints.constraints() {
        let k = metric_index(name).expect("constraint is a metric");
        let max = front_metrics
            .iter()
            .map(|m| m.values[k])
            .fold(f64::NEG_INFINITY, f64::max);
        table4.push(vec![
            format!("{name} (limit {limit})"),
            METRIC_UNITS[k].to_string(),
            format!("{max:.5}"),
            format!("{:.5}", classical_metrics.values[k]),
        ]);
    }
    let awh = m::A_WH;
    let best = (0..front.x.len())
        .min_by(|&a, &b| front_metrics[a].values[awh].total_cmp(&front_metrics[b].values[awh]))
        .expect("front is not empty");
    if let Some(path) = &args.plot {
        let fig = FrontFigure {
            title: format!(
                "{} front: {}, class {} road at {} km/h",
                algorithm,
                crate::error::count(front.x.len(), "design"),
                cfg.road.class,
                scen.iter()
                    .map(|s| s.speed_kmh.to_string())
                    .collect::<Vec<_>>()
                    .join("/")
            ),
            axes: METRIC_NAMES
                .iter()
                .zip(METRIC_UNITS)
                .map(|(n, u)| (n.to_string(), u.to_string()))
                .collect(),
            front: front_metrics.iter().map(|m| m.values.to_vec()).collect(),
            classical: classical_metrics.values.to_vec(),
            best: front_metrics[best].values.to_vec(),
            pairs: vec![
                (m::A_WH, m::RMS_SUSP),
                (m::A_WH, m::RMS_TYRE),
                (m::A_WH, m::AR_H),
                (m::A_WH, m::MAX_A_SEAT),
            ],
            limits: cfg
                .constraints
                .constraints()
                .into_iter()
                .map(|(name, limit)| (metric_index(name).expect("constraint is a metric"), limit))
                .collect(),
        };
        plot::render(&fig, path)?;
        eprintln!("wrote {}", path.display());
    }
    let reduction = 100.0 * (1.0 - front_metrics[best].values[awh] / classical_metrics.values[awh]);
    let mut header: Vec<&str> = names.clone();
    header.extend(["a_wh", "vdv_h", "reduction_vs_classical_pct"]);
    let mut table5 = Table::new("Table 5 view: the design minimising a_wh", &header);
    let mut row: Vec<String> = front.x[best].iter().map(|v| format!("{v:.2}")).collect();
    row.extend([
        format!("{:.5}", front_metrics[best].values[awh]),
        format!("{:.5}", front_metrics[best].values[m::VDV_H]),
        format!("{reduction:.1}"),
    ]);
    table5.push(row);
    print_report(&summary, &[table4, table5], opt.format.into())?;
    note_unsaved_front(opt, front.x.len());
    ended(&front, opt.checkpoint.as_deref())
}

#[derive(Args, Debug)]
pub struct ProblemArgs {
    /// constr, tnk, bnh, srn, zdt1, zdt2, zdt3, dtlz1 or dtlz2.
    pub name: String,
    /// Objectives of dtlz1/dtlz2 (default 3; M + 4 and M + 9 variables).
    #[arg(long, value_name = "M")]
    pub objectives: Option<usize>,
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
    pub backend: BackendArg,
    /// Figure of the front in key 2-D projections (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::Evaluation;

    /// A run a stop ended during generation g says it is interrupted, that generation g is
    /// dropped, what the outputs hold, and how to resume; a backend's failure says it failed.
    #[test]
    fn a_stopped_generation_ends_as_interrupted_and_a_failed_one_as_failed() {
        let xs = vec![vec![0.5]];
        let evals = vec![Evaluation::new(vec![1.0, 2.0], 0.0)];
        let front = || Front::of(&xs, &evals, &[0], 24);
        let ck = std::path::Path::new("ck.json");
        let stopped = ended(
            &front().failed_in(3, crate::error::Error::Stopped),
            Some(ck),
        );
        let err = stopped.unwrap_err();
        let note = err
            .downcast_ref::<super::super::interrupt::Interrupted>()
            .expect("an interruption, with the signal's status");
        assert!(
            note.0.contains("during generation 3, which is dropped")
                && note.0.contains("up to generation 2 (24 evaluations)")
                && note.0.contains("--resume ck.json"),
            "{}",
            note.0
        );
        let lost = crate::error::Error::Gpu("device lost".into());
        let failed = format!(
            "{:#}",
            ended(&front().failed_in(3, lost), Some(ck)).unwrap_err()
        );
        assert!(
            failed.contains("the evaluation failed in generation 3")
                && failed.contains("device lost"),
            "{failed}"
        );
    }

    /// The bar counts evaluations: each finished generation sets it, and within a generation
    /// the backend's parts move it by whole designs (runs over scenarios).
    #[test]
    fn the_bar_counts_the_designs_evaluated_within_a_generation_too() {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            opt: OptimiserArgs,
        }
        let args = <Cli as clap::Parser>::parse_from(["ridepop"]);
        let mut monitor = Monitor::new(&args.opt, 3, 8, None).unwrap();
        assert_eq!(monitor.bar.length(), Some(32));
        let stats = |generation, evaluations| GenerationStats {
            generation,
            evaluations,
            feasible: 8,
            non_dominated: 2,
            min_violation: 0.0,
            mean_violation: 0.0,
            best: vec![1.0],
            hypervolume: None,
            replayed: false,
        };
        let parts = monitor.within_generation(2);
        parts(6);
        assert_eq!(
            monitor.bar.position(),
            3,
            "3 designs of the initial population"
        );
        monitor.update(&stats(0, 8));
        assert_eq!(monitor.bar.position(), 8);
        parts(11);
        assert_eq!(
            monitor.bar.position(),
            13,
            "5 whole designs of generation 1"
        );
        monitor.update(&stats(1, 16));
        assert_eq!(monitor.bar.position(), 16);
        monitor.abandon();
    }
}
