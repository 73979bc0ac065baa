"""ridepop from Python: evaluate thousands of quarter-car suspension-seat-driver designs per
call on ridepop's CPU or GPU backend, numpy in and numpy out.

    import ridepop
    rows = ridepop.evaluate({"k_s": [11750.0, 23500.0], "c_s": [1049.0, 700.0]},
                            speeds_kmh=[60, 80], duration=5.0)
    rows["a_wh"]      # one value per design x speed x seed, as `ridepop evaluate` writes

`simulate`, `optimize` and `problem` mirror the CLI commands and return arrays. Errors raise
ValueError (OSError for files) with the CLI's messages; Ctrl-C stops a long call
(KeyboardInterrupt). A backend that fails partway (a lost GPU) raises
`ridepop.EvaluationError`; it and an `evaluate` stopped by Ctrl-C carry the rows that
finished as `partial`, in the form the call would have returned; `optimize` and `problem`
do the same with the last finished generation's result. Their `callback=` is called after
each generation with its statistics (a dict: generation, evaluations, feasible,
non_dominated, min_violation, mean_violation, best, hypervolume); returning False ends the
run there, with that generation's result. `ridepop.pymoo` has a
pymoo Problem driving the evaluator, one batch call per population.
"""

from __future__ import annotations

import functools
import os
import re
import sys
import tempfile
import warnings
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

# Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on headless
# machines while adapters are listed, which reads like one of ridepop's errors. As the CLI
# does, a session without one gets a private directory (before the extension opens a device).
if sys.platform.startswith("linux") and not os.environ.get("XDG_RUNTIME_DIR"):
    _runtime = os.path.join(tempfile.gettempdir(), f"ridepop-runtime-{os.getuid()}")
    try:
        os.makedirs(_runtime, mode=0o700, exist_ok=True)
        os.environ["XDG_RUNTIME_DIR"] = _runtime
    except OSError:
        pass

from . import _ridepop
from ._ridepop import METRICS, PARAMETERS, EvaluationError, __version__, paper_problem
from ._ridepop import optimize as _optimize, problem as _problem, simulate as _simulate

__all__ = [
    "evaluate", "simulate", "road", "optimize", "problem", "paper_problem",
    "PARAMETERS", "METRICS", "__version__",
]


def _columns(designs: Any) -> "dict[str, np.ndarray]":
    """Column name -> 1-D array from a dict of arrays, a numpy structured array or a pandas
    DataFrame."""
    if isinstance(designs, np.ndarray) and designs.dtype.names:
        return {n: np.asarray(designs[n]) for n in designs.dtype.names}
    if hasattr(designs, "columns") and hasattr(designs, "__getitem__"):  # a DataFrame
        return {str(c): np.asarray(designs[c]) for c in designs.columns}
    if isinstance(designs, Mapping):
        cols = {str(k): np.atleast_1d(np.asarray(v)) for k, v in designs.items()}
        for k, v in cols.items():
            if v.ndim != 1:
                raise ValueError(f"designs column `{k}` must be one-dimensional, not shape {v.shape}")
        return cols
    raise ValueError(
        "designs must be a dict of arrays, a numpy structured array or a pandas DataFrame "
        f"with parameter-name columns, not {type(designs).__name__}"
    )


_U64 = 2**64


def _scalar(value: Any) -> Any:
    """A 0-d numpy array as its item (np.array(5.0) is a number to a caller)."""
    return value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value


def _count(name: str, value: Any) -> int:
    """`value` as a count or seed (an integer from 0 to 2**64 - 1), or a ValueError naming
    `name`; integral floats (2.0) are taken, 1.5 and True are not."""
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)):
        ok = False
    elif isinstance(value, (int, np.integer)):
        ok = 0 <= int(value) < _U64
    elif isinstance(value, (float, np.floating)):
        ok = float(value).is_integer() and 0 <= value < _U64
    else:
        ok = False
    if not ok:
        raise ValueError(f"{name} = {value!r} is not valid: expected an integer from 0 to 2**64 - 1")
    return int(value)


