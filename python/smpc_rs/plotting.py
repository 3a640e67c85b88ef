"""Pictures of results in one call, in engineering units.

``SimulationResult.plot``, ``MonteCarloResult.plot`` and ``SweepResult.plot`` call
:func:`plot_simulation`, :func:`plot_monte_carlo` and :func:`plot_sweep`; the CLI's
figures use the helpers below. Each returns a :class:`Plot` ``(figure, axes)`` for
restyling. matplotlib is the optional ``plot`` extra, imported only here and only
when a picture is drawn.

Units: the engine computes in the plant's own units; ``units`` says how to draw them,
per side: ``"y"`` (output, reference, sliding variable, tracking errors) and ``"u"``
(input). A unit the package can convert to is drawn converted: ``"deg"``, ``"degree"``,
``"degrees"`` or ``"°"`` means "computed in rad, draw in degrees" (values times
``180/pi``, per power: ``effort`` in deg²); ``"rad"``, ``"radian"``, ``"radians"`` draws
the radians as computed. Any other unit is refused (a ``ParameterError``: a label that
does not match the numbers drawn is a silently wrong number) unless it is marked as a
label only, ``("N m", "label")``: written on the axis, the values drawn as computed.
``units="deg"`` puts both sides in degrees (the ship); ``{"y": "deg", "u": ("N m",
"label")}`` sets each side.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Optional, Union

import numpy as np

from . import _args
from ._keyed import format_grid_value
from .exceptions import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from ._montecarlo import MonteCarloResult, SweepResult
    from ._simulate import SimulationResult

__all__ = [
    "MissingPlotDependency",
    "Plot",
    "Units",
    "METRIC_LABELS",
    "plot_simulation",
    "plot_monte_carlo",
    "plot_sweep",
    "plot_tuning",
    "require_matplotlib",
    "new_figure",
    "auto_log",
    "caption",
    "draw_bounds",
    "engineering_scale",
    "sweep_metric",
    "symlog_beyond",
    "time_axis",
    "wrap_items",
]

#: What a ``units`` argument may be: ``None``, one unit for both sides, or ``{"y": .., "u": ..}``;
#: a unit is a string the package converts to, or ``(text, "label")`` for a label only.
UnitsSpec = Union[None, str, tuple, Mapping[str, Any]]

#: Spellings of degrees: the engine's radians drawn times 180/pi.
DEGREES = ("deg", "degree", "degrees", "°")
#: Spellings of radians: the engine's own angle unit, drawn as computed.
RADIANS = ("rad", "radian", "radians")
#: The marker of a unit that is only written on the axis: ``("N m", LABEL_ONLY)``.
LABEL_ONLY = "label"


class MissingPlotDependency(ImportError):
    """matplotlib is not installed."""


class Plot(NamedTuple):
    """A drawn picture: the matplotlib ``Figure`` and its ``Axes`` (a list, top to bottom, left to right)."""

    figure: Any
    axes: list


def require_matplotlib() -> Any:
    """Imports matplotlib, or says how to get it."""
    try:
        import matplotlib
        import matplotlib.figure  # noqa: F401
    except ImportError as exc:
        raise MissingPlotDependency(
            "plots need matplotlib, which is an optional extra: pip install 'smpc_rs[plot]' (or pip install matplotlib)"
        ) from exc
    return matplotlib


def new_figure(nrows: int, ncols: int, figsize: tuple[float, float], pyplot: bool = False, **kwargs: Any) -> Plot:
    """A figure with a grid of axes and constrained layout. ``pyplot=True`` registers it with
    pyplot (so ``plt.show()`` and notebooks display it); files written by the CLI do not need that."""
    require_matplotlib()
    if pyplot:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=figsize, layout="constrained")
    else:
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    return Plot(fig, [ax for row in axes for ax in row])


def _unit(name: str, unit: Any) -> tuple[Optional[str], float]:
    """A side's unit checked (see the module doc): the text for the labels and the factor
    from the engine's values to the drawn ones."""
    if unit is None:
        return None, 1.0
    if isinstance(unit, (tuple, list)):  # (text, "label"): TOML writes it as a list
        if len(unit) == 2 and isinstance(unit[0], str) and unit[1] == LABEL_ONLY:
            return unit[0], 1.0
        raise _args.out_of_range(name, f'a unit string or (text, "{LABEL_ONLY}") for a label only', unit)
    if not isinstance(unit, str):
        raise _args.wrong_type(name, f'a string or (text, "{LABEL_ONLY}")', unit)
    if unit in DEGREES:
        return unit, 180.0 / math.pi
    if unit in RADIANS:
        return unit, 1.0
    allowed = (
        f"a unit the package converts to ({', '.join(DEGREES + RADIANS)}), or "
        f'(text, "{LABEL_ONLY}") to write any other unit on the axis without converting'
    )
    raise ParameterError(
        f"{name} = {unit!r} cannot be converted to: the values are drawn as the engine computed them, "
        f'so a label {unit!r} could be wrong; give {allowed}, e.g. ({unit!r}, "{LABEL_ONLY}")',
        name,
        allowed,
        unit,
    )


