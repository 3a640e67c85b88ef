"""monte_carlo: determinism, draws, channels, metrics against NumPy, divergence, Ctrl-C."""

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from oracle import oracle_for, smpc_run

import smpc_rs as sr
from smpc_rs import disturbance as dist
from smpc_rs import uncertainty as unc

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
STEPS = 400
K = np.arange(STEPS + 2)
YD = 0.1 * np.sin(2 * np.pi * K * 0.1 / 60)
NOISY = dist.Gaussian(mean=0.05, std=0.01)


def study(**kw):
    args = dict(
        steps=STEPS,
        runs=100,
        reference=YD,
        x0=[-0.05, 0.0],
        disturbance=NOISY,
        uncertainty={"K": 0.2, "T": 0.2},
        seed=7,
    )
    args.update(kw)
    return sr.monte_carlo(SHIP, CTRL, **args)


def assert_identical(a, b):
    for name in sr._montecarlo.METRICS:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name], err_msg=name)
    for name in a.params:
        np.testing.assert_array_equal(a.params[name], b.params[name], err_msg=name)


def test_results_do_not_depend_on_threads_batches_or_splits():
    full = study(threads=1)
    assert_identical(full, study(threads=2))
    # first_run splits at a point that is not a multiple of the batch size.
    head, tail = study(runs=37, threads=2), study(runs=63, first_run=37, threads=1)
    joined = {m: np.concatenate([head.metrics[m], tail.metrics[m]]) for m in full.metrics}
    for m in full.metrics:
        np.testing.assert_array_equal(joined[m], full.metrics[m], err_msg=m)
    np.testing.assert_array_equal(np.concatenate([head.params["K"], tail.params["K"]]), full.params["K"])
    # A run alone in a padded batch equals the same run inside a full batch.
    alone = study(runs=1, first_run=50)
    assert alone.metrics["rms_error"][0] == full.metrics["rms_error"][50]
    assert alone.params["T"][0] == full.params["T"][50]
    assert study(seed=8).metrics["rms_error"][0] != full.metrics["rms_error"][0]


def test_recorded_runs_are_what_simulate_gives_with_the_same_draws():
    mc = study(record=[0, 17, 99])
    assert sorted(mc.trajectories) == [0, 17, 99]
    for i, tr in mc.trajectories.items():
        true_plant = SHIP.with_params(**{n: float(mc.params[n][i]) for n in SHIP.params})
        res = sr.simulate(true_plant, CTRL, STEPS, YD, [-0.05, 0.0], None, tr.d, model=SHIP, divergence_threshold=1e6)
        for key in ("y", "u", "s", "s_bar", "x", "d", "y_ref"):
            np.testing.assert_array_equal(getattr(res, key), getattr(tr, key), err_msg=f"run {i} {key}")


def test_metrics_agree_with_numpy_on_recorded_trajectories():
    ib = sr.models.InternalBenchmark()
    ctrl = sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3)
    steps, transient = 300, 120
    mc = sr.monte_carlo(
        ib,
        ctrl,
        steps,
        20,
        reference=0.1,
        x0=[0.2, 0.0],
        eta0=[0.3, -0.2],
        disturbance=dist.Uniform(-0.05, 0.05),
        uncertainty={"b0": 0.1},
        transient=transient,
        record=range(20),
    )
    for i, tr in mc.trajectories.items():
        w = slice(transient, steps)
        e = tr.y - tr.y_ref
        want = {
            "rms_error": np.sqrt(np.mean(e[w] ** 2)),
            "max_abs_error": np.max(np.abs(e[w])),
            "max_abs_s": np.max(np.abs(tr.s[w])),
            "tv_u": np.sum(np.abs(np.diff(tr.u[w]))),
            "effort": np.mean(tr.u[w] ** 2),
            "max_abs_u": np.max(np.abs(tr.u)),
            "max_abs_eta": np.max(np.abs(tr.eta)),
        }
        for name, value in want.items():
            assert mc.metrics[name][i] == pytest.approx(value, rel=1e-12), (i, name)
        assert not mc.metrics["diverged"][i] and mc.metrics["diverged_at"][i] == -1
        assert mc.metrics["diverged_reason"][i] is None
    assert np.all(mc.metrics["max_abs_eta"] > 0)
    assert np.all(sr.monte_carlo(SHIP, CTRL, 50, 3).metrics["max_abs_eta"] == 0)