def _real(name: str, value: Any) -> float:
    """`value` as a real number, or a ValueError naming `name` (strings, complex numbers and
    True/False are refused rather than converted)."""
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} = {value!r} is not valid: expected a number")
    return float(value)


def _values(name: str, value: Any, one: Any) -> list:
    """A scalar or a sequence (list, tuple, range, numpy array) as a non-empty list, each
    item checked by `one`."""
    items = np.atleast_1d(np.asarray(value, dtype=object)).ravel().tolist()
    if not items:
        raise ValueError(f"{name} is empty: give at least one value")
    return [one(f"{name}[{i}]" if len(items) > 1 else name, v) for i, v in enumerate(items)]


def _designs_matrix(name: str, value: Any) -> Any:
    """Designs × variables as a C-ordered float64 array (`initial=`, e.g. an earlier
    result's `x`)."""
    try:
        a = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        a = None
    if a is None or a.ndim != 2:
        raise ValueError(f"{name} is not valid: expected a 2-D array of designs × variables, "
                         f"such as an earlier result's \"x\", not {type(value).__name__}")
    return a


def _text(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{name} = {value!r} is not valid: expected a string")
    return value


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} = {value!r} is not valid: expected True or False")
    return bool(value)


def _function(name: str, value: Any) -> Any:
    if not callable(value):
        raise ValueError(
            f"{name} = {value!r} is not valid: expected a function of one argument, called "
            "with each generation's statistics (a dict); returning False stops the run"
        )
    return value


def _counts(name: str, value: Any) -> "list[int]":
    return _values(name, value, _count)


def _reals(name: str, value: Any) -> "list[float]":
    return _values(name, value, _real)


# What each keyword of the wrapped extension functions must be.
_SCENARIO = {"road": _text, "road_class": _text, "duration": _real, "dt": _real, "linear": _flag}
_RUN = {"algorithm": _text, "pop": _count, "generations": _count, "seed": _count, "archive": _count,
        "inertia": _real, "partitions": _counts, "initial": _designs_matrix, "callback": _function}
_EVALUATE = {**_SCENARIO, "speeds_kmh": _reals, "road_seeds": _counts, "backend": _text, "precision": _text}


def _python_terms(message: str, keywords: "Sequence[str]") -> str:
    """A library message in a Python caller's terms: the CLI flag `--pop 3` of a keyword this
    function takes becomes `pop = 3`, and a flag named alone becomes the keyword."""
    for k in sorted(keywords, key=len, reverse=True):
        flag = "--" + k.replace("_", "-")
        message = re.sub(re.escape(flag) + r" (?=[-+\d.])", f"{k} = ", message)
        message = re.sub(re.escape(flag) + r"(?![\w-])", f"`{k}`", message)
    return message


def _checked(f: Any, kinds: "dict[str, Any]") -> Any:
    """`f` with its keyword arguments checked and converted first, so that a wrong value
    raises a ValueError naming the argument (the extension's TypeError and OverflowError
    name none). A keyword given as None takes its default."""

    @functools.wraps(f)
    def call(*args: Any, **kwargs: Any) -> Any:
        given = {}
        for k, v in kwargs.items():
            if v is None:
                continue
            check = kinds.get(k)
            given[k] = check(k, v) if check else v
        try:
            return f(*args, **given)
        except ValueError as e:
            raise ValueError(_python_terms(str(e), list(kinds))) from None

    return call


def _warn_note(out: "dict[str, Any]") -> None:
    """Pops the extension's `note` from `out` (what the CLI notes on stderr, e.g. several
    seeds on a road that is the same for each) and warns it as a UserWarning, attributed to
    the caller of the public function that called this."""
    note = out.pop("note", None)
    if note:
        warnings.warn(note, UserWarning, stacklevel=3)


def _warning_of_divergence(f: Any) -> Any:
    """`f` with the extension's `diverged` message, if any, raised as a RuntimeWarning (the
    CLI's note) instead of returned."""

    @functools.wraps(f)
    def call(*args: Any, **kwargs: Any) -> Any:
        out = f(*args, **kwargs)
        diverged = out.pop("diverged", None)
        if diverged:
            warnings.warn(diverged, RuntimeWarning, stacklevel=2)
        _warn_note(out)
        return out

    return call