class Units:
    """The unit of the output side ``"y"`` and the input side ``"u"`` (see the module doc)."""

    SIDES = ("y", "u")

    def __init__(self, units: UnitsSpec = None) -> None:
        if units is None or isinstance(units, (str, tuple)):
            spec = {side: (units, "units") for side in self.SIDES}
        elif isinstance(units, Mapping) and set(units) <= set(self.SIDES):
            spec = {side: (units.get(side), f'units["{side}"]') for side in self.SIDES}
        else:
            raise _args.out_of_range("units", 'None, a unit string or a dict with keys "y" and/or "u"', units)
        checked = {side: _unit(name, unit) for side, (unit, name) in spec.items()}
        self._unit = {side: text for side, (text, _) in checked.items()}
        self._factor = {side: factor for side, (_, factor) in checked.items()}

    def scale(self, side: Optional[str], power: int = 1) -> float:
        """Factor from the engine's values to the drawn ones (``180/pi`` per power for degrees)."""
        return 1.0 if side is None else self._factor[side] ** power

    def unit(self, side: Optional[str], power: int = 1) -> Optional[str]:
        unit = None if side is None else self._unit[side]
        if unit is None:
            return None
        return unit if power == 1 else f"{unit}²" if power == 2 else f"{unit}^{power}"

    def label(self, name: str, side: Optional[str], power: int = 1, prefix: str = "") -> str:
        """``name [unit]``, with an ``engineering_scale`` prefix when the values were scaled."""
        unit = self.unit(side, power)
        if unit is None:
            return f"{name} [{prefix.strip()}]" if prefix else name
        return f"{name} [{prefix}{unit}]"


def time_axis(steps: int, ts: Optional[float]) -> tuple[np.ndarray, str]:
    """``t = k ts`` in seconds when the sampling period is known, else the step ``k``."""
    k = np.arange(steps, dtype=np.float64)
    return (k * ts, "time t [s]") if ts else (k, "step k")


def draw_bounds(ax: Any, lo: Optional[float], hi: Optional[float], label: str, color: str = "#c0392b") -> None:
    """Dashed horizontal lines at the input bounds (one legend entry)."""
    first = True
    for value in (lo, hi):
        if value is not None and math.isfinite(value):
            ax.axhline(value, color=color, ls="--", lw=1.0, label=label if first else None)
            first = False


def engineering_scale(values: np.ndarray) -> tuple[float, str]:
    """For values whose peak lies outside ``[0.01, 10^4)``: the power of 1000 that brings the peak
    to ``1 .. 1000``, and how to write it in a label (``"10⁻⁶ "``), so small or large signals get
    readable ticks instead of a floating ``1e-6`` offset. Otherwise ``(1, "")``."""
    finite = np.abs(values[np.isfinite(values)])
    peak = float(finite.max()) if finite.size else 0.0
    if peak == 0.0 or 1e-2 <= peak < 1e4:
        return 1.0, ""
    exponent = 3 * math.floor(math.log10(peak) / 3)
    superscript = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return 10.0**-exponent, f"10{str(exponent).translate(superscript)} "


def symlog_beyond(ax: Any, limit: float, peak: float) -> None:
    """A y axis linear inside ``±limit`` (e.g. the rudder stops) and logarithmic beyond, up to
    ``peak``; ticked at 0, the limits and every other decade from 10^3. The axis label (set
    before) says so."""
    ax.set_ylabel(f"{ax.get_ylabel()}\nlinear inside ±{limit:g}, log beyond")
    ax.set_yscale("symlog", linthresh=limit, linscale=1.5)
    decades = [10.0**e for e in range(3, math.ceil(math.log10(max(peak, 1e3))) + 1, 2)]
    ticks = [-d for d in reversed(decades)] + [-limit, 0.0, limit] + decades
    labels = [f"$-10^{{{round(math.log10(-v))}}}$" for v in ticks if v < -limit]
    labels += [f"{-limit:g}", "0", f"{limit:g}"]
    labels += [f"$10^{{{round(math.log10(v))}}}$" for v in ticks if v > limit]
    ax.set_yticks(ticks, labels)
    ax.minorticks_off()


