"""Sizes are checked from the counts, before anything of that size is built (issue 25):
a sweep's grid from the numbers of its values (its points are never built whole), a sweep
file's ``steps`` before its sine reference of ``steps`` samples. (An ``--out`` that cannot be
written is refused before any work: ``test_cli_errors.py``.)"""

import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hostile import examples, pick, seeds
from hypothesis import given, settings

import smpc_rs as sr
from smpc_rs.apps.config import ConfigError, load_sweep
from smpc_rs.distributed import sweep_distributed

SHIP = sr.models.ShipCourse()
LAW = sr.SMPC(lam=[-0.5])
#: Grid keys of every kind: controller parameters, plant parameters' levels, the plant's and the model's values.
KEYS = ["gamma", "sigma", "weight", "u_max", "du_max", "uncertainty.K", "plant.T", "model.alpha"]


class Untouchable(Sequence):
    """``n`` grid values that may be counted but not read: reading one fails the test."""

    def __init__(self, n: int) -> None:
        self.n = n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        raise AssertionError("a grid value was read before the grid's size was checked")


class NoSubmit:
    def submit(self, *args, **kwargs):
        raise AssertionError("submitted before the grid's size was checked")


@settings(max_examples=examples(300))
@given(seeds())
def test_a_grid_too_large_to_keep_is_refused_from_its_counts(rng):
    keys = list(rng.choice(KEYS, size=int(rng.integers(1, 5)), replace=False))
    runs = int(rng.integers(1, 10**6))
    # Sizes whose points x runs need more than 2**63 bytes (>= 8 bytes a run): never allocatable.
    sizes = [int(10 ** rng.uniform(0, 12)) for _ in keys]
    sizes[0] = max(sizes[0], -(-(2**60) // (runs * math.prod(sizes[1:]))))
    grid = {k: Untouchable(n) for k, n in zip(keys, sizes)}
    # (the count as the core holds it: at most 2**64 - 1)
    expected = f"grid points x runs = {min(math.prod(sizes) * runs, 2**64 - 1)} ("
    with pytest.raises(MemoryError, match=expected.replace("(", r"\(")):
        sr.sweep(SHIP, LAW, grid, runs, 10)
    with pytest.raises(MemoryError, match=expected.replace("(", r"\(")):
        sweep_distributed(NoSubmit(), SHIP, LAW, grid, runs, 10)


@settings(max_examples=examples(100))
@given(seeds())
def test_a_grid_that_fits_runs_every_point_in_order(rng):
    """The counted plan yields the product's points, last key fastest, as itertools.product does."""
    keys = list(rng.choice(["gamma", "sigma", "uncertainty.K"], size=int(rng.integers(1, 4)), replace=False))
    grid = {k: [round(float(v), 3) for v in rng.uniform(0, 0.4, int(rng.integers(1, 4)))] for k in keys}
    with ThreadPoolExecutor(2) as pool:
        for result in (sr.sweep(SHIP, LAW, grid, 1, 5), sweep_distributed(pool, SHIP, LAW, grid, 1, 5)):
            import itertools

            expected = [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]
            shown = [{k: p[k] for k in keys} for p in result.points]
            assert shown == expected


SINE_FILE = """
plant = "ShipCourse"
[controller]
lam = [-0.5]
[study]
steps = {steps}
runs = 1
reference = {{ sine = {{ amplitude = 0.1, period = 50 }} }}
[grid]
gamma = [0.1]
"""


@settings(max_examples=examples(200))
@given(seeds())
def test_steps_beyond_the_longest_run_are_refused_before_the_reference_is_built(tmp_path_factory, rng):
    steps = pick(rng, [sr._core.MAX_STEPS + 1, 2**63, 2**64 - 1, 10**10, int(10 ** rng.uniform(9.34, 30))])
    path = tmp_path_factory.mktemp("steps") / "s.toml"
    path.write_text(SINE_FILE.format(steps=steps))
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    assert info.value.key == "[study] steps"
    assert info.value.problem == f"steps must be {sr._core.STEPS_ALLOWED}, got {steps}"


def test_a_sine_reference_is_the_formula_bit_for_bit(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SINE_FILE.format(steps=1234))
    reference = load_sweep(path)["reference"]
    np.testing.assert_array_equal(reference, 0.1 * np.sin(2 * np.pi * np.arange(1234 + 2) / 50))
