"""Pictures: every plot() variant and every CLI figure is drawn (Agg), written as a PNG that
is not blank, and carries its labelled axes; the drawn data are the results' numbers in the
units asked for; reprs and summaries say what the results hold."""

import io
import math
import re
import subprocess
import sys
from fractions import Fraction

import matplotlib.image
import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs import plotting
from smpc_rs.apps import compare, config, example, example_figures, stability_map

SHIP = sr.models.ShipCourse(ts=0.1)
RUDDER = math.radians(35.0)
DEG = 180.0 / math.pi


def png_ok(fig):
    """The figure as a PNG: a real image with more than a handful of colours."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=60)
    data = buf.getvalue()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000
    pixels = matplotlib.image.imread(io.BytesIO(data))
    assert pixels.std() > 0.05 and len(np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0)) > 20
    return pixels


def texts(ax):
    """Every piece of text an axes shows: labels, titles, legend entries, annotations."""
    out = [ax.get_xlabel(), ax.get_ylabel(), ax.get_title(), ax.get_title("left"), ax.get_title("right")]
    legend = ax.get_legend()
    if legend is not None:
        out += [t.get_text() for t in legend.get_texts()]
    out += [t.get_text() for t in ax.texts]
    return [t for t in out if t]


def course_change(**kw):
    ctrl = sr.SMPC(lam=sr.surface_from_poles([math.exp(-0.1 / 20)]), gamma=0.0, sigma=0.5, u_min=-RUDDER, u_max=RUDDER)
    return sr.simulate(SHIP, ctrl, 1000, math.radians(10.0), SHIP.xi_from_heading(0.0, 0.0), **kw)


# ---------------------------------------------------------------------------------- one run


def test_simulation_plot_in_degrees_draws_the_run_and_its_bounds():
    res = course_change(disturbance=math.radians(2.0))
    assert res.ts == 0.1 and (res.u_min, res.u_max) == (-RUDDER, RUDDER)
    fig, axes = res.plot(units="deg", y_label="course ψ", u_label="rudder δ")
    png_ok(fig)
    ax_y, ax_u, ax_s = axes
    assert ax_y.get_ylabel() == "course ψ [deg]" and ax_u.get_ylabel() == "rudder δ [deg]"
    assert ax_s.get_ylabel() == "sliding variable s [deg]" and ax_s.get_xlabel() == "time t [s]"
    reference, course = ax_y.lines
    np.testing.assert_allclose(course.get_xdata(), np.arange(1000) * 0.1)
    np.testing.assert_allclose(course.get_ydata(), res.y * DEG, rtol=1e-15)
    np.testing.assert_allclose(reference.get_ydata(), np.full(1000, 10.0), rtol=1e-12)
    rudder, low, high = ax_u.lines
    np.testing.assert_allclose(rudder.get_ydata(), res.u * DEG, rtol=1e-15)
    assert sorted([low.get_ydata()[0], high.get_ydata()[0]]) == pytest.approx([-35.0, 35.0], rel=1e-12)
    assert "input bounds" in texts(ax_u)
    np.testing.assert_allclose(ax_s.lines[0].get_ydata(), res.s * DEG, rtol=1e-15)


def test_simulation_plot_units_per_side_and_steps_without_ts():
    arm = sr.models.Expression(r=2, eta_dim=0, f="0.5*x2 - 0.1*sin(x1)", g="1")
    res = sr.simulate(arm, sr.SMPC(lam=[-0.5], u_min=-2.0, u_max=2.0), 80, reference=0.2)
    assert res.ts is None
    fig, (ax_y, ax_u, ax_s) = res.plot(units={"y": "deg", "u": ("N m", "label")}, u_label="torque τ")
    png_ok(fig)
    assert ax_u.get_ylabel() == "torque τ [N m]" and ax_y.get_ylabel() == "output y [deg]"
    assert ax_s.get_xlabel() == "step k"
    np.testing.assert_array_equal(ax_u.lines[0].get_ydata(), res.u)  # a unit label only: no conversion
    np.testing.assert_allclose(ax_y.lines[1].get_ydata(), res.y * DEG, rtol=1e-15)


def test_simulation_plots_overlay_on_the_same_axes():
    a = course_change()
    b = course_change(disturbance=math.radians(5.0))
    p = a.plot(units="deg", label="calm")
    q = b.plot(units="deg", label="wind", axes=p.axes)
    assert q.figure is p.figure
    assert len(p.axes[0].lines) == 3, "one reference, two courses"
    assert len(p.axes[1].lines) == 4, "two rudders, the bounds once"
    assert {"calm", "wind"} <= set(texts(p.axes[1]))


def test_a_diverged_run_is_marked_where_it_stopped():
    res = sr.simulate(SHIP, sr.SMPC(lam=[-0.5], gamma=0.8, sigma=0.5), 600, 0.0, [-0.05, 0.0], None, 0.05, None, 1e3)
    assert res.diverged
    fig, axes = res.plot()
    png_ok(fig)
    marks = [line for line in axes[2].lines if np.all(np.asarray(line.get_xdata()) == res.diverged_at * 0.1)]
    assert len(marks) == 1
    assert f"diverged: {res.diverged_reason}" in " ".join(texts(axes[0]))


def test_plot_arguments_are_checked():
    res = course_change()
    with pytest.raises(sr.ParameterError, match='units must be None, a unit string or a dict with keys "y" and/or "u"'):
        res.plot(units={"x": "deg"})
    with pytest.raises(sr.ArgumentTypeError, match=r'units\["u"\] must be a string or \(text, "label"\), got int'):
        res.plot(units={"u": 3})
    fig, axes = res.plot()
    with pytest.raises(sr.ParameterError, match="axes must be 3 matplotlib Axes"):
        res.plot(axes=axes[:2])
    with pytest.raises(sr.ParameterError, match="band must be a positive number, got -1"):
        res.settling_step(-1)


def test_settling_step_against_a_loop():
    res = course_change()
    e = np.abs(res.y - res.y_ref)
    for band in (math.radians(5), math.radians(0.1), 1e-12, 10.0):
        want = None
        for k in range(res.steps):
            if all(e[j] < band for j in range(k, res.steps)):
                want = k
                break
        assert res.settling_step(band) == want, band


def test_without_matplotlib_a_plot_says_how_to_get_it():
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "import smpc_rs as sr\n"
        "res = sr.simulate(sr.models.ShipCourse(), sr.SMPC(lam=[-0.5]), 10)\n"
        "try:\n    res.plot()\nexcept ImportError as e:\n    print(type(e).__name__, e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert out.startswith("MissingPlotDependency plots need matplotlib") and "pip install 'smpc_rs[plot]'" in out


# --------------------------------------------------------------------------------- many runs


@pytest.fixture(scope="module")
def mc():
    return sr.monte_carlo(
        SHIP,
        sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5),
        steps=600,
        runs=300,
        x0=[-0.05, 0.0],
        disturbance=sr.disturbance.Gaussian(0.05, 0.01),
        uncertainty={"K": 0.3, "T": 0.3},
        record=[0, 5],
    )


def test_monte_carlo_histograms_count_the_runs_that_did_not_diverge(mc):
    diverged = mc.metrics["diverged"]
    assert 0 < diverged.sum() < mc.runs, "the study has both kinds of runs"
    fig, axes = mc.plot(["rms_error", "du_sign_changes"], units="deg")
    png_ok(fig)
    for ax, name in zip(axes, ["rms_error", "du_sign_changes"]):
        heights = [patch.get_height() for patch in ax.patches]
        assert sum(heights) == mc.runs - diverged.sum(), name
        assert ax.get_ylabel() == "runs"
    assert axes[0].get_xlabel() == "RMS tracking error [deg]" and axes[0].get_xscale() == "log"
    assert axes[1].get_xlabel() == "sign changes of Δu" and axes[1].get_xscale() == "linear"
    edges = [patch.get_x() for patch in axes[0].patches]
    assert min(edges) == pytest.approx(np.min(mc.metrics["rms_error"][~diverged]) * DEG, rel=1e-12)
    assert f"{diverged.sum()} diverged" in fig.get_suptitle()


def test_monte_carlo_against_a_drawn_parameter_marks_the_diverged_runs(mc):
    diverged = mc.metrics["diverged"]
    fig, (ax,) = mc.plot("max_abs_u", against="K")
    png_ok(fig)
    runs, marks = ax.lines
    np.testing.assert_array_equal(runs.get_xdata(), mc.params["K"][~diverged])
    # thousands of rad on a linear axis: drawn in units of 10^3 and said so in the label
    np.testing.assert_allclose(runs.get_ydata() * 1e3, mc.metrics["max_abs_u"][~diverged], rtol=1e-15)
    np.testing.assert_array_equal(np.sort(marks.get_xdata()), np.sort(mc.params["K"][diverged]))
    assert ax.get_xlabel() == "K (drawn per run)" and ax.get_ylabel() == "max |u| [10³]"
    assert mc.plot("max_abs_u", against="K", units="rad").axes[0].get_ylabel() == "max |u| [10³ rad]"
    assert f"diverged ({diverged.sum()}, metrics NaN)" in texts(ax)


def test_monte_carlo_plot_arguments_are_checked(mc):
    with pytest.raises(sr.ParameterError, match="metrics must be one of rms_error, max_abs_error"):
        mc.plot("rms")
    with pytest.raises(sr.ParameterError, match=r"against must be a drawn parameter \(ts, T, K, alpha\) or None"):
        mc.plot(against="Q")


def test_reprs_and_summary_say_what_the_result_holds(mc):
    ok = ~mc.metrics["diverged"]
    text = repr(mc)
    assert text.startswith("MonteCarloResult\n  runs:     300 (0 .. 299), seed 0, metrics over k >= 300")
    k = mc.params["K"]
    assert f"K in [{k.min():.4g}, {k.max():.4g}]" in text and "alpha in" not in text, "only what was drawn"
    assert f"diverged: {(~ok).sum()} ({np.mean(~ok):.1%})" in text and "recorded: 0, 5" in text
    rms = mc.metrics["rms_error"][ok]
    row = next(line for line in text.splitlines() if line.strip().startswith("rms_error"))
    assert row.split()[1:] == [f"{v:.4g}" for v in (rms.mean(), np.median(rms), np.percentile(rms, 95), rms.max())]
    assert "max_abs_eta" not in text, "no internal dynamics: no eta row"
    assert "<table>" in mc._repr_html_()

    summary = mc.summary()
    assert isinstance(summary, dict) and summary["mean_rms_error"] == pytest.approx(rms.mean(), rel=1e-15)
    assert repr(summary).splitlines()[0] == f"mean_rms_error        {rms.mean():.4g}"

    res = mc.trajectories[5]
    assert res.ts == 0.1 and res.u_min is None
    line = repr(res)
    assert line.startswith("SimulationResult(steps: 600, ts = 0.1 s (60 s)")
    assert f"max |u|: {np.nanmax(np.abs(res.u)):.4g}" in line and "\n" not in line
    bounded = course_change()
    assert f"steps at a bound: {int(np.sum(np.abs(bounded.u) == RUDDER))}" in repr(bounded)
    assert "input bounds: [-0.6109, 0.6109]" in repr(bounded) and "<table>" in bounded._repr_html_()


# -------------------------------------------------------------------------------------- grids


@pytest.fixture(scope="module")
def sw():
    return sr.sweep(
        SHIP,
        sr.SMPC(lam=[-0.5]),
        grid={"gamma": [-0.5, 0.3, 0.6, 0.9], "sigma": [0.0, 0.5, 0.9]},
        runs=40,
        steps=400,
        x0=[-0.05, 0.0],
        disturbance=sr.disturbance.Gaussian(0.05, 0.01),
        uncertainty={"K": 0.3},
    )


def test_sweep_heatmap_holds_each_points_aggregate(sw):
    fig, (ax_d, ax_e) = sw.plot(["diverged_fraction", "rms_error"])
    png_ok(fig)
    for ax, name in ((ax_d, "diverged_fraction"), (ax_e, "rms_error")):
        cells = np.ma.filled(ax.collections[0].get_array(), np.nan).reshape(3, 4)  # rows sigma, columns gamma
        for point, res in zip(sw.points, sw.results):
            r, c = [0.0, 0.5, 0.9].index(point["sigma"]), [-0.5, 0.3, 0.6, 0.9].index(point["gamma"])
            ok = ~res.metrics["diverged"]
            want = np.mean(~ok) if name == "diverged_fraction" else np.mean(res.metrics["rms_error"][ok])
            assert cells[r, c] == pytest.approx(want, rel=1e-12, nan_ok=True), (point, name)
        assert ax.get_xlabel() == "gamma" and ax.get_ylabel() == "sigma"
        assert len(ax.texts) == 12, "small grids carry their values"
    colorbars = [a.get_ylabel() for a in fig.axes if a not in (ax_d, ax_e)]
    assert colorbars == ["fraction of runs diverged", "mean RMS tracking error (runs not diverged)"]
    assert [t.get_text() for t in ax_d.get_xticklabels()] == ["-0.5", "0.3", "0.6", "0.9"], "uneven grid: one cell each"


def test_sweep_line_over_one_key_and_a_plant_parameter(sw):
    fig, (ax,) = sw.plot("rms_error", where={"sigma": 0.5}, units="deg")
    png_ok(fig)
    (line,) = ax.lines
    np.testing.assert_array_equal(line.get_xdata(), [-0.5, 0.3, 0.6, 0.9])
    want = [
        np.mean(r.metrics["rms_error"][~r.metrics["diverged"]]) * DEG
        for p, r in zip(sw.points, sw.results)
        if p["sigma"] == 0.5
    ]
    np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12)
    assert (
        ax.get_ylabel() == "mean RMS tracking error (runs not diverged) [deg]" and "sigma = 0.5" in fig.get_suptitle()
    )

    levels = sr.sweep(
        SHIP, sr.SMPC(lam=[-0.5], gamma=0.5), grid={"uncertainty.K": [0.1, 0.3]}, runs=20, steps=300, x0=[-0.05, 0.0]
    )
    fig, (ax,) = levels.plot()
    png_ok(fig)
    assert ax.get_xlabel() == "uncertainty.K", "the key as written"
    assert list(levels.aggregate().columns[:2]) == ["point", "uncertainty.K"]
    assert list(levels.to_pandas().columns[:4]) == ["point", "uncertainty.K", "run", "param_ts"]


def test_sweep_plot_needs_at_most_two_varying_keys(sw):
    three = sr.sweep(
        SHIP,
        sr.SMPC(lam=[-0.5]),
        grid={"gamma": [0.1, 0.2], "sigma": [0.1, 0.2], "weight": [0.0, 1.0]},
        runs=2,
        steps=50,
    )
    with pytest.raises(sr.ParameterError, match=r"fix weight with where=\{...\} or choose x and y"):
        three.plot()
    png_ok(three.plot(where={"weight": 1.0}).figure)
    with pytest.raises(sr.ParameterError, match="where: no grid point has weight = 2.0"):
        three.plot(where={"weight": 2.0})
    with pytest.raises(sr.ParameterError, match=r"metrics must be one of diverged_fraction, rms_error"):
        sw.plot("speed")


def test_sweep_repr(sw):
    text = repr(sw)
    fractions = [np.mean(r.metrics["diverged"]) for r in sw.results]
    assert "points:                12 x 40 runs" in text
    assert "grid:                  gamma (4 values: -0.5 .. 0.9), sigma (3 values: 0 .. 0.9)" in text
    assert f"max {max(fractions):.3g}" in text
    point, mean = sw.lowest("rms_error")
    means = [np.mean(r.metrics["rms_error"][~r.metrics["diverged"]]) for r in sw.results]
    assert mean == pytest.approx(min(means), rel=1e-12) and point == sw.points[int(np.argmin(means))]


# ------------------------------------------------------------------------------- CLI figures


def test_example1_figures_are_in_degrees_with_the_stops_and_a_zoom():
    runs = example.example1_runs(300, 2000)
    results = [run.run() for run in runs]
    figures = example_figures.example1_figures(runs, results)
    assert set(figures) == {"course", "rudder", "sliding"}
    for signal, (fig, axes) in figures.items():
        png_ok(fig)
        assert len(axes) == 4 and all(ax.get_xlabel() == "time t [s]" for ax in axes)
        for ax in axes:  # a symmetric-log axis says so under its unit
            unit, _, scale = ax.get_ylabel().partition("\n")
            assert unit.endswith("[deg]") and scale == (
                "linear inside ±35, log beyond" if ax.get_yscale() == "symlog" else ""
            ), signal
        footnote = fig._supxlabel.get_text()
        assert "an initial yaw rate of 0.5 rad/s" in footnote and "γ = 0.5" in footnote
        for line in footnote.splitlines():
            assert line.count("(") == line.count(")"), "the caption wraps between settings, never inside one"
    _, axes = figures["rudder"]
    exact_full, exact_zoom, bounded_full, _ = axes
    assert exact_full.get_yscale() == "symlog" and bounded_full.get_yscale() == "linear"
    stops = [line.get_ydata()[0] for line in bounded_full.lines[1:]]
    assert stops == pytest.approx([-35.0, 35.0])
    assert "rudder stops ±35° (not enforced)" in texts(exact_full) and "rudder stops ±35°" in texts(bounded_full)
    np.testing.assert_allclose(exact_zoom.lines[0].get_xdata(), np.arange(31) * 0.1, rtol=1e-12)
    np.testing.assert_allclose(exact_zoom.lines[0].get_ydata(), np.degrees(results[0].u[:31]), rtol=1e-15)
    assert exact_zoom.get_title("left") == "enlarged (gray band): first 3 s"
    _, course_axes = figures["course"]
    assert {"reference ψ_d", "course ψ"} <= set(texts(course_axes[0]))


def test_compare_figures_label_units_and_name_overlapping_curves():
    setup = compare.compare_setup()
    _, runs = compare.run_compare(setup)
    figures = compare.compare_figures(setup, runs)
    assert len(figures) == 2
    for fig in figures:
        png_ok(fig)
        ax_u, ax_u_steady, ax_s, ax_s_steady = fig.axes[:4]
        assert ax_u.get_yscale() == "symlog" and ax_u_steady.get_yscale() == "linear"
        assert ax_u.get_ylabel() == "rudder δ [deg]\nlinear inside ±35, log beyond"
        assert ax_u_steady.get_ylabel() == "rudder δ [deg]" and ax_s.get_ylabel() == "sliding variable s [deg]"
        assert ax_s_steady.get_ylabel() == "sliding variable s [10⁻⁶ deg]", "small values scaled in the label"
        assert ax_s_steady.yaxis.get_offset_text().get_text() == ""
        (legend,) = fig.legends
        assert len(legend.get_texts()) == 5 and legend.get_title().get_text().startswith("Ship (Example 1)")
        note = " ".join(ax_u_steady.texts[0].get_text().split())
        assert note == "on one another: SMPC γ = 0.5, σ = 0.5 = SMPC γ = -0.5, σ = 0.5 = BoundaryLayerSMC"


def test_overlapping_groups_curves_within_tolerance():
    a = np.linspace(0.0, 1.0, 50)
    curves = {"a": a, "b": a + 1e-4, "c": -a, "d": a * 1.5, "e": -a - 1e-5}
    assert compare.overlapping(curves, atol=1e-3) == [["a", "b"], ["c", "e"]]
    assert compare.overlapping(curves, atol=1e-3, rtol=0.6) == [["a", "b", "d"], ["c", "e"]]
    assert compare.overlapping(curves, atol=0.0, rtol=0.6) == [["a", "d"]], "b and e are off by more than 0 at 0"


def test_stability_map_figure():
    fig, agreement = stability_map.stability_map_figure(np.linspace(-0.9, 0.9, 7), np.linspace(0.0, 0.9, 4), steps=400)
    png_ok(fig)
    (ax,) = fig.axes
    assert agreement == 28
    assert ax.get_xlabel() == "γ, reaching rate of the prediction (7)"
    assert ax.get_ylabel() == "σ, feedback-correction rate (8)"
    assert "paper's range 0 < γ, σ < 1" in texts(ax)
    lo, hi = ax.get_xlim()
    assert lo < -1.0 and hi > 1.0 and ax.get_ylim()[0] < 0.0 < 1.0 < ax.get_ylim()[1], "its edges off the frame"


# ------------------------------------------------------------------------------------ helpers


def test_linspace_as_entered_is_the_nearest_double_of_the_exact_grid():
    values = config.linspace_as_entered(0.0, 0.95, 20)
    assert values == [float(Fraction(5 * i, 100)) for i in range(20)]
    assert values[1] == 0.05 and np.linspace(0.0, 0.95, 20)[1] != 0.05, "numpy's 0.049999999999999996"
    assert config.linspace_as_entered(0, 1, 4) == [0.0, 1 / 3, 2 / 3, 1.0]
    assert config.linspace_as_entered(-0.9, 0.9, 19)[9] == 0.0 and config.linspace_as_entered(2.5, 7, 1) == [2.5]


@pytest.mark.parametrize("start,stop", [(-0.9, 0.9), (0.0, 0.95), (1e-300, 3.3), (-1e300, 1e-5), (5.0, -3.0)])
def test_a_million_value_linspace_is_numpys_to_rounding_and_the_exact_grid(start, stop):
    num = 10**6
    values = config.linspace_as_entered(start, stop, num)
    assert len(values) == num and all(type(v) is float for v in values[:: num // 100])
    assert values[0] == start and values[-1] == stop
    # numpy's linspace to rounding (start + i step: a few ulps of the larger end)...
    scale = max(abs(start), abs(stop))
    np.testing.assert_allclose(values, np.linspace(start, stop, num), rtol=0, atol=4 * np.finfo(float).eps * scale)
    # ...and bit for bit the double nearest the exact rational grid of the decimals as written.
    a, b = Fraction(repr(start)), Fraction(repr(stop))
    for i in np.random.default_rng(7).integers(0, num, 2000):
        assert values[i] == float(a + (b - a) * Fraction(int(i), num - 1)), i


def test_wrap_items_breaks_only_between_items():
    items = ["ψ_d = 0.1 rad · sin(2π t / 300 s)", "γ = 0.5", "σ = 0.5", "x1(0) = -0.05 rad, x2(0) = 0"]
    text = plotting.wrap_items(items, width=40)
    assert text.split("\n") == [
        "ψ_d = 0.1 rad · sin(2π t / 300 s),",
        "γ = 0.5, σ = 0.5,",
        "x1(0) = -0.05 rad, x2(0) = 0",
    ]
    assert plotting.wrap_items(items, width=1000) == ", ".join(items)


def test_every_metric_has_an_axis_name_and_a_unit_side():
    from smpc_rs import _core

    assert set(plotting.METRIC_LABELS) == {*_core.METRIC_NAMES, "diverged_fraction"}, "a new metric needs its label"


def test_engineering_scale():
    assert plotting.engineering_scale(np.array([3e-5, -7.4e-5])) == (1e6, "10⁻⁶ ")
    assert plotting.engineering_scale(np.array([0.5, 12.0])) == (1.0, "")
    assert plotting.engineering_scale(np.array([2.0e5, np.nan])) == (1e-3, "10³ ")


def test_the_settling_zoom_title_names_the_window_drawn():
    runs = example.example1_runs(300, 25000)
    results = [run.run() for run in runs]
    _, axes = example_figures.example1_figures(runs, results)["course"]
    zoom = axes[3]
    title = zoom.get_title("left")
    found = re.fullmatch(r"enlarged \(gray band\): (\d+) s to the end\n\(inside ±0\.57° from (\d+) s\)", title)
    assert found, title
    drawn = zoom.lines[0].get_xdata()
    assert abs(drawn[0] - float(found[1])) <= 0.5 and drawn[-1] == pytest.approx(2499.9)
    settled = results[1].settling_step(example.SETTLE_BAND) * 0.1
    assert abs(settled - float(found[2])) <= 0.5 and drawn[0] < settled, "the window opens before it settles"
