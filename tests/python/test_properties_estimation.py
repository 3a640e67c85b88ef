"""Property suite of the estimator (issue #25, the entry points of #22/#24): ``EKF`` with
random noise settings and priors, stepped on random measurements and inputs, equals the
plain NumPy EKF (``oracle.NumpyShipEKF``) on ships with random ``T``, ``K``, ``alpha``;
``bind(model, estimator=ekf)`` equals that EKF and the oracle law step by step, each batch
lane its single law; ``simulate``/``monte_carlo`` with ``estimator=``, ``measurement_noise=``
and ``seed=`` equal the step API fed their outputs and each other; hostile constructor
arguments, measurements, inputs and study arguments keep the contract with the package's
own error classes and leave a filter or law as it was."""

from __future__ import annotations

import math

import numpy as np
import oracle
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    check_trajectory,
    hostile_array,
    hostile_number,
    in_layout,
    in_layout_2d,
    number_as,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st

import smpc_rs as sr
from smpc_rs.estimation import EKF

ENTRY_EKF = "estimation.EKF (constructor, step)"
ENTRY_LAW = "bind(estimator=), studies with an estimator"


def psd(rng, dim: int, scale: float) -> np.ndarray:
    """A random symmetric positive semi-definite matrix (sometimes singular)."""
    a = rng.normal(size=(dim, int(rng.integers(1, dim + 1)))) * math.sqrt(scale)
    return a @ a.T


def covariance_argument(rng, dim: int, scale: float, definite: bool) -> tuple:
    """A covariance as handed over (a float, a diagonal, a matrix in some layout) and its matrix."""
    kind = pick(rng, ["float", "diagonal", "matrix"])
    if kind == "float":
        v = gen.uniform(rng, 0.1, 1.0) * scale
        return number_as(rng, v), v * np.eye(dim)
    if kind == "diagonal":
        diag = rng.uniform(0.1 if definite else 0.0, 1.0, dim) * scale
        return in_layout(rng, diag), np.diag(diag)
    m = psd(rng, dim, scale) + (scale * 0.05 * np.eye(dim) if definite else 0.0)
    m = (m + m.T) / 2
    return in_layout_2d(rng, m), m


def ship_case(rng) -> dict:
    ts = pick(rng, [0.1, 0.5, 1.0])
    T, K, alpha = gen.uniform(rng, 50, 200), gen.uniform(rng, 0.02, 0.2), pick(rng, [0.0, gen.uniform(rng, 0, 50)])
    q, Q = covariance_argument(rng, 3, pick(rng, [1e-8, 1e-4, 1e-2]), definite=False)
    r, R = covariance_argument(rng, 1, pick(rng, [1e-6, 1e-3]), definite=True)
    x0 = rng.uniform(-0.1, 0.1, 2) if rng.random() < 0.6 else None
    d0 = gen.uniform(rng, -0.05, 0.05) if rng.random() < 0.5 else 0.0
    if rng.random() < 0.6:
        p, P0 = covariance_argument(rng, 3, pick(rng, [1e-4, 1e-2, 1.0]), definite=rng.random() < 0.5)
    else:
        p, P0 = None, np.eye(3)
    return dict(ts=ts, T=T, K=K, alpha=alpha, q=q, Q=Q, r=r, R=R, x0=x0, d0=d0, p=p, P0=P0)


def make(case: dict) -> tuple:
    ship = sr.models.ShipCourse(ts=case["ts"], T=case["T"], K=case["K"], alpha=case["alpha"])
    ekf = EKF(ship, case["q"], case["r"], x0=case["x0"], p0=case["p"], d0=case["d0"])
    start = [*(case["x0"] if case["x0"] is not None else [0.0, 0.0]), case["d0"]]
    ref = oracle.NumpyShipEKF(case["ts"], case["T"], case["K"], case["alpha"], case["Q"], case["R"], start, case["P0"])
    return ship, ekf, ref


