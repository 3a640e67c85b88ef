"""Every controller registered in the core (``_core.CONTROLLER_KINDS``), and every
Python subclass of one, behaves like a controller everywhere: its ``params`` rebuild
it, it pickles, and it runs in ``simulate``, ``monte_carlo`` and ``sweep`` with the
same runs. A controller added to the registry without an entry in ``EXAMPLES`` fails
here, so the example list cannot fall behind the registry."""

import inspect
import pickle

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs import _core
from smpc_rs._controllers import CONTROLLERS

#: A working instance of each controller class on the ship, and a parameter to sweep.
EXAMPLES = {
    "SMPC": (lambda: sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-0.6, u_max=0.6), "gamma", [0.3, 0.5]),
    "ReachingLawSMC": (lambda: sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1, u_max=0.6), "q", [1.0, 2.0]),
    "BoundaryLayerSMC": (
        lambda: sr.BoundaryLayerSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1, phi=0.05, u_min=-0.6),
        "phi",
        [0.05, 0.1],
    ),
}


def all_classes():
    """The registered classes and their Python subclasses in the package."""
    out = []

    def walk(cls):
        out.append(cls)
        for sub in cls.__subclasses__():
            if sub.__module__.startswith("smpc_rs"):
                walk(sub)

    for cls in CONTROLLERS:
        walk(cls)
    return out


SHIP = sr.models.ShipCourse(ts=0.1)
RUN = dict(reference=0.05, x0=[0.0, 0.0], disturbance=0.02)


def test_the_registry_is_what_python_exposes():
    assert list(_core.CONTROLLER_KINDS) == ["SMPC", "ReachingLawSMC"]
    assert [c.__name__ for c in CONTROLLERS] == list(_core.CONTROLLER_KINDS)
    # Each public class is a subclass of the registered one that refuses a misspelt keyword
    # with the names there are (and, SMPC's, warns about an unstable design at construction).
    assert all(getattr(sr, c.__name__).__bases__ == (c,) for c in CONTROLLERS)
    assert [inspect.signature(getattr(sr, c.__name__)) for c in CONTROLLERS] == [
        inspect.signature(c) for c in CONTROLLERS
    ]
    assert sorted({c.__name__ for c in all_classes()}) == sorted(EXAMPLES), "every controller class has an example"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_params_rebuild_getters_and_signature(name):
    ctrl = EXAMPLES[name][0]()
    params = ctrl.params
    assert type(ctrl).__name__ == name
    # The constructor's parameters are the params keys (in order for the registered
    # classes; a Python subclass may reorder them, e.g. a required `phi` first).
    signature = list(inspect.signature(type(ctrl)).parameters)
    assert sorted(signature) == sorted(params)
    if type(ctrl) in CONTROLLERS:
        assert signature == list(params)
    for key, value in params.items():
        assert getattr(ctrl, key) == value, key
    again = type(ctrl)(**params)
    assert again.params == params and repr(again) == repr(ctrl)
    assert repr(ctrl) == f"{name}(" + ", ".join(f"{k}={v!r}" for k, v in params.items()) + ")"
    assert ctrl.r == len(params["lam"]) + 1
    roots = np.array([complex(*z) for z in ctrl.surface_roots()])
    np.testing.assert_allclose(np.poly(roots)[1:], params["lam"][::-1])


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_runs_everywhere_with_the_same_bits(name):
    make, key, values = EXAMPLES[name]
    ctrl = make()
    back = pickle.loads(pickle.dumps(ctrl))
    assert type(back) is type(ctrl) and back.params == ctrl.params

    res = sr.simulate(SHIP, ctrl, 300, **RUN)
    assert not res.diverged and np.all(np.isfinite(res.u))
    assert np.array_equal(sr.simulate(SHIP, back, 300, **RUN).u, res.u)

    mc = sr.monte_carlo(SHIP, ctrl, 300, 3, record=[0, 2], **RUN)
    # Nothing is drawn: every run is the simulated one.
    for run in (0, 2):
        assert np.array_equal(mc.trajectories[run].u, res.u)
    np.testing.assert_array_equal(mc.metrics["rms_error"], res.metrics(transient=150)["rms_error"])

    sw = sr.sweep(SHIP, ctrl, {key: values}, runs=2, steps=300, **RUN)
    assert [p[key] for p in sw.points] == values
    for value, point in zip(values, sw.results):
        alone = sr.simulate(SHIP, type(ctrl)(**{**ctrl.params, key: value}), 300, **RUN)
        np.testing.assert_array_equal(point.metrics["rms_error"], alone.metrics(transient=150)["rms_error"])
