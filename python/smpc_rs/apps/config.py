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
    uncertainty.K = [0.1, 0.2]      # a plant parameter's uncertainty level (column uncertainty.K)
    plant.T = [100.0, 120.0]        # the true plant's T (the controller's model keeps its own)
    model.T = [110.0]               # the controller's model's T

``[study]`` takes the keyword arguments of ``monte_carlo`` (``threads``, ``progress``,
``transient``, ``divergence_threshold``, ...); the command line's ``--threads`` and
``--progress`` override the file's.

A file that cannot be read, is not TOML, has a section or key that does not exist, or holds
a value of the wrong type or out of range raises ``ConfigError`` (a ``ParameterError``)
whose message is one line naming the file, the key and the problem,
``"sweep.toml: [study] runs: runs must be an integer >= 1, got 0"``; the ``smpc-rs``
command prints it and exits with status 2.
"""

from __future__ import annotations

import inspect
import sys
from collections.abc import Mapping
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Optional, TypeVar, Union

import numpy as np

from .. import _args, _core, disturbance, models, uncertainty
from .._montecarlo import GRID_SPACES
from ..exceptions import ArgumentTypeError, ParameterError, SmpcError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11
    import tomli as tomllib

__all__ = ["ConfigError", "linspace_as_entered", "load_sweep", "load_tune", "load_units", "in_file"]

_UNCERTAINTY = {"uniform": uncertainty.Uniform, "normal": uncertainty.Normal, "choice": uncertainty.Choice}
_SECTIONS = {"plant", "units", "plant_params", "controller", "study", "disturbance", "uncertainty", "grid"}
#: Arguments of ``monte_carlo`` that ``[study]`` cannot set: the other sections do.
_NOT_STUDY = {"plant", "controller", "disturbance", "uncertainty", "model"}

T = TypeVar("T")


class ConfigError(ParameterError):
    """A sweep file that cannot be read, or a value in it that smpc_rs rejects (a
    ``ParameterError``, so a ``ValueError``). The message is one line,
    ``"{path}: {key}: {problem}"``; ``.path``, ``.key`` (``"[study] runs"``, ``"plant"``;
    ``None`` for the file as a whole) and ``.problem`` hold its parts, ``.name``,
    ``.allowed`` and ``.value`` those of the error behind it, if any."""

    def __init__(
        self,
        message: str,
        path: Optional[str] = None,
        key: Optional[str] = None,
        problem: Optional[str] = None,
        name: Optional[str] = None,
        allowed: Optional[str] = None,
        value: Any = None,
    ) -> None:
        super().__init__(message, name, allowed, value)
        self.path = path
        self.key = key
        self.problem = problem


def _error(
    path: Union[str, Path], key: Optional[str], problem: str, cause: Optional[BaseException] = None
) -> ConfigError:
    problem = " ".join(problem.split())  # one line
    where = f"{key}: " if key else ""
    facts = (getattr(cause, "name", None), getattr(cause, "allowed", None), getattr(cause, "value", None))
    return ConfigError(f"{path}: {where}{problem}", str(path), key, problem, *facts)


def _checked(path: Path, key: str, build: Callable[..., T], *args: Any, table: Mapping[str, Any] = {}) -> T:
    """``build(*args, **table)``, its rejection of a value (``ValueError``, ``TypeError``) as a
    ``ConfigError`` at ``key``, or at the key of ``table`` the error names (``gamma``,
    ``ShipCourse.T``)."""
    try:
        return build(*args, **table)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        name = getattr(exc, "name", None)
        named = [k for k in table if isinstance(name, str) and _names(name, k)]
        raise _error(path, f"{key} {named[0]}" if named else key, str(exc), exc) from exc


def _names(name: str, key: str) -> bool:
    """The argument ``name`` of an error is the file's ``key``: ``gamma``, ``lam[0]``, ``ShipCourse.T``."""
    return name == key or name.startswith(key + "[") or name.endswith("." + key)


def _table(path: Path, cfg: dict, section: str) -> dict:
    value = cfg.get(section, {})
    if not isinstance(value, dict):
        raise _error(path, f"[{section}]", f"must be a table ([{section}] with key = value lines), got {value!r}")
    return value


def _known_keys(path: Path, section: str, table: Mapping[str, Any], allowed: list[str]) -> None:
    unknown = [k for k in table if k not in allowed]
    if unknown:
        suggestion = _args.did_you_mean(unknown[0], allowed)
        raise _error(path, f"{section} {unknown[0]}", f"unknown key; the keys are {', '.join(allowed)}{suggestion}")


