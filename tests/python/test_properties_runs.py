"""Property suites of the runs: ``simulate``, ``monte_carlo`` and ``sweep`` over generated
valid arguments (checked against the oracle) and hostile ones (the contract of ``hostile.py``)."""

from __future__ import annotations

import math

import numpy as np
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    check_trajectory,
    hostile_array,
    hostile_integer,
    hostile_number,
    number_as,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st
from oracle import numpy_metrics

import smpc_rs as sr

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5])
#: A good call and its result, run after every hostile call: an exception or state left
#: behind by the hostile call would show here.
GOOD = dict(plant=SHIP, controller=CTRL, steps=12, reference=0.1, x0=[-0.05, 0.0], disturbance=0.05)
GOOD_Y = sr.simulate(**GOOD).y


def still_good() -> None:
    np.testing.assert_array_equal(sr.simulate(**GOOD).y, GOOD_Y)


#: Where the oracle comparison stops (states, inputs): beyond it a run is blowing up, and the
#: rounding differences of two correct implementations grow with it (1e-5 relative at 1e57).
MODERATE = {"x": 1e6, "u": 1e12}


def compare(res, want: dict, valid: int) -> None:
    """The run's series equal the oracle's over its valid steps (to rounding), up to the
    step before the oracle's run leaves ``MODERATE``."""
    key = "x" if "x" in want else "u"
    size = np.abs(np.asarray(want[key])).reshape(len(want["u"]), -1).max(axis=1, initial=0.0)
    big = np.flatnonzero(~(size < MODERATE[key]))
    valid = min(valid, int(big[0]) if big.size else valid)
    for key, series in want.items():
        got = getattr(res, key)[:valid]
        ref = np.asarray(series)[:valid]
        finite = ref[np.isfinite(ref)]
        scale = max(1.0, float(np.max(np.abs(finite)))) if finite.size else 1.0
        np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9 * scale, err_msg=key)


def hostile_subset(names: list[str], most: int = 3) -> st.SearchStrategy[frozenset]:
    """Which arguments to make hostile: one to ``most`` of ``names`` (drawn by hypothesis,
    so a failure shrinks to the fewest)."""
    return st.lists(st.sampled_from(names), min_size=1, max_size=most, unique=True).map(frozenset)


# ---------------------------------------------------------------------------------------
# simulate


def simulate_case(rng):
    """Valid arguments of ``simulate`` and what the oracle needs."""
    plant = gen.plant(rng)
    law = gen.law(rng, plant.r)
    steps = int(rng.integers(1, 26))
    reference, yd = gen.signal(rng, steps + plant.r)
    kwargs = dict(plant=plant, controller=law.controller, steps=steps, reference=reference)
    x0 = np.zeros(plant.r)
    if rng.random() < 0.5:
        kwargs["x0"], x0 = gen.vector(rng, plant.r)
    eta0 = np.zeros(plant.eta_dim)
    if rng.random() < 0.5:
        kwargs["eta0"], eta0 = gen.vector(rng, plant.eta_dim)
    kwargs["disturbance"], d = gen.signal(rng, steps)
    model = gen.model(rng, plant)
    if model is not None:
        kwargs["model"] = model
    threshold = math.inf
    if rng.random() < 0.5:
        threshold = gen.uniform(rng, 0.5, 1e9)
        kwargs["divergence_threshold"] = number_as(rng, threshold)
    return kwargs, law, dict(yd=yd, d=d, x0=x0, eta0=eta0, model=model or plant, threshold=threshold)


def expected_divergence(want: dict, threshold: float) -> tuple[int, bool]:
    """The oracle's first step over ``threshold`` (or non-finite), and whether that step is
    unsure (a value too near the threshold, or an overflow: then it is not compared)."""
    steps = len(want["u"])
    for k in range(steps):
        values = np.concatenate([want["x"][k], want["eta"][k], [want["u"][k]]])
        if not np.all(np.isfinite(values)):
            return k, True
        if np.any(np.abs(np.abs(values) - threshold) <= 1e-6 * threshold):
            return k, True
        if np.any(np.abs(values) > threshold):
            return k, False
    return steps, False


