"""Lookups in a result's tables by a key they do not hold name what they hold (issue 25):
``UnknownKeyError``, a ``KeyError`` (code written for plain dicts keeps working) and an
``SmpcError``; a grid key that is not a string is a ``TypeError`` naming the key."""

import pickle
from concurrent.futures import ThreadPoolExecutor

import pytest
from hostile import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import smpc_rs as sr
from smpc_rs.distributed import sweep_distributed

SHIP, LAW = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5])
MC = sr.monte_carlo(SHIP, LAW, 30, 4, uncertainty={"K": 0.1}, record=[1, 3])
SIM = sr.simulate(SHIP, LAW, 30)
SWEEP = sr.sweep(SHIP, LAW, {"gamma": [0.1, 0.2]}, 2, 30)

#: (the table, its name, what one key is, what they are)
TABLES = {
    "metrics": (lambda r: r.metrics, "metrics", "metric", "metrics"),
    "params": (lambda r: r.params, "params", "drawn parameter", "drawn parameters"),
    "trajectories": (lambda r: r.trajectories, "trajectories", "recorded run", "recorded runs"),
    "summary": (lambda r: r.summary(), "summary", "summary entry", "entries"),
    "simulation metrics": (lambda r: SIM.metrics(), "metrics", "metric", "metrics"),
}
#: Results holding each table: a study, its pickled copy, a sweep's point, a distributed chunk's concat.
RESULTS = [MC, pickle.loads(pickle.dumps(MC)), SWEEP.results[1]]

keys = st.one_of(
    st.text(max_size=20),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=False),
    st.none(),
    st.tuples(st.integers(), st.text(max_size=3)),
    st.binary(max_size=5),
)


@settings(max_examples=examples(400))
@given(st.sampled_from(sorted(TABLES)), st.sampled_from(range(len(RESULTS))), keys)
def test_a_missing_key_names_the_keys_there_are(table, which, key):
    get, name, one, many = TABLES[table]
    data = get(RESULTS[which])
    if key in data:
        assert data[key] is dict.__getitem__(data, key)
        return
    with pytest.raises(KeyError) as info:
        data[key]
    err = info.value
    assert isinstance(err, sr.UnknownKeyError) and isinstance(err, sr.SmpcError)
    held = ", ".join(map(str, dict.keys(data)))
    there = f"the {many} are {held}" if held else "there are no recorded runs (record=[...] chooses them)"
    assert str(err) == f"no {one} {key!r}; {there}"
    assert (err.name, err.allowed, err.value) == (name, held or "none", key)
    assert data.get(key, "absent") == "absent", "get keeps its default"
    again = pickle.loads(pickle.dumps(err))
    assert (str(again), again.name, again.value) == (str(err), name, key)


def test_an_empty_table_says_how_to_fill_it():
    mc = sr.monte_carlo(SHIP, LAW, 30, 2)
    with pytest.raises(
        sr.UnknownKeyError, match=r"^no recorded run 0; there are no recorded runs \(record=\[\.\.\.\] chooses them\)$"
    ):
        mc.trajectories[0]


def test_the_tables_are_still_the_dicts_they_were():
    assert list(MC.metrics) == list(sr._core.METRIC_NAMES) + ["diverged", "diverged_at", "diverged_reason"]
    assert set(MC.trajectories) == {1, 3} and list(MC.params) == list(SHIP.params)
    assert isinstance(MC.metrics, dict) and dict(MC.metrics).keys() == MC.metrics.keys()


@settings(max_examples=examples(200))
@given(
    st.one_of(
        st.integers(), st.floats(), st.none(), st.booleans(), st.binary(max_size=3), st.tuples(st.text(max_size=2))
    ),
    st.booleans(),
)
def test_a_grid_key_that_is_not_a_string_is_a_type_error_naming_it(key, distributed):
    grid = {"gamma": [0.1], key: [0.2]}
    with pytest.raises(TypeError) as info:
        if distributed:
            with ThreadPoolExecutor(1) as pool:
                sweep_distributed(pool, SHIP, LAW, grid, 1, 10)
        else:
            sr.sweep(SHIP, LAW, grid, 1, 10)
    err = info.value
    assert isinstance(err, sr.ArgumentTypeError) and err.name == "grid"
    assert str(err).startswith(
        f"grid must be a non-empty dict of name -> sequence of values, got a key of type {type(key).__name__} ("
    )
