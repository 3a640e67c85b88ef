"""The law in your own loop (step API)

`controller.bind(model)` returns the law for a loop you write: here the plant is an Euler
step of the continuous Nomoto model `T r' + r + alpha r^3 = K delta`, integrated by the
script, and the law is asked for the rudder once per 0.1 s sample. The course change of the
quick start without the wind.
"""

import matplotlib.pyplot as plt
import numpy as np

import smpc_rs as sr

ts, T, K, alpha = 0.1, 114.64, 0.063, 30.0
ship = sr.models.ShipCourse(ts=ts, T=T, K=K, alpha=alpha)  # the controller's model
rudder = np.deg2rad(35.0)
law = sr.SMPC(lam=sr.surface_from_poles([np.exp(-ts / 20.0)]), gamma=0.0, sigma=0.5, u_min=-rudder, u_max=rudder).bind(
    ship
)

psi, r = 0.0, 0.0
log = []
for k in range(3000):
    delta = law.step(ship.xi_from_heading(psi, r), reference=np.deg2rad(10.0))
    psi, r = psi + ts * r, r + ts * (K * delta - r - alpha * r**3) / T  # your plant
    log.append((k * ts, np.rad2deg(psi), np.rad2deg(delta)))
t, course, rudder_deg = np.array(log).T
print(f"{law.k} steps; peak course {course.max():.2f} deg, max rudder {np.abs(rudder_deg).max():.1f} deg")

fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
top.plot(t, course, label="course")
top.axhline(10.0, color="k", ls=":", label="target")
top.set_ylabel("course (deg)")
top.legend()
bottom.plot(t, rudder_deg, label="rudder")
for limit in (-35.0, 35.0):
    bottom.axhline(limit, color="r", ls="--", lw=0.8, label="rudder stops" if limit > 0 else None)
bottom.legend()
bottom.set_ylabel("rudder (deg)")
bottom.set_xlabel("time (s)")
fig.tight_layout()
fig.savefig("own_loop.png", dpi=110)
