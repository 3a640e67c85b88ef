"""The latency of one ``sr.simulate`` call, for comparing two builds in one sitting.

The call is ``compare.py``'s (2000 steps of W1's ship, ``d = 0.05``); prints the median of
400 calls after 20 warm-up calls and the sum of the inputs (equal bits for builds that keep
the results). Install each build in its own venv and alternate them, e.g.::

    for i in 1 2 3; do
        venv-a/bin/python benchmarks/simulate_ab.py a; venv-b/bin/python benchmarks/simulate_ab.py b
    done
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import compare  # noqa: E402

import smpc_rs as sr  # noqa: E402


def main(label: str) -> None:
    yd = compare.reference()
    args = (compare.SHIP, compare.CTRL, compare.STEPS, yd, list(compare.X0))
    for _ in range(20):
        sr.simulate(*args, disturbance=compare.D_MEAN)
    times = []
    for _ in range(400):
        t0 = time.perf_counter()
        res = sr.simulate(*args, disturbance=compare.D_MEAN)
        times.append(time.perf_counter() - t0)
    print(f"{label}: {statistics.median(times) * 1e6:.1f} us per call (median of 400); sum of u {float(res.u.sum())!r}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "this build")
