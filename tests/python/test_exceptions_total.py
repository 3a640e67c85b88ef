"""The exceptions promise (issue #23): ``except SmpcError`` catches every rejected value and
``ArgumentTypeError`` every wrong type, at every public entry point. Each entry point is
called with a valid set of arguments, then with each argument in turn replaced by values
of every wrong kind; each call succeeds or raises one of the two, never a plain
``ValueError``/``TypeError`` from numpy or ``float()``. And the package's own code raises
no bare ``ValueError``/``TypeError``/``KeyError``."""

import ast
import math
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs import analysis, distributed, disturbance, estimation, models, uncertainty

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "smpc_rs"
SHIP = models.ShipCourse(ts=0.1)
CTRL = sr.SMPC(lam=[-0.5], gamma=0.2, sigma=0.5)

#: Values of every wrong kind: a string, non-finite and huge numbers, a negative and a
#: zero, a bool, a complex number, empty and nested sequences, a mapping, an object.
BAD = ("x", math.nan, math.inf, 1e300, -1, 0, True, 1 + 2j, [], [[0.1, 0.2]], {"a": 1}, object(), None)


RESULT = sr.simulate(SHIP, CTRL, 40, reference=0.1)
STUDY = sr.monte_carlo(SHIP, CTRL, 40, 3, uncertainty={"K": 0.1})
SWEPT = sr.sweep(SHIP, CTRL, {"gamma": [0.1, 0.2], "sigma": [0.3, 0.5]}, 2, 40)


def bound_law():
    return CTRL.bind(SHIP)


def in_threads(function, **kwargs):
    """``function(executor, **kwargs)`` on a pool of two threads."""
    with ThreadPoolExecutor(2) as pool:
        return function(pool, **kwargs)


def stepped_filter():
    """An EKF past its first step (which takes no input)."""
    ekf = estimation.EKF(SHIP, 1e-4, 1e-3)
    ekf.step(0.0)
    return ekf


def plotted(method):
    """``method(**kw)``, its figure closed (the figures are not what this test looks at)."""

    def call(**kw):
        import matplotlib.pyplot as plt

        try:
            return method(**kw)
        finally:
            plt.close("all")

    return call


def plant_system(**kw):
    from smpc_rs.interop import control

    return control.plant_system(**kw)


def law_system(**kw):
    from smpc_rs.interop import control

    return control.law_system(**kw)