def wrap_items(items: Sequence[str], width: int, sep: str = ", ") -> str:
    """Joins ``items`` into lines of at most ``width`` characters, breaking only between items
    (a caption never wraps mid-formula)."""
    lines: list[str] = []
    line = ""
    for item in items:
        candidate = item if not line else line + sep + item
        if line and len(candidate) > width:
            lines.append(line + sep.rstrip())
            line = item
        else:
            line = candidate
    return "\n".join([*lines, line])


def auto_log(values: np.ndarray, log: Optional[bool], span: float = 1e3) -> bool:
    """Whether to draw on a log scale: as asked, or (``log=None``) when every finite value is
    positive and they span more than ``span``."""
    if log is not None:
        return _args.flag("log", log)
    v = values[np.isfinite(values)]
    return bool(v.size > 1 and np.all(v > 0) and v.max() / v.min() > span)


# ------------------------------------------------------------------------------------------------
# one run

_DIVERGED_COLOR = "#c0392b"


def plot_simulation(
    res: SimulationResult,
    units: UnitsSpec = None,
    y_label: str = "output y",
    u_label: str = "input u",
    label: Optional[str] = None,
    ts: Optional[float] = None,
    axes: Optional[Sequence[Any]] = None,
    title: Optional[str] = None,
) -> Plot:
    """Three panels over time: output and reference, input with its bounds, sliding variable.
    See ``SimulationResult.plot``."""
    u_ = Units(units)
    y_label, u_label = _args.string("y_label", y_label), _args.string("u_label", u_label)
    label = None if label is None else _args.string("label", label)
    title = None if title is None else _args.string("title", title)
    if ts is not None and not _args.finite("ts", ts) > 0.0:
        raise _args.out_of_range("ts", "a finite sampling period > 0", ts)
    ts = res.ts if ts is None else float(ts)
    if axes is None:
        fig, axs = new_figure(3, 1, (8.0, 7.0), pyplot=True, sharex=True)
    else:
        axs = list(axes)
        if len(axs) != 3:
            raise ParameterError(
                f"axes must be 3 matplotlib Axes (output, input, sliding variable), got {len(axs)}",
                "axes",
                "3 matplotlib Axes",
                len(axs),
            )
        fig = axs[0].figure
    ax_y, ax_u, ax_s = axs
    t, t_label = time_axis(res.steps, ts)
    ky, ku = u_.scale("y"), u_.scale("u")
    fresh = not ax_y.lines  # reference and bounds once, when the axes are new
    if fresh:
        ax_y.plot(t, res.y_ref * ky, "k--", lw=1.2, label="reference y_d" if y_label == "output y" else "reference")
    ax_y.plot(t, res.y * ky, lw=1.4, label=label or y_label)
    ax_u.plot(t, res.u * ku, lw=1.0, label=label or u_label)
    ax_s.plot(t, res.s * ky, lw=1.0, label=label or "s")
    if fresh:
        lo, hi = res.u_min, res.u_max
        draw_bounds(ax_u, None if lo is None else lo * ku, None if hi is None else hi * ku, "input bounds")
        ax_s.axhline(0.0, color="k", lw=0.6)
    if res.diverged and res.diverged_at is not None:
        for ax in axs:
            ax.axvline(t[res.diverged_at], color=_DIVERGED_COLOR, lw=1.0, ls=":")
        ax_y.text(
            t[res.diverged_at],
            0.98,
            f" diverged: {res.diverged_reason}",
            transform=ax_y.get_xaxis_transform(),
            va="top",
            color=_DIVERGED_COLOR,
            fontsize=8,
        )
    ax_y.set_ylabel(u_.label(y_label, "y"))
    ax_u.set_ylabel(u_.label(u_label, "u"))
    ax_s.set_ylabel(u_.label("sliding variable s", "y"))
    ax_s.set_xlabel(t_label)
    for ax in axs:
        ax.grid(True, alpha=0.3)
    ax_y.legend(loc="best", fontsize=8)
    if ax_u.get_legend_handles_labels()[0] and (label is not None or res.u_min is not None or res.u_max is not None):
        ax_u.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return Plot(fig, axs)