def d_of(mc):
    return np.array([mc.trajectories[i].d for i in sorted(mc.trajectories)])


def recorded(disturbance, runs=40, steps=2000, **kw):
    return sr.monte_carlo(SHIP, CTRL, steps, runs, x0=[0.0, 0.0], disturbance=disturbance, record=range(runs), **kw)


def test_gaussian_and_uniform_sample_statistics():
    d = d_of(recorded(dist.Gaussian(mean=0.3, std=0.2)))
    n = d.size
    assert d.mean() == pytest.approx(0.3, abs=4 * 0.2 / math.sqrt(n))
    assert d.std() == pytest.approx(0.2, rel=0.02)
    # white: lag-1 autocorrelation near zero, and different runs differ
    z = (d - d.mean()).ravel()
    assert abs(np.mean(z[1:] * z[:-1]) / np.var(z)) < 0.02
    assert not np.array_equal(d[0], d[1])
    u = d_of(recorded(dist.Uniform(-0.1, 0.3)))
    assert u.min() >= -0.1 and u.max() < 0.3
    assert u.mean() == pytest.approx(0.1, abs=0.005)
    assert u.var() == pytest.approx(0.4**2 / 12, rel=0.03)


def test_sine_phase_per_run_and_fixed():
    steps, period = 400, 50.0
    k = np.arange(steps)
    d = d_of(recorded(dist.Sine(amplitude=0.2, period=period), runs=200, steps=steps))
    # Each run is a sine of the stated amplitude and period with its own phase.
    phases = np.arctan2(d @ np.cos(2 * np.pi * k / period), d @ np.sin(2 * np.pi * k / period)) % (2 * np.pi)
    for run, phase in zip(d[:5], phases[:5]):
        np.testing.assert_allclose(run, 0.2 * np.sin(2 * np.pi * k / period + phase), atol=1e-12)
    assert len(np.unique(np.round(phases, 9))) == 200
    # The phases are uniform on [0, 2 pi): Kolmogorov-Smirnov distance small.
    ecdf = np.sort(phases) / (2 * np.pi)
    assert np.max(np.abs(ecdf - (np.arange(1, 201) - 0.5) / 200)) < 0.1
    fixed = d_of(recorded(dist.Sine(0.2, period, phase=0.7), runs=3, steps=steps))
    np.testing.assert_allclose(fixed, np.tile(0.2 * np.sin(2 * np.pi * k / period + 0.7), (3, 1)), atol=1e-15)


def test_random_walk_increments_and_bound():
    d = d_of(recorded(dist.RandomWalk(step_std=0.01, bound=0.05)))
    assert np.all(d[:, 0] == 0.0)
    assert np.max(np.abs(d)) <= 0.05 and np.max(np.abs(d)) == 0.05
    inc = np.diff(d, axis=1)
    # Increments starting 4 standard deviations inside the bound are (almost) never clipped.
    inside = np.abs(d[:, :-1]) < 0.01
    assert inside.sum() > 5000
    assert inc[inside].std() == pytest.approx(0.01, rel=0.04)
    assert abs(inc[inside].mean()) < 0.001
    free = d_of(recorded(dist.RandomWalk(step_std=0.01), runs=200, steps=400))
    assert free[:, -1].std() == pytest.approx(0.01 * math.sqrt(399), rel=0.15)


def test_sequence_constant_and_sums():
    seq = np.linspace(-0.1, 0.1, 2000)
    d = d_of(recorded(dist.Sequence(seq) + dist.Constant(0.02), runs=3))
    np.testing.assert_array_equal(d, np.tile(seq + 0.02, (3, 1)))
    g = d_of(recorded(dist.Gaussian(0.0, 0.01), runs=3))
    both = d_of(recorded(dist.Gaussian(0.0, 0.01) + dist.Constant(0.5), runs=3))
    np.testing.assert_allclose(both, g + 0.5, rtol=0, atol=1e-15)


