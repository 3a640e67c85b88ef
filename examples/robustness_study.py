"""A robustness study: which gamma and sigma survive ±20 % uncertainty

SMPC on the paper's ship (Example 1: unbounded rudder, `psi_d = 0.1 sin(2 pi t / 300 s)`,
`d = 0.05 + 0.01 n(k)`) over a `gamma x sigma` grid, 500 runs per grid point with `K`
and `T` drawn within ±20 % (the controller keeps the nominal model), 2000 steps each. The
paper's range `0 < gamma < 1` loses runs, the more the larger `gamma` and `sigma`;
`gamma <= 0` keeps every run. The heatmaps are `SweepResult.plot` of the aggregate.
"""

import time

import numpy as np

import smpc_rs as sr

ship = sr.models.ShipCourse(ts=0.1)
steps = 2000
k = np.arange(steps + ship.r)
yd = 0.1 * np.sin(2 * np.pi * k * 0.1 / 300)  # a 300 s course oscillation

start = time.perf_counter()
sw = sr.sweep(
    ship,
    sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5),
    grid={"gamma": [-0.9, -0.5, 0.0, 0.3, 0.5, 0.6, 0.7, 0.9], "sigma": [0.0, 0.25, 0.5, 0.75, 0.95]},
    runs=500,
    steps=steps,
    reference=yd,
    x0=[-0.05, 0.0],
    disturbance=sr.disturbance.Gaussian(mean=0.05, std=0.01),
    uncertainty={"K": 0.2, "T": 0.2},
    seed=0,
)
elapsed = time.perf_counter() - start
runs = len(sw.points) * 500
print(
    f"{len(sw.points)} grid points x 500 runs x {steps} steps = {runs * steps:.3g} closed-loop steps in {elapsed:.2f} s"
)

agg = sw.aggregate()
print("\nFraction of runs that diverged (rows: gamma, columns: sigma)")
print(agg.pivot(index="gamma", columns="sigma", values="diverged_fraction").to_string(float_format="%.3f"))
print("\nMean RMS tracking error [rad] of the runs that did not diverge, second half of the run")
print(agg.pivot(index="gamma", columns="sigma", values="mean_rms_error").to_string(float_format="%.2e"))
print("\nPer-run table (first rows)")
cols = ["point", "gamma", "sigma", "run", "param_K", "param_T", "rms_error", "tv_u", "diverged"]
print(sw.to_pandas()[cols].head(4).to_string(index=False))
fig, axes = sw.plot(["diverged_fraction", "rms_error"])
fig.savefig("robustness_study.png", dpi=110)