class TrueShip:
    """The ship (26) the measurements come from: near the prior, under a constant rudder
    offset, measured with the noise the filter assumes (so that its innovations stay of the
    noise's size: random measurements drive the EKF of the cubic ship out of the range where
    two correct implementations agree)."""

    def __init__(self, case: dict, rng) -> None:
        self.twin = oracle.ship(case["ts"], case["T"], case["K"], case["alpha"])
        self.x = [*(case["x0"] if case["x0"] is not None else [0.0, 0.0])]
        self.d, self.rng, self.std = gen.uniform(rng, -0.05, 0.05), rng, math.sqrt(case["R"][0, 0])

    def measure(self) -> float:
        return self.x[0] + self.std * float(self.rng.normal())

    def advance(self, u: float) -> None:
        x = self.x
        self.x = [x[1], self.twin.f(x, []) + self.twin.g(x, []) * u + self.twin.dgain * self.d]


def agrees(ekf: EKF, ref: oracle.NumpyShipEKF, rtol: float = 1e-7) -> None:
    scale = np.abs(ref.x).max()
    np.testing.assert_allclose(ekf.state, ref.x[:2], rtol=rtol, atol=rtol * scale + 1e-300)
    # d is the least observable component: two correct filters part most there (random
    # measurements, unlike a ship's, make the update ill-conditioned), within the filter's own spread
    assert abs(ekf.disturbance - ref.x[2]) <= 10 * rtol * (scale + math.sqrt(abs(ref.P[2, 2])))
    np.testing.assert_allclose(ekf.covariance, ref.P, rtol=rtol, atol=rtol * np.abs(ref.P).max())


@property_test(ENTRY_EKF, 900, seeds().map(ship_case), seeds())
def test_the_ekf_is_the_numpy_ekf(case, rng):
    _, ekf, ref = make(case)
    if case["p"] is None:
        np.testing.assert_array_equal(ekf.covariance, np.eye(3))
    ship = TrueShip(case, rng)
    u = None
    for _ in range(int(rng.integers(1, 15))):
        if u is not None:
            ship.advance(u)
        y = ship.measure()
        if u is not None:
            ref.predict(u)
        ref.update(y)
        got = ekf.step(number_as(rng, y), None if u is None else number_as(rng, u))
        np.testing.assert_array_equal(got, ekf.state)
        agrees(ekf, ref)
        u = gen.uniform(rng, -0.6, 0.6)
        if rng.random() < 0.05:
            ekf.reset()
            _, _, ref = make(case)
            ship, u = TrueShip(case, rng), None


# ---------------------------------------------------------------------------------------
# Hostile constructor arguments and steps

_ODE: list = []


def ship_ode():
    if not _ODE:
        _ODE.append(
            sr.models.StateSpace(
                ("psi", "r"),
                "psi",
                rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
                ts=0.1,
                params={"T": 114.64, "K": 0.063, "alpha": 30.0},
                method="euler",
            )  # fmt: skip
        )
    return _ODE[0]


EKF_ARGS = ["model", "process_noise", "measurement_noise", "x0", "p0", "disturbance", "measured", "d0"]


def hostile_matrix(rng, dim: int) -> object:
    bad = np.eye(dim)
    kind = pick(rng, ["shape", "asymmetric", "negative", "nonfinite", "other"])
    if kind == "shape":
        return pick(rng, [np.eye(dim + 1), np.ones(dim + 1), np.ones((dim, dim + 1)), np.zeros((dim, dim, 1)), []])
    if kind == "asymmetric" and dim > 1:
        bad[0, 1] = 0.5
        return bad
    if kind == "negative":
        return pick(rng, [-1.0, -np.eye(dim), np.diag([1.0] * (dim - 1) + [-1e-3])])
    if kind == "nonfinite":
        bad[dim - 1, dim - 1] = pick(rng, [math.nan, math.inf])
        return pick(rng, [bad, math.nan, math.inf, 1e308 * 10])
    return pick(rng, [hostile_number(rng), hostile_array(rng, dim)])


