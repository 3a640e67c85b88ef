"""``monte_carlo`` and ``sweep``: thin wrappers over the Rust engine.

The engine advances batches of runs in lock-step on all cores with the GIL
released; run ``i``'s draws depend only on ``(seed, i)``, so results are
bit-identical across thread counts, batchings and ``first_run`` splits, and
every grid point of a sweep sees the same draws (common random numbers).
"""

from __future__ import annotations

import inspect
import itertools
import math
import numbers
import operator
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple, Optional, Union

import numpy as np

from . import _args, _controllers, _core
from ._keyed import Keyed, format_grid_value
from ._keywords import keywords_checked, refuse_unknown
from ._simulate import Controller, SimulationResult, estimator_core, run_description
from .analysis import (
    DESIGN_PARAMETERS,
    UNSTABLE_REGION,
    UnstableDesignWarning,
    quiet_design_warnings,
    unstable_poles,
)
from .disturbance import as_disturbance
from .estimation import EKF
from .exceptions import ParameterError
from .models import Plant, PythonPlant
from .statespace import StateSpace, engine_state
from .uncertainty import Uncertainty, as_uncertainty

__all__ = ["MonteCarloResult", "Summary", "SweepResult", "monte_carlo", "sweep", "METRICS", "PARAM_PREFIX"]

#: The most worker threads a study may ask for (each is an OS thread).
MAX_THREADS = 1024

#: Per-run metrics, in the order of ``MonteCarloResult.metrics``.
METRICS = (*_core.METRIC_NAMES, "diverged", "diverged_at", "diverged_reason")


#: Prefix of the drawn parameters' columns in ``to_pandas()`` (``param_K``): a bare ``T`` would be
#: shadowed by ``DataFrame.T`` (the transpose) in ``df.T``, and a user's parameter may be named
#: ``mean`` or ``index``.
PARAM_PREFIX = "param_"
#: The namespaces of a sweep's grid keys naming a plant parameter ``X``: ``plant.X`` the true
#: plant's value (the model keeps its own), ``model.X`` the controller's model's value,
#: ``uncertainty.X`` its uncertainty level. A bare key is a controller parameter.
GRID_SPACES = ("plant", "model", "uncertainty")


class Summary(Keyed):
    """``MonteCarloResult.summary()``: ``{"mean_<metric>": ..., "diverged_fraction": ...}``,
    a dict that prints as a two-column table."""

    def __init__(self, items: Mapping[str, float]) -> None:
        super().__init__(items, "summary", "summary entry", "entries")

    def __repr__(self) -> str:
        width = max(map(len, self), default=0)
        return "\n".join(f"{k:<{width}}  {v:.4g}" for k, v in self.items())

    def _repr_html_(self) -> str:
        return _html_table(["", "value"], [[k, f"{v:.4g}"] for k, v in self.items()])