def test_unmatched_channels_enter_where_they_say():
    ib = sr.models.InternalBenchmark()
    ctrl = sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3)
    steps = 60
    for channel in (("x", 1), ("eta", 1), ("eta", 2)):
        mc = sr.monte_carlo(
            ib,
            ctrl,
            steps,
            1,
            x0=[0.2, 0.1],
            eta0=[0.3, -0.2],
            disturbance=dist.Constant(0.01, channel=channel),
            record=[0],
        )
        tr = mc.trajectories[0]
        assert np.all(tr.d == 0.0), "no matched disturbance"
        want = smpc_run(
            oracle_for(ib),
            oracle_for(ib),
            [-0.6],
            0.4,
            0.3,
            0.0,
            None,
            None,
            steps,
            np.zeros(steps + 2),
            np.zeros(steps),
            [0.2, 0.1],
            [0.3, -0.2],
        )
        # Recompute with the oracle, adding the unmatched term by hand.
        x, eta = [0.2, 0.1], [0.3, -0.2]
        o = oracle_for(ib)
        for k in range(steps):
            np.testing.assert_allclose(tr.x[k], x, rtol=1e-12, atol=1e-15, err_msg=f"{channel} k={k}")
            np.testing.assert_allclose(tr.eta[k], eta, rtol=1e-12, atol=1e-15, err_msg=f"{channel} k={k}")
            u = tr.u[k]
            x_next = [x[1], o.f(x, eta) + o.g(x, eta) * u]
            eta_next = o.p(x, eta)
            if channel[0] == "x":
                x_next[channel[1] - 1] += 0.01
            else:
                eta_next[channel[1] - 1] += 0.01
            x, eta = x_next, eta_next
        key = "x" if channel[0] == "x" else "eta"
        assert np.max(np.abs(getattr(tr, key) - want[key])) > 1e-3, "the unmatched term changed the run"
    with pytest.raises(ValueError, match=r"channel x2: unmatched chain channels are x1 \.\. x1"):
        sr.monte_carlo(ib, ctrl, 10, 1, disturbance=dist.Constant(0.1, channel=("x", 2)))
    with pytest.raises(ValueError, match=r"channel eta3: the plant has eta_dim = 2"):
        sr.monte_carlo(ib, ctrl, 10, 1, disturbance=dist.Constant(0.1, channel=("eta", 3)))


def test_uncertainty_draws_and_nominal_controller():
    mc = study(runs=4000, steps=5, uncertainty={"K": 0.2, "T": unc.Normal(0.1), "alpha": unc.Choice([10.0, 30.0])})
    Kd, Td, ad = mc.params["K"], mc.params["T"], mc.params["alpha"]
    assert Kd.min() >= 0.063 * 0.8 and Kd.max() <= 0.063 * 1.2
    assert Kd.mean() == pytest.approx(0.063, rel=0.01)
    assert np.var(Kd / 0.063 - 1) == pytest.approx(0.2**2 / 3, rel=0.08)
    assert np.std(Td / 114.64 - 1) == pytest.approx(0.1, rel=0.05)
    assert set(np.unique(ad)) == {10.0, 30.0} and abs(np.mean(ad == 10.0) - 0.5) < 0.05
    assert np.all(mc.params["ts"] == 0.1)
    # The same seed draws the same plants whatever the disturbance.
    other = study(
        runs=4000,
        steps=5,
        disturbance=0.0,
        uncertainty={"K": 0.2, "T": unc.Normal(0.1), "alpha": unc.Choice([10.0, 30.0])},
    )
    np.testing.assert_array_equal(other.params["K"], Kd)


def test_initial_state_spread_and_measurement_noise():
    mc = sr.monte_carlo(SHIP, CTRL, 50, 300, x0=[-0.05, 0.0], x0_spread=[0.01, 0.0], record=range(300))
    x0s = np.array([mc.trajectories[i].x[0] for i in range(300)])
    assert np.all(np.abs(x0s[:, 0] + 0.05) <= 0.01) and np.all(x0s[:, 1] == 0.0)
    assert x0s[:, 0].std() == pytest.approx(0.02 / math.sqrt(12), rel=0.15)
    noisy = sr.monte_carlo(SHIP, CTRL, 200, 2, x0=[-0.05, 0.0], measurement_noise=1e-3, record=[0])
    clean = sr.monte_carlo(SHIP, CTRL, 200, 2, x0=[-0.05, 0.0], record=[0])
    tr, tc = noisy.trajectories[0], clean.trajectories[0]
    assert not np.array_equal(tr.u, tc.u)
    # s is computed from the measured state: s - s(true state) is the filtered noise.
    s_true = tr.x[:, 1] - 0.5 * tr.x[:, 0]
    assert np.std(tr.s - s_true) == pytest.approx(1e-3 * math.sqrt(1 + 0.25), rel=0.2)


