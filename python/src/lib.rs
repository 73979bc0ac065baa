//! The Python extension `ridepop._ridepop`: ridepop's batch evaluator, roads and the paper's
//! problem definition, numpy in and numpy out. The Python package `ridepop` wraps it (input
//! forms, pandas, pymoo); errors carry the same messages as the CLI.

// Index loops walk the columns and rows of the designs table in step.
#![allow(clippy::needless_range_loop)]

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use ridepop::config::Config;
use ridepop::error::Error;
use ridepop::eval::{make_evaluator, Backend};
use ridepop::metrics::METRIC_NAMES;
use ridepop::model::PARAM_NAMES;
use ridepop::output::table::parameter_column;
use ridepop::road::{RoadKind, RoadProfile};
use std::path::PathBuf;

/// A library error as the Python exception a user expects: OSError for files, else
/// ValueError, with the CLI's message.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::File { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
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

/// The config of a call: the file (or the paper's defaults), then the keyword arguments.
#[allow(clippy::too_many_arguments)]
fn config(
    config: Option<PathBuf>,
    road: &str,
    road_class: &str,
    road_file: Option<PathBuf>,
    duration: f64,
    dt: f64,
    linear: bool,
    speeds: Vec<f64>,
    seeds: Vec<u64>,
) -> PyResult<Config> {
    let mut cfg = match &config {
        Some(p) => Config::load(p).map_err(py_err)?,
        None => Config::default(),
    };
    cfg.road.kind = road_kind(road)?;
    cfg.road.class = road_class.to_string();
    if let Some(f) = road_file {
        cfg.road.kind = RoadKind::File;
        cfg.road.file = Some(f);
    }
    cfg.simulation.duration = duration;
    cfg.simulation.dt = dt;
    cfg.simulation.linear |= linear;
    cfg.scenarios.speeds_kmh = speeds;
    cfg.scenarios.road_seeds = seeds;
    cfg.validate()
        .map_err(|e| PyValueError::new_err(e.to_string().replace("config key", "argument")))?;
    Ok(cfg)
}

/// Metric rows of every design (columns `names` × rows of `values`) × speed × seed, in the
/// CLI's row order, as a dict of column name → array (speed_kmh, road_seed, the metrics,
/// violation, feasible). Parameter columns only; the wrapper carries other columns.
#[pyfunction]
#[pyo3(signature = (names, values, speeds, seeds, road, road_class, road_file, duration, dt, linear, backend_name, config_path))]
#[allow(clippy::too_many_arguments)]
fn evaluate_columns<'py>(
    py: Python<'py>,
    names: Vec<String>,
    values: Vec<PyReadonlyArray1<'py, f64>>,
    speeds: Vec<f64>,
    seeds: Vec<u64>,
    road: &str,
    road_class: &str,
    road_file: Option<PathBuf>,
    duration: f64,
    dt: f64,
    linear: bool,
    backend_name: &str,
    config_path: Option<PathBuf>,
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
        match parameter_column(name) {
            Ok(Some(i)) => index.push(i),
            Ok(None) => {
                return Err(PyValueError::new_err(format!(
                    "designs column `{name}` is not a parameter (valid names: {})",
                    PARAM_NAMES.join(", ")
                )))
            }
            Err(why) => {
                return Err(PyValueError::new_err(format!(
                    "designs column `{name}`: {why}"
                )))
            }
        }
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
        if cfg.simulation.linear {
            d = d.linearised();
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
    let batch = cfg.batch(designs, scenarios.clone()).map_err(|e| match e {
        Error::Design { row, inner } => {
            PyValueError::new_err(format!("designs row {}: {inner}", row - 1))
        }
        other => py_err(other),
    })?;
    let kind = backend(backend_name)?;
    // The simulation runs without the GIL: other Python threads go on meanwhile.
    let metrics = py
        .detach(|| {
            let selected = make_evaluator(kind)?;
            selected.evaluator.evaluate(&batch)
        })
        .map_err(py_err)?;
    let out = PyDict::new(py);
    let n = metrics.len();
    let s = scenarios.len();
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
    road: &str,
    road_class: &str,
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
        10.0,
        5e-4,
        false,
        vec![80.0],
        vec![seed],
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

/// SPEC §6's problem: variables with their bounds, the objectives, and the constraint limits.
#[pyfunction]
fn paper_problem(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let spec = ridepop::problems::suspension::SuspensionSpec::paper();
    let d = PyDict::new(py);
    let vars: Vec<&str> = spec.variables.iter().map(|&i| PARAM_NAMES[i]).collect();
    let objs: Vec<&str> = spec.objectives.iter().map(|&k| METRIC_NAMES[k]).collect();
    d.set_item("variables", vars)?;
    d.set_item("lower", spec.lower)?;
    d.set_item("upper", spec.upper)?;
    d.set_item("objectives", objs)?;
    let limits = ridepop::metrics::Limits::default();
    let lim = PyDict::new(py);
    for (name, v) in limits.constraints() {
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
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PARAMETERS", PARAM_NAMES.to_vec())?;
    m.add("METRICS", METRIC_NAMES.to_vec())?;
    Ok(())
}