def _html_table(head: Sequence[str], rows: Iterable[Sequence[Any]], caption: str = "") -> str:
    cap = f"<caption>{caption}</caption>" if caption else ""
    th = "".join(f"<th>{h}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table>{cap}<tr>{th}</tr>{body}</table>"


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as exc:  # pragma: no cover - exercised only without pandas
        raise ImportError("to_pandas needs pandas: pip install 'smpc_rs[pandas]' (or pip install pandas)") from exc
    return pandas


def _tqdm(total: int) -> Any:
    """A progress bar over ``total`` runs, or a clear error without tqdm."""
    try:
        from tqdm.auto import tqdm
    except ImportError as exc:
        raise ImportError("progress=True needs tqdm: pip install 'smpc_rs[progress]' (or pip install tqdm)") from exc
    return tqdm(total=total, unit="run")


@dataclass(frozen=True, repr=False)
class MonteCarloResult:
    """Runs ``first_run .. first_run + runs - 1`` of a study.

    ``metrics[name][j]`` and ``params[name][j]`` belong to run ``first_run + j``.
    Window metrics cover ``k in [transient, steps)``; ``max_abs_u``, ``max_abs_eta`` and
    the step-response metrics ``settling_time``, ``overshoot``, ``iae`` (defined in
    ``SimulationResult.metrics``) the whole run. A diverged run has NaN metrics, its step in
    ``diverged_at`` (-1 otherwise) and a reason in ``diverged_reason``.
    """

    metrics: dict[str, np.ndarray]
    params: dict[str, np.ndarray]
    trajectories: dict[int, SimulationResult]
    first_run: int
    seed: int
    transient: int

    def __post_init__(self) -> None:
        # A missing key names the keys there are (UnknownKeyError, a KeyError).
        tables = {
            "metrics": Keyed(self.metrics, "metrics", "metric", "metrics"),
            "params": Keyed(self.params, "params", "drawn parameter", "drawn parameters"),
            "trajectories": Keyed(
                self.trajectories, "trajectories", "recorded run", "recorded runs", " (record=[...] chooses them)"
            ),
        }
        for name, table in tables.items():
            object.__setattr__(self, name, table)

    @property
    def runs(self) -> int:
        return int(self.metrics["rms_error"].shape[0])

    @property
    def run_index(self) -> np.ndarray:
        """The run indices, ``uint64`` as in the core (``first_run`` may be up to ``2**64 - runs``)."""
        return np.arange(self.runs, dtype=np.uint64) + np.uint64(self.first_run)

    def to_pandas(self) -> Any:
        """One row per run: ``run``, the drawn parameters as ``param_<name>`` (``param_K``; the
        prefix keeps them clear of DataFrame attributes such as ``T``), then the metrics."""
        return _pandas().DataFrame(self._columns())

    def _columns(self) -> dict[str, np.ndarray]:
        """``to_pandas``'s columns by name, in order."""
        columns: dict[str, np.ndarray] = {"run": self.run_index}
        columns.update({PARAM_PREFIX + name: values for name, values in self.params.items()})
        columns.update(self.metrics)
        return columns

    def summary(self) -> Summary:
        """Mean of each numeric metric over the runs that did not diverge, and the diverged fraction
        (a dict that prints as a table); the estimation metrics only for a study with an estimator."""
        ok = ~self.metrics["diverged"]
        out = {
            f"mean_{m}": float(np.mean(self.metrics[m][ok])) if ok.any() else math.nan
            for m in _core.METRIC_NAMES
            if not (m.startswith("estimation_") and np.isnan(self.metrics[m]).all())  # no estimator
        }
        out["diverged_fraction"] = float(np.mean(~ok))
        return Summary(out)

    @keywords_checked
    def plot(
        self,
        metrics: Union[str, Sequence[str]] = ("rms_error", "max_abs_u"),
        against: Optional[str] = None,
        units: Any = None,
        bins: int = 40,
        log: Optional[bool] = None,
    ) -> Any:
        """One panel per metric (names as in ``metrics``): its histogram over the runs that did
        not diverge, or with ``against="K"`` the metric of every run against that drawn parameter,
        diverged runs marked along the top edge. ``units`` as in ``SimulationResult.plot``
        (``"deg"`` converts the metrics in output or input units). ``log=None`` picks a log axis
        when the values are positive and span more than three decades.

        Returns ``Plot(figure, axes)``. Needs matplotlib (``[plot]``).
        """
        from .plotting import plot_monte_carlo

        return plot_monte_carlo(self, metrics, against, units, bins, log)

    def _overview(self) -> tuple[list[tuple[str, str]], list[list[str]]]:
        """Facts (name, value) and a metric table (mean, median, 95th percentile, max) of the
        runs that did not diverge, for ``repr`` and notebooks."""
        diverged = self.metrics["diverged"]
        last = self.first_run + self.runs - 1
        facts = [
            ("runs", f"{self.runs} ({self.first_run} .. {last}), seed {self.seed}, metrics over k >= {self.transient}")
        ]
        spread = {k: v for k, v in self.params.items() if v.size and v.min() != v.max()}
        if spread:
            facts.append(("drawn", ", ".join(f"{k} in [{v.min():.4g}, {v.max():.4g}]" for k, v in spread.items())))
        reasons = ", ".join(
            f"{n} {r}"
            for r, n in zip(*np.unique(self.metrics["diverged_reason"][diverged].astype(str), return_counts=True))
        )
        facts.append(
            ("diverged", f"{int(diverged.sum())} ({np.mean(diverged):.1%})" + (f": {reasons}" if reasons else ""))
        )
        if self.trajectories:
            facts.append(("recorded", ", ".join(map(str, sorted(self.trajectories)))))
        table = []
        for m in _core.METRIC_NAMES:
            v = self.metrics[m][~diverged]
            if m == "max_abs_eta" and not np.any(v):
                continue
            if m.startswith("estimation_") and np.isnan(self.metrics[m]).all():
                continue  # a study without an estimator (or its disturbance state)
            stats = (np.mean(v), np.median(v), percentile(v, 95), np.max(v)) if v.size else (math.nan,) * 4
            table.append([m, *(f"{x:.4g}" for x in stats)])
        return facts, table

    def __repr__(self) -> str:
        facts, table = self._overview()
        lines = ["MonteCarloResult"] + [f"  {k + ':':<10}{v}" for k, v in facts]
        lines.append(f"  {'metric':<16}" + "".join(f"{h:>11}" for h in _STATS))
        lines += [f"  {row[0]:<16}" + "".join(f"{c:>11}" for c in row[1:]) for row in table]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        facts, table = self._overview()
        head = "".join(f"<b>{k}</b>: {v}<br>" for k, v in facts)
        return f"<div><b>MonteCarloResult</b><br>{head}{_html_table(['metric', *_STATS], table)}</div>"


def percentile(values: np.ndarray, q: float) -> float:
    """NumPy's (linear) ``q``-th percentile of ``values``, infinite where it interpolates towards an
    infinite value (a run that never settles: NumPy gives NaN there, from ``inf - inf``)."""
    if values.size == 0 or np.isnan(values).any():
        return math.nan
    # The order statistic above the q-th position is infinite: the interpolation reaches it.
    above = float(np.percentile(values, q, method="higher"))
    return above if math.isinf(above) else float(np.percentile(values, q))


#: The columns of a result's metric table (over the runs that did not diverge).
_STATS = ("mean", "median", "p95", "max")


def _result(d: dict, description: dict) -> SimulationResult:
    return SimulationResult(**d, **description)


def _spread(name: str, value: Any, n: int) -> list[float]:
    """Half-widths of the initial-state spread: none, one for every component, or one per component."""
    if value is None:
        return []
    if _args.is_real(value):
        return [_args.real(name, value)] * n
    return _args.vector(name, value).tolist()


UNCERTAINTY_ALLOWED = "a dict of parameter name -> level"


def _uncertainty(uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]]) -> list[tuple[str, Uncertainty]]:
    """``(parameter name, distribution)`` pairs, in the order given."""
    if uncertainty is None:
        return []
    levels = _args.named("uncertainty", uncertainty, UNCERTAINTY_ALLOWED)
    return [(k, as_uncertainty(v, f'uncertainty["{k}"]')) for k, v in levels.items()]


