"""Studies larger than one machine: split the runs of ``monte_carlo`` into chunks by
``first_run`` and hand them to an executor: a ``dask.distributed.Client``, a
``concurrent.futures`` pool, or anything with ``submit(fn, *args, **kwargs)`` returning
a future with ``.result()``. Because run ``i`` depends only on ``(seed, i)``, the
concatenated result equals one ``monte_carlo`` call bit for bit.

Plants, controllers and disturbances pickle (a ``PythonPlant`` only if its callables
do). Use process pools with the ``spawn`` start method: a forked child inherits a
dead rayon pool.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, Optional

import numpy as np

from . import _args
from ._montecarlo import MonteCarloResult, monte_carlo
from .exceptions import MismatchError, ParameterError

__all__ = ["concat", "monte_carlo_distributed"]


def concat(parts: Sequence[MonteCarloResult]) -> MonteCarloResult:
    """Consecutive chunks of one study (``first_run`` contiguous, same seed) as one result."""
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


def monte_carlo_distributed(
    executor: Any,
    plant: Any,
    controller: Any,
    steps: int,
    runs: int,
    chunk_runs: Optional[int] = None,
    first_run: int = 0,
    record: Iterable[int] = (),
    **kwargs: Any,
) -> MonteCarloResult:
    """``monte_carlo(plant, controller, steps, runs, first_run=first_run, **kwargs)``, run as
    chunks of ``chunk_runs`` runs (default: ``runs`` split in 8) submitted to ``executor``.
    ``record`` indices go to the chunk that holds them. Each task uses all the cores of
    its worker unless ``threads`` is given."""
    runs = _args.integer("runs", runs, min=1)
    first_run = _args.u64("first_run", first_run)
    chunk_runs = max(1, -(-runs // 8)) if chunk_runs is None else _args.integer("chunk_runs", chunk_runs, min=1)
    if not hasattr(executor, "submit"):
        raise _args.wrong_type("executor", "an object with a submit(fn, *args, **kwargs) method", executor)
    recorded = sorted({_args.u64(f"record[{j}]", i) for j, i in enumerate(record)})
    futures = []
    for start in range(first_run, first_run + runs, chunk_runs):
        n = min(chunk_runs, first_run + runs - start)
        mine = [i for i in recorded if start <= i < start + n]
        futures.append(
            executor.submit(monte_carlo, plant, controller, steps, n, first_run=start, record=mine, **kwargs)
        )
    return concat([f.result() for f in futures])
