"""python-control interop at its edges (issue 25): a model of another shape is refused as
``simulate`` refuses it; the systems' signals carry the documented names; a law state whose
``k`` is not a finite count and arguments of the wrong type are errors naming them."""

import math
import warnings

import numpy as np
import pytest
from hostile import NOT_NUMBERS, examples
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import PLANTS, schur_lam

import control as ct
import smpc_rs as sr
from smpc_rs.interop import control as interop


def law_for(plant):
    return sr.SMPC(lam=schur_lam(np.random.default_rng(plant.r), plant.r - 1), u_min=-1.0, u_max=1.0)


@settings(max_examples=examples(40))
@given(st.sampled_from(sorted(PLANTS)), st.sampled_from([None, *sorted(PLANTS)]))
def test_closed_loop_refuses_what_simulate_refuses(plant_name, model_name):
    plant = PLANTS[plant_name]()
    model = None if model_name is None else PLANTS[model_name]()
    ctrl = law_for(plant)
    try:
        sr.simulate(plant, ctrl, 2, model=model)
        expected = None
    except sr.SmpcError as exc:
        expected = exc
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on unused signals
        if expected is None:
            interop.closed_loop(plant, ctrl, model=model)
        else:
            with pytest.raises(type(expected)) as info:
                interop.closed_loop(plant, ctrl, model=model)
            assert str(info.value) == str(expected)


@pytest.mark.parametrize("plant_name", sorted(PLANTS))
def test_signals_carry_the_documented_names(plant_name):
    plant = PLANTS[plant_name]()
    r, m = plant.r, plant.eta_dim
    xi, eta, yd = [f"xi[{i}]" for i in range(r)], [f"eta[{i}]" for i in range(m)], [f"yd[{i}]" for i in range(r + 1)]
    ctrl = law_for(plant)
    loop = interop.closed_loop(plant, ctrl)
    assert loop.input_labels == [*yd, "d"] and loop.output_labels == [*xi, *eta, "u"]
    law = interop.law_system(ctrl, plant)
    assert law.input_labels == [*xi, *eta, *yd] and law.output_labels == ["u"]
    sys = interop.plant_system(plant)
    assert sys.input_labels == ["u", "d"] and sys.output_labels == [*xi, *eta]
    # The names address the signals: the loop's u is the law's output on the plant's state.
    steps = 5
    out = ct.input_output_response(
        loop,
        np.arange(steps) * (loop.dt if loop.dt is not True else 1),
        np.zeros((r + 2, steps)),
        X0=np.r_[np.full(r + m, 0.01), np.zeros(loop.nstates - r - m)],
    )
    assert np.all(np.isfinite(out.outputs)) and out.output_labels[-1] == "u"


@pytest.mark.parametrize("k", [math.nan, math.inf, -math.inf, -1.0, -1e-300 * 1e-10 - 0.5])
def test_a_law_state_k_that_is_not_a_finite_count_is_a_parameter_error(k):
    ship = sr.models.ShipCourse(ts=0.1)
    ctrl = sr.SMPC(lam=[-0.5])
    law = interop.law_system(ctrl, ship)
    x = np.zeros(law.nstates)
    x[0] = k
    for call in (
        lambda: law.output(0.0, x, np.zeros(law.ninputs)),
        lambda: law.updfcn(0.0, x, np.zeros(law.ninputs), {}),
    ):
        with pytest.raises(sr.ParameterError) as info:
            call()
        assert info.value.name == "k" and "k must be a finite step count >= 0" in str(info.value)
    loop = interop.closed_loop(ship, ctrl)
    with pytest.raises(sr.ParameterError, match="k must be a finite step count"):
        ct.input_output_response(loop, np.arange(3) * 0.1, np.zeros((4, 3)), X0=[0.01, 0.0, k, 0.0])
    x[0] = 0.0
    assert math.isfinite(law.output(0.0, x, np.zeros(law.ninputs))[0])


@pytest.mark.parametrize(
    "value", [v for v in NOT_NUMBERS if not isinstance(v, (bool,))] + [sr.models.ShipCourse(), 1.0]
)
def test_arguments_of_the_wrong_type_are_type_errors_naming_them(value):
    ship, ctrl = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5])
    calls = {
        "controller": lambda: interop.law_system(value, ship),
        "model": lambda: interop.law_system(ctrl, value),
        "plant": lambda: interop.plant_system(value),
    }
    for name, call in calls.items():
        if name in ("model", "plant") and isinstance(value, sr.models.Plant):
            continue  # a plant is a good model and plant
        with pytest.raises(sr.ArgumentTypeError) as info:
            call()
        assert info.value.name == name
    with pytest.raises(sr.ArgumentTypeError) as info:
        interop.closed_loop(ship, value) if not isinstance(value, sr.models.Plant) else interop.closed_loop(value, 3)
    assert info.value.name == "controller"