def test_a_diverging_run_is_flagged_and_the_rest_go_on():
    # Half the plants have the rudder the wrong way round: the law pushes them away.
    mc = sr.monte_carlo(
        SHIP,
        CTRL,
        3000,
        64,
        x0=[-0.05, 0.0],
        disturbance=0.05,
        uncertainty={"K": unc.Choice([0.063, -0.063])},
        record=[0, 1, 2, 3],
    )
    wrong = mc.params["K"] < 0
    assert 10 < wrong.sum() < 54
    assert np.all(mc.metrics["diverged"] == wrong)
    assert np.all(mc.metrics["diverged_at"][wrong] > 0) and np.all(mc.metrics["diverged_at"][~wrong] == -1)
    assert set(mc.metrics["diverged_reason"][wrong]) <= {"|xi| above threshold", "|u| above threshold"}
    assert np.all(np.isnan(mc.metrics["rms_error"][wrong])) and np.all(np.isfinite(mc.metrics["rms_error"][~wrong]))
    for i in range(4):
        tr = mc.trajectories[i]
        if wrong[i]:
            k = mc.metrics["diverged_at"][i]
            assert tr.diverged_at == k and np.all(np.isnan(tr.y[k:])) and np.all(np.isfinite(tr.y[:k]))
            assert np.max(np.abs(np.concatenate([tr.x[:k].ravel(), tr.u[:k]]))) <= 1e6
    # A Normal draw that makes T negative stops that run with its own reason.
    bad = sr.monte_carlo(SHIP, CTRL, 10, 400, uncertainty={"T": unc.Normal(0.5)})
    neg = bad.params["T"] <= 0
    assert neg.any() and np.all(bad.metrics["diverged_reason"][neg] == "invalid plant parameters drawn")
    assert np.all(bad.metrics["diverged_at"][neg] == 0) and not bad.metrics["diverged"][~neg].any()


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"runs": 0}, ValueError, r"runs must be an integer >= 1, got 0"),
        ({"threads": 0}, ValueError, r"threads must be an integer in \[1, 1024\] or None"),
        ({"threads": 10**9}, ValueError, r"threads must be an integer in \[1, 1024\] or None"),
        ({"seed": 2**70}, sr.ParameterError, r"seed must be an integer in \[0, 2\*\*64\), got 1180591620717411303424"),
        (
            {"first_run": 2**64},
            sr.ParameterError,
            r"first_run must be an integer in \[0, 2\*\*64\), got 18446744073709551616",
        ),
        ({"record": [3, -1]}, sr.ParameterError, r"record\[1\] must be an integer in \[0, 2\*\*64\), got -1"),
        ({"transient": 400}, ValueError, r"transient must be an integer in \[0, steps\) = \[0, 400\), got 400"),
        (
            {"record": [100]},
            ValueError,
            r"record must be run indices in \[first_run, first_run \+ runs\) = \[0, 100\), got 100",
        ),
        (
            {"uncertainty": {"Q": 0.1}},
            sr.ParameterError,
            r"uncertainty must be keyed by parameters of ShipCourse \(ts, T, K, alpha\), got \"Q\"",
        ),
        (
            {"uncertainty": {"K": -0.1}},
            ValueError,
            r"uncertainty\[\"K\"\] must be a relative half-width >= 0, got -0.1",
        ),
        ({"uncertainty": [0.1]}, TypeError, r"uncertainty must be a dict"),
        ({"disturbance": dist.Gaussian(0.0, -1.0)}, ValueError, r"Gaussian.std must be a finite number >= 0, got -1"),
        ({"disturbance": dist.Uniform(1.0, 0.0)}, ValueError, r"Uniform.high must be finite and >= low = 1, got 0"),
        ({"disturbance": dist.Sine(1.0, 0.0)}, ValueError, r"Sine.period must be a finite number of steps > 0"),
        (
            {"disturbance": dist.Sequence(np.zeros(10))},
            ValueError,
            r"Sequence has length 10, but it must cover every step \(at least 400 samples\)",
        ),
        (
            {"disturbance": "wind"},
            TypeError,
            r"disturbance must be a float, a 1-D array or an smpc_rs.disturbance process, got str",
        ),
        ({"measurement_noise": -1.0}, ValueError, r"measurement_noise must be a finite standard deviation >= 0"),
        ({"x0_spread": [0.1]}, ValueError, r"x0_spread has length 1, but one half-width per state \(2\)"),
        ({"divergence_threshold": 0.0}, ValueError, r"divergence_threshold must be a number > 0"),
        ({"seed": -1}, sr.ParameterError, r"seed must be an integer in \[0, 2\*\*64\), got -1"),
        (
            {"steps": 0},
            ValueError,
            r"steps must be an integer in \[1, 2\*\*31\] \(the random draws count steps in 32 bits\), got 0",
        ),
        # steps=2**62 passed every check and ran forever
        (
            {"steps": 2**62},
            ValueError,
            r"steps must be an integer in \[1, 2\*\*31\] \(the random draws count steps in 32 bits\), got 4611686018427387904",
        ),
        ({"steps": 2**31 + 1}, ValueError, r"steps must be an integer in \[1, 2\*\*31\]"),
    ],
)
def test_monte_carlo_validation(kwargs, error, message):
    with pytest.raises(error, match=message):
        study(**kwargs)


