"""Valid arguments for the property suites, each with what the oracle needs to recompute the
call independently: built-in plants (with their oracle twins), controllers (with the
oracle law), references, initial states and disturbances of moderate size in every layout.
Each function draws from a numpy generator seeded by hypothesis (``hostile.seeds``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
import oracle
from hostile import in_layout, number_as, pick

import smpc_rs as sr

PLANTS = {
    "ShipCourse": sr.models.ShipCourse,
    "Manipulator": sr.models.Manipulator,
    "InternalBenchmark": sr.models.InternalBenchmark,
    "NonMinimumPhase": sr.models.NonMinimumPhase,
}


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def plant(rng: np.random.Generator) -> Any:
    """A built-in plant with its parameters at their defaults or moved by up to 30 %."""
    p = PLANTS[pick(rng, sorted(PLANTS))]()
    if rng.random() < 0.5:
        p = p.with_params(**{k: v * (1 + uniform(rng, -0.3, 0.3)) for k, v in p.params.items() if rng.random() < 0.5})
    return p


def model(rng: np.random.Generator, p: Any) -> Optional[Any]:
    """``None`` (the plant itself) or the plant with one parameter off by up to 20 %."""
    if rng.random() < 0.5:
        return None
    name = pick(rng, sorted(p.params))
    return p.with_params(**{name: p.params[name] * (1 + uniform(rng, -0.2, 0.2))})


@dataclass
class Law:
    """A controller and how the oracle computes its runs."""

    controller: Any
    kind: str  # "smpc" or "reaching"
    params: dict[str, Any] = field(default_factory=dict)

    def run(self, plant: Any, model: Any, steps: int, yd: np.ndarray, d: np.ndarray, x0: Any, eta0: Any) -> dict:
        """The oracle's run: ``u`` and ``s`` (and for SMPC ``y``, ``s_bar``, ``x``, ``eta``)."""
        p, m = oracle.oracle_for(plant), oracle.oracle_for(model)
        c = self.params
        limits = dict(du_min=c["du_min"], du_max=c["du_max"], u_prev0=c["u_prev0"])
        x0, eta0 = list(map(float, x0)), list(map(float, eta0))
        if self.kind == "smpc":
            return oracle.smpc_run(
                p, m, c["lam"], c["gamma"], c["sigma"], c["weight"], c["u_min"], c["u_max"], steps, yd, d, x0, eta0,
                **limits, integral_gain=c["integral_gain"],
            )  # fmt: skip
        u, s = oracle.reaching_law_oracle(
            p, m, c["lam"], c["q"], c["eps"], c["ts"], c["phi"], c["u_min"], c["u_max"], yd, d[:steps], x0, eta0,
            **limits,
        )  # fmt: skip
        return {"u": u, "s": s}


def schur_lam(rng: np.random.Generator, entries: int, radius: float = 0.9) -> list[float]:
    """``lam`` whose ``H(z)`` has its roots within ``radius`` (real roots, or conjugate pairs)."""
    roots: list[complex] = []
    while len(roots) < entries:
        if entries - len(roots) >= 2 and rng.random() < 0.5:
            rho, phase = uniform(rng, 0.0, radius), uniform(rng, 0.0, math.pi)
            roots += [rho * complex(math.cos(phase), math.sin(phase)), rho * complex(math.cos(phase), -math.sin(phase))]
        else:
            roots.append(complex(uniform(rng, -radius, radius), 0.0))
    coefficients = np.real(np.poly(roots)) if roots else np.array([1.0])
    # H(z) = z^{r-1} + lambda_{r-1} z^{r-2} + ... + lambda_1: lam lists the lower coefficients, lowest first.
    return [float(v) for v in coefficients[1:][::-1]]


def actuator(rng: np.random.Generator) -> dict[str, Optional[float]]:
    """Input bounds and rate limits, each present or not."""
    out: dict[str, Optional[float]] = {"u_min": None, "u_max": None, "du_min": None, "du_max": None, "u_prev0": 0.0}
    if rng.random() < 0.5:
        lo, hi = sorted([uniform(rng, -50, 50), uniform(rng, -50, 50)])
        out["u_min"], out["u_max"] = pick(rng, [(lo, hi), (None, hi), (lo, None)])
    if rng.random() < 0.25:
        out["du_max"] = uniform(rng, 1e-3, 20.0)
        out["du_min"] = pick(rng, [None, -uniform(rng, 1e-3, 20.0)])
        out["u_prev0"] = uniform(rng, -5, 5)
    return out


def law(rng: np.random.Generator, r: int, ts: float = 0.1) -> Law:
    """A controller for relative degree ``r`` with a one-step law the oracle knows: SMPC
    (horizon 1, with or without the offset-free estimate), ReachingLawSMC or BoundaryLayerSMC, each parameter in its range."""
    lam = schur_lam(rng, r - 1)
    act = actuator(rng)
    kind = pick(rng, ["SMPC", "SMPC", "ReachingLawSMC", "BoundaryLayerSMC"])
    if kind == "SMPC":
        params = dict(
            lam=lam,
            gamma=uniform(rng, -0.99, 0.99),
            sigma=uniform(rng, 0.0, 0.99),
            weight=pick(rng, [0.0, uniform(rng, 0.0, 1e-9)]),
            integral_gain=pick(rng, [0.0, uniform(rng, 0.0, 1.99)]),
            **act,
        )
        return Law(sr.SMPC(**params), "smpc", params)
    params = dict(lam=lam, q=uniform(rng, 0.01, 0.99) / ts, eps=uniform(rng, 0.0, 0.1), ts=ts, **act)
    if kind == "BoundaryLayerSMC":
        params["phi"] = uniform(rng, 1e-3, 1.0)
        return Law(sr.BoundaryLayerSMC(**params), "reaching", params)
    params["phi"] = pick(rng, [None, uniform(rng, 1e-3, 1.0)])
    return Law(sr.ReachingLawSMC(**params), "reaching", params)


def samples(rng: np.random.Generator, n: int, lo: float, hi: float) -> np.ndarray:
    """``n`` values in ``[lo, hi]``: any, integers (for the integer dtypes) or float32-exact."""
    values = rng.uniform(lo, hi, n)
    kind = rng.random()
    if kind < 0.2:
        return np.round(values)
    if kind < 0.3:
        return values.astype(np.float32).astype(np.float64)
    return values


def signal(rng: np.random.Generator, length: int, lo: float = -1.0, hi: float = 1.0) -> tuple[Any, np.ndarray]:
    """A signal argument (a number, or ``length`` or more samples in some layout) and the
    ``length`` float64 samples the oracle uses."""
    if rng.random() < 0.5:
        x = uniform(rng, lo, hi)
        return number_as(rng, x), np.full(length, x)
    value = in_layout(rng, samples(rng, length + int(rng.integers(4)), lo, hi))
    return value, np.asarray(value, dtype=np.float64)[:length]


def vector(rng: np.random.Generator, length: int, lo: float = -1.0, hi: float = 1.0) -> tuple[Any, np.ndarray]:
    """An array argument of ``length`` entries in some layout, and its float64 values."""
    value = in_layout(rng, samples(rng, length, lo, hi))
    return value, np.asarray(value, dtype=np.float64)
