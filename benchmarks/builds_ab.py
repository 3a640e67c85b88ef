"""Two builds of the extension side by side in one sitting: W1's study (``compare.py``'s,
20,000 runs x 2000 steps) on 1 and 2 threads, one 2000-step ``simulate`` and a
``BoundLaw.step`` call, with a checksum of the results (equal for builds that keep the bits).

    python benchmarks/builds_ab.py DIR_A DIR_B [--rounds 3]

Each ``DIR`` holds a complete ``smpc_rs`` package (for instance a copy of
``python/smpc_rs`` with that build's ``_core*.so``). Every round runs A, then B, each in a
fresh interpreter; the figures are medians over the rounds' medians, and B/A their ratio.
Used for the release profile's choices (``benchmarks/RESULTS.md``, "Build time").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(reps: int) -> dict[str, float]:
    """The measurements of the build ``smpc_rs`` imports from (in this interpreter)."""
    sys.path.insert(0, str(HERE))
    import compare
    import numpy as np

    import smpc_rs as sr

    yd = compare.reference()
    out: dict[str, float] = {}
    runs = 20_000
    for threads in (1, 2):

        def study(threads: int = threads) -> object:
            return compare.smpc_study(runs, yd, True, threads)

        study()  # warm-up
        seconds, mc = compare.timed(study, reps)
        out[f"W1, {threads} thread(s) [ns/step]"] = seconds / (runs * compare.STEPS) * 1e9
    out["checksum"] = float(np.nansum(compare.smpc_metrics(mc)))
    args = (compare.SHIP, compare.CTRL, compare.STEPS, yd, list(compare.X0))
    times = []
    for i in range(220):
        t0 = time.perf_counter()
        sr.simulate(*args, disturbance=compare.D_MEAN)
        if i >= 20:
            times.append(time.perf_counter() - t0)
    out["simulate, 2000 steps [us]"] = statistics.median(times) * 1e6
    law = compare.CTRL.bind(compare.SHIP)
    xi = (0.01, 0.0)
    step_times = []
    for _ in range(50):
        t0 = time.perf_counter()
        for _ in range(2000):
            law.step(xi, reference=0.0)
        step_times.append((time.perf_counter() - t0) / 2000)
    out["BoundLaw.step [ns]"] = statistics.median(step_times) * 1e9
    return out


def run_child(package_dir: Path, reps: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(package_dir.resolve().parent)}
    cmd = [sys.executable, __file__, "--child", "--reps", str(reps)]
    text = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(text.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a", nargs="?", type=Path)
    parser.add_argument("b", nargs="?", type=Path)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ns = parser.parse_args()
    if ns.child:
        from smpc_rs.apps.machine import describe

        print(json.dumps({"machine": describe(), **child(ns.reps)}))
        return
    if ns.a is None or ns.b is None:
        parser.error("give the two package directories DIR_A DIR_B")
    rounds: dict[str, list[dict]] = {"A": [], "B": []}
    for _ in range(ns.rounds):
        rounds["A"].append(run_child(ns.a, ns.reps))
        rounds["B"].append(run_child(ns.b, ns.reps))
    machine = rounds["A"][0].pop("machine")
    print(f"A = {ns.a}, B = {ns.b}; {machine}, load {os.getloadavg()[0]:.2f}")
    for key in rounds["A"][0]:
        a = statistics.median(r[key] for r in rounds["A"])
        b = statistics.median(r[key] for r in rounds["B"])
        if key == "checksum":
            print(f"{key}: A {a!r}, B {b!r} ({'equal' if a == b else 'DIFFERENT'})")
        else:
            print(f"{key}: A {a:.3f}, B {b:.3f}, B/A {b / a:.3f}")


if __name__ == "__main__":
    main()
