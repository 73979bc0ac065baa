#!/usr/bin/env python3
"""The Python module's costs, side by side with the CLI on the same machine:
1. per-call overhead: `ridepop.evaluate` of 100 designs (10 s, class C, 80 km/h, CPU) against
   `ridepop bench --designs 100` (the evaluator alone) and against 100 designs of 0.01 s
   (where the call is all overhead: batch building, validation, conversion);
2. pymoo NSGA-II 100 × 100 on `ridepop.pymoo.SuspensionProblem` against `ridepop optimize`
   (NSGA-II 100 × 100, the same problem), both on the CPU backend.
Usage: python3 benches/python_overhead.py [--ridepop target/release/ridepop]"""

import argparse
import csv
import statistics
import subprocess
import time

import numpy as np

import ridepop


def median_time(f, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ridepop", default="target/release/ridepop")
    a = ap.parse_args()
    rng = np.random.default_rng(7)
    paper = ridepop.paper_problem()
    designs = {v: rng.uniform(lo, hi, 100) for v, lo, hi in zip(paper["variables"], paper["lower"], paper["upper"])}
    ridepop.evaluate(designs, backend="cpu")  # warm-up
    py = median_time(lambda: ridepop.evaluate(designs, backend="cpu"), 15)
    tiny = median_time(lambda: ridepop.evaluate(designs, backend="cpu", duration=0.01), 15)
    out = subprocess.run([a.ridepop, "bench", "--designs", "100", "--repeat", "15"], check=True, capture_output=True, text=True).stdout
    rust = float(next(csv.DictReader(out.splitlines()))["wall_s"])
    print("| what | s |")
    print("|---|---|")
    print(f"| ridepop.evaluate, 100 designs × 10 s | {py:.4f} |")
    print(f"| ridepop bench --designs 100 (evaluator alone) | {rust:.4f} |")
    print(f"| difference | {py - rust:.4f} |")
    print(f"| ridepop.evaluate, 100 designs × 0.01 s (overhead alone) | {tiny:.4f} |")

    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize

    from ridepop.pymoo import SuspensionProblem

    t = time.perf_counter()
    minimize(SuspensionProblem(backend="cpu"), NSGA2(pop_size=100), ("n_gen", 101), seed=1, verbose=False)
    pymoo_s = time.perf_counter() - t
    t = time.perf_counter()
    subprocess.run([a.ridepop, "optimize", "--backend", "cpu", "--quiet"], check=True, capture_output=True)
    cli_s = time.perf_counter() - t
    print(f"| pymoo NSGA-II 100 × 100 on SuspensionProblem | {pymoo_s:.2f} |")
    print(f"| ridepop optimize (NSGA-II 100 × 100) | {cli_s:.2f} |")
    print(f"| ratio | {pymoo_s / cli_s:.2f} |")


if __name__ == "__main__":
    main()
