"""Issue #16, defect 12: loose types. A wrong type is an ``ArgumentTypeError`` (a ``TypeError``),
a wrong value a ``ParameterError`` (a ``ValueError``), each naming the argument; numpy arrays of
any real numeric dtype, layout or byte order are converted, not refused."""

import math
import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.distributed import monte_carlo_distributed

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5])


def sim(**kwargs):
    return sr.simulate(SHIP, CTRL, 5, **kwargs)


def mc(**kwargs):
    return sr.monte_carlo(SHIP, CTRL, 5, 2, **kwargs)


def pp(**kwargs):
    return sr.models.PythonPlant(2, 0, f=lambda x, eta, p: 0.0, g=lambda x, eta, p: 1.0, **kwargs)


WRONG_TYPES = [
    # strings are no numbers
    (lambda: sim(x0=["0.1", "0"]), "x0", "x0 must be a 1-D sequence of floats, got a list holding str"),
    (
        lambda: sim(x0=np.array(["0.1", "0"], dtype=object)),
        "x0",
        "x0 must be a 1-D sequence of floats, got an array of dtype object holding str",
    ),
    (lambda: sim(x0=np.array(["0.1", "0"])), "x0", "x0 must be a 1-D sequence of floats, got an array of dtype <U3"),
    (lambda: mc(measurement_noise="0.1"), "measurement_noise", "measurement_noise must be a real number, got str"),
    (lambda: mc(x0_spread="0.1"), "x0_spread", "x0_spread must be a 1-D sequence of floats, got str"),
    (
        lambda: mc(disturbance=["1"] * 5),
        "disturbance",
        "disturbance must be a float, a 1-D array or an smpc_rs.disturbance process, got a list holding str",
    ),
    (lambda: sr.SMPC(lam=["-0.5"]), "lam", "lam must be a 1-D sequence of floats, got a list holding str"),
    (lambda: sr.SMPC(lam="-0.5"), "lam", "lam must be a 1-D sequence of floats, got str"),
    (lambda: sr.SMPC(lam=[-0.5], gamma="0.1"), "gamma", "gamma must be a real number, got str"),
    (lambda: SHIP.drift_gain(["0.1", "0"]), "xi", "xi must be a 1-D sequence of floats, got a list holding str"),
    # bools are no numbers
    (lambda: sr.SMPC(lam=[-0.5], gamma=True), "gamma", "gamma must be a real number, got bool"),
    (lambda: sr.SMPC(lam=[-0.5], sigma=False), "sigma", "sigma must be a real number, got bool"),
    (lambda: sr.SMPC(lam=[-0.5], u_max=np.True_), "u_max", "u_max must be a real number or None, got bool"),
    (lambda: sr.SMPC(lam=[-0.5], horizon=True), "horizon", "horizon must be an integer, got bool"),
    (lambda: sr.SMPC(lam=[False]), "lam", "lam must be a 1-D sequence of floats, got a list holding bool"),
    (lambda: sim(x0=[True, 0.0]), "x0", "x0 must be a 1-D sequence of floats, got a list holding bool"),
    (lambda: sim(x0=np.array([True, False])), "x0", "x0 must be a 1-D sequence of floats, got an array of dtype bool"),
    (lambda: SHIP.drift_gain([True, 0]), "xi", "xi must be a 1-D sequence of floats, got a list holding bool"),
    (
        lambda: sr.ReachingLawSMC([-0.5], q=2.0, eps=True, ts=0.1),
        "eps",
        "eps must be a real number, got bool",
    ),
    # complex numbers are not truncated
    (
        lambda: sim(x0=np.array([0.1 + 1j, 0])),
        "x0",
        "x0 must be a 1-D sequence of floats, got an array of dtype complex128",
    ),
    (
        lambda: sim(reference=np.full(7, 0.1 + 1j)),
        "reference",
        "reference must be a float or a 1-D array of floats, got an array of dtype complex128",
    ),
    (
        lambda: sr.SMPC(lam=np.array([-0.5 + 1j])),
        "lam",
        "lam must be a 1-D sequence of floats, got an array of dtype complex128",
    ),
    # run indices
    (lambda: mc(record="012"), "record", "record must be an iterable of run indices (integers), got str"),
    (lambda: mc(record=[1.9]), "record[0]", "record[0] must be an integer, got float"),
    (lambda: mc(record=5), "record", "record must be an iterable of run indices (integers), got int"),
    # a reference that is not one
    (lambda: sim(reference=None), "reference", "reference must be a float or a 1-D array of floats, got NoneType"),
    (lambda: sim(reference="0.1"), "reference", "reference must be a float or a 1-D array of floats, got str"),
    # parameter names
    (
        lambda: pp(params={1: 1.0, "1": 2.0}),
        "PythonPlant.params",
        r"PythonPlant.params must be a dict of parameter name (str) -> real number, got a key of type int (1)",
    ),
    (
        lambda: sr.models.Expression(2, 0, "x1", "1", params={1: 1.0}),
        "Expression.params",
        "Expression.params must be a dict of parameter name (str) -> real number, got a key of type int (1)",
    ),
    (
        lambda: mc(uncertainty={1: 0.1}),
        "uncertainty",
        "uncertainty must be a dict of parameter name -> level, got a key of type int (1)",
    ),
    # a boundary layer needs its width
    (
        lambda: sr.BoundaryLayerSMC([-0.5], 2.0, 0.01, 0.1, phi=None),
        "phi",
        "phi must be a real number > 0 (the boundary-layer width), got NoneType",
    ),
    # grids
    (
        lambda: sr.sweep(SHIP, CTRL, {"gamma": "0.1"}, 2, 5),
        'grid["gamma"]',
        'grid["gamma"] must be a sequence of values, got str',
    ),
    (
        lambda: sr.sweep(SHIP, CTRL, {"gamma": 0.1}, 2, 5),
        'grid["gamma"]',
        'grid["gamma"] must be a sequence of values, got float',
    ),
    (lambda: sr.sweep(SHIP, CTRL, {"gamma": [True]}, 2, 5), "gamma", "gamma must be a real number, got bool"),
    # the step API
    (lambda: CTRL.bind("ship"), "model", "model must be an smpc_rs.models plant, got str"),
    (lambda: CTRL.bind(SHIP, batch=2.0), "batch", "batch must be an integer >= 1 or None, got float"),
    (
        lambda: CTRL.bind(SHIP).step([0.0, 0.0], reference="0.1"),
        "reference",
        "reference must be a float or an array of real numbers (the preview), got str",
    ),
    (
        lambda: CTRL.bind(SHIP).set_state([1, 2]),
        "state",
        "state must be a dict with keys 'law', 'k', 'memory', 'last' (from law.state), got list",
    ),
    (
        lambda: CTRL.bind(SHIP).set_state({"k": True, "memory": [], "last": []}),
        'state["k"]',
        'state["k"] must be an integer, got bool',
    ),
    # progress is a flag (a string was taken as true and drew a bar)
    (lambda: sr.monte_carlo(SHIP, CTRL, 5, 2, progress="yes"), "progress", "progress must be True or False, got str"),
    (
        lambda: sr.sweep(SHIP, CTRL, {"gamma": [0.5]}, 2, 5, progress=1),
        "progress",
        "progress must be True or False, got int",
    ),
    (
        lambda: monte_carlo_distributed(ThreadPoolExecutor(1), SHIP, CTRL, 5, 2, progress="no"),
        "progress",
        "progress must be True or False, got str",
    ),
]


