//! The Python extension `ridepop._ridepop`: ridepop's batch evaluator, roads and the paper's
//! problem definition, numpy in and numpy out. The Python package `ridepop` wraps it (input
//! forms, pandas, pymoo); errors carry the same messages as the CLI.

// Index loops walk the columns and rows of the designs table in step.
#![allow(clippy::needless_range_loop)]

use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use ridepop::config::Config;
use ridepop::error::Error;
use ridepop::eval::cpu::Precision;
use ridepop::eval::{
    make_evaluator_on, simulate_reference, Backend, Batch, Evaluator, Scenario, Stoppable,
};
use ridepop::metrics::{Metrics, METRIC_NAMES};
use ridepop::model::{lost_on_the_linear_model, Params, NONLINEAR_PARAMS, PARAM_NAMES};
use ridepop::optim::directions::Partitions;
use ridepop::optim::mopso::MopsoSettings;
use ridepop::optim::pareto::{hypervolume, igd};
use ridepop::optim::{
    self as optim, Algorithm, Control, Evaluation, Front, GenerationStats, Problem,
};
use ridepop::output::table::parameter_column;
use ridepop::problems::suspension::SuspensionProblem;
use ridepop::problems::TestProblem;
use ridepop::road::{RoadKind, RoadProfile};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::{Arc, Mutex};

pyo3::create_exception!(
    ridepop,
    EvaluationError,
    pyo3::exceptions::PyRuntimeError,
    "A backend failed partway through an evaluation (a lost GPU, a chunk's timeout); \
     `partial` holds the rows of the runs that finished."
);

/// A library error as the Python exception a user expects: OSError for files, else
/// ValueError, with the CLI's message.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::File { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// The parameter index of `name`, which the caller calls `what` in errors ("designs
/// column", "design key"): a typo gets the CLI's suggestion, any other name the valid list.
fn parameter(name: &str, what: &str) -> PyResult<usize> {
    match parameter_column(name) {
        Ok(Some(i)) => Ok(i),
        Ok(None) => Err(PyValueError::new_err(format!(
            "{what} `{name}` is not a parameter (valid names: {})",
            PARAM_NAMES.join(", ")
        ))),
        Err(why) => Err(PyValueError::new_err(format!("{what} `{name}`: {why}"))),
    }
}

fn road_kind(name: &str) -> PyResult<RoadKind> {
    RoadKind::ALL
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "road = {name:?} is not valid: expected one of {}",
                RoadKind::ALL.map(|k| k.name()).join(", ")
            ))
        })
}

fn backend(name: &str) -> PyResult<Backend> {
    match name {
        "cpu" => Ok(Backend::Cpu),
        "gpu" => Ok(Backend::Gpu),
        "auto" => Ok(Backend::Auto),
        other => Err(PyValueError::new_err(format!(
            "backend = {other:?} is not valid: expected \"cpu\", \"gpu\" or \"auto\""
        ))),
    }
}

/// The config file at `path`, or without one the paper's defaults (`configs/paper.toml`).
fn config_file(path: Option<&std::path::Path>) -> PyResult<Config> {
    match path {
        // A file that cannot be read is an OSError; a bad key or value in it, a ValueError.
        Some(p) => Config::load(p).map_err(|e| match &e {
            Error::File { message, .. } if message.starts_with("cannot read") => py_err(e),
            _ => PyValueError::new_err(e.to_string()),
        }),
        None => Ok(Config::default()),
    }
}

/// The config of a call: the file (or the paper's defaults, `configs/paper.toml`), then the
/// keyword arguments that were given (`None`: not given, the config's value stands).
#[allow(clippy::too_many_arguments)]
fn config(
    config: Option<PathBuf>,
    road: Option<&str>,
    road_class: Option<&str>,
    road_file: Option<PathBuf>,
    duration: Option<f64>,
    dt: Option<f64>,
    linear: bool,
    speeds: Option<Vec<f64>>,
    seeds: Option<Vec<u64>>,
) -> PyResult<Config> {
    // The config keys the keywords given set, for errors in the caller's terms.
    let given = [
        ("road.kind", "road = ", road.is_some()),
        ("road.class", "road_class = ", road_class.is_some()),
        ("simulation.duration", "duration = ", duration.is_some()),
        ("simulation.dt", "dt = ", dt.is_some()),
        ("scenarios.speeds_kmh", "speeds_kmh = ", speeds.is_some()),
        ("scenarios.road_seeds", "road_seeds = ", seeds.is_some()),
    ];
    let path = config.clone();
    let mut cfg = config_file(config.as_deref())?;
    if let Some(road) = road {
        cfg.road.kind = road_kind(road)?;
    }
    if let Some(class) = road_class {
        cfg.road.class = class.to_string();
    }
    if let Some(f) = road_file {
        cfg.road.kind = RoadKind::File;
        cfg.road.file = Some(f);
    }
    if let Some(duration) = duration {
        cfg.simulation.duration = duration;
    }
    if let Some(dt) = dt {
        cfg.simulation.dt = dt;
    }
    cfg.simulation.linear |= linear;
    if let Some(speeds) = speeds {
        cfg.scenarios.speeds_kmh = speeds;
    }
    if let Some(seeds) = seeds {
        cfg.scenarios.road_seeds = seeds;
    }
    cfg.validate().map_err(|e| {
        // A keyword's value is named as the keyword; a value from the config file, as its
        // key in that file.
        if let Some(message) = e.as_given(&given) {
            return PyValueError::new_err(message);
        }
        match &path {
            Some(p) => PyValueError::new_err(format!("{}: {e}", p.display())),
            None => PyValueError::new_err(e.to_string()),
        }
    })?;
    Ok(cfg)
}

