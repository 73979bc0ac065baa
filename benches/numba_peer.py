#!/usr/bin/env python3
"""The peer benchmark of issue 9: the same work as `ridepop evaluate --backend cpu`, written as
the straightforward per-design loop a numba user would write (parallel over designs with
`prange`, preallocated arrays, the same model, RK4 convention, road interpolation, ISO 2631-1
W_k biquads and all twelve running reductions), run side by side with ridepop on the same
designs and road in one script. Prints both rates, the ratio, and the largest disagreement
in the metrics (the check that both did the same work).

Usage: python3 benches/numba_peer.py [--ridepop target/release/ridepop] [--designs 1024]
       [--duration 10] [--repeat 5] [--precision f64|f32]
Needs numpy and numba (`pip install numba`)."""

import argparse
import csv
import math
import os
import statistics
import subprocess
import tempfile
import time

import host
import numba
import numpy as np

# SPEC §1's parameters, in ridepop's storage order (model::PARAM_NAMES, PAPER_VALUES).
NAMES = ["m_us", "m_s", "m_f", "m_c", "m_tp", "m_lt", "m_ut", "m_h", "k_t", "k_tnl", "k_s", "k_snl",
         "c_s", "k_f", "c_f", "k_c", "c_c", "k_tp", "c_tp", "k_lt", "c_lt", "k_ut", "c_ut", "k_h", "c_h"]
PAPER = [40.0, 290.0, 15.0, 1.0, 12.78, 8.62, 28.49, 5.31, 190000.0, 285000.0, 23500.0, 2.35e6,
         700.0, 31000.0, 830.0, 18000.0, 200.0, 90000.0, 2064.0, 162800.0, 4585.0, 183000.0,
         4750.0, 310000.0, 400.0]
# SPEC §6's design variables and bounds.
VARIABLES = {"k_s": (11750.0, 35250.0), "c_s": (350.0, 1050.0), "k_c": (2500.0, 20000.0), "c_c": (131.59, 1649.03)}
MASS = [0, 1, 2, 3, 4, 5, 6, 7]
STIFF = [8, 10, 13, 15, 17, 19, 21, 23]
DAMP = [-1, 12, 14, 16, 18, 20, 22, 24]


def wk_biquads(fs):
    """W_k (SPEC §4) as four bilinear-transform biquads (b0, b1, b2, a1, a2), as ridepop's
    weighting.rs computes them."""
    w = lambda f: 2 * math.pi * f
    w1, w2, w3, w4, w5, w6 = w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35)
    q4, q5, q6 = 0.63, 0.91, 0.91
    sections = [
        ([1.0, 0.0, 0.0], [1.0, math.sqrt(2) * w1, w1 * w1]),
        ([0.0, 0.0, w2 * w2], [1.0, math.sqrt(2) * w2, w2 * w2]),
        ([0.0, 1.0 / w3, 1.0], [1.0 / (w4 * w4), 1.0 / (q4 * w4), 1.0]),
        ([1.0, w5 / q5, w5 * w5], [1.0, w6 / q6, w6 * w6]),
    ]
    k = 2 * fs
    out = []
    for b, a in sections:
        poly = lambda c: [c[0] * k * k + c[1] * k + c[2], 2 * (c[2] - c[0] * k * k), c[0] * k * k - c[1] * k + c[2]]
        nb, na = poly(b), poly(a)
        out.append([nb[0] / na[0], nb[1] / na[0], nb[2] / na[0], na[1] / na[0], na[2] / na[0]])
    return np.array(out)


@numba.njit(inline="always")
def accel(p, pos, vel, road, out):
    d_t = pos[0] - road
    d_s = pos[1]
    f_tyre = -p[8] * d_t + p[9] * d_t * d_t
    f_susp = p[10] * d_s + p[12] * (vel[1] - vel[0]) + p[11] * d_s * d_s * d_s
    f2 = p[13] * pos[2] + p[14] * (vel[2] - vel[1])
    f3 = p[15] * pos[3] + p[16] * (vel[3] - vel[2])
    f4 = p[17] * pos[4] + p[18] * (vel[4] - vel[3])
    f5 = p[19] * pos[5] + p[20] * (vel[5] - vel[4])
    f6 = p[21] * pos[6] + p[22] * (vel[6] - vel[5])
    f7 = p[23] * pos[7] + p[24] * (vel[7] - vel[6])
    out[0] = (f_tyre + f_susp) / p[0]
    out[1] = (-f_susp + f2) / p[1]
    out[2] = (-f2 + f3) / p[2]
    out[3] = (-f3 + f4) / p[3]
    out[4] = (-f4 + f5) / p[4]
    out[5] = (-f5 + f6) / p[5]
    out[6] = (-f6 + f7) / p[6]
    out[7] = -f7 / p[7]


