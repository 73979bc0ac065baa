"""ridepop from Python: evaluate thousands of quarter-car suspension-seat-driver designs per
call on ridepop's CPU or GPU backend, numpy in and numpy out.

    import ridepop
    rows = ridepop.evaluate({"k_s": [11750.0, 23500.0], "c_s": [1049.0, 700.0]},
                            speeds_kmh=[60, 80], duration=5.0)
    rows["a_wh"]      # one value per design x speed x seed, as `ridepop evaluate` writes

`simulate`, `optimize` and `problem` mirror the CLI commands and return arrays. Errors raise
ValueError (OSError for files) with the CLI's messages; Ctrl-C stops a long call
(KeyboardInterrupt). `ridepop.pymoo` has a
pymoo Problem driving the evaluator, one batch call per population.
"""

from __future__ import annotations

import functools
import os
import re
import sys
import tempfile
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
from ._ridepop import METRICS, PARAMETERS, __version__, paper_problem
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


def _negative(value: Any) -> bool:
    values = np.atleast_1d(np.asarray(value, dtype=object)).ravel().tolist()
    return any(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v < 0 for v in values)


def _counts_named(f: Any) -> Any:
    """`f` with the extension's OverflowError for a negative count or seed ("can't convert
    negative int to unsigned", which names no argument) raised as a ValueError naming it."""

    @functools.wraps(f)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return f(*args, **kwargs)
        except OverflowError:
            bad = next((k for k, v in kwargs.items() if _negative(v)), None)
            if bad is None:
                raise
            raise ValueError(f"{bad} = {kwargs[bad]!r} is not valid: expected integers >= 0") from None

    return call


optimize = _counts_named(_optimize)
problem = _counts_named(_problem)
simulate = _counts_named(_simulate)


def _profile_error(message: str, file: str) -> str:
    """A road-file message about the temporary CSV that carries `road_profile`, in the
    caller's terms: `road_profile z[1]` for the file's row 3, column `z`."""
    rows = re.sub(
        re.escape(file) + r", row (\d+), column `(\w+)`",
        lambda m: f"road_profile {m[2]}[{int(m[1]) - 2}]",
        message,
    )
    return rows.replace(file, "road_profile")


def _list(value: Any, kind: type, name: str) -> list:
    values = np.atleast_1d(np.asarray(value)).ravel().tolist()
    if not values:
        raise ValueError(f"{name} is empty: give at least one value")
    return [kind(v) for v in values]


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
    n = len(next(iter(cols.values()))) if cols else 0
    params = {k: v for k, v in cols.items() if k in PARAMETERS}
    others = {k: v for k, v in cols.items() if k not in PARAMETERS}
    # A typo of a parameter name is refused by the library, as the CLI refuses it.
    suspicious = [k for k in others if np.issubdtype(np.asarray(others[k]).dtype, np.number)]
    names = list(params) + suspicious
    try:
        values = [np.ascontiguousarray(cols[k], dtype=np.float64) for k in names]
    except (TypeError, ValueError) as e:
        raise ValueError(f"designs: a parameter column is not numeric: {e}") from None
    speeds = None if speeds_kmh is None else _list(speeds_kmh, float, "speeds_kmh")
    seeds = None if road_seeds is None else _list(road_seeds, int, "road_seeds")
    if seeds is not None and min(seeds) < 0:
        raise ValueError(f"road_seeds: {min(seeds)} is not valid: expected integers >= 0")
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
            names, values, speeds, seeds, road, road_class, road_file,
            None if duration is None else float(duration), None if dt is None else float(dt),
            bool(linear), backend,
            None if config is None else os.fspath(config), precision,
        )
    except ValueError as e:
        if tmp is None or tmp.name not in str(e):
            raise
        raise ValueError(_profile_error(str(e), tmp.name)) from None
    finally:
        if tmp is not None:
            os.unlink(tmp.name)
    per = len(out["speed_kmh"]) // max(n, 1)
    result: "dict[str, np.ndarray]" = {}
    for k, v in cols.items():  # the design's columns, in the order given
        result[k] = np.repeat(np.asarray(v), per)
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
    if int(seed) < 0:
        raise ValueError(f"seed = {seed} is not valid: expected an integer >= 0")
    return _ridepop.road_profile(
        road, road_class, int(seed), float(length), float(dx),
        None if config is None else os.fspath(config),
    )