/// The last call's scenarios with their roads built (a template batch without designs), keyed
/// by everything that decides the roads: repeated calls on the same scenarios (a pymoo run's
/// generations) reuse the roads instead of synthesising them again, and a GPU backend keeps
/// them uploaded.
static TEMPLATE: Mutex<Option<(String, Batch)>> = Mutex::new(None);

/// What decides a call's roads and settings: the resolved config and scenarios, and for a
/// road file a hash of its bytes (so an edited file is read again; hashing costs far less
/// than parsing it).
fn template_key(cfg: &Config, scenarios: &[Scenario]) -> String {
    let mut key = format!("{cfg:?}|{scenarios:?}");
    if let (RoadKind::File, Some(file)) = (cfg.road.kind, &cfg.road.file) {
        match std::fs::read(file) {
            Ok(bytes) => key.push_str(&ridepop::output::shard::inputs_hash(&[&bytes])),
            // Unreadable: no reuse; building the batch reports the error.
            Err(_) => key.push_str(&format!("|unreadable {:?}", std::time::Instant::now())),
        }
    }
    key
}

/// The batch of `designs` on `scenarios`, with the roads of the last call when they match.
fn batch_for(cfg: &Config, designs: Vec<Params>, scenarios: Vec<Scenario>) -> Result<Batch, Error> {
    let key = template_key(cfg, &scenarios);
    let mut slot = TEMPLATE.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((k, template)) = slot.as_ref() {
        if *k == key {
            return template.with_designs(designs);
        }
    }
    let template = cfg.batch(Vec::new(), scenarios)?;
    let batch = template.with_designs(designs)?;
    *slot = Some((key, template));
    Ok(batch)
}

/// One evaluator per backend and precision for the life of the process: a GPU device is
/// opened once, not on every call.
type EvaluatorKey = (Backend, Option<Precision>);
static EVALUATORS: Mutex<Vec<(EvaluatorKey, Arc<dyn Evaluator>)>> = Mutex::new(Vec::new());

fn evaluator_for(kind: Backend, precision: Option<&str>) -> PyResult<Arc<dyn Evaluator>> {
    let precision = match precision {
        None => None,
        Some(name) => Some(
            [Precision::F64, Precision::F32]
                .into_iter()
                .find(|p| p.name() == name)
                .ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "precision = {name:?} is not valid: expected \"f64\" or \"f32\""
                    ))
                })?,
        ),
    };
    let key = (kind, precision);
    let mut cache = EVALUATORS.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, e)) = cache.iter().find(|(k, _)| *k == key) {
        return Ok(Arc::clone(e));
    }
    let e: Arc<dyn Evaluator> = Arc::from(
        make_evaluator_on(kind, None, precision)
            .map_err(py_err)?
            .evaluator,
    );
    cache.push((key, Arc::clone(&e)));
    Ok(e)
}