@property_test(
    ENTRY_EKF, 700, seeds(), st.lists(st.sampled_from(EKF_ARGS), min_size=1, max_size=2, unique=True).map(frozenset)
)
def test_hostile_ekf_arguments_keep_the_contract(rng, hostile):
    model = pick(rng, [sr.models.ShipCourse(), ship_ode(), sr.models.InternalBenchmark()])
    n = model.n if isinstance(model, sr.models.StateSpace) else model.r + model.eta_dim
    kw = dict(model=model, process_noise=1e-6, measurement_noise=1e-4, x0=None, p0=None, disturbance=True, measured=None, d0=0.0)  # fmt: skip
    for name in hostile:
        if name == "model":
            kw[name] = pick(rng, [*NOT_NUMBERS, sr.models.PythonPlant(1, 0, lambda x, e, p: x[0], lambda x, e, p: 1.0), sr.SMPC(lam=[])])  # fmt: skip
        elif name in ("process_noise", "p0"):
            kw[name] = hostile_matrix(rng, n + 1)
        elif name == "measurement_noise":
            kw[name] = pick(rng, [hostile_matrix(rng, 1), 0.0, np.zeros((1, 1))])
        elif name == "x0":
            kw[name] = pick(rng, [hostile_array(rng, n), np.zeros(n + 1), hostile_number(rng)])
        elif name == "disturbance":
            kw[name] = pick(rng, [None, 1, 0.0, "yes", np.array([True]), 2])
        elif name == "measured":
            kw[name] = pick(rng, [[n], [-1], [2**64], ["nope"], ["psi", "psi"], "psi", [1.5], [None], pick(rng, NOT_NUMBERS)])  # fmt: skip
        else:
            kw[name] = hostile_number(rng)
    allowed = set(hostile) | ({"model", "EKF"} if "model" in hostile else set())
    if "measured" in hostile:
        allowed |= {f"measured[{i}]" for i in range(3)} | {"measurement_noise"}
    ekf = outcome(lambda: EKF(**kw), allowed, own=True)
    if isinstance(ekf, Rejected):
        return
    # built (a hostile-looking valid value: 1 for True, a singular p0, an index in range)
    state = ekf.step([0.01] * (1 + len(ekf.measured)))
    assert np.all(np.isfinite(state)) or "x0" in hostile or "d0" in hostile or "p0" in hostile


@property_test(ENTRY_EKF, 500, seeds().map(ship_case), seeds(), st.sampled_from(["y", "u"]))
def test_hostile_measurements_and_inputs_leave_the_filter_as_it_was(case, rng, what):
    _, ekf, ref = make(case)
    u = None
    for _ in range(int(rng.integers(0, 4))):
        y = gen.uniform(rng, -0.1, 0.1)
        if u is not None:
            ref.predict(u)
        ref.update(y)
        ekf.step(y, u)
        u = gen.uniform(rng, -0.5, 0.5)
    before = (ekf.state, ekf.covariance, ekf.disturbance)
    bad = pick(rng, [hostile_number(rng), hostile_array(rng, 1), [0.1, 0.2], np.zeros((1, 1, 1))])
    y, uu = (bad, u) if what == "y" else (0.05, bad if u is not None else pick(rng, [0.1, bad]))
    got = outcome(lambda: ekf.step(y, uu), {what, "u"}, own=True)
    if isinstance(got, Rejected):
        np.testing.assert_array_equal(ekf.state, before[0])
        np.testing.assert_array_equal(ekf.covariance, before[1])
        assert ekf.disturbance == before[2]
        # and the filter goes on as the oracle does
        if u is not None:
            ref.predict(u)
        ref.update(0.05)
        ekf.step(0.05, u)
        agrees(ekf, ref)


# ---------------------------------------------------------------------------------------
# The law on the estimate


def law_case(rng) -> dict:
    case = ship_case(rng)
    case["law"] = gen.law(rng, 2, ts=case["ts"])
    return case


