"""``monte_carlo`` and ``sweep``: thin wrappers over the Rust engine.

The engine advances batches of runs in lock-step on all cores with the GIL
released; run ``i``'s draws depend only on ``(seed, i)``, so results are
bit-identical across thread counts, batchings and ``first_run`` splits, and
every grid point of a sweep sees the same draws (common random numbers).
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Union

import numpy as np

from . import _args, _core
from ._simulate import Controller, SimulationResult
from .disturbance import as_disturbance
from .exceptions import ParameterError
from .models import Plant, PythonPlant
from .uncertainty import Uncertainty, as_uncertainty

__all__ = ["MonteCarloResult", "SweepResult", "monte_carlo", "sweep", "METRICS"]

#: The most worker threads a study may ask for (each is an OS thread).
MAX_THREADS = 1024

#: Per-run metrics, in the order of ``MonteCarloResult.metrics``.
METRICS = (*_core.METRIC_NAMES, "diverged", "diverged_at", "diverged_reason")


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as exc:  # pragma: no cover - exercised only without pandas
        raise ImportError("to_pandas needs pandas: pip install pandas") from exc
    return pandas


@dataclass(frozen=True)
class MonteCarloResult:
    """Runs ``first_run .. first_run + runs - 1`` of a study.

    ``metrics[name][j]`` and ``params[name][j]`` belong to run ``first_run + j``.
    Window metrics cover ``k in [transient, steps)``; ``max_abs_u`` and
    ``max_abs_eta`` the whole run. A diverged run has NaN metrics, its step in
    ``diverged_at`` (-1 otherwise) and a reason in ``diverged_reason``.
    """

    metrics: dict[str, np.ndarray]
    params: dict[str, np.ndarray]
    trajectories: dict[int, SimulationResult]
    first_run: int
    seed: int
    transient: int

    @property
    def runs(self) -> int:
        return int(self.metrics["rms_error"].shape[0])

    @property
    def run_index(self) -> np.ndarray:
        return np.arange(self.first_run, self.first_run + self.runs, dtype=np.int64)

    def to_pandas(self) -> Any:
        """One row per run: ``run``, the drawn parameters, then the metrics."""
        pd = _pandas()
        columns: dict[str, Any] = {"run": self.run_index}
        columns.update(self.params)
        columns.update(self.metrics)
        return pd.DataFrame(columns)

    def summary(self) -> dict[str, float]:
        """Mean of each numeric metric over the runs that did not diverge, and the diverged fraction."""
        ok = ~self.metrics["diverged"]
        out = {f"mean_{m}": float(np.mean(self.metrics[m][ok])) if ok.any() else math.nan for m in _core.METRIC_NAMES}
        out["diverged_fraction"] = float(np.mean(~ok))
        return out


def _result(d: dict) -> SimulationResult:
    return SimulationResult(**d)


def _spread(name: str, value: Any, n: int) -> list[float]:
    """Half-widths of the initial-state spread: none, one for every component, or one per component."""
    if value is None:
        return []
    if _args.is_real(value):
        return [float(value)] * n
    return _args.vector(name, value).tolist()


def _uncertainty(uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]]) -> list[tuple[str, Uncertainty]]:
    """``(parameter name, distribution)`` pairs, in the order given."""
    if uncertainty is None:
        return []
    levels = _args.mapping("uncertainty", uncertainty, "a dict of parameter name -> level")
    return [(str(k), as_uncertainty(v, f'uncertainty["{k}"]')) for k, v in levels.items()]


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
    x0_spread: Any = None,
    eta0_spread: Any = None,
    divergence_threshold: float = 1e6,
    hf_cutoff: float = 0.25,
) -> MonteCarloResult:
    """Runs ``first_run .. first_run + runs - 1`` of a closed-loop study in Rust on all cores.

    Parameters
    ----------
    plant, controller, steps, reference, x0, eta0, model : as in ``simulate``; ``model``
        defaults to the nominal ``plant`` (the controller never sees the drawn parameters).
    runs : number of runs (``>= 1``).
    disturbance : a float, an array (the same for every run) or an ``smpc_rs.disturbance`` process.
    uncertainty : ``{parameter name: level}``; a float ``rel`` draws ``p * (1 + rel * U(-1, 1))``
        per run, or give an ``smpc_rs.uncertainty`` distribution.
    seed, first_run : run ``i``'s randomness is a pure function of ``(seed, i)``.
    threads : worker threads (``None``: all cores; always 1 for a ``PythonPlant``).
    transient : metrics cover ``k in [transient, steps)``; default ``steps // 2``.
    record : run indices whose full trajectories to keep (``result.trajectories[i]``).
    progress : show a tqdm progress bar.
    measurement_noise : std of white Gaussian noise on each measured ``xi_i``.
    x0_spread, eta0_spread : half-widths of a uniform spread of the initial state (float or per component).
    divergence_threshold : a run stops when ``|xi|``, ``|eta|`` or ``|u|`` exceeds it.
    hf_cutoff : cutoff (cycles per step, in (0, 0.5)) of the ``hf_share`` chattering metric.
    """
    _args.plant_and_controller(plant, controller, model)
    steps = _args.integer("steps", steps)
    runs = _args.integer("runs", runs, min=1)
    seed, first_run = _args.u64("seed", seed), _args.u64("first_run", first_run)
    if threads is not None:
        threads = _args.integer(
            "threads", threads, min=1, max=MAX_THREADS, allowed=f"an integer in [1, {MAX_THREADS}] or None (all cores)"
        )
    transient = steps // 2 if transient is None else _args.integer("transient", transient, min=0)
    recorded = sorted({_args.u64(f"record[{j}]", i) for j, i in enumerate(record)})
    if any(isinstance(p, PythonPlant) for p in (plant, model)):
        threads = 1  # every call into a PythonPlant holds the GIL
    reference = _args.signal("reference", reference)
    x0_list = [0.0] * plant.r if x0 is None else _args.vector("x0", x0).tolist()
    eta0_list = [0.0] * plant.eta_dim if eta0 is None else _args.vector("eta0", eta0).tolist()
    x0_half_widths = _spread("x0_spread", x0_spread, plant.r)
    eta0_half_widths = _spread("eta0_spread", eta0_spread, plant.eta_dim)
    measurement_noise = _args.real("measurement_noise", measurement_noise)
    divergence_threshold = _args.real("divergence_threshold", divergence_threshold)
    hf_cutoff = _args.real("hf_cutoff", hf_cutoff)
    disturbance = as_disturbance(disturbance)
    draws = _uncertainty(uncertainty)

    bar = None
    callback: Optional[Callable[[int], None]] = None
    if progress:
        try:
            from tqdm.auto import tqdm
        except ImportError as exc:
            raise ImportError("progress=True needs tqdm: pip install tqdm") from exc
        bar = tqdm(total=runs, unit="run")

        def callback(done: int) -> None:
            bar.update(done - bar.n)

    try:
        out = _core.monte_carlo(
            plant=plant._core,
            controller=controller,
            steps=steps,
            runs=runs,
            reference=reference,
            x0=x0_list,
            eta0=eta0_list,
            disturbance=disturbance,
            uncertainty=draws,
            measurement_noise=measurement_noise,
            x0_spread=x0_half_widths,
            eta0_spread=eta0_half_widths,
            seed=seed,
            first_run=first_run,
            threads=threads,
            transient=transient,
            divergence_threshold=divergence_threshold,
            record=recorded,
            model=None if model is None else model._core,
            hf_cutoff=hf_cutoff,
            progress=callback,
        )
    finally:
        if bar is not None:
            bar.close()

    reasons = np.array([None, *_core.DIVERGENCE_REASONS], dtype=object)
    metrics = {m: out[m] for m in _core.METRIC_NAMES}
    metrics["diverged"] = out["diverged_at"] >= 0
    metrics["diverged_at"] = out["diverged_at"]
    metrics["diverged_reason"] = reasons[out["reason_code"].astype(np.int64) + 1]
    params = {name: np.ascontiguousarray(out["params"][:, j]) for j, name in enumerate(out["param_names"])}
    trajectories = {int(i): _result(d) for i, d in out["trajectories"]}
    return MonteCarloResult(metrics, params, trajectories, first_run, seed, transient)


@dataclass(frozen=True)
class SweepResult:
    """One ``MonteCarloResult`` per grid point, all with the same runs and draws."""

    points: list[dict[str, Any]]
    results: list[MonteCarloResult] = field(repr=False)

    def to_pandas(self) -> Any:
        """One row per (grid point, run): ``point``, the grid values, then the run's columns."""
        pd = _pandas()
        frames = []
        for p, (point, res) in enumerate(zip(self.points, self.results)):
            df = res.to_pandas()
            for key, value in reversed(list(point.items())):
                df.insert(0, key, [value] * len(df) if isinstance(value, tuple) else value)
            df.insert(0, "point", p)
            frames.append(df)
        return pd.concat(frames, ignore_index=True)

    def aggregate(self) -> Any:
        """One row per grid point: grid values, mean of each metric over non-diverged runs, diverged fraction."""
        pd = _pandas()
        rows = [{"point": p, **point, **res.summary()} for p, (point, res) in enumerate(zip(self.points, self.results))]
        return pd.DataFrame(rows)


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

    Keys naming the controller's parameters (``controller.params``: for SMPC
    ``lam, gamma, sigma, weight, u_min, u_max``) replace them; any other key is a
    plant parameter whose uncertainty level (a float or an ``smpc_rs.uncertainty`` distribution) replaces the one in
    ``uncertainty``. Every grid point runs the same ``runs`` with the same seed,
    so run ``i`` sees the same disturbance and plant draw everywhere. Other
    keyword arguments go to ``monte_carlo``.
    """
    allowed = "a non-empty dict of name -> sequence of values"
    if not _args.mapping("grid", grid, allowed):
        raise _args.out_of_range("grid", allowed, grid)
    _args.plant_and_controller(plant, controller)
    base = controller.params
    keys = list(grid)
    unknown = [k for k in keys if k not in base and k not in plant.params]
    if unknown:
        of_controller = f"a controller parameter ({', '.join(base)})"
        of_plant = f"a parameter of {type(plant).__name__} ({', '.join(plant.params)})"
        raise ParameterError(
            f"grid key {unknown[0]!r} is neither {of_controller} nor {of_plant}",
            "grid",
            f"keys naming {of_controller} or {of_plant}",
            unknown[0],
        )
    values = [list(grid[k]) for k in keys]
    empty = [k for k, v in zip(keys, values) if len(v) == 0]
    if empty:
        raise ParameterError(
            f'every grid entry needs at least one value; grid["{empty[0]}"] has none',
            f'grid["{empty[0]}"]',
            "at least one value",
            [],
        )
    points, results = [], []
    combos = list(itertools.product(*values))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(combos) * runs, unit="run")
    try:
        for combo in combos:
            point = {k: (tuple(float(x) for x in v) if k == "lam" else v) for k, v in zip(keys, combo)}
            ctrl_args = {**base, **{k: v for k, v in point.items() if k in base}}
            ctrl_args["lam"] = list(ctrl_args["lam"])
            unc: dict[str, Any] = dict(uncertainty or {})
            unc.update({k: v for k, v in point.items() if k not in base})
            res = monte_carlo(plant, type(controller)(**ctrl_args), steps, runs, uncertainty=unc, **kwargs)
            points.append({k: (float(v) if isinstance(v, numbers.Real) else v) for k, v in point.items()})
            results.append(res)
            if bar is not None:
                bar.update(runs)
    finally:
        if bar is not None:
            bar.close()
    return SweepResult(points, results)
