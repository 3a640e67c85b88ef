"""``progress=True`` on the distributed helpers: one bar on the calling side, advanced per
completed chunk; the tasks are submitted with ``progress=False`` (a bar on a worker's
stderr is not the caller's)."""

from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import pytest

import smpc_rs as sr
import smpc_rs.distributed as dist

PLANT, CTRL = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)
ARGS = dict(x0=[-0.05, 0.0], disturbance=0.05, uncertainty={"K": 0.2}, seed=1)


class Recording:
    """Runs each task at once in this process and keeps the keyword arguments it was given."""

    def __init__(self):
        self.kwargs = []

    def submit(self, fn, *args, **kwargs):
        self.kwargs.append(kwargs)
        future = Future()
        future.set_result(fn(*args, **kwargs))
        return future


class Bar:
    """Stands in for tqdm: the total, each update and whether it was closed."""

    made = []

    def __init__(self, total):
        self.total, self.updates, self.closed = total, [], False
        Bar.made.append(self)

    def update(self, n):
        self.updates.append(n)

    def close(self):
        self.closed = True


@pytest.fixture
def bars(monkeypatch):
    Bar.made = []
    monkeypatch.setattr(dist, "_tqdm", Bar)
    return Bar.made


@pytest.mark.parametrize("progress", [True, False])
def test_monte_carlo_tasks_get_no_bar_and_the_caller_one_per_chunk(bars, progress):
    ex = Recording()
    got = dist.monte_carlo_distributed(ex, PLANT, CTRL, 50, 23, chunk_runs=5, progress=progress, **ARGS)
    assert [kw["progress"] for kw in ex.kwargs] == [False] * 5
    assert [kw["first_run"] for kw in ex.kwargs] == [0, 5, 10, 15, 20]
    if progress:
        assert len(bars) == 1 and bars[0].total == 23 and bars[0].updates == [5, 5, 5, 5, 3] and bars[0].closed
    else:
        assert bars == []
    local = sr.monte_carlo(PLANT, CTRL, 50, 23, **ARGS)
    np.testing.assert_array_equal(got.metrics["rms_error"], local.metrics["rms_error"])


@pytest.mark.parametrize("progress", [True, False])
def test_sweep_tasks_get_no_bar_and_the_caller_one_per_chunk(bars, progress):
    ex = Recording()
    grid = {"gamma": [0.1, 0.3, 0.5]}
    dist.sweep_distributed(ex, PLANT, CTRL, grid, 7, 40, chunk_runs=4, progress=progress, **ARGS)
    assert [kw["progress"] for kw in ex.kwargs] == [False] * 6
    if progress:
        assert len(bars) == 1 and bars[0].total == 21 and bars[0].updates == [4, 3] * 3 and bars[0].closed
    else:
        assert bars == []


def test_a_failing_chunk_closes_the_bar(bars):
    class Failing(Recording):
        def submit(self, fn, *args, **kwargs):
            future = Future()
            future.set_exception(RuntimeError("worker lost"))
            return future

    with pytest.raises(RuntimeError, match="worker lost"):
        dist.monte_carlo_distributed(Failing(), PLANT, CTRL, 50, 10, progress=True, **ARGS)
    assert len(bars) == 1 and bars[0].updates == [] and bars[0].closed


def test_one_real_bar_on_stderr_with_workers_in_this_process(capsys):
    # Thread workers share this process's stderr: a bar per task would show there.
    with ThreadPoolExecutor(max_workers=2) as pool:
        dist.monte_carlo_distributed(pool, PLANT, CTRL, 50, 30, chunk_runs=10, progress=True, **ARGS)
        err = capsys.readouterr().err
        assert "30/30" in err and "10/10" not in err and "/10 " not in err
        dist.sweep_distributed(pool, PLANT, CTRL, {"gamma": [0.1, 0.3]}, 12, 40, chunk_runs=5, progress=True, **ARGS)
        err = capsys.readouterr().err
        assert "24/24" in err and "5/5" not in err and "/5 " not in err
