"""A digest of what every law computes on every plant kind (one-step, rate, horizon and
offset-free SMPC, the reaching laws, an EKF in the loop; simulate, monte_carlo on two
threads, BatchLaw steps), one line per case and one for all: the same lines from two
builds mean that no result moved, bit for bit.

    PYTHONPATH=<package dir of build A> python benchmarks/bits.py > a.txt
    PYTHONPATH=<package dir of build B> python benchmarks/bits.py > b.txt
    diff a.txt b.txt
"""

import hashlib

import numpy as np

import smpc_rs as sr
from smpc_rs.estimation import EKF

h = hashlib.sha256()


def add(name, *arrays):
    """Prints the case's digest and adds its bytes to the digest of all."""
    data = b"".join(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes() for a in arrays)
    h.update(data)
    print(f"{name:40s} {hashlib.sha256(data).hexdigest()[:16]}")


ship = sr.models.ShipCourse(ts=1.0)


def ode(method):
    """The ship's ODE (25) as a StateSpace plant."""
    rhs = ("r", "(K*(u - d) - r - alpha*r^3)/T")
    return sr.models.StateSpace(
        ("psi", "r"), "psi", rhs=rhs, ts=1.0, params=dict(T=114.64, K=0.063, alpha=30.0), method=method
    )


plants = {
    "ship": ship,
    "ode-euler": ode("euler"),
    "ode-rk4": ode("rk4"),
    "arm": sr.models.Manipulator(),
    "bench": sr.models.InternalBenchmark(),
    "nmp": sr.models.NonMinimumPhase(),
}
laws = {
    "paper": dict(lam=[-0.9], gamma=0.3, sigma=0.4, u_min=-0.6, u_max=0.6),
    "weight": dict(lam=[-0.9], weight=1e-5),
    "rate": dict(lam=[-0.9], u_min=-0.6, u_max=0.6, du_max=0.04),
    "rateweight": dict(lam=[-0.9], rate_weight=1e-4),
    "horizon": dict(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6, du_max=0.04, horizon=10),
    "integral": dict(lam=[-0.9], u_min=-0.6, u_max=0.6, integral_gain=0.05),
    "hz-integral": dict(lam=[-0.9], u_min=-0.6, u_max=0.6, du_max=0.04, horizon=5, integral_gain=0.05),
}
for pn, p in plants.items():
    x0 = [0.0] * (p.n if isinstance(p, sr.models.StateSpace) else p.r)
    for ln, kw in laws.items():
        if pn in ("arm", "bench", "nmp") and ln.startswith("hz"):
            continue
        c = sr.SMPC(**kw)
        try:
            res = sr.simulate(p, c, steps=300, reference=0.2, disturbance=0.01, x0=x0)
            add(f"simulate {pn} {ln}", res.u, res.y, res.s)
        except sr.SmpcError as e:
            print(f"simulate {pn} {ln}: {type(e).__name__}")
for ln, kw in laws.items():
    mc = sr.monte_carlo(
        ship,
        sr.SMPC(**kw),
        steps=200,
        runs=40,
        reference=0.2,
        disturbance=sr.disturbance.Gaussian(mean=0.01, std=0.005),
        uncertainty={"T": 0.1, "K": 0.1},
        seed=5,
        threads=2,
        record=[0, 17, 39],
    )
    add(
        f"monte_carlo ship {ln}",
        *[np.asarray(v) for v in mc.metrics.values()],
        *[t.u for t in mc.trajectories.values()],
    )
rl = sr.ReachingLawSMC(lam=[-0.9], q=0.5, eps=0.01, ts=1.0, u_min=-0.6, u_max=0.6)
bl = sr.BoundaryLayerSMC(lam=[-0.9], q=0.5, eps=0.01, ts=1.0, phi=0.05)
for name, c in (("reaching", rl), ("boundary", bl)):
    res = sr.simulate(ship, c, steps=300, reference=0.2, x0=[0.0, 0.0])
    add(f"simulate ship {name}", res.u, res.y)
for ln in ("paper", "rate", "horizon"):
    law = sr.SMPC(**laws[ln]).bind(ship, batch=5)
    xi = np.linspace(-0.1, 0.1, 10).reshape(5, 2)
    us = [law.step(xi * (1 + 0.1 * k), reference=0.1) for k in range(20)]
    add(f"BatchLaw {ln}", *us)
ekf = EKF(ship, np.diag([1e-10, 1e-8, 1e-8]), np.radians(0.05) ** 2, x0=[0.0, 0.0], p0=np.diag([1e-4, 1e-4, 1e-2]))
res = sr.simulate(
    ship,
    sr.SMPC(lam=[-0.95], gamma=0.0, u_min=-0.6, u_max=0.6),
    steps=300,
    reference=0.2,
    disturbance=0.01,
    x0=[0.0, 0.0],
    estimator=ekf,
    measurement_noise=np.radians(0.05),
    seed=3,
)
add("simulate ship ekf", res.u, res.y)
print("ALL", h.hexdigest())