/// Metric rows of every design (columns `names` × rows of `values`) × speed × seed, in the
/// CLI's row order, as [`rows_dict`] gives them. Parameter columns only; the wrapper carries
/// other columns. A backend failure raises [`EvaluationError`], Ctrl-C KeyboardInterrupt,
/// each with the finished rows' dict as `partial`.
#[pyfunction]
#[pyo3(signature = (names, values, speeds, seeds, road, road_class, road_file, duration, dt, linear, backend_name, config_path, precision=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate_columns<'py>(
    py: Python<'py>,
    names: Vec<String>,
    values: Vec<PyReadonlyArray1<'py, f64>>,
    speeds: Option<Vec<f64>>,
    seeds: Option<Vec<u64>>,
    road: Option<&str>,
    road_class: Option<&str>,
    road_file: Option<PathBuf>,
    duration: Option<f64>,
    dt: Option<f64>,
    linear: bool,
    backend_name: &str,
    config_path: Option<PathBuf>,
    precision: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config(
        config_path,
        road,
        road_class,
        road_file,
        duration,
        dt,
        linear,
        speeds,
        seeds,
    )?;
    let columns: Vec<Vec<f64>> = values.iter().map(|a| a.as_array().to_vec()).collect();
    let rows = columns.first().map_or(0, Vec::len);
    let mut index = Vec::with_capacity(names.len());
    for (name, col) in names.iter().zip(&columns) {
        if col.len() != rows {
            return Err(PyValueError::new_err(format!(
                "designs column `{name}` has {} values where the others have {rows}",
                col.len()
            )));
        }
        let i = parameter(name, "designs column")?;
        if cfg.simulation.linear && NONLINEAR_PARAMS.contains(&i) {
            return Err(py_err(lost_on_the_linear_model(&format!(
                "designs column `{name}`"
            ))));
        }
        index.push(i);
    }
    if rows == 0 {
        return Err(PyValueError::new_err(
            "designs has no rows: give at least one design",
        ));
    }
    let base = cfg.base_design();
    let mut designs = Vec::with_capacity(rows);
    for r in 0..rows {
        let mut d = base;
        for (k, &i) in index.iter().enumerate() {
            d.set(i, columns[k][r]);
        }
        if let Err(e) = d.validate() {
            let column = match &e {
                Error::Param { name, .. } => name.clone(),
                _ => "(design)".into(),
            };
            return Err(PyValueError::new_err(format!(
                "designs row {r}, column `{column}`: {e}"
            )));
        }
        designs.push(d);
    }
    let scenarios = cfg.scenario_list();
    let batch = batch_for(&cfg, designs, scenarios.clone()).map_err(|e| match e {
        Error::Design { row, inner } => {
            PyValueError::new_err(format!("designs row {}: {inner}", row - 1))
        }
        other => py_err(other),
    })?;
    let kind = backend(backend_name)?;
    let evaluator = py.detach(|| evaluator_for(kind, precision))?;
    // The simulation runs without the GIL, so other Python threads go on meanwhile, in
    // parts of about a second (`Stoppable`) with a check for Ctrl-C between them. A failure
    // or Ctrl-C keeps the rows that finished: the exception carries them as `partial`.
    let (metrics, failure) = py.detach(|| -> (Vec<Metrics>, Option<PyErr>) {
        let interrupt = std::sync::Mutex::new(None);
        let stop = || match Python::attach(|py| py.check_signals()) {
            Ok(()) => false,
            Err(e) => {
                *interrupt.lock().expect("not poisoned") = Some(e);
                true
            }
        };
        let mut rows = Vec::with_capacity(batch.len());
        let evaluated = Stoppable::new(&*evaluator, &stop).evaluate_into(&batch, &mut rows);
        let failure = match evaluated {
            Ok(()) => None,
            Err(Error::Stopped) => interrupt.lock().expect("not poisoned").take(),
            Err(e) => Some(EvaluationError::new_err(format!(
                "the evaluation failed after {} of its {} runs: {e}; the finished rows are in \
                 this exception's `partial`",
                rows.len(),
                batch.len()
            ))),
        };
        (rows, failure)
    });
    let out = rows_dict(py, &metrics, &scenarios)?;
    match failure {
        None => {
            // Seeds that all drive the same road: the wrapper warns, as the CLI notes.
            out.set_item("note", cfg.identical_seeds())?;
            Ok(out)
        }
        Some(e) => {
            e.value(py).setattr("partial", out)?;
            Err(e)
        }
    }
}

