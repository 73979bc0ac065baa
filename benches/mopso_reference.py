#!/usr/bin/env python3
"""Is MOPSO-CD's shortfall on TNK ridepop's, or the algorithm's? Three MOPSO-CDs side by side
against pymoo's NSGA-II, on the same seeds, all scored by pymoo's HV:

- ridepop's MOPSO-CD (`ridepop problem NAME --algorithm mopso-cd`);
- an independent NumPy port of the authors' C program (Raquel & Naval, MOPSO-CD 0.5b, as
  carried into OSTRICH), written here from a reading of that program: velocity 0 at start,
  w = 0.4, c1 = c2 = 1, r drawn per dimension, a particle leaving the box put on the bound
  with its velocity reversed, Coello's mutation over the first half of the run, the leader
  drawn per particle from the first ⌊0.1·(n − 1)⌋ + 1 archive members by crowding distance,
  newcomers offered to the archive one at a time, and a full archive making room by
  replacing a random member of its most crowded 10 %. Crowding is the authors' own:
  distances not normalised, and the two ends of each objective given the largest interior
  value instead of infinity. The C program's constraint check is a stub, so constraints are
  handled as ridepop states it: only feasible points enter the archive, and pbest is
  replaced by constrained domination (a coin flip when neither dominates);
- pymoo's own `MOPSO_CD` (pymoo >= 0.6.2) at its defaults but with pop and archive 100. It
  sorts by objectives only and ignores the constraints, so only the feasible members of its
  final archive are scored.

`--inertia W` gives ridepop's run and the port the inertia weight W instead of the authors'
0.4 (pymoo's MOPSO_CD keeps its own defaults).

All spend 10 100 evaluations: 100 particles, the initial swarm and 100 iterations (pymoo:
`n_gen = 101`). The script prints the median hypervolume of each set of `--set-size`
consecutive seeds as a ratio to pymoo NSGA-II's median over the same seeds.

Usage: python3 benches/mopso_reference.py [--ridepop target/release/ridepop]
       [--seeds 1-99] [--set-size 11] [--problems tnk,constr,bnh,srn] [--inertia 0.4]
       [--no-pymoo-mopso]
Needs: pip install pymoo (0.6.2 for its MOPSO_CD). Build ridepop first: cargo build --release.
"""

import argparse
import os
import statistics
import tempfile

import host
import numpy as np
from pymoo_compare import constrained_problems, read_front, ridepop_run


def evaluate(problem, X):
    """Objectives and total violation (sum of the positive constraint values) of each row."""
    F, G = problem.evaluate(X, return_values_of=["F", "G"])
    return np.asarray(F, dtype=float), np.maximum(np.asarray(G, dtype=float), 0.0).sum(axis=1)


def dominates(a, b):
    return bool(np.all(a <= b) and np.any(a < b))


def constrained_dominates(fa, va, fb, vb):
    if va == 0.0 and vb == 0.0:
        return dominates(fa, fb)
    if va == 0.0 or vb == 0.0:
        return va == 0.0
    return va < vb


def authors_crowding(F):
    """The C program's crowding distance of archive members `F` (k >= 3 rows): per objective,
    sorted ascending, each interior member adds the raw gap between its neighbours; the two
    ends then add the largest distance among the interior members so far."""
    k, m = F.shape
    d = np.zeros(k)
    for f in range(m):
        order = np.argsort(F[:, f], kind="stable")
        interior = order[1:-1]
        d[interior] += F[order[2:], f] - F[order[:-2], f]
        top = d[interior].max()
        d[order[0]] += top
        d[order[-1]] += top
    return d


class Archive:
    """Feasible non-dominated points, offered one at a time as the C program does."""

    def __init__(self, capacity, rng):
        self.capacity, self.rng = capacity, rng
        self.X = np.empty((0, 0))
        self.F = np.empty((0, 0))

    def offer(self, x, f, violation):
        if violation > 0.0:
            return
        if len(self.F):
            weakly_better = np.all(self.F <= f, axis=1)
            if np.any(weakly_better & np.any(self.F < f, axis=1)):
                return
            # Members the newcomer weakly dominates (an identical one included) leave.
            keep = ~np.all(f <= self.F, axis=1)
            self.X, self.F = self.X[keep], self.F[keep]
        if len(self.F) == 0:
            self.X, self.F = x[None, :].copy(), f[None, :].copy()
        elif len(self.F) < self.capacity:
            self.X, self.F = np.vstack([self.X, x]), np.vstack([self.F, f])
        else:
            self.sort_by_crowding()
            k = len(self.F)
            victim = self.rng.integers(int((k - 1) * 0.9), k)
            self.X[victim], self.F[victim] = x, f

    def sort_by_crowding(self):
        """Least crowded first (the C program sorts only when it holds more than two)."""
        if len(self.F) > 2:
            order = np.argsort(-authors_crowding(self.F), kind="stable")
            self.X, self.F = self.X[order], self.F[order]


