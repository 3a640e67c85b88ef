"""An independent plain-Python implementation of the paper's eqs. (1), (3)-(13) and of
the built-in plants as the foundation issue specifies them, written the obvious way.
The test suite checks the Rust core against it."""

from __future__ import annotations

import math

import numpy as np


class OraclePlant:
    """Normal form (1) from plain functions."""

    def __init__(self, r, eta_dim, f, g, p, dgain):
        self.r, self.eta_dim, self.f, self.g, self.p, self.dgain = r, eta_dim, f, g, p, dgain


def ship(ts=0.1, T=114.64, K=0.063, alpha=30.0):
    def f(x, eta):
        return (ts / T - 1) * x[0] + (2 - ts / T) * x[1] - alpha / (T * ts) * (x[1] - x[0]) ** 3

    return OraclePlant(2, 0, f, lambda x, eta: ts**2 * K / T, lambda x, eta: [], -(ts**2) * K / T)


def manipulator(ts=0.01, m=1.0, l=1.0, b=0.5, grav=9.81):
    J = m * l**2

    def f(x, eta):
        return 2 * x[1] - x[0] - (b * ts / J) * (x[1] - x[0]) - (ts**2 * m * grav * l / J) * math.sin(x[0])

    return OraclePlant(2, 0, f, lambda x, eta: ts**2 / J, lambda x, eta: [], ts**2 / J)


def internal_benchmark(a1=0.5, a2=0.2, a3=0.3, b0=1.0, b1=0.5, c1=0.5, c2=0.2, c3=0.4, c4=0.1):
    def f(x, eta):
        return a1 * math.sin(x[0]) + a2 * x[1] + a3 * math.tanh(eta[0])

    def g(x, eta):
        return b0 + b1 / (1 + x[0] ** 2)

    def p(x, eta):
        return [c1 * eta[0] + c2 * math.sin(x[1]), c3 * eta[1] + c4 * eta[0] * x[0] / (1 + x[0] ** 2)]

    return OraclePlant(2, 2, f, g, p, 1.0)


def non_minimum_phase(a=0.3, b=0.5, c=1.1):
    return OraclePlant(
        2,
        1,
        lambda x, eta: a * math.tanh(eta[0]) + 0.5 * x[1],
        lambda x, eta: 1.0,
        lambda x, eta: [c * eta[0] + b * x[0]],
        1.0,
    )


ORACLES = {
    "ShipCourse": ship,
    "Manipulator": manipulator,
    "InternalBenchmark": internal_benchmark,
    "NonMinimumPhase": non_minimum_phase,
}


def oracle_for(plant) -> OraclePlant:
    """The oracle twin of an ``smpc_rs.models`` plant."""
    return ORACLES[type(plant).__name__](**plant.params)


def rate_limited(u, u_prev, du_min, du_max, u_min=None, u_max=None):
    """The minimiser of a parabola with unconstrained minimiser ``u`` over the box and the
    rate interval ``[u_prev + du_min, u_prev + du_max]``: the clip to their intersection;
    when they do not meet (``u_prev`` outside the box), the rate interval's end nearest
    the box (the input moves toward the box at the full rate)."""
    lo = u_prev + (du_min if du_min is not None else -du_max if du_max is not None else -math.inf)
    hi = u_prev + (du_max if du_max is not None else math.inf)
    box_lo = -math.inf if u_min is None else u_min
    box_hi = math.inf if u_max is None else u_max
    if box_hi < lo:
        return lo
    if box_lo > hi:
        return hi
    return min(max(u, max(lo, box_lo)), min(hi, box_hi))


