"""Studies larger than one machine: split the runs of ``monte_carlo`` (and of every grid
point of ``sweep``, and of every trial of ``tune``) into chunks by ``first_run`` and hand
them to an executor: a
``dask.distributed.Client``, a ``concurrent.futures`` pool, or anything with
``submit(fn, *args, **kwargs)`` returning a future with ``.result()``. Because run ``i``
depends only on ``(seed, i)``, the concatenated result equals one ``monte_carlo`` (or
``sweep``) call bit for bit, and ``tune_distributed`` equals ``tune`` (the same trials, points
and values for the same seed and ``parallel_trials``). Every argument is checked here, as the local call checks it,
before anything is submitted.

Plants, controllers and disturbances pickle (a ``PythonPlant`` only if its callables
do). Use process pools with the ``spawn`` start method: a forked child inherits a
dead rayon pool.

On the first chunk that raises (found at once on ``concurrent.futures`` pools, in run order
elsewhere), and on ``KeyboardInterrupt`` (or any exception) while
submitting or waiting, every chunk the helper submitted and that has not finished is
cancelled before the exception propagates: through the executor's ``cancel(futures)`` where
it has one (a Dask ``Client``), else each future's ``cancel()``. A chunk not yet started
then never starts; one already running runs to its end on its worker (the engine takes
no stop request from another thread), so a ``with pool:`` block waits at most for the
chunks running at that moment.
"""

from __future__ import annotations

import concurrent.futures as cf
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any, Optional, Union

import numpy as np

from . import _args
from ._keywords import keywords_checked
from ._montecarlo import (
    MonteCarloResult,
    SweepResult,
    _tqdm,
    check_monte_carlo,
    monte_carlo,
    sweep_plan,
)
from .exceptions import MismatchError, ParameterError
from .tuning import _MAX_PARALLEL, Outcome, TuneResult, _optimize_in_batches, _prepare
from .uncertainty import Uncertainty

__all__ = ["concat", "monte_carlo_distributed", "sweep_distributed", "tune_distributed"]

#: How many tasks a study is split into when ``chunk_runs`` is not given.
DEFAULT_TASKS = 8


@keywords_checked
def concat(parts: Sequence[MonteCarloResult]) -> MonteCarloResult:
    """Consecutive chunks of one study (``first_run`` contiguous, same seed) as one result."""
    if not (_args.is_collection(parts) and all(isinstance(p, MonteCarloResult) for p in parts)):
        raise _args.wrong_type("parts", "a sequence of MonteCarloResult", parts)
    parts = list(parts)
    if not parts:
        raise ParameterError("concat needs at least one result", "parts", "at least one result", len(parts))
    for a, b in zip(parts, parts[1:]):
        if b.first_run != a.first_run + a.runs or b.seed != a.seed or b.transient != a.transient:
            raise MismatchError(
                f"results must be consecutive chunks of one study: runs [{a.first_run}, {a.first_run + a.runs}) "
                f"are followed by a chunk starting at {b.first_run} (seed {b.seed} vs {a.seed})"
            )
    first = parts[0]
    metrics = {k: np.concatenate([p.metrics[k] for p in parts]) for k in first.metrics}
    params = {k: np.concatenate([p.params[k] for p in parts]) for k in first.params}
    trajectories = {i: t for p in parts for i, t in p.trajectories.items()}
    return MonteCarloResult(metrics, params, trajectories, first.first_run, first.seed, first.transient)