def test_channel_spec_is_checked():
    with pytest.raises(ValueError, match=r"channel must be 'matched', \('x', i\) or \('eta', i\) with i >= 1, got 'x'"):
        dist.Constant(0.1, channel="x")
    with pytest.raises(TypeError, match=r"Gaussian.std must be a real number, got str"):
        dist.Gaussian(0.0, "big")


def test_to_pandas_and_summary():
    mc = study(runs=20)
    df = mc.to_pandas()
    assert len(df) == 20 and list(df["run"]) == list(range(20))
    assert {"param_K", "param_T", "rms_error", "tv_u", "diverged_reason"} <= set(df.columns)
    np.testing.assert_array_equal(df["param_K"].to_numpy(), mc.params["K"])
    # the prefix keeps the drawn T clear of DataFrame.T (the transpose)
    np.testing.assert_array_equal(df.param_T.to_numpy(), mc.params["T"])
    assert not set(mc.params) & set(df.columns)
    s = mc.summary()
    assert s["mean_rms_error"] == pytest.approx(np.mean(mc.metrics["rms_error"][~mc.metrics["diverged"]]))


def test_progress_bar_is_fed_from_rust(capsys):
    study(runs=64, progress=True)
    err = capsys.readouterr().err
    assert "64/64" in err


CTRL_C_SCRIPT = r"""
import sys, time
import smpc_rs as sr
ship = sr.models.ShipCourse()
print("start", flush=True)
try:
    sr.monte_carlo(ship, sr.SMPC(lam=[-0.5]), steps=20000, runs=2_000_000,
                   disturbance=sr.disturbance.Gaussian(0.05, 0.01), threads=2)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(3)
sys.exit(0)
"""


def test_ctrl_c_stops_a_long_study_quickly():
    proc = subprocess.Popen([sys.executable, "-c", CTRL_C_SCRIPT], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "start"
    time.sleep(1.0)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=30)
    elapsed = time.monotonic() - sent
    assert code == 3 and proc.stdout.read().strip() == "interrupted"
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"


@pytest.mark.parametrize("seed", [7, np.uint64(7), np.int32(7), np.array(7)])
def test_a_result_carries_its_seed_as_an_int_whatever_integer_type_was_given(seed):
    # The core reads the seed (any integer type); the result holds it as a Python int, and
    # the study is the one of seed 7.
    ship, ctrl = sr.models.ShipCourse(ts=0.1), sr.SMPC(lam=[-0.9])
    mc = sr.monte_carlo(ship, ctrl, 20, 3, reference=0.1, uncertainty={"K": 0.1}, seed=seed, threads=1)
    assert type(mc.seed) is int and mc.seed == 7
    again = sr.monte_carlo(ship, ctrl, 20, 3, reference=0.1, uncertainty={"K": 0.1}, seed=7, threads=1)
    np.testing.assert_array_equal(mc.metrics["rms_error"], again.metrics["rms_error"])
    np.testing.assert_array_equal(mc.params["K"], again.params["K"])
