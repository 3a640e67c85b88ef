"""``smpc_rs.tune`` (issue 24): reproducible for a seed, common random numbers across trials,
objectives and constraints recomputed independently from each trial's study, pruning exactly
where the analysis proves instability and nowhere else, the Pareto front, validation on fresh
runs, and errors naming the bad space entry, objective or constraint. Small studies only."""

import math

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.exceptions import ArgumentTypeError, ParameterError
from smpc_rs.tuning import provably_unstable

SHIP = sr.models.ShipCourse(ts=1.0)
BOUNDED = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6)
COURSE = dict(reference=0.2, uncertainty={"K": 0.2, "T": 0.2}, settling_band_abs=0.01)
SPACE = {"poles": (0.8, 0.97), "gamma": (-0.9, 0.9), "sigma": (0.0, 0.9)}


def small(**kwargs):
    args = dict(runs=12, steps=250, trials=8, **COURSE)
    args.update(kwargs)
    space = args.pop("space", SPACE)
    objective = args.pop("objective", "p95:settling_time")
    controller = args.pop("controller", BOUNDED)
    return sr.tune(SHIP, controller, space, objective, **args)


def p(values, q):
    """The q-th percentile, a diverged run as +inf; inf where NumPy's interpolation reaches one."""
    s = np.sort(values)
    pos = (len(s) - 1) * q / 100
    lo, hi = s[math.floor(pos)], s[math.ceil(pos)]
    return hi if math.isinf(hi) else lo + (hi - lo) * (pos - math.floor(pos))


def study_at(point, controller=BOUNDED, runs=12, steps=250, seed=0, **kwargs):
    args = {**COURSE, **kwargs}
    return sr.monte_carlo(SHIP, type(controller)(**{**controller.params, **point}), steps, runs, seed=seed, **args)


def test_a_seeded_tune_is_reproducible():
    a, b = small(seed=3), small(seed=3)
    ta, tb = a.trials.to_pandas(), b.trials.to_pandas()
    cols = ["gamma", "sigma", "lam", "p95:settling_time"]
    assert ta[cols].equals(tb[cols]) and a.best == b.best
    c = small(seed=4)
    assert not ta["gamma"].equals(c.trials.to_pandas()["gamma"])


def test_parallel_trials_are_reproducible_and_score_as_serial_ones():
    a, b = small(parallel_trials=3, threads=1), small(parallel_trials=3, threads=1)
    ta, tb = a.trials.to_pandas(), b.trials.to_pandas()
    assert ta[["gamma", "sigma", "lam", "p95:settling_time"]].equals(tb[["gamma", "sigma", "lam", "p95:settling_time"]])
    # Each trial's value is its point's study, whatever ran beside it.
    for number, mc in a.results.items():
        again = study_at(a.study.trials[number].user_attrs["point"])
        np.testing.assert_array_equal(again.metrics["settling_time"], mc.metrics["settling_time"])
        settle = np.where(again.metrics["diverged"], np.inf, again.metrics["settling_time"])
        assert a.study.trials[number].values[0] == pytest.approx(p(settle, 95), rel=1e-12)
    # Pruned trials in a batch are told as pruned.
    law, space = sr.SMPC(lam=[-0.5]), {"gamma": (-0.95, 0.95), "sigma": (0.0, 0.95)}
    res = sr.tune(SHIP, law, space, "mean:rms_error", 4, 100, trials=12, parallel_trials=4, reference=0.2)
    for t in res.study.trials:
        assert (t.state.name == "PRUNED") == unstable_by_roots(t.params["gamma"], t.params["sigma"])


def test_every_trial_runs_the_same_runs_and_scores_them_as_said():
    res = small(constraints={"diverged_fraction": 0.0, "p90:overshoot": 0.05})
    first = res.results[0]
    for number, mc in res.results.items():
        # Common random numbers: the same drawn plants in every trial.
        for name in ("K", "T"):
            np.testing.assert_array_equal(mc.params[name], first.params[name])
        # The trial's study is monte_carlo at its point, seed 0; the objective is its p95.
        trial = res.study.trials[number]
        again = study_at(trial.user_attrs["point"])
        np.testing.assert_array_equal(again.metrics["settling_time"], mc.metrics["settling_time"])
        settle = np.where(mc.metrics["diverged"], np.inf, mc.metrics["settling_time"])
        assert trial.values[0] == pytest.approx(p(settle, 95), rel=1e-12)
        over = np.where(mc.metrics["diverged"], np.inf, mc.metrics["overshoot"])
        stats = trial.user_attrs["constraints"]
        assert stats["p90:overshoot"] == pytest.approx(p(over, 90), rel=1e-12)
        assert stats["diverged_fraction"] == np.mean(mc.metrics["diverged"])
        assert trial.user_attrs["feasible"] == (stats["diverged_fraction"] <= 0 and stats["p90:overshoot"] <= 0.05)
    # best: the lowest objective among the feasible trials, and its controller.
    rows = res.trials.to_pandas()
    feasible = rows[rows["feasible"]]
    best_row = feasible.loc[feasible["p95:settling_time"].idxmin()]
    assert res.best["gamma"] == best_row["gamma"] and tuple(res.best["lam"]) == best_row["lam"]
    assert res.controller.params["gamma"] == best_row["gamma"]
    assert res.controller.params["u_max"] == 0.6  # outside the space: as given


