"""A pymoo `Problem` evaluated by ridepop: one batch call per population, so any pymoo
algorithm drives ridepop's CPU or GPU backend. pymoo is optional; import this module only
where it is installed."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from pymoo.core.problem import Problem

from . import METRICS, PARAMETERS, evaluate, paper_problem


class SuspensionProblem(Problem):
    """SPEC §6: minimise `objectives` (default: `config`'s, or the paper's seven) over
    `variables` (default: `config`'s, or k_s, c_s, k_c, c_c within Table 3's bounds), with G
    holding the three constraints as g = value / limit - 1 <= 0 (max_a_seat, max_susp,
    max_tyre; the limits are `config`'s, or the paper's). Over several speeds or seeds
    an objective is the mean (a `max_*` metric the worst) and a constraint the worst. A run
    that blows up is infeasible (G = +inf) with objectives +inf. Scenario keywords left at
    None take `config`'s values (without a config the paper's: 10 s, 80 km/h, seed 0)."""

    def __init__(
        self,
        *,
        variables: Optional["dict[str, tuple[float, float]]"] = None,
        objectives: Optional[Sequence[str]] = None,
        duration: Optional[float] = None,
        speeds_kmh: Any = None,
        road_seeds: Any = None,
        backend: str = "auto",
        config: Optional[str] = None,
        **scenario: Any,
    ) -> None:
        paper = paper_problem(config)
        if variables is None:
            variables = {v: (lo, hi) for v, lo, hi in zip(paper["variables"], paper["lower"], paper["upper"])}
        self.variables = list(variables)
        self.objective_names = list(objectives if objectives is not None else paper["objectives"])
        self.limits = dict(paper["limits"])
        # Checked here, where pymoo's first evaluation would fail with a KeyError.
        for name in self.objective_names:
            if name not in METRICS:
                raise ValueError(f"objective `{name}` is not a metric (valid names: {', '.join(METRICS)})")
        for name in self.variables:
            if name not in PARAMETERS:
                raise ValueError(f"variable `{name}` is not a parameter (valid names: {', '.join(PARAMETERS)})")
            lo, hi = (float(b) for b in variables[name])
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"variable `{name}` bounds ({lo}, {hi}) are not valid: expected finite lower < upper")
        self.options = dict(
            duration=duration, speeds_kmh=speeds_kmh, road_seeds=road_seeds,
            backend=backend, config=config, **scenario,
        )
        lower = np.array([variables[v][0] for v in self.variables], dtype=float)
        upper = np.array([variables[v][1] for v in self.variables], dtype=float)
        super().__init__(
            n_var=len(self.variables), n_obj=len(self.objective_names),
            n_ieq_constr=len(self.limits), xl=lower, xu=upper,
        )

    def _evaluate(self, x: np.ndarray, out: dict, *args: Any, **kwargs: Any) -> None:
        rows = evaluate({v: x[:, k] for k, v in enumerate(self.variables)}, **self.options)
        n = x.shape[0]
        s = len(rows["speed_kmh"]) // n  # scenarios per design

        def per_design(name: str, worst: bool) -> np.ndarray:
            v = np.asarray(rows[name], dtype=float).reshape(n, s)
            return v.max(axis=1) if worst else v.mean(axis=1)

        f = np.column_stack([per_design(o, o.startswith("max_")) for o in self.objective_names])
        g = np.column_stack([per_design(c, True) / lim - 1.0 for c, lim in self.limits.items()])
        bad = ~np.isfinite(f).all(axis=1) | ~np.isfinite(g).all(axis=1)
        f[bad] = np.inf
        g[bad] = np.inf
        out["F"] = f
        out["G"] = g
