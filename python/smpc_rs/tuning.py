"""``tune``: choose a controller's parameters by optimising a statistic of a Monte Carlo study.

Every trial is one ``monte_carlo`` study of the same runs (the same ``seed``: common random
numbers, so two trials differ only by their parameters), scored by the ``objective`` (a
statistic of a per-run metric over the runs, or a callable on the ``MonteCarloResult``) and
checked against the ``constraints``. The optimiser is Optuna's (TPE for one objective,
NSGA-II for several, or the ``sampler`` given): the optional extra ``[tune]``.

Before a trial runs, the stability theory (``smpc_rs.analysis``) prunes the points it proves
unstable: SMPC's one-step law with the exact model, ``weight = 0`` and no input or rate
limits, whose sliding dynamics ``z^2 + gamma z - gamma sigma`` has a pole outside the unit
circle. Nothing else is pruned (under model uncertainty, bounds, a weight or a horizon the
analysis proves nothing, so those points are simulated).
"""

from __future__ import annotations

import inspect
import math
import numbers
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Union

import numpy as np

from . import _args, _controllers, _core
from ._keywords import keywords_checked, refuse_unknown
from ._montecarlo import MonteCarloResult, _pandas, check_monte_carlo, monte_carlo, percentile
from ._simulate import Controller
from .analysis import quiet_design_warnings, unstable_design
from .exceptions import ParameterError
from .models import Plant
from .surface import surface_from_poles

__all__ = ["Objective", "Trials", "TuneResult", "Validation", "provably_unstable", "tune"]

#: The statistics an objective or constraint string may name before its ``:``; ``p<q>`` is the
#: ``q``-th percentile (``p95``), ``q`` in [0, 100].
STATISTICS = ("mean", "median", "max", "min", "std")
STATISTICS_ALLOWED = "'<statistic>:<metric>' (statistic mean, median, max, min, std or p<q> such as p95)"
#: The space key whose entries are the surface's poles (``lam`` is built from them).
POLES = "poles"
#: Arguments of ``monte_carlo`` that ``tune`` sets itself.
_OWN = ("plant", "controller", "steps", "runs", "seed", "threads", "progress", "record")


def _optuna() -> Any:
    try:
        import optuna
    except ImportError as exc:  # pragma: no cover - exercised only without optuna
        raise ImportError("tune needs optuna: pip install 'smpc_rs[tune]' (or pip install optuna)") from exc
    return optuna


# ---------------------------------------------------------------- objectives and constraints


@dataclass(frozen=True)
class Objective:
    """A statistic of a per-run metric over a study's runs, ``"p95:settling_time"``, or
    ``"diverged_fraction"``. A diverged run counts as ``+inf`` (the worst value) in every
    statistic, so that a point cannot win by losing runs."""

    name: str
    statistic: str
    metric: str

    @classmethod
    def parse(cls, what: str, text: Any) -> Objective:
        """``text`` checked; ``what`` names it in errors (``objective``, ``constraints["..."]``)."""
        if not isinstance(text, str):
            raise _args.wrong_type(what, STATISTICS_ALLOWED + ", 'diverged_fraction' or a callable", text)
        if text == "diverged_fraction":
            return cls(text, "fraction", "diverged")
        statistic, sep, metric = text.partition(":")
        if not sep or metric not in _core.METRIC_NAMES or not _is_statistic(statistic):
            allowed = f"{STATISTICS_ALLOWED} of a metric ({', '.join(_core.METRIC_NAMES)}), or 'diverged_fraction'"
            stats = {*STATISTICS, *([statistic] if _is_statistic(statistic) else [])}
            names = [f"{s}:{m}" for s in sorted(stats) for m in _core.METRIC_NAMES]
            raise _args.out_of_range(what, allowed, text, [*names, "diverged_fraction"])
        return cls(text, statistic, metric)

    def __call__(self, mc: MonteCarloResult) -> float:
        """The statistic over ``mc``'s runs."""
        diverged = mc.metrics["diverged"]
        if self.metric == "diverged":
            return float(np.mean(diverged))
        values = np.where(diverged, math.inf, mc.metrics[self.metric])
        if self.statistic.startswith("p"):
            return percentile(values, float(self.statistic[1:]))
        if np.isnan(values).any():
            return math.nan
        if self.statistic == "std":
            return float(np.std(values)) if np.isfinite(values).all() else math.inf
        return float(getattr(np, self.statistic)(values))


