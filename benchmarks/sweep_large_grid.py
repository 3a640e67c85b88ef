"""A large sweep grid's Python costs: the TOML linspace, the table and the picture's grid keys.

    python benchmarks/sweep_large_grid.py [--points 5000]

Side by side in one run, each before (the code as it was, written out here) and after (the
package's): a TOML `{ linspace = [-0.9, 0.9, 10**6] }` into values (`load_sweep` of that
file, and `linspace_as_entered` against the per-value `Fraction` loop it replaced), and for
a sweep of `--points` grid points (1 run of 10 steps each) `SweepResult.to_pandas` (one
frame per point, concatenated) and the distinct values of a grid key (a list search per
value). Medians of 3; the results are checked equal.
"""

import argparse
import os
import platform
import statistics
import tempfile
import time
import warnings
from fractions import Fraction
from pathlib import Path

import pandas as pd

import smpc_rs as sr
from smpc_rs import plotting
from smpc_rs.apps.config import linspace_as_entered, load_sweep


def median_seconds(call, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        call()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def linspace_before(start: float, stop: float, num: int) -> list[float]:
    a, b = Fraction(repr(float(start))), Fraction(repr(float(stop)))
    return [float(a + (b - a) * i / (num - 1)) for i in range(num)]


def to_pandas_before(sw):
    frames = []
    for p, (point, res) in enumerate(zip(sw.points, sw.results)):
        df = res.to_pandas()
        for key, value in reversed(list(point.items())):
            df.insert(0, sw.column_name(key), [value] * len(df) if isinstance(value, tuple) else value)
        df.insert(0, "point", p)
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def distinct_before(values):
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=5000, help="grid points of the sweep (default: 5000)")
    args = parser.parse_args()
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    print(f"CPU: {cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, pandas {pd.__version__}")
    rows = []

    num = 10**6
    after = linspace_as_entered(-0.9, 0.9, num)
    assert after == linspace_before(-0.9, 0.9, num)
    rows.append(
        (
            "linspace_as_entered(-0.9, 0.9, 10**6)",
            median_seconds(lambda: linspace_before(-0.9, 0.9, num), 1),
            median_seconds(lambda: linspace_as_entered(-0.9, 0.9, num)),
        )
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "grid.toml"
        path.write_text(
            'plant = "ShipCourse"\n[controller]\nlam = [-0.5]\n[study]\nsteps = 10\nruns = 1\n'
            "[grid]\ngamma = { linspace = [-0.9, 0.9, 1000000] }\n"
        )
        assert load_sweep(path)["grid"]["gamma"] == after
        rows.append(("load_sweep, a 10**6 linspace", None, median_seconds(lambda: load_sweep(path))))

    ship, ctrl = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grid = linspace_as_entered(-0.5, 0.5, args.points)
        sw = sr.sweep(ship, ctrl, {"gamma": grid}, runs=1, steps=10, threads=1)
    pd.testing.assert_frame_equal(sw.to_pandas(), to_pandas_before(sw))
    rows.append(
        (
            f"SweepResult.to_pandas, {args.points} points",
            median_seconds(lambda: to_pandas_before(sw), 1),
            median_seconds(sw.to_pandas),
        )
    )
    values = [p["gamma"] for p in sw.points]
    assert plotting._distinct(values) == distinct_before(values)
    rows.append(
        (
            f"a grid key's distinct values, {args.points} points",
            median_seconds(lambda: distinct_before(values), 1),
            median_seconds(lambda: plotting._distinct(values)),
        )
    )

    print("\n| step | before [s] | after [s] | faster by |\n|---|---|---|---|")
    for name, before, after_s in rows:
        ratio = f"{before / after_s:.0f}x" if before is not None else ""
        shown = f"{before:.3f}" if before is not None else ""
        print(f"| {name} | {shown} | {after_s:.4f} | {ratio} |")
    print(f"\n1-min load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
