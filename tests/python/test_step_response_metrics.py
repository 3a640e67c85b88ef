"""The step-response metrics (issue 24): ``settling_time``, ``overshoot`` and ``iae``, computed
in the engine step by step, against an independent NumPy computation from the recorded
trajectories (``oracle.step_response_metrics``: the whole trajectory at once), against S2's
own Python figures, and at their edges (never settles, always settled, zero step)."""

import math

import numpy as np
import pytest
from oracle import step_response_metrics

import smpc_rs as sr
from smpc_rs.apps.constrained import HORIZON_LAW, S2, run_s2, s2_metrics
from smpc_rs.exceptions import ArgumentTypeError, ParameterError
from smpc_rs.models import NonMinimumPhase, ShipCourse

SHIP = ShipCourse(ts=1.0)
BOUNDED = sr.SMPC(lam=[-0.9], u_min=-0.6, u_max=0.6)
NAMES = ("settling_time", "overshoot", "iae")


def same(got, want):
    """Equal, NaN equal to NaN, IAE to a few units in the last place (a running sum against fsum)."""
    for name in NAMES:
        g, w = got[name], want[name]
        if name == "iae":
            assert g == pytest.approx(w, rel=1e-12), name
        else:
            assert g == w or (math.isnan(g) and math.isnan(w)), (name, g, w)


# (plant, controller, steps, simulate keywords, metric keywords): course changes both ways,
# with an overshoot, a reference array stepping mid-run, a plant without ts (times in steps).
CASES = [
    (SHIP, BOUNDED, 400, dict(reference=0.2), {}),
    (SHIP, BOUNDED, 400, dict(reference=-0.3, x0=[0.05, 0.05]), dict(settling_band=0.05)),
    (SHIP, sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5), 300, dict(reference=0.2), dict(settling_band_abs=0.004)),
    (SHIP, BOUNDED, 300, dict(reference=np.r_[np.zeros(50), np.full(252, 0.1)]), dict(settling_band_abs=1e-3)),
    (NonMinimumPhase(), sr.SMPC(lam=[-0.4]), 200, dict(reference=1.0), dict(settling_band=0.1)),
]


@pytest.mark.parametrize("plant, ctrl, steps, run, band", CASES)
def test_single_runs_match_numpy(plant, ctrl, steps, run, band):
    res = sr.simulate(plant, ctrl, steps, disturbance=0.01, **run)
    got = res.metrics(**band)
    want = step_response_metrics(res, **band)
    same(got, want)
    # The cases exercise what they claim: a finite settling time, and a nonzero overshoot somewhere.
    assert 0 < got["settling_time"] < steps * (res.ts or 1.0)
    if isinstance(plant, NonMinimumPhase):
        assert res.ts is None  # times in steps


def test_overshoot_and_settling_are_seen():
    overshooting = sr.simulate(SHIP, sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5), 300, reference=0.2)
    m = overshooting.metrics(settling_band_abs=0.004)
    assert m["overshoot"] > 0.01
    assert m["settling_time"] == overshooting.settling_step(0.004) * 1.0


def test_a_study_gives_each_recorded_runs_own_metrics():
    # Per-run steps (x0 spread: each run starts elsewhere) and per-run plants.
    mc = sr.monte_carlo(
        SHIP,
        BOUNDED,
        400,
        16,
        reference=0.2,
        x0=[0.0, 0.0],
        x0_spread=[0.02, 0.0],
        uncertainty={"K": 0.2, "T": 0.2},
        record=range(16),
        settling_band=0.05,
    )
    steps = {float(tr.y_ref[-1] - tr.y[0]) for tr in mc.trajectories.values()}
    assert len(steps) == 16
    for i, tr in mc.trajectories.items():
        want = step_response_metrics(tr, settling_band=0.05)
        same({n: mc.metrics[n][i] for n in NAMES}, want)
        single = tr.metrics(settling_band=0.05)
        assert [single[n] for n in NAMES] == [mc.metrics[n][i] for n in NAMES]


def test_the_engine_agrees_with_s2s_figures():
    res, m = run_s2(sr.SMPC(**HORIZON_LAW, **S2.limits()), repeat=1)
    got = res.metrics(settling_band_abs=0.01)
    assert got["settling_time"] == m["settle_s"] == 53.0
    assert got["overshoot"] * 100 == pytest.approx(m["overshoot_pct"], rel=1e-14)
    assert got["iae"] == pytest.approx(m["iae"], rel=1e-12)


def test_never_settles_is_infinite():
    # Three steps are too few to reach the course: the last step is outside the band.
    res = sr.simulate(SHIP, BOUNDED, 3, reference=0.2)
    m = res.metrics(transient=0)
    assert m["settling_time"] == math.inf == step_response_metrics(res)["settling_time"]
    assert res.settling_step(0.004) is None
    # S2's own helper reports the run's length instead (its table has no infinite cells).
    assert s2_metrics(res.y, res.u, 0.0)["settle_s"] == 3.0


def test_always_inside_the_band_settles_at_zero():
    # Starting 0.005 from the course, inside a band of 0.01 throughout.
    res = sr.simulate(SHIP, BOUNDED, 50, reference=0.2, x0=[0.195, 0.195])
    m = res.metrics(settling_band_abs=0.01)
    assert m["settling_time"] == 0.0
    same(m, step_response_metrics(res, settling_band_abs=0.01))


def test_a_zero_step_has_no_relative_band_and_no_overshoot():
    # Course keeping: on course 0 at the start but turning (y(1) = 0.02), under a rudder offset.
    res = sr.simulate(SHIP, BOUNDED, 200, reference=0.0, x0=[0.0, 0.02], disturbance=0.05)
    relative = res.metrics()
    assert math.isnan(relative["settling_time"]) and math.isnan(relative["overshoot"])
    absolute = res.metrics(settling_band_abs=1e-3)
    want = step_response_metrics(res, settling_band_abs=1e-3)
    same(absolute, want)
    assert 0 < absolute["settling_time"] < 200 and math.isnan(absolute["overshoot"])
    assert absolute["iae"] > 0


def test_sweep_carries_them():
    sw = sr.sweep(SHIP, BOUNDED, {"lam": [[-0.9], [-0.95]]}, 4, 400, reference=0.2, settling_band_abs=0.01)
    means = [res.summary()["mean_settling_time"] for res in sw.results]
    assert means[0] < means[1]  # a slower surface settles later


@pytest.mark.parametrize(
    "kwargs, name, cls",
    [
        (dict(settling_band=0.0), "settling_band", ParameterError),
        (dict(settling_band=1.5), "settling_band", ParameterError),
        (dict(settling_band=math.nan), "settling_band", ParameterError),
        (dict(settling_band_abs=-0.01), "settling_band_abs", ParameterError),
        (dict(settling_band_abs=math.inf), "settling_band_abs", ParameterError),
        (dict(settling_band=0.02, settling_band_abs=0.01), "settling_band_abs", ParameterError),
        (dict(settling_band="2 %"), "settling_band", ArgumentTypeError),
    ],
)
def test_bad_bands_are_refused_by_name(kwargs, name, cls):
    for call in (
        lambda: sr.monte_carlo(SHIP, BOUNDED, 10, 2, reference=0.2, **kwargs),
        lambda: sr.simulate(SHIP, BOUNDED, 10, reference=0.2).metrics(**kwargs),
    ):
        with pytest.raises(cls) as err:
            call()
        assert name in str(err.value)
