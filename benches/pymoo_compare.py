#!/usr/bin/env python3
"""ridepop's optimisers side by side with pymoo's, in one run on one machine.

Sections (run all, or name some):
  zdt1      NSGA-II on ZDT1, pop 1 000 / 4 000 / 16 000 x 10 generations: wall time, RSS
  survival  NSGA-II survival (sort + crowding + truncation to half) of random candidates
  nsga3     NSGA-III IGD and time on DTLZ1/DTLZ2 at the issue's settings, several seeds
  nsga3-scale  NSGA-III at pop 10 000 on DTLZ2 with 7 objectives (8 008 two-layer directions)
  mopso     MOPSO-CD median hypervolume against pymoo NSGA-II's on CONSTR/TNK/BNH/SRN

Usage: python3 benches/pymoo_compare.py [--ridepop target/release/ridepop] [--seeds 1-11]
       [--quick] [--set-size K] [--problems tnk,dtlz1,...] [--clip C,...] [--igd-csv FILE] [section ...]
Needs: pip install pymoo (numpy comes with it). Build ridepop first: cargo build --release.
Both sides' fronts are scored with pymoo's own IGD/HV indicators against the same reference
sets, so the numbers compare like for like. Ratios are ridepop / pymoo.
"""

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time

import host
import numpy as np


def ridepop_run(exe, args):
    """Runs ridepop; returns (wall seconds, peak RSS in MB). The RSS comes from GNU time
    when it is installed (a fork of this Python would otherwise count its own pages)."""
    with tempfile.NamedTemporaryFile("r") as rss_file:
        wrap = ["/usr/bin/time", "-f", "%M", "-o", rss_file.name] if os.path.exists("/usr/bin/time") else []
        t = time.perf_counter()
        subprocess.run(wrap + [exe] + args + ["--quiet"], check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t
        text = rss_file.read().strip()
    return wall, (float(text.splitlines()[-1]) / 1024.0 if text else float("nan"))


def read_front(path, m):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[f"f{k + 1}"]) for k in range(m)] for r in rows]).reshape(-1, m)


def section_zdt1(exe, quick):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    print("\n## NSGA-II on ZDT1, 10 generations (wall s; ridepop = whole process)")
    print("| pop | ridepop s | ridepop RSS MB | pymoo s | pymoo / ridepop |")
    print("|---|---|---|---|---|")
    pops = [1000, 4000] if quick else [1000, 4000, 16000]
    for pop in pops:
        wall, rss = ridepop_run(
            exe, ["problem", "zdt1", "--algorithm", "nsga2", "--pop", str(pop), "--generations", "10"]
        )
        t = time.perf_counter()
        # n_gen counts the initial population in pymoo: 11 gives ridepop's 10 offspring
        # generations after it, the same number of evaluations.
        minimize(get_problem("zdt1"), NSGA2(pop_size=pop), ("n_gen", 11), seed=1, verbose=False)
        py = time.perf_counter() - t
        print(f"| {pop} | {wall:.3f} | {rss:.0f} | {py:.2f} | {py / wall:.0f}x |", flush=True)