optimize = _warning_of_divergence(_checked(_optimize, {**_RUN, **_EVALUATE}))
problem = _checked(_problem, {**_RUN, "objectives": _count})
_simulate_checked = _checked(_simulate, {**_SCENARIO, "speed_kmh": _real, "road_seed": _count})


@functools.wraps(_simulate)
def simulate(design: Mapping[str, Any], **kwargs: Any) -> Any:
    if not isinstance(design, Mapping):
        raise ValueError(f"design must be a dict of parameter name -> value, not {type(design).__name__}")
    out = _simulate_checked({str(k): _real(f"design[{k!r}]", v) for k, v in design.items()}, **kwargs)
    # A run whose state blew up has NaN metrics; say why, as the CLI does.
    diverged = out.pop("diverged", None)
    if diverged:
        warnings.warn(_python_terms(diverged, list(_SCENARIO)), RuntimeWarning, stacklevel=2)
    return out


def _real_dtype(dtype: np.dtype) -> bool:
    return np.issubdtype(dtype, np.integer) or np.issubdtype(dtype, np.floating)


def _parameter_column(name: str, column: Any) -> np.ndarray:
    """A parameter column as contiguous f64, or a ValueError naming the column and the first
    row that is not a real number (True/False and complex values are refused, not cast)."""
    a = np.asarray(column)
    if _real_dtype(a.dtype):
        return np.ascontiguousarray(a, dtype=np.float64)
    if a.dtype == object or a.dtype.kind in "US":  # numbers as text or Python objects
        out = np.empty(a.shape, dtype=np.float64)
        for i, v in enumerate(a.tolist()):
            try:
                if isinstance(v, (bool, complex)):
                    raise TypeError
                out[i] = np.nan if v is None else float(v)
            except (TypeError, ValueError):
                raise ValueError(f"designs row {i}, column `{name}`: {v!r} is not a number") from None
        return out
    raise ValueError(f"designs column `{name}` holds {a.dtype} values: a parameter needs real numbers")


def _profile_error(message: str, file: str) -> str:
    """A road-file message about the temporary CSV that carries `road_profile`, in the
    caller's terms: `road_profile z[1]` for the file's row 3, column `z`."""
    rows = re.sub(
        re.escape(file) + r", row (\d+), column `(\w+)`",
        lambda m: f"road_profile {m[2]}[{int(m[1]) - 2}]",
        message,
    )
    return rows.replace(file, "road_profile")




