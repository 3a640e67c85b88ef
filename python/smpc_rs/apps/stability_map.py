"""Predicted vs measured stability over a ``gamma x sigma`` grid (``smpc-rs stability-map``).

Predicted: :func:`smpc_rs.analysis.is_stable`, i.e. ``gamma (1 + sigma) < 1`` (see
``docs/theory.md``). Measured: closed-loop runs of the Rust engine through
:func:`smpc_rs.sweep` with the exact model, by default the paper's Example 1 ship.
matplotlib is imported only by :func:`stability_map_figure`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple, Optional, Union

import numpy as np

from .. import analysis
from .._core import SMPC
from .._montecarlo import sweep
from ..exceptions import ArgumentTypeError
from ..models import Plant, ShipCourse

#: A 1-D grid of values: a sequence or a numpy array.
Grid = Union[Sequence[float], np.ndarray]

__all__ = [
    "DEFAULT_GAMMAS",
    "DEFAULT_SIGMAS",
    "StabilityMapPlot",
    "measured_stability",
    "plot_stability_map",
    "stability_map_figure",
]

#: The default grid of the map: 39 x 20 = 780 points.
DEFAULT_GAMMAS = np.linspace(-0.95, 0.95, 39)
DEFAULT_SIGMAS = np.linspace(0.0, 0.95, 20)


def _growing(s: np.ndarray) -> bool:
    """``|s|`` grows if its max over the last quarter exceeds its max over the first half
    (a decaying or settling run has its largest values early); NaN counts as growing."""
    n = s.shape[0]
    if not np.all(np.isfinite(s)):
        return True
    early = np.max(np.abs(s[: max(1, n // 2)]))
    late = np.max(np.abs(s[(3 * n) // 4 :]))
    return bool(late > early)


def measured_stability(
    plant: Optional[Plant] = None,
    gammas: Grid = DEFAULT_GAMMAS,
    sigmas: Grid = DEFAULT_SIGMAS,
    steps: int = 2000,
    runs: int = 1,
    lam: Sequence[float] = (-0.5,),
    x0: Optional[Sequence[float]] = (-0.05, 0.0),
    disturbance: Any = 0.05,
    divergence_threshold: float = 1e6,
    **monte_carlo_kwargs: Any,
) -> np.ndarray:
    """Bool array ``(len(gammas), len(sigmas))``: whether the closed loop is measured stable.

    One ``sweep`` over the grid with the exact model (the controller's model is the
    plant), ``weight = 0`` and no input bounds, so eqs. (16)-(18) hold exactly. A point
    is measured stable when none of its ``runs`` diverged (``|xi|``, ``|eta|`` or ``|u|``
    above ``divergence_threshold`` or non-finite) and in none of them ``|s|`` grows (max
    over the last quarter of the run above the max over the first half).

    Defaults: the paper's Example 1, ``ShipCourse(ts=0.1)``, ``lam = [-0.5]``,
    ``x0 = [-0.05, 0]`` (``s(0) = 0.025``), ``d = 0.05``. For another plant pass an ``x0``
    of length ``plant.r`` (or ``None`` for zeros, then give a disturbance or ``x0_spread``
    so that ``s`` is not identically zero). Other keyword arguments go to ``monte_carlo``.
    """
    plant = ShipCourse(ts=0.1) if plant is None else plant
    g = np.asarray(analysis._grid("gammas", gammas, analysis._gamma))
    s = np.asarray(analysis._grid("sigmas", sigmas, analysis._sigma))
    steps = analysis._count("steps", steps, 4)
    runs = analysis._count("runs", runs)
    for key in ("model", "record"):
        if key in monte_carlo_kwargs:
            raise ArgumentTypeError(
                f"measured_stability sets {key} itself (exact model, all runs recorded)",
                key,
                "a keyword of monte_carlo other than model and record",
                monte_carlo_kwargs[key],
            )
    ctrl = SMPC(lam=list(lam), gamma=0.0, sigma=0.0, weight=0.0, u_min=None, u_max=None)
    sw = sweep(
        plant,
        ctrl,
        grid={"gamma": [float(v) for v in g], "sigma": [float(v) for v in s]},
        runs=runs,
        steps=steps,
        x0=None if x0 is None else list(x0),
        disturbance=disturbance,
        divergence_threshold=float(divergence_threshold),
        record=range(runs),
        **monte_carlo_kwargs,
    )
    stable = np.empty(len(sw.points), dtype=bool)
    for p, res in enumerate(sw.results):
        stable[p] = not bool(np.any(res.metrics["diverged"])) and not any(
            _growing(res.trajectories[i].s) for i in res.trajectories
        )
    return stable.reshape(g.size, s.size)


class StabilityMapPlot(NamedTuple):
    """What :func:`plot_stability_map` wrote: the PNG's path and at how many grid points
    the measured stability agreed with ``is_stable`` (out of ``len(gammas) * len(sigmas)``)."""

    path: Path
    agreement: int


def stability_map_figure(
    gammas: Grid = DEFAULT_GAMMAS,
    sigmas: Grid = DEFAULT_SIGMAS,
    plant: Optional[Plant] = None,
    steps: int = 2000,
    **measured_kwargs: Any,
) -> tuple[Any, int]:
    """The map as a matplotlib figure (not written), and at how many grid points the measured
    stability agreed with ``is_stable``."""
    from ..plotting import new_figure

    g = np.asarray(gammas, dtype=np.float64)
    s = np.asarray(sigmas, dtype=np.float64)
    predicted = analysis.stability_region(g, s)
    measured = measured_stability(plant, g, s, steps=steps, **measured_kwargs)
    agree = predicted == measured
    agreement = int(np.count_nonzero(agree))

    fig, (ax,) = new_figure(1, 1, (10.5, 5.5))
    # Predicted region on a fine grid: the margin 1 - gamma (1 + sigma) > 0 is stable.
    gg, ss = np.meshgrid(np.linspace(-1.0, 1.0, 401), np.linspace(0.0, 1.0, 201))
    margin = 1.0 - gg * (1.0 + ss)
    ax.contourf(gg, ss, margin, levels=[-np.inf, 0.0, np.inf], colors=["#f4c7c3", "#cfe8cf"], alpha=0.8)
    ax.fill([], [], color="#cfe8cf", label="predicted stable")
    ax.fill([], [], color="#f4c7c3", label="predicted unstable")
    sig_line = np.linspace(0.0, 1.0, 201)
    ax.plot(1.0 / (1.0 + sig_line), sig_line, "k-", lw=1.5, label="γ (1 + σ) = 1 (predicted boundary)")
    # The paper's square, drawn inside the frame (the axes extend past it) so its edges show.
    ax.plot([0, 1, 1, 0, 0], [0, 0, 1, 1, 0], color="#1f4e9c", ls="--", lw=2.0, label="paper's range 0 < γ, σ < 1")

    G, S = np.meshgrid(g, s, indexing="ij")
    ax.scatter(G[measured], S[measured], s=14, marker="o", c="#1a7f1a", label="measured stable", zorder=3)
    ax.scatter(G[~measured], S[~measured], s=18, marker="x", c="#b22222", label="measured unstable", zorder=3)
    if not agree.all():
        ax.scatter(G[~agree], S[~agree], s=90, facecolors="none", edgecolors="k", lw=1.2, label="measured ≠ predicted")
    ax.plot([0.8], [0.5], marker="*", ms=14, c="#ffb000", mec="k", ls="none", label="counterexample γ = 0.8, σ = 0.5")

    name = type(plant).__name__ if plant is not None else "ShipCourse(ts=0.1), Example 1"
    ax.set_title(
        "Poles of z² + γ z - γ σ: predicted vs measured stability\n"
        f"{name}, exact model, {steps} steps per run: agreement at {agreement} of {agree.size} grid points",
        fontsize=9,
    )
    ax.set_xlabel("γ, reaching rate of the prediction (7)")
    ax.set_ylabel("σ, feedback-correction rate (8)")
    ax.set_xlim(-1.04, 1.06)
    ax.set_ylim(-0.04, 1.05)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    return fig, agreement


def plot_stability_map(
    path: Union[str, Path],
    gammas: Grid = DEFAULT_GAMMAS,
    sigmas: Grid = DEFAULT_SIGMAS,
    plant: Optional[Plant] = None,
    steps: int = 2000,
    **measured_kwargs: Any,
) -> StabilityMapPlot:
    """Writes a PNG of the predicted region ``gamma (1 + sigma) < 1`` (shaded, with its
    boundary) and the measured stability of each grid point (markers; disagreements
    ringed), and returns ``(path, agreement count)``. Prints nothing; about a second on
    the default 780-point grid. Needs matplotlib (``pip install 'smpc_rs[plot]'``)."""
    path = Path(path)
    fig, agreement = stability_map_figure(gammas, sigmas, plant, steps, **measured_kwargs)
    fig.savefig(path, dpi=110)
    return StabilityMapPlot(path, agreement)