# ------------------------------------------------------------------------------------------------
# many runs

#: Axis names of the per-run metrics, and which side's unit (and power) each is in.
METRIC_LABELS: dict[str, tuple[str, Optional[str], int]] = {
    "rms_error": ("RMS tracking error", "y", 1),
    "max_abs_error": ("max |y - y_d|", "y", 1),
    "max_abs_s": ("max |s|", "y", 1),
    "tv_u": ("total variation of u", "u", 1),
    "effort": ("effort, mean u²", "u", 2),
    "max_abs_u": ("max |u|", "u", 1),
    "max_abs_eta": ("max |η|", None, 1),
    "du_sign_changes": ("sign changes of Δu", None, 1),
    "rms_du": ("RMS of Δu", "u", 1),
    "hf_share": ("high-frequency share of u's energy", None, 1),
    "estimation_rms_y": ("RMS of y - y^ (estimation)", "y", 1),
    "estimation_rms_d": ("RMS of d - d^ (estimation)", "u", 1),
    "settling_time": ("settling time (units of ts)", None, 1),
    "overshoot": ("overshoot, fraction of the step", None, 1),
    "iae": ("IAE, ts sum |y - y_d|", "y", 1),
    "diverged_fraction": ("fraction of runs diverged", None, 1),
}


def _metric(name: Any, allowed: Sequence[str], what: str) -> str:
    if not isinstance(name, str) or name not in allowed:
        raise _args.out_of_range(what, f"one of {', '.join(allowed)}", name, allowed)
    return name


def _as_list(name: str, value: Union[str, Sequence[str]]) -> list[str]:
    """A name or a sequence of names as a list."""
    if isinstance(value, str):
        return [value]
    if not _args.is_collection(value):
        raise _args.wrong_type(name, "a metric name or a sequence of them", value)
    return list(value)


def plot_monte_carlo(
    mc: MonteCarloResult,
    metrics: Union[str, Sequence[str]] = ("rms_error", "max_abs_u"),
    against: Optional[str] = None,
    units: UnitsSpec = None,
    bins: int = 40,
    log: Optional[bool] = None,
) -> Plot:
    """One panel per metric: its histogram over the runs that did not diverge, or (``against``
    a drawn parameter) the metric of every run against that parameter, diverged runs marked
    along the top edge. See ``MonteCarloResult.plot``."""
    from . import _core

    names = [_metric(m, _core.METRIC_NAMES, "metrics") for m in _as_list("metrics", metrics)]
    if not names:
        raise _args.out_of_range("metrics", f"at least one of {', '.join(_core.METRIC_NAMES)}", metrics)
    if against is not None and _args.string("against", against) not in mc.params:
        drawn = ", ".join(mc.params) or "none: the study drew no parameters"
        raise _args.out_of_range("against", f"a drawn parameter ({drawn}) or None", against, mc.params)
    u_ = Units(units)
    diverged = np.asarray(mc.metrics["diverged"], dtype=bool)
    n_div = int(diverged.sum())
    fig, axs = new_figure(1, len(names), (4.2 * len(names) + 0.6, 3.6), pyplot=True)
    for ax, name in zip(axs, names):
        text, side, power = METRIC_LABELS[name]
        values = np.asarray(mc.metrics[name], dtype=np.float64) * u_.scale(side, power)
        ok = ~diverged & np.isfinite(values)
        use_log = auto_log(values[ok], log)
        factor, prefix = (1.0, "") if use_log else engineering_scale(values[ok])
        values = values * factor
        label = u_.label(text, side, power, prefix)
        if against is None:
            data = values[ok]
            if use_log:
                data = data[data > 0]
                edges = np.geomspace(data.min(), data.max(), bins + 1) if data.size else bins
                ax.set_xscale("log")
            else:
                edges = bins
            ax.hist(data, bins=edges, color="C0", alpha=0.85)
            ax.set_xlabel(label)
            ax.set_ylabel("runs")
        else:
            x = np.asarray(mc.params[against], dtype=np.float64)
            ax.plot(x[ok], values[ok], ".", ms=3, alpha=0.6, label="runs")
            if n_div:
                ax.plot(
                    x[diverged],
                    np.full(n_div, 0.97),
                    "x",
                    color=_DIVERGED_COLOR,
                    ms=5,
                    transform=ax.get_xaxis_transform(),
                    label=f"diverged ({n_div}, metrics NaN)",
                )
                ax.legend(loc="lower right", fontsize=8)
            if use_log:
                ax.set_yscale("log")
            ax.set_xlabel(f"{against} (drawn per run)")
            ax.set_ylabel(label)
        if not ok.any():  # an empty panel says why (settling_time: no run settled)
            ax.text(0.5, 0.5, "no run has a finite value", transform=ax.transAxes, ha="center", va="center")
        ax.grid(True, alpha=0.3)
    fig.suptitle(
        f"{mc.runs:,} runs, metrics over steps k ≥ {mc.transient}"
        + (f"; {n_div} diverged ({n_div / mc.runs:.1%})" + (", not in the histograms" if against is None else ""))
        * bool(n_div),
        fontsize=10,
    )
    return Plot(fig, axs)


