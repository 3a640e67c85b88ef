"""Property suite of ``tune`` (issue #25, the entry point of #24), with studies small enough
for thousands of cases (1-3 trials of 1-3 runs of 5-30 steps): every completed trial's
objective and constraint values are NumPy's statistics of its study's metrics (a diverged
run counting as ``+inf``), its study is ``monte_carlo`` at its point with the tune's seed
(bit for bit), a point is pruned exactly when the poles of ``z^2 + gamma z - gamma sigma``
say so, and ``best`` is the lowest feasible trial; hostile ``space``, ``objective``,
``constraints``, ``trials``, ``runs``, ``steps`` and ``monte_carlo`` arguments keep the
contract with the package's own error classes before any trial runs."""

from __future__ import annotations

import math

import numpy as np
from hostile import (
    NOT_NUMBERS,
    Rejected,
    hostile_integer,
    hostile_number,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st

import smpc_rs as sr

ENTRY = "tune"
SHIP = sr.models.ShipCourse(ts=1.0)
STUDY = dict(reference=0.2, settling_band_abs=0.01)
METRICS = ["rms_error", "max_abs_error", "max_abs_u", "tv_u", "settling_time", "iae", "effort"]


def space_of(rng, base: dict) -> dict:
    """1-3 tuned dimensions of the kinds the space allows."""
    options = {
        "gamma": lambda: pick(rng, [(-0.95, 0.95), (-0.5, float(np.round(rng.uniform(-0.4, 0.9), 2)))]),
        "sigma": lambda: pick(rng, [(0.0, 0.9), [0.0, 0.25, 0.5]]),
        "poles": lambda: pick(rng, [(0.6, 0.97), [0.8, 0.9]]),
        "weight": lambda: ("log", 1e-9, 1e-4),
        "u_max": lambda: [0.4, 0.6],
        "horizon": lambda: range(1, 3),
    }
    keys = list(rng.choice(sorted(options), size=int(rng.integers(1, 4)), replace=False))
    return {k: options[k]() for k in keys}


def objective_of(rng):
    kind = pick(rng, ["stat", "stat", "diverged", "callable", "pair"])
    if kind == "stat":
        return f"{pick(rng, ['mean', 'median', 'max', 'min', 'std', 'p95', 'p50'])}:{pick(rng, METRICS)}"
    if kind == "diverged":
        return "diverged_fraction"
    if kind == "callable":

        def mean_effort(mc):
            return float(np.mean(mc.metrics["effort"]))

        return mean_effort
    return [f"mean:{pick(rng, METRICS)}", "max:max_abs_u"]


def statistic(text: str, mc) -> float:
    """NumPy's value of an objective string over ``mc``'s runs (diverged runs ``+inf``)."""
    diverged = np.asarray(mc.metrics["diverged"], dtype=bool)
    if text == "diverged_fraction":
        return float(np.mean(diverged))
    stat, _, metric = text.partition(":")
    values = np.where(diverged, math.inf, mc.metrics[metric])
    if stat.startswith("p"):
        return float(np.percentile(values, float(stat[1:]))) if np.all(np.isfinite(values)) else math.nan
    if stat == "std":
        return float(np.std(values)) if np.all(np.isfinite(values)) else math.inf
    return float(getattr(np, stat)(values))


def unstable(params: dict) -> bool:
    gamma, sigma = params["gamma"], params["sigma"]
    return bool(np.max(np.abs(np.roots([1.0, gamma, -gamma * sigma]))) > 1.0)


@property_test(ENTRY, 200, seeds())
def test_tiny_tunes_score_their_studies_as_numpy_does(rng):
    with sr.analysis.quiet_design_warnings():
        base = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6) if rng.random() < 0.5 else sr.SMPC(lam=[-0.9])  # fmt: skip
    space = space_of(rng, base.params)
    objective = objective_of(rng)
    constraints = pick(rng, [None, {"diverged_fraction": 0.5}, {"max:max_abs_u": float(rng.uniform(0.1, 2.0))}])
    runs, steps, trials = int(rng.integers(1, 4)), int(rng.integers(5, 31)), int(rng.integers(1, 4))
    seed = int(rng.integers(0, 2**32))
    res = sr.tune(
        SHIP, base, space, objective, runs, steps, constraints=constraints, trials=trials, seed=seed, threads=1, **STUDY
    )
    assert len(res.study.trials) == trials and len(res.trials) == trials
    names = objective if isinstance(objective, list) else [objective]
    for t, row in zip(res.study.trials, res.trials):
        point = t.user_attrs["point"]
        params = {**base.params, **point}
        for key, spec in space.items():
            if key == "poles":
                assert len(point["lam"]) == 1 and -1 < -point["lam"][0] < 1
            elif isinstance(spec, tuple):
                assert spec[-2] <= point[key] <= spec[-1]
            elif isinstance(spec, range):
                assert point[key] in spec
            else:
                assert point[key] in spec
        # the analysis applies to the one-step law without weights or limits (the trial's own)
        unlimited = all(params[k] is None for k in ("u_min", "u_max", "du_min", "du_max"))
        plain = params["horizon"] == 1 and params["weight"] == 0 and params["rate_weight"] == 0
        pruned = unlimited and plain and unstable(params)
        assert (t.state.name == "PRUNED") == pruned, (t.state.name, params)
        if t.state.name != "COMPLETE":
            continue
        mc = res.results[t.number]
        with sr.analysis.quiet_design_warnings():
            alone = sr.monte_carlo(SHIP, sr.SMPC(**params), steps, runs, seed=seed, threads=1, **STUDY)
        np.testing.assert_array_equal(mc.metrics["rms_error"], alone.metrics["rms_error"])
        for name, value in zip(res.objectives, t.values):
            if callable(objective):
                want = float(np.mean(mc.metrics["effort"]))
            else:
                want = statistic(names[res.objectives.index(name)], mc)
            assert value == want or math.isnan(want) or math.isclose(value, want, rel_tol=1e-12), (name, value, want)
        for key in constraints or {}:
            assert t.user_attrs["constraints"][key] == statistic(key, mc)
        assert row["feasible"] == all(statistic(k, mc) <= b for k, b in (constraints or {}).items())
    feasible = [t for t in res.study.trials if t.state.name == "COMPLETE" and t.user_attrs["feasible"]]
    if len(names) == 1 and feasible:
        best = min(feasible, key=lambda t: (t.values[0], t.number))
        assert res.best == best.user_attrs["point"]