def test_poles_build_lam():
    res = small(space={"poles": (0.8, 0.97)}, trials=4)
    for t in res.study.trials:
        pole = t.params["pole_0"]
        assert 0.8 <= pole <= 0.97
        assert t.user_attrs["point"]["lam"] == pytest.approx([-pole], rel=1e-15)


def test_integer_log_and_choice_dimensions():
    law = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6, du_max=0.04)
    space = {"horizon": range(2, 8, 2), "rate_weight": ("log", 1e-9, 1e-6), "weight": [0.0, 1e-4]}
    res = small(controller=law, space=space, trials=5, runs=4, steps=120)
    for row in res.trials:
        assert row["horizon"] in (2, 4, 6) and isinstance(row["horizon"], int)
        assert 1e-9 <= row["rate_weight"] <= 1e-6 and row["weight"] in (0.0, 1e-4)
    assert res.controller.params["horizon"] == res.best["horizon"]


# ---------------------------------------------------------------- pruning


def unstable_by_roots(gamma, sigma):
    return max(abs(np.roots([1.0, gamma, -gamma * sigma]))) > 1 + 1e-12


def test_pruning_is_exactly_the_provably_unstable_points():
    # The exact model, no limits, weight 0: the analysis applies.
    law = sr.SMPC(lam=[-0.5])
    exact = dict(reference=0.2, disturbance=0.01)
    space = {"gamma": (-0.95, 0.95), "sigma": (0.0, 0.95)}
    res = sr.tune(SHIP, law, space, "mean:rms_error", runs=4, steps=150, trials=30, **exact)
    states = {t.number: t.state.name for t in res.study.trials}
    pruned = [t for t in res.study.trials if t.state.name == "PRUNED"]
    assert pruned and len(pruned) < len(states)
    for t in res.study.trials:
        g, s = t.params["gamma"], t.params["sigma"]
        assert (t.state.name == "PRUNED") == unstable_by_roots(g, s), (g, s)
    # A pruned point does diverge when simulated.
    t = pruned[0]
    mc = sr.monte_carlo(SHIP, sr.SMPC(lam=[-0.5], **t.user_attrs["point"]), 150, 4, **exact)
    assert mc.metrics["diverged"].all()
    # Under uncertainty the analysis proves nothing: the same points all run.
    res = sr.tune(SHIP, law, space, "mean:rms_error", runs=4, steps=150, trials=30, uncertainty={"K": 0.1}, **exact)
    assert all(t.state.name == "COMPLETE" for t in res.study.trials)
    assert any(unstable_by_roots(t.params["gamma"], t.params["sigma"]) for t in res.study.trials)


@pytest.mark.parametrize(
    "law",
    [
        sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5, u_min=-1.0, u_max=1.0),
        sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5, weight=0.1),
        sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5, du_max=0.1),
        sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5, horizon=3),
        # On the boundary gamma (1 + sigma) = 1: a pole at -1, not proven unstable.
        sr.SMPC(lam=[-0.5], gamma=0.8, sigma=0.25),
        sr.ReachingLawSMC(lam=[-0.5], q=0.5, eps=0.1, ts=1.0),
    ],
)
def test_what_the_analysis_cannot_prove_unstable_is_not_pruned(law):
    assert provably_unstable(law, exact_model=True) is None
    assert provably_unstable(sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5), exact_model=False) is None
    assert provably_unstable(sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.5), exact_model=True) is not None


# ---------------------------------------------------------------- several objectives


def test_pareto_front_is_the_nondominated_feasible_trials():
    res = small(objective=["p95:settling_time", "p95:tv_u"], trials=10, constraints={"diverged_fraction": 0.0})
    done = [t for t in res.study.trials if t.state.name == "COMPLETE" and t.user_attrs["feasible"]]
    pts = {t.number: tuple(t.values) for t in done}
    want = {n for n, a in pts.items() if not any(all(b <= a) and any(b < a) for b in map(np.array, pts.values()))}
    assert {row["trial"] for row in res.pareto} == want
    assert res.best == {k: res.pareto[0][k] for k in ("gamma", "sigma", "lam")}
    plot = res.plot(references={"given": BOUNDED})
    assert len(plot.axes) == 2