#: ``(name, callable, valid keyword arguments)``: every public entry point that takes values.
ENTRIES = [
    ("simulate", sr.simulate, dict(plant=SHIP, controller=CTRL, steps=20, reference=0.1, disturbance=0.05)),
    ("monte_carlo", sr.monte_carlo, dict(plant=SHIP, controller=CTRL, steps=20, runs=3, x0=[0.0, 0.0], seed=1)),
    ("sweep", sr.sweep, dict(plant=SHIP, controller=CTRL, grid={"gamma": [0.1, 0.2]}, runs=2, steps=20)),
    ("SMPC", sr.SMPC, dict(lam=[-0.5], gamma=0.2, sigma=0.5, weight=0.0, horizon=1, integral_gain=0.0)),
    ("ReachingLawSMC", sr.ReachingLawSMC, dict(lam=[-0.5], q=1.0, eps=0.1, ts=0.1)),
    ("BoundaryLayerSMC", sr.BoundaryLayerSMC, dict(lam=[-0.5], q=1.0, eps=0.1, ts=0.1, phi=0.1)),
    ("surface_from_poles", sr.surface_from_poles, dict(poles=[0.5, 0.4])),
    ("ShipCourse", models.ShipCourse, dict(ts=0.1, T=114.64, K=0.063, alpha=30.0)),
    ("Manipulator", models.Manipulator, {}),
    ("NonMinimumPhase", models.NonMinimumPhase, dict(a=0.3, b=0.5, c=1.1)),
    ("Expression", models.Expression, dict(r=1, eta_dim=0, f="0.9*x1", g="1", params={"a": 1.0})),
    ("with_params", SHIP.with_params, dict(K=0.07)),
    ("drift_gain", SHIP.drift_gain, dict(xi=[0.1, 0.0], eta=[])),
    ("BoundLaw.step", lambda **kw: bound_law().step(**kw), dict(xi=[0.1, 0.0], reference=0.0)),
    ("Constant", disturbance.Constant, dict(value=0.05)),
    ("Gaussian", disturbance.Gaussian, dict(mean=0.0, std=1.0)),
    ("disturbance.Uniform", disturbance.Uniform, dict(low=-1.0, high=1.0)),
    ("Sine", disturbance.Sine, dict(amplitude=1.0, period=10.0, phase=0.0)),
    ("RandomWalk", disturbance.RandomWalk, dict(step_std=0.1, bound=1.0)),
    ("disturbance.Sequence", disturbance.Sequence, dict(values=[0.1, 0.2])),
    ("as_disturbance", disturbance.as_disturbance, dict(value=0.1)),
    ("uncertainty.Uniform", uncertainty.Uniform, dict(rel=0.1)),
    ("Normal", uncertainty.Normal, dict(rel_std=0.1)),
    ("Choice", uncertainty.Choice, dict(values=[0.9, 1.1])),
    ("as_uncertainty", uncertainty.as_uncertainty, dict(value=0.1)),
    ("characteristic_polynomial", analysis.characteristic_polynomial, dict(gamma=0.2, sigma=0.5)),
    ("sliding_poles", analysis.sliding_poles, dict(gamma=0.2, sigma=0.5, integral_gain=0.1)),
    ("spectral_radius", analysis.spectral_radius, dict(gamma=0.2, sigma=0.5)),
    ("is_stable", analysis.is_stable, dict(gamma=0.2, sigma=0.5)),
    ("stability_boundary", analysis.stability_boundary, dict(sigma=[0.1, 0.5])),
    ("stability_region", analysis.stability_region, dict(gammas=[0.1, 0.5], sigmas=[0.2], integral_gain=0.0)),
    ("boundary_distance", analysis.boundary_distance, dict(gamma=0.2, sigma=0.5)),
    ("impulse_response", analysis.impulse_response, dict(gamma=0.2, sigma=0.5, n=5)),
    ("impulse_l1_norm", analysis.impulse_l1_norm, dict(gamma=0.2, sigma=0.5, rtol=1e-9, max_terms=1000)),
    ("ultimate_bound", analysis.ultimate_bound, dict(gamma=0.2, sigma=0.5, mu=0.1)),
    ("paper_bound", analysis.paper_bound, dict(mu=0.1, eps=0.0)),
    ("sliding_response", analysis.sliding_response, dict(gamma=0.2, sigma=0.5, w=[0.01, 0.02], s0=0.0)),
    ("worst_case_disturbance", analysis.worst_case_disturbance, dict(gamma=0.2, sigma=0.5, mu=0.1, steps=5)),
    ("physical_disturbance", analysis.physical_disturbance, dict(plant=SHIP, w=[1e-6, 2e-6])),
    (
        "internal_dynamics_bounded",
        analysis.internal_dynamics_bounded,
        dict(
            plant=models.NonMinimumPhase(c=0.5),
            xi_bound=0.1,
            steps=40,
            seed=0,
            reference=0.0,
            eta0=[0.0],
            random_drives=1,
            growth_tol=1.25,
            blowup=1e12,
        ),
    ),
    ("zero_dynamics", analysis.zero_dynamics, dict(plant=SHIP, x_eq=[0.0, 0.0], u_eq=0.0)),
    ("EKF", estimation.EKF, dict(model=SHIP, process_noise=1e-4, measurement_noise=1e-3, x0=[0.0, 0.0])),
    (
        "EKF.step",
        lambda **kw: stepped_filter().step(**kw),
        dict(y=[0.01], u=0.1),
    ),
    ("internal", models.NonMinimumPhase().internal, dict(xi=[0.1, 0.0], eta=[0.0])),
    ("BatchLaw.step", lambda **kw: CTRL.bind(SHIP, batch=2).step(**kw), dict(xi=[[0.1, 0.0], [0.0, 0.1]])),
    (
        "PythonPlant",
        models.PythonPlant,
        dict(r=1, eta_dim=0, f=lambda xi, eta, p: 0.9 * xi[0], g=lambda xi, eta, p: 1.0, dgain=1.0, params={"a": 1.0}),
    ),
    (
        "StateSpace",
        models.StateSpace,
        dict(states=["x", "v"], output="x", rhs=["v", "-a*x + u"], ts=0.1, params={"a": 1.0}, substeps=2),
    ),
    ("SimulationResult.metrics", RESULT.metrics, dict(transient=5, hf_cutoff=0.25, settling_band=0.02)),
    ("SimulationResult.plot", plotted(RESULT.plot), dict(units="deg", y_label="y", ts=0.1, title="t")),
    ("MonteCarloResult.plot", plotted(STUDY.plot), dict(metrics="rms_error", against="K", bins=5, log=False)),
    ("SweepResult.lowest", SWEPT.lowest, dict(metric="rms_error")),
    (
        "SweepResult.plot",
        plotted(SWEPT.plot),
        dict(metrics="rms_error", x="gamma", y="sigma", units=None, log=False, annotate=True),
    ),
    (
        "tune",
        sr.tune,
        dict(
            plant=SHIP,
            controller=CTRL,
            space={"gamma": (0.0, 0.4)},
            objective="mean:rms_error",
            runs=2,
            steps=20,
            trials=2,
            seed=0,
        ),
    ),
    ("concat", distributed.concat, dict(parts=[STUDY, sr.monte_carlo(SHIP, CTRL, 40, 2, first_run=3)])),
    (
        "monte_carlo_distributed",
        lambda **kw: in_threads(distributed.monte_carlo_distributed, **kw),
        dict(plant=SHIP, controller=CTRL, steps=20, runs=4, chunk_runs=2, first_run=0),
    ),
    (
        "sweep_distributed",
        lambda **kw: in_threads(distributed.sweep_distributed, **kw),
        dict(plant=SHIP, controller=CTRL, grid={"gamma": [0.1, 0.2]}, runs=2, steps=20, chunk_runs=1),
    ),
    ("plant_system", plant_system, dict(plant=SHIP, name="ship", dt=0.1)),
    ("law_system", law_system, dict(controller=CTRL, model=SHIP, name="law", dt=0.1)),
]