@property_test("simulate", 1300, seeds().map(simulate_case))
def test_simulate_agrees_with_the_oracle(case):
    kwargs, law, o = case
    res = sr.simulate(**kwargs)
    plant, steps = kwargs["plant"], kwargs["steps"]
    valid = check_trajectory(res, steps, plant.r, plant.eta_dim)
    np.testing.assert_array_equal(res.y_ref, o["yd"][:steps])
    np.testing.assert_array_equal(res.d, o["d"])
    want = law.run(plant, o["model"], steps, o["yd"], o["d"], o["x0"], o["eta0"])
    if law.kind == "smpc":
        stop, unsure = expected_divergence(want, o["threshold"])
        if not unsure:
            assert valid == stop, f"diverged at {res.diverged_at} ({res.diverged_reason}), the oracle at {stop}"
        compare(res, {k: want[k] for k in ("y", "u", "s", "s_bar", "x")}, min(valid, stop))
    else:
        compare(res, want, valid)


def hostile_value(rng, name: str, kwargs: dict, plant) -> object:
    """A hostile value of one argument of simulate, monte_carlo or sweep."""
    # (an int, not a bool: a hostile True is no length)
    steps = kwargs["steps"] if type(kwargs.get("steps")) is int and 0 < kwargs["steps"] < 100 else 10
    runs = kwargs["runs"] if type(kwargs.get("runs")) is int and 0 < kwargs["runs"] < 100 else 2
    r, m = plant.r, plant.eta_dim
    params = sorted(plant.params)
    choices = {
        "plant": lambda: pick(rng, [*NOT_NUMBERS, sr.models.ShipCourse, CTRL, plant._core]),
        "controller": lambda: pick(
            rng, [*NOT_NUMBERS, sr.SMPC, SHIP, sr.SMPC(lam=[]), sr.SMPC(lam=[-0.5, 0.06]), sr.SMPC(lam=[0.1] * 5)]
        ),
        "steps": lambda: hostile_integer(rng),
        "reference": lambda: pick(rng, [hostile_array(rng, steps + r), hostile_number(rng)]),
        "x0": lambda: pick(rng, [hostile_array(rng, r), [0.0] * (r + 1)]),
        "eta0": lambda: pick(rng, [hostile_array(rng, m), [0.0] * (m + 1)]),
        "disturbance": lambda: pick(
            rng,
            [
                hostile_array(rng, steps),
                sr.disturbance.Constant(0.1, channel=("x", 5)),
                sr.disturbance.Constant(0.1, channel=("eta", 3)),
                sr.disturbance.Sequence(np.zeros(steps - 1)),
                sr.uncertainty.Uniform(0.1),
            ],
        ),
        "model": lambda: pick(
            rng, [*NOT_NUMBERS[1:], sr.models.InternalBenchmark(), sr.models.Expression(3, 0, "x3", "1"), CTRL]
        ),
        "divergence_threshold": lambda: hostile_number(rng),
        # Valid counts that run for minutes are not generated (Ctrl-C stops them:
        # test_interrupts.py); runs of 10**15 need more memory than exists: a MemoryError.
        "runs": lambda: pick(rng, [hostile_integer(rng), 10**15]),
        "uncertainty": lambda: pick(
            rng,
            [
                *NOT_NUMBERS[1:],
                {"nope": 0.1},
                {1: 0.1},
                {params[0]: "0.1"},
                {params[0]: True},
                {params[0]: math.nan},
                {params[0]: -0.5},
                {params[0]: sr.disturbance.Gaussian()},
                {params[0]: sr.uncertainty.Choice([])},
                {params[0]: sr.uncertainty.Choice([math.nan])},
                {params[0]: sr.uncertainty.Normal(math.inf)},
                [(params[0], 0.1)],
            ],
        ),
        "seed": lambda: hostile_integer(rng),
        "first_run": lambda: hostile_integer(rng),
        "threads": lambda: pick(rng, [hostile_integer(rng), 10**6]),
        "transient": lambda: pick(rng, [hostile_integer(rng), steps, steps + 5]),
        "record": lambda: pick(
            rng, [*NOT_NUMBERS, "012", 5, [1.9], [-1], [True], [runs + 100], [2**64], np.array([0.5]), [[0]]]
        ),
        "measurement_noise": lambda: hostile_number(rng),
        "x0_spread": lambda: pick(rng, [hostile_number(rng), hostile_array(rng, r)]),
        "eta0_spread": lambda: pick(rng, [hostile_number(rng), hostile_array(rng, m)]),
        "hf_cutoff": lambda: hostile_number(rng),
        "settling_band": lambda: hostile_number(rng),
        "settling_band_abs": lambda: hostile_number(rng),
    }
    return choices[name]()


