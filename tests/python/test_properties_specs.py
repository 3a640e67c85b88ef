"""Property suites of the study specs: ``smpc_rs.disturbance`` processes and
``smpc_rs.uncertainty`` distributions, built from generated (valid or hostile) arguments and
run in ``monte_carlo``: the recorded disturbance is what the process defines, the drawn
parameters are what the distribution allows; hostile ones keep the contract."""

from __future__ import annotations

import math

import numpy as np
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    check_trajectory,
    hostile_array,
    hostile_number,
    in_layout,
    number_as,
    outcome,
    pick,
    property_test,
    seeds,
)

import smpc_rs as sr

D = sr.disturbance
U = sr.uncertainty
SHIP = sr.models.ShipCourse()
IB = sr.models.InternalBenchmark()  # r = 2, eta_dim = 2: every channel kind
CTRL = sr.SMPC(lam=[-0.5])

#: Each process's arguments: (name, a valid value from the generator).
FIELDS = {
    "Constant": lambda rng: {"value": gen.uniform(rng, -1, 1)},
    "Gaussian": lambda rng: {"mean": gen.uniform(rng, -1, 1), "std": gen.uniform(rng, 0, 0.5)},
    "Uniform": lambda rng: dict(zip(("low", "high"), sorted([gen.uniform(rng, -1, 1), gen.uniform(rng, -1, 1)]))),
    "Sine": lambda rng: {
        "amplitude": gen.uniform(rng, -1, 1),
        "period": gen.uniform(rng, 2, 100),
        "phase": pick(rng, [None, gen.uniform(rng, -7, 7)]),
    },
    "RandomWalk": lambda rng: {
        "step_std": gen.uniform(rng, 0, 0.2),
        "bound": pick(rng, [math.inf, gen.uniform(rng, 0.01, 2)]),
    },
    "Sequence": lambda rng: {"values": gen.samples(rng, 40, -1, 1)},
}
CHANNELS = ["matched", ("x", 1), ("eta", 1), ("eta", 2)]


def process_case(rng, hostile: bool):
    """A process's class, its arguments (as user-typed numbers), and the argument names
    made hostile."""
    kind = pick(rng, sorted(FIELDS))
    args = FIELDS[kind](rng)
    given_ = {
        k: (in_layout(rng, v) if k == "values" else (v if v is None else number_as(rng, v))) for k, v in args.items()
    }
    bad = set()
    if hostile:
        for name in rng.choice(sorted(args) + ["channel"], size=int(rng.integers(1, 3)), replace=False):
            name = str(name)
            bad.add(name)
            if name == "channel":
                given_[name] = pick(rng, [*NOT_NUMBERS, "Matched", ("x", 0), ("x", 1.5), ("y", 1), ("x", True), ("x", 2), ("eta", 3), ("x",), ["x", 1]])  # fmt: skip
            elif name == "values":
                given_[name] = hostile_array(rng, 40)
            else:
                given_[name] = pick(rng, [hostile_number(rng), -1.0, 0.0, -0.0, 5e-324, 1e308, -1e308])
    else:
        given_["channel"] = pick(rng, CHANNELS)
    return kind, given_, bad


def overflows(kind: str, args: dict, steps: int) -> bool:
    """Parameters whose draws can leave the floats: a Gaussian or a random walk whose steps
    reach 1e307 (a draw of several standard deviations overflows; the run is then flagged
    as diverged). Their draws are not compared with the process's law. Periods whose
    phase overflows and uniform spans beyond the floats are refused when the process is
    built."""

    def v(name, default=0.0):
        x = args.get(name, default)
        try:
            return abs(float(x)) if x is not None else 0.0
        except (TypeError, ValueError, OverflowError):
            return 0.0

    with np.errstate(all="ignore"):
        if kind == "Gaussian":
            return v("mean") + 40 * v("std") > 1e307
        if kind == "RandomWalk":
            return 40 * v("step_std") * steps > 1e307
    return False


def d_of(mc) -> np.ndarray:
    return np.stack([mc.trajectories[i].d for i in sorted(mc.trajectories)])


