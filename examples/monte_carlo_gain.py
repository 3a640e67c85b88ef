"""Monte Carlo: 10,000 ships with uncertain gain and time constant

The paper's law (with `gamma = -0.5`) on 10,000 ships whose `K` and `T` are drawn
uniformly within ±20 % of the model's, under a Gaussian disturbance: each run's RMS
tracking error and the rudder's total variation (the chattering index) over the second
half of the run, against the drawn `K`. 20 million closed-loop steps.
"""

import numpy as np

import smpc_rs as sr

ship = sr.models.ShipCourse(ts=0.1)
k = np.arange(2000 + ship.r)
mc = sr.monte_carlo(
    ship,
    sr.SMPC(lam=[-0.5], gamma=-0.5, sigma=0.5),
    steps=2000,
    runs=10_000,
    reference=0.1 * np.sin(2 * np.pi * k * 0.1 / 300),
    x0=[-0.05, 0.0],
    disturbance=sr.disturbance.Gaussian(mean=0.05, std=0.01),
    uncertainty={"K": 0.2, "T": 0.2},
    seed=0,
)
print(mc)
fig, axes = mc.plot(["rms_error", "tv_u"], against="K", units="rad")
fig.savefig("monte_carlo.png", dpi=110)
