"""Units convert or are said to be labels (issue 25): a degree spelling draws the radians
times 180/pi, a radian spelling as computed, any other unit is refused unless marked as a
label only; the drawn data are read back from the lines, per side and for every spelling."""

import math

import numpy as np
import pytest
from hostile import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import smpc_rs as sr
from smpc_rs.plotting import DEGREES, RADIANS, Units

SHIP = sr.models.ShipCourse(ts=1.0)
RES = sr.simulate(SHIP, sr.SMPC(lam=[-0.9], u_min=-0.6, u_max=0.6), 60, reference=0.2)
CONVERTED = {**{u: 180 / math.pi for u in DEGREES}, **{u: 1.0 for u in RADIANS}}

side_unit = st.one_of(
    st.none(),
    st.sampled_from(DEGREES + RADIANS),
    st.tuples(st.text(min_size=1, max_size=8), st.just("label")),
)


def factor(unit):
    """What the drawn values must be, times the engine's: the oracle of the rule."""
    return 1.0 if unit is None or isinstance(unit, tuple) else CONVERTED[unit]


def label(unit):
    return None if unit is None else unit[0] if isinstance(unit, tuple) else unit


@settings(max_examples=examples(60))
@given(side_unit, side_unit, st.booleans())
def test_the_drawn_values_are_in_the_unit_on_the_axis(y_unit, u_unit, per_side):
    units = {"y": y_unit, "u": u_unit} if per_side else y_unit
    if not per_side:
        u_unit = y_unit
    fig, (ax_y, ax_u, ax_s) = RES.plot(units=units)
    reference, course = ax_y.lines
    np.testing.assert_array_equal(course.get_ydata(), RES.y * factor(y_unit))
    np.testing.assert_array_equal(reference.get_ydata(), RES.y_ref * factor(y_unit))
    np.testing.assert_array_equal(ax_s.lines[0].get_ydata(), RES.s * factor(y_unit))
    np.testing.assert_array_equal(ax_u.lines[0].get_ydata(), RES.u * factor(u_unit))
    for ax, unit in ((ax_y, y_unit), (ax_u, u_unit)):
        assert ax.get_ylabel().endswith(f" [{label(unit)}]") if unit is not None else "[" not in ax.get_ylabel()
    import matplotlib.pyplot as plt

    plt.close(fig)


@settings(max_examples=examples(200))
@given(st.text(max_size=12), st.sampled_from(["units", "y", "u"]))
def test_a_unit_that_cannot_be_converted_is_refused_unless_a_label(unit, where):
    spec = unit if where == "units" else {where: unit}
    name = "units" if where == "units" else f'units["{where}"]'
    if unit in DEGREES + RADIANS:
        Units(spec)
        return
    with pytest.raises(sr.ParameterError) as info:
        RES.plot(units=spec)
    err = info.value
    assert (err.name, err.value) == (name, unit)
    assert str(err).startswith(f"{name} = {unit!r} cannot be converted to") and f'({unit!r}, "label")' in str(err)
    labelled = (unit, "label") if where == "units" else {where: (unit, "label")}
    assert Units(labelled).scale("y" if where != "u" else "u") == 1.0


@pytest.mark.parametrize(
    "spec, problem",
    [
        (("N m", "lbl"), sr.ParameterError),
        (("N m",), sr.ParameterError),
        ((3, "label"), sr.ParameterError),
        ({"u": 3}, sr.ArgumentTypeError),
        ({"u": b"deg"}, sr.ArgumentTypeError),
    ],
)
def test_a_malformed_label_is_refused(spec, problem):
    with pytest.raises(problem):
        Units(spec)


def test_degrees_convert_every_plot_kind():
    mc = sr.monte_carlo(SHIP, sr.SMPC(lam=[-0.9], u_min=-0.6, u_max=0.6), 60, 8, reference=0.2, uncertainty={"K": 0.2})
    for unit in DEGREES:
        (ax,) = mc.plot("max_abs_u", against="K", units=unit).axes
        drawn = ax.lines[0].get_ydata()
        # the axis may draw in a scaled unit (10^k): the ratio to radians is 180/pi times that
        ratio = drawn / mc.metrics["max_abs_u"]
        np.testing.assert_allclose(ratio / ratio[0], 1.0, rtol=1e-15)
        assert ax.get_ylabel().endswith(f"{unit}]")
        assert math.isclose(
            ratio[0] / (180 / math.pi), 10 ** round(math.log10(ratio[0] / (180 / math.pi))), rel_tol=1e-12
        )