@numba.njit(inline="always")
def road_at(z, g):
    last = z.shape[0] - 1
    g = min(max(g, 0.0), float(last))
    i = min(int(g), last - 1)
    return z[i] + (g - i) * (z[i + 1] - z[i])


@numba.njit(inline="always")
def wk(sos, st, x):
    y = x
    for s in range(4):
        out = sos[s, 0] * y + st[s, 0]
        st[s, 0] = sos[s, 1] * y - sos[s, 3] * out + st[s, 1]
        st[s, 1] = sos[s, 2] * y - sos[s, 4] * out
        y = out
    return y


@numba.njit(parallel=True)
def run_all(P, z, adv, k, steps, sos):
    # k = (dt, dt/2, dt/6, 2) in the loop's precision, so f32 arithmetic stays f32.
    dt, h, sixth, two = k[0], k[1], k[2], k[3]
    n = P.shape[0]
    red = np.zeros((n, 12))
    for d in numba.prange(n):
        p = P[d]
        pos = np.zeros(8, dtype=P.dtype)
        vel = np.zeros(8, dtype=P.dtype)
        pos[0] = road_at(z, 0.0)
        k1 = np.zeros(8, dtype=P.dtype)
        k2 = np.zeros(8, dtype=P.dtype)
        k3 = np.zeros(8, dtype=P.dtype)
        k4 = np.zeros(8, dtype=P.dtype)
        q1 = np.zeros(8, dtype=P.dtype)
        q2 = np.zeros(8, dtype=P.dtype)
        q3 = np.zeros(8, dtype=P.dtype)
        q4 = np.zeros(8, dtype=P.dtype)
        sp = np.zeros(8, dtype=P.dtype)
        sv = np.zeros(8, dtype=P.dtype)
        head = np.zeros((4, 2), dtype=P.dtype)
        sprung = np.zeros((4, 2), dtype=P.dtype)
        r = np.zeros(12)
        for s in range(steps):
            z0 = road_at(z, (2 * s) * adv)
            zh = road_at(z, (2 * s + 1) * adv)
            z1 = road_at(z, (2 * s + 2) * adv)
            accel(p, pos, vel, z0, k1)
            q1[0] = vel[0]
            for i in range(1, 8):
                q1[i] = vel[i] - vel[i - 1]
            a_wh = wk(sos, head, k1[7])
            a_ws = wk(sos, sprung, k1[1])
            susp = pos[1]
            tyre = pos[0] - z0
            r[0] += a_wh * a_wh
            r[1] += a_wh * a_wh * a_wh * a_wh
            r[2] += k1[7] * k1[7]
            r[3] += k1[6] * k1[6]
            r[4] += k1[3] * k1[3]
            r[5] += susp * susp
            r[6] += tyre * tyre
            r[7] += a_ws * a_ws
            r[8] = max(r[8], abs(a_wh))
            r[9] = max(r[9], abs(k1[3]))
            r[10] = max(r[10], abs(susp))
            r[11] = max(r[11], abs(tyre))
            for i in range(8):
                sp[i] = pos[i] + h * q1[i]
                sv[i] = vel[i] + h * k1[i]
            accel(p, sp, sv, zh, k2)
            q2[0] = sv[0]
            for i in range(1, 8):
                q2[i] = sv[i] - sv[i - 1]
            for i in range(8):
                sp[i] = pos[i] + h * q2[i]
                sv[i] = vel[i] + h * k2[i]
            accel(p, sp, sv, zh, k3)
            q3[0] = sv[0]
            for i in range(1, 8):
                q3[i] = sv[i] - sv[i - 1]
            for i in range(8):
                sp[i] = pos[i] + dt * q3[i]
                sv[i] = vel[i] + dt * k3[i]
            accel(p, sp, sv, z1, k4)
            q4[0] = sv[0]
            for i in range(1, 8):
                q4[i] = sv[i] - sv[i - 1]
            for i in range(8):
                pos[i] += sixth * (q1[i] + two * q2[i] + two * q3[i] + q4[i])
                vel[i] += sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i])
        red[d] = r
    return red