# ------------------------------------------------------------------------------------------------
# grids


def _point_values(sw: SweepResult, key: str) -> list[Any]:
    return [p[key] for p in sw.points]


def _distinct(values: list[Any]) -> list[Any]:
    """The values without repeats, in first-seen order: through a set for hashable values
    (a list search for each was quadratic: 99 s for a 10^5-point sweep), a list for the rest."""
    out: list[Any] = []
    seen: set[Any] = set()
    for v in values:
        try:
            if v in seen:
                continue
            seen.add(v)
        except TypeError:  # unhashable (an uncertainty object): compared one by one
            if v in out:
                continue
        out.append(v)
    return out


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _edges(values: list[Any]) -> tuple[np.ndarray, bool]:
    """Cell edges of a heatmap axis: a numeric axis for evenly spaced numbers (cells centred on
    the values), else one equal cell per value (labelled with it), so cells stay readable."""
    if _numeric(values):
        c = np.asarray(values, dtype=np.float64)
        step = np.diff(c)
        if step.size and np.all(step > 0) and np.allclose(step, step[0], rtol=1e-6, atol=0.0):
            return np.concatenate([c - step[0] / 2, [c[-1] + step[0] / 2]]), True
    return np.arange(len(values) + 1) - 0.5, False


def sweep_metric(sw: SweepResult, name: str) -> np.ndarray:
    """Per grid point: the diverged fraction, or the mean of a metric over the runs that did not diverge."""
    key = "diverged_fraction" if name == "diverged_fraction" else f"mean_{name}"
    return np.array([res.summary()[key] for res in sw.results], dtype=np.float64)


def plot_sweep(
    sw: SweepResult,
    metrics: Union[str, Sequence[str]] = "diverged_fraction",
    x: Optional[str] = None,
    y: Optional[str] = None,
    where: Optional[Mapping[str, Any]] = None,
    units: UnitsSpec = None,
    log: Optional[bool] = None,
    annotate: Optional[bool] = None,
) -> Plot:
    """One panel per aggregate metric over the grid: a heatmap over two varying grid keys, a
    line over one. See ``SweepResult.plot``."""
    from . import _core

    allowed = ["diverged_fraction", *_core.METRIC_NAMES]
    names = [
        _metric(m.removeprefix("mean_") if isinstance(m, str) else m, allowed, "metrics")
        for m in _as_list("metrics", metrics)
    ]
    if not names:
        raise _args.out_of_range("metrics", f"at least one of {', '.join(allowed)}", metrics)
    keys = list(sw.points[0]) if sw.points else []
    selected = np.ones(len(sw.points), dtype=bool)
    for key, value in (where or {}).items():
        if key not in keys:
            raise _args.out_of_range("where", f"a dict of grid keys ({', '.join(keys)}) -> value", key)
        selected &= np.array([p[key] == value for p in sw.points])
        if not selected.any():
            raise ParameterError(
                f"where: no grid point has {key} = {value!r}", f"where[{key!r}]", "a grid value", value
            )
    varying = [k for k in keys if len(_distinct([p[k] for p, s in zip(sw.points, selected) if s])) > 1]
    axes_keys = [k for k in (x, y) if k is not None] or varying[:2]
    for k in axes_keys:
        if k not in varying:
            raise _args.out_of_range("x and y", f"grid keys with more than one value ({', '.join(varying)})", k)
    others = [k for k in varying if k not in axes_keys]
    if others or not axes_keys:
        raise ParameterError(
            "a sweep picture needs one or two varying grid keys; "
            + (
                f"fix {', '.join(others)} with where={{...}} or choose x and y" if others else "this grid has one point"
            ),
            "where",
            "values for every varying grid key but x and y",
        )
    u_ = Units(units)
    idx = np.flatnonzero(selected)
    fig, axs = new_figure(1, len(names), (5.2 * len(names) + 0.4, 4.4), pyplot=True)
    runs = sw.results[0].runs
    for ax, name in zip(axs, names):
        text, side, power = METRIC_LABELS[name]
        values = sweep_metric(sw, name)[idx] * u_.scale(side, power)
        what = text if name == "diverged_fraction" else f"mean {text} (runs not diverged)"
        fraction = name == "diverged_fraction"
        use_log = not fraction and auto_log(values, log, span=1e3 if len(axes_keys) == 1 else 1e2)
        factor, prefix = (1.0, "") if use_log or fraction else engineering_scale(values)
        values = values * factor
        label = u_.label(what, side, power, prefix)
        if len(axes_keys) == 1:
            key = axes_keys[0]
            _sweep_line(ax, [sw.points[i][key] for i in idx], values, sw.column_name(key), label, fraction, use_log)
        else:
            _sweep_heatmap(ax, sw, idx, axes_keys, values, label, fraction, use_log, annotate)
    fixed = [f"{sw.column_name(k)} = {format_grid_value(sw.points[idx[0]][k])}" for k in keys if k not in varying]
    fig.suptitle(f"{len(idx)} grid points × {runs} runs" + (f"; {', '.join(fixed)}" if fixed else ""), fontsize=10)
    return Plot(fig, axs)