def _is_statistic(text: str) -> bool:
    if text in STATISTICS:
        return True
    if not text.startswith("p"):
        return False
    try:
        q = float(text[1:])
    except ValueError:
        return False
    return 0.0 <= q <= 100.0


Score = Callable[[MonteCarloResult], float]


def _objectives(objective: Any) -> list[tuple[str, Score]]:
    """``(name, score)`` per objective: one, or several for a Pareto front."""
    many = isinstance(objective, (list, tuple))
    items = list(objective) if many else [objective]
    if many and not items:
        raise _args.out_of_range("objective", "a non-empty list of objectives", objective)
    out: list[tuple[str, Score]] = []
    for i, item in enumerate(items):
        what = f"objective[{i}]" if many else "objective"
        if callable(item) and not isinstance(item, str):
            out.append((getattr(item, "__name__", what), item))
        else:
            parsed = Objective.parse(what, item)
            out.append((parsed.name, parsed))
    names = [n for n, _ in out]
    twice = [n for n in names if names.count(n) > 1]
    if twice:
        raise _args.out_of_range("objective", "objectives with different names", twice[0])
    return out


def _constraints(constraints: Any) -> list[tuple[Objective, float]]:
    """``(statistic, upper bound)`` pairs: a trial is feasible when every statistic is at most its bound."""
    if constraints is None:
        return []
    given = _args.named("constraints", constraints, "a dict of '<statistic>:<metric>' -> upper bound")
    out = []
    for key, bound in given.items():
        what = f'constraints["{key}"]'
        out.append((Objective.parse(f"constraints key {key!r}", key), _args.finite(what, bound)))
    return out


# ---------------------------------------------------------------- the space


@dataclass(frozen=True)
class _Dimension:
    """One tuned value: Optuna's name for it, its kind and range."""

    name: str
    kind: str  # "float", "log", "int", "choice"
    low: Any = None
    high: Any = None
    step: int = 1
    choices: tuple = ()

    def suggest(self, trial: Any) -> Any:
        if self.kind == "float":
            return trial.suggest_float(self.name, self.low, self.high)
        if self.kind == "log":
            return trial.suggest_float(self.name, self.low, self.high, log=True)
        if self.kind == "int":
            return trial.suggest_int(self.name, self.low, self.high, step=self.step)
        return self.choices[trial.suggest_categorical(self.name, list(range(len(self.choices))))]


SPACE_ALLOWED = "(lo, hi), ('log', lo, hi) with 0 < lo, range(...) for an integer, or a list of choices"


def _dimension(name: str, spec: Any, integer: bool, what: str) -> _Dimension:
    """The dimension a space entry describes; ``integer``: the parameter takes integers only."""
    if isinstance(spec, range):
        if len(spec) == 0:
            raise _args.out_of_range(what, "a non-empty range", spec)
        if spec.step < 0:
            raise _args.out_of_range(what, "a range with a positive step", spec)
        return _Dimension(name, "int", spec[0], spec[-1], spec.step)
    if isinstance(spec, list):
        if not spec:
            raise _args.out_of_range(what, "a non-empty list of choices", spec)
        return _Dimension(name, "choice", choices=tuple(tuple(c) if isinstance(c, list) else c for c in spec))
    if isinstance(spec, tuple) and len(spec) in (2, 3):
        log = len(spec) == 3
        if log and spec[0] != "log":
            raise _args.out_of_range(what, SPACE_ALLOWED, spec)
        lo, hi = (_args.finite(what, v) for v in spec[-2:])
        if not lo < hi:
            raise _args.out_of_range(what, "(lo, hi) with lo < hi", spec)
        if log and not lo > 0:
            raise _args.out_of_range(what, "('log', lo, hi) with 0 < lo < hi", spec)
        if integer:
            raise _args.out_of_range(what, f"range(...) ({name} is an integer)", spec)
        return _Dimension(name, "log" if log else "float", lo, hi)
    raise _args.wrong_type(what, SPACE_ALLOWED, spec)


@dataclass(frozen=True)
class _Space:
    """The checked space: the controller's dimensions by parameter, and the poles'."""

    params: dict[str, _Dimension]
    poles: list[_Dimension]

    def point(self, trial: Any) -> dict[str, Any]:
        """The controller parameters of a trial (``lam`` from the poles, if tuned)."""
        values = {name: dim.suggest(trial) for name, dim in self.params.items()}
        if self.poles:
            poles = [dim.suggest(trial) for dim in self.poles]
            values["lam"] = surface_from_poles(poles)
        if "lam" in values:
            values["lam"] = list(values["lam"])
        return values


