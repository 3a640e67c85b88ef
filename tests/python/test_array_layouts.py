"""Every array argument takes any array numpy can convert to float64, whatever its layout:
unaligned (as pickle protocol 5 and Dask hand buffers over), strided, big-endian, read-only,
memory-mapped, another dtype. The result equals, bit for bit, the call with a fresh aligned
float64 copy of the same values (the conversion may copy, never change a value)."""

import dataclasses
import pickle

import numpy as np
import pytest

import smpc_rs as sr

STEPS = 120


def unaligned(values):
    """``values`` in float64 memory that starts one byte past an 8-byte boundary."""
    values = np.asarray(values, dtype=np.float64)
    raw = np.zeros(values.size * 8 + 8, dtype=np.uint8)
    offset = (1 - raw.ctypes.data) % 8 or 8  # the first address that is 1 mod 8
    a = raw[offset : offset + values.size * 8].view(np.float64)
    a[:] = values
    assert not a.flags.aligned and a.flags.c_contiguous
    return a


def out_of_band(values):
    """``values`` pickled with protocol 5 and loaded from an out-of-band buffer at an odd
    address: the path an array takes to a Dask worker."""
    buffers = []
    data = pickle.dumps(np.asarray(values, dtype=np.float64), protocol=5, buffer_callback=buffers.append)
    raw = buffers[0].raw()
    shifted = bytearray(len(raw) + 1)
    shifted[1:] = raw
    a = pickle.loads(data, buffers=[memoryview(shifted)[1:]])
    assert not a.flags.aligned
    return a


def strided(values):
    values = np.asarray(values, dtype=np.float64)
    twice = np.repeat(values, 2)
    return twice[::2]


def read_only(values):
    a = np.array(values, dtype=np.float64)
    a.setflags(write=False)
    return a


def memory_mapped(values, path):
    values = np.asarray(values, dtype=np.float64)
    m = np.memmap(path, dtype=np.float64, mode="w+", shape=values.shape)
    m[:] = values
    return m


LAYOUTS = {
    "unaligned": lambda v, p: unaligned(v),
    "out-of-band pickle": lambda v, p: out_of_band(v),
    "strided": lambda v, p: strided(v),
    "big-endian": lambda v, p: np.asarray(v, dtype=np.float64).astype(">f8"),
    "read-only": lambda v, p: read_only(v),
    "memory-mapped": memory_mapped,
    "float32": lambda v, p: np.asarray(v, dtype=np.float32),
}


@pytest.fixture(params=list(LAYOUTS))
def layout(request, tmp_path):
    counter = iter(range(100))
    return lambda values: LAYOUTS[request.param](values, tmp_path / f"m{next(counter)}")


def signals():
    k = np.arange(STEPS + 2)
    return {
        "reference": 0.1 * np.sin(2 * np.pi * k / 60),
        "disturbance": 0.05 + 0.02 * np.cos(2 * np.pi * k[:STEPS] / 17),
        "x0": np.array([-0.05, 0.01]),
    }


def fresh(a):
    """A fresh aligned float64 copy with ``a``'s values (what the conversion must read)."""
    return np.array(a, dtype=np.float64, order="C")


def assert_runs_equal(a, b):
    for field in ("y", "u", "s", "s_bar", "y_ref", "d", "x", "eta"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_simulate_takes_every_layout(layout):
    ship, ctrl = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)
    args = {name: layout(v) for name, v in signals().items()}
    got = sr.simulate(ship, ctrl, STEPS, **args)
    want = sr.simulate(ship, ctrl, STEPS, **{name: fresh(a) for name, a in args.items()})
    assert_runs_equal(got, want)
    assert not want.diverged and np.ptp(want.u) > 0


def test_eta0_and_model_plant_take_every_layout(layout):
    plant = sr.models.InternalBenchmark()
    ctrl = sr.SMPC(lam=[-0.5])
    eta0 = layout([0.3] * plant.eta_dim)
    got = sr.simulate(plant, ctrl, STEPS, reference=0.1, eta0=eta0)
    want = sr.simulate(plant, ctrl, STEPS, reference=0.1, eta0=fresh(eta0))
    assert_runs_equal(got, want)
    assert got.eta[0, 0] == fresh(eta0)[0]


def test_monte_carlo_takes_every_layout(layout):
    ship, ctrl = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)
    sig = signals()
    disturbance = sr.disturbance.Sequence(layout(sig["disturbance"])) + sr.disturbance.Sequence(
        layout(sig["disturbance"] * 1e-3), channel=("x", 1)
    )
    for part in disturbance.parts:
        # An unpickled Sequence holds its float64 values in whatever layout they arrived in:
        # hand those to the core as they are, not the copy the constructor made.
        moved = layout(part.values)
        if moved.dtype == np.float64:
            part.values = moved
    args = dict(
        reference=layout(sig["reference"]),
        x0=layout(sig["x0"]),
        x0_spread=layout([0.01, 0.002]),
        disturbance=disturbance,
    )
    want_args = dict(
        reference=fresh(args["reference"]),
        x0=fresh(args["x0"]),
        x0_spread=fresh(args["x0_spread"]),
        disturbance=sr.disturbance.Sum(
            [sr.disturbance.Sequence(fresh(p.values), channel=p.channel) for p in disturbance.parts]
        ),
    )
    study = dict(steps=STEPS, runs=40, uncertainty={"K": 0.2}, seed=3, record=[7])
    got = sr.monte_carlo(ship, ctrl, **study, **args)
    want = sr.monte_carlo(ship, ctrl, **study, **want_args)
    for k in got.metrics:
        np.testing.assert_array_equal(got.metrics[k], want.metrics[k], err_msg=k)
    assert_runs_equal(got.trajectories[7], want.trajectories[7])
    assert not want.metrics["diverged"].any() and np.ptp(want.metrics["rms_error"]) > 0


@pytest.mark.parametrize("name", ["unaligned", "out-of-band pickle", "strided", "read-only", "memory-mapped"])
def test_trajectory_metrics_take_a_result_in_any_layout(name, tmp_path):
    """A recorded run whose float64 arrays arrive unaligned or read-only (a result unpickled
    from a Dask worker) still gives its metrics."""
    ship, ctrl = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)
    run = sr.simulate(ship, ctrl, STEPS, **signals())
    want = run.metrics()
    moved = dataclasses.replace(
        run, **{f: LAYOUTS[name](getattr(run, f), tmp_path / f) for f in ("y", "u", "s", "y_ref")}
    )
    np.testing.assert_equal(moved.metrics(), want)  # NaN == NaN (no estimator)
    assert np.isfinite(want["rms_error"]) and want["tv_u"] > 0


def test_a_bound_law_takes_every_layout(layout):
    ship, ctrl = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)
    xi, preview = layout([0.02, 0.03]), layout([0.1, 0.1, 0.1])
    got = ctrl.bind(ship).step(xi, reference=preview)
    want = ctrl.bind(ship).step(fresh(xi), reference=fresh(preview))
    assert got == want and np.isfinite(want)