def _sweep_line(ax: Any, xs: list[Any], values: np.ndarray, key: str, label: str, fraction: bool, log: bool) -> None:
    numeric = _numeric(xs)
    pos = np.asarray(xs, dtype=np.float64) if numeric else np.arange(len(xs), dtype=np.float64)
    ax.plot(pos, values, "o-", ms=4)
    if not numeric:
        ax.set_xticks(pos, [format_grid_value(v) for v in xs], rotation=30)
    if fraction:
        ax.set_ylim(-0.03, 1.03)
    elif log:
        ax.set_yscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)


def _sweep_heatmap(
    ax: Any,
    sw: SweepResult,
    idx: np.ndarray,
    keys: list[str],
    values: np.ndarray,
    label: str,
    fraction: bool,
    log: bool,
    annotate: Optional[bool],
) -> None:
    from matplotlib.colors import LogNorm, Normalize

    kx, ky = keys
    xs = _distinct([sw.points[i][kx] for i in idx])
    ys = _distinct([sw.points[i][ky] for i in idx])
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, v in zip(idx, values):
        grid[ys.index(sw.points[i][ky]), xs.index(sw.points[i][kx])] = v
    ex, num_x = _edges(xs)
    ey, num_y = _edges(ys)
    if fraction:
        norm, cmap = Normalize(0.0, 1.0), "Reds"
    elif log:
        positive = grid[np.isfinite(grid) & (grid > 0.0)]  # the others are drawn as no value
        if positive.size == 0:
            raise _args.out_of_range("log", f"False for {label} without a value > 0 (a log colour scale)", log)
        norm, cmap = LogNorm(positive.min(), positive.max()), "viridis"
    else:
        norm, cmap = None, "viridis"
    ax.set_facecolor("#9e9e9e")  # cells with NaN: every run there diverged
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(grid), norm=norm, cmap=cmap, shading="flat")
    ax.figure.colorbar(mesh, ax=ax, label=label)
    cx = np.asarray(xs, dtype=np.float64) if num_x else np.arange(len(xs), dtype=np.float64)
    cy = np.asarray(ys, dtype=np.float64) if num_y else np.arange(len(ys), dtype=np.float64)
    if not num_x:
        ax.set_xticks(cx, [format_grid_value(v) for v in xs], rotation=30)
    if not num_y:
        ax.set_yticks(cy, [format_grid_value(v) for v in ys])
    if annotate if annotate is not None else grid.size <= 64:
        for (r, c), v in np.ndenumerate(grid):
            text = "all\ndiverged" if not np.isfinite(v) else f"{v:.2f}" if fraction else f"{v:.2g}"
            shade = mesh.norm(v) if np.isfinite(v) else 0.0
            dark = np.isfinite(v) and (shade > 0.6 if cmap == "Reds" else shade < 0.5)
            ax.text(cx[c], cy[r], text, ha="center", va="center", fontsize=7, color="w" if dark else "k")
    if np.isnan(grid).any():
        ax.set_title("gray: every run diverged", fontsize=8)
    if {kx, ky} == {"gamma", "sigma"} and num_x and num_y:
        _predicted_boundary(ax, gamma_on_x=kx == "gamma")
    ax.set_xlabel(sw.column_name(kx))
    ax.set_ylabel(sw.column_name(ky))