#: What an error about a hostile argument may name besides it: a length is checked against
#: ``steps`` and the plant's shape, a controller against the plant, a disturbance by its class.
RELATED = {
    "controller": {"lam"},
    "plant": {"model", "lam", "x0", "eta0"},
    "model": {"plant"},
    "steps": {"reference", "disturbance", "transient", "Sequence"},
    "runs": {"first_run", "record"},
    "first_run": {"record", "runs"},
    "disturbance": {"channel", "Sequence", "x", "eta"},
    "uncertainty": {"Choice", "Normal", "Uniform"},
    "record": {"runs", "first_run"},
    "settling_band": {"settling_band_abs"},
    "settling_band_abs": {"settling_band"},
}


def allowed_names(hostile) -> set:
    return set(hostile).union(*(RELATED.get(n, set()) for n in hostile))


SIMULATE_ARGS = ["plant", "controller", "steps", "reference", "x0", "eta0", "disturbance", "model"]
SIMULATE_ARGS.append("divergence_threshold")


@st.composite
def hostile_simulate_case(draw):
    rng = draw(seeds())
    kwargs, _, _ = simulate_case(rng)
    hostile = draw(hostile_subset(SIMULATE_ARGS))
    for name in sorted(hostile):
        kwargs[name] = hostile_value(rng, name, kwargs, kwargs["plant"] if "plant" not in hostile else SHIP)
    return kwargs, hostile


@property_test("simulate", 900, hostile_simulate_case())
def test_simulate_with_hostile_arguments_keeps_the_contract(case):
    kwargs, hostile = case
    res = outcome(lambda: sr.simulate(**kwargs), allowed_names(hostile), frozenset({"steps"}))
    if not isinstance(res, Rejected):
        plant = kwargs["plant"]
        check_trajectory(res, kwargs["steps"], plant.r, plant.eta_dim)
    still_good()


# ---------------------------------------------------------------------------------------
# monte_carlo


def disturbance_process(rng):
    """A random disturbance process (or a sum of two) on the matched channel."""

    def one():
        kind = pick(rng, ["Constant", "Gaussian", "Uniform", "Sine", "RandomWalk"])
        if kind == "Constant":
            return sr.disturbance.Constant(gen.uniform(rng, -1, 1))
        if kind == "Gaussian":
            return sr.disturbance.Gaussian(gen.uniform(rng, -1, 1), gen.uniform(rng, 0, 0.5))
        if kind == "Uniform":
            lo, hi = sorted([gen.uniform(rng, -1, 1), gen.uniform(rng, -1, 1)])
            return sr.disturbance.Uniform(lo, hi)
        if kind == "Sine":
            return sr.disturbance.Sine(gen.uniform(rng, -1, 1), gen.uniform(rng, 2, 100), pick(rng, [None, 0.3]))
        return sr.disturbance.RandomWalk(gen.uniform(rng, 0, 0.2), gen.uniform(rng, 0.1, 2))

    first = one()
    return first + one() if rng.random() < 0.5 else first