def authors_mopso_cd(problem, seed, pop=100, iterations=100, capacity=100, w=0.4, c1=1.0, c2=1.0, pm=0.5):
    """The port; returns the final archive's objectives."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(problem.xl, dtype=float), np.asarray(problem.xu, dtype=float)
    n = len(lo)
    x = lo + rng.random((pop, n)) * (hi - lo)
    v = np.zeros((pop, n))
    F, cv = evaluate(problem, x)
    pbest_x, pbest_f, pbest_v = x.copy(), F.copy(), cv.copy()
    archive = Archive(capacity, rng)
    for i in range(pop):
        archive.offer(x[i], F[i], cv[i])
    for g in range(1, iterations + 1):
        archive.sort_by_crowding()
        k = len(archive.F)
        top = int((k - 1) * 0.1) if k else 0
        fallback = int(np.argmin(pbest_v))
        for i in range(pop):
            guide = archive.X[rng.integers(0, top + 1)] if k else pbest_x[fallback]
            r1, r2 = rng.random(n), rng.random(n)
            v[i] = w * v[i] + c1 * r1 * (pbest_x[i] - x[i]) + c2 * r2 * (guide - x[i])
        x = x + v
        below, above = x < lo, x > hi
        x = np.where(below, lo, np.where(above, hi, x))
        v = np.where(below | above, -v, v)
        if g < iterations * pm:
            s = (1.0 - g / (iterations * pm)) ** 1.5
            for i in range(pop):
                if rng.random() < s:
                    d = rng.integers(0, n)
                    half = (hi[d] - lo[d]) * s / 2.0
                    a, b = max(x[i, d] - half, lo[d]), min(x[i, d] + half, hi[d])
                    x[i, d] = rng.uniform(a, b)
        F, cv = evaluate(problem, x)
        for i in range(pop):
            archive.offer(x[i], F[i], cv[i])
        for i in range(pop):
            if constrained_dominates(F[i], cv[i], pbest_f[i], pbest_v[i]):
                replace = True
            elif constrained_dominates(pbest_f[i], pbest_v[i], F[i], cv[i]):
                replace = False
            else:
                replace = rng.random() < 0.5
            if replace:
                pbest_x[i], pbest_f[i], pbest_v[i] = x[i], F[i], cv[i]
    return archive.F


def pymoo_mopso_cd(problem, seed):
    """pymoo's MOPSO_CD; the feasible members of its final archive."""
    from pymoo.algorithms.moo.mopso_cd import MOPSO_CD
    from pymoo.optimize import minimize

    res = minimize(problem, MOPSO_CD(pop_size=100, archive_size=100), ("n_gen", 101), seed=seed, verbose=False)
    archive = res.algorithm.archive
    F, G = archive.get("F"), archive.get("G")
    return F[np.all(G <= 0.0, axis=1)] if len(archive) else np.empty((0, 2))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ridepop", default="target/release/ridepop")
    ap.add_argument("--seeds", default="1-11", help="seed range a-b (inclusive)")
    ap.add_argument("--set-size", type=int, help="also report each set of this many consecutive seeds")
    ap.add_argument("--problems", default="tnk,constr,bnh,srn")
    ap.add_argument("--inertia", type=float, default=0.4, help="ridepop's and the port's inertia weight")
    ap.add_argument("--no-pymoo-mopso", action="store_true", help="leave out pymoo's MOPSO_CD (the slowest column)")
    a = ap.parse_args()
    first, last = map(int, a.seeds.split("-"))
    seeds = list(range(first, last + 1))
    size = a.set_size or len(seeds)

    import pymoo
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.indicators.hv import HV
    from pymoo.optimize import minimize

    print(f"pymoo {pymoo.__version__}, numpy {np.__version__}, seeds {a.seeds}, inertia {a.inertia}")
    print(f"host: {host.describe()}")
    columns = ["ridepop MOPSO-CD", "authors' MOPSO-CD (port)"] + ([] if a.no_pymoo_mopso else ["pymoo MOPSO_CD (feasible)"])
    print("\n## Median hypervolume, as a ratio to pymoo NSGA-II's median over the same seeds (pop 100, 10 100 evaluations)")
    print("| problem | seeds | " + " | ".join(columns) + " | pymoo NSGA-II median HV |")
    print("|---|---|" + "---|" * len(columns) + "---|")
    wanted = a.problems.split(",")
    for name, problem, ref in constrained_problems():
        if name not in wanted:
            continue
        hv = HV(ref_point=ref)
        score = lambda F: hv(F) if len(F) else 0.0  # noqa: E731
        scores = {c: [] for c in columns}
        nsga2 = []
        sizes = {c: [] for c in columns}
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "front.csv")
            for seed in seeds:
                ridepop_run(a.ridepop, ["problem", name, "--algorithm", "mopso-cd", "--seed", str(seed),
                                        "--inertia", str(a.inertia), "--out", out])
                fronts = {columns[0]: read_front(out, 2), columns[1]: authors_mopso_cd(problem, seed, w=a.inertia)}
                if not a.no_pymoo_mopso:
                    fronts[columns[2]] = pymoo_mopso_cd(problem, seed)
                for c, front in fronts.items():
                    scores[c].append(score(front))
                    sizes[c].append(len(front))
                res = minimize(problem, NSGA2(pop_size=100), ("n_gen", 101), seed=seed, verbose=False)
                nsga2.append(score(res.F))
        sets = [(k, min(k + size, len(seeds))) for k in range(0, len(seeds), size)]
        if len(sets) > 1:
            sets.append((0, len(seeds)))
        for lo, hi in sets:
            theirs = statistics.median(nsga2[lo:hi])
            ratios = [statistics.median(scores[c][lo:hi]) / theirs for c in columns]
            cells = " | ".join(f"{r:.4f}" for r in ratios)
            print(f"| {name.upper()} | {seeds[lo]}–{seeds[hi - 1]} | {cells} | {theirs:.5f} |", flush=True)
        means = ", ".join(f"{c} {statistics.mean(sizes[c]):.1f}" for c in columns)
        print(f"{name.upper()}: mean front size over seeds {a.seeds}: {means}", flush=True)


if __name__ == "__main__":
    main()