@keywords_checked
def monte_carlo(
    plant: Plant,
    controller: Controller,
    steps: int,
    runs: int,
    reference: Any = 0.0,
    x0: Any = None,
    eta0: Any = None,
    disturbance: Any = 0.0,
    uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]] = None,
    seed: int = 0,
    first_run: int = 0,
    threads: Optional[int] = None,
    transient: Optional[int] = None,
    record: Iterable[int] = (),
    progress: bool = False,
    model: Optional[Plant] = None,
    measurement_noise: float = 0.0,
    estimator: Optional[EKF] = None,
    x0_spread: Any = None,
    eta0_spread: Any = None,
    divergence_threshold: float = 1e6,
    hf_cutoff: float = 0.25,
    settling_band: Optional[float] = None,
    settling_band_abs: Optional[float] = None,
) -> MonteCarloResult:
    """Runs ``first_run .. first_run + runs - 1`` of a closed-loop study in Rust on all cores.

    Parameters
    ----------
    plant : smpc_rs.models plant
        The true plant, as in ``simulate``; its parameters are drawn per run by ``uncertainty``.
    controller : SMPC, ReachingLawSMC or BoundaryLayerSMC
        The law, as in ``simulate``.
    steps : int
        Steps of each run (``>= 1``).
    runs : int
        Number of runs (``>= 1``).
    reference : float or array_like, default 0.0
        The reference ``y_d(k)``, as in ``simulate``.
    x0, eta0 : array_like, optional
        The initial state, as in ``simulate`` (zeros by default).
    disturbance : float, array_like or smpc_rs.disturbance process, default 0.0
        A float, an array (the same for every run) or a process drawn per run.
    uncertainty : dict of str to float or smpc_rs.uncertainty distribution, optional
        ``{parameter name: level}``; a float ``rel`` in ``[0, 1)`` draws
        ``p * (1 + rel * U(-1, 1))`` per run (10 % is 0.1; 1 or more is refused: it can flip
        ``p``'s sign), or give an ``smpc_rs.uncertainty`` distribution.
    seed, first_run : int, default 0
        Run ``i``'s randomness is a pure function of ``(seed, i)``.
    threads : int, optional
        Worker threads (``None``: all cores; always 1 for a ``PythonPlant``).
    transient : int, optional
        Metrics cover ``k in [transient, steps)``; default ``steps // 2``.
    record : iterable of int, default ()
        Run indices whose full trajectories to keep (``result.trajectories[i]``).
    progress : bool, default False
        Show a tqdm progress bar.
    model : smpc_rs.models plant, optional
        The controller's model; defaults to the nominal ``plant`` (the controller never sees
        the drawn parameters).
    measurement_noise : float, default 0.0
        Std of white Gaussian noise on each measured ``xi_i``; with an ``estimator``, on each
        value the estimator measures (the output, then its measured states).
    estimator : smpc_rs.estimation.EKF, optional
        A filter on a model of the plant: every run's law then sees only the noisy
        measurements, through its own copy of the filter started from the prior
        (``docs/theory.md``, section 16); the metrics ``estimation_rms_y`` and
        ``estimation_rms_d`` report the estimation errors (NaN without an estimator).
    x0_spread, eta0_spread : float or sequence of float, optional
        Half-widths of a uniform spread of the initial state (one for all, or per component).
    divergence_threshold : float, default 1e6
        A run stops when ``|xi|``, ``|eta|`` or ``|u|`` exceeds it.
    hf_cutoff : float, default 0.25
        Cutoff (cycles per step, in (0, 0.5)) of the ``hf_share`` chattering metric.
    settling_band, settling_band_abs : float, optional
        The band of ``settling_time``: a fraction in (0, 1] of each run's reference step
        (default 0.02), or a half-width in the output's units; at most one. The step-response
        metrics ``settling_time``, ``overshoot`` and ``iae`` are defined in
        ``SimulationResult.metrics``; their times are in units of the plant's ``ts``.

    Returns
    -------
    MonteCarloResult
        The runs' metrics, drawn parameters and recorded trajectories.

    Raises
    ------
    ParameterError
        If an argument is out of its range (the message names it and the range).
    MismatchError
        If the plant, model and controller do not fit together.
    ArgumentTypeError
        If an argument has the wrong type, or a keyword is not one of these.

    See Also
    --------
    simulate : one run.
    sweep : a study at every point of a grid.
    smpc_rs.distributed.monte_carlo_distributed : the runs in chunks on an executor.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> ship, law = sr.models.ShipCourse(ts=1.0), sr.SMPC(lam=[-0.9], u_min=-0.6, u_max=0.6)
    >>> mc = sr.monte_carlo(ship, law, 400, 20, reference=0.2, uncertainty={"K": 0.2}, settling_band_abs=0.01)
    >>> float(mc.metrics["settling_time"].max()) < 70
    True
    """
    args = monte_carlo_arguments(locals())  # first: every argument by name, and nothing else
    bar = None
    callback: Optional[Callable[[int], None]] = None
    if _args.flag("progress", progress):
        bar = _tqdm(args["runs"])

        def callback(done: int) -> None:
            bar.update(done - bar.n)

    try:
        out = _core.monte_carlo(**args, progress=callback)
    finally:
        if bar is not None:
            bar.close()

    reasons = np.array([None, *_core.DIVERGENCE_REASONS], dtype=object)
    metrics = {m: out[m] for m in _core.METRIC_NAMES}
    metrics["diverged"] = out["diverged_at"] >= 0
    metrics["diverged_at"] = out["diverged_at"]
    metrics["diverged_reason"] = reasons[out["reason_code"].astype(np.int64) + 1]
    params = {name: np.ascontiguousarray(out["params"][:, j]) for j, name in enumerate(out["param_names"])}
    description = run_description(plant, controller)
    trajectories = {int(i): _result(d, description) for i, d in out["trajectories"]}
    seed = operator.index(args["seed"])  # as the core read it (any integer type): an int
    return MonteCarloResult(metrics, params, trajectories, args["first_run"], seed, args["transient"])


