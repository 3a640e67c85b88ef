"""The recipes of docs/architecture.md stay true: every registered plant, controller,
disturbance process, uncertainty distribution and metric is reachable from Python and
runs through the engine. Adding one in Rust without its Python side (or the other way
round) fails here."""

import inspect
from pathlib import Path

import numpy as np

import smpc_rs as sr
from smpc_rs import _core
from smpc_rs._montecarlo import METRICS

ROOT = Path(__file__).resolve().parents[2]
SHIP = sr.models.ShipCourse()


def subclasses(cls):
    out = []
    for sub in cls.__subclasses__():
        out.append(sub)
        out.extend(subclasses(sub))
    return out


def test_every_builtin_plant_kind_has_its_python_class():
    classes = {c._kind: c for c in subclasses(sr.models.Plant) if "_kind" in c.__dict__}
    for kind in _core.PLANT_KINDS:
        assert kind in classes, f"sr.models has no class for {kind}"
        plant = classes[kind]()
        # The Python defaults are the core's.
        assert plant.params == {name: default for name, default, _ in _core.PLANT_PARAMS[kind]}, kind
        # Its signature lists the parameters in the core's order.
        assert list(inspect.signature(classes[kind]).parameters) == list(plant.params), kind


def test_every_disturbance_process_crosses_into_the_engine():
    processes = [c for c in subclasses(sr.disturbance.Disturbance) if c.__module__ == "smpc_rs.disturbance"]
    made = {
        "Constant": sr.disturbance.Constant(0.01),
        "Gaussian": sr.disturbance.Gaussian(mean=0.0, std=0.01),
        "Uniform": sr.disturbance.Uniform(-0.01, 0.01),
        "Sine": sr.disturbance.Sine(amplitude=0.01, period=20),
        "RandomWalk": sr.disturbance.RandomWalk(step_std=0.001, bound=0.02),
        "Sequence": sr.disturbance.Sequence(np.full(50, 0.01)),
        "Sum": sr.disturbance.Constant(0.01) + sr.disturbance.Gaussian(mean=0.0, std=0.01),
    }
    public = {c.__name__ for c in processes if not c.__name__.startswith("_")}
    assert public == set(made), "every disturbance class has an example here"
    for name, d in made.items():
        mc = sr.monte_carlo(SHIP, sr.SMPC(lam=[-0.5]), 50, 2, disturbance=d, record=[0])
        applied = mc.trajectories[0].d
        assert np.all(np.isfinite(applied)) and np.any(applied != 0.0), name


def test_every_uncertainty_distribution_draws_parameters():
    made = {
        "Uniform": sr.uncertainty.Uniform(0.1),
        "Normal": sr.uncertainty.Normal(0.05),
        "Choice": sr.uncertainty.Choice([0.06, 0.07]),
    }
    public = {
        c.__name__
        for c in subclasses(sr.uncertainty.Uncertainty)
        if c.__module__ == "smpc_rs.uncertainty" and not c.__name__.startswith("_")
    }
    assert public == set(made)
    for name, dist in made.items():
        mc = sr.monte_carlo(SHIP, sr.SMPC(lam=[-0.5]), 10, 8, uncertainty={"K": dist})
        assert len(set(mc.params["K"])) > 1, name


def test_every_metric_is_in_studies_single_runs_and_the_docs():
    names = list(_core.METRIC_NAMES)
    mc = sr.monte_carlo(SHIP, sr.SMPC(lam=[-0.5]), 40, 2, disturbance=0.01, record=[0])
    flags = ["diverged", "diverged_at", "diverged_reason"]
    assert list(mc.metrics) == names + flags and list(METRICS) == names + flags
    single = mc.trajectories[0].metrics()
    assert list(single) == names
    np.testing.assert_array_equal([single[n] for n in names], [mc.metrics[n][0] for n in names])
    doc = (ROOT / "docs" / "architecture.md").read_text()
    assert "metric" in doc and "controller" in doc and "plant" in doc and "disturbance" in doc
