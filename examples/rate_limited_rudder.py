"""A real rudder: the one-step law against the horizon law under a rate limit

Scenario S2: the paper's ship at `ts = 1 s` turns 0.2 rad with its rudder limited to
±35° and ±2.32°/s. The paper's one-step law, clipped to the limits, learns of the rate
limit only when it meets it; the horizon law `SMPC(horizon=25)` plans 25 inputs under the
limits and starts the counter-rudder in time.
"""

import math

import matplotlib.pyplot as plt
import numpy as np

import smpc_rs as sr

ship = sr.models.ShipCourse(ts=1.0)
limits = dict(u_min=-math.radians(35), u_max=math.radians(35), du_max=math.radians(2.32))
laws = {
    "one-step law (13), clipped": sr.SMPC(lam=[-0.95], gamma=-0.9, sigma=0.0, **limits),
    "horizon law, N = 25": sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, horizon=25, **limits),
}
fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
for name, law in laws.items():
    res = sr.simulate(ship, law, 300, reference=0.2, x0=[0.0, 0.0], disturbance=0.05)
    settle = res.settling_step(0.01)
    rate = np.degrees(np.max(np.abs(np.diff(res.u))))
    print(f"{name}: |e| < 0.01 rad from t = {settle} s, max rate {rate:.2f} deg/s")
    t = np.arange(res.steps) * res.ts
    top.plot(t, res.y, label=name)
    bottom.plot(t, np.degrees(res.u), label=name)
top.axhline(0.2, color="k", ls=":", lw=0.8, label="new course")
top.set_ylabel("course ψ (rad)")
top.legend()
for stop in (-35, 35):
    bottom.axhline(stop, color="r", ls="--", lw=0.8, label="rudder stops ±35°" if stop > 0 else None)
bottom.legend(fontsize=8)
bottom.set_ylabel("rudder δ (deg)")
bottom.set_xlabel("time (s)")
fig.tight_layout()
fig.savefig("rate_limited_rudder.png", dpi=110)