class SmpcLaw:
    """The law (6)-(13) one sample at a time: ``step(x, eta, yd)`` with ``yd`` the preview
    ``y_d(k) .. y_d(k + r)``. With ``du_max``/``du_min`` the input is also rate-limited
    (``u(-1) = u_prev0``). With ``integral_gain = kappa > 0`` the disturbance estimate
    ``d_hat`` of docs/theory.md Section 14 enters the prediction (7'') and ``h`` (9'')."""

    def __init__(
        self, model, lam, gamma, sigma, weight, u_min, u_max, du_min=None, du_max=None, u_prev0=0.0, integral_gain=0.0
    ):
        self.model, self.lam, self.gamma, self.sigma, self.weight = model, lam, gamma, sigma, weight
        self.u_min, self.u_max, self.du_min, self.du_max = u_min, u_max, du_min, du_max
        self.s_m_prev = None  # s_m(k) predicted at k-1; none at k = 0
        self.u_prev = u_prev0
        self.kappa = integral_gain
        self.d_hat = 0.0  # d^(k-1)
        self.p_prev = None  # the model's s(k) predicted at k-1 with d^(k-1), no reaching term

    def step(self, x, eta, yd, w=0.0):
        """``(u, s, s_bar)`` at state ``x``, ``eta``; ``w`` an estimator's disturbance
        ``d_gain d^`` added to the model's ``f`` (docs/theory.md, eq. (16.1))."""
        r, lam, gamma = len(x), self.lam, self.gamma
        xt = [x[i] - yd[i] for i in range(r)]  # xi_tilde(k)
        s = sum(lam[i] * xt[i] for i in range(r - 1)) + xt[r - 1]  # (3), (6)
        s_bar = 0.0 if self.s_m_prev is None else s - self.s_m_prev  # (8), (9)
        shifted = sum(lam[i - 1] * xt[i] for i in range(1, r))  # [0 Lambda^T] xi_tilde
        f, g = self.model.f(x, eta) + w, self.model.g(x, eta)
        if self.kappa > 0.0 and self.p_prev is not None:
            self.d_hat += self.kappa * (s - self.p_prev)  # (14.1)
        d_hat = self.d_hat if self.kappa > 0.0 else 0.0
        h = shifted - yd[r] + f + d_hat + gamma * s + self.sigma * s_bar  # (9), (9'')
        u = -h * g / (g * g + self.weight)  # (13); weight = 0 gives (14)
        if self.du_min is None and self.du_max is None:
            if self.u_min is not None:
                u = max(u, self.u_min)
            if self.u_max is not None:
                u = min(u, self.u_max)
        else:
            u = rate_limited(u, self.u_prev, self.du_min, self.du_max, self.u_min, self.u_max)
        self.u_prev = u
        self.s_m_prev = shifted - yd[r] + f + d_hat + g * u + gamma * s  # (7), (7'')
        self.p_prev = shifted - yd[r] + f + d_hat + g * u
        return u, s, s_bar


def smpc_run(
    plant,
    model,
    lam,
    gamma,
    sigma,
    weight,
    u_min,
    u_max,
    steps,
    yd,
    d,
    x0,
    eta0,
    du_min=None,
    du_max=None,
    u_prev0=0.0,
    integral_gain=0.0,
):
    """Closed loop of plant (1) under eqs. (3)-(13) (``SmpcLaw``). ``yd`` has ``steps + r`` samples."""
    r = plant.r
    x = list(map(float, x0))
    eta = list(map(float, eta0))
    out = {k: [] for k in ("y", "u", "s", "s_bar", "x", "eta")}
    law = SmpcLaw(model, lam, gamma, sigma, weight, u_min, u_max, du_min, du_max, u_prev0, integral_gain)
    for k in range(steps):
        u, s, s_bar = law.step(x, eta, yd[k : k + r + 1])
        for key, val in (("y", x[0]), ("u", u), ("s", s), ("s_bar", s_bar), ("x", list(x)), ("eta", list(eta))):
            out[key].append(val)
        x_r_next = plant.f(x, eta) + plant.g(x, eta) * u + plant.dgain * d[k]  # (1)
        eta = plant.p(x, eta)
        x = x[1:] + [x_r_next]
    return {k: np.array(v, dtype=float) for k, v in out.items()}