def section_survival(exe, quick):
    from pymoo.algorithms.moo.nsga2 import RankAndCrowding
    from pymoo.core.population import Population
    from pymoo.core.problem import Problem

    sizes = [10000, 40000] if quick else [10000, 40000, 160000]
    out = subprocess.run(
        [exe, "bench", "--survival", ",".join(map(str, sizes)), "--objectives", "7", "--repeat", "3"],
        check=True, capture_output=True, text=True,
    ).stdout
    ours = {int(r["candidates"]): float(r["wall_s"]) for r in csv.DictReader(out.splitlines())}
    print("\n## NSGA-II survival of N random candidates, 7 objectives, to N/2 (s)")
    print("| candidates | ridepop s | pymoo s | pymoo / ridepop |")
    print("|---|---|---|---|")
    for n in sizes:
        if n > 40000:
            print(f"| {n} | {ours[n]:.4f} | not run (quadratic) | |", flush=True)
            continue
        rng = np.random.default_rng(7)
        F = rng.random((n, 7))
        pop = Population.new("F", F, "CV", np.zeros((n, 1)), "G", np.zeros((n, 0)), "H", np.zeros((n, 0)))
        t = time.perf_counter()
        RankAndCrowding().do(Problem(n_var=1, n_obj=7), pop, n_survive=n // 2)
        py = time.perf_counter() - t
        print(f"| {n} | {ours[n]:.4f} | {py:.3f} | {py / ours[n]:.0f}x |", flush=True)


NSGA3_CASES = [
    # problem, M, pop, generations, partitions (the settings, as in Deb & Jain 2014)
    ("dtlz1", 3, 92, 400, 12),
    ("dtlz2", 3, 92, 250, 12),
    ("dtlz2", 5, 212, 350, 6),
    ("dtlz2", 7, 212, 500, 4),
]


def section_nsga3(exe, seeds, quick, only=None, igd_csv=None):
    from pymoo.algorithms.moo.nsga3 import NSGA3
    from pymoo.indicators.igd import IGD
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem
    from pymoo.util.ref_dirs import get_reference_directions
    from scipy.stats import mannwhitneyu  # pymoo installs scipy

    print("\n## NSGA-III: median IGD over seeds against pymoo's Pareto front at the same directions")
    print("| problem | M | pop × gen | P | ridepop IGD | pymoo IGD | ridepop better on | rank-sum p | ridepop s | pymoo s | pymoo / ridepop time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    cases = NSGA3_CASES[:2] if quick else NSGA3_CASES
    per_seed = []
    for name, m, pop, gens, parts in cases:
        if only and name not in only and f"{name}:{m}" not in only:
            continue
        ref = get_reference_directions("das-dennis", m, n_partitions=parts)
        # pymoo's defaults have 7 (DTLZ1) and 10 (DTLZ2) variables whatever M is; Deb & Jain's
        # settings, and ridepop's, are M + 4 and M + 9.
        problem = get_problem(name, n_var=m + (4 if name == "dtlz1" else 9), n_obj=m)
        indicator = IGD(problem.pareto_front(ref))
        ours, theirs, t_ours, t_theirs = [], [], [], []
        with tempfile.TemporaryDirectory() as d:
            for seed in seeds:
                out = os.path.join(d, "front.csv")
                wall, _ = ridepop_run(exe, [
                    "problem", name, "--objectives", str(m), "--algorithm", "nsga3",
                    "--pop", str(pop), "--generations", str(gens), "--partitions", str(parts),
                    "--seed", str(seed), "--out", out,
                ])
                ours.append(indicator(read_front(out, m)))
                t_ours.append(wall)
                t = time.perf_counter()
                # n_gen counts the initial population in pymoo: gens + 1 gives the same
                # number of offspring generations as ridepop's --generations.
                res = minimize(problem, NSGA3(ref_dirs=ref, pop_size=pop), ("n_gen", gens + 1), seed=seed, verbose=False)
                t_theirs.append(time.perf_counter() - t)
                theirs.append(indicator(res.F))
                per_seed.append((name, m, seed, ours[-1], theirs[-1]))
        mo, mt = statistics.median(ours), statistics.median(theirs)
        to, tt = statistics.median(t_ours), statistics.median(t_theirs)
        # How often each side wins, and whether the IGD samples differ at all (two-sided
        # Mann–Whitney U): a median gap with a large p is seed noise, not a difference
        # between the algorithms.
        wins = sum(a < b for a, b in zip(ours, theirs))
        p = mannwhitneyu(ours, theirs).pvalue
        print(f"| {name.upper()} | {m} | {pop} × {gens} | {parts} | {mo:.5f} | {mt:.5f} | {wins}/{len(seeds)} | {p:.2f} | {to:.3f} | {tt:.2f} | {tt / to:.0f}x |", flush=True)
    if igd_csv:
        with open(igd_csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["problem", "objectives", "seed", "ridepop_igd", "pymoo_igd"])
            w.writerows(per_seed)


def constrained_problems():
    """CONSTR, TNK, BNH, SRN as ridepop defines them (src/problems/mod.rs), for pymoo."""
    from pymoo.core.problem import ElementwiseProblem

    def make(name, xl, xu, f, g, ref):
        class P(ElementwiseProblem):
            def __init__(self):
                super().__init__(n_var=2, n_obj=2, n_ieq_constr=2, xl=np.array(xl), xu=np.array(xu))

            def _evaluate(self, x, out, *args, **kwargs):
                out["F"] = f(x)
                out["G"] = g(x)

        P.__name__ = name
        return name, P(), np.array(ref)

    return [
        make("constr", [0.1, 0.0], [1.0, 5.0],
             lambda x: [x[0], (1 + x[1]) / x[0]],
             lambda x: [6 - (9 * x[0] + x[1]), 1 - (9 * x[0] - x[1])], [1.1, 10.0]),
        make("tnk", [0.0, 0.0], [np.pi, np.pi],
             lambda x: [x[0], x[1]],
             lambda x: [-(x[0] ** 2 + x[1] ** 2 - 1 - 0.1 * np.cos(16 * np.arctan2(x[0], x[1]))),
                        (x[0] - 0.5) ** 2 + (x[1] - 0.5) ** 2 - 0.5], [1.2, 1.2]),
        make("bnh", [0.0, 0.0], [5.0, 3.0],
             lambda x: [4 * x[0] ** 2 + 4 * x[1] ** 2, (x[0] - 5) ** 2 + (x[1] - 5) ** 2],
             lambda x: [(x[0] - 5) ** 2 + x[1] ** 2 - 25, 7.7 - ((x[0] - 8) ** 2 + (x[1] + 3) ** 2)],
             [150.0, 55.0]),
        make("srn", [-20.0, -20.0], [20.0, 20.0],
             lambda x: [2 + (x[0] - 2) ** 2 + (x[1] - 1) ** 2, 9 * x[0] - (x[1] - 1) ** 2],
             lambda x: [x[0] ** 2 + x[1] ** 2 - 225, x[0] - 3 * x[1] + 10], [250.0, 20.0]),
    ]


def section_mopso(exe, seeds, set_size=None, only=None, clip=()):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.indicators.hv import HV
    from pymoo.optimize import minimize

    print("\n## MOPSO-CD (pop 100, archive 100, 100 iterations) against pymoo NSGA-II (pop 100, 100 offspring generations): median hypervolume")
    print("| problem | seeds | ridepop MOPSO-CD | ridepop NSGA-II | pymoo NSGA-II | MOPSO-CD / pymoo | NSGA-II / pymoo |")
    print("|---|---|---|---|---|---|---|")
    size = set_size or len(seeds)
    for name, problem, ref in constrained_problems():
        if only and name not in only:
            continue
        hv = HV(ref_point=ref)
        scores = {"mopso-cd": [], "nsga2": []}
        theirs = []
        # Per clip level c: both sides' hypervolumes with every objective raised to at least c,
        # which leaves out the ends of the front where an objective is below c.
        clipped = {c: ([], []) for c in clip}
        with tempfile.TemporaryDirectory() as d:
            for seed in seeds:
                for alg in scores:
                    out = os.path.join(d, "front.csv")
                    ridepop_run(exe, ["problem", name, "--algorithm", alg, "--seed", str(seed), "--out", out])
                    front = read_front(out, 2)
                    scores[alg].append(hv(front) if len(front) else 0.0)
                    if alg == "mopso-cd":
                        for c in clip:
                            clipped[c][0].append(hv(np.maximum(front, c)) if len(front) else 0.0)
                # 101: the initial population and 100 offspring generations, the 10 100
                # evaluations that ridepop's initial swarm and 100 iterations spend.
                res = minimize(problem, NSGA2(pop_size=100), ("n_gen", 101), seed=seed, verbose=False)
                theirs.append(hv(res.F) if res.F is not None else 0.0)
                for c in clip:
                    clipped[c][1].append(hv(np.maximum(res.F, c)) if res.F is not None else 0.0)
        # One row per consecutive set of `size` seeds (the target holds for any seed set),
        # then one over all of them when there are several sets.
        sets = [(k, min(k + size, len(seeds))) for k in range(0, len(seeds), size)]
        if len(sets) > 1:
            sets.append((0, len(seeds)))
        for a, b in sets:
            mo, mn, mt = (statistics.median(v[a:b]) for v in (scores["mopso-cd"], scores["nsga2"], theirs))
            label = f"{seeds[a]}–{seeds[b - 1]}"
            print(f"| {name.upper()} | {label} | {mo:.5f} | {mn:.5f} | {mt:.5f} | {mo / mt:.4f} | {mn / mt:.4f} |", flush=True)
        for c, (mine, pymoo) in clipped.items():
            ratio = statistics.median(mine) / statistics.median(pymoo)
            print(f"{name.upper()}, objectives clipped up to {c}: MOPSO-CD / pymoo NSGA-II median hypervolume {ratio:.4f} "
                  f"(seeds {seeds[0]}–{seeds[-1]})", flush=True)


def section_nsga3_scale(exe, seeds):
    """NSGA-III where the association matters: pop 10 000, 7 objectives, the two-layer
    directions (9, 8) that ridepop picks for that population, 2 generations, both sides."""
    from pymoo.algorithms.moo.nsga3 import NSGA3
    from pymoo.indicators.igd import IGD
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem
    from pymoo.util.ref_dirs import get_reference_directions

    m, pop, gens = 7, 10_000, 2
    # Deb & Jain's two layers: the inner one shrunk halfway towards the centre, as ridepop's.
    ref = np.concatenate([get_reference_directions("das-dennis", m, n_partitions=9),
                          0.5 * get_reference_directions("das-dennis", m, n_partitions=8) + 0.5 / m])
    problem = get_problem("dtlz2", n_var=m + 9, n_obj=m)
    indicator = IGD(problem.pareto_front(ref))
    print(f"\n## NSGA-III at scale: DTLZ2, M = {m}, pop {pop} × {gens} generations, {len(ref)} directions (partitions 9,8)")
    print("| seed | ridepop s | pymoo s | pymoo / ridepop time | ridepop IGD | pymoo IGD |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for seed in seeds:
            out = os.path.join(d, "front.csv")
            wall, _ = ridepop_run(exe, [
                "problem", "dtlz2", "--objectives", str(m), "--algorithm", "nsga3", "--pop", str(pop),
                "--generations", str(gens), "--partitions", "9,8", "--seed", str(seed), "--out", out,
            ])
            t = time.perf_counter()
            res = minimize(problem, NSGA3(ref_dirs=ref, pop_size=pop), ("n_gen", gens + 1), seed=seed, verbose=False)
            theirs = time.perf_counter() - t
            print(f"| {seed} | {wall:.2f} | {theirs:.1f} | {theirs / wall:.0f}x | {indicator(read_front(out, m)):.5f} | {indicator(res.F):.5f} |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ridepop", default="target/release/ridepop")
    ap.add_argument("--seeds", default="1-11", help="seed range a-b (inclusive) or a comma list")
    ap.add_argument("--quick", action="store_true", help="skip the largest cases")
    ap.add_argument("--set-size", type=int, help="mopso: also report medians over consecutive sets of this many seeds")
    ap.add_argument("--problems", help="mopso, nsga3: only these problems (comma list of constr, tnk, bnh, srn; dtlz1, dtlz2, "
                    "or dtlz2:M for one number of objectives)")
    ap.add_argument("--clip", help="mopso: also score both fronts with every objective raised to at least each of these "
                    "values (comma list), to see how much of a gap lies at the ends of the front")
    ap.add_argument("--igd-csv", help="nsga3: also write every seed's IGD on both sides to this CSV")
    ap.add_argument("sections", nargs="*", default=["zdt1", "survival", "nsga3", "mopso"])
    a = ap.parse_args()
    if "-" in a.seeds:
        lo, hi = map(int, a.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(s) for s in a.seeds.split(",")]
    import pymoo

    print(f"pymoo {pymoo.__version__}, numpy {np.__version__}, {os.cpu_count()} cores, seeds {a.seeds}")
    print(f"host: {host.describe()}")
    only = set(a.problems.split(",")) if a.problems else None
    for s in a.sections:
        if s == "zdt1":
            section_zdt1(a.ridepop, a.quick)
        elif s == "survival":
            section_survival(a.ridepop, a.quick)
        elif s == "nsga3":
            section_nsga3(a.ridepop, seeds, a.quick, only, a.igd_csv)
        elif s == "mopso":
            section_mopso(a.ridepop, seeds, a.set_size, only,
                          [float(c) for c in a.clip.split(",")] if a.clip else [])
        elif s == "nsga3-scale":
            section_nsga3_scale(a.ridepop, seeds)
        else:
            sys.exit(f"unknown section `{s}`: expected zdt1, survival, nsga3, nsga3-scale or mopso")


if __name__ == "__main__":
    main()