def evaluate(
    designs: Any,
    *,
    speeds_kmh: Optional[Union[float, Sequence[float]]] = None,
    road_seeds: Optional[Union[int, Sequence[int]]] = None,
    road: Optional[str] = None,
    road_class: Optional[str] = None,
    road_profile: Optional["tuple[np.ndarray, np.ndarray]"] = None,
    duration: Optional[float] = None,
    dt: Optional[float] = None,
    linear: bool = False,
    backend: str = "auto",
    config: Optional[Union[str, os.PathLike]] = None,
    as_frame: bool = False,
    precision: Optional[str] = None,
) -> Any:
    """Every design x speed x seed, one row each, in `ridepop evaluate`'s column and row order:
    the design's columns, speed_kmh, road_seed, the 12 metrics, violation, feasible.

    Columns named after parameters (SPEC §1) set them; the rest come from `config` (default:
    the paper's values). Other columns are carried through. `road_profile=(x, z)` (m) drives
    a measured road. A scenario keyword left at None takes the config's value, and without a
    config the paper's: 80 km/h, road seed 0, ISO 8608 class C, 10 s at dt 0.5 ms.
    `precision="f32"` runs the CPU backend in f32 (twice the SIMD lanes, the GPU's accuracy);
    "f64" (the CPU default) keeps `backend="auto"` on the CPU. The GIL is released while the
    batch runs."""
    cols = _columns(designs)
    params = {k: v for k, v in cols.items() if k in PARAMETERS}
    others = {k: v for k, v in cols.items() if k not in PARAMETERS}
    # A typo of a parameter name is refused by the library, as the CLI refuses it.
    suspicious = [k for k in others if _real_dtype(np.asarray(others[k]).dtype)]
    names = list(params) + suspicious
    values = [_parameter_column(k, cols[k]) for k in names]
    speeds = None if speeds_kmh is None else _reals("speeds_kmh", speeds_kmh)
    seeds = None if road_seeds is None else _counts("road_seeds", road_seeds)
    road_file = None
    tmp = None
    try:
        if road_profile is not None:
            x, z = (np.asarray(a, dtype=np.float64).ravel() for a in road_profile)
            if x.shape != z.shape:
                raise ValueError(f"road_profile: x has {x.size} values and z {z.size}")
            tmp = tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False)
            tmp.write("x,z\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), z.tolist())))
            tmp.close()
            road_file = tmp.name
        if not names:
            raise ValueError(
                "designs has no parameter column, so every row would be the same design: "
                f"name columns after parameters ({', '.join(PARAMETERS)})"
            )
        out = _ridepop.evaluate_columns(
            names, values, speeds, seeds,
            None if road is None else _text("road", road),
            None if road_class is None else _text("road_class", road_class), road_file,
            None if duration is None else _real("duration", duration),
            None if dt is None else _real("dt", dt),
            _flag("linear", linear), _text("backend", backend),
            None if config is None else os.fspath(config),
            None if precision is None else _text("precision", precision),
        )
    except (ValueError, OSError) as e:
        # The profile's temporary file is the caller's arrays: its errors are value errors.
        if tmp is None or tmp.name not in str(e):
            if isinstance(e, ValueError):
                raise ValueError(_python_terms(str(e), list(_EVALUATE))) from None
            raise
        raise ValueError(_python_terms(_profile_error(str(e), tmp.name), list(_EVALUATE))) from None
    except (EvaluationError, KeyboardInterrupt) as e:
        # The runs that finished before a backend failure or Ctrl-C, in the result's form.
        if isinstance(getattr(e, "partial", None), dict):
            e.partial = _rows_result(cols, e.partial, as_frame)
        raise
    finally:
        if tmp is not None:
            os.unlink(tmp.name)
    _warn_note(out)
    # Runs whose state blew up have NaN metrics and are infeasible; say so, as the CLI does.
    blown = np.zeros(len(out["feasible"]), dtype=bool)
    for name in METRICS:
        blown |= ~np.isfinite(out[name])
    if blown.any():
        warnings.warn(
            f"{int(blown.sum())} of {blown.size} runs diverged: their metrics are NaN and they count "
            "as infeasible (ridepop.simulate on one of them says why)",
            RuntimeWarning,
            stacklevel=2,
        )
    return _rows_result(cols, out, as_frame)


def _rows_result(cols: "dict[str, Any]", out: "dict[str, np.ndarray]", as_frame: bool) -> Any:
    """The extension's rows with each row's design columns in front (the columns in the order
    given), as a dict of arrays or a pandas DataFrame."""
    design = out.pop("_design")
    result: "dict[str, np.ndarray]" = {}
    for k, v in cols.items():
        result[k] = np.asarray(v)[design]
    result.update(out)
    if as_frame:
        import pandas as pd

        return pd.DataFrame(result)
    return result


def road(
    road: Optional[str] = None,
    *,
    road_class: Optional[str] = None,
    seed: int = 0,
    length: float = 250.0,
    dx: float = 0.005,
    config: Optional[Union[str, os.PathLike]] = None,
) -> "tuple[np.ndarray, np.ndarray]":
    """One road profile `(x, z)` in m, as `ridepop road` exports it (road and class from
    `config` when not given; without a config ISO 8608 class C)."""
    return _ridepop.road_profile(
        None if road is None else _text("road", road),
        None if road_class is None else _text("road_class", road_class),
        _count("seed", seed), _real("length", length), _real("dx", dx),
        None if config is None else os.fspath(config),
    )
