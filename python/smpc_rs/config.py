"""Sweep studies from TOML files (``smpc-rs sweep FILE``).

A file names the plant, the controller, the study and the grid::

    plant = "ShipCourse"            # a class of smpc_rs.models
    units = "deg"                   # optional: the heatmap's units, as in SimulationResult.plot
    [plant_params]                  # optional: nominal parameters
    ts = 0.1
    [controller]                    # arguments of smpc_rs.SMPC
    lam = [-0.5]
    gamma = 0.5
    sigma = 0.5
    u_max = 0.6109                  # optional: rudder stops (u_min likewise)
    du_max = 0.004                  # optional: rate limit per sample (du_min: -du_max)
    [study]                         # arguments of smpc_rs.monte_carlo
    steps = 2000
    runs = 200
    seed = 0
    x0 = [-0.05, 0.0]
    reference = { sine = { amplitude = 0.1, period = 600 } }   # or a float; period in steps
    [[disturbance]]                 # terms, summed; kind is a class of smpc_rs.disturbance
    kind = "Gaussian"
    mean = 0.05
    std = 0.01
    [uncertainty]                   # parameter = relative half-width, or { normal = 0.1 }, { choice = [..] }
    K = 0.2
    [grid]                          # parameter = list, or { linspace = [start, stop, num] }
    gamma = { linspace = [-0.9, 0.9, 7] }
    sigma = [0.0, 0.5]
    du_max = [0.002, 0.004]         # any controller parameter (a missing du_max: no rate limit)
"""

from __future__ import annotations

import sys
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from . import _core, disturbance, models, uncertainty
from .exceptions import ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11
    import tomli as tomllib

__all__ = ["linspace_as_entered", "load_sweep", "load_units"]

_UNCERTAINTY = {"uniform": uncertainty.Uniform, "normal": uncertainty.Normal, "choice": uncertainty.Choice}
_SECTIONS = {"plant", "units", "plant_params", "controller", "study", "disturbance", "uncertainty", "grid"}


def linspace_as_entered(start: float, stop: float, num: int) -> list[float]:
    """``num`` evenly spaced values from ``start`` to ``stop``, each the double nearest the exact
    ``start + i (stop - start) / (num - 1)`` of the decimals as written, so a grid entered as
    ``[0.0, 0.95, 20]`` holds 0.05, not numpy's 0.049999999999999996."""
    a, b = Fraction(repr(float(start))), Fraction(repr(float(stop)))
    if num == 1:
        return [float(a)]
    return [float(a + (b - a) * i / (num - 1)) for i in range(num)]


def _grid_values(name: str, spec: Any) -> list:
    if isinstance(spec, dict):
        if set(spec) != {"linspace"} or len(spec["linspace"]) != 3:
            allowed = "a list or { linspace = [start, stop, num] }"
            raise ParameterError(f"grid.{name}: give {allowed}, got {spec!r}", f"grid.{name}", allowed, spec)
        start, stop, num = spec["linspace"]
        return linspace_as_entered(start, stop, int(num))
    if not isinstance(spec, list) or not spec:
        raise ParameterError(
            f"grid.{name} must be a non-empty list, got {spec!r}", f"grid.{name}", "a non-empty list", spec
        )
    return spec


def _uncertainty(name: str, spec: Any) -> Any:
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in _UNCERTAINTY:
            allowed = f"a float or one of {{ {' | '.join(_UNCERTAINTY)} = ... }}"
            raise ParameterError(f"uncertainty.{name}: give {allowed}", f"uncertainty.{name}", allowed, spec)
        kind, value = next(iter(spec.items()))
        return _UNCERTAINTY[kind](value)
    return spec


def _reference(spec: Any, steps: int, r: int) -> Any:
    if isinstance(spec, dict):
        if set(spec) != {"sine"}:
            allowed = "a float or { sine = { amplitude, period } }"
            raise ParameterError(f"study.reference: give {allowed}, got {spec!r}", "study.reference", allowed, spec)
        k = np.arange(steps + r)
        return float(spec["sine"]["amplitude"]) * np.sin(2 * np.pi * k / float(spec["sine"]["period"]))
    return spec


def _disturbance(terms: list) -> Any:
    total = None
    for term in terms:
        term = dict(term)
        kind = term.pop("kind", None)
        cls = getattr(disturbance, str(kind), None)
        if not (isinstance(cls, type) and issubclass(cls, disturbance.Disturbance)) or cls is disturbance.Sum:
            raise ParameterError(
                f"disturbance kind must name a class of smpc_rs.disturbance, got {kind!r}",
                "disturbance.kind",
                "a class of smpc_rs.disturbance",
                kind,
            )
        if isinstance(term.get("channel"), list):
            term["channel"] = tuple(term["channel"])
        part = cls(**term)
        total = part if total is None else total + part
    return 0.0 if total is None else total


def load_units(path: Path) -> Any:
    """The file's ``units`` for the sweep's picture (``None``, a unit, or ``{y = .., u = ..}``), checked."""
    from .plotting import Units

    with open(path, "rb") as fh:
        units = tomllib.load(fh).get("units")
    Units(units)  # raises ParameterError / ArgumentTypeError naming units
    return units


def load_sweep(path: Path) -> dict[str, Any]:
    """The keyword arguments of ``smpc_rs.sweep`` described by a TOML file."""
    with open(path, "rb") as fh:
        cfg = tomllib.load(fh)
    unknown = set(cfg) - _SECTIONS
    if unknown:
        first = sorted(unknown)[0]
        raise ParameterError(
            f"{path}: unknown section {first!r}; the sections are {sorted(_SECTIONS)}",
            first,
            f"one of the sections {sorted(_SECTIONS)}",
        )
    plant_cls = getattr(models, str(cfg.get("plant")), None)
    if not (isinstance(plant_cls, type) and issubclass(plant_cls, models.Plant)) or plant_cls is models.Plant:
        raise ParameterError(
            f"{path}: plant must name a class of smpc_rs.models, got {cfg.get('plant')!r}",
            "plant",
            "a class of smpc_rs.models",
            cfg.get("plant"),
        )
    plant = plant_cls(**cfg.get("plant_params", {}))
    study = dict(cfg.get("study", {}))
    for required in ("steps", "runs"):
        if required not in study:
            raise ParameterError(f"{path}: [study] needs {required!r}", f"study.{required}", "required")
    study["reference"] = _reference(study.get("reference", 0.0), int(study["steps"]), plant.r)
    if "grid" not in cfg:
        raise ParameterError(f"{path}: a sweep needs a [grid] section", "grid", "required")
    return dict(
        plant=plant,
        controller=_core.SMPC(**cfg.get("controller", {})),
        grid={name: _grid_values(name, spec) for name, spec in cfg["grid"].items()},
        disturbance=_disturbance(cfg.get("disturbance", [])),
        uncertainty={name: _uncertainty(name, spec) for name, spec in cfg.get("uncertainty", {}).items()},
        **study,
    )