def uncertainty_spec(rng, plant):
    """Up to two parameters drawn per run (relative levels below 0.3, so no sign flips)."""
    names = sorted(plant.params)
    spec = {}
    for name in rng.choice(names, size=int(rng.integers(3)), replace=False):
        level = gen.uniform(rng, 0.0, 0.3)
        p = plant.params[name]
        spec[str(name)] = pick(
            rng,
            [
                level,
                sr.uncertainty.Uniform(level),
                sr.uncertainty.Normal(level / 3),
                sr.uncertainty.Choice([p, p * 1.1]),
            ],
        )
    return spec


def monte_carlo_case(rng):
    plant = gen.plant(rng)
    law = gen.law(rng, plant.r)
    steps, runs = int(rng.integers(1, 16)), int(rng.integers(1, 5))
    first_run = pick(rng, [0, 0, 7, 2**63, 2**64 - 5])
    kwargs = dict(plant=plant, controller=law.controller, steps=steps, runs=runs, first_run=first_run)
    kwargs["seed"] = pick(rng, [0, 1, 2**64 - 1, int(rng.integers(0, 2**63))])
    kwargs["threads"] = pick(rng, [1, 1, 1, 1, 2, None])
    kwargs["reference"], yd = gen.signal(rng, steps + plant.r)
    if rng.random() < 0.5:
        kwargs["x0"], _ = gen.vector(rng, plant.r)
    if plant.eta_dim and rng.random() < 0.5:
        kwargs["eta0"], _ = gen.vector(rng, plant.eta_dim)
    if rng.random() < 0.5:
        kwargs["disturbance"] = disturbance_process(rng)
    else:
        kwargs["disturbance"], _ = gen.signal(rng, steps)
    kwargs["uncertainty"] = uncertainty_spec(rng, plant)
    model = gen.model(rng, plant)
    if model is not None:
        kwargs["model"] = model
    if rng.random() < 0.5:
        kwargs["transient"] = int(rng.integers(0, steps))
    if rng.random() < 0.25:
        kwargs["x0_spread"] = pick(rng, [0.01, [0.01] * plant.r])
    if rng.random() < 0.25:
        kwargs["measurement_noise"] = gen.uniform(rng, 0.0, 0.01)
    kwargs["divergence_threshold"] = pick(rng, [1e6, 1e3, math.inf])
    kwargs["hf_cutoff"] = pick(rng, [0.25, 0.1, 0.45])
    band = pick(rng, ["settling_band", "settling_band_abs", None])
    if band is not None:
        kwargs[band] = pick(rng, [0.05, 0.5, 1.0])
    kwargs["record"] = [first_run + int(i) for i in rng.integers(0, runs, int(rng.integers(0, runs + 1)))]
    return kwargs, law, yd


def check_study(mc, kwargs) -> None:
    """Per-run invariants: metrics NaN exactly for the diverged runs, known reasons, and the
    recorded runs' invariants, consistent with the per-run metrics."""
    runs, steps = kwargs["runs"], kwargs["steps"]
    assert mc.runs == runs and mc.first_run == kwargs.get("first_run", 0)
    assert mc.run_index[0] == mc.first_run and mc.run_index.dtype == np.uint64
    diverged, at = mc.metrics["diverged"], mc.metrics["diverged_at"]
    assert np.array_equal(diverged, at >= 0) and np.all(at < steps)
    for name in ("max_abs_error", "max_abs_s", "max_abs_u", "tv_u", "effort", "du_sign_changes"):
        values = mc.metrics[name]
        assert np.all(np.isnan(values[diverged])) and not np.any(np.isnan(values[~diverged])), name
    assert set(mc.metrics["diverged_reason"][diverged]) <= set(sr._core.DIVERGENCE_REASONS)
    plant = kwargs["plant"]
    assert set(mc.params) <= set(plant.params) and all(v.shape == (runs,) for v in mc.params.values())
    for i, tr in mc.trajectories.items():
        j = i - mc.first_run
        assert 0 <= j < runs
        valid = check_trajectory(tr, steps, plant.r, plant.eta_dim)
        assert (valid < steps) == bool(diverged[j]) and (not diverged[j] or valid == at[j])