/// Metric rows (runs design-major over `scenarios`) as a dict of column name → array: `_design`
/// (each row's design index, for the wrapper to carry the design's columns), speed_kmh,
/// road_seed, the metrics, violation, feasible.
fn rows_dict<'py>(
    py: Python<'py>,
    metrics: &[Metrics],
    scenarios: &[Scenario],
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let n = metrics.len();
    let s = scenarios.len();
    let design: Vec<u64> = (0..n).map(|i| (i / s) as u64).collect();
    out.set_item("_design", PyArray1::from_vec(py, design))?;
    let speed: Vec<f64> = (0..n).map(|i| scenarios[i % s].speed_kmh).collect();
    let seed: Vec<u64> = (0..n).map(|i| scenarios[i % s].road_seed).collect();
    out.set_item("speed_kmh", PyArray1::from_vec(py, speed))?;
    out.set_item("road_seed", PyArray1::from_vec(py, seed))?;
    for (k, name) in METRIC_NAMES.iter().enumerate() {
        let v: Vec<f64> = metrics.iter().map(|m| m.values[k]).collect();
        out.set_item(*name, PyArray1::from_vec(py, v))?;
    }
    let violation: Vec<f64> = metrics.iter().map(|m| m.violation).collect();
    out.set_item("violation", PyArray1::from_vec(py, violation))?;
    let feasible: Vec<bool> = metrics.iter().map(|m| m.feasible).collect();
    out.set_item("feasible", PyArray1::from_vec(py, feasible))?;
    Ok(out)
}

/// A road profile's `(x, z)` arrays (m).
type Profile<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// One road profile `(x, z)` (m) as `ridepop road` exports it.
#[pyfunction]
#[pyo3(signature = (road, road_class, seed, length, dx, config_path))]
fn road_profile<'py>(
    py: Python<'py>,
    road: Option<&str>,
    road_class: Option<&str>,
    seed: u64,
    length: f64,
    dx: f64,
    config_path: Option<PathBuf>,
) -> PyResult<Profile<'py>> {
    let mut cfg = config(
        config_path,
        road,
        road_class,
        None,
        None,
        None,
        false,
        None,
        Some(vec![seed]),
    )?;
    cfg.road.dx = dx;
    let spec = cfg.road_spec().map_err(py_err)?;
    if !(length > 0.0 && length.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "length = {length} is not valid: expected > 0 m"
        )));
    }
    let p = RoadProfile::generate(&spec, seed, length, dx).map_err(py_err)?;
    let x: Vec<f64> = (0..p.z.len()).map(|k| k as f64 * p.dx).collect();
    Ok((PyArray1::from_vec(py, x), PyArray1::from_vec(py, p.z)))
}

