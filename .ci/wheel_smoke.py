"""What a wheel must compute: a few numbers from each layer (simulate, a Monte Carlo study on
two threads, the step API, a StateSpace plant's derived model, the EKF), printed as JSON with
every float in hex. `.ci/abi3_wheel` runs it in the source build and in a fresh venv holding
only the abi3 wheel: the outputs must be equal, bit for bit."""

import json

import smpc_rs as sr
from smpc_rs.estimation import EKF

ship = sr.models.ShipCourse()
ctrl = sr.SMPC(lam=[-0.98], gamma=0.2, sigma=0.5)
run = sr.simulate(ship, ctrl, 400, 0.02)
study = sr.monte_carlo(ship, ctrl, 200, 64, reference=0.17, uncertainty={"K": 0.2, "T": 0.2}, threads=2, seed=7)
law = ctrl.bind(ship)
steps = [law.step((0.001 * k, 0.0011 * k), reference=0.002) for k in range(5)]
ode = sr.models.StateSpace(("psi", "r"), "psi", rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"), ts=0.1,
                           params=dict(T=114.64, K=0.063, alpha=30.0), method="rk4")  # fmt: skip
ode_run = sr.simulate(ode, ctrl, 100, 0.1, x0=[0.0, 0.0])
ekf = EKF(ship, 1e-8, 1e-6)
ekf.step(0.01)
ekf.step(0.012, 0.1)
print(
    json.dumps(
        {
            "version": sr.__version__,
            "simulate": [float(v).hex() for v in run.u[::40]],
            "monte_carlo": [float(v).hex() for v in study.metrics["rms_error"][::8]],
            "step": [float(v).hex() for v in steps],
            "statespace": [str(ode.normal_form()), float(ode_run.y[-1]).hex()],
            "ekf": [float(v).hex() for v in ekf.state],
        },
        indent=1,
    )
)