@property_test("monte_carlo", 1300, seeds().map(monte_carlo_case))
def test_monte_carlo_agrees_with_the_oracle(case):
    kwargs, law, yd = case
    mc = sr.monte_carlo(**kwargs)
    check_study(mc, kwargs)
    assert sorted(mc.trajectories) == sorted(set(kwargs["record"]))
    plant, steps = kwargs["plant"], kwargs["steps"]
    model = kwargs.get("model") or plant
    transient = kwargs.get("transient", steps // 2)
    for i, tr in mc.trajectories.items():
        j = i - mc.first_run
        valid = steps if tr.diverged_at is None else tr.diverged_at
        if kwargs.get("measurement_noise", 0.0) == 0.0 and valid > 0:
            # The run again in the oracle, with its drawn parameters, initial state and disturbance.
            drawn = plant.with_params(**{name: float(v[j]) for name, v in mc.params.items()})
            want = law.run(drawn, model, steps, yd, tr.d, tr.x[0], tr.eta[0])
            compare(tr, {"u": want["u"], "s": want["s"]}, valid)
        if tr.diverged_at is None:
            bands = {k: kwargs[k] for k in ("settling_band", "settling_band_abs") if k in kwargs}
            want_m = numpy_metrics(tr, transient, kwargs["hf_cutoff"], **bands)
            for k, v in want_m.items():
                if k == "rms_du" and not math.isfinite(v):
                    continue  # input steps above sqrt(f64::MAX): the RMS of u's steps overflows, as NumPy's
                np.testing.assert_allclose(mc.metrics[k][j], v, rtol=1e-9, atol=1e-12 * max(1.0, abs(v)), err_msg=k)


MC_ARGS = [*SIMULATE_ARGS, "runs", "uncertainty", "seed", "first_run", "threads", "transient", "record"]
MC_ARGS += ["measurement_noise", "x0_spread", "eta0_spread", "hf_cutoff", "settling_band", "settling_band_abs"]


@st.composite
def hostile_monte_carlo_case(draw):
    rng = draw(seeds())
    kwargs, _, _ = monte_carlo_case(rng)
    hostile = draw(hostile_subset(MC_ARGS))
    for name in sorted(hostile):
        kwargs[name] = hostile_value(rng, name, kwargs, kwargs["plant"] if "plant" not in hostile else SHIP)
    return kwargs, hostile


@property_test("monte_carlo", 900, hostile_monte_carlo_case())
def test_monte_carlo_with_hostile_arguments_keeps_the_contract(case):
    kwargs, hostile = case
    mc = outcome(lambda: sr.monte_carlo(**kwargs), allowed_names(hostile), frozenset({"runs"}))
    if not isinstance(mc, Rejected):
        check_study(mc, kwargs)
    still_good()


# ---------------------------------------------------------------------------------------
# sweep


def sweep_case(rng):
    plant = gen.plant(rng)
    ctrl = gen.law(rng, plant.r).controller
    grid = {}
    for key in rng.choice(sorted(ctrl.params), size=int(rng.integers(3)), replace=False):
        key, base = str(key), ctrl.params[str(key)]
        if key == "lam":
            grid[key] = [list(base), [0.9 * v for v in base]]
        elif isinstance(base, float) and key not in ("u_min", "u_max", "du_min", "du_max"):
            grid[key] = [base, base * 0.5]
        else:
            grid[key] = [base]
    if rng.random() < 0.5 or not grid:
        # A plant parameter's uncertainty level, the true plant's value or the model's.
        name = pick(rng, sorted(plant.params))
        grid[f"uncertainty.{name}"] = pick(rng, [[0.0, 0.1], [sr.uncertainty.Normal(0.05)], [0.2]])
    for space in ("plant", "model"):
        if rng.random() < 0.25:
            name = pick(rng, sorted(plant.params))
            grid[f"{space}.{name}"] = [plant.params[name] * f for f in pick(rng, [[1.0], [0.9, 1.1]])]
    kwargs = dict(plant=plant, controller=ctrl, grid=grid, runs=int(rng.integers(1, 4)), steps=int(rng.integers(1, 9)))
    kwargs.update(threads=1, seed=int(rng.integers(0, 2**63)), record=[0])
    return kwargs


@property_test("sweep", 1200, seeds().map(sweep_case))
def test_sweep_points_are_the_monte_carlo_runs(case):
    sw = sr.sweep(**case)
    assert len(sw.points) == len(sw.results) == math.prod(len(v) for v in case["grid"].values())
    ctrl = case["controller"]
    base = ctrl.params
    study = {k: v for k, v in case.items() if k not in ("grid", "controller")}
    for point, res in zip(sw.points, sw.results):
        ctrl_args = {**base, **{k: (list(v) if k == "lam" else v) for k, v in point.items() if k in base}}
        spaced = {
            space: {k.split(".", 1)[1]: v for k, v in point.items() if k.startswith(space + ".")}
            for space in ("uncertainty", "plant", "model")
        }
        # plant.X changes the true plant; the controller's model keeps the nominal values
        # unless model.X changes them.
        plant = study["plant"].with_params(**spaced["plant"])
        model = study["plant"].with_params(**spaced["model"]) if spaced["plant"] or spaced["model"] else None
        here = {**study, "plant": plant, "model": model}
        alone = sr.monte_carlo(controller=type(ctrl)(**ctrl_args), uncertainty=spaced["uncertainty"], **here)
        for name in res.metrics:
            np.testing.assert_array_equal(res.metrics[name], alone.metrics[name], err_msg=name)
        np.testing.assert_array_equal(res.trajectories[0].u, alone.trajectories[0].u)
        check_study(res, {**case, "first_run": 0})
    assert len(sw.to_pandas()) == len(sw.points) * case["runs"]


SWEEP_ARGS = ["grid", "grid values", "runs", "steps", "plant", "controller", "record", "disturbance", "uncertainty"]


@st.composite
def hostile_sweep_case(draw):
    rng = draw(seeds())
    kwargs = sweep_case(rng)
    plant = kwargs["plant"]
    hostile = set(draw(hostile_subset(SWEEP_ARGS, most=2)))
    if "grid" in hostile:
        kwargs["grid"] = pick(rng, [*NOT_NUMBERS[1:], {"nope": [1.0]}, {"gamma": []}, {"gamma": "0.5"}, {"gamma": 0.5}])
    if "grid values" in hostile:
        name = sorted(plant.params)[0]
        key = pick(rng, ["gamma", "sigma", "weight", "lam", "u_max", f"uncertainty.{name}", f"plant.{name}", name])
        kwargs["grid"] = {key: [pick(rng, [*NOT_NUMBERS, math.nan, math.inf, -5.0, 10**400, [0.1, "x"]])]}
        if key in ("gamma", "sigma", "weight") and not isinstance(kwargs["controller"], sr.SMPC):
            kwargs["controller"] = sr.SMPC(lam=kwargs["controller"].lam)
        # an error names the grid key, the uncertainty a level sets or the plant's parameter
        # (a bare plant parameter is refused naming the grid)
        hostile |= {key, "grid", "uncertainty", f"{type(plant).__name__}.{name}", name}
    for name in ("runs", "steps", "plant", "controller", "record", "disturbance", "uncertainty"):
        if name in hostile:
            kwargs[name] = hostile_value(rng, name, kwargs, plant)
    return kwargs, hostile


@property_test("sweep", 900, hostile_sweep_case())
def test_sweep_with_hostile_arguments_keeps_the_contract(case):
    kwargs, hostile = case
    sw = outcome(lambda: sr.sweep(**kwargs), allowed_names(hostile) | {"grid"}, frozenset({"runs"}))
    if not isinstance(sw, Rejected):
        for res in sw.results:
            check_study(res, {**kwargs, "first_run": 0})
    still_good()