/// SPEC §6's problem as `config` sets it (without one, the paper's): variables with their
/// bounds, the objectives, and the constraint limits.
#[pyfunction]
#[pyo3(signature = (config=None))]
fn paper_problem(py: Python<'_>, config: Option<PathBuf>) -> PyResult<Bound<'_, PyDict>> {
    let cfg = config_file(config.as_deref())?;
    let spec = cfg.suspension_spec().map_err(py_err)?;
    let d = PyDict::new(py);
    let vars: Vec<&str> = spec.variables.iter().map(|&i| PARAM_NAMES[i]).collect();
    let objs: Vec<&str> = spec.objectives.iter().map(|&k| METRIC_NAMES[k]).collect();
    d.set_item("variables", vars)?;
    d.set_item("lower", spec.lower)?;
    d.set_item("upper", spec.upper)?;
    d.set_item("objectives", objs)?;
    let lim = PyDict::new(py);
    for (name, v) in cfg.constraints.constraints() {
        lim.set_item(name, v)?;
    }
    d.set_item("limits", lim)?;
    Ok(d)
}

#[pymodule]
fn _ridepop(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(evaluate_columns, m)?)?;
    m.add_function(wrap_pyfunction!(road_profile, m)?)?;
    m.add_function(wrap_pyfunction!(paper_problem, m)?)?;
    m.add_function(wrap_pyfunction!(problem, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add("EvaluationError", m.py().get_type::<EvaluationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PARAMETERS", PARAM_NAMES.to_vec())?;
    m.add("METRICS", METRIC_NAMES.to_vec())?;
    Ok(())
}

/// The optimiser run a call asks for on a problem of `objectives` objectives: `algorithm`
/// by the name the CLI uses, MOPSO-CD's archive capacity and inertia weight, everything the
/// call does not set at its default.
#[allow(clippy::too_many_arguments)]
fn plan(
    objectives: usize,
    algorithm: &str,
    pop: usize,
    generations: usize,
    seed: u64,
    archive: usize,
    inertia: f64,
    partitions: Option<Partitions>,
) -> PyResult<optim::Plan> {
    let Some(algorithm) = Algorithm::ALL.into_iter().find(|a| a.key() == algorithm) else {
        return Err(PyValueError::new_err(format!(
            "algorithm = {algorithm:?} is not valid: expected \"nsga2\", \"nsga3\" or \"mopso-cd\""
        )));
    };
    let plan = optim::Plan {
        algorithm,
        pop,
        generations,
        seed,
        archive,
        inertia,
        encoding: Default::default(),
        constraints: MopsoSettings::default().constraints,
        partitions,
    };
    plan.check(objectives).map_err(|e| {
        // All are keywords of every call that runs a plan.
        let given = [
            ("optimize.pop", "pop = ", true),
            ("optimize.archive", "archive = ", true),
            ("optimize.inertia", "inertia = ", true),
        ];
        if let Some(message) = e.as_given(&given) {
            return PyValueError::new_err(message);
        }
        // The reference directions, named as the keyword's list.
        match (&e, partitions) {
            (Error::Config { key, valid, .. }, Some(p)) if key == "optimize.partitions" => {
                PyValueError::new_err(format!(
                    "partitions = {:?} is not valid: expected {valid}",
                    p.per_layer()
                ))
            }
            _ => py_err(e),
        }
    })?;
    Ok(plan)
}

/// Runs `plan` on `problem`, stoppable by Ctrl-C; returns the front and every generation's
/// statistics (a run that an evaluation failure or Ctrl-C cut short has its `failure` set, for
/// [`finished`]). `callback`, if given, is called with each generation's statistics
/// ([`generation_info`]) as the run goes: `False` back ends the run after that generation as
/// if it were the last asked for, and an exception ends it and is raised.
fn run_optimiser(
    py: Python<'_>,
    problem: &mut (dyn Problem + Send),
    plan: &optim::Plan,
    initial: Option<PyReadonlyArray2<'_, f64>>,
    callback: Option<Py<PyAny>>,
) -> PyResult<(Front, Vec<GenerationStats>)> {
    // `initial=`: designs × variables, which the run checks against its bounds.
    let control = Control {
        initial: initial.map_or_else(Vec::new, |a| {
            a.as_array()
                .rows()
                .into_iter()
                .map(|r| r.to_vec())
                .collect()
        }),
        ..Default::default()
    };
    // The callback's word to stop, and its exception if it raised one.
    let stop_asked = AtomicBool::new(false);
    let mut raised: Option<PyErr> = None;
    // Without the GIL, as `evaluate`: other Python threads go on while the run does.
    let ran = py.detach(|| {
        let mut history = Vec::new();
        let mut problem = Interruptible {
            inner: problem,
            stop_asked: &stop_asked,
        };
        plan.run(&mut problem, &control, |s: &GenerationStats| {
            history.push(s.clone());
            let (Some(callback), false) = (&callback, stop_asked.load(Relaxed)) else {
                return;
            };
            let answer = Python::attach(|py| -> PyResult<bool> {
                let back = callback.call1(py, (generation_info(py, s)?,))?;
                Ok(back.bind(py).is(PyBool::new(py, false)))
            });
            match answer {
                Ok(stop) => stop_asked.store(stop, Relaxed),
                Err(e) => {
                    raised = Some(e);
                    stop_asked.store(true, Relaxed);
                }
            }
        })
        .map(|f| (f, history))
        .map_err(optimiser_error)
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let (mut front, history) = ran?;
    // Stopped because the callback said so (once it has, no population reaches the Ctrl-C
    // check): the run ends as at its last generation.
    let by_callback = stop_asked.load(Relaxed)
        && front
            .failure
            .as_ref()
            .is_some_and(|f| matches!(*f.error, Error::Stopped));
    if by_callback {
        front.failure = None;
    }
    Ok((front, history))
}

/// One generation's statistics for `callback=`: the scalars of the result's `history` and
/// `mean_violation`, `best` (the best value of each objective among feasible solutions so
/// far) and `hypervolume` (None where not tracked).
fn generation_info<'py>(py: Python<'py>, s: &GenerationStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("generation", s.generation)?;
    d.set_item("evaluations", s.evaluations)?;
    d.set_item("feasible", s.feasible)?;
    d.set_item("non_dominated", s.non_dominated)?;
    d.set_item("min_violation", s.min_violation)?;
    d.set_item("mean_violation", s.mean_violation)?;
    d.set_item("best", PyArray1::from_vec(py, s.best.clone()))?;
    d.set_item("hypervolume", s.hypervolume)?;
    Ok(d)
}

/// A problem that stops at Ctrl-C, or once a callback asked for it: each population first
/// lets Python handle its signals.
struct Interruptible<'a> {
    inner: &'a mut (dyn Problem + Send),
    stop_asked: &'a AtomicBool,
}

const INTERRUPTED: &str = "interrupted (Ctrl-C)";

impl Problem for Interruptible<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.inner.bounds()
    }
    fn objective_count(&self) -> usize {
        self.inner.objective_count()
    }
    fn bits(&self) -> Vec<usize> {
        self.inner.bits()
    }
    fn reference_point(&self) -> Option<Vec<f64>> {
        self.inner.reference_point()
    }
    fn evaluate(&mut self, xs: &[Vec<f64>]) -> Result<Vec<Evaluation>, Error> {
        if self.stop_asked.load(Relaxed) || ctrl_c() {
            return Err(Error::Stopped);
        }
        self.inner.evaluate(xs)
    }
}

/// Whether Python, asked to handle its signals, raised (Ctrl-C: KeyboardInterrupt, which
/// the caller raises again as the run's end).
fn ctrl_c() -> bool {
    Python::attach(|py| py.check_signals()).is_err()
}

fn optimiser_error(e: Error) -> PyErr {
    if matches!(e, Error::Stopped) {
        PyKeyboardInterrupt::new_err(INTERRUPTED)
    } else {
        py_err(e)
    }
}

/// The result `d` of a run, or, when an evaluation failed partway (Ctrl-C included), the
/// error with `d` (the last finished generation's front) as its `partial`.
fn finished<'py>(
    py: Python<'py>,
    d: Bound<'py, PyDict>,
    front: &Front,
) -> PyResult<Bound<'py, PyDict>> {
    let Some(failure) = &front.failure else {
        return Ok(d);
    };
    let err = if matches!(*failure.error, Error::Stopped) {
        PyKeyboardInterrupt::new_err(INTERRUPTED)
    } else {
        EvaluationError::new_err(format!(
            "the evaluation failed in generation {}: {}; the front of generation {} is in \
             this exception's `partial`",
            failure.generation,
            failure.error,
            failure.generation - 1
        ))
    };
    err.value(py).setattr("partial", d)?;
    Err(err)
}