def _space(space: Any, controller: Controller, r: int) -> _Space:
    given = _args.named("space", space, "a non-empty dict of controller parameter -> range")
    if not given:
        raise _args.out_of_range("space", "a non-empty dict of controller parameter -> range", space)
    base = controller.params
    unknown = [k for k in given if k not in base and k != POLES]
    if unknown:
        allowed = f"{POLES!r} or a parameter of {type(controller).__name__} ({', '.join(base)})"
        problem = f"space key {unknown[0]!r} is not {allowed}" + _args.did_you_mean(unknown[0], [POLES, *base])
        raise ParameterError(problem, "space", allowed, unknown[0])
    if POLES in given and "lam" in given:
        raise ParameterError(
            "space has both 'poles' and 'lam': the poles give lam", "space", "'poles' or 'lam', not both", "lam"
        )
    params = {}
    for key, spec in given.items():
        if key == POLES:
            continue
        integer = isinstance(base[key], int) and not isinstance(base[key], bool)
        params[key] = _dimension(key, spec, integer, f'space["{key}"]')
    poles: list[_Dimension] = []
    if POLES in given:
        spec = given[POLES]
        specs = spec if isinstance(spec, list) and spec and isinstance(spec[0], tuple) else [spec]
        if len(specs) != r - 1:
            raise ParameterError(
                f'space["poles"] must give r - 1 = {r - 1} poles (one range, or a list of ranges), got {len(specs)}',
                'space["poles"]',
                f"{r - 1} ranges",
                spec,
            )
        for i, s in enumerate(specs):
            what = f'space["poles"][{i}]' if len(specs) > 1 else 'space["poles"]'
            dim = _dimension(f"pole_{i}", s, False, what)
            ends = dim.choices if dim.kind == "choice" else (dim.low, dim.high)
            if not all(_args.is_real(v) and abs(float(v)) < 1 for v in ends):
                raise _args.out_of_range(what, "real poles strictly inside the unit circle, in (-1, 1)", s)
            poles.append(dim)
    return _Space(params, poles)


# ---------------------------------------------------------------- pruning


@keywords_checked
def provably_unstable(controller: Controller, exact_model: bool) -> Optional[str]:
    """Why ``smpc_rs.analysis`` proves the closed loop unstable, or ``None`` where it does not.

    The analysis applies to SMPC's one-step law (``horizon = 1``) with ``weight = 0``, no input
    or rate limits and the exact model (``exact_model``: no ``model``, no uncertainty, no
    measurement noise): the sliding variable then obeys ``s(k+1) + gamma s(k) - gamma sigma
    s(k-1) = v(k)``, unstable when a root of ``z^2 + gamma z - gamma sigma`` lies outside the
    unit circle (on it, ``|z| = 1``, it is not proven: the response may stay bounded).

    Examples
    --------
    >>> import smpc_rs as sr
    >>> from smpc_rs.tuning import provably_unstable
    >>> with sr.analysis.quiet_design_warnings():
    ...     law = sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5)
    >>> provably_unstable(law, exact_model=True)[:67]
    'the poles of z^2 + gamma z - gamma sigma (gamma = 0.9, sigma = 0.5)'
    >>> provably_unstable(law, exact_model=False) is None
    True
    """
    if not (exact_model and isinstance(controller, _core.SMPC)):
        return None
    return unstable_design(controller.params)


# ---------------------------------------------------------------- the result


@dataclass(frozen=True)
class Validation:
    """The tuned point re-run on fresh runs: its objective and constraint ``values`` there, the
    ``tuned`` values they compare with, and the study."""

    values: dict[str, float]
    tuned: dict[str, float]
    result: MonteCarloResult

    def __repr__(self) -> str:
        rows = [f"  {k:<24}{self.values[k]:>12.4g}{self.tuned[k]:>12.4g}" for k in self.values]
        return "\n".join([f"Validation ({self.result.runs} fresh runs, seed {self.result.seed})"] + rows)