def _predicted_boundary(ax: Any, gamma_on_x: bool) -> None:
    """The boundary ``gamma (1 + sigma) = 1`` of the stable region the analysis predicts
    (docs/theory.md, Section 4) over a gamma x sigma heatmap, with its legend entry."""
    import matplotlib.patheffects as pe

    from .analysis import stability_boundary

    limits = ax.get_xlim(), ax.get_ylim()
    sigma = np.linspace(0.0, 1.0, 201)[:-1]
    gamma = stability_boundary(sigma)
    x, y = (gamma, sigma) if gamma_on_x else (sigma, gamma)
    ax.plot(
        x,
        y,
        "--",
        color="k",
        lw=1.6,
        path_effects=[pe.withStroke(linewidth=3.2, foreground="w")],
        label="predicted boundary γ(1 + σ) = 1\n(one-step law, exact model)",
    )
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.legend(loc="lower left", fontsize=7, framealpha=0.85)


def caption(fig: Any, items: Sequence[str], width: int = 150, lead: str = "") -> None:
    """Writes ``lead`` and ``items`` as the figure's footnote, wrapped between items."""
    fig.supxlabel(
        wrap_items([lead + items[0], *items[1:]], width), fontsize=8, x=0.01, ha="left", multialignment="left"
    )


# ------------------------------------------------------------------------------------------------
# tuning


def plot_tuning(result: Any, references: Mapping[str, Sequence[float]]) -> Plot:
    """The objective of every completed trial by trial number, the running best of the feasible
    ones drawn over it; for two objectives a second panel with the trials in the objectives'
    plane, the Pareto front joined. ``references``: name -> objective values, marked in both
    panels. See ``TuneResult.plot``."""
    objectives = result.objectives
    two = len(objectives) == 2
    fig, axs = new_figure(1, 2 if two else 1, (10.0 if two else 6.0, 4.0), pyplot=True)
    done = [t for t in result.study.trials if t.state.name == "COMPLETE"]
    feasible = [t for t in done if t.user_attrs["feasible"]]
    ax = axs[0]
    xs = [t.number for t in done]
    first = [t.values[0] for t in done]
    ax.plot(xs, first, ".", color="0.6", label="trial")
    ax.plot(
        [t.number for t in feasible], [t.values[0] for t in feasible], "o", mfc="none", color="C0", label="feasible"
    )
    best, line = math.inf, []
    for t in feasible:
        best = min(best, t.values[0])
        line.append((t.number, best))
    if line:
        ax.step(*zip(*line), where="post", color="C0", label="best so far")
    for i, (name, values) in enumerate(references.items()):
        ax.axhline(values[0], color=f"C{i + 1}", ls="--", lw=1, label=name)
    ax.set(xlabel="trial", ylabel=objectives[0], title=f"{len(done)} trials run, {len(feasible)} feasible")
    if auto_log(np.array(first, dtype=float), None):
        ax.set_yscale("log")
    ax.legend(fontsize=7)
    if two:
        ax = axs[1]
        ax.plot([t.values[0] for t in done], [t.values[1] for t in done], ".", color="0.6", label="trial")
        front = result.pareto
        ax.plot(
            [p[objectives[0]] for p in front], [p[objectives[1]] for p in front], "o-", color="C0", label="Pareto front"
        )
        for i, (name, values) in enumerate(references.items()):
            ax.plot(values[0], values[1], "*", ms=12, color=f"C{i + 1}", label=name)
        ax.set(xlabel=objectives[0], ylabel=objectives[1])
        marks = list(references.values())
        for k, set_scale in enumerate((ax.set_xscale, ax.set_yscale)):
            # the trials and the marks: a front over decades (chattering) reads on log axes
            if auto_log(np.array([t.values[k] for t in done] + [m[k] for m in marks], dtype=float), None):
                set_scale("log")
        ax.legend(fontsize=7)
    for ax in axs:
        ax.grid(True, alpha=0.3)
    return Plot(fig, axs)
