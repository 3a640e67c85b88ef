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


# ---------------------------------------------------------------------------------------
# A python-control plant (issue 25): the ship's Nomoto equation (25) by forward Euler, as a
# control.NonlinearIOSystem in heading and yaw rate, is the ship (26): closed with the law
# on ShipCourse it runs sr.simulate's loop (to rounding: the same map, other arithmetic).

TS, K, T, ALPHA = 0.1, 0.063, 114.64, 30.0


def nomoto(t, x, u, params):
    """(psi, r) one Euler step on: ``T r' + r + alpha r^3 = K (u - d)``."""
    psi, r = x
    d = u[1] if len(u) > 1 else 0.0
    return [psi + TS * r, r + TS * (params["K"] * (u[0] - d) - r - ALPHA * r**3) / T]


def compass_and_gyro(y):
    return [y[0], y[0] + TS * y[1]]


def nomoto_system(output, outputs, dt=TS):
    return ct.nlsys(nomoto, output, inputs=["u", "d"], states=2, outputs=outputs, dt=dt, params={"K": K})


#: The ship as python-control systems, and the map from their outputs to the law's xi.
NOMOTO_LOOPS = {
    # its outputs are xi = [psi(k), psi(k+1)] themselves: no map
    "outputs": lambda: (nomoto_system(lambda t, x, u, p: compass_and_gyro(x), 2), None),
    "map": lambda: (nomoto_system(None, ["psi", "r"]), compass_and_gyro),
    "names": lambda: (
        nomoto_system(lambda t, x, u, p: [x[1], *compass_and_gyro(x)], ["r", "psi", "psi_next"]),
        ["psi", "psi_next"],
    ),
}


@pytest.mark.parametrize("wiring", sorted(NOMOTO_LOOPS))
def test_a_python_control_ship_under_the_law_is_the_ship_course_loop(wiring):
    system, measure = NOMOTO_LOOPS[wiring]()
    ship = sr.models.ShipCourse(ts=TS, K=K, T=T, alpha=ALPHA)
    model = ship.with_params(K=0.07)
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-0.6109, u_max=0.6109)
    steps, r = 400, ship.r
    yd = 0.1 * np.sin(2 * np.pi * np.arange(steps + r) * TS / 30)
    d = 0.05 + 0.01 * np.cos(0.3 * np.arange(steps))
    psi0, r0 = 0.02, 0.01
    res = sr.simulate(ship, ctrl, steps, yd, [psi0, psi0 + TS * r0], disturbance=d, model=model)

    loop = interop.closed_loop(system, ctrl, model=model, measure=measure)
    assert loop.dt == TS and loop.input_labels == ["yd[0]", "yd[1]", "yd[2]", "d"]
    assert loop.output_labels == ["xi[0]", "xi[1]", "u"]
    u_in = np.vstack([preview_inputs(yd, steps, r), d])
    x0 = np.r_[psi0, r0, np.zeros(loop.nstates - 2)]
    out = ct.input_output_response(loop, np.arange(steps) * TS, u_in, X0=x0)
    np.testing.assert_allclose(out.outputs[:r].T, res.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.outputs[r], res.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.states[0], res.y, rtol=0, atol=1e-12)  # the plant's own psi
    assert np.max(np.abs(res.u)) > 0.1 and np.max(np.abs(res.y)) > 0.05  # a loop that does something


def test_a_linear_python_control_plant_without_a_disturbance_input():
    # The linear ship (alpha = 0) as control.ss in (psi, psi(k+1)): A the companion matrix of
    # (26), b = [0, ts^2 K / T]; one input, so the loop's inputs are the preview alone.
    ship = sr.models.ShipCourse(ts=TS, alpha=0.0)
    a = TS / ship.params["T"]
    A = [[0.0, 1.0], [a - 1.0, 2.0 - a]]
    b = [[0.0], [TS**2 * ship.params["K"] / ship.params["T"]]]
    plant = ct.ss(A, b, np.eye(2), np.zeros((2, 1)), dt=TS)
    ctrl = sr.ReachingLawSMC(lam=[-0.5], q=1.0, eps=0.01, ts=TS, u_min=-0.6, u_max=0.6)
    loop = interop.closed_loop(plant, ctrl, model=ship)
    assert loop.input_labels == ["yd[0]", "yd[1]", "yd[2]"]
    steps = 300
    out = ct.input_output_response(
        loop, np.arange(steps) * TS, np.full((3, steps), 0.1), X0=np.r_[0.0, 0.0, np.zeros(loop.nstates - 2)]
    )
    res = sr.simulate(ship, ctrl, steps, reference=0.1)
    np.testing.assert_allclose(out.outputs[:2].T, res.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.outputs[2], res.u, rtol=0, atol=1e-9)