def _controller_value(path: Path, key: str, name: str, value: Any) -> None:
    """A controller parameter as TOML writes one: ``lam`` a list of numbers, the others numbers."""
    if name == "lam":
        if not (isinstance(value, list) and all(_args.is_real(v) for v in value)):
            raise _error(path, key, f"lam must be a list of numbers, got {value!r}")
    elif not _args.is_real(value):
        raise _error(path, key, f"{name} must be a number, got {value!r}")


def _parameters(callable_: Any) -> list[str]:
    """The keyword arguments ``callable_`` takes."""
    return [p for p in inspect.signature(callable_).parameters if p != "self"]


#: The most values a linspace may give: each is a grid point of at least one run (a larger
#: one would be built in Python before anything could refuse it).
MAX_GRID_VALUES = 10**6


def linspace_as_entered(start: float, stop: float, num: int) -> list[float]:
    """``num`` evenly spaced values from ``start`` to ``stop``, each the double nearest the exact
    ``start + i (stop - start) / (num - 1)`` of the decimals as written, so a grid entered as
    ``[0.0, 0.95, 20]`` holds 0.05, not numpy's 0.049999999999999996."""
    a, b = Fraction(repr(float(start))), Fraction(repr(float(stop)))
    if num == 1:
        return [float(a)]
    # Over one denominator, value i is (first + step i) / den in integers, and Python's
    # int / int is correctly rounded: the nearest double, at one integer division a value
    # (Fraction arithmetic a value took 30 s for 10^6 values).
    den = a.denominator * b.denominator * (num - 1)
    first = a.numerator * b.denominator * (num - 1)
    step = b.numerator * a.denominator - a.numerator * b.denominator
    return [(first + step * i) / den for i in range(num)]


def _grid_values(name: str, spec: Any) -> list:
    if isinstance(spec, dict):
        allowed = "a list or { linspace = [start, stop, num] }"
        if set(spec) != {"linspace"} or not isinstance(spec["linspace"], list) or len(spec["linspace"]) != 3:
            raise ParameterError(f"give {allowed}, got {spec!r}", f"grid.{name}", allowed, spec)
        start, stop, num = spec["linspace"]
        start, stop = _args.finite("linspace start", start), _args.finite("linspace stop", stop)
        return linspace_as_entered(start, stop, _args.integer("linspace num", num, min=1, max=MAX_GRID_VALUES))
    if not isinstance(spec, list) or not spec:
        raise ParameterError(f"must be a non-empty list, got {spec!r}", f"grid.{name}", "a non-empty list", spec)
    return spec


def _uncertainty(name: str, spec: Any) -> Any:
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in _UNCERTAINTY:
            allowed = f"a float or one of {{ {' | '.join(_UNCERTAINTY)} = ... }}"
            suggestion = _args.did_you_mean(next(iter(spec)), _UNCERTAINTY) if len(spec) == 1 else ""
            raise ParameterError(f"give {allowed}, got {spec!r}{suggestion}", f"uncertainty.{name}", allowed, spec)
        kind, value = next(iter(spec.items()))
        return _UNCERTAINTY[kind](value)
    uncertainty.as_uncertainty(spec, name)  # a float (kept as written) or an error naming it
    return spec


def _steps(value: Any) -> int:
    """``steps`` checked before a reference of ``steps`` samples is built from it."""
    return _args.integer("steps", value, min=1, max=_core.MAX_STEPS, allowed=_core.STEPS_ALLOWED)


def _reference(spec: Any, steps: int, r: int) -> Any:
    if isinstance(spec, dict):
        allowed = "a float or { sine = { amplitude, period } }"
        sine = spec.get("sine")
        if set(spec) != {"sine"} or not isinstance(sine, dict) or set(sine) != {"amplitude", "period"}:
            raise ParameterError(f"give {allowed}, got {spec!r}", "study.reference", allowed, spec)
        amplitude = _args.finite("sine amplitude", sine["amplitude"])
        period = _args.finite("sine period", sine["period"])
        if period <= 0:
            raise _args.out_of_range("sine period", "a number of steps > 0", period)
        # One array of steps + r samples, counted before it is built (steps is checked first).
        _core.reserve([("sine reference samples (steps + r)", steps + r, 8)])
        # amplitude sin(2 pi k / period), in place: no temporaries of that size.
        k = np.arange(steps + r, dtype=np.float64)
        k *= 2 * np.pi
        k /= period
        np.sin(k, out=k)
        k *= amplitude
        return k
    return spec