def calls():
    for entry, function, valid in ENTRIES:
        yield pytest.param(entry, function, valid, None, None, id=f"{entry}-valid")
        for argument in valid:
            for i, bad in enumerate(BAD):
                yield pytest.param(entry, function, valid, argument, bad, id=f"{entry}-{argument}-{i}")


def outcome(function, valid, argument, bad):
    """What ``function`` does with ``argument`` made ``bad``: ``None`` (it ran) or the exception."""
    kwargs = dict(valid)
    if argument is not None:
        kwargs[argument] = bad
    try:
        function(**kwargs)
    except Exception as e:  # noqa: BLE001 - what the test is about
        return e
    return None


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize(("entry", "function", "valid", "argument", "bad"), list(calls()))
def test_every_rejection_is_an_smpc_error_or_an_argument_type_error(entry, function, valid, argument, bad):
    e = outcome(function, valid, argument, bad)
    if e is None:
        return
    assert argument is not None, f"the valid call is refused: {type(e).__name__}: {e}"
    assert isinstance(e, (sr.SmpcError, sr.ArgumentTypeError)), (
        f"{argument} = {bad!r}: {type(e).__module__}.{type(e).__name__}: {e}"
    )


#: The rejections once raised as plain ``ValueError``/``TypeError`` by the compiled core
#: outside ``src/python/error.rs`` (issue #23), each triggered from Python:
#: ``(call, class, .name, .allowed, .value, message)``.
FORMERLY_BARE = [
    (
        lambda: SHIP.drift_gain([0.1, 0.0, 0.0]),
        sr.ParameterError,
        "xi",
        "the plant needs 2",
        3,
        "xi has length 3, but the plant needs 2",
    ),
    (
        lambda: models.NonMinimumPhase().internal([0.1], [0.0]),
        sr.ParameterError,
        "xi",
        "the plant needs 2",
        1,
        "xi has length 1, but the plant needs 2",
    ),
    (
        lambda: models.NonMinimumPhase().internal([0.1, 0.0], [0.0, 0.0]),
        sr.ParameterError,
        "eta",
        "the plant needs 1",
        2,
        "eta has length 2, but the plant needs 1",
    ),
    (
        lambda: RESULT.metrics(hf_cutoff=0.5),
        sr.ParameterError,
        "hf_cutoff",
        "in (0, 0.5) cycles per step",
        0.5,
        "hf_cutoff must be in (0, 0.5) cycles per step, got 0.5",
    ),
    (
        lambda: RESULT.metrics(transient=40),
        sr.ParameterError,
        "transient",
        "an integer in [0, steps) = [0, 40)",
        40,
        "transient must be an integer in [0, steps) = [0, 40), got 40",
    ),
    (
        lambda: sr._core.trajectory_metrics(
            RESULT.y, RESULT.y_ref, RESULT.s, RESULT.u[:-1], np.zeros(0), 0, 0, 0.25, None, None, 0.1
        ),
        sr.ParameterError,
        "u",
        "it needs one entry per step of y (40 steps)",
        39,
        "u has length 39, but it needs one entry per step of y (40 steps)",
    ),
    (
        lambda: sr._core.trajectory_metrics(
            RESULT.y, RESULT.y_ref, RESULT.s, RESULT.u, np.zeros(0), 0, 0, 0.25, None, None, -1.0
        ),
        sr.ParameterError,
        "ts",
        "a finite sampling period > 0 (the time unit of settling_time and iae)",
        -1.0,
        "ts must be a finite sampling period > 0 (the time unit of settling_time and iae), got -1",
    ),
    (
        lambda: sr.simulate(
            models.PythonPlant(1, 0, f=lambda xi, eta, p: "0.5", g=lambda xi, eta, p: 1.0), sr.SMPC(lam=[]), 5
        ),
        sr.ArgumentTypeError,
        "the result of PythonPlant.f",
        "a real number (float)",
        "0.5",
        "the result of PythonPlant.f must be a real number (float), got str",
    ),
    (
        lambda: sr.simulate(
            models.PythonPlant(
                1, 1, f=lambda xi, eta, p: 0.0, g=lambda xi, eta, p: 1.0, p=lambda xi, eta, p: [0.0, 0.0, 0.0]
            ),
            sr.SMPC(lam=[]),
            5,
        ),
        sr.ParameterError,
        "the result of PythonPlant.p",
        "the plant has eta_dim = 1",
        3,
        "the result of PythonPlant.p has length 3, but the plant has eta_dim = 1",
    ),
]