@pytest.mark.parametrize("call, name, message", WRONG_TYPES)
def test_a_wrong_type_is_an_argument_type_error_naming_the_argument(call, name, message):
    with pytest.raises(sr.ArgumentTypeError) as info:
        call()
    assert str(info.value) == message
    assert info.value.name == name
    assert isinstance(info.value, TypeError) and not isinstance(info.value, ValueError)
    # pickles whole (process pools and Dask send exceptions back by pickle)
    back = pickle.loads(pickle.dumps(info.value))
    assert (str(back), back.name) == (message, name)


WRONG_VALUES = [
    (
        lambda: sr.simulate(SHIP, CTRL, 2**63),
        "steps",
        "steps must be an integer in [1, 2**31] (the random draws count steps in 32 bits), got 9223372036854775808",
    ),
    (
        lambda: sr.monte_carlo(SHIP, CTRL, 5, 2**64),
        "runs",
        "runs must be an integer in [1, 2**63), got 18446744073709551616",
    ),
    (
        lambda: mc(transient=2**64),
        "transient",
        "transient must be an integer in [0, 2**63), got 18446744073709551616",
    ),
    (
        lambda: sr.SMPC(lam=[-0.5], horizon=2**63),
        "horizon",
        "horizon must be an integer in [-2**63, 2**63), got 9223372036854775808",
    ),
    (
        lambda: sr.SMPC(lam=[-0.5], gamma=10**400),
        "gamma",
        "gamma must be a real number within the float range (magnitude below 1.8e308), got "
        "100000000000000000000000...000000000000 (401 characters)",
    ),
    (
        lambda: mc(measurement_noise=10**400),
        "measurement_noise",
        "measurement_noise must be a real number within the float range (magnitude below 1.8e308), got "
        "100000000000000000000000...000000000000 (401 characters)",
    ),
    (
        lambda: mc(x0_spread=2**1024),
        "x0_spread",
        "x0_spread must be a real number within the float range (magnitude below 1.8e308), got "
        "179769313486231590772930...624224137216 (309 characters)",
    ),
    (lambda: sim(x0=np.array(0.1)), "x0", "x0 must be a 1-D sequence of floats, got an array of shape ()"),
    (lambda: sim(x0=0.1), "x0", "x0 must be a 1-D sequence of floats, got the number 0.1"),
    (
        lambda: mc(disturbance=np.zeros((2, 2))),
        "disturbance",
        "disturbance must be a float, a 1-D array or an smpc_rs.disturbance process, got an array of shape (2, 2)",
    ),
    (
        lambda: sr.disturbance.Sequence(np.zeros((2, 2))),
        "Sequence.values",
        "Sequence.values must be a 1-D array of floats, got an array of shape (2, 2)",
    ),
    (
        lambda: sr.SMPC(lam=np.zeros((1, 1))),
        "lam",
        "lam must be a 1-D sequence of floats, got an array of shape (1, 1)",
    ),
    (lambda: CTRL.bind(SHIP, batch=0), "batch", "batch must be an integer >= 1 or None, got 0"),
]