def check_process(kind: str, args: dict, d: np.ndarray) -> None:
    """The recorded ``d`` (runs x steps) is the process (matched channel)."""
    steps = d.shape[1]
    a = {k: (float(v) if k not in ("values", "channel") and v is not None else v) for k, v in args.items()}
    k = np.arange(steps)
    if kind == "Constant":
        assert np.all(d == a["value"])
    elif kind == "Sequence":
        assert np.all(d == np.asarray(args["values"], dtype=float)[:steps])
    elif kind == "Uniform":
        assert np.all((d >= a["low"]) & (d <= a["high"])), (d, a)
    elif kind == "Gaussian":
        assert np.all(np.isfinite(d)) and (a["std"] > 0 or np.all(d == a["mean"]))
    elif kind == "RandomWalk":
        assert np.all(d[:, 0] == 0) and np.all(np.abs(d) <= a["bound"])
        if a["step_std"] == 0:
            assert np.all(d == 0)
    elif kind == "Sine":
        angle = 2 * np.pi * k / a["period"]
        if a["phase"] is not None:
            np.testing.assert_allclose(
                d, np.broadcast_to(a["amplitude"] * np.sin(angle + a["phase"]), d.shape), rtol=1e-9, atol=1e-12
            )
        else:
            # each run's phase in [0, 2 pi): d(k) = A sin(angle + phase) for one phase per run
            assert np.all(np.abs(d) <= abs(a["amplitude"]) * (1 + 1e-12))
            if abs(a["amplitude"]) > 1e-3 and steps >= 3:
                basis = np.stack([np.sin(angle), np.cos(angle)], axis=1) * a["amplitude"]
                for row in d:
                    (c, s), *_ = np.linalg.lstsq(basis, row, rcond=None)
                    assert abs(math.hypot(c, s) - 1) < 1e-6, (c, s)
                    np.testing.assert_allclose(basis @ [c, s], row, atol=1e-9)


@property_test("disturbance", 1300, seeds())
def test_disturbances_are_what_they_define(rng):
    kind, args, _ = process_case(rng, hostile=False)
    process = getattr(D, kind)(**args)
    steps, runs = int(rng.integers(1, 30)), int(rng.integers(1, 4))
    plant = IB if args["channel"] != "matched" else pick(rng, [SHIP, IB])
    if rng.random() < 0.3:
        kind2, args2, _ = process_case(rng, hostile=False)
        args2["channel"] = "matched"
        total = process + getattr(D, kind2)(**args2)
    else:
        total = process
    mc = sr.monte_carlo(plant, CTRL, steps, runs, disturbance=total, seed=int(rng.integers(2**63)), threads=1, record=range(runs))  # fmt: skip
    for tr in mc.trajectories.values():
        check_trajectory(tr, steps, plant.r, plant.eta_dim)
    if total is process and args["channel"] == "matched" and not overflows(kind, args, steps):
        check_process(kind, args, d_of(mc))
    # the same process again gives the same draws (a pure function of seed and run)
    again = sr.monte_carlo(plant, CTRL, steps, runs, disturbance=total, seed=mc.seed, threads=1, record=range(runs))
    np.testing.assert_array_equal(d_of(again), d_of(mc))


@property_test("disturbance", 900, seeds())
def test_disturbances_with_hostile_arguments_keep_the_contract(rng):
    kind, args, bad = process_case(rng, hostile=True)
    names = {f"{kind}.{b}" for b in bad} | bad | {kind, "disturbance", "channel", "Sequence.values"}
    process = outcome(lambda: getattr(D, kind)(**args), names)
    if isinstance(process, Rejected):
        return
    steps = int(rng.integers(1, 20))
    plant = pick(rng, [SHIP, IB])
    if rng.random() < 0.3:
        process = outcome(lambda: D.Sum([process, pick(rng, [D.Constant(0.1), 0.5, None, "x"])]), {"Sum.parts"})
        if isinstance(process, Rejected):
            return
    mc = outcome(
        lambda: sr.monte_carlo(plant, CTRL, steps, 2, disturbance=process, threads=1, record=[0, 1]),
        names | {"Sum.parts"},
    )
    if isinstance(mc, Rejected):
        return
    for tr in mc.trajectories.values():
        if overflows(kind, args, steps):
            continue
        check_trajectory(tr, steps, plant.r, plant.eta_dim)


