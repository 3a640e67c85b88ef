"""The package says when a design is unstable (issue 25): ``SMPC`` warns at construction
(``UnstableDesignWarning``, an ``SmpcWarning``) when the closed loop with the exact model
has a pole of ``z^2 + gamma z - gamma sigma`` outside the unit circle, naming the poles and
the region; a sweep warns once, listing its unstable grid points. Checked against
``numpy.roots`` over the whole (gamma, sigma) range."""

import pickle
import re
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hostile import examples
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import smpc_rs as sr
from smpc_rs.analysis import UnstableDesignWarning
from smpc_rs.distributed import sweep_distributed

SHIP = sr.models.ShipCourse()
gammas = st.floats(-0.999, 0.999)
sigmas = st.floats(0.0, 0.999)
NUMBER = r"-?[0-9.]+(?:e[-+][0-9]+)?"


def roots(gamma, sigma):
    """numpy's roots of z^2 + gamma z - gamma sigma, the largest modulus first."""
    z = np.roots([1.0, gamma, -gamma * sigma])
    return z[np.argsort(-np.abs(z), kind="stable")]


def unstable(gamma, sigma):
    return bool(np.max(np.abs(roots(gamma, sigma))) > 1)


def design_warnings(caught):
    return [w for w in caught if issubclass(w.category, UnstableDesignWarning)]


@settings(max_examples=examples(500))
@given(gammas, sigmas)
def test_smpc_warns_exactly_when_numpy_finds_a_pole_outside_the_unit_circle(gamma, sigma):
    assume(abs(np.max(np.abs(roots(gamma, sigma))) - 1) > 1e-9)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sr.SMPC(lam=[-0.5], gamma=gamma, sigma=sigma)
    found = design_warnings(caught)
    assert len(found) == int(unstable(gamma, sigma)), (gamma, sigma)
    if found:
        w = found[0]
        assert issubclass(w.category, sr.SmpcWarning) and w.filename == __file__, "points at the caller"
        message = str(w.message)
        assert message.startswith("SMPC: the closed loop with the exact model is unstable: the poles of ")
        assert message.endswith("outside the unit circle; the stable region is gamma (1 + sigma) < 1")
        assert f"(gamma = {gamma}, sigma = {sigma})" in message
        poles = re.search(rf"are ({NUMBER}) and ({NUMBER})", message).groups()
        np.testing.assert_allclose([float(p) for p in poles], roots(gamma, sigma).real, rtol=1e-3, atol=1e-4)


@settings(max_examples=examples(100))
@given(gammas, sigmas, st.sampled_from(["u_max", "weight", "horizon", "du_max", "rate_weight"]))
def test_what_the_analysis_cannot_prove_is_not_warned_about(gamma, sigma, what):
    extra = {"u_max": dict(u_max=1.0), "weight": dict(weight=0.1), "horizon": dict(horizon=3)}.get(
        what, {"du_max": dict(du_max=0.1), "rate_weight": dict(rate_weight=1.0, horizon=2)}.get(what)
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sr.SMPC(lam=[-0.5], gamma=gamma, sigma=sigma, **extra)
    assert design_warnings(caught) == []


@settings(max_examples=examples(150))
@given(
    st.lists(gammas, min_size=1, max_size=4, unique=True),
    st.lists(sigmas, min_size=1, max_size=3, unique=True),
    st.booleans(),
    st.booleans(),
)
def test_a_sweep_warns_once_listing_its_unstable_points(gs, ss, with_level, distributed):
    points = [(g, s) for g in gs for s in ss]
    assume(all(abs(np.max(np.abs(roots(g, s))) - 1) > 1e-9 for g, s in points))
    grid = {"gamma": gs, "sigma": ss, **({"uncertainty.K": [0.0, 0.1]} if with_level else {})}
    base = sr.SMPC(lam=[-0.5])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if distributed:
            with ThreadPoolExecutor(2) as pool:
                sweep_distributed(pool, SHIP, base, grid, 1, 5)
        else:
            sr.sweep(SHIP, base, grid, 1, 5)
    found = design_warnings(caught)
    bad = [(g, s) for g, s in points if unstable(g, s)]
    assert len(found) == (1 if bad else 0)
    if bad:
        message = str(found[0].message)
        count = len(bad) * (2 if with_level else 1)
        assert message.startswith(f"sweep: {count} of {len(points) * (2 if with_level else 1)} grid points ")
        assert found[0].filename == __file__
        listed = re.findall(rf"gamma = ({NUMBER}), sigma = ({NUMBER}) \(poles ({NUMBER}), ({NUMBER})\)", message)
        assert [(float(g), float(s)) for g, s, _, _ in listed] == bad[:10]
        for g, s, z1, z2 in listed:
            np.testing.assert_allclose([float(z1), float(z2)], roots(float(g), float(s)).real, rtol=1e-3, atol=1e-4)


def test_the_issue_case_and_what_does_not_warn_again():
    with pytest.warns(UnstableDesignWarning, match=r"are -1\.148 and 0\.3483") as record:
        law = sr.SMPC(lam=[-0.5], gamma=0.8, sigma=0.5)
    assert len(record) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnstableDesignWarning)
        copy = pickle.loads(pickle.dumps(law))  # warned when built, not again
        assert copy.params == law.params and type(copy) is sr.SMPC
        # a sweep not varying gamma/sigma over an unstable base: one warning for all points
    with pytest.warns(
        UnstableDesignWarning, match=r"^sweep: 2 of 2 grid points .*: every point \(poles -1\.148, 0\.3483\)$"
    ):
        sr.sweep(SHIP, law, {"uncertainty.K": [0.0, 0.1]}, 1, 5)


def test_tuning_prunes_unstable_points_without_warning():
    space = {"gamma": (0.85, 0.95), "sigma": (0.5, 0.9)}  # every point unstable
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnstableDesignWarning)
        res = sr.tune(SHIP, sr.SMPC(lam=[-0.5]), space, "mean:rms_error", runs=2, steps=20, trials=3)
    assert all(t.state.name == "PRUNED" for t in res.study.trials)
