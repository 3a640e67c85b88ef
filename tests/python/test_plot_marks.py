"""What the figures draw beyond the data (issue #23, figure defects): the predicted
stability boundary ``gamma (1 + sigma) = 1`` over a gamma x sigma heatmap (either way
round, with its legend entry, on no other heatmap), a panel without a finite value saying
so, the Pareto plane on log axes when the objectives span decades, and a log colour scale
refused for a metric without a positive value."""

import numpy as np
import pytest

import smpc_rs as sr

plt = pytest.importorskip("matplotlib.pyplot")

SHIP = sr.models.ShipCourse(ts=0.1)
BASE = sr.SMPC(lam=[-0.5], gamma=0.2, sigma=0.5)
ARGS = dict(x0=[-0.05, 0.0], disturbance=0.05)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def boundary_lines(ax):
    return [line for line in ax.get_lines() if line.get_label().startswith("predicted boundary")]


@pytest.mark.filterwarnings("ignore::smpc_rs.analysis.UnstableDesignWarning")
@pytest.mark.parametrize("x", ["gamma", "sigma"])
def test_a_gamma_sigma_heatmap_draws_the_predicted_boundary(x):
    grid = {"gamma": [0.2, 0.4, 0.6, 0.8], "sigma": [0.0, 0.3, 0.6, 0.9]}
    sw = sr.sweep(SHIP, BASE, grid, 2, 200, **ARGS)
    ax = sw.plot("diverged_fraction", x=x, y="sigma" if x == "gamma" else "gamma").axes[0]
    (line,) = boundary_lines(ax)
    gx, gy = line.get_xdata(), line.get_ydata()
    gamma, sigma = (gx, gy) if x == "gamma" else (gy, gx)
    np.testing.assert_allclose(gamma * (1 + sigma), 1.0, rtol=1e-12)  # on the boundary, every point
    assert sigma.min() == 0.0 and sigma.max() < 1.0
    assert line.get_label() in [t.get_text() for t in ax.get_legend().get_texts()]
    # The view stays the grid's cells (edges half a step beyond the values).
    assert ax.get_xlim() == pytest.approx((-0.15, 1.05) if x == "sigma" else (0.1, 0.9))


def test_no_boundary_on_other_heatmaps():
    sw = sr.sweep(SHIP, BASE, {"gamma": [0.1, 0.2], "plant.K": [0.05, 0.07]}, 2, 100, **ARGS)
    ax = sw.plot("rms_error", x="gamma", y="plant.K").axes[0]
    assert not boundary_lines(ax) and ax.get_legend() is None


def test_a_panel_without_a_finite_value_says_so():
    mc = sr.monte_carlo(SHIP, BASE, 300, 4, x0=[0.0, 0.0], disturbance=0.05)
    assert np.isnan(mc.metrics["settling_time"]).all(), "a zero step has no relative band: NaN"
    rms, settle = mc.plot(["rms_error", "settling_time"]).axes
    assert [t.get_text() for t in settle.texts] == ["no run has a finite value"]
    assert not rms.texts
    title = rms.figure.texts[0].get_text() if rms.figure.texts else rms.figure._suptitle.get_text()
    assert title.startswith("4 runs, metrics over steps k ≥ 150")


def test_log_heatmap_without_a_positive_value_is_refused():
    sw = sr.sweep(SHIP, BASE, {"gamma": [0.1, 0.2], "sigma": [0.3, 0.5]}, 2, 40)  # at rest: rms_error = 0
    with pytest.raises(sr.ParameterError, match=r"log must be False for .* without a value > 0"):
        sw.plot("rms_error", log=True)
    assert sw.plot("rms_error", log=False).axes[0].collections


def test_the_pareto_plane_takes_log_axes_when_the_objectives_span_decades():
    pytest.importorskip("optuna")
    res = sr.tune(
        SHIP,
        BASE,
        {"gamma": (0.0, 0.6), "sigma": (0.0, 0.9)},
        ["p95:rms_error", "mean:tv_u"],
        10,
        600,
        trials=12,
        seed=0,
        uncertainty={"K": 0.2},
        **ARGS,
    )
    first, plane = res.plot().axes
    values = np.array([t.values for t in res.study.trials if t.state.name == "COMPLETE"])
    spans = [v.max() / v[v > 0].min() for v in values.T]
    expected = ["log" if s > 1e3 and (v > 0).all() else "linear" for s, v in zip(spans, values.T)]
    assert "log" in expected, "the case this test is about"
    assert [plane.get_xscale(), plane.get_yscale()] == expected
    assert plane.get_xscale() == first.get_yscale(), "the first objective's axis as in the first panel"