fn matrix<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    width: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if rows.is_empty() {
        return Ok(PyArray2::zeros(py, [0, width], false));
    }
    PyArray2::from_vec2(py, rows).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Where the run spent its wall time (s): the optimiser's selection and variation, and the
/// problem's evaluations where they are timed (`evaluation`: the suspension problem's
/// backend calls).
fn seconds_dict<'py>(
    py: Python<'py>,
    front: &Front,
    evaluation: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    if let Some(e) = evaluation {
        d.set_item("evaluation", e)?;
    }
    d.set_item("selection", front.host.selection)?;
    d.set_item("variation", front.host.variation)?;
    Ok(d)
}

fn history_dict<'py>(py: Python<'py>, h: &[GenerationStats]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "generation",
        PyArray1::from_vec(py, h.iter().map(|s| s.generation as u64).collect()),
    )?;
    d.set_item(
        "evaluations",
        PyArray1::from_vec(py, h.iter().map(|s| s.evaluations as u64).collect()),
    )?;
    d.set_item(
        "feasible",
        PyArray1::from_vec(py, h.iter().map(|s| s.feasible as u64).collect()),
    )?;
    d.set_item(
        "non_dominated",
        PyArray1::from_vec(py, h.iter().map(|s| s.non_dominated as u64).collect()),
    )?;
    d.set_item(
        "min_violation",
        PyArray1::from_vec(py, h.iter().map(|s| s.min_violation).collect()),
    )?;
    Ok(d)
}

fn parse_partitions(p: Option<Vec<usize>>) -> PyResult<Option<Partitions>> {
    Ok(match p.as_deref() {
        None => None,
        Some([a]) => Some(Partitions::One(*a)),
        Some([a, b]) => Some(Partitions::Two(*a, *b)),
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "partitions = {other:?} is not valid: expected [P] or [P1, P2]"
            )))
        }
    })
}

/// `ridepop problem NAME`: the final front (`x`, `f`), hypervolume (up to 3 objectives),
/// IGD against the reference front, evaluations spent, `seconds` (the optimiser's
/// `selection` and `variation`) and the per-generation history.
/// `initial` (designs × variables, e.g. an earlier result's `x`) takes the first places of
/// the starting population, as `--initial` does. `callback` sees each generation's
/// statistics as the run goes ([`run_optimiser`]).
#[pyfunction]
#[pyo3(signature = (name, *, algorithm="nsga2", pop=100, generations=100, seed=1, objectives=None, partitions=None, archive=100, inertia=0.4, initial=None, callback=None))]
#[allow(clippy::too_many_arguments)]
fn problem<'py>(
    py: Python<'py>,
    name: &str,
    algorithm: &str,
    pop: usize,
    generations: usize,
    seed: u64,
    objectives: Option<usize>,
    partitions: Option<Vec<usize>>,
    archive: usize,
    inertia: f64,
    initial: Option<PyReadonlyArray2<'py, f64>>,
    callback: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut p = TestProblem::from_name(name, objectives).map_err(py_err)?;
    let partitions = parse_partitions(partitions)?;
    let plan = plan(
        p.objectives(),
        algorithm,
        pop,
        generations,
        seed,
        archive,
        inertia,
        partitions,
    )?;
    let (front, history) = run_optimiser(py, &mut p, &plan, initial, callback)?;
    let objs = front.objectives();
    let d = PyDict::new(py);
    let n = p.bounds().0.len();
    d.set_item("x", matrix(py, &front.x, n)?)?;
    d.set_item("f", matrix(py, &objs, p.objectives())?)?;
    d.set_item("hypervolume", hypervolume(&objs, &p.reference_point()))?;
    d.set_item("igd", igd(&objs, &p.reference_front()))?;
    d.set_item("evaluations", front.evaluations_used)?;
    d.set_item("seconds", seconds_dict(py, &front, None)?)?;
    d.set_item("history", history_dict(py, &history)?)?;
    finished(py, d, &front)
}