def monte_carlo_arguments(arguments: Mapping[str, Any]) -> dict[str, Any]:
    """``monte_carlo``'s arguments by name (every parameter of its signature, the one place
    they are written), checked and converted into the keywords of the core's ``monte_carlo``
    (``progress`` is ``monte_carlo``'s own)."""
    a = arguments
    plant, controller, model = a["plant"], a["controller"], a["model"]
    _controllers.plant_and_controller(plant, controller, model)
    steps = _args.integer("steps", a["steps"], min=1, max=_core.MAX_STEPS, allowed=_core.STEPS_ALLOWED)
    runs = _args.size("runs", a["runs"], min=1)
    first_run = _args.u64("first_run", a["first_run"])
    threads = a["threads"]
    if threads is not None:
        threads = _args.integer(
            "threads", threads, min=1, max=MAX_THREADS, allowed=f"an integer in [1, {MAX_THREADS}] or None (all cores)"
        )
    transient = steps // 2 if a["transient"] is None else _args.size("transient", a["transient"], min=0)
    recorded = _args.indices("record", a["record"])
    if any(isinstance(p, PythonPlant) for p in (plant, model)):
        threads = 1  # every call into a PythonPlant holds the GIL
    reference = _args.signal("reference", a["reference"])
    x0_list, eta0_list = engine_state(plant, a["x0"], a["eta0"])
    x0_spread, eta0_spread = a["x0_spread"], a["eta0_spread"]
    if isinstance(plant, StateSpace):
        # The spread is of the state x(0), the engine's eta(0) (xi(0) follows from it).
        if eta0_spread is not None:
            raise _args.out_of_range("eta0_spread", "None for a StateSpace plant (spread x0 instead)", eta0_spread)
        x0_half_widths, eta0_half_widths = [], _spread("x0_spread", x0_spread, plant.n)
        # checked here: the engine spreads x(0) as its eta(0) and would name eta0_spread
        if eta0_half_widths and len(eta0_half_widths) != plant.n:
            raise ParameterError(
                f"x0_spread has length {len(eta0_half_widths)}, but one half-width per state ({plant.n})",
                "x0_spread",
                f"{plant.n} half-widths",
                len(eta0_half_widths),
            )
        if not all(np.isfinite(w) and w >= 0 for w in eta0_half_widths):
            worst = next(w for w in eta0_half_widths if not (np.isfinite(w) and w >= 0))
            raise _args.out_of_range("x0_spread", "finite half-widths >= 0", worst)
    else:
        x0_half_widths = _spread("x0_spread", x0_spread, plant.r)
        eta0_half_widths = _spread("eta0_spread", eta0_spread, plant.eta_dim)
    filter_core = estimator_core(a["estimator"])
    disturbance = as_disturbance(a["disturbance"])
    draws = _uncertainty(a["uncertainty"])

    return dict(
        plant=plant._core,
        controller=controller,
        steps=steps,
        runs=runs,
        reference=reference,
        x0=x0_list,
        eta0=eta0_list,
        disturbance=disturbance,
        uncertainty=draws,
        measurement_noise=a["measurement_noise"],
        x0_spread=x0_half_widths,
        eta0_spread=eta0_half_widths,
        seed=a["seed"],
        first_run=first_run,
        threads=threads,
        transient=transient,
        divergence_threshold=a["divergence_threshold"],
        record=recorded,
        model=None if model is None else model._core,
        estimator=filter_core,
        hf_cutoff=a["hf_cutoff"],
        settling_band=a["settling_band"],
        settling_band_abs=a["settling_band_abs"],
    )