def _chunk_runs(chunk_runs: Optional[int], runs: int, studies: int) -> int:
    """``chunk_runs`` checked, or by default the runs of all ``studies`` split into
    ``DEFAULT_TASKS`` tasks (one study is never split coarser than whole)."""
    if chunk_runs is not None:
        return _args.integer("chunk_runs", chunk_runs, min=1)
    return min(runs, max(1, -(-runs * studies // DEFAULT_TASKS)))


def _executor(executor: Any) -> Any:
    if not hasattr(executor, "submit"):
        raise _args.wrong_type("executor", "an object with a submit(fn, *args, **kwargs) method", executor)
    return executor


def _submit(
    executor: Any,
    plant: Any,
    controller: Any,
    steps: int,
    checked: dict[str, Any],
    chunk_runs: int,
    kwargs: dict[str, Any],
    submitted: list[Any],
) -> list[Any]:
    """Submits one study, checked by ``check_monte_carlo``, as chunks of ``chunk_runs`` runs by
    ``first_run``; each chunk records the ``record`` indices it holds and shows no progress
    bar (a worker's stderr is not the caller's). Returns the futures in run order, each also
    appended to ``submitted`` as it is submitted (what to cancel if a later one fails)."""
    runs, first_run, recorded = checked["runs"], checked["first_run"], checked["record"]
    rest = {k: v for k, v in kwargs.items() if k not in ("first_run", "record")}
    futures = []
    for start in range(first_run, first_run + runs, chunk_runs):
        n = min(chunk_runs, first_run + runs - start)
        mine = [i for i in recorded if start <= i < start + n]
        futures.append(
            executor.submit(
                monte_carlo, plant, controller, steps, n, first_run=start, record=mine, progress=False, **rest
            )
        )
        submitted.append(futures[-1])
    return futures


def _cancel(executor: Any, futures: Sequence[Any]) -> None:
    """Cancels those of ``futures`` not finished (see the module doc): the executor's
    ``cancel(futures)`` where it has one (Dask), else each future's ``cancel()``."""
    unfinished = [f for f in futures if not (hasattr(f, "done") and f.done())]
    if not unfinished:
        return
    cancel_all = getattr(executor, "cancel", None)
    if callable(cancel_all):
        cancel_all(unfinished)
        return
    for f in unfinished:
        if hasattr(f, "cancel"):
            f.cancel()


def _gather(futures: Sequence[Any], bar: Any, submitted: Sequence[Any]) -> MonteCarloResult:
    """The chunks' results, awaited in run order, as one result; ``bar`` (or ``None``)
    advances by each chunk's runs as it arrives. While waiting, every one of ``submitted``
    (all the chunks of the call) is watched if they are ``concurrent.futures`` futures, so
    that the first chunk to raise, in any order, raises at once (other futures are awaited
    in order)."""
    watched = set(submitted) if all(isinstance(f, cf.Future) for f in submitted) else set()
    parts = []
    for f in futures:
        while watched and not f.done():
            done, watched = cf.wait(watched, return_when=cf.FIRST_COMPLETED)
            for d in done:
                if not d.cancelled() and d.exception() is not None:
                    d.result()  # raises the chunk's exception
        parts.append(f.result())
        if bar is not None:
            bar.update(parts[-1].runs)
    return concat(parts)


def monte_carlo_distributed(
    executor: Any,
    plant: Any,
    controller: Any,
    steps: int,
    runs: int,
    chunk_runs: Optional[int] = None,
    first_run: int = 0,
    record: Iterable[int] = (),
    progress: bool = False,
    **kwargs: Any,
) -> MonteCarloResult:
    """``monte_carlo(plant, controller, steps, runs, first_run=first_run, record=record, **kwargs)``,
    run as chunks of ``chunk_runs`` runs (default: ``runs`` split in 8) submitted to ``executor``.
    ``record`` indices go to the chunk that holds them. Each task uses all the cores of
    its worker unless ``threads`` is given. The arguments are checked first, and a bad one
    raises what ``monte_carlo`` raises, with nothing submitted. ``progress`` shows a tqdm
    bar here, advanced as the chunks' results arrive (in run order); the tasks show none."""
    kwargs = {**kwargs, "first_run": first_run, "record": record}
    checked = check_monte_carlo(plant, controller, steps, runs, **kwargs)
    chunk_runs = _chunk_runs(chunk_runs, checked["runs"], 1)
    executor = _executor(executor)
    bar = _tqdm(checked["runs"]) if _args.flag("progress", progress) else None
    submitted: list[Any] = []
    try:
        futures = _submit(executor, plant, controller, steps, checked, chunk_runs, kwargs, submitted)
        return _gather(futures, bar, submitted)
    except BaseException:
        _cancel(executor, submitted)
        raise
    finally:
        if bar is not None:
            bar.close()


def sweep_distributed(
    executor: Any,
    plant: Any,
    controller: Any,
    grid: Mapping[str, Sequence[Any]],
    runs: int,
    steps: int,
    uncertainty: Optional[Mapping[str, Union[float, Uncertainty]]] = None,
    progress: bool = False,
    chunk_runs: Optional[int] = None,
    **kwargs: Any,
) -> SweepResult:
    """``sweep(plant, controller, grid, runs, steps, uncertainty, **kwargs)`` with every grid
    point's study run as chunks of ``chunk_runs`` runs (default: all the runs split in 8
    tasks, at most one per grid point) submitted to ``executor``; every chunk is submitted
    before the first result is awaited. Equal to ``sweep`` bit for bit: the same points,
    seeds and draws. Every grid point's arguments are checked first, in order, and a bad
    one raises what ``sweep`` raises, with nothing submitted. ``progress`` shows a tqdm bar
    here, advanced as the chunks' results arrive (in grid order); the tasks show none.
    ``threads`` and the other ``monte_carlo`` arguments go to every task."""
    model = kwargs.pop("model", None)
    plan = sweep_plan(plant, controller, grid, runs, steps, uncertainty, model)
    studies = []
    for study in plan.studies():
        point_args = {**kwargs, "uncertainty": study.uncertainty, "model": study.model}
        checked = check_monte_carlo(study.plant, study.controller, steps, runs, **point_args)
        studies.append((study, point_args, checked))
    chunk_runs = _chunk_runs(chunk_runs, studies[0][2]["runs"], len(studies))
    executor = _executor(executor)
    bar = _tqdm(len(studies) * studies[0][2]["runs"]) if _args.flag("progress", progress) else None
    submitted: list[Any] = []
    try:
        per_study = [
            _submit(executor, study.plant, study.controller, steps, checked, chunk_runs, point_args, submitted)
            for study, point_args, checked in studies
        ]
        results = [_gather(futures, bar, submitted) for futures in per_study]
    except BaseException:
        _cancel(executor, submitted)
        raise
    finally:
        if bar is not None:
            bar.close()
    return SweepResult([study.point for study, *_ in studies], results, plan.uncertain)


def tune_distributed(
    executor: Any,
    plant: Any,
    controller: Any,
    space: Mapping[str, Any],
    objective: Any,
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
    chunk_runs: Optional[int] = None,
    **monte_carlo_args: Any,
) -> TuneResult:
    """``tune(plant, controller, space, objective, runs, steps, ...)`` with every trial's study
    run as chunks of ``chunk_runs`` runs submitted to ``executor``.

    The sampler runs here: it proposes ``parallel_trials`` points at a time (as ``tune``
    does), the chunks of all their studies are submitted before the first is awaited, and the
    results are told in trial order. So the trials, their points and their values equal
    ``tune``'s with the same arguments and ``parallel_trials``, bit for bit (the chunks of a
    study concatenate to the study; only the ``seconds`` column differs). Points the analysis
    proves unstable are pruned here, before anything is submitted for them.

    Parameters
    ----------
    executor : dask.distributed.Client, concurrent.futures.Executor or similar
        Anything with ``submit(fn, *args, **kwargs)`` returning a future with ``.result()``.
    plant, controller, space, objective, runs, steps, constraints, trials, seed, sampler, progress
        As in :func:`smpc_rs.tune`.
    threads : int, optional
        Worker threads of each chunk's study on its worker (``None``: all its cores).
    parallel_trials : int
        Trials proposed and run at once (1 to 256): more keeps a cluster busy, but the sampler
        learns from a batch only after all of it (a different batch size proposes different
        points, as in ``tune``).
    chunk_runs : int, optional
        Runs per task; default: the runs of a batch's ``parallel_trials`` studies split into 8
        tasks (a study is never split coarser than whole).
    **monte_carlo_args
        The other arguments of ``monte_carlo``, as in ``tune``.

    Returns
    -------
    TuneResult
        As ``tune``'s; a trial's ``seconds`` is the time from its batch's submission to its
        study's last chunk.

    Raises
    ------
    ParameterError, ArgumentTypeError
        What ``tune`` raises for a bad argument, before anything is submitted; ``chunk_runs``
        below 1 or an ``executor`` without ``submit``.

    Notes
    -----
    On the first chunk that raises and on ``KeyboardInterrupt``, every unfinished chunk of
    the batch is cancelled as in ``monte_carlo_distributed`` (module doc) and the exception
    propagates; an objective that cannot be computed (``NaN``) ends the tune as in ``tune``.

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> import smpc_rs as sr
    >>> ship = sr.models.ShipCourse(ts=1.0)
    >>> law = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6)
    >>> args = dict(runs=20, steps=300, trials=6, reference=0.2, uncertainty={"K": 0.2}, settling_band_abs=0.01)
    >>> with ThreadPoolExecutor(2) as pool:
    ...     far = tune_distributed(pool, ship, law, {"gamma": (-0.9, 0.9)}, "p95:settling_time", **args)
    >>> far.best == sr.tune(ship, law, {"gamma": (-0.9, 0.9)}, "p95:settling_time", **args).best
    True
    """
    tuning = _prepare(
        plant, controller, space, objective, runs, steps, constraints, trials, seed, sampler, threads, monte_carlo_args
    )
    workers = _args.integer("parallel_trials", parallel_trials, min=1, max=_MAX_PARALLEL)
    show = _args.flag("progress", progress)
    chunk_runs = _chunk_runs(chunk_runs, tuning.study_args["runs"], workers)
    executor = _executor(executor)
    kwargs = {k: v for k, v in tuning.study_args.items() if k not in ("plant", "steps", "runs")}
    state = tuning.optuna.trial.TrialState
    submitted: list[Any] = []  # the chunks of the batch running now

    def run_batch(jobs: list[tuple[Any, Any]]) -> Iterator[Outcome]:
        """Submits the studies of the batch's unpruned trials, then yields the outcomes in trial order."""
        submitted.clear()
        started = time.perf_counter()
        pending = [
            None
            if tuning.pruned(trial, ctrl) is not None
            else _submit(executor, plant, ctrl, steps, tuning.checked, chunk_runs, kwargs, submitted)
            for trial, ctrl in jobs
        ]
        for (trial, _), futures in zip(jobs, pending):
            if futures is None:
                yield state.PRUNED, None, None
                continue
            mc = _gather(futures, None, submitted)
            try:
                yield state.COMPLETE, tuning.score(trial, mc, time.perf_counter() - started), None
            except Exception as exc:  # told as failed, then raised (as tune does)
                yield state.FAIL, None, exc

    def optimize(study: Any) -> None:
        try:
            _optimize_in_batches(tuning, study, workers, show, run_batch)
        except BaseException:
            _cancel(executor, submitted)
            raise

    return tuning.run(optimize)
