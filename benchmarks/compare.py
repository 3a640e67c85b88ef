"""W1 (issue 6) through smpc_rs beside the same workload written in NumPy, numba and
plain Python; checks that they agree, prints ns per closed-loop step, and writes
benchmarks/RESULTS.md.

    python benchmarks/compare.py [--runs 20000] [--reps 3] [--py-runs 40]

W1: ship example, ts = 0.1, nominal T, K, alpha in the controller; each run draws the
true plant T(1+0.05a), K(1+0.05b), alpha(1+0.05c), a, b, c ~ U(-1, 1); lam = [-0.5],
gamma = sigma = 0.5, weight = 0, no bounds, x0 = [-0.05, 0]; y_d(k) = 0.1 sin(2 pi k ts / 60);
d(k) = 0.05 + 0.01 n(k); 2000 steps; 20,000 runs; all metrics (transient = steps // 2).

numba is a benchmark-only dependency: without it those rows are skipped with a message.
Times are medians of --reps repetitions (compilation and first calls excluded).
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import smpc_rs as sr

try:
    import numba
except ImportError:  # benchmark-only dependency
    numba = None

TS, STEPS = 0.1, 2000
T0, K0, ALPHA0 = 114.64, 0.063, 30.0
LAM, GAMMA, SIGMA = -0.5, 0.5, 0.5
X0 = (-0.05, 0.0)
D_MEAN, D_STD = 0.05, 0.01
REL = 0.05
TRANSIENT = STEPS // 2
THRESHOLD = 1e6  # sr.monte_carlo's default divergence_threshold: a run stops, its metrics are NaN
HF_CUTOFF = 0.25
METRICS = (
    "rms_error",
    "max_abs_error",
    "max_abs_s",
    "tv_u",
    "effort",
    "max_abs_u",
    "du_sign_changes",
    "rms_du",
    "hf_share",
)


def reference(steps=STEPS):
    k = np.arange(steps + 2)
    return 0.1 * np.sin(2 * np.pi * k * TS / 60)


def highpass(cutoff=HF_CUTOFF):
    k = math.tan(math.pi * cutoff)
    q = 1 / math.sqrt(2)
    norm = 1 / (1 + k / q + k * k)
    return norm, 2 * (k * k - 1) * norm, (1 - k / q + k * k) * norm


B0, A1, A2 = highpass()


# ---------------------------------------------------------------- one run, scalar code
# Plain Python; the same function is compiled by numba (math and random only).
def run_one(T, K, alpha, yd, d_std, steps, out):
    """One closed loop of W1; writes the 9 metrics into out[0..9] (NaN if it diverged)."""
    # controller's nominal model and the true plant, eq. (26)
    am, gm = TS / T0, TS * TS * K0 / T0
    cm = ALPHA0 / (T0 * TS)
    ap, gp = TS / T, TS * TS * K / T
    cp = alpha / (T * TS)
    x1, x2 = X0[0], X0[1]
    s_m, have_s_m = 0.0, False
    sum_e2 = max_e = max_s = sum_u2 = max_u = 0.0
    prev_u = tv = sum_du2 = prev_du = signs = 0.0
    hx1 = hx2 = hy1 = hy2 = sum_hp2 = 0.0
    for k in range(steps):
        xt1, xt2 = x1 - yd[k], x2 - yd[k + 1]
        s = LAM * xt1 + xt2
        s_bar = s - s_m if have_s_m else 0.0
        dx = x2 - x1
        fm = (am - 1.0) * x1 + (2.0 - am) * x2 - cm * dx * dx * dx
        known = LAM * xt2 - yd[k + 2] + fm
        h = known + s * GAMMA + s_bar * SIGMA
        u = -h / gm
        if not (abs(x1) <= THRESHOLD and abs(x2) <= THRESHOLD and abs(u) <= THRESHOLD):
            for j in range(9):
                out[j] = math.nan
            return
        s_m, have_s_m = known + gm * u + s * GAMMA, True
        # metrics
        e = x1 - yd[k]
        max_u = max(max_u, abs(u))
        if k >= TRANSIENT:
            sum_e2 += e * e
            max_e = max(max_e, abs(e))
            max_s = max(max_s, abs(s))
            sum_u2 += u * u
            hp = u * B0 - hx1 * (2.0 * B0) + hx2 * B0 - hy1 * A1 - hy2 * A2
            hx2, hx1, hy2, hy1 = hx1, u, hy1, hp
            sum_hp2 += hp * hp
            if k > TRANSIENT:
                du = u - prev_u
                tv += abs(du)
                sum_du2 += du * du
                if k > TRANSIENT + 1 and du * prev_du < 0.0:
                    signs += 1.0
                prev_du = du
        prev_u = u
        # the true plant
        d = D_MEAN + d_std * random.gauss(0.0, 1.0) if d_std > 0.0 else D_MEAN
        fp = (ap - 1.0) * x1 + (2.0 - ap) * x2 - cp * dx * dx * dx
        x1, x2 = x2, fp + gp * u - gp * d
    n = steps - TRANSIENT
    out[0] = math.sqrt(sum_e2 / n)
    out[1] = max_e
    out[2] = max_s
    out[3] = tv
    out[4] = sum_u2 / n
    out[5] = max_u
    out[6] = signs
    out[7] = math.sqrt(sum_du2 / max(n - 1.0, 1.0))
    out[8] = sum_hp2 / sum_u2


def python_study(params, yd, d_std, steps=STEPS):
    out = np.empty((len(params), len(METRICS)))
    yd = list(yd)
    row = [0.0] * len(METRICS)
    for i, (T, K, alpha) in enumerate(params):
        run_one(T, K, alpha, yd, d_std, steps, row)
        out[i] = row
    return out


def python_simulate(yd, steps=STEPS):
    """The sr.simulate call below in plain Python: nominal ship, d = 0.05, y, u, s recorded."""
    a, g, c = TS / T0, TS * TS * K0 / T0, ALPHA0 / (T0 * TS)
    yd = list(yd)
    x1, x2 = X0
    s_m = None
    ys, us, ss = [0.0] * steps, [0.0] * steps, [0.0] * steps
    for k in range(steps):
        xt1, xt2 = x1 - yd[k], x2 - yd[k + 1]
        s = LAM * xt1 + xt2
        s_bar = 0.0 if s_m is None else s - s_m
        dx = x2 - x1
        f = (a - 1.0) * x1 + (2.0 - a) * x2 - c * dx * dx * dx
        known = LAM * xt2 - yd[k + 2] + f
        u = -(known + s * GAMMA + s_bar * SIGMA) / g
        s_m = known + g * u + s * GAMMA
        ys[k], us[k], ss[k] = x1, u, s
        x1, x2 = x2, f + g * u - g * D_MEAN
    return np.array(ys), np.array(us), np.array(ss)


# ---------------------------------------------------------------- NumPy, vectorised over runs
def numpy_study(params, yd, d_std, rng, steps=STEPS):
    # Diverging runs overflow to inf/NaN before they are masked out (as in smpc_rs, their
    # metrics are NaN): the warnings say nothing about the result.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _numpy_study(params, yd, d_std, rng, steps)


def _numpy_study(params, yd, d_std, rng, steps):
    T, K, alpha = params[:, 0], params[:, 1], params[:, 2]
    n_runs = len(T)
    am, gm, cm = TS / T0, TS * TS * K0 / T0, ALPHA0 / (T0 * TS)
    ap, gp, cp = TS / T, TS * TS * K / T, alpha / (T * TS)
    ap1, ap2 = ap - 1.0, 2.0 - ap
    x1 = np.full(n_runs, X0[0])
    x2 = np.full(n_runs, X0[1])
    z = np.zeros(n_runs)
    s_m = None
    alive = np.ones(n_runs, dtype=bool)
    sum_e2, max_e, max_s, sum_u2, max_u = z.copy(), z.copy(), z.copy(), z.copy(), z.copy()
    prev_u, tv, sum_du2, prev_du, signs = z.copy(), z.copy(), z.copy(), z.copy(), z.copy()
    hx1, hx2, hy1, hy2, sum_hp2 = z.copy(), z.copy(), z.copy(), z.copy(), z.copy()
    for k in range(steps):
        xt1, xt2 = x1 - yd[k], x2 - yd[k + 1]
        s = LAM * xt1 + xt2
        s_bar = z if s_m is None else s - s_m
        dx = x2 - x1
        dx3 = dx * dx * dx
        fm = (am - 1.0) * x1 + (2.0 - am) * x2 - cm * dx3
        known = LAM * xt2 - yd[k + 2] + fm
        u = -(known + s * GAMMA + s_bar * SIGMA) / gm
        alive &= (np.abs(x1) <= THRESHOLD) & (np.abs(x2) <= THRESHOLD) & (np.abs(u) <= THRESHOLD)
        s_m = known + gm * u + s * GAMMA
        np.maximum(max_u, np.abs(u), out=max_u)
        if k >= TRANSIENT:
            e = x1 - yd[k]
            sum_e2 += e * e
            np.maximum(max_e, np.abs(e), out=max_e)
            np.maximum(max_s, np.abs(s), out=max_s)
            sum_u2 += u * u
            hp = u * B0 - hx1 * (2.0 * B0) + hx2 * B0 - hy1 * A1 - hy2 * A2
            hx2, hx1, hy2, hy1 = hx1, u, hy1, hp
            sum_hp2 += hp * hp
            if k > TRANSIENT:
                du = u - prev_u
                tv += np.abs(du)
                sum_du2 += du * du
                if k > TRANSIENT + 1:
                    signs += du * prev_du < 0.0
                prev_du = du
        prev_u = u
        d = D_MEAN + d_std * rng.standard_normal(n_runs) if d_std > 0 else D_MEAN
        fp = ap1 * x1 + ap2 * x2 - cp * dx3
        x1, x2 = x2, fp + gp * u - gp * d
    n = steps - TRANSIENT
    out = np.column_stack(
        [
            np.sqrt(sum_e2 / n),
            max_e,
            max_s,
            tv,
            sum_u2 / n,
            max_u,
            signs,
            np.sqrt(sum_du2 / max(n - 1, 1)),
            sum_hp2 / sum_u2,
        ]
    )
    out[~alive] = np.nan
    return out


# ---------------------------------------------------------------- numba
if numba is not None:
    run_one_nb = numba.njit(cache=False, fastmath=False)(run_one)

    @numba.njit(parallel=True)
    def numba_study_par(params, yd, d_std, steps, out):
        for i in numba.prange(params.shape[0]):
            run_one_nb(params[i, 0], params[i, 1], params[i, 2], yd, d_std, steps, out[i])

    @numba.njit
    def numba_study_ser(params, yd, d_std, steps, out):
        for i in range(params.shape[0]):
            run_one_nb(params[i, 0], params[i, 1], params[i, 2], yd, d_std, steps, out[i])


def numba_study(params, yd, d_std, threads, steps=STEPS):
    out = np.empty((len(params), len(METRICS)))
    if threads == 1:
        numba_study_ser(params, yd, d_std, steps, out)
    else:
        numba.set_num_threads(threads)
        numba_study_par(params, yd, d_std, steps, out)
    return out


# ---------------------------------------------------------------- smpc_rs
SHIP = sr.models.ShipCourse(ts=TS)
CTRL = sr.SMPC(lam=[LAM], gamma=GAMMA, sigma=SIGMA, weight=0.0)
UNCERTAINTY = {"T": REL, "K": REL, "alpha": REL}


def smpc_study(runs, yd, noisy, threads, seed=0):
    dist = sr.disturbance.Gaussian(mean=D_MEAN, std=D_STD) if noisy else D_MEAN
    return sr.monte_carlo(
        SHIP,
        CTRL,
        steps=STEPS,
        runs=runs,
        reference=yd,
        x0=list(X0),
        disturbance=dist,
        uncertainty=UNCERTAINTY,
        seed=seed,
        threads=threads,
    )


def smpc_metrics(mc):
    return np.column_stack([mc.metrics[m] for m in METRICS])


def smpc_params(mc):
    return np.column_stack([mc.params[p] for p in ("T", "K", "alpha")])


def draw_params(rng, runs):
    return np.array([T0, K0, ALPHA0]) * (1 + REL * rng.uniform(-1, 1, size=(runs, 3)))


def timed(fn, reps):
    times, out = [], None
    for _ in range(reps):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


# ---------------------------------------------------------------- agreement
def means_agree(a, b, label):
    """The diverged fraction, and per metric the mean over the runs that did not diverge:
    |difference| within 4 combined standard errors."""
    da, db = np.isnan(a[:, 0]), np.isnan(b[:, 0])
    pa, pb = da.mean(), db.mean()
    se = math.sqrt(max(pa * (1 - pa), 1e-12) / len(da) + max(pb * (1 - pb), 1e-12) / len(db))
    worst = abs(pa - pb) / se
    ok = worst <= 4.0
    a, b = a[~da], b[~db]
    for j, _name in enumerate(METRICS):
        xa, xb = a[:, j], b[:, j]
        se = math.sqrt(xa.var(ddof=1) / len(xa) + xb.var(ddof=1) / len(xb))
        z = abs(xa.mean() - xb.mean()) / se if se > 0 else (0.0 if xa.mean() == xb.mean() else math.inf)
        worst = max(worst, z)
        ok &= z <= 4.0
    return ok, (
        f"{label}: diverged {100 * pa:.2f}% vs {100 * pb:.2f}%; diverged share and mean "
        f"metrics within {worst:.2f} standard errors (limit 4) -> {'OK' if ok else 'FAIL'}"
    )


def runs_agree(a, b, label, rtol=1e-6):
    same_diverged = np.array_equal(np.isnan(a[:, 0]), np.isnan(b[:, 0]))
    keep = ~np.isnan(b[:, 0]) & ~np.isnan(a[:, 0])
    a, b = a[keep], b[keep]
    rel = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
    counts = METRICS.index("du_sign_changes")
    cont = np.delete(rel, counts, axis=1)
    worst = float(np.max(cont))
    same_counts = float(np.mean(a[:, counts] == b[:, counts]))
    ok = worst <= rtol and same_counts >= 0.99 and same_diverged
    return ok, (
        f"{label}: run for run, same runs diverged: {same_diverged}, "
        f"worst relative difference {worst:.1e} (limit {rtol:g}), "
        f"sign-change counts equal in {100 * same_counts:.1f}% of runs -> {'OK' if ok else 'FAIL'}"
    )


# ---------------------------------------------------------------- machine
def machine():
    from smpc_rs.apps.machine import cpu_flags, cpu_model

    cpu, flags = cpu_model(), cpu_flags()
    blas = {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "flags": flags,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__ if numba is not None else "not installed",
        "smpc_rs": getattr(sr, "__version__", "?"),
        "date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
        "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
        "blas": blas,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20_000)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--py-runs", type=int, default=40, help="runs of the pure-Python subsample")
    ap.add_argument("--check-runs", type=int, default=1000, help="runs of the deterministic check")
    ap.add_argument("--out", default=str(Path(__file__).with_name("RESULTS.md")))
    args = ap.parse_args()
    runs, reps = args.runs, args.reps
    yd = reference()
    rows, checks = [], []  # rows: (name, threads, seconds, closed-loop steps)

    def row(name, threads, seconds, n_runs):
        ns = seconds / (n_runs * STEPS) * 1e9
        rows.append((name, threads, seconds, n_runs, ns))
        print(f"  {name:<38} {threads:>2} thr  {ns:8.2f} ns/step  ({seconds:.3f} s, {n_runs} runs)", flush=True)

    print(f"W1: {runs} runs x {STEPS} steps, median of {reps}")
    smpc_study(64, yd, True, 1)  # warm-up (thread pool, pages)
    mc_by_threads = {}
    for threads in (1, 2):
        t, mc = timed(lambda threads=threads: smpc_study(runs, yd, True, threads), reps)
        mc_by_threads[threads] = mc
        row("smpc_rs sr.monte_carlo", threads, t, runs)
    rs = smpc_metrics(mc_by_threads[1])
    checks.append(
        (
            np.array_equal(rs, smpc_metrics(mc_by_threads[2]), equal_nan=True),
            "smpc_rs: 1 and 2 threads bit-identical -> "
            + ("OK" if np.array_equal(rs, smpc_metrics(mc_by_threads[2]), equal_nan=True) else "FAIL"),
        )
    )

    rng = np.random.default_rng(1)
    params = draw_params(rng, runs)
    t, npm = timed(lambda: numpy_study(params, yd, D_STD, np.random.default_rng(2)), reps)
    row("NumPy, vectorised over runs", 1, t, runs)
    checks.append(means_agree(npm, rs, "NumPy vs smpc_rs (W1, independent draws)"))

    nbm = None
    if numba is None:
        print("  numba is not installed (pip install numba): numba rows skipped")
    else:
        numba_study(params[:16], yd, D_STD, 1, steps=STEPS)  # compile
        numba_study(params[:16], yd, D_STD, 2, steps=STEPS)
        for threads in (1, 2):
            t, nbm = timed(lambda threads=threads: numba_study(params, yd, D_STD, threads), reps)
            row("numba @njit" + (" prange" if threads > 1 else " serial"), threads, t, runs)
        checks.append(means_agree(nbm, rs, "numba vs smpc_rs (W1, independent draws)"))

    random.seed(3)
    py_params = params[: args.py_runs]
    t, pym = timed(lambda: python_study(py_params, yd, D_STD), 1)
    row("plain Python, per-run loop (subsample)", 1, t, len(py_params))
    checks.append(means_agree(pym, rs, f"plain Python ({len(py_params)} runs) vs smpc_rs"))

    # Deterministic variant (d = 0.05, no noise): same drawn plants, run for run.
    det = smpc_study(args.check_runs, yd, False, 2)
    det_rs, det_params = smpc_metrics(det), smpc_params(det)
    checks.append(runs_agree(numpy_study(det_params, yd, 0.0, None), det_rs, "NumPy vs smpc_rs (no noise)"))
    if numba is not None:
        checks.append(runs_agree(numba_study(det_params, yd, 0.0, 2), det_rs, "numba vs smpc_rs (no noise)"))
    checks.append(
        runs_agree(python_study(det_params[:20], yd, 0.0), det_rs[:20], "plain Python vs smpc_rs (no noise, 20 runs)")
    )

    # One sr.simulate call of 2000 steps, end to end from Python, vs plain Python.
    sim_times, py_times = [], []
    for _ in range(5):
        sr.simulate(SHIP, CTRL, STEPS, yd, list(X0), disturbance=D_MEAN)
    for _ in range(max(50, 20 * reps)):
        t0 = time.perf_counter()
        res = sr.simulate(SHIP, CTRL, STEPS, yd, list(X0), disturbance=D_MEAN)
        sim_times.append(time.perf_counter() - t0)
    for _ in range(max(3, reps)):
        t0 = time.perf_counter()
        py_y, py_u, py_s = python_simulate(yd)
        py_times.append(time.perf_counter() - t0)
    sim_us, py_us = statistics.median(sim_times) * 1e6, statistics.median(py_times) * 1e6
    ok = np.allclose(res.y, py_y, rtol=1e-9, atol=1e-12) and np.allclose(res.u, py_u, rtol=1e-7, atol=1e-9)
    checks.append((ok, "sr.simulate vs plain Python (y, u) -> " + ("OK" if ok else "FAIL")))
    print(
        f"  sr.simulate 2000 steps: {sim_us:.1f} us (median of {len(sim_times)}); "
        f"plain Python: {py_us:.0f} us; {py_us / sim_us:.0f}x"
    )

    print("\nAgreement:")
    for _, text in checks:
        print("  " + text)

    by = {(r[0], r[1]): r for r in rows}
    base = by[("smpc_rs sr.monte_carlo", 2)][4]
    scaling = by[("smpc_rs sr.monte_carlo", 1)][4] / base
    print(f"\nsmpc_rs 2-thread scaling: {scaling:.2f}x")
    print("Speed-up of smpc_rs on 2 threads over:")
    for name, threads, _, _, ns in rows:
        if not name.startswith("smpc_rs"):
            print(f"  {name} ({threads} thr): {ns / base:.1f}x")

    info = machine()
    write_results(Path(args.out), info, rows, checks, scaling, base, sim_us, py_us, runs, reps)
    print(f"\nwrote {args.out}")
    return 0 if all(ok for ok, _ in checks) else 1


def write_results(path, info, rows, checks, scaling, base, sim_us, py_us, runs, reps):
    """Rewrites the generated section of RESULTS.md, keeping the hand-written notes below it."""
    marker = "<!-- end of generated section -->"
    notes = ""
    if path.exists():
        text = path.read_text()
        if marker in text:
            notes = text.split(marker, 1)[1]
    lines = [
        "# W1 benchmark results",
        "",
        "Generated by `python benchmarks/compare.py` (the section above the marker; notes below it are kept).",
        "",
        f"- machine: {info['cpu']}, {info['cores']} cores ({info['flags']})",
        f"- Python {info['python']}, numpy {info['numpy']}, numba {info['numba']}, smpc_rs {info['smpc_rs']}",
        f"- date: {info['date']}; 1-min load average at the end: {info['load']:.2f}",
        f"- OPENBLAS_CORETYPE={info['blas']['OPENBLAS_CORETYPE']}, OPENBLAS_L2_SIZE={info['blas']['OPENBLAS_L2_SIZE']} "
        "(the NumPy version uses elementwise ufuncs only, no BLAS kernel, so these do not affect it)",
        f"- W1: {runs} runs x {STEPS} steps; times are medians of {reps} repetitions",
        "",
        "| implementation | threads | ns / closed-loop step | smpc_rs (2 threads) is faster by |",
        "|---|---|---|---|",
    ]
    for name, threads, _, n_runs, ns in rows:
        sub = f" ({n_runs} runs)" if n_runs != runs else ""
        lines.append(f"| {name}{sub} | {threads} | {ns:.2f} | {ns / base:.1f}x |")
    lines += [
        "",
        f"- smpc_rs 2-thread scaling: {scaling:.2f}x",
        f"- one `sr.simulate` of 2000 steps, end to end from Python: {sim_us:.1f} us "
        f"(plain Python: {py_us:.0f} us, {py_us / sim_us:.0f}x)",
        "",
        "Agreement:",
        "",
    ]
    lines += [f"- {text}" for _, text in checks]
    lines += ["", marker]
    path.write_text("\n".join(lines) + (notes if notes else "\n"))


if __name__ == "__main__":
    sys.exit(main())
