"""A 10° course change under a ±35° rudder

The paper's ship (eq. (26), sampled at 10 Hz) at rest on course 0 turns to 10° against a
steady wind worth 2° of rudder: the rudder sits at its stop for about 20 s, counter-rudders,
and the course approaches 10° without overshoot on the sliding surface's 20 s time constant.
The README's quick start, drawn by `SimulationResult.plot` in degrees.
"""

import numpy as np

import smpc_rs as sr

ship = sr.models.ShipCourse(ts=0.1)
rudder = np.radians(35.0)
ctrl = sr.SMPC(
    lam=sr.surface_from_poles([np.exp(-0.1 / 20.0)]),  # a 20 s error time constant on s = 0
    gamma=0.0,
    sigma=0.5,
    u_min=-rudder,
    u_max=rudder,
)
res = sr.simulate(
    ship,
    ctrl,
    steps=2000,
    reference=np.radians(10.0),
    x0=ship.xi_from_heading(psi=0.0, yaw_rate=0.0),
    disturbance=np.radians(2.0),
)
print(f"within 0.5 deg of 10 deg from t = {res.settling_step(band=np.radians(0.5)) * res.ts:.1f} s on")
print(
    f"rudder at a stop for {np.sum(np.abs(res.u) == rudder) * res.ts:.1f} s, {np.degrees(res.u[-1]):.2f} deg at the end"
)
fig, axes = res.plot(units="deg", y_label="course ψ", u_label="rudder δ", title="10° course change, ±35° rudder")
fig.savefig("course_change.png", dpi=110)
