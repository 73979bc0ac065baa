#!/usr/bin/env python3
"""The paper's suspension problem (SPEC §6) optimised by pymoo's NSGA-III, with ridepop
evaluating each population in one batch call, and the front plotted with matplotlib.

    pip install ./python pymoo matplotlib
    python3 examples/pymoo_nsga3.py [--generations 100] [--backend auto] [--out front.png]
"""

import argparse

import numpy as np
from pymoo.algorithms.moo.nsga3 import NSGA3
from pymoo.optimize import minimize
from pymoo.util.ref_dirs import get_reference_directions

from ridepop.pymoo import SuspensionProblem


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--generations", type=int, default=100)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--out", default="nsga3-front.png")
    a = ap.parse_args()
    problem = SuspensionProblem(duration=a.duration, backend=a.backend)
    # 84 directions in 7 objectives (3 partitions), as ridepop's own NSGA-III picks for pop 100.
    ref = get_reference_directions("das-dennis", problem.n_obj, n_partitions=3)
    res = minimize(problem, NSGA3(ref_dirs=ref, pop_size=100), ("n_gen", a.generations), seed=1, verbose=True)
    names = problem.objective_names
    print(f"front of {len(res.F)} designs; best of each objective:")
    for k, name in enumerate(names):
        print(f"  {name:<9} {res.F[:, k].min():.5g}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    awh = names.index("a_wh")
    pairs = [n for n in ("rms_susp", "rms_tyre", "ar_h", "vdv_h") if n in names]
    fig, axes = plt.subplots(1, len(pairs), figsize=(4 * len(pairs), 3.6))
    for ax, other in zip(np.atleast_1d(axes), pairs):
        ax.scatter(res.F[:, awh], res.F[:, names.index(other)], s=12)
        ax.set_xlabel("a_wh (m/s²)")
        ax.set_ylabel(other)
    fig.suptitle(f"pymoo NSGA-III on ridepop: {len(res.F)} designs")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
