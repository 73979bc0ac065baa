#!/usr/bin/env python3
"""NSGA-II, NSGA-III and MOPSO-CD on the paper's suspension problem (SPEC §6), side by side.

Runs `ridepop optimize` once per algorithm at the paper's budget (pop 100 x 100 generations,
class C at 80 km/h, the CPU backend), keeps each front CSV and figure, and scores the fronts
with one common reference: the seven objectives are normalised by the ideal and nadir of the
union of the three fronts, and the hypervolume is estimated by Monte Carlo in [0, 1.1]^7 with
its standard error (the same samples for every front).

Usage: python3 benches/suspension_fronts.py [--ridepop target/release/ridepop]
       [--samples 2000000] [--seed 1] [--out-dir docs/figures]
Needs numpy.
"""

import argparse
import csv
import os
import subprocess
import time

import numpy as np

OBJECTIVES = ["vdv_h", "a_wh", "cf", "ar_h", "ar_ut", "rms_susp", "rms_tyre"]
ALGORITHMS = [("nsga2", "NSGA-II"), ("nsga3", "NSGA-III"), ("mopso-cd", "MOPSO-CD")]


def run(exe, alg, seed, out_dir):
    front = os.path.join(out_dir, f"front-{alg}.csv")
    plot = os.path.join(out_dir, f"front-{alg}.png")
    t = time.perf_counter()
    subprocess.run(
        [exe, "optimize", "--backend", "cpu", "--algorithm", alg, "--seed", str(seed),
         "--out", front, "--plot", plot, "--quiet"],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t
    with open(front) as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[k]) for k in OBJECTIVES] for r in rows]), wall, front, plot


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ridepop", default="target/release/ridepop")
    ap.add_argument("--samples", type=int, default=2_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out-dir", default="docs/figures")
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    fronts = {}
    for alg, label in ALGORITHMS:
        fronts[alg] = run(a.ridepop, alg, a.seed, a.out_dir)
        print(f"{label}: {len(fronts[alg][0])} members in {fronts[alg][1]:.2f} s -> {fronts[alg][2]}, {fronts[alg][3]}", flush=True)
    union = np.vstack([f[0] for f in fronts.values()])
    ideal, nadir = union.min(axis=0), union.max(axis=0)
    span = np.where(nadir > ideal, nadir - ideal, 1.0)
    ref = 1.1
    rng = np.random.default_rng(a.seed)
    hits = {alg: 0 for alg in fronts}
    done = 0
    chunk = 20_000
    while done < a.samples:
        n = min(chunk, a.samples - done)
        s = rng.random((n, len(OBJECTIVES))) * ref
        for alg, (F, *_rest) in fronts.items():
            z = (F - ideal) / span
            dominated = np.zeros(n, dtype=bool)
            for p in z:
                dominated |= np.all(p <= s, axis=1)
            hits[alg] += int(dominated.sum())
        done += n
    box = ref ** len(OBJECTIVES)
    print(f"\nHypervolume in the normalised space (ideal..nadir of the union -> 0..1, reference {ref} on every axis), "
          f"Monte Carlo with {a.samples} samples, seed {a.seed}")
    print("| algorithm | front | wall s | hypervolume | ± SE | " + " | ".join(f"best {k}" for k in OBJECTIVES) + " |")
    print("|---" * (5 + len(OBJECTIVES)) + "|")
    for alg, label in ALGORITHMS:
        F, wall, *_ = fronts[alg]
        p = hits[alg] / a.samples
        hv, se = p * box, box * np.sqrt(p * (1 - p) / a.samples)
        best = " | ".join(f"{v:.5g}" for v in F.min(axis=0))
        print(f"| {label} | {len(F)} | {wall:.2f} | {hv:.5f} | {se:.5f} | {best} |")


if __name__ == "__main__":
    main()