@dataclass(frozen=True, repr=False)
class TuneResult:
    """What ``tune`` found.

    ``print(result)`` shows the trials, the objective and the best point.

    Attributes
    ----------
    study : optuna.Study
        Optuna's study of the trials.
    results : dict of int to MonteCarloResult
        Each completed trial's study, by trial number.
    objectives : list of str
        The objectives' names (``"p95:settling_time"``; a callable's name).
    constraint_names : list of str
        The constraints' names.
    base : SMPC or a baseline
        The starting controller.
    tuned : tuple of str
        The controller parameters the space tunes (``lam`` for ``"poles"``).
    best, controller, pareto, trials, best_trial
        The best point, its controller, the Pareto front, one row per trial, and Optuna's
        trial of the best point (properties below).
    """

    study: Any
    results: dict[int, MonteCarloResult]
    objectives: list[str]
    constraint_names: list[str]
    base: Controller
    tuned: tuple[str, ...]
    _scores: list[tuple[str, Score]] = field(repr=False)
    _constraints: list[tuple[Objective, float]] = field(repr=False)
    _study_args: dict[str, Any] = field(repr=False)

    def _feasible(self) -> list[Any]:
        """The completed trials that meet every constraint."""
        return [t for t in self.study.trials if t.state.name == "COMPLETE" and t.user_attrs["feasible"]]

    @property
    def best(self) -> dict[str, Any]:
        """The tuned parameters of the best feasible trial (single objective: the lowest value;
        several: the first trial of the Pareto front). ``ParameterError`` if no trial is feasible."""
        if len(self.objectives) > 1:
            front = self.pareto
            if not front:
                raise self._none_feasible()
            return {k: front[0][k] for k in self.tuned}
        feasible = [t for t in self._feasible() if not math.isnan(t.values[0])]
        if not feasible:
            raise self._none_feasible()
        best = min(feasible, key=lambda t: (t.values[0], t.number))
        return dict(best.user_attrs["point"])

    def _none_feasible(self) -> ParameterError:
        return ParameterError(
            f"no trial of {len(self.study.trials)} met the constraints "
            f"({', '.join(self.constraint_names) or 'none'}) with a finite objective",
            "constraints",
            "constraints some trial meets",
            self.constraint_names,
        )

    @property
    def controller(self) -> Controller:
        """The given controller with the best parameters."""
        params = {**self.base.params, **self.best}
        return type(self.base)(**params)

    @property
    def pareto(self) -> list[dict[str, Any]]:
        """The feasible trials no other feasible trial beats in every objective: per trial its
        tuned parameters, ``trial`` and objective values, ordered by the first objective. A
        point tried more than once (NSGA-II repeats points; every trial runs the same runs,
        so a repeat has the same values) is listed once, as its first trial."""
        trials = [t for t in self._feasible() if not any(math.isnan(v) for v in t.values)]
        front, seen = [], set()
        for t in sorted(trials, key=lambda t: t.number):
            a = np.array(t.values)
            point = repr(sorted(t.user_attrs["point"].items()))
            if point in seen:
                continue
            if not any(np.all(np.array(o.values) <= a) and np.any(np.array(o.values) < a) for o in trials):
                front.append(t)
                seen.add(point)
        front.sort(key=lambda t: (tuple(t.values), t.number))
        return [{"trial": t.number, **t.user_attrs["point"], **dict(zip(self.objectives, t.values))} for t in front]

    @property
    def trials(self) -> Trials:
        """One row per trial (``.trials.to_pandas()``): ``trial``, ``state`` (``COMPLETE``,
        ``PRUNED``), the tuned parameters (``lam`` as a tuple), the objectives, the constraint
        statistics, ``feasible``, ``pruned_reason`` and ``seconds`` (the trial's study)."""
        rows = Trials()
        for t in self.study.trials:
            point = t.user_attrs.get("point", {})
            row: dict[str, Any] = {"trial": t.number, "state": t.state.name}
            row.update({k: tuple(v) if isinstance(v, list) else v for k, v in point.items()})
            values = t.values if t.values is not None else [math.nan] * len(self.objectives)
            row.update(dict(zip(self.objectives, values)))
            row.update(t.user_attrs.get("constraints", {name: math.nan for name in self.constraint_names}))
            row["feasible"] = bool(t.user_attrs.get("feasible", False))
            row["pruned_reason"] = t.user_attrs.get("pruned_reason", "")
            row["seconds"] = t.user_attrs.get("seconds", math.nan)
            rows.append(row)
        return rows

    @keywords_checked
    def validate(self, runs: int, seed: Optional[int] = None) -> Validation:
        """The best point on ``runs`` fresh runs (out of sample): the objectives and constraint
        statistics there, beside the tuned ones. ``seed`` defaults to the tuning seed + 1 and
        must differ from it (the same seed would re-run the tuning's own runs).

        Examples
        --------
        >>> v = result.validate(1000)  # doctest: +SKIP
        >>> v.values["p95:settling_time"], v.tuned["p95:settling_time"]  # doctest: +SKIP
        """
        tuned_seed = self._study_args["seed"]
        seed = tuned_seed + 1 if seed is None else _args.u64("seed", seed)
        if seed == tuned_seed:
            raise _args.out_of_range("seed", f"a seed other than the tuning seed {tuned_seed} (fresh runs)", seed)
        args = {**_without(self._study_args, "runs"), "seed": seed}
        mc = monte_carlo(controller=self.controller, runs=_args.size("runs", runs, min=1), **args)
        values = {name: float(score(mc)) for name, score in self._scores}
        values.update({c.name: c(mc) for c, _ in self._constraints})
        best = self.best_trial
        tuned = dict(zip(self.objectives, best.values))
        tuned.update(best.user_attrs["constraints"])
        return Validation(values, tuned, mc)

    @property
    def best_trial(self) -> Any:
        """Optuna's ``FrozenTrial`` of :attr:`best` (its ``values``, ``user_attrs["constraints"]``)."""
        point = self.best
        return next(t for t in self._feasible() if t.user_attrs["point"] == point)

    @keywords_checked
    def plot(self, references: Optional[Mapping[str, Controller]] = None) -> Any:
        """The objective by trial (the running best drawn over it); with two objectives also the
        trials in the objectives' plane, the Pareto front joined. ``references`` (name ->
        controller, e.g. the hand-picked and the paper's settings) are run on the tuning's runs
        and marked. Returns ``Plot(figure, axes)``. Needs matplotlib (``[plot]``)."""
        from .plotting import plot_tuning

        marks = {}
        for name, ctrl in (references or {}).items():
            mc = monte_carlo(controller=ctrl, runs=self._study_args["runs"], **_without(self._study_args, "runs"))
            marks[str(name)] = [float(score(mc)) for _, score in self._scores]
        return plot_tuning(self, marks)

    def __repr__(self) -> str:
        counts: dict[str, int] = {}
        for t in self.study.trials:
            counts[t.state.name] = counts.get(t.state.name, 0) + 1
        states = ", ".join(f"{n} {s}" for s, n in counts.items())
        lines = [f"TuneResult: {len(self.study.trials)} trials ({states})"]
        lines.append(f"  objective: {', '.join(self.objectives)}")
        if self.constraint_names:
            lines.append(f"  constraints: {', '.join(self.constraint_names)}")
        try:
            if len(self.objectives) == 1:
                t = self.best_trial
                lines.append(f"  best (trial {t.number}): {self.objectives[0]} = {t.values[0]:.4g}")
                lines.append("    " + ", ".join(f"{k} = {_short(v)}" for k, v in self.best.items()))
            else:
                lines.append(f"  Pareto front: {len(self.pareto)} trials")
        except ParameterError:
            lines.append("  no feasible trial")
        return "\n".join(lines)