@pytest.mark.parametrize(("call", "cls", "name", "allowed", "value", "message"), FORMERLY_BARE)
def test_the_core_rejections_once_bare_are_package_errors(call, cls, name, allowed, value, message):
    with pytest.raises(cls) as e:
        call()
    assert type(e.value) is cls, type(e.value).__mro__
    assert str(e.value) == message
    assert (e.value.name, e.value.allowed, e.value.value) == (name, allowed, value)
    assert isinstance(e.value, sr.SmpcError) != (cls is sr.ArgumentTypeError)


def test_the_core_raises_builtin_errors_only_through_the_mapping():
    """Every ``Py*Error::new_err`` of the compiled core is in ``src/python/error.rs`` (the one
    mapping), so that a new rejection cannot bypass the package's classes unseen."""
    src = PACKAGE.parents[1] / "src"
    constructors = re.compile(r"\bPy\w*(?:Error|Exception|Interrupt|Warning)::new_err\b|\bPyErr::new::<")
    found = [
        f"{path.relative_to(src)}:{number}"
        for path in sorted(src.rglob("*.rs"))
        if path != src / "python" / "error.rs"
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if constructors.search(line)
    ]
    assert not found, found
    mapping = (src / "python" / "error.rs").read_text(encoding="utf-8")
    assert constructors.search(mapping), "the pattern finds the constructors where they are"


def test_the_table_covers_what_it_says():
    assert {e for e, _, _ in ENTRIES} >= {"simulate", "monte_carlo", "sweep", "SMPC", "surface_from_poles"}
    public = {n for n in analysis.__all__ if callable(getattr(analysis, n)) and n[0].islower()}
    helpers = {"unstable_poles", "unstable_design", "warn_if_unstable_design", "quiet_design_warnings"}
    assert public - helpers <= {e for e, _, _ in ENTRIES}, "every theory function with values is driven"
    with pytest.raises(sr.ArgumentTypeError):
        sr.simulate(SHIP, CTRL, "20")
    assert np.isfinite(sr.simulate(SHIP, CTRL, 20).y).all()


BARE = {"ValueError", "TypeError", "KeyError", "IndexError"}


def test_the_package_raises_no_bare_builtin_errors():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name) and exc.id in BARE:
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} raise {exc.id}")
    assert not found, found