TUNE_ARGS = ["space", "objective", "constraints", "trials", "runs", "steps", "monte_carlo_args"]


def hostile_space(rng) -> object:
    return pick(
        rng,
        [
            pick(rng, NOT_NUMBERS),
            {},
            {"nope": (0.0, 1.0)},
            {"gama": (0.0, 0.5)},
            {"gamma": (0.5, 0.5)},
            {"gamma": (0.9, -0.9)},
            {"gamma": (math.nan, 0.5)},
            {"gamma": (0.0, math.inf)},
            {"gamma": ("log", 0.0, 0.5)},
            {"gamma": ("lin", 0.1, 0.5)},
            {"gamma": (0.0, 0.5, 0.7, 0.9)},
            {"gamma": "0.5"},
            {"gamma": []},
            {"gamma": range(0)},
            {"gamma": hostile_number(rng)},
            {"horizon": (1.0, 3.0)},
            {"horizon": range(5, 0, -1)},
            {"poles": (0.5, 1.5)},
            {"poles": [(0.5, 0.9), (0.5, 0.9)]},
            {"poles": [1.0, 0.5]},
            {"poles": (0.5, 0.9), "lam": [[-0.5]]},
            {3: (0.0, 1.0)},
        ],
    )


@property_test(
    ENTRY, 1800, seeds(), st.lists(st.sampled_from(TUNE_ARGS), min_size=1, max_size=2, unique=True).map(frozenset)
)
def test_hostile_tune_arguments_are_refused_before_any_trial(rng, hostile):
    base = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6)
    kw = dict(space={"gamma": (-0.5, 0.5)}, objective="mean:rms_error", constraints=None, trials=1, runs=1, steps=5)
    extra: dict = {}
    for name in hostile:
        if name == "space":
            kw[name] = hostile_space(rng)
        elif name == "objective":
            kw[name] = pick(
                rng,
                [
                    *NOT_NUMBERS[:9],
                    "rms_error",
                    "mean:rms",
                    "p101:rms_error",
                    "p-1:rms_error",
                    "pxx:rms_error",
                    "avg:rms_error",
                    "mean:",
                    [],
                    ["mean:rms_error", "mean:rms_error"],
                    ["mean:rms_error", 3],
                ],
            )
        elif name == "constraints":
            kw[name] = pick(
                rng,
                [
                    pick(rng, NOT_NUMBERS[2:]),
                    {"mean:nope": 1.0},
                    {"diverged_fraction": hostile_number(rng)},
                    {"max:max_abs_u": "1"},
                    {3: 1.0},
                ],
            )
        elif name in ("trials", "runs", "steps"):
            kw[name] = pick(rng, [hostile_integer(rng), 2**31 + 1 if name == "steps" else 0])
        else:
            key = pick(rng, ["seed", "record", "progress", "nope", "x0", "gama", "estimator", "first_run"])
            extra[key] = pick(rng, [1, [0.0, 0.0, 0.0], math.nan, "x"])
    allowed = set(hostile) - {"monte_carlo_args"}
    allowed |= {"space", "objective", "constraints"} & allowed
    if "monte_carlo_args" in hostile:
        allowed |= set(extra)
    calls: list = []

    def study(mc) -> float:
        calls.append(mc)
        return 0.0

    got = outcome(
        lambda: sr.tune(SHIP, base, kw["space"], kw["objective"], kw["runs"], kw["steps"], constraints=kw["constraints"],
                        trials=kw["trials"], threads=1, **STUDY, **extra),
        allowed,
        sizes=frozenset({"trials", "runs", "steps"}),
        own=True,
    )  # fmt: skip
    if isinstance(got, Rejected):
        assert not calls
        return
    # accepted (a hostile-looking valid value): it ran its trials
    assert len(got.study.trials) == kw["trials"]
