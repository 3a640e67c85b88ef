"""Chattering: SMPC against reaching-law sliding-mode control

Remark 2 says SMPC's input does not chatter. In the steady state of Example 1 (constant
disturbance `d = 0.05`, the second half of a 300 s run) the paper's law is smooth, Gao's
reaching law with `sgn` switches at almost every sample, and a boundary layer makes the
reaching law as smooth as SMPC. The settings are those of `smpc-rs compare`; the figure
shows the rudder over the last 10 s of each run: the two SMPC laws and the boundary layer
draw one line (dashed and dotted on top of each other), the reaching law zigzags.
"""

import matplotlib.pyplot as plt
import numpy as np

import smpc_rs as sr
from smpc_rs.apps.compare import STEPS, TS, compare_setup
from smpc_rs.apps.example import X0, reference_course

ship = sr.models.ShipCourse(ts=TS)
fig, ax = plt.subplots(figsize=(7, 3.5))
styles = {"ReachingLawSMC": dict(lw=1.0, zorder=1), "BoundaryLayerSMC": dict(ls=":", lw=2.5, zorder=3)}
for name, ctrl in compare_setup().controllers.items():
    res = sr.simulate(ship, ctrl, STEPS, reference_course(STEPS, TS), X0, disturbance=0.05)
    m = res.metrics()  # over the second half of the run
    print(f"{name}: {m['du_sign_changes']:.0f} sign changes of du, tv_u {m['tv_u']:.3g}")
    t = np.arange(STEPS) * TS
    ax.plot(t[-100:], res.u[-100:], label=name, **styles.get(name, dict(ls="--", lw=2.0, zorder=2)))
ax.set_xlabel("time (s)")
ax.set_ylabel("rudder δ (rad)")
ax.legend(fontsize=8, loc="lower right", ncol=2)
fig.tight_layout()
fig.savefig("chattering.png", dpi=110)