class ReachingLaw:
    """Gao's reaching law by equivalent control, one sample at a time (``step`` as for ``SmpcLaw``)."""

    def __init__(self, model, lam, q, eps, ts, phi, u_min, u_max, du_min=None, du_max=None, u_prev0=0.0):
        self.model, self.lam, self.q, self.eps, self.ts, self.phi = model, lam, q, eps, ts, phi
        self.u_min, self.u_max, self.du_min, self.du_max = u_min, u_max, du_min, du_max
        self.u_prev = u_prev0

    def step(self, x, eta, yd):
        """``(u, s, 0)`` at state ``x``, ``eta`` (the reaching law has no feedback correction)."""
        r, lam, phi = len(x), self.lam, self.phi
        xt = [x[i] - yd[i] for i in range(r)]
        s = sum(lam[i] * xt[i] for i in range(r - 1)) + xt[r - 1]
        switch = np.sign(s) if phi is None else min(1.0, max(-1.0, s / phi))
        target = (1 - self.q * self.ts) * s - self.eps * self.ts * switch
        known = sum(lam[i - 1] * xt[i] for i in range(1, r)) - yd[r] + self.model.f(x, eta)
        u = (target - known) / self.model.g(x, eta)
        if self.du_min is None and self.du_max is None:
            u = u if self.u_min is None else max(u, self.u_min)
            u = u if self.u_max is None else min(u, self.u_max)
        else:
            u = rate_limited(u, self.u_prev, self.du_min, self.du_max, self.u_min, self.u_max)
        self.u_prev = u
        return u, s, 0.0


def reaching_law_oracle(
    plant, model, lam, q, eps, ts, phi, u_min, u_max, yd, d, x0, eta0, du_min=None, du_max=None, u_prev0=0.0
):
    """The closed loop under ``ReachingLaw`` for ``len(d)`` steps: ``(u, s)``."""
    r = plant.r
    x, eta = list(x0), list(eta0)
    us, ss = [], []
    law = ReachingLaw(model, lam, q, eps, ts, phi, u_min, u_max, du_min, du_max, u_prev0)
    for k in range(len(d)):
        u, s, _ = law.step(x, eta, yd[k : k + r + 1])
        us.append(u)
        ss.append(s)
        x_next = plant.f(x, eta) + plant.g(x, eta) * u + plant.dgain * d[k]
        eta = plant.p(x, eta)
        x = x[1:] + [x_next]
    return np.array(us), np.array(ss)


def butterworth_highpass(u, fc):
    """Second-order Butterworth high-pass by the bilinear transform, direct form I, zero state."""
    k = math.tan(math.pi * fc)
    q = 1 / math.sqrt(2)
    norm = 1 / (1 + k / q + k * k)
    b = np.array([1.0, -2.0, 1.0]) * norm
    a1, a2 = 2 * (k * k - 1) * norm, (1 - k / q + k * k) * norm
    out = np.zeros_like(u)
    for n in range(len(u)):
        x1 = u[n - 1] if n >= 1 else 0.0
        x2 = u[n - 2] if n >= 2 else 0.0
        y1 = out[n - 1] if n >= 1 else 0.0
        y2 = out[n - 2] if n >= 2 else 0.0
        out[n] = b[0] * u[n] + b[1] * x1 + b[2] * x2 - a1 * y1 - a2 * y2
    return out


def numpy_metrics(res, transient, fc, settling_band=None, settling_band_abs=None):
    w = slice(transient, res.steps)
    e, u = res.y - res.y_ref, res.u
    du = np.diff(u[w])
    hp = butterworth_highpass(u[w], fc)
    return {
        "rms_error": scaled_rms(e[w]),
        "max_abs_error": np.max(np.abs(e[w])),
        "max_abs_s": np.max(np.abs(res.s[w])),
        "tv_u": np.sum(np.abs(du)),
        "effort": np.mean(u[w] ** 2),
        "max_abs_u": np.max(np.abs(u)),
        "max_abs_eta": np.max(np.abs(res.eta)) if res.eta.size else 0.0,
        "du_sign_changes": float(np.sum(du[1:] * du[:-1] < 0)),
        "rms_du": np.sqrt(np.mean(du**2)),
        "hf_share": np.sum(hp**2) / np.sum(u[w] ** 2) if np.any(u[w] != 0) else 0.0,
        **step_response_metrics(res, settling_band, settling_band_abs),
        **estimation_metrics(res, w),
    }


def estimation_metrics(res, w):
    """RMS of the truth minus the estimator's estimate over the window (NaN without one)."""

    def rms(truth, estimate):
        if estimate is None:
            return np.nan
        return np.sqrt(np.mean((truth[w] - estimate[w]) ** 2))

    estimates = getattr(res, "y_hat", None), getattr(res, "d_hat", None)
    return {"estimation_rms_y": rms(res.y, estimates[0]), "estimation_rms_d": rms(res.d, estimates[1])}