/// `ridepop optimize`: the suspension problem of the config (default: the paper's) over the
/// given scenarios. Returns the front's variables (`x`, with `variables` naming its
/// columns), every metric over the front (mean over scenarios, `max_*` the worst),
/// violation, feasible, evaluations, `seconds` (`evaluation`, `selection` and `variation`)
/// and history. `initial` (designs × variables in the
/// order of `variables`, e.g. an earlier result's `x`) takes the first places of the starting
/// population, as `--initial` does. `callback` sees each generation's statistics as the run
/// goes ([`run_optimiser`]).
#[pyfunction]
#[pyo3(signature = (*, algorithm="nsga2", pop=100, generations=100, seed=1, speeds_kmh=None, road_seeds=None, road=None, road_class=None, duration=None, dt=None, linear=false, backend="auto", config=None, partitions=None, archive=100, inertia=0.4, precision=None, initial=None, callback=None))]
#[allow(clippy::too_many_arguments)]
fn optimize<'py>(
    py: Python<'py>,
    algorithm: &str,
    pop: usize,
    generations: usize,
    seed: u64,
    speeds_kmh: Option<Vec<f64>>,
    road_seeds: Option<Vec<u64>>,
    road: Option<&str>,
    road_class: Option<&str>,
    duration: Option<f64>,
    dt: Option<f64>,
    linear: bool,
    backend: &str,
    config: Option<PathBuf>,
    partitions: Option<Vec<usize>>,
    archive: usize,
    inertia: f64,
    precision: Option<&str>,
    initial: Option<PyReadonlyArray2<'py, f64>>,
    callback: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = self::config(
        config, road, road_class, None, duration, dt, linear, speeds_kmh, road_seeds,
    )?;
    let kind = self::backend(backend)?;
    let partitions = parse_partitions(partitions)?;
    let template = cfg.batch(Vec::new(), cfg.scenario_list()).map_err(py_err)?;
    let spec = cfg.suspension_spec().map_err(py_err)?;
    // Refused before a backend (a GPU) is opened: a population or box the run cannot take.
    let plan = plan(
        spec.objectives.len(),
        algorithm,
        pop,
        generations,
        seed,
        archive,
        inertia,
        partitions,
    )?;
    spec.check_bounds(template.settings()).map_err(py_err)?;
    let evaluator = evaluator_for(kind, precision)?;
    let mut problem = SuspensionProblem::new(spec, template, evaluator.as_ref()).map_err(py_err)?;
    // Ctrl-C also ends a long generation between parts of its batch, as in the CLI.
    let asked = ctrl_c;
    let stoppable = Stoppable::new(evaluator.as_ref(), &asked);
    problem.stop_generations_with(&stoppable);
    let (front, history) = run_optimiser(py, &mut problem, &plan, initial, callback)?;
    // The run's own evaluations, before the front's metrics add a backend call.
    let seconds = seconds_dict(py, &front, Some(problem.eval_seconds))?;
    let designs: Vec<_> = front.x.iter().map(|x| problem.design(x)).collect();
    let rows = problem.front_metrics(&front, designs).map_err(py_err)?;
    let s = cfg.scenario_list().len();
    let per: Vec<Metrics> = rows.chunks(s).map(|r| problem.aggregate(r)).collect();
    let names = problem.variable_names();
    let d = PyDict::new(py);
    d.set_item("variables", names.clone())?;
    d.set_item("x", matrix(py, &front.x, names.len())?)?;
    for (k, name) in METRIC_NAMES.iter().enumerate() {
        d.set_item(
            *name,
            PyArray1::from_vec(py, per.iter().map(|m| m.values[k]).collect()),
        )?;
    }
    d.set_item(
        "violation",
        PyArray1::from_vec(py, per.iter().map(|m| m.violation).collect()),
    )?;
    d.set_item(
        "feasible",
        PyArray1::from_vec(py, per.iter().map(|m| m.feasible).collect()),
    )?;
    d.set_item("evaluations", front.evaluations_used)?;
    d.set_item("seconds", seconds)?;
    d.set_item("history", history_dict(py, &history)?)?;
    // Designs whose runs diverged score infeasible; the wrapper warns, as the CLI notes.
    let diverged = problem
        .divergence_summary()
        .map(|s| format!("{s} (ridepop.simulate on one of them says why)"));
    d.set_item("diverged", diverged)?;
    d.set_item("note", cfg.identical_seeds())?;
    finished(py, d, &front)
}