@pytest.mark.parametrize("call, name, message", WRONG_VALUES)
def test_a_wrong_value_is_a_parameter_error_naming_the_argument(call, name, message):
    with pytest.raises(sr.ParameterError) as info:
        call()
    assert str(info.value) == message
    assert info.value.name == name


def test_a_zero_dimensional_array_is_a_number():
    for reference in (np.array(0.1), np.float32(0.1), np.array(1, dtype=np.int8)):
        expected = sim(reference=float(reference))
        np.testing.assert_array_equal(sim(reference=reference).y, expected.y)
        law, twin = CTRL.bind(SHIP), CTRL.bind(SHIP)
        assert law.step([0.01, 0.0], reference=reference) == twin.step([0.01, 0.0], reference=float(reference))


def _layouts(values):
    """``values`` (float64) in the layouts numpy can hand over: float32-exact values as
    float32, integers as int8/uint16 where exact, big-endian, strided, read-only, memory-mapped."""
    a = np.asarray(values, dtype=np.float64)
    out = {"list": a.tolist(), "tuple": tuple(a.tolist()), "big-endian": a.astype(">f8")}
    strided = np.empty(2 * a.size)
    strided[::2] = a
    out["strided"] = strided[::2]
    readonly = a.copy()
    readonly.setflags(write=False)
    out["read-only"] = readonly
    fortran = np.asfortranarray(np.stack([a, a]))
    out["column of an F-ordered array"] = fortran[0]
    out["object array of floats"] = np.array(a.tolist(), dtype=object)
    if np.array_equal(a.astype(np.float32), a):
        out["float32"] = a.astype(np.float32)
    if np.array_equal(a.astype(np.int8), a):
        out["int8"] = a.astype(np.int8)
    return out


@pytest.fixture
def memmap(tmp_path):
    def make(values):
        m = np.memmap(tmp_path / "values.f8", dtype=np.float64, mode="w+", shape=(len(values),))
        m[:] = values
        return m

    return make


def test_arrays_of_any_real_dtype_and_layout_are_converted(memmap):
    x0 = [0.5, -0.25]
    yd = np.full(7, 0.125)
    d = np.full(5, 2.0)
    expected = sim(x0=x0, reference=yd, disturbance=d)
    for layouts in (_layouts(x0), {"memory-mapped": memmap(x0)}):
        for kind, value in layouts.items():
            np.testing.assert_array_equal(sim(x0=value, reference=yd, disturbance=d).y, expected.y, err_msg=kind)
    for kind, value in [*_layouts(yd).items(), ("memory-mapped", memmap(yd))]:
        np.testing.assert_array_equal(sim(x0=x0, reference=value, disturbance=d).y, expected.y, err_msg=kind)
    for kind, value in _layouts(d).items():
        np.testing.assert_array_equal(sim(x0=x0, reference=yd, disturbance=value).y, expected.y, err_msg=kind)
    ctrl = sr.SMPC(lam=[-0.5, 0.0625])
    for kind, value in _layouts([-0.5, 0.0625]).items():
        assert sr.SMPC(lam=value).params == ctrl.params, kind