def step_response_metrics(res, settling_band=None, settling_band_abs=None):
    """Settling time, overshoot and IAE of a recorded run from the whole trajectory at once:
    the reference step ``y_d(N-1) - y(0)``, the band a fraction of its size (default 2 %) or
    absolute, times in ``res.ts`` (1 without one)."""
    ts = 1.0 if res.ts is None else res.ts
    e = res.y - res.y_ref
    step = (res.y_ref[-1] - res.y_ref[0]) - e[0]
    relative = settling_band_abs is None
    band = (0.02 if settling_band is None else settling_band) * abs(step) if relative else settling_band_abs
    outside = np.flatnonzero(~(np.abs(e) < band))
    if relative and step == 0:
        settle = math.nan
    elif outside.size == 0:
        settle = 0.0
    elif outside[-1] == e.size - 1:
        settle = math.inf
    else:
        settle = (outside[-1] + 1) * ts
    overshoot = max(0.0, float(np.max(np.sign(step) * e))) / abs(step) if step != 0 else math.nan
    return {"settling_time": settle, "overshoot": overshoot, "iae": ts * math.fsum(np.abs(e))}


def scaled_rms(e):
    """The RMS of ``e`` scaled by its largest magnitude, finite for any finite errors."""
    m = np.max(np.abs(e))
    return m * np.sqrt(np.mean((e / m) ** 2)) if m > 0 and np.isfinite(m) else np.sqrt(np.mean(e**2))


def horizon_cost(model, lam, gamma, sigma, weight, rate_weight, xi, eta, yd, s_bar, u_prev, v):
    """The N-step cost (12') of a plan ``v``: the model rolled forward from ``(xi, eta)``
    with the planned inputs, ``yd`` the preview ``y_d(k) .. y_d(k+r)`` (held beyond it),
    ``s~_m(k+j) = s^(k+j) + gamma s^(k+j-1) + sigma s_bar``, plus the input and step weights.
    A model with ``advance(eta, v)`` (a state-space model, docs/theory.md, Section 11.5)
    moves its state ``eta = x`` by it instead of the u-free ``p``; one with ``phi(xi, eta,
    v)`` (not affine in the input, 12.6) predicts ``x_r`` by it instead of ``f + g v``."""
    r = model.r
    x, eta = list(map(float, xi)), list(map(float, eta))
    tilde = [x[i] - yd[i] for i in range(r)]
    s_prev = sum(lam[i] * tilde[i] for i in range(r - 1)) + tilde[r - 1]
    cost, prev = 0.0, u_prev
    for vj in v:
        nxt = model.phi(x, eta, vj) if hasattr(model, "phi") else model.f(x, eta) + model.g(x, eta) * vj
        eta = model.advance(eta, vj) if hasattr(model, "advance") else model.p(x, eta)
        x = x[1:] + [nxt]
        tilde = tilde[1:] + [nxt - yd[r]]
        s_next = sum(lam[i] * tilde[i] for i in range(r - 1)) + tilde[r - 1]
        cost += (s_next + gamma * s_prev + sigma * s_bar) ** 2 + weight * vj**2 + rate_weight * (vj - prev) ** 2
        s_prev, prev = s_next, vj
    return cost


class NumpyShipEKF:
    """A plain EKF on (26) with the disturbance state, written the obvious way."""

    def __init__(self, ts, T, K, alpha, Q, R, x0, P0):
        self.a, self.c, self.g = ts / T, alpha / (T * ts), ts**2 * K / T
        self.Q, self.R, self.x, self.P = Q, R, np.array(x0, float), np.array(P0, float)

    def predict(self, u):
        x1, x2, d = self.x
        cube = 3 * self.c * (x2 - x1) ** 2
        f = (self.a - 1) * x1 + (2 - self.a) * x2 - self.c * (x2 - x1) ** 3
        A = np.array([[0, 1, 0], [self.a - 1 + cube, 2 - self.a - cube, -self.g], [0, 0, 1]])
        self.x = np.array([x2, f + self.g * (u - d), d])
        self.P = A @ self.P @ A.T + self.Q

    def update(self, y):
        H = np.array([[1.0, 0.0, 0.0]])
        S = H @ self.P @ H.T + self.R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (np.atleast_1d(y) - H @ self.x)
        IKH = np.eye(3) - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ self.R @ K.T
        self.P = (self.P + self.P.T) / 2
