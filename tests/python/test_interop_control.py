"""python-control interop: the ship loop closed with control.interconnect and
control.input_output_response is sr.simulate's loop (to 1e-12), and the law system's
output is the step API's law.step."""

import numpy as np
import pytest

import control as ct
import smpc_rs as sr
from smpc_rs.interop import control as interop


def preview_inputs(yd, steps, r):
    """Rows ``yd[j](k) = y_d(k + j)``, ``j = 0 .. r``."""
    return np.array([yd[j : j + steps] for j in range(r + 1)])


@pytest.mark.parametrize(
    "ctrl",
    [
        sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-0.6109, u_max=0.6109),
        sr.ReachingLawSMC(lam=[-0.5], q=1.0, eps=0.01, ts=0.1, u_min=-0.6, u_max=0.6),
    ],
    ids=["smpc", "reaching"],
)
def test_closed_loop_matches_simulate(ctrl):
    ship = sr.models.ShipCourse(ts=0.1)
    model = ship.with_params(K=0.07)
    steps, r = 400, ship.r
    k = np.arange(steps + r)
    yd = 0.1 * np.sin(2 * np.pi * k * 0.1 / 30)
    d = 0.05 + 0.01 * np.cos(0.3 * np.arange(steps))
    x0 = [0.02, 0.021]
    res = sr.simulate(ship, ctrl, steps, yd, x0, disturbance=d, model=model)

    loop = interop.closed_loop(ship, ctrl, model=model)
    assert loop.dt == 0.1 and loop.ninputs == r + 2
    t = np.arange(steps) * 0.1
    u_in = np.vstack([preview_inputs(yd, steps, r), d])
    n_law = loop.nstates - r
    out = ct.input_output_response(loop, t, u_in, X0=np.concatenate([x0, np.zeros(n_law)]))
    xi, u = out.outputs[:r].T, out.outputs[r]
    np.testing.assert_allclose(xi, res.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u, res.u, rtol=0, atol=1e-12)
    assert np.max(np.abs(res.u)) > 0.1  # a loop that does something


def test_law_system_is_the_bound_law():
    ship = sr.models.ShipCourse()
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.4, sigma=0.3)
    sys = interop.law_system(ctrl, ship)
    assert sys.input_labels == ["xi[0]", "xi[1]", "yd[0]", "yd[1]", "yd[2]"]
    assert sys.output_labels == ["u"] and sys.state_labels == ["k", "memory[0]"]
    law = ctrl.bind(ship)
    x = np.zeros(sys.nstates)
    rng = np.random.default_rng(1)
    for _ in range(20):
        xi, ref = rng.normal(0, 0.05, 2), rng.normal(0, 0.05, 3)
        inp = np.concatenate([xi, ref])
        got = sys.output(0.0, x, inp)[0]
        assert got == law.step(xi, reference=ref)
        x = sys.updfcn(0.0, x, inp, {})
        assert x[0] == law.k and list(x[1:]) == law.state["memory"][0]


def test_plant_system_is_the_normal_form():
    plant = sr.models.InternalBenchmark()
    sys = interop.plant_system(plant)
    x = np.array([0.1, 0.2, 0.3, -0.1])
    nxt = sys.updfcn(0.0, x, np.array([0.5, 0.01]), {})
    f, g = plant.drift_gain(x[:2], x[2:])
    assert nxt[0] == x[1] and nxt[1] == f + g * 0.5 + plant.disturbance_gain * 0.01
    np.testing.assert_array_equal(nxt[2:], plant.internal(x[:2], x[2:]))
    assert sys.dt is True  # InternalBenchmark has no sampling period