def check_monte_carlo(plant: Plant, controller: Controller, steps: int, runs: int, **kwargs: Any) -> dict[str, Any]:
    """Makes every check ``monte_carlo(plant, controller, steps, runs, **kwargs)`` makes, in
    Python and in the core, and raises what it would raise, without running a step. Returns
    the checked arguments as the core takes them (``runs``, ``first_run``, ``record`` sorted)."""
    signature = inspect.signature(monte_carlo)
    refuse_unknown("monte_carlo", signature.parameters, kwargs)
    bound = signature.bind(plant, controller, steps, runs, **kwargs)
    bound.apply_defaults()
    args = monte_carlo_arguments(bound.arguments)
    _core.monte_carlo(**args, check_only=True)
    return args


def _grid_dtype(values: list[Any]) -> Any:
    """The dtype of a grid key's ``to_pandas`` column: what pandas makes of each point's
    value set as a column (a tuple as objects) and the columns concatenated, found from one
    value of each type."""
    pd = _pandas()
    kinds: dict[type, Any] = {}
    for value in values:
        kinds.setdefault(type(value), value)
    columns = []
    for value in kinds.values():
        frame = pd.DataFrame(index=range(1))
        frame["value"] = [value] if isinstance(value, tuple) else value
        columns.append(frame["value"])
    return pd.concat(columns).dtype


