"""Property suite of the TOML loader (``smpc_rs.apps.config.load_sweep``, behind ``smpc-rs sweep``):
generated sweep files load into exactly the study built by hand from the same description
(the same plant, controller, grid, disturbance and uncertainty, and the same results bit for
bit); a file with one hostile entry raises a ``TypeError``/``ValueError`` naming it."""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import strategies as gen
from hostile import Rejected, outcome, pick, property_test, seeds

import smpc_rs as sr
from smpc_rs.apps.config import linspace_as_entered, load_sweep

_DIR = Path(tempfile.mkdtemp(prefix="smpc_toml_"))


def toml_value(v) -> str:
    """A TOML value: strings, integers, floats (inf, nan), booleans, arrays, inline tables."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML for {type(v).__name__}")


def to_toml(cfg: dict) -> str:
    """A sweep file: top-level values, then tables, then ``[[disturbance]]`` terms."""
    lines = [f"{k} = {toml_value(v)}" for k, v in cfg.items() if not isinstance(v, dict) and k != "disturbance"]
    if "disturbance" in cfg and not isinstance(cfg["disturbance"], list):
        lines.append(f"disturbance = {toml_value(cfg['disturbance'])}")
    for k, v in cfg.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{json.dumps(name)} = {toml_value(x)}" for name, x in v.items()]
    for term in cfg.get("disturbance", []) if isinstance(cfg.get("disturbance"), list) else []:
        lines.append("[[disturbance]]")
        lines += [f"{json.dumps(name)} = {toml_value(x)}" for name, x in term.items()]
    return "\n".join(lines) + "\n"


def write(text: str) -> Path:
    path = _DIR / "sweep.toml"
    path.write_text(text, encoding="utf-8")
    return path


def sweep_file(rng):
    """A valid sweep description, and the ``sweep`` keyword arguments it stands for."""
    plant_cls = pick(rng, sorted(gen.PLANTS))
    defaults = gen.PLANTS[plant_cls]().params
    plant_params = {k: v * (1 + gen.uniform(rng, -0.2, 0.2)) for k, v in defaults.items() if rng.random() < 0.3}
    plant = gen.PLANTS[plant_cls](**plant_params)
    controller = {"lam": gen.schur_lam(rng, plant.r - 1)}
    for name, lo, hi in (("gamma", -0.9, 0.9), ("sigma", 0.0, 0.9), ("weight", 0.0, 1e-6)):
        if rng.random() < 0.5:
            controller[name] = gen.uniform(rng, lo, hi)
    if rng.random() < 0.3:
        controller["u_max"] = gen.uniform(rng, 0.1, 10.0)
    steps, runs = int(rng.integers(1, 8)), int(rng.integers(1, 3))
    study = {"steps": steps, "runs": runs, "seed": int(rng.integers(0, 2**63)), "threads": 1}
    reference = 0.0
    if rng.random() < 0.5:
        x = gen.uniform(rng, -1, 1)
        study["reference"] = x if rng.random() < 0.5 else int(round(x))
        reference = float(study["reference"])
    elif rng.random() < 0.5:
        amplitude, period = gen.uniform(rng, -1, 1), gen.uniform(rng, 2, 50)
        study["reference"] = {"sine": {"amplitude": amplitude, "period": period}}
        reference = amplitude * np.sin(2 * np.pi * np.arange(steps + plant.r) / period)
    if rng.random() < 0.5:
        study["x0"] = [gen.uniform(rng, -0.5, 0.5) for _ in range(plant.r)]
    terms, processes = [], []
    for _ in range(int(rng.integers(0, 3))):
        kind = pick(rng, ["Constant", "Gaussian", "Sine"])
        term = {
            "Constant": {"value": gen.uniform(rng, -1, 1)},
            "Gaussian": {"mean": 0.0, "std": gen.uniform(rng, 0, 0.1)},
        }.get(kind, {"amplitude": gen.uniform(rng, -1, 1), "period": gen.uniform(rng, 2, 50)})
        terms.append({"kind": kind, **term})
        processes.append(getattr(sr.disturbance, kind)(**term))
    disturbance = 0.0 if not processes else processes[0] if len(processes) == 1 else sr.disturbance.Sum(processes)
    uncertainty_file, uncertainty = {}, {}
    for name in rng.choice(sorted(plant.params), size=int(rng.integers(0, 2)), replace=False):
        name, level = str(name), gen.uniform(rng, 0, 0.2)
        form = pick(rng, ["float", "normal", "choice"])
        if form == "float":
            uncertainty_file[name], uncertainty[name] = level, level
        elif form == "normal":
            uncertainty_file[name], uncertainty[name] = {"normal": level}, sr.uncertainty.Normal(level)
        else:
            values = [plant.params[name], plant.params[name] * (1 + level)]
            uncertainty_file[name], uncertainty[name] = {"choice": values}, sr.uncertainty.Choice(values)
    grid_file, grid = {}, {}
    key = pick(rng, ["gamma", "sigma", "weight"])
    if rng.random() < 0.5:
        start, stop, num = gen.uniform(rng, 0, 0.4), gen.uniform(rng, 0.4, 0.9), int(rng.integers(1, 4))
        grid_file[key], grid[key] = {"linspace": [start, stop, num]}, linspace_as_entered(start, stop, num)
    else:
        values = sorted({round(gen.uniform(rng, 0, 0.9), 3) for _ in range(int(rng.integers(1, 3)))})
        grid_file[key], grid[key] = values, values
    cfg = {"plant": plant_cls}
    if plant_params:
        cfg["plant_params"] = plant_params
    cfg.update(controller=controller, study=study)
    if terms:
        cfg["disturbance"] = terms
    if uncertainty_file:
        cfg["uncertainty"] = uncertainty_file
    cfg["grid"] = grid_file
    by_hand = dict(
        plant=plant,
        controller=sr.SMPC(**controller),
        grid=grid,
        disturbance=disturbance,
        uncertainty=uncertainty,
        reference=reference,
        **{k: v for k, v in study.items() if k != "reference"},
    )
    return cfg, by_hand


@property_test("TOML loader", 1100, seeds())
def test_sweep_files_load_into_the_study_they_describe(rng):
    cfg, by_hand = sweep_file(rng)
    kwargs = load_sweep(write(to_toml(cfg)))
    assert kwargs["plant"] == by_hand["plant"]
    assert kwargs["controller"].params == by_hand["controller"].params
    assert kwargs["grid"] == by_hand["grid"]
    assert repr(kwargs["disturbance"]) == repr(by_hand["disturbance"])
    assert kwargs["uncertainty"] == by_hand["uncertainty"]
    np.testing.assert_array_equal(kwargs["reference"], by_hand["reference"])
    a, b = sr.sweep(**kwargs), sr.sweep(**by_hand)
    assert a.points == b.points
    for ra, rb in zip(a.results, b.results):
        for name in ra.metrics:
            np.testing.assert_array_equal(ra.metrics[name], rb.metrics[name], err_msg=name)


#: Hostile entries of a sweep file: (section, key, values).
ENTRIES = [
    ("study", "steps", ["5", True, 5.5, 0, -3, 2**64 - 1]),
    ("study", "runs", ["2", False, 0, [1], 1.5]),
    ("study", "seed", [-1, "0", 1.5, True]),
    ("study", "x0", ["0.1", [1, 2, 3, 4], ["a", "b"], [True, False], [[0.1]], 0.5]),
    ("study", "reference", ["x", [0.1], True, {"cosine": 1}, math.nan, math.inf]),
    ("study", "foo", [1]),
    ("study", "transient", [100, -1, "1"]),
    ("study", "measurement_noise", ["0.1", -1.0, math.nan, True]),
    ("controller", "gamma", ["0.1", True, 1.0, math.nan, [0.1]]),
    ("controller", "lam", ["x", [], [1.5], ["a"], [[0.1]], 0.5, [math.nan]]),
    ("controller", "horizon", [0, 1.0, "2", 1000]),
    ("controller", "u_max", ["1", math.inf, -1.0]),
    ("controller", "foo", [1]),
    ("plant_params", "K", ["x", True, math.nan, [1.0], -1.0, 0.0]),
    ("plant_params", "Q", [1.0]),
    ("grid", "gamma", ["x", 0.1, [], ["a"], [1.5], {"linspace": [0.1, 0.2]}, {"range": [1, 2]}, [True]]),
    ("grid", "K", [[-1.0], ["x"], [{"normal": "x"}]]),
    ("grid", "nope", [[1.0]]),
    ("uncertainty", "K", ["x", {"normal": "x"}, {"beta": 1}, [0.1], True, math.nan, {"choice": []}]),
    ("uncertainty", "Q", [0.1]),
    ("top", "plant", ["Boat", 3, "Plant", "", True]),
    ("top", "foo", [{"a": 1}]),
    ("disturbance", "kind", ["Nope", 3, "Sum"]),
    ("disturbance", "value", ["a", math.nan, [1.0]]),
    ("disturbance", "channel", [["x"], ["y", 1], ["x", 0], "unmatched", 3]),
    ("disturbance", "foo", [1]),
    # Each raised a raw exception naming no key before defect 9 of issue #16 was fixed (a
    # huge linspace built a list of that many values first).
    ("study", "steps", [[5]]),
    ("study", "reference", [{"sine": {"amplitude": 0.1}}, {"sine": 1}, {"sine": {"amplitude": "a", "period": 5}}]),
    ("grid", "gamma", [{"linspace": ["a", 0.2, 3]}, {"linspace": [0.1, 0.2, 10**11]}]),
    ("top", "plant_params", [5]),
    ("top", "controller", [5]),
    ("top", "disturbance", [5]),
    ("disturbance", "kind", ["Disturbance"]),
]


def apply(cfg: dict, where: str, key: str, value) -> dict:
    cfg = json.loads(json.dumps(cfg, allow_nan=True))
    if where == "top":
        cfg[key] = value
    elif where == "disturbance":
        cfg["disturbance"] = (cfg.get("disturbance") or [{"kind": "Constant", "value": 0.1}])[:1]
        cfg["disturbance"][0][key] = value
        if key != "kind" and cfg["disturbance"][0]["kind"] != "Constant" and key == "value":
            cfg["disturbance"][0] = {"kind": "Constant", key: value}
    else:
        cfg.setdefault(where, {})[key] = value
    return cfg


@property_test("TOML loader", 1000, seeds())
def test_a_hostile_entry_is_an_error_naming_it(rng):
    cfg, _ = sweep_file(rng)
    where, key, values = pick(rng, ENTRIES)
    value = pick(rng, values)
    bad = apply(cfg, where, key, value)
    path = write(to_toml(bad))
    names = {key, where, f"{where}.{key}", str(path), "grid", "uncertainty", "Sequence", "reference", "lam"}
    if where == "disturbance":
        names |= {"disturbance", "channel", "Constant", "Gaussian", "Sine", f"Constant.{key}"}
    if where in ("plant_params", "grid", "uncertainty"):
        names |= {f"uncertainty[{json.dumps(key)}]", f"{bad['plant']}.{key}", "Normal", "Uniform", "Choice"}

    def run():
        kwargs = load_sweep(path)
        return sr.sweep(**kwargs)

    result = outcome(run, names)
    if not isinstance(result, Rejected):
        assert all(res.runs == bad["study"]["runs"] for res in result.results)
