"""Scenario S3 (issue #22): which horizon-law designs stay off the rudder's rate limit on
uncertain ships, beside the searched PID.

    python benchmarks/s3_robust_designs.py [--ships 20] [--out FILE.md]

The horizon row of `smpc-rs course-keeping` (the offset-free horizon law on the EKF,
`smpc_rs.apps.course_keeping.horizon_design`) for surface time constants 7, 10, 14, 20 s
and rate weights 1e-8, 1e-7, and the PID with the gains recorded in
`docs/s3/course_keeping.json`, each on the nominal ship and on the first `--ships` of the
report's uncertain ships (`K`, `T` each within +-10 %, their own wind and noise: the same
ships as its 1,000-ship table). A ship "cycles" when the rudder is at its rate limit in more
than 5 % of the scored steps. Prints a Markdown table (and writes it to `--out`).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from smpc_rs.apps import course_keeping as ck
from smpc_rs.apps.machine import describe

ROOT = Path(__file__).resolve().parent.parent
TIME_CONSTANTS = (7.0, 10.0, 14.0, 20.0)
RATE_WEIGHTS = (1e-8, 1e-7)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ships", type=int, default=20)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    sc = ck.Scenario()
    gains = tuple(json.loads((ROOT / "docs/s3/course_keeping.json").read_text())["pid_gains"])
    pid_row = ck.searched_rows(gains, ck.horizon_design(7.0, 1e-8, sc.ts))[1]
    rows = [
        replace(
            ck.searched_rows(gains, ck.horizon_design(tau, rw, sc.ts))[0], name=f"SMPC horizon law, {tau:g} s, {rw:.0e}"
        )
        for tau in TIME_CONSTANTS
        for rw in RATE_WEIGHTS
    ]
    rows.append(pid_row)
    stats = ck.robustness(sc, rows, args.ships)
    lines = [
        "| autopilot (surface time constant, rate weight) | nominal RMS course error [rad] | nominal RMS rudder "
        f"rate [deg/s] | {args.ships} ships: RMS course error, median / p95 [rad] | RMS rudder rate, median "
        "[deg/s] | ships in a rate-limit cycle |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        nominal = ck.run_row(row, sc).metrics()
        m = stats[row.name]
        e, rate, at_limit = m["rms_error"], m["rms_rate_deg_s"], m["at_rate_limit"]
        lines.append(
            f"| {row.name} | {nominal['rms_error']:.2e} | {nominal['rms_rate_deg_s']:.3f} | "
            f"{np.median(e):.2e} / {np.percentile(e, 95):.2e} | {np.median(rate):.3f} | "
            f"{int(np.count_nonzero(at_limit > 0.05))} of {len(e)} |"
        )
    text = "\n".join(lines) + f"\n\nMeasured on {describe()}.\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
