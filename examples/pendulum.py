"""Your model as you write it: a pendulum integrated by RK4

`sr.models.StateSpace` takes `dx/dt` with named states, derives the relative degree and
the normal form (SymPy), integrates the true plant in your coordinates (four RK4 steps per
sample) and runs the law on `xi(x)`. A torque-limited pendulum swings to 30°.
"""

import numpy as np

import smpc_rs as sr

pendulum = sr.models.StateSpace(
    states=("th", "om"),
    output="th",
    rhs=("om", "(u - m*g0*l*sin(th) - c*om)/(m*l^2)"),
    ts=0.02,
    params={"m": 0.5, "l": 0.4, "g0": 9.81, "c": 0.05},
)
print(pendulum.normal_form())
ctrl = sr.SMPC(lam=sr.surface_from_poles([np.exp(-0.02 / 0.3)]), gamma=0.0, sigma=0.5, u_min=-3.0, u_max=3.0)
res = sr.simulate(pendulum, ctrl, 250, reference=np.radians(30.0), x0=[0.0, 0.0])
print(f"angle {np.degrees(res.state[-1, 0]):.2f} deg, torque {res.u[-1]:.3f} N m at t = 5 s")
fig, axes = res.plot(
    units={"y": "deg", "u": ("N m", "label")}, y_label="angle θ", u_label="torque", title="pendulum to 30°"
)
fig.savefig("pendulum.png", dpi=110)