def _short(value: Any) -> str:
    """A parameter as ``print(result)`` shows it: floats to 6 significant digits (the
    sampler's last digits differ between numpy versions; ``.best`` has the exact values)."""
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return str(value)


class Trials(list):
    """``TuneResult.trials``: one dict per trial, in trial order."""

    def to_pandas(self) -> Any:
        """The trials as a ``pandas.DataFrame``, one row per trial."""
        return _pandas().DataFrame(list(self))


def _without(d: dict[str, Any], *keys: str) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k not in keys}


# ---------------------------------------------------------------- tune


def tune(
    plant: Plant,
    controller: Controller,
    space: Mapping[str, Any],
    objective: Union[str, Score, Sequence[Union[str, Score]]],
    runs: int,
    steps: int,
    *,
    constraints: Optional[Mapping[str, float]] = None,
    trials: int = 200,
    seed: int = 0,
    sampler: Any = None,
    threads: Optional[int] = None,
    progress: bool = False,
    parallel_trials: int = 1,
    **monte_carlo_args: Any,
) -> TuneResult:
    """Chooses ``controller``'s parameters in ``space`` to minimise ``objective`` over a Monte
    Carlo study of ``runs`` runs of ``steps`` steps, with Optuna.

    Every trial runs ``monte_carlo(plant, <controller at the trial's point>, steps, runs,
    seed=seed, **monte_carlo_args)``: the same runs (common random numbers), so trials differ
    only by their parameters. Points that ``smpc_rs.analysis`` proves unstable are pruned
    before they run (see :func:`provably_unstable`); no other point is.

    Parameters
    ----------
    plant : Plant
        The true plant (``uncertainty=`` in ``monte_carlo_args`` draws its parameters per run).
    controller : SMPC or a baseline
        The starting controller: its parameters outside ``space`` stay as they are.
    space : dict
        Controller parameter -> ``(lo, hi)`` (uniform), ``("log", lo, hi)`` (log-uniform,
        ``0 < lo``), ``range(a, b[, step])`` (an integer parameter such as ``horizon``) or a
        list of choices; ``"poles"`` -> the surface's poles, one range for ``r = 2`` or a list
        of ``r - 1`` ranges, each within (-1, 1): ``lam = surface_from_poles(poles)``
        (a pole ``p`` is an error that decays like ``p^k``, time constant ``-ts / ln p``).
    objective : str, callable or list
        ``"<statistic>:<metric>"`` (statistic ``mean``, ``median``, ``max``, ``min``, ``std`` or
        ``p<q>`` such as ``p95``; metric one of ``monte_carlo``'s, e.g. ``"p95:settling_time"``,
        ``"mean:rms_error"``, ``"max:tv_u"``), ``"diverged_fraction"``, or a callable taking
        the ``MonteCarloResult`` and returning a float; minimised. A diverged run counts as
        ``+inf`` in every statistic. A list of them gives a Pareto front (NSGA-II by default).
    runs, steps : int
        The study of every trial.
    constraints : dict, optional
        ``"<statistic>:<metric>"`` or ``"diverged_fraction"`` -> upper bound, e.g.
        ``{"diverged_fraction": 0.0, "p95:overshoot": 0.1}``: a trial is feasible when every
        statistic is at most its bound (the samplers are told, and ``best`` is feasible).
    trials : int
        Number of trials (pruned ones included).
    seed : int
        The runs' seed (every trial's) and the default sampler's.
    sampler : optuna.samplers.BaseSampler, optional
        Default: ``TPESampler(seed=seed)`` for one objective, ``NSGAIISampler(seed=seed)`` for
        several, both told the constraints.
    threads : int, optional
        Worker threads of each trial's study (``None``: all cores).
    progress : bool
        Show a progress bar over the trials.
    parallel_trials : int
        Trials run at once, in batches: the sampler proposes ``parallel_trials`` points, they run
        concurrently (each study on ``threads`` threads; give ``threads=1`` for one core per
        trial), and their results are reported in trial order, so a tune stays reproducible
        for a given ``parallel_trials`` (a different batch size proposes different points).
    **monte_carlo_args
        The other arguments of ``monte_carlo`` (``reference``, ``x0``, ``disturbance``,
        ``uncertainty``, ``settling_band_abs``, ...).

    Returns
    -------
    TuneResult
        ``.best``, ``.controller``, ``.trials.to_pandas()``, ``.pareto``, ``.plot()``,
        ``.validate(runs, seed)``.

    Raises
    ------
    ImportError
        Without Optuna (the ``[tune]`` extra), saying so.
    ParameterError
        If an argument is out of its range: an unknown parameter or statistic in ``space``,
        ``objective`` or ``constraints``, a range outside what the controller allows, an
        argument ``tune`` sets itself (``seed``, ``runs``, ...) in ``monte_carlo_args``;
        every ``monte_carlo`` argument is checked before the first trial runs.
    ArgumentTypeError
        If an argument has the wrong type.

    See Also
    --------
    TuneResult.validate : the best point on fresh runs.
    sweep : every point of a grid, when the grid is small.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> ship = sr.models.ShipCourse(ts=1.0)
    >>> law = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6)
    >>> res = sr.tune(ship, law, {"poles": (0.8, 0.97), "gamma": (-0.9, 0.9)}, "p95:settling_time",
    ...               runs=20, steps=300, trials=10, reference=0.2, uncertainty={"K": 0.2},
    ...               settling_band_abs=0.01, constraints={"diverged_fraction": 0.0})
    >>> sorted(res.best)
    ['gamma', 'lam']
    """
    tuning = _prepare(
        plant, controller, space, objective, runs, steps, constraints, trials, seed, sampler, threads, monte_carlo_args
    )
    workers = _args.integer("parallel_trials", parallel_trials, min=1, max=_MAX_PARALLEL)
    show = _args.flag("progress", progress)

    def optimize(study: Any) -> None:
        if workers == 1:
            study.optimize(
                lambda t: tuning.evaluate(t, tuning.propose(t)), n_trials=tuning.trials, show_progress_bar=show
            )
            return
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(workers) as pool:
            _optimize_in_batches(tuning, study, workers, show, lambda jobs: pool.map(tuning.outcome, jobs))

    return tuning.run(optimize)