def test_a_python_control_plant_that_does_not_fit_is_refused_naming_what():
    ship, ctrl = sr.models.ShipCourse(ts=TS), sr.SMPC(lam=[-0.5])
    good, _ = NOMOTO_LOOPS["map"]()

    def refused(error, name, match, **kw):
        args = {"model": ship, "measure": compass_and_gyro, **kw}
        plant = args.pop("plant", good)
        with pytest.raises(error, match=match) as info:
            interop.closed_loop(plant, ctrl, **args)
        if name is not None:
            assert info.value.name == name
        return info.value

    three = ct.nlsys(lambda t, x, u, p: x, None, inputs=3, states=2, outputs=2, dt=TS)
    err = refused(sr.ParameterError, "plant", r"inputs \(u\) or \(u, d\), got 3 inputs", plant=three)
    assert err.value == 3
    names, _ = NOMOTO_LOOPS["names"]()
    err = refused(
        sr.ParameterError,
        "plant",
        r"with 2 outputs, the law's 2 inputs \(xi\[0\], xi\[1\]\).*got 3 outputs",
        plant=names,
        measure=None,
    )
    assert err.value == 3
    refused(sr.ParameterError, "plant", "discrete-time", plant=nomoto_system(None, 2, dt=0))
    refused(sr.ArgumentTypeError, "plant", "NonlinearIOSystem", plant=ct.tf([1.0], [1.0, 1.0], TS))
    refused(sr.ArgumentTypeError, "model", "the law's model", model=None)
    refused(sr.ArgumentTypeError, "model", "smpc_rs.models plant", model="ShipCourse")
    other_ts = ship.with_params(ts=0.2)
    refused(sr.MismatchError, None, "dt = 0.1 differs from the law's sampling period 0.2", model=other_ts)
    refused(sr.ArgumentTypeError, "measure", "a callable", measure=5)
    refused(sr.ParameterError, "measure", r"2 of the plant's outputs, the law's 2 inputs", measure=["psi"])
    unknown = r"names of the plant's outputs \(psi, r\), got 'Psi'; did you mean 'psi'"
    assert refused(sr.ParameterError, "measure", unknown, measure=["Psi", "r"]).value == "Psi"
    refused(sr.ParameterError, "measure", "None for an smpc_rs.models plant", plant=ship)
    ode = sr.models.StateSpace(("psi", "r"), "psi", rhs=("r", "(K*u - r)/T"), ts=TS, params={"K": K, "T": T})
    refused(
        sr.ArgumentTypeError,
        "plant",
        "a StateSpace plant is integrated in the core",
        plant=ode,
        model=None,
        measure=None,
    )
    # A map returning another count is refused when the loop runs, naming measure.
    loop = interop.closed_loop(good, ctrl, model=ship, measure=lambda y: [y[0], y[1], 0.0])
    with pytest.raises(
        sr.ParameterError, match=r"measure\(y\) must return 2 values, the law's 2 inputs \(xi\[0\], xi\[1\]\), got 3"
    ) as info:
        ct.input_output_response(loop, np.arange(3) * TS, np.zeros((4, 3)), X0=np.zeros(loop.nstates))
    assert info.value.name == "measure" and info.value.value == 3


def test_a_python_control_ship_under_the_law_on_its_state_space_model():
    # The law on the ship's ODE as a StateSpace model (Euler: (26) exactly) takes the state
    # (psi, r) itself: the python-control ship's outputs, wired in order.
    ss = sr.models.StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
        ts=TS,
        params={"K": 0.07, "T": T, "alpha": ALPHA},  # the model's K, the truth's is 0.063
        method="euler",
    )
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-0.6109, u_max=0.6109)
    system, _ = NOMOTO_LOOPS["map"]()
    loop = interop.closed_loop(system, ctrl, model=ss)
    assert loop.output_labels == ["x[0]", "x[1]", "u"]
    steps = 400
    yd = 0.1 * np.sin(2 * np.pi * np.arange(steps + 2) * TS / 30)
    d = 0.05 + 0.01 * np.cos(0.3 * np.arange(steps))
    x0 = [0.02, 0.01]
    out = ct.input_output_response(
        loop,
        np.arange(steps) * TS,
        np.vstack([preview_inputs(yd, steps, 2), d]),
        X0=np.r_[x0, np.zeros(loop.nstates - 2)],
    )
    truth = ss.with_params(K=K)
    res = sr.simulate(truth, ctrl, steps, yd, x0, disturbance=d, model=ss)
    np.testing.assert_allclose(out.outputs[:2].T, res.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.outputs[2], res.u, rtol=0, atol=1e-9)
    assert np.max(np.abs(res.u)) > 0.1


def test_law_system_warns_at_its_caller_as_bind_does():
    # A model whose origin has unstable zero dynamics: law_system warns as bind does, the
    # warning pointing at law_system's caller (this file), not into the package.
    import warnings

    ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    for build in (lambda m: ctrl.bind(m), lambda m: interop.law_system(ctrl, m)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            build(sr.models.NonMinimumPhase(c=1.1))
            build(sr.models.NonMinimumPhase(c=0.9))
        (found,) = [w for w in caught if issubclass(w.category, sr.analysis.ZeroDynamicsWarning)]
        assert "zero 1.1" in str(found.message) and found.filename == __file__