def test_a_point_tried_again_is_on_the_front_once_as_its_first_trial():
    # Three distinct points and 12 trials: NSGA-II must repeat points.
    space = {"gamma": [0.0, 0.3, 0.6], "sigma": [0.0]}
    res = small(space=space, objective=["p95:settling_time", "p95:tv_u"], trials=12)
    done = [t for t in res.study.trials if t.state.name == "COMPLETE" and t.user_attrs["feasible"]]
    first: dict[float, int] = {}
    for t in sorted(done, key=lambda t: t.number):
        first.setdefault(t.user_attrs["point"]["gamma"], t.number)
    assert len(first) < len(done)  # repeats happened
    gammas = [row["gamma"] for row in res.pareto]
    assert len(gammas) == len(set(gammas))
    assert all(row["trial"] == first[row["gamma"]] for row in res.pareto)


def test_the_front_is_drawn_on_log_axes_where_trials_and_marks_span_decades():
    # Example 1's ship with a weight from far below g^2 to far above: tv_u spans decades.
    rudder = math.radians(35)
    ship, law = sr.models.ShipCourse(ts=0.1), sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-rudder, u_max=rudder)
    k = np.arange(1002)
    study = dict(reference=0.1 * np.sin(2 * np.pi * k * 0.1 / 300), disturbance=0.05, uncertainty={"K": 0.1})
    objectives = ["p95:rms_error", "p95:tv_u"]
    res = sr.tune(ship, law, {"weight": ("log", 1e-14, 1e-4)}, objectives, 4, 1000, trials=8, **study)
    given = sr.monte_carlo(ship, law, 1000, 4, **study)
    mark = [p(given.metrics["rms_error"], 95), p(given.metrics["tv_u"], 95)]
    plane = res.plot(references={"given": law}).axes[1]
    for i, scale in enumerate((plane.get_xscale(), plane.get_yscale())):
        values = np.array([t.values[i] for t in res.study.trials] + [mark[i]])
        spans = (values > 0).all() and values.max() / values.min() > 1e3
        assert scale == ("log" if spans else "linear"), (i, values)
    assert {plane.get_xscale(), plane.get_yscale()} == {"linear", "log"}  # each axis on its own


def test_validation_reruns_the_best_on_fresh_runs():
    res = small()
    v = res.validate(30)
    fresh = sr.monte_carlo(SHIP, res.controller, 250, 30, seed=1, **COURSE)
    settle = np.where(fresh.metrics["diverged"], np.inf, fresh.metrics["settling_time"])
    assert v.values["p95:settling_time"] == pytest.approx(p(settle, 95), rel=1e-12)
    assert v.tuned["p95:settling_time"] == min(
        t.values[0] for t in res.study.trials if t.state.name == "COMPLETE" and t.user_attrs["feasible"]
    )
    assert not np.array_equal(v.result.params["K"][:12], res.results[0].params["K"])
    with pytest.raises(ParameterError, match="seed must be a seed other than the tuning seed 0"):
        res.validate(30, seed=0)
    assert len(res.plot().axes) == 1


def test_a_callable_objective():
    def worst_error(mc):
        return float(np.max(mc.metrics["max_abs_error"]))

    res = small(objective=worst_error, trials=3)
    for number, mc in res.results.items():
        assert res.study.trials[number].values[0] == worst_error(mc)
    assert list(res.trials.to_pandas().columns).count("worst_error") == 1


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "kwargs, cls, message",
    [
        (dict(space={"Q": (0, 1)}), ParameterError, "space key 'Q' is not 'poles' or a parameter of SMPC"),
        (dict(space={"gamma": 0.5}), ArgumentTypeError, 'space["gamma"] must be (lo, hi)'),
        (dict(space={"gamma": (0.5, 0.1)}), ParameterError, 'space["gamma"] must be (lo, hi) with lo < hi'),
        (dict(space={"rate_weight": ("log", 0.0, 1.0)}), ParameterError, "with 0 < lo < hi"),
        (
            dict(space={"horizon": (2, 10)}),
            ParameterError,
            'space["horizon"] must be range(...) (horizon is an integer)',
        ),
        (dict(space={"horizon": range(5, 5)}), ParameterError, 'space["horizon"] must be a non-empty range'),
        (dict(space={"weight": []}), ParameterError, 'space["weight"] must be a non-empty list'),
        (dict(space={"poles": (0.5, 1.2)}), ParameterError, 'space["poles"] must be real poles strictly inside'),
        (dict(space={"poles": [(0.5, 0.9), (0.1, 0.2)]}), ParameterError, "r - 1 = 1 poles"),
        (dict(space={"poles": (0.5, 0.9), "lam": [[-0.9]]}), ParameterError, "both 'poles' and 'lam'"),
        (dict(objective="p95:settle"), ParameterError, "objective must be '<statistic>:<metric>'"),
        (dict(objective="p101:iae"), ParameterError, "objective must be '<statistic>:<metric>'"),
        (dict(objective=["mean:iae", 3]), ArgumentTypeError, "objective[1] must be '<statistic>:<metric>'"),
        (dict(objective=[]), ParameterError, "objective must be a non-empty list"),
        (dict(constraints={"p95:overshot": 0.1}), ParameterError, "constraints key 'p95:overshot' must be"),
        (
            dict(constraints={"p95:overshoot": math.nan}),
            ParameterError,
            'constraints["p95:overshoot"] must be a finite',
        ),
        (dict(record=[0]), ParameterError, "monte_carlo argument 'record' is tune's own"),
        (dict(trials=0), ParameterError, "trials must be an integer"),
        (dict(transient=10**9), ParameterError, "transient must be an integer in [0, steps)"),
        # found by test_properties_tuning.py: was monte_carlo_arguments()'s bare TypeError
        (dict(transient_=3), ArgumentTypeError, "monte_carlo has no parameter 'transient_'"),
    ],
)
def test_bad_arguments_are_named(kwargs, cls, message):
    with pytest.raises(cls) as err:
        small(**kwargs)
    assert message in str(err.value)