@property_test(ENTRY_LAW, 700, seeds().map(law_case), seeds())
def test_a_bound_law_on_the_estimate_is_the_numpy_ekf_and_the_oracle_law(case, rng):
    ship, ekf, ref = make(case)
    law = case["law"]
    bound = law.controller.bind(ship, estimator=ekf)
    c = law.params
    limits = (c["du_min"], c["du_max"], c["u_prev0"])
    twin = oracle.oracle_for(ship)
    if law.kind == "smpc":
        want = oracle.SmpcLaw(twin, c["lam"], c["gamma"], c["sigma"], c["weight"], c["u_min"], c["u_max"], *limits, c["integral_gain"])  # fmt: skip
    else:
        want = oracle.ReachingLaw(twin, c["lam"], c["q"], c["eps"], c["ts"], c["phi"], c["u_min"], c["u_max"], *limits)
    g = case["ts"] ** 2 * case["K"] / case["T"]
    truth = TrueShip(case, rng)
    u_prev = None
    for k in range(int(rng.integers(1, 10))):
        if u_prev is not None:
            truth.advance(u_prev)
        y, yd = truth.measure(), gen.uniform(rng, -0.2, 0.2)
        u = bound.step(number_as(rng, y), reference=yd)
        if u_prev is not None:
            ref.predict(u_prev)
        ref.update(y)
        est = bound.estimate
        scale = np.abs(ref.x).max()
        np.testing.assert_allclose(est["state"], ref.x[:2], rtol=1e-9, atol=1e-9 * scale)
        # the law at the estimate, the ship's w^ = d_gain d^ = -g d^ in the model's f
        w = -g * est["disturbance"]
        if law.kind == "smpc":
            u_o, _, _ = want.step(list(est["state"]), [], [yd] * 3, w=w)
        else:  # the reaching law's model with w^ in its f, as the SMPC oracle adds it
            want.model = oracle.OraclePlant(2, 0, lambda x, e, w=w: twin.f(x, e) + w, twin.g, twin.p, twin.dgain)
            u_o, _, _ = want.step(list(est["state"]), [], [yd] * 3)
        assert math.isclose(u, u_o, rel_tol=1e-8, abs_tol=1e-9 * max(1.0, abs(u_o))), (k, u, u_o)
        u_prev = u


@property_test(ENTRY_LAW, 500, seeds().map(law_case), seeds(), st.booleans())
def test_hostile_measurements_leave_the_bound_law_as_it_was(case, rng, batched):
    ship, ekf, _ = make(case)
    ctrl = case["law"].controller
    lanes = int(rng.integers(1, 10)) if batched else None
    law = ctrl.bind(ship, batch=lanes, estimator=ekf) if lanes else ctrl.bind(ship, estimator=ekf)
    twin = ctrl.bind(ship, batch=lanes, estimator=ekf) if lanes else ctrl.bind(ship, estimator=ekf)
    good = lambda: rng.uniform(-0.1, 0.1, lanes) if lanes else gen.uniform(rng, -0.1, 0.1)  # noqa: E731
    for _ in range(int(rng.integers(0, 3))):
        y = good()
        np.testing.assert_array_equal(law.step(y, reference=0.05), twin.step(y, reference=0.05))
    before = law.estimate
    if lanes:
        bad = pick(
            rng,
            [
                np.zeros((lanes, 2)), np.zeros(lanes + 1), np.full(lanes, math.nan), np.full(lanes, math.inf),
                np.zeros(lanes, dtype=complex), np.full(lanes, "0.1"), hostile_number(rng), np.zeros((lanes, 1, 1)),
                [0.1] * (lanes - 1) + ["x"],
            ],
        )  # fmt: skip
    else:
        bad = pick(rng, [hostile_number(rng), hostile_array(rng, 1), [0.1, 0.2]])
    which = pick(rng, ["y", "reference", "eta"])
    args = {"y": bad if which == "y" else good(), "reference": hostile_number(rng) if which == "reference" else 0.05}
    if which == "eta":
        args["eta"] = pick(rng, [[0.0], np.zeros((lanes or 1, 1)), hostile_number(rng)])
    got = outcome(lambda: law.step(**{"xi" if k == "y" else k: v for k, v in args.items()}), {which, "y", "xi"}, own=True)  # fmt: skip
    if isinstance(got, Rejected):
        after = law.estimate
        for key in before:
            np.testing.assert_array_equal(after[key], before[key])
    else:  # a hostile-looking valid value (a 0-d array, +-0, a finite huge reference)
        twin.step(args["y"], reference=args["reference"])
    # the law goes on as its twin, which never saw the hostile call (the random measurements
    # do not follow the law: after a huge reference or a large input both may find the next
    # input or prediction not finite, the same error with the state unchanged)
    y = good()
    results = []
    for one in (law, twin):
        try:
            results.append(one.step(y, reference=0.05))
        except sr.ParameterError as exc:
            results.append(str(exc))
    np.testing.assert_array_equal(results[0], results[1])