@dataclass(frozen=True, repr=False)
class SweepResult:
    """One ``MonteCarloResult`` per grid point, all with the same runs and draws.

    ``points[p]`` holds grid point ``p``'s values by grid key (``gamma``, ``plant.T``,
    ``model.T``, ``uncertainty.K``); ``uncertain`` names the keys that are uncertainty levels.
    """

    points: list[dict[str, Any]]
    results: list[MonteCarloResult]
    uncertain: tuple[str, ...] = ()

    def column_name(self, key: str) -> str:
        """A grid key's column name in ``to_pandas`` and ``aggregate``: the key as written
        (``gamma``, ``plant.T``, ``uncertainty.K``), never mistaken for the drawn
        ``param_<name>`` or shadowed by a DataFrame attribute."""
        return key

    def grid_columns(self) -> list[str]:
        """The grid keys' columns in ``to_pandas`` and ``aggregate``, in grid order."""
        return [self.column_name(key) for key in (self.points[0] if self.points else {})]

    def to_pandas(self) -> Any:
        """One row per (grid point, run): ``point``, the grid values, then the run's columns
        (``run``, ``param_<name>``, metrics). A grid key naming a plant parameter is the column
        ``uncertainty_<name>``."""
        pd = _pandas()
        if not self.results:
            return pd.DataFrame({"point": np.zeros(0, dtype=np.int64)})
        # Column by column over all points at once (a frame per point, then concatenated, cost
        # 3.5 ms a point: an hour for a 10^6-point sweep): each grid value repeated over its runs.
        runs = [res.runs for res in self.results]
        columns: dict[str, Any] = {"point": np.repeat(np.arange(len(self.results), dtype=np.int64), runs)}
        for key in self.points[0]:
            values = [point[key] for point in self.points]
            column = pd.Series(values, dtype=object).repeat(runs).astype(_grid_dtype(values))
            columns[self.column_name(key)] = column.reset_index(drop=True)
        per_point = [res._columns() for res in self.results]
        for name in per_point[0]:
            columns[name] = np.concatenate([point[name] for point in per_point])
        return pd.DataFrame(columns)

    def aggregate(self) -> Any:
        """One row per grid point: grid values (named as in ``to_pandas``), the mean of each metric
        over non-diverged runs (``mean_<metric>``), the diverged fraction."""
        pd = _pandas()
        rows = [
            {"point": p, **{self.column_name(k): v for k, v in point.items()}, **res.summary()}
            for p, (point, res) in enumerate(zip(self.points, self.results))
        ]
        return pd.DataFrame(rows)

    @keywords_checked
    def plot(
        self,
        metrics: Union[str, Sequence[str]] = "diverged_fraction",
        x: Optional[str] = None,
        y: Optional[str] = None,
        where: Optional[Mapping[str, Any]] = None,
        units: Any = None,
        log: Optional[bool] = None,
        annotate: Optional[bool] = None,
    ) -> Any:
        """One panel per aggregate metric: ``"diverged_fraction"`` or a metric name (its mean over
        the runs that did not diverge, as in ``aggregate``). Over two varying grid keys a heatmap
        (``x``, ``y`` default to the first two; cells where every run diverged are gray), over one a
        line. A grid with more varying keys needs the others fixed: ``where={"weight": 0.0}``.
        ``units`` as in ``SimulationResult.plot``; ``log=None`` picks a log colour scale when the
        values span more than two decades; ``annotate`` writes the values into the cells (default:
        grids up to 64 cells).

        Returns ``Plot(figure, axes)``. Needs matplotlib (``[plot]``).
        """
        from .plotting import plot_sweep

        return plot_sweep(self, metrics, x, y, where, units, log, annotate)

    @keywords_checked
    def lowest(self, metric: str = "rms_error") -> tuple[dict[str, Any], float]:
        """The grid point with the lowest mean ``metric`` over its non-diverged runs, and that mean
        (``(point, nan)`` if every run of every point diverged)."""
        if metric not in _core.METRIC_NAMES:
            raise _args.out_of_range("metric", f"one of {', '.join(_core.METRIC_NAMES)}", metric, _core.METRIC_NAMES)
        means = np.array([res.summary()[f"mean_{metric}"] for res in self.results])
        if np.isnan(means).all():
            return self.points[0], math.nan
        best = int(np.nanargmin(means))
        return self.points[best], float(means[best])

    def _overview(self) -> list[tuple[str, str]]:
        grid = []
        for key in self.points[0] if self.points else []:
            values = []
            for point in self.points:
                if point[key] not in values:
                    values.append(point[key])
            shown = (
                f"{format_grid_value(values[0])} .. {format_grid_value(values[-1])}"
                if len(values) > 1
                else format_grid_value(values[0])
            )
            grid.append(f"{key} ({len(values)} values: {shown})" if len(values) > 1 else f"{key} = {shown}")
        fractions = np.array([res.summary()["diverged_fraction"] for res in self.results])
        point, mean = self.lowest()
        runs = self.results[0].runs if self.results else 0
        return [
            ("points", f"{len(self.points)} x {runs} runs"),
            ("grid", ", ".join(grid)),
            (
                "diverged",
                f"fraction per point min {fractions.min():.3g}, mean {fractions.mean():.3g}, max {fractions.max():.3g}"
                f"; {int(np.sum(fractions == 0))} points without a diverged run",
            ),
            (
                "lowest mean rms_error",
                f"{mean:.4g} at " + ", ".join(f"{k} = {format_grid_value(v)}" for k, v in point.items()),
            ),
        ]

    def __repr__(self) -> str:
        return "\n".join(["SweepResult"] + [f"  {k + ':':<23}{v}" for k, v in self._overview()])

    def _repr_html_(self) -> str:
        return _html_table(["SweepResult", ""], self._overview())


def _kept_bytes_per_run(plant: Plant) -> int:
    """Bytes per run a ``MonteCarloResult`` holds: a float per metric, ``diverged`` (bool),
    ``diverged_at`` (int64), ``diverged_reason`` (object pointers) and a float per parameter."""
    return 8 * len(_core.METRIC_NAMES) + 1 + 8 + 8 + 8 * len(plant.params)


def _plain(v: Any) -> Any:
    """A grid value as a Python number (a numpy scalar from ``linspace`` prints as a float; an
    integer such as ``horizon`` stays one, so a point rebuilds its controller)."""
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        return int(v)
    return float(v) if isinstance(v, numbers.Real) else v


def _grid_values(key: str, values: Any) -> Union[Sequence[Any], np.ndarray]:
    """A grid entry's values: a sequence or a 1-D array (a string is not a sequence of
    values), as given: its length counts before anything is built from it."""
    if not (_args.is_collection(values) and isinstance(values, (Sequence, np.ndarray))):
        raise _args.wrong_type(f'grid["{key}"]', "a sequence of values", values)
    return values


