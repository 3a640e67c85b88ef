"""The ``smpc-rs`` command line."""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .. import __version__
from .._args import did_you_mean, is_real
from .._keyed import format_grid_value
from ..exceptions import ParameterError
from .example import SETTLE_BAND, TS, example1_runs

__all__ = ["main"]

#: The subcommands, for naming the one whose problem the console script prints.
COMMANDS = ("reproduce", "sweep", "tune", "compare", "stability-map", "constrained", "course-keeping")

#: The CSV columns, their units in the names: the data keep the engine's radians (the figures show degrees).
CSV_COLUMNS = ("k", "t_s", "psi_d_rad", "psi_rad", "delta_rad", "s_rad", "d_rad")


def write_csv(path: Path, result) -> None:
    """The numbers behind the figures: one row per step, angles in rad."""
    k = np.arange(result.steps)
    table = np.column_stack([k, k * TS, result.y_ref, result.y, result.u, result.s, result.d])
    np.savetxt(path, table, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.17g")


def reproduce(out: Path, steps_exact: int, steps_bounded: int) -> int:
    from ..plotting import MissingPlotDependency, require_matplotlib
    from .example_figures import plot_example1

    try:
        require_matplotlib()
    except MissingPlotDependency as exc:
        print(f"smpc-rs reproduce: {exc}", file=sys.stderr)
        return 2
    writable_output(out, directory=True)
    out.mkdir(parents=True, exist_ok=True)
    runs = example1_runs(steps_exact, steps_bounded)
    results = [run.run() for run in runs]
    for run, res in zip(runs, results):
        write_csv(out / f"{run.name}.csv", res)
        e = np.abs(res.y - res.y_ref)
        settled = res.settling_step(SETTLE_BAND)
        inside = "never inside" if settled is None else "inside"
        settle = f" from t = {settled * TS:.1f} s on" if settled is not None else ""
        tail = e[-max(1, res.steps // 10) :]
        max_u = np.nanmax(np.abs(res.u))
        print(
            f"{run.name}: max|delta| = {max_u:.4g} rad ({np.degrees(max_u):.4g} deg), "
            f"max|psi - psi_d| = {np.nanmax(e):.4g} rad ({np.degrees(np.nanmax(e)):.4g} deg), "
            f"{inside} +-{SETTLE_BAND} rad{settle}, "
            f"RMS error over the last 10% = {np.sqrt(np.nanmean(tail**2)):.3g} rad"
            + (f", DIVERGED at step {res.diverged_at}" if res.diverged else "")
        )
    for path in plot_example1(runs, results, out):
        print(f"wrote {path}")
    for run in runs:
        print(f"wrote {out / (run.name + '.csv')}")
    return 0


def _run_file(config: Path, run: Any, kwargs: dict, threads: Optional[int], progress: bool) -> tuple[Any, float]:
    """``run(**kwargs)`` (a file's study), ``threads`` and ``progress`` from the command line
    overriding the file's, and its time in seconds; a rejected value as a ``ConfigError`` at
    the file's key."""
    from ..exceptions import ArgumentTypeError, SmpcError
    from .config import in_file

    if threads is not None:
        kwargs["threads"] = threads
    if progress:
        kwargs["progress"] = True
    start = time.perf_counter()
    try:
        result = run(**kwargs)
    except (SmpcError, ArgumentTypeError) as exc:
        raise in_file(config, exc) from exc
    return result, time.perf_counter() - start


def run_sweep(config: Path, out: Path, threads: Optional[int], progress: bool) -> int:
    """Runs the sweep a TOML file describes; writes the per-run table, the per-point aggregate
    and a heatmap of it, and prints a one-line summary. ``threads`` and ``progress`` given on
    the command line override the file's ``[study]`` values. A problem with the file, found
    reading it or running its study, raises ``smpc_rs.apps.config.ConfigError``."""
    from .. import sweep
    from ..plotting import MissingPlotDependency
    from .config import load_sweep, load_units

    kwargs = load_sweep(config)
    units = load_units(config)
    require_progress_bar(config, kwargs, progress)
    writable_output(out, directory=False)
    result, elapsed = _run_file(config, sweep, kwargs, threads, progress)
    try:
        table = result.to_pandas()
    except ImportError as exc:
        print(f"smpc-rs sweep: {exc}", file=sys.stderr)
        return 2
    table["diverged_reason"] = table["diverged_reason"].astype("string")
    for column in result.grid_columns():
        table[column] = _as_written(table[column])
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
    written = [path, agg_path]
    try:
        picture = result.plot(["diverged_fraction", "rms_error"], units=units)
        runs = result.results[0].runs
        picture.figure.suptitle(f"{config.name}: {len(result.points)} grid points × {runs} runs", fontsize=10)
        png = out.with_name(out.stem + "_aggregate.png")
        picture.figure.savefig(png, dpi=110)
        written.append(png)
    except (MissingPlotDependency, ValueError) as exc:  # no matplotlib, or more than two varying grid keys
        print(f"smpc-rs sweep: no heatmap ({exc})", file=sys.stderr)
    print(sweep_summary(result, elapsed) + "; wrote " + ", ".join(map(str, written)))
    return 0


def _as_written(column):
    """A grid column as a table file takes it: numbers (and ``None``) as they are, a column
    holding anything else (``lam``'s tuples, uncertainty distributions) as the values' text."""
    if all(v is None or is_real(v) for v in column):
        return column
    return column.map(format_grid_value)


def sweep_summary(result, elapsed: float) -> str:
    """One line: the size of the study, its time, how many runs diverged, the best grid point."""
    runs = result.results[0].runs
    total = len(result.points) * runs
    diverged = sum(int(res.metrics["diverged"].sum()) for res in result.results)
    point, mean = result.lowest("rms_error")
    where = ", ".join(f"{k} = {format_grid_value(v)}" for k, v in point.items())
    return (
        f"{len(result.points)} grid points x {runs} runs = {total:,} runs in {elapsed:.2f} s: "
        f"{diverged / total:.1%} diverged; lowest mean rms_error {mean:.3g} at {where}"
    )


def _matplotlib_missing(command: str) -> bool:
    """Whether the figures of ``command`` cannot be drawn (said on stderr): checked before any work."""
    from ..plotting import MissingPlotDependency, require_matplotlib

    try:
        require_matplotlib()
    except MissingPlotDependency as exc:
        print(f"smpc-rs {command}: {exc}", file=sys.stderr)
        return True
    return False


def run_stability_map(out: Path) -> int:
    from .stability_map import DEFAULT_GAMMAS, DEFAULT_SIGMAS, plot_stability_map

    if _matplotlib_missing("stability-map"):
        return 2
    writable_output(out, directory=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    path, agreement = plot_stability_map(out)
    total = len(DEFAULT_GAMMAS) * len(DEFAULT_SIGMAS)
    print(f"measured and predicted stability agree at {agreement} of {total} grid points; wrote {path}")
    return 0


def run_compare_command(out: Path) -> int:
    from .compare import write_compare

    if _matplotlib_missing("compare"):
        return 2
    writable_output(out, directory=True)
    paths = write_compare(out)
    print((out / "compare.md").read_text())
    for path in paths:
        print(f"wrote {path}")
    return 0


def run_constrained(out: Path, dompc: Optional[Path], uncertain_runs: int) -> int:
    """Scenario S2 (issue 14): the rate-limited one-step law, the horizon law, and do-mpc's
    result when given."""
    from .constrained import write_constrained

    if _matplotlib_missing("constrained"):
        return 2
    writable_output(out, directory=True)
    paths = write_constrained(out, dompc, uncertain_runs)
    print((out / "constrained.md").read_text())
    for path in paths:
        print(f"wrote {path}")
    return 0


def run_course_keeping(out: Path, runs: int, minutes: float) -> int:
    """Scenario S3 (issue 22): course keeping with a noisy gyrocompass, SMPC rows against a
    grid-searched PID autopilot."""
    from .course_keeping import Scenario, write_report

    if _matplotlib_missing("course-keeping"):
        return 2
    writable_output(out, directory=True)
    paths = write_report(out, runs, Scenario(minutes=minutes, transient_minutes=minutes / 4))
    print((out / "course_keeping.md").read_text())
    for path in paths:
        print(f"wrote {path}")
    return 0


def writable_output(out: Path, directory: bool) -> None:
    """Refuses before any work an ``--out`` that cannot be written: the directory
    (``directory=True``) or the file's parent must exist as a directory or be creatable,
    which a temporary file written and removed in it (or in its nearest existing ancestor)
    shows. Creates nothing: a study that fails later leaves no empty directory. The refusal
    is a ``ParameterError`` naming ``--out`` and why (a file in the way, no permission, a
    read-only file system); the console script prints it as one line with exit status 2."""
    allowed = "a directory that can be created and written" if directory else "a file in a writable directory"
    if not directory and out.is_dir():
        raise ParameterError(f"--out {out}: is a directory; give a file name", "--out", allowed, str(out))
    where = out if directory else out.parent
    existing = next(p for p in (where, *where.parents) if p.exists())
    if not existing.is_dir():
        raise ParameterError(f"--out {out}: {existing} is a file, not a directory", "--out", allowed, str(out))
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        because = f"cannot write in {existing}: {exc.strerror or type(exc).__name__}"
        raise ParameterError(f"--out {out}: {because}", "--out", allowed, str(out)) from exc


def require_progress_bar(config: Path, kwargs: dict, progress: bool) -> None:
    """tqdm present when a progress bar is asked for (``--progress`` or the file's
    ``[study] progress``), checked before any work; else a ``ParameterError`` naming
    ``--progress`` or a ``ConfigError`` at the file's key."""
    if not (progress or kwargs.get("progress") is True):
        return
    try:
        import tqdm.auto  # noqa: F401
    except ImportError:
        from .config import in_file

        problem = "a progress bar needs tqdm: pip install 'smpc_rs[progress]' (or pip install tqdm)"
        if progress:
            raise ParameterError(f"--progress: {problem}", "--progress", "tqdm installed", True) from None
        raise in_file(config, ParameterError(problem, "progress", "tqdm installed", True)) from None


class _Parser(argparse.ArgumentParser):
    """argparse's parser, whose refusal of a command or of a value outside an argument's
    choices ends with the closest ones (``did_you_mean``)."""

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        try:
            super()._check_value(action, value)
        except argparse.ArgumentError as err:
            if action.choices is None:
                raise
            raise argparse.ArgumentError(action, err.message + did_you_mean(value, action.choices)) from None


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Each option's help ends with its default, where it has one to show (not a required
    option's, a flag's ``False`` or a ``None`` the help text explains)."""

    def _get_help_string(self, action: argparse.Action) -> Optional[str]:
        if action.required or action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {value}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def controller_toml(controller: Any, comment: str) -> str:
    """A ``[controller]`` table of ``controller``'s parameters (those set: ``None`` has no TOML),
    which a sweep or tuning file reads back."""
    lines = [f"# {comment}", "[controller]"]
    for name, value in controller.params.items():
        if value is None:
            continue
        if isinstance(value, list):
            lines.append(f"{name} = [{', '.join(repr(float(v)) for v in value)}]")
        else:
            lines.append(f"{name} = {value!r}")
    return "\n".join(lines) + "\n"


def run_tune(config: Path, out: Path, threads: Optional[int], progress: bool) -> int:
    """Runs the tuning a TOML file describes (``smpc_rs.apps.config.load_tune``); writes
    ``trials.csv`` (one row per trial), ``best.toml`` (the best controller as a ``[controller]``
    table), ``tune.png`` (objective by trial; the Pareto front for two objectives, the file's
    own controller marked) into ``out``, and prints a summary."""
    from ..exceptions import SmpcError
    from ..plotting import MissingPlotDependency
    from ..tuning import tune
    from .config import load_tune

    kwargs = load_tune(config)
    require_progress_bar(config, kwargs, progress)
    writable_output(out, directory=True)
    result, elapsed = _run_file(config, tune, kwargs, threads, progress)
    out.mkdir(parents=True, exist_ok=True)
    trials_path = out / "trials.csv"
    try:
        result.trials.to_pandas().to_csv(trials_path, index=False)
    except ImportError as exc:
        print(f"smpc-rs tune: {exc}", file=sys.stderr)
        return 2
    written = [trials_path]
    try:
        best = result.controller
    except SmpcError as exc:
        print(f"smpc-rs tune: {exc}", file=sys.stderr)
        return 1
    best_path = out / "best.toml"
    best_path.write_text(
        controller_toml(best, f"smpc-rs tune {config.name}: the best of {len(result.study.trials)} trials")
    )
    written.append(best_path)
    try:
        picture = result.plot(references={"the file's controller": kwargs["controller"]})
        png = out / "tune.png"
        picture.figure.savefig(png, dpi=110)
        written.append(png)
    except MissingPlotDependency as exc:
        print(f"smpc-rs tune: no picture ({exc})", file=sys.stderr)
    print(f"{result!r}\n{elapsed:.1f} s; wrote " + ", ".join(map(str, written)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``smpc-rs`` parser and its subcommands, each option's default in its ``--help``."""
    parser = _Parser(prog="smpc-rs", description="Sliding-mode predictive control toolkit.", formatter_class=_Formatter)
    parser.add_argument("--version", action="version", version=f"smpc-rs {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    add = functools.partial(sub.add_parser, formatter_class=_Formatter)
    rep = add(
        "reproduce",
        help="run the paper's Example 1 and write its three figures (PNG) and the numbers (CSV)",
    )
    rep.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    rep.add_argument("--steps-exact", type=_positive_int, default=3000, help="steps of the paper-exact run")
    rep.add_argument("--steps-bounded", type=_positive_int, default=25000, help="steps of the bounded-rudder run")
    swp = add(
        "sweep",
        help="run a robustness sweep described by a TOML file and write the per-run table "
        "(Parquet when pyarrow is installed, else CSV), a per-grid-point aggregate (CSV) and its heatmap (PNG)",
    )
    swp.add_argument("config", type=Path, help="TOML file (see smpc_rs.apps.config for the format)")
    swp.add_argument("--out", type=Path, required=True, help="output path without suffix")
    swp.add_argument("--threads", type=_positive_int, default=None, help="worker threads (default: all cores)")
    swp.add_argument("--progress", action="store_true", help="show a progress bar (needs tqdm)")
    tun = add(
        "tune",
        help="choose the controller's parameters by Optuna over Monte Carlo studies described by a TOML file "
        "(the sweep file's format with a [tune] section); writes trials.csv, best.toml and tune.png",
    )
    tun.add_argument("config", type=Path, help="TOML file (see smpc_rs.apps.config.load_tune for the [tune] section)")
    tun.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    tun.add_argument("--threads", type=_positive_int, default=None, help="worker threads per trial (default: all)")
    tun.add_argument("--progress", action="store_true", help="show Optuna's progress bar")
    cmp = add(
        "compare",
        help="SMPC vs reaching-law and boundary-layer SMC on the ship: metrics table (CSV, Markdown) and plots",
    )
    cmp.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    smap = add(
        "stability-map",
        help="draw the predicted stability region gamma (1 + sigma) < 1 beside the stability measured by a sweep",
    )
    smap.add_argument("--out", type=Path, required=True, help="PNG file to write")
    con = add(
        "constrained",
        help="scenario S2: a course change with rudder stops and rate limit, one-step vs horizon law "
        "(table CSV/Markdown, plots of course and rudder)",
    )
    con.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    con.add_argument("--dompc", type=Path, default=None, help="a benchmarks/dompc_s2.py result to add as a row")
    con.add_argument(
        "--uncertain-runs", type=_positive_int, default=1000, help="runs of the study under +-10 %% K and T"
    )
    ck = add(
        "course-keeping",
        help="scenario S3: course keeping with the heading measured with 0.05 deg noise, SMPC with an EKF "
        "vs a grid-searched PID autopilot (table, plots, robustness runs)",
    )
    ck.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    ck.add_argument(
        "--runs", type=_non_negative_int, default=1000, help="uncertain ships (+-10 %% K and T) for the best rows"
    )
    ck.add_argument(
        "--minutes", type=_positive_float, default=20.0, help="length of the run (the first quarter is not scored)"
    )
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs the command ``argv`` (default ``sys.argv[1:]``) and returns its exit status; a
    problem with an argument or a file raises (``ConfigError``, a ``ParameterError`` naming
    ``--out``), which ``entry_point`` prints as one line. The pyplot figures a command opens
    are closed when it returns."""
    args = build_parser().parse_args(argv)
    before = _pyplot_figures()
    try:
        return _dispatch(args)
    finally:
        if "matplotlib.pyplot" in sys.modules:
            import matplotlib.pyplot as plt

            for number in _pyplot_figures() - before:
                plt.close(number)


def _pyplot_figures() -> set[int]:
    """The numbers of pyplot's open figures (none if pyplot was never imported)."""
    if "matplotlib.pyplot" not in sys.modules:
        return set()
    import matplotlib.pyplot as plt

    return set(plt.get_fignums())


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "course-keeping":
        return run_course_keeping(args.out, args.runs, args.minutes)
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
    if args.command == "tune":
        return run_tune(args.config, args.out, args.threads, args.progress)
    raise AssertionError(f"unknown command {args.command}")  # pragma: no cover


def entry_point() -> int:
    """The console script: `main`, quiet when its output pipe closes early (`| head`); a
    problem with a file or an argument (a ``ParameterError``: ``ConfigError``, ``--out``,
    ``--progress``, ``--dompc``) is one line on stderr and exit status 2, a study too large for
    the memory (``MemoryError``) one line and exit status 1."""
    command = next((c for c in sys.argv[1:] if c in COMMANDS), None)
    prefix = f"smpc-rs {command}: " if command else "smpc-rs: "

    def one_line(message: Any, category: type, *args: Any, **kwargs: Any) -> None:
        # a warning (an unstable grid point, ...) as one line, not a source location and line
        print(f"{prefix}{category.__name__}: {message}", file=sys.stderr)

    warnings.showwarning = one_line
    try:
        return main()
    except ParameterError as exc:
        print(f"{prefix}{exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:  # a study larger than memory, refused from its counts before it runs
        print(f"{prefix}{exc or 'out of memory'}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # Point stdout at devnull so the interpreter's final flush does not raise again.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry_point())