/// `ridepop simulate --series`: one design's time series on one scenario (arrays t, road,
/// x_us … x_h, a_us … a_h, a_wh) and its metrics.
#[pyfunction]
#[pyo3(signature = (design, *, speed_kmh=None, road_seed=None, road=None, road_class=None, duration=None, dt=None, linear=false, config=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    design: std::collections::HashMap<String, f64>,
    speed_kmh: Option<f64>,
    road_seed: Option<u64>,
    road: Option<&str>,
    road_class: Option<&str>,
    duration: Option<f64>,
    dt: Option<f64>,
    linear: bool,
    config: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    // Checked here, where it is one number: the config's check names the list it becomes.
    if let Some(v) = speed_kmh.filter(|&v| !ridepop::eval::speed_is_valid(v)) {
        return Err(PyValueError::new_err(format!(
            "speed_kmh = {v} is not valid: expected a speed in (0, {}] km/h",
            ridepop::eval::MAX_SPEED_KMH
        )));
    }
    let cfg = self::config(
        config,
        road,
        road_class,
        None,
        duration,
        dt,
        linear,
        speed_kmh.map(|v| vec![v]),
        road_seed.map(|v| vec![v]),
    )?;
    let mut d = cfg.base_design();
    for (name, v) in &design {
        let i = parameter(name, "design key")?;
        if cfg.simulation.linear && NONLINEAR_PARAMS.contains(&i) {
            return Err(py_err(lost_on_the_linear_model(&format!(
                "design key `{name}`"
            ))));
        }
        d.set(i, *v);
    }
    d.validate().map_err(py_err)?;
    let batch = cfg
        .batch(vec![d], cfg.scenario_list())
        .map_err(|e| py_err(e.without_design()))?;
    let mut rows: Vec<ridepop::eval::SeriesRow> = Vec::with_capacity(batch.steps());
    let metrics = py.detach(|| {
        let mut cb = |r: &ridepop::eval::SeriesRow| rows.push(*r);
        simulate_reference(&batch, 0, 0, Some(&mut cb))
    });
    let out = PyDict::new(py);
    out.set_item(
        "t",
        PyArray1::from_vec(py, rows.iter().map(|r| r.t).collect()),
    )?;
    out.set_item(
        "road",
        PyArray1::from_vec(py, rows.iter().map(|r| r.road).collect()),
    )?;
    for (k, body) in ["us", "s", "f", "c", "tp", "lt", "ut", "h"]
        .iter()
        .enumerate()
    {
        out.set_item(
            format!("x_{body}"),
            PyArray1::from_vec(py, rows.iter().map(|r| r.x[k]).collect()),
        )?;
    }
    for (k, body) in ["us", "s", "f", "c", "tp", "lt", "ut", "h"]
        .iter()
        .enumerate()
    {
        out.set_item(
            format!("a_{body}"),
            PyArray1::from_vec(py, rows.iter().map(|r| r.a[k]).collect()),
        )?;
    }
    out.set_item(
        "a_wh",
        PyArray1::from_vec(py, rows.iter().map(|r| r.a_wh).collect()),
    )?;
    let m = PyDict::new(py);
    for (k, name) in METRIC_NAMES.iter().enumerate() {
        m.set_item(*name, metrics.values[k])?;
    }
    m.set_item("violation", metrics.violation)?;
    m.set_item("feasible", metrics.feasible)?;
    out.set_item("metrics", m)?;
    // A run that diverged says how, from the series it already has (the wrapper warns).
    let diverged = metrics.diverged().then(|| {
        let mut seen = ridepop::eval::Divergence::watching(&d, cfg.simulation.dt);
        rows.iter().for_each(|r| seen.see(r));
        seen.to_string()
    });
    out.set_item("diverged", diverged)?;
    Ok(out)
}