def _grid_key(key: str, controller: Controller, plant: Plant, model: Optional[Plant]) -> tuple[str, str]:
    """Where a grid key's values go: ``("controller", name)`` for a bare controller parameter,
    ``(space, name)`` for ``plant.X``, ``model.X`` or ``uncertainty.X``; else a
    ``ParameterError`` saying what the keys can be (a bare plant parameter: the three ways
    to write it)."""
    base = controller.params
    if key in base:
        return "controller", key
    space, dot, name = key.partition(".")
    owner = model if space == "model" and model is not None else plant
    if dot and space in GRID_SPACES and name in owner.params:
        return space, name
    params = ", ".join(plant.params)
    allowed = (
        f"a parameter of the controller ({', '.join(base)}), or plant.<name>, model.<name> or "
        f"uncertainty.<name> for a parameter of {type(plant).__name__} ({params})"
    )
    if key in plant.params:
        problem = (
            f"grid key {key!r} is a parameter of {type(plant).__name__}, not of the controller: write "
            f"'plant.{key}' (the true plant's value; the controller's model keeps its own), 'model.{key}' "
            f"(the controller's model's value) or 'uncertainty.{key}' (its uncertainty level)"
        )
    else:
        spaces = [f"{space}.{name}" for space in GRID_SPACES for name in plant.params]
        problem = f"grid key {key!r} is not {allowed}" + _args.did_you_mean(key, [*base, *spaces])
    raise ParameterError(problem, "grid", allowed, key)


class PointStudy(NamedTuple):
    """A grid point's study as ``sweep`` runs it: its values as ``SweepResult.points`` holds
    them, its controller, uncertainty, true plant and the controller's model (``None``: the
    plant itself)."""

    point: dict[str, Any]
    controller: Controller
    uncertainty: dict[str, Any]
    plant: Plant
    model: Optional[Plant]


@dataclass(frozen=True)
class SweepPlan:
    """A sweep's grid, checked: its keys in order, where each one's values go (``spaces``:
    key -> ``(space, name)``, see ``_grid_key``) and each key's values; the grid points are
    their Cartesian product (``count`` of them, never built whole: ``combos()`` yields them).
    ``studies()`` gives each grid point's study as ``sweep`` runs it."""

    plant: Plant
    controller: Controller
    uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]]
    keys: list[str]
    spaces: dict[str, tuple[str, str]]
    values: list[list[Any]]
    model: Optional[Plant] = None

    @property
    def count(self) -> int:
        """The number of grid points: the product of the numbers of values."""
        return math.prod(len(v) for v in self.values)

    def combos(self) -> Iterator[tuple[Any, ...]]:
        """The grid points' values in order, one tuple per point, the last key varying fastest."""
        return itertools.product(*self.values)

    @property
    def uncertain(self) -> tuple[str, ...]:
        """The keys that set a plant parameter's uncertainty level."""
        return tuple(k for k in self.keys if self.spaces[k][0] == "uncertainty")

    def studies(self) -> Iterator[PointStudy]:
        """For each grid point in order, its study (built as the point comes up, so that a
        point's error arrives after the points before it ran, as in ``sweep``). ``plant.X``
        changes the true plant only: the model is then the given ``model`` or the nominal
        plant, changed by the point's ``model.X`` values."""
        base = self.controller.params
        for combo in self.combos():
            point = dict(zip(self.keys, combo))
            if "lam" in point:
                point["lam"] = tuple(_args.vector('grid["lam"]', point["lam"]).tolist())
            by_space: dict[str, dict[str, Any]] = {space: {} for space in ("controller", *GRID_SPACES)}
            for key, value in point.items():
                space, name = self.spaces[key]
                by_space[space][name] = value
            ctrl_args = {**base, **by_space["controller"]}
            ctrl_args["lam"] = list(ctrl_args["lam"])
            unc: dict[str, Any] = dict(self.uncertainty or {})
            unc.update(by_space["uncertainty"])
            plant = self.plant.with_params(**by_space["plant"]) if by_space["plant"] else self.plant
            model = self.model
            if by_space["model"]:
                model = (self.model or self.plant).with_params(**by_space["model"])
            elif by_space["plant"] and model is None:
                model = self.plant  # the controller keeps the nominal model
            recorded = {k: _plain(v) for k, v in point.items()}
            with quiet_design_warnings():  # said once for the sweep: warn_unstable_points
                ctrl = type(self.controller)(**ctrl_args)
            yield PointStudy(recorded, ctrl, unc, plant, model)

    def warn_unstable_points(self, stacklevel: int) -> None:
        """One ``UnstableDesignWarning`` listing the grid points whose SMPC law makes the closed
        loop with the exact model unstable (``analysis.unstable_poles``), if any. Only the
        keys that decide it vary the check (each combination of their values once)."""
        if not isinstance(self.controller, _core.SMPC):
            return
        base = self.controller.params
        deciding = [i for i, k in enumerate(self.keys) if k in DESIGN_PARAMETERS]
        unstable = []
        for values in itertools.product(*(self.values[i] for i in deciding)):
            point = {self.keys[i]: v for i, v in zip(deciding, values)}
            poles = unstable_poles({**base, **point})
            if poles is not None:
                unstable.append((point, poles))
        if not unstable:
            return
        share = math.prod(len(self.values[i]) for i in range(len(self.keys)) if i not in deciding)
        shown = [
            f"{', '.join(f'{k} = {v}' for k, v in p.items()) or 'every point'} (poles {z[0]:.4g}, {z[1]:.4g})"
            for p, z in unstable[:10]
        ]
        more = f"; and {len(unstable) - 10} more" if len(unstable) > 10 else ""
        message = (
            f"sweep: {len(unstable) * share} of {self.count} grid points have an SMPC law whose closed loop with "
            f"the exact model is unstable (poles of z^2 + gamma z - gamma sigma {UNSTABLE_REGION}): "
            + "; ".join(shown)
            + more
        )
        warnings.warn(UnstableDesignWarning(message), stacklevel=stacklevel + 1)