#: The most trials run at once (each is an OS thread driving a study, or a batch of tasks).
_MAX_PARALLEL = 256

#: A trial's end as a batch reports it: Optuna's state, the objective value(s), the exception.
Outcome = tuple[Any, Any, Optional[BaseException]]


@dataclass
class _Tuning:
    """A checked tune: what proposes a trial's controller, prunes it and scores its study
    (``tune`` and ``tune_distributed`` share it; only where the studies run differs)."""

    optuna: Any
    controller: Controller
    scores: list[tuple[str, Score]]
    limits: list[tuple[Objective, float]]
    dims: _Space
    study_args: dict[str, Any]
    checked: dict[str, Any]
    exact: bool
    trials: int
    sampler: Any
    results: dict[int, MonteCarloResult] = field(default_factory=dict)

    def propose(self, trial: Any) -> Controller:
        """The trial's controller (the sampler's draws, so in trial order)."""
        point = self.dims.point(trial)
        trial.set_user_attr("point", point)
        with quiet_design_warnings():  # an unstable point is pruned, not warned about
            return type(self.controller)(**{**self.controller.params, **point})

    def pruned(self, trial: Any, ctrl: Controller) -> Optional[str]:
        """Why the analysis proves ``ctrl`` unstable (recorded on the trial), or ``None``."""
        why = provably_unstable(ctrl, self.exact)
        if why is not None:
            trial.set_user_attr("pruned_reason", why)
        return why

    def score(self, trial: Any, mc: MonteCarloResult, seconds: float) -> Union[float, list[float]]:
        """Records the trial's study ``mc`` (run in ``seconds``), its constraint statistics and
        feasibility, and returns its objective value(s)."""
        trial.set_user_attr("seconds", seconds)
        self.results[trial.number] = mc
        stats = {c.name: _score(f"constraints key {c.name!r}", c, mc) for c, _ in self.limits}
        trial.set_user_attr("constraints", stats)
        trial.set_user_attr("feasible", all(stats[c.name] <= bound for c, bound in self.limits))
        for c, bound in self.limits:
            # Optuna's samplers read these: feasible where every one is <= 0.
            trial.set_constraint(c.name, stats[c.name] - bound)
        values = [_score(f"objective {name!r}", score, mc) for name, score in self.scores]
        return values[0] if len(values) == 1 else values

    def evaluate(self, trial: Any, ctrl: Controller) -> Union[float, list[float]]:
        """The trial's study run here and scored, or ``TrialPruned``."""
        why = self.pruned(trial, ctrl)
        if why is not None:
            raise self.optuna.TrialPruned(why)
        t0 = time.perf_counter()
        mc = monte_carlo(controller=ctrl, **self.study_args)
        return self.score(trial, mc, time.perf_counter() - t0)

    def outcome(self, job: tuple[Any, Controller]) -> Outcome:
        """``evaluate`` of a ``(trial, controller)`` job as an outcome (an error is returned, to
        be told as failed and then raised)."""
        trial, ctrl = job
        state = self.optuna.trial.TrialState
        try:
            return state.COMPLETE, self.evaluate(trial, ctrl), None
        except self.optuna.TrialPruned:
            return state.PRUNED, None, None
        except Exception as exc:
            return state.FAIL, None, exc

    def run(self, optimize: Callable[[Any], None]) -> TuneResult:
        """A new study, ``optimize(study)`` (Optuna's logging quiet), and the result."""
        optuna = self.optuna
        verbosity = optuna.logging.get_verbosity()
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        try:
            study = optuna.create_study(directions=["minimize"] * len(self.scores), sampler=self.sampler)
            optimize(study)
        finally:
            optuna.logging.set_verbosity(verbosity)
        return TuneResult(
            study,
            self.results,
            [name for name, _ in self.scores],
            [c.name for c, _ in self.limits],
            self.controller,
            tuple([*self.dims.params, *(["lam"] if self.dims.poles else [])]),
            self.scores,
            self.limits,
            self.study_args,
        )


