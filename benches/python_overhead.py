#!/usr/bin/env python3
"""The Python module's costs, side by side with the CLI on the same machine:
1. per-call overhead: `ridepop.evaluate` of 100 designs (10 s, class C, 80 km/h, CPU) against
   `ridepop bench --designs 100` (the evaluator alone, batch prebuilt), and the same pair at
   0.01 s simulated, where the call is almost all overhead (road, batch building, validation,
   conversion) and the difference is not lost in the run-to-run noise of a 10 s run;
2. pymoo NSGA-II 100 × 100 on `ridepop.pymoo.SuspensionProblem` against `ridepop optimize`
   (NSGA-II 100 × 100, the same problem), both on the CPU backend, five of each interleaved.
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
    def bench(duration):
        out = subprocess.run(
            [a.ridepop, "bench", "--designs", "100", "--repeat", "15", "--duration", str(duration)],
            check=True, capture_output=True, text=True,
        ).stdout
        return float(next(csv.DictReader(out.splitlines()))["wall_s"])

    rust, rust_tiny = bench(10.0), bench(0.01)
    print("| what | s |")
    print("|---|---|")
    print(f"| ridepop.evaluate, 100 designs × 10 s | {py:.4f} |")
    print(f"| ridepop bench --designs 100 (evaluator alone) | {rust:.4f} |")
    print(f"| difference | {py - rust:.4f} |")
    print(f"| ridepop.evaluate, 100 designs × 0.01 s | {tiny:.5f} |")
    print(f"| ridepop bench --designs 100 --duration 0.01 (evaluator alone) | {rust_tiny:.5f} |")
    print(f"| per-call overhead (difference at 0.01 s) | {tiny - rust_tiny:.5f} |")

    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize

    from ridepop.pymoo import SuspensionProblem

    # Interleaved, five of each, medians: one run of either varies by about ±10 % here.
    pymoo_times, cli_times = [], []
    for _ in range(5):
        t = time.perf_counter()
        minimize(SuspensionProblem(backend="cpu"), NSGA2(pop_size=100), ("n_gen", 101), seed=1, verbose=False)
        pymoo_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        subprocess.run([a.ridepop, "optimize", "--backend", "cpu", "--quiet"], check=True, capture_output=True)
        cli_times.append(time.perf_counter() - t)
    pymoo_s, cli_s = statistics.median(pymoo_times), statistics.median(cli_times)
    print(f"| pymoo NSGA-II 100 × 100 on SuspensionProblem (median of 5) | {pymoo_s:.2f} |")
    print(f"| ridepop optimize, NSGA-II 100 × 100 (median of 5) | {cli_s:.2f} |")
    print(f"| ratio | {pymoo_s / cli_s:.2f} |")


if __name__ == "__main__":
    main()