def sweep_plan(
    plant: Plant,
    controller: Controller,
    grid: Mapping[str, Sequence[Any]],
    runs: int,
    steps: int,
    uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]] = None,
    model: Optional[Plant] = None,
) -> SweepPlan:
    """``sweep``'s checks before any point runs, in its order: ``runs``, ``steps``, the grid
    against the plant and the controller, and the memory every point's results will take."""
    runs = _args.size("runs", runs, min=1)
    _args.integer("steps", steps, min=1, max=_core.MAX_STEPS, allowed=_core.STEPS_ALLOWED)
    allowed = "a non-empty dict of name -> sequence of values"
    if not _args.named("grid", _args.mapping("grid", grid, allowed), allowed):
        raise _args.out_of_range("grid", allowed, grid)
    _controllers.plant_and_controller(plant, controller)
    keys = list(grid)
    spaces = {k: _grid_key(k, controller, plant, model if isinstance(model, Plant) else None) for k in keys}
    values = [_grid_values(k, grid[k]) for k in keys]
    empty = [k for k, v in zip(keys, values) if len(v) == 0]
    if empty:
        raise ParameterError(
            f'every grid entry needs at least one value; grid["{empty[0]}"] has none',
            f'grid["{empty[0]}"]',
            "at least one value",
            [],
        )
    given = None if uncertainty is None else _args.named("uncertainty", uncertainty, UNCERTAINTY_ALLOWED)
    # Every point's results are kept: refuse at once what cannot fit (counted from the
    # numbers of values, before the values are copied, the grid's points built or any run).
    points = math.prod(len(v) for v in values)
    _core.reserve(
        [
            ("grid points x runs", min(points * runs, _args.U64_MAX), _kept_bytes_per_run(plant)),
            ("runs", runs, _core.study_bytes_per_run(plant._core)),
        ]
    )
    plan = SweepPlan(plant, controller, given, keys, spaces, [list(v) for v in values], model)
    plan.warn_unstable_points(stacklevel=3)
    return plan


def sweep(
    plant: Plant,
    controller: Controller,
    grid: Mapping[str, Sequence[Any]],
    runs: int,
    steps: int,
    uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]] = None,
    progress: bool = False,
    **kwargs: Any,
) -> SweepResult:
    """``monte_carlo`` at every point of the Cartesian product of ``grid``.

    Bare keys are the controller's parameters (``controller.params``: for SMPC ``lam,
    gamma, sigma, weight, u_min, u_max``, ...; a name both have, such as ``ReachingLawSMC``'s
    and the ship's ``ts``, is the controller's). A plant parameter ``X`` is written with its
    namespace: ``plant.X`` sets the true plant's value (the controller's model keeps its own,
    the nominal plant or ``model``, unless ``model.X`` is given too), ``model.X`` the model's,
    ``uncertainty.X`` its uncertainty level (a float or an ``smpc_rs.uncertainty``
    distribution, replacing the one in ``uncertainty``; the drawn values are ``param_X``). A
    bare plant parameter is refused, naming the three. The columns of ``to_pandas`` are the
    keys as written. Every grid point runs the same ``runs`` with the same seed, so run ``i``
    sees the same disturbance and plant draw everywhere. Other keyword arguments go to
    ``monte_carlo``. The grid points whose SMPC law makes the loop with the exact model
    unstable are named in one ``analysis.UnstableDesignWarning``.
    """
    model = kwargs.pop("model", None)
    plan = sweep_plan(plant, controller, grid, runs, steps, uncertainty, model)
    points, results = [], []
    bar = _tqdm(plan.count * runs) if _args.flag("progress", progress) else None
    try:
        for study in plan.studies():
            results.append(
                monte_carlo(
                    study.plant,
                    study.controller,
                    steps,
                    runs,
                    uncertainty=study.uncertainty,
                    model=study.model,
                    **kwargs,
                )
            )
            points.append(study.point)
            if bar is not None:
                bar.update(runs)
    finally:
        if bar is not None:
            bar.close()
    return SweepResult(points, results, plan.uncertain)
