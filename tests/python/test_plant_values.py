"""Every path that builds a plant from parameter values (with_params, uncertainty draws,
a sweep over a plant parameter), for each kind of plant: each parameter reaches the
equations with its own value, in its own place. (The core builds these plants from
the plant's own parameter list, so a wrong count cannot occur; the Rust unit tests
check that a wrong count given to the core is an error, not a panic.)"""

import numpy as np
import pytest

import smpc_rs as sr

NOMINAL = {"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0}
STEPS, X0 = 200, [-0.05, 0.0]
CTRL = sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)
YD = 0.1 * np.sin(2 * np.pi * 0.1 * np.arange(STEPS + 2) / 30)


def ship_f(x, p):
    """The ship's drift, eq. (26), written out (the same text as the Expression's)."""
    ts, T, alpha = p["ts"], p["T"], p["alpha"]
    return (ts / T - 1) * x[0] + (2 - ts / T) * x[1] - alpha / (T * ts) * (x[1] - x[0]) ** 3


class Seen:
    """A PythonPlant ship whose callables record the parameter dicts they receive."""

    def __init__(self):
        self.params = []

    def plant(self, **params):
        def f(x, eta, p):
            self.params.append(dict(p))
            return ship_f(x, p)

        return sr.models.PythonPlant(
            2,
            0,
            f=f,
            g=lambda x, eta, p: p["ts"] ** 2 * p["K"] / p["T"],
            dgain=lambda p: -(p["ts"] ** 2) * p["K"] / p["T"],
            params={**NOMINAL, **params},
        )


def expression(**params):
    return sr.models.Expression(
        2,
        0,
        f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
        g="ts^2*K/T",
        dgain="-ts^2*K/T",
        params={**NOMINAL, **params},
    )


KINDS = {
    "ShipCourse": lambda **p: sr.models.ShipCourse(**p),
    "Expression": expression,
    "PythonPlant": lambda **p: Seen().plant(**p),
}


def run(plant, model=None, d=0.05):
    return sr.simulate(plant, CTRL, STEPS, YD, X0, None, d, model=model, divergence_threshold=1e6)


@pytest.mark.parametrize("kind", KINDS)
def test_with_params_equals_a_plant_built_with_those_values(kind):
    make = KINDS[kind]
    changed = {"T": 100.0, "alpha": 25.0}
    copy = make().with_params(**changed)
    assert copy.params == {**NOMINAL, **changed}
    fresh = make(**changed)
    a, b = run(copy, model=make()), run(fresh, model=make())
    for key in ("y", "u", "s"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    # and it differs from the nominal plant's run: the values arrived
    assert not np.array_equal(a.y, run(make(), model=make()).y)


def test_each_drawn_parameter_reaches_its_place_in_a_python_plant():
    seen = Seen()
    plant = seen.plant()
    # Choice draws exact values, one parameter first and one last in declaration order.
    ts_values, alpha_values = [0.1, 0.05], [20.0, 40.0]
    mc = sr.monte_carlo(
        plant,
        CTRL,
        20,
        6,
        x0=X0,
        uncertainty={"alpha": sr.uncertainty.Choice(alpha_values), "ts": sr.uncertainty.Choice(ts_values)},
        seed=3,
        model=sr.models.ShipCourse(),
    )
    assert set(mc.params["ts"]) <= set(ts_values) and set(mc.params["alpha"]) <= set(alpha_values)
    assert len(set(zip(mc.params["ts"], mc.params["alpha"]))) > 1
    drawn = {(float(t), float(a)) for t, a in zip(mc.params["ts"], mc.params["alpha"])}
    # f saw exactly the drawn pairs, with T and K nominal and every name present.
    assert {(p["ts"], p["alpha"]) for p in seen.params} == drawn
    assert all(list(p) == list(NOMINAL) and p["T"] == NOMINAL["T"] and p["K"] == NOMINAL["K"] for p in seen.params)


@pytest.mark.parametrize("kind", KINDS)
def test_uncertainty_draws_are_the_runs_of_with_params_plants(kind):
    make = KINDS[kind]
    plant = make()
    mc = sr.monte_carlo(
        plant,
        CTRL,
        STEPS,
        9,
        reference=YD,
        x0=X0,
        disturbance=0.05,
        uncertainty={"K": 0.2, "alpha": sr.uncertainty.Normal(0.1), "ts": 0.05},
        seed=11,
        record=[0, 4, 8],
        model=make(),
    )
    assert mc.params["T"].tolist() == [NOMINAL["T"]] * 9
    for name, rel in (("K", 0.2), ("ts", 0.05)):
        assert np.all(np.abs(mc.params[name] / NOMINAL[name] - 1) <= rel) and mc.params[name].std() > 0
    for i, tr in mc.trajectories.items():
        drawn = {n: float(mc.params[n][i]) for n in NOMINAL}
        res = run(make(**drawn), model=make())
        np.testing.assert_array_equal(res.u, tr.u, err_msg=f"run {i}")
        np.testing.assert_array_equal(res.y, tr.y, err_msg=f"run {i}")


@pytest.mark.parametrize("kind", KINDS)
def test_a_sweep_over_a_plant_parameter_draws_it(kind):
    make = KINDS[kind]
    sw = sr.sweep(
        make(),
        CTRL,
        grid={"uncertainty.K": [0.0, 0.3], "gamma": [0.3]},
        runs=5,
        steps=STEPS,
        reference=YD,
        x0=X0,
        disturbance=0.05,
        seed=2,
        record=[3],
        model=make(),
    )
    assert sw.uncertain == ("uncertainty.K",)
    nominal, spread = sw.results
    assert nominal.params["K"].tolist() == [NOMINAL["K"]] * 5
    assert np.all(np.abs(spread.params["K"] / NOMINAL["K"] - 1) <= 0.3) and spread.params["K"].std() > 0
    drawn = make(K=float(spread.params["K"][3]))
    np.testing.assert_array_equal(run(drawn, model=make()).u, spread.trajectories[3].u)
    np.testing.assert_array_equal(run(make(), model=make()).u, nominal.trajectories[3].u)


def test_kinds_agree_with_each_other():
    runs = {kind: run(make(K=0.07), model=make()) for kind, make in KINDS.items()}
    for kind in ("Expression", "PythonPlant"):
        np.testing.assert_allclose(runs[kind].y, runs["ShipCourse"].y, rtol=1e-9, atol=1e-12, err_msg=kind)


def test_a_python_plant_without_parameters_runs_a_study():
    plant = sr.models.PythonPlant(1, 0, f=lambda x, eta, p: 0.5 * x[0], g=lambda x, eta, p: 1.0)
    mc = sr.monte_carlo(plant, sr.SMPC(lam=[]), 10, 3, x0=[1.0], x0_spread=0.5, record=[1])
    assert plant.params == {} and mc.params == {}
    assert np.all(np.isfinite(mc.metrics["rms_error"]))
    with pytest.raises(sr.ParameterError, match=r"uncertainty must be keyed by parameters of PythonPlant \(\)"):
        sr.monte_carlo(plant, sr.SMPC(lam=[]), 10, 3, x0=[1.0], uncertainty={"K": 0.1})