def test_an_undefined_objective_says_why():
    # A zero step (reference 0 from rest): settling_time relative to it is NaN for every run.
    with pytest.raises(ParameterError, match="objective 'p95:settling_time' is NaN at a trial"):
        sr.tune(SHIP, BOUNDED, SPACE, "p95:settling_time", runs=4, steps=50, trials=2, disturbance=0.05)
    with pytest.raises(ArgumentTypeError, match="a callable returning a float"):
        small(objective=lambda mc: "fast", trials=1)


# ---------------------------------------------------------------- smpc-rs tune


TUNE_FILE = """
plant = "ShipCourse"
[plant_params]
ts = 1.0
[controller]
lam = [-0.9]
gamma = 0.0
sigma = 0.0
u_min = -0.6
u_max = 0.6
[study]
steps = 250
runs = 12
reference = 0.2
settling_band_abs = 0.01
[uncertainty]
K = 0.2
T = 0.2
[tune]
objective = "p95:settling_time"
trials = 8
[tune.space]
poles = { uniform = [0.8, 0.97] }
gamma = { uniform = [-0.9, 0.9] }
sigma = { uniform = [0.0, 0.9] }
"""


def test_the_command_writes_the_trials_the_best_controller_and_a_picture(tmp_path):
    from smpc_rs.apps.cli import main
    from smpc_rs.apps.config import tomllib

    path = tmp_path / "t.toml"
    path.write_text(TUNE_FILE)
    assert main(["tune", str(path), "--out", str(tmp_path / "out")]) == 0
    direct = small()  # the same study, space and seed
    table = __import__("pandas").read_csv(tmp_path / "out" / "trials.csv")
    np.testing.assert_allclose(table["p95:settling_time"], direct.trials.to_pandas()["p95:settling_time"])
    best = tomllib.loads((tmp_path / "out" / "best.toml").read_text())["controller"]
    assert best == {k: v for k, v in direct.controller.params.items() if v is not None}
    assert (tmp_path / "out" / "tune.png").stat().st_size > 0
    # best.toml is a [controller] table the sweep files read.
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text(
        'plant = "ShipCourse"\n[plant_params]\nts = 1.0\n'
        + (tmp_path / "out" / "best.toml").read_text()
        + "[study]\nsteps = 10\nruns = 2\n[grid]\nweight = [0.0]\n"
    )
    from smpc_rs.apps.config import load_sweep

    assert load_sweep(sweep_file)["controller"].params == direct.controller.params


@pytest.mark.parametrize(
    "change, key",
    [
        (("gamma = { uniform = [-0.9, 0.9] }", "gamma = [-0.9, 0.9]"), "[tune.space] gamma"),
        (("gamma = { uniform = [-0.9, 0.9] }", "gamma = { uniform = [0.9, -0.9] }"), "[tune.space] gamma"),
        (('objective = "p95:settling_time"', 'objective = "p95:settle"'), "[tune] objective"),
        (("trials = 8", "trials = 8\nsampler = 'annealing'"), "[tune] sampler"),
        (("[tune]", "[grid]\ngamma = [0.1]\n[tune]"), "grid"),
    ],
)
def test_a_bad_tuning_file_names_its_key(tmp_path, change, key):
    from smpc_rs.apps.cli import main
    from smpc_rs.apps.config import ConfigError

    path = tmp_path / "t.toml"
    path.write_text(TUNE_FILE.replace(*change))
    with pytest.raises(ConfigError) as err:
        main(["tune", str(path), "--out", str(tmp_path / "out")])
    assert err.value.key == key, str(err.value)