def _disturbance(path: Path, terms: Any) -> Any:
    if not isinstance(terms, list) or not all(isinstance(t, dict) for t in terms):
        raise _error(path, "[[disturbance]]", "must be tables ([[disturbance]] with kind = ... and its arguments)")
    total = None
    for i, term in enumerate(terms, start=1):
        key = f"[[disturbance]] {i}"
        term = dict(term)
        kind = term.pop("kind", None)
        cls = getattr(disturbance, str(kind), None)
        if not (isinstance(cls, type) and issubclass(cls, disturbance.Disturbance)) or cls in (
            disturbance.Sum,
            disturbance.Disturbance,
        ):
            kinds = [n for n in disturbance.__all__ if n not in ("Sum", "Disturbance")]
            problem = f"disturbance kind must name a class of smpc_rs.disturbance, got {kind!r}"
            raise _error(path, f"{key} kind", problem + _args.did_you_mean(kind, kinds))
        _known_keys(path, key, term, ["kind", *_parameters(cls)])
        if isinstance(term.get("channel"), list):
            term["channel"] = tuple(term["channel"])
        part = _checked(path, key, cls, table=term)
        total = part if total is None else total + part
    return 0.0 if total is None else total


def _read(path: Path) -> dict:
    """The file's TOML, or a ``ConfigError`` saying why it cannot be read."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise _error(path, None, f"cannot read the file: {exc.strerror or exc}", exc) from exc
    except tomllib.TOMLDecodeError as exc:
        raise _error(path, None, f"not valid TOML: {exc}", exc) from exc
    except UnicodeDecodeError as exc:
        where = f"byte {exc.object[exc.start]:#04x} at offset {exc.start}"
        raise _error(path, None, f"not UTF-8 text, as TOML must be: {where}", exc) from None
    except RecursionError:
        raise _error(path, None, "not readable: arrays or tables nested too deeply for the TOML reader") from None


def load_units(path: Path) -> Any:
    """The file's ``units`` for the sweep's picture (``None``, a unit, or ``{y = .., u = ..}``), checked."""
    from ..plotting import Units

    units = _read(path).get("units")
    _checked(path, "units", Units, units)  # raises naming units
    return units


def _load_study(path: Path, cfg: dict, sections: set[str]) -> dict[str, Any]:
    """The plant, controller and study of a file (everything but its ``[grid]`` or ``[tune]``):
    ``plant``, ``controller``, ``disturbance``, ``uncertainty`` and the ``[study]`` keys."""
    unknown = set(cfg) - sections
    if unknown:
        first = sorted(unknown)[0]
        suggestion = _args.did_you_mean(first, sections)
        raise _error(path, first, f"unknown section {first!r}; the sections are {sorted(sections)}{suggestion}")
    kind = cfg.get("plant")
    plant_cls = getattr(models, str(kind), None)
    if not (isinstance(plant_cls, type) and issubclass(plant_cls, models.Plant)) or plant_cls is models.Plant:
        kinds = [n for n in models.__all__ if n != "Plant"]
        problem = f"plant must name a class of smpc_rs.models, got {kind!r}"
        raise _error(path, "plant", problem + _args.did_you_mean(kind, kinds))
    plant_params = _table(path, cfg, "plant_params")
    _known_keys(path, "[plant_params]", plant_params, _parameters(plant_cls))
    plant = _checked(path, "[plant_params]", plant_cls, table=plant_params)
    controller_args = _table(path, cfg, "controller")
    _known_keys(path, "[controller]", controller_args, _parameters(_core.SMPC))
    for name, value in controller_args.items():
        _controller_value(path, f"[controller] {name}", name, value)
    controller = _checked(path, "[controller]", _core.SMPC, table=controller_args)

    from .._montecarlo import monte_carlo

    study = dict(_table(path, cfg, "study"))
    _known_keys(path, "[study]", study, [p for p in _parameters(monte_carlo) if p not in _NOT_STUDY])
    for required in ("steps", "runs"):
        if required not in study:
            raise _error(path, f"[study] {required}", "required")
    steps = _checked(path, "[study] steps", _steps, study["steps"])
    study["reference"] = _checked(path, "[study] reference", _reference, study.get("reference", 0.0), steps, plant.r)

    uncertainty_table = _table(path, cfg, "uncertainty")
    _known_keys(path, "[uncertainty]", uncertainty_table, list(plant.params))
    levels = {
        name: _checked(path, f"[uncertainty] {name}", _uncertainty, f'uncertainty["{name}"]', spec)
        for name, spec in uncertainty_table.items()
    }
    return dict(
        plant=plant,
        controller=controller,
        disturbance=_disturbance(path, cfg.get("disturbance", [])),
        uncertainty=levels,
        **study,
    )


def load_sweep(path: Path) -> dict[str, Any]:
    """The keyword arguments of ``smpc_rs.sweep`` described by a TOML file; a ``ConfigError``
    naming the file, the key and the problem for anything wrong in it (see the module doc)."""
    cfg = _read(path)
    args = _load_study(path, cfg, _SECTIONS)
    plant, controller = args["plant"], args["controller"]
    if "grid" not in cfg:
        raise _error(path, "[grid]", "a sweep needs a [grid] section")
    grid_table = _grid_keys(path, _table(path, cfg, "grid"))
    for name in grid_table:
        if name in plant.params and name not in controller.params:
            raise _error(
                path,
                f"[grid] {name}",
                f"a parameter of {cfg['plant']}, not of the controller: write plant.{name} (the true plant's "
                f"value; the model keeps its own), model.{name} (the controller's model) or uncertainty.{name} "
                "(its uncertainty level)",
            )
    spaced = [f"{space}.{p}" for space in GRID_SPACES for p in plant.params]
    _known_keys(path, "[grid]", grid_table, [*controller.params, *spaced])
    grid = {}
    for name, spec in grid_table.items():
        values = _checked(path, f"[grid] {name}", _grid_values, name, spec)
        if name in controller.params and not isinstance(spec, dict):  # (a linspace gives floats)
            for value in values:
                _controller_value(path, f"[grid] {name}", name, value)
        elif name.startswith("uncertainty."):  # a plant parameter's uncertainty levels
            values = [_checked(path, f"[grid] {name}", _uncertainty, f'grid["{name}"]', v) for v in values]
        grid[name] = values
    return dict(grid=grid, **args)


def _grid_keys(path: Path, table: dict) -> dict:
    """``[grid]`` with its namespaced keys flat: TOML reads ``plant.T = [...]`` (or
    ``[grid.plant]``) as a table ``plant = { T = [...] }``; the sweep takes ``"plant.T"``."""
    flat = {}
    for name, spec in table.items():
        if name in GRID_SPACES and isinstance(spec, dict):
            for inner, values in spec.items():
                flat[f"{name}.{inner}"] = values
        else:
            flat[name] = spec
    return flat


#: How ``[tune.space]`` writes the dimensions of ``tune``'s ``space`` (TOML has no tuples).
_SPACE_KINDS = "{ uniform = [lo, hi] }, { log = [lo, hi] }, { int = [lo, hi] or [lo, hi, step] }, { choice = [...] }"
#: The keys of ``[tune]`` besides its tables ``space`` and ``constraints``.
_TUNE_KEYS = ["objective", "trials", "sampler"]
_SAMPLERS = ("tpe", "random", "cmaes", "nsga2")


def _dimension(name: str, spec: Any) -> Any:
    """A ``[tune.space]`` entry as ``tune``'s space takes it."""
    if not (isinstance(spec, dict) and len(spec) == 1):
        raise ParameterError(f"give {_SPACE_KINDS}, got {spec!r}", f"tune.space.{name}", _SPACE_KINDS, spec)
    kind, value = next(iter(spec.items()))
    if kind == "choice" and isinstance(value, list):
        return list(value)
    if kind in ("uniform", "log") and isinstance(value, list) and len(value) == 2:
        return tuple(value) if kind == "uniform" else ("log", *value)
    if kind == "int" and isinstance(value, list) and len(value) in (2, 3) and all(map(_args.is_integer, value)):
        step = value[2] if len(value) == 3 else 1
        return range(value[0], value[1] + 1, step)
    raise ParameterError(f"give {_SPACE_KINDS}, got {spec!r}", f"tune.space.{name}", _SPACE_KINDS, spec)