# ---------------------------------------------------------------------------------------
# uncertainty


def distribution(rng, p: float):
    """A distribution of a parameter with nominal value ``p`` and how to check a draw."""
    kind = pick(rng, ["float", "Uniform", "Normal", "Choice"])
    if kind == "Choice":
        values = sorted({p * (1 + gen.uniform(rng, -0.3, 0.3)) for _ in range(int(rng.integers(1, 4)))})
        return U.Choice([number_as(rng, v) for v in values]), lambda x: x in values
    level = gen.uniform(rng, 0.0, 0.5)
    if kind == "Normal":
        return U.Normal(number_as(rng, level)), lambda x: math.isfinite(x) and (level > 0 or x == p)
    dist = number_as(rng, level) if kind == "float" else U.Uniform(number_as(rng, level))
    return dist, lambda x: abs(x - p) <= abs(p) * level * (1 + 1e-12)


PLANTS = [SHIP, IB, sr.models.Manipulator(), sr.models.NonMinimumPhase()]


@property_test("uncertainty", 1300, seeds())
def test_drawn_parameters_follow_their_distributions(rng):
    plant = pick(rng, PLANTS)
    names = [str(n) for n in rng.choice(sorted(plant.params), size=int(rng.integers(1, 3)), replace=False)]
    spec, checks = {}, {}
    for name in names:
        spec[name], checks[name] = distribution(rng, plant.params[name])
    runs = int(rng.integers(1, 8))
    mc = sr.monte_carlo(plant, CTRL, 4, runs, uncertainty=spec, seed=int(rng.integers(2**63)), threads=1)
    for name, values in mc.params.items():
        if name in checks:
            assert all(checks[name](float(x)) for x in values), (name, values)
        else:
            assert np.all(values == plant.params[name]), name
    # a run's draws depend on (seed, run) only: the second half of the runs alone draws the same
    if runs > 1:
        tail = sr.monte_carlo(plant, CTRL, 4, runs - 1, uncertainty=spec, seed=mc.seed, first_run=1, threads=1)
        for name in mc.params:
            np.testing.assert_array_equal(tail.params[name], mc.params[name][1:])


@property_test("uncertainty", 900, seeds())
def test_uncertainty_with_hostile_arguments_keeps_the_contract(rng):
    plant = pick(rng, PLANTS)
    name = pick(rng, sorted(plant.params))
    kind = pick(rng, ["Uniform", "Normal", "Choice", "level", "key"])
    choices = [[], [math.nan], [math.inf], ["1"], [True], "12", 5, None, [10**400], hostile_array(rng, 3)]
    choices.append([plant.params[name] * -1])
    levels = [hostile_number(rng), -0.1, 1.0, 10.0, 1e308]

    def make():
        if kind == "Choice":
            return U.Choice(pick(rng, choices))
        if kind in ("Uniform", "Normal"):
            return getattr(U, kind)(pick(rng, levels))
        return pick(rng, levels[:4]) if kind == "level" else 0.1

    names = {"uncertainty", name, "Uniform", "Normal", "Choice", "level", f'uncertainty["{name}"]'}
    dist = outcome(make, names)
    if isinstance(dist, Rejected):
        return
    key = pick(rng, ["nope", 1, "", name.upper() + "_"]) if kind == "key" else name
    mc = outcome(lambda: sr.monte_carlo(plant, CTRL, 4, 3, uncertainty={key: dist}, threads=1), names | {str(key)})
    if not isinstance(mc, Rejected):
        assert set(mc.metrics["diverged_reason"][mc.metrics["diverged"]]) <= set(sr._core.DIVERGENCE_REASONS)
