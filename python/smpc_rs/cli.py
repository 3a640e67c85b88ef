"""The ``smpc-rs`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Optional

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
        tail = e[-max(1, res.steps // 10) :]
        print(
            f"{run.name}: max|delta| = {np.nanmax(np.abs(res.u)):.4g} rad, "
            f"max|psi - psi_d| = {np.nanmax(e):.4g} rad, "
            f"inside +-{SETTLE_BAND} rad from t = {settle:.1f} s on, "
            f"RMS error over the last 10% = {np.sqrt(np.nanmean(tail**2)):.3g} rad"
            + (f", DIVERGED at step {res.diverged_at}" if res.diverged else "")
        )
    for path in plot_example1(runs, results, out):
        print(f"wrote {path}")
    for run in runs:
        print(f"wrote {out / (run.name + '.csv')}")
    return 0


def run_sweep(config: Path, out: Path, threads: Optional[int], progress: bool) -> int:
    """Runs the sweep a TOML file describes; writes the per-run table and the per-point aggregate."""
    from . import sweep
    from .config import load_sweep

    kwargs = load_sweep(config)
    result = sweep(threads=threads, progress=progress, **kwargs)
    table = result.to_pandas()
    table["diverged_reason"] = table["diverged_reason"].astype("string")
    if "lam" in table:
        table["lam"] = table["lam"].astype(str)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        import pyarrow  # noqa: F401

        path = out.with_suffix(".parquet")
        table.to_parquet(path, index=False)
    except ImportError:
        path = out.with_suffix(".csv")
        table.to_csv(path, index=False)
    agg_path = out.with_name(out.stem + "_aggregate.csv")
    result.aggregate().to_csv(agg_path, index=False)
    print(f"{len(result.points)} grid points x {kwargs['runs']} runs: wrote {path} and {agg_path}")
    return 0


def run_stability_map(out: Path) -> int:
    from .plotting import MissingPlotDependency
    from .stability_map import DEFAULT_GAMMAS, DEFAULT_SIGMAS, plot_stability_map

    try:
        path, agreement = plot_stability_map(out)
    except MissingPlotDependency as exc:
        print(f"smpc-rs stability-map: {exc}", file=sys.stderr)
        return 2
    total = len(DEFAULT_GAMMAS) * len(DEFAULT_SIGMAS)
    print(f"measured and predicted stability agree at {agreement} of {total} grid points; wrote {path}")
    return 0


def run_compare_command(out: Path) -> int:
    from .compare import write_compare
    from .plotting import MissingPlotDependency

    try:
        paths = write_compare(out)
    except MissingPlotDependency as exc:
        print(f"smpc-rs compare: {exc}", file=sys.stderr)
        return 2
    print((out / "compare.md").read_text())
    for path in paths:
        print(f"wrote {path}")
    return 0


def run_constrained(out: Path, dompc: Optional[Path], uncertain_runs: int) -> int:
    """Scenario S2 (issue 14): the rate-limited one-step law, the horizon law, and do-mpc's
    result when given."""
    from .constrained import write_constrained
    from .plotting import MissingPlotDependency

    try:
        paths = write_constrained(out, dompc, uncertain_runs)
    except MissingPlotDependency as exc:
        print(f"smpc-rs constrained: {exc}", file=sys.stderr)
        return 2
    print((out / "constrained.md").read_text())
    for path in paths:
        print(f"wrote {path}")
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
    swp = sub.add_parser(
        "sweep",
        help="run a robustness sweep described by a TOML file and write the per-run table "
        "(Parquet when pyarrow is installed, else CSV) and a per-grid-point aggregate (CSV)",
    )
    swp.add_argument("config", type=Path, help="TOML file (see smpc_rs.config for the format)")
    swp.add_argument("--out", type=Path, required=True, help="output path without suffix")
    swp.add_argument("--threads", type=_positive_int, default=None, help="worker threads (default: all cores)")
    swp.add_argument("--progress", action="store_true", help="show a progress bar (needs tqdm)")
    cmp = sub.add_parser(
        "compare",
        help="SMPC vs reaching-law and boundary-layer SMC on the ship: metrics table (CSV, Markdown) and plots",
    )
    cmp.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    smap = sub.add_parser(
        "stability-map",
        help="draw the predicted stability region gamma (1 + sigma) < 1 beside the stability measured by a sweep",
    )
    smap.add_argument("--out", type=Path, required=True, help="PNG file to write")
    con = sub.add_parser(
        "constrained",
        help="scenario S2: a course change with rudder stops and rate limit, one-step vs horizon law "
        "(table CSV/Markdown, plots of course and rudder)",
    )
    con.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    con.add_argument("--dompc", type=Path, default=None, help="a benchmarks/dompc_s2.py result to add as a row")
    con.add_argument(
        "--uncertain-runs", type=_positive_int, default=1000, help="runs of the study under +-10 %% K and T"
    )
    args = parser.parse_args(argv)
    if args.command == "constrained":
        return run_constrained(args.out, args.dompc, args.uncertain_runs)
    if args.command == "stability-map":
        return run_stability_map(args.out)
    if args.command == "compare":
        return run_compare_command(args.out)
    if args.command == "reproduce":
        return reproduce(args.out, args.steps_exact, args.steps_bounded)
    if args.command == "sweep":
        return run_sweep(args.config, args.out, args.threads, args.progress)
    parser.error(f"unknown command {args.command}")  # pragma: no cover
    return 2


def entry_point() -> int:
    """The console script: `main`, quiet when its output pipe closes early (`| head`)."""
    try:
        return main()
    except BrokenPipeError:
        # Point stdout at devnull so the interpreter's final flush does not raise again.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry_point())
