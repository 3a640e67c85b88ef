"""The ``smpc-rs`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from . import __version__
from .example import TS, example1_runs

__all__ = ["main"]

CSV_COLUMNS = ("k", "t", "psi_d", "psi", "delta", "s", "d")
#: Tracking-error band [rad] used to report when a run has settled.
SETTLE_BAND = 0.01


def write_csv(path: Path, result) -> None:
    """The numbers behind the figures: one row per step."""
    k = np.arange(result.steps)
    table = np.column_stack([k, k * TS, result.y_ref, result.y, result.u, result.s, result.d])
    np.savetxt(path, table, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.17g")


def reproduce(out: Path, steps_exact: int, steps_bounded: int) -> int:
    from .plotting import MissingPlotDependency, plot_example1, require_matplotlib

    try:
        require_matplotlib()
    except MissingPlotDependency as exc:
        print(f"smpc-rs reproduce: {exc}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    runs = example1_runs(steps_exact, steps_bounded)
    results = [run.run() for run in runs]
    for run, res in zip(runs, results):
        write_csv(out / f"{run.name}.csv", res)
        e = np.abs(res.y - res.y_ref)
        outside = np.flatnonzero(~(e < SETTLE_BAND))
        settle = 0.0 if outside.size == 0 else (outside[-1] + 1) * TS
        tail = e[-max(1, res.steps // 10):]
        print(
            f"{run.name}: max|delta| = {np.nanmax(np.abs(res.u)):.4g} rad, "
            f"max|psi - psi_d| = {np.nanmax(e):.4g} rad, "
            f"inside +-{SETTLE_BAND} rad from t = {settle:.1f} s on, "
            f"RMS error over the last 10% = {np.sqrt(np.nanmean(tail ** 2)):.3g} rad"
            + (f", DIVERGED at step {res.diverged_at}" if res.diverged else "")
        )
    for path in plot_example1(runs, results, out):
        print(f"wrote {path}")
    for run in runs:
        print(f"wrote {out / (run.name + '.csv')}")
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="smpc-rs", description="Sliding-mode predictive control toolkit.")
    parser.add_argument("--version", action="version", version=f"smpc-rs {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce",
        help="run the paper's Example 1 and write its three figures (PNG) and the numbers (CSV)",
    )
    rep.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    rep.add_argument("--steps-exact", type=_positive_int, default=3000, help="steps of the paper-exact run")
    rep.add_argument("--steps-bounded", type=_positive_int, default=25000, help="steps of the bounded-rudder run")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        return reproduce(args.out, args.steps_exact, args.steps_bounded)
    parser.error(f"unknown command {args.command}")  # pragma: no cover
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