def _prepare(
    plant: Plant,
    controller: Controller,
    space: Mapping[str, Any],
    objective: Any,
    runs: int,
    steps: int,
    constraints: Optional[Mapping[str, float]],
    trials: int,
    seed: int,
    sampler: Any,
    threads: Optional[int],
    monte_carlo_args: dict[str, Any],
) -> _Tuning:
    """``tune``'s arguments checked (every check ``monte_carlo`` makes, at the starting
    controller, before any trial runs) and its sampler chosen."""
    optuna = _optuna()
    _controllers.plant_and_controller(plant, controller)
    scores = _objectives(objective)
    limits = _constraints(constraints)
    dims = _space(space, controller, plant.r)
    trials = _args.integer("trials", trials, min=1, max=_args.I64_MAX)
    seed = _args.u64("seed", seed)
    # Refused before any trial, under monte_carlo's name (the package's one rule).
    known = inspect.signature(monte_carlo).parameters
    refuse_unknown("monte_carlo", known, {k: v for k, v in monte_carlo_args.items() if k not in known})
    own = [k for k in monte_carlo_args if k in _OWN]
    if own:
        raise ParameterError(
            f"monte_carlo argument {own[0]!r} is tune's own: give it to tune (or not at all)",
            own[0],
            "an argument of monte_carlo other than " + ", ".join(_OWN),
            monte_carlo_args[own[0]],
        )
    study_args: dict[str, Any] = dict(plant=plant, steps=steps, seed=seed, threads=threads, **monte_carlo_args)
    checked = check_monte_carlo(controller=controller, runs=runs, **study_args)
    study_args["runs"] = checked["runs"]
    exact = (
        monte_carlo_args.get("model") is None
        and not monte_carlo_args.get("uncertainty")
        and not monte_carlo_args.get("measurement_noise", 0.0)
    )
    if sampler is None:
        make = optuna.samplers.TPESampler if len(scores) == 1 else optuna.samplers.NSGAIISampler
        sampler = make(seed=seed % 2**32)
    return _Tuning(optuna, controller, scores, limits, dims, study_args, checked, exact, trials, sampler)