def test_step_api_converts_any_real_layout_and_refuses_the_rest():
    xi = [0.5, -0.25]
    expected = CTRL.bind(SHIP).step(xi, reference=[0.125] * 3)
    for kind, value in _layouts(xi).items():
        assert CTRL.bind(SHIP).step(value, reference=np.full(3, 0.125)) == expected, kind
    unaligned = np.zeros(17, dtype=np.uint8)[1:].view(np.float64)
    unaligned[:] = xi
    assert not unaligned.flags.aligned
    assert CTRL.bind(SHIP).step(unaligned, reference=[0.125] * 3) == expected
    batch = CTRL.bind(SHIP, batch=2)
    u = batch.step(np.array([xi, xi]).astype(">f8"), reference=0.125)
    np.testing.assert_array_equal(u, [expected, expected])


def test_plant_parameters_keep_every_value():
    plant = pp(params=[("a", 1.0), ("b", 2.0)])
    assert plant.params == {"a": 1.0, "b": 2.0}
    with pytest.raises(sr.ArgumentTypeError, match=r"PythonPlant.params must be a dict .*, got str"):
        pp(params="ab")


def test_callable_results_follow_the_same_rules():
    def run(value):
        plant = sr.models.PythonPlant(2, 0, f=lambda x, eta, p: value, g=lambda x, eta, p: 1.0)
        return sr.simulate(plant, CTRL, 3).y

    np.testing.assert_array_equal(run(np.float32(0.5)), run(0.5))
    np.testing.assert_array_equal(run(np.array(0.5)), run(0.5))
    for bad, kind in ((True, "bool"), ("0.5", "str"), (0.5j, "complex")):
        with pytest.raises(sr.ArgumentTypeError, match=rf"PythonPlant.f must be a real number \(float\), got {kind}$"):
            run(bad)


def test_nan_and_inf_still_reach_the_range_checks():
    with pytest.raises(sr.ParameterError, match=r"gamma must be in the open interval \(-1, 1\), got NaN"):
        sr.SMPC(lam=[-0.5], gamma=np.float32(math.nan))
    with pytest.raises(sr.ParameterError, match=r"x0 must be finite, but entry 1 is inf"):
        sim(x0=np.array([0, np.inf], dtype=np.float16))


# Found by the property suites (test_properties_*.py), in nobody's defect list:


def test_run_indices_beyond_2_63_are_uint64():
    """``run_index`` and ``to_pandas()`` raised OverflowError for ``first_run >= 2**63``."""
    mc = sr.monte_carlo(SHIP, CTRL, 3, 2, first_run=2**64 - 2, threads=1, record=[2**64 - 1])
    assert mc.run_index.dtype == np.uint64 and mc.run_index.tolist() == [2**64 - 2, 2**64 - 1]
    assert list(mc.trajectories) == [2**64 - 1]
    # The last run's trajectory is written (its batch ends at 2**64: the count used to wrap to 0).
    assert np.isfinite(mc.trajectories[2**64 - 1].y).all()
    assert mc.to_pandas()["run"].tolist() == [2**64 - 2, 2**64 - 1]


def test_sweep_points_keep_integer_grid_values():
    """A point's values rebuild its controller (``horizon`` was recorded as 1.0, which SMPC refuses)."""
    sw = sr.sweep(SHIP, CTRL, {"horizon": [1, 2]}, runs=1, steps=4, threads=1)
    assert [p["horizon"] for p in sw.points] == [1, 2] and all(type(p["horizon"]) is int for p in sw.points)
    assert sr.SMPC(**{**CTRL.params, **sw.points[1]}).horizon == 2


def test_sweep_checks_its_uncertainty_and_huge_levels():
    with pytest.raises(sr.ArgumentTypeError, match="uncertainty must be a dict of parameter name -> level, got bool"):
        sr.sweep(SHIP, CTRL, {"gamma": [0.1]}, runs=1, steps=4, uncertainty=True)
    with pytest.raises(sr.ParameterError, match=r'uncertainty\["K"\] must be a real number within the float range'):
        sr.sweep(SHIP, CTRL, {"uncertainty.K": [10**400]}, runs=1, steps=4)


def test_physical_coordinates_take_real_numbers_only():
    assert SHIP.xi_from_heading(np.float32(0.5), 1) == [0.5, 0.5 + 0.1]
    with pytest.raises(sr.ArgumentTypeError, match="psi must be a real number, got str"):
        SHIP.xi_from_heading("0.1", 0.0)
    with pytest.raises(sr.ArgumentTypeError, match="rate must be a real number, got bool"):
        sr.models.Manipulator().xi_from_angle(0.1, True)