def load_tune(path: Path) -> dict[str, Any]:
    """The keyword arguments of ``smpc_rs.tune`` described by a TOML file: the sweep file's
    sections (a ``[tune]`` section in place of ``[grid]``)::

        [tune]
        objective = "p95:settling_time"   # or a list of them (a Pareto front)
        trials = 200
        sampler = "tpe"                   # optional: tpe, random, cmaes, nsga2 (seeded by [study] seed)
        [tune.space]
        poles = { uniform = [0.8, 0.97] }
        gamma = { uniform = [-0.9, 0.9] }
        rate_weight = { log = [1e-12, 1e-6] }
        horizon = { int = [5, 60] }        # both ends included; [lo, hi, step]
        weight = { choice = [0.0, 0.1] }
        [tune.constraints]
        diverged_fraction = 0.0
        "p95:overshoot" = 0.1

    Problems are ``ConfigError`` naming the file and key, as for sweeps."""
    import optuna

    cfg = _read(path)
    args = _load_study(path, cfg, (_SECTIONS - {"grid"}) | {"tune"})
    if "tune" not in cfg:
        raise _error(path, "[tune]", "a tuning needs a [tune] section")
    table = _table(path, cfg, "tune")
    _known_keys(path, "[tune]", table, [*_TUNE_KEYS, "space", "constraints"])
    if "objective" not in table:
        raise _error(path, "[tune] objective", "required")
    space_table = table.get("space", {})
    if not isinstance(space_table, dict) or not space_table:
        raise _error(path, "[tune.space]", f"needs one entry per tuned parameter: {_SPACE_KINDS}")
    space = {name: _checked(path, f"[tune.space] {name}", _dimension, name, spec) for name, spec in space_table.items()}
    constraints = table.get("constraints")
    if constraints is not None and not isinstance(constraints, dict):
        raise _error(path, "[tune.constraints]", "must be a table of '<statistic>:<metric>' = upper bound")
    out = dict(space=space, objective=table["objective"], constraints=constraints, **args)
    if "trials" in table:
        out["trials"] = table["trials"]
    if "sampler" in table:
        name = table["sampler"]
        if name not in _SAMPLERS:
            problem = f"sampler must be one of {', '.join(_SAMPLERS)}, got {name!r}"
            raise _error(path, "[tune] sampler", problem + _args.did_you_mean(name, _SAMPLERS))
        seed = args.get("seed", 0) % 2**32
        samplers = {
            "tpe": optuna.samplers.TPESampler,
            "random": optuna.samplers.RandomSampler,
            "cmaes": optuna.samplers.CmaEsSampler,
            "nsga2": optuna.samplers.NSGAIISampler,
        }
        out["sampler"] = samplers[name](seed=seed)
    return out