def _optimize_in_batches(
    tuning: _Tuning,
    study: Any,
    workers: int,
    progress: bool,
    run_batch: Callable[[list[tuple[Any, Controller]]], Iterable[Outcome]],
) -> None:
    """``tuning.trials`` trials, ``workers`` at a time: ask a batch and draw its points in trial
    order, ``run_batch`` them (outcomes in trial order, wherever the studies run), tell the
    outcomes in trial order; an error ends the tune once it is told."""
    bar = _tqdm_trials(tuning.trials) if progress else None
    try:
        done = 0
        while done < tuning.trials:
            batch = [study.ask() for _ in range(min(workers, tuning.trials - done))]
            jobs = [(trial, tuning.propose(trial)) for trial in batch]
            for trial, (state, values, exc) in zip(batch, run_batch(jobs)):
                study.tell(trial, values, state=state)
                if exc is not None:
                    raise exc
            done += len(batch)
            if bar is not None:
                bar.update(len(batch))
    finally:
        if bar is not None:
            bar.close()


def _tqdm_trials(total: int) -> Any:
    from ._montecarlo import _tqdm

    bar = _tqdm(total)
    bar.unit = "trial"
    return bar


def _score(what: str, score: Score, mc: MonteCarloResult) -> float:
    """``score(mc)``, a float that is not NaN; ``what`` names the objective or constraint."""
    value = score(mc)
    if not isinstance(value, numbers.Real):
        raise _args.wrong_type(what, "a callable returning a float", value)
    value = float(value)
    if math.isnan(value):
        raise ParameterError(
            f"{what} is NaN at a trial: a metric undefined for these runs (settling_time and "
            "overshoot are relative to each run's reference step, which is zero here: give settling_band_abs=...)",
            what.split(" ")[0],
            "a statistic defined for the study's runs",
            value,
        )
    return value