def metrics(red, steps, dt):
    """a_wh, vdv_h, rms_susp and max_susp (SPEC §5) from the reductions."""
    return {
        "a_wh": np.sqrt(red[:, 0] / steps),
        "vdv_h": (red[:, 1] * dt) ** 0.25,
        "rms_susp": np.sqrt(red[:, 5] / steps),
        "max_susp": red[:, 10],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ridepop", default="target/release/ridepop")
    ap.add_argument("--designs", type=int, default=1024)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--precision", default="f64", choices=["f64", "f32"])
    a = ap.parse_args()
    dt, speed, dx = 5e-4, 80.0, 0.005
    steps = int(round(a.duration / dt))
    rng = np.random.default_rng(2026)
    P = np.tile(np.array(PAPER), (a.designs, 1))
    for name, (lo, hi) in VARIABLES.items():
        P[:, NAMES.index(name)] = rng.uniform(lo, hi, a.designs)
    # A class C-like random road (sum of sines), long enough for the run; both tools read it.
    length = speed / 3.6 * a.duration + 10.0
    x = np.arange(0.0, length, dx)
    freqs = np.linspace(0.011, 2.83, 300)
    z = sum(np.sqrt(2 * 256e-6 * (0.1 / f) ** 2 * (freqs[1] - freqs[0])) * np.cos(2 * np.pi * f * x + ph)
            for f, ph in zip(freqs, rng.uniform(0, 2 * np.pi, freqs.size)))
    z -= z[0]
    with tempfile.TemporaryDirectory() as tmp:
        road_csv, designs_csv, out_csv = (os.path.join(tmp, f) for f in ("road.csv", "d.csv", "r.csv"))
        with open(road_csv, "w") as f:
            f.write("x,z\n" + "".join(f"{float(xi)!r},{float(zi)!r}\n" for xi, zi in zip(x, z)))
        with open(designs_csv, "w") as f:
            f.write(",".join(NAMES) + "\n" + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in P))
        cmd = [a.ridepop, "evaluate", "--designs", designs_csv, "--road-file", road_csv, "--speed", str(speed),
               "--duration", str(a.duration), "--dt", str(dt), "--backend", "cpu", "--quiet", "--out", out_csv]
        if a.precision == "f32":
            cmd += ["--precision", "f32"]
        # The numba loop, in the precision asked (its reductions stay f64, as ridepop's do).
        dtype = np.float64 if a.precision == "f64" else np.float32
        Pn, zn, sos = P.astype(dtype), z.astype(dtype), wk_biquads(1 / dt).astype(dtype)
        adv = speed / 3.6 * dt / (2 * dx)
        k = np.array([dt, dt / 2, dt / 6, 2.0], dtype=dtype)
        run_all(Pn[:16], zn, adv, k, 20, sos)  # compile outside the timing
        numba_t, ridepop_t = [], []
        for _ in range(a.repeat):  # interleaved, medians
            t = time.perf_counter()
            red = run_all(Pn, zn, adv, k, steps, sos)
            numba_t.append(time.perf_counter() - t)
            t = time.perf_counter()
            subprocess.run(cmd, check=True)
            ridepop_t.append(time.perf_counter() - t)
        with open(out_csv) as f:
            rows = list(csv.DictReader(f))
    ours = metrics(red, steps, dt)
    worst = max(
        max(abs(float(row[k]) - ours[k][i]) / max(abs(float(row[k])), 1e-300) for i, row in enumerate(rows))
        for k in ours
    )
    nt, rt = statistics.median(numba_t), statistics.median(ridepop_t)
    print(f"{a.designs} designs × {a.duration} s at dt {dt} (class C-like road, {speed} km/h), {a.precision}, "
          f"{numba.config.NUMBA_NUM_THREADS} numba threads, medians of {a.repeat}")
    print(f"host: {host.describe()}")
    print("| what | s | designs/s |")
    print("|---|---|---|")
    print(f"| numba loop (parallel prange, {a.precision}) | {nt:.3f} | {a.designs / nt:.0f} |")
    print(f"| `ridepop evaluate --backend cpu` ({a.precision}, whole process) | {rt:.3f} | {a.designs / rt:.0f} |")
    print(f"| ratio (ridepop / numba designs/s) | {nt / rt:.2f}× | |")
    print(f"largest relative difference in a_wh, vdv_h, rms_susp, max_susp: {worst:.2e}")


if __name__ == "__main__":
    main()