def _key_of(cfg: dict, name: str) -> Optional[str]:
    """Where in the file the argument ``name`` of an error comes from: ``"[grid] gamma"``,
    ``"[uncertainty] K"``, ``"[[disturbance]] 2 std"``; ``None`` if nowhere."""
    base = name.split("[", 1)[0].split(".", 1)[0]
    quoted = name.split('"')[1] if name.count('"') >= 2 else None
    grid = _grid_keys(Path(), cfg["grid"]) if isinstance(cfg.get("grid"), dict) else {}
    if base in ("uncertainty", "grid") and quoted is not None:
        for key in (quoted, f"uncertainty.{quoted}"):
            if key in grid:
                return f"[grid] {key}"
        if quoted in cfg.get("uncertainty", {}):
            return f"[uncertainty] {quoted}"
    if base == "space" and quoted is not None and quoted in cfg.get("tune", {}).get("space", {}):
        return f"[tune.space] {quoted}"
    if base == "objective" and "objective" in cfg.get("tune", {}):
        return "[tune] objective"
    if base == "constraints" and "constraints" in cfg.get("tune", {}):
        return "[tune.constraints]"
    for section in ("grid", "study", "controller"):
        if isinstance(cfg.get(section), dict) and base in cfg[section]:
            return f"[{section}] {base}"
    if "." in name:  # Kind.field: a plant parameter or a disturbance term's argument
        kind, field = name.split(".", 1)
        for space in ("plant", "model"):
            if kind == cfg.get("plant") and f"{space}.{field}" in grid:
                return f"[grid] {space}.{field}"
        if kind == cfg.get("plant") and field in cfg.get("plant_params", {}):
            return f"[plant_params] {field}"
        for i, term in enumerate(cfg.get("disturbance", []), start=1):
            if isinstance(term, dict) and term.get("kind") == kind:
                return f"[[disturbance]] {i} {field}"
    return None


def in_file(path: Path, exc: Union[SmpcError, ArgumentTypeError]) -> ConfigError:
    """An error a sweep described by the file at ``path`` raised, as a ``ConfigError`` at the
    key it comes from (found by the argument it names), for the command line."""
    cfg = _read(path)
    name = getattr(exc, "name", None)
    if not isinstance(name, str):  # a MismatchError: its message starts with the argument
        name = str(exc).split(" ", 1)[0]
    return _error(path, _key_of(cfg, name), str(exc), exc)