STUDY_ARGS = ["estimator", "measurement_noise", "seed"]


@property_test(
    ENTRY_LAW,
    900,
    seeds().map(law_case),
    seeds(),
    st.lists(st.sampled_from(STUDY_ARGS), max_size=2, unique=True).map(frozenset),
)
def test_studies_with_an_estimator_are_the_step_api_fed_their_outputs(case, rng, hostile):
    ship, ekf, _ = make(case)
    ctrl = case["law"].controller
    steps = int(rng.integers(1, 25))
    noise = pick(rng, [0.0, 0.0, gen.uniform(rng, 0.0, 1e-3)])
    seed = int(rng.integers(0, 2**64, dtype=np.uint64))
    kw = dict(estimator=ekf, measurement_noise=noise, seed=seed)
    for name in hostile:
        if name == "estimator":
            kw[name] = pick(rng, [*NOT_NUMBERS[:6], EKF(ship_ode(), 1e-8, 1e-6), EKF(sr.models.InternalBenchmark(), 1e-8, 1e-6), ctrl])  # fmt: skip
        elif name == "measurement_noise":
            kw[name] = pick(rng, [hostile_number(rng), -1e-3])
        else:
            kw[name] = pick(rng, [-1, 2**64, 1.5, "0", None, math.nan])
    ref, _ = gen.signal(rng, steps + 2, -0.1, 0.1)
    dist, _ = gen.signal(rng, steps, -0.05, 0.05)
    run = dict(reference=ref, disturbance=dist, divergence_threshold=1e3)
    res = outcome(lambda: sr.simulate(ship, ctrl, steps, **run, **kw), set(hostile) | {"estimator"}, own=True)
    mc = outcome(
        lambda: sr.monte_carlo(ship, ctrl, steps, 2, **run, **kw, record=[0], threads=1),
        set(hostile) | {"estimator"},
        own=True,
    )
    if hostile:
        if not isinstance(res, Rejected):  # a valid value after all (a seed of 0, noise of -0.0)
            check_trajectory(res, steps, 2, 0)
        return
    valid = check_trajectory(res, steps, 2, 0)
    tr = mc.trajectories[0]
    np.testing.assert_array_equal(tr.u, res.u)
    np.testing.assert_array_equal(tr.y_hat, res.y_hat)
    if noise == 0.0:
        # the law fed the recorded outputs: the same inputs, bit for bit
        law = ctrl.bind(ship, estimator=ekf)
        yd = np.broadcast_to(np.asarray(ref, dtype=float), (steps + 2,)) if np.ndim(ref) == 0 else np.asarray(ref, dtype=float)  # fmt: skip
        for k in range(valid):
            u = law.step(res.y[k], reference=yd[k : k + 3])
            assert u == res.u[k], (k, u, res.u[k])
            assert law.estimate["state"][0] == res.y_hat[k]
