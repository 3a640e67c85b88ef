//! The accumulators against per-lane and oracle computations.

use super::*;
use crate::random::Rng;

/// `BlockedMetrics<L, W>` against one scalar `MetricsAcc` per lane, bit for bit:
/// blocks cut anywhere relative to the window start, a last partial block, and
/// increments of both signs and zero (sign changes).
fn blocked_equals_per_lane<const L: usize, const W: usize>(
    steps: usize,
    transient: usize,
    settling_band: SettlingBand,
) {
    let setup = &MetricSetup {
        transient,
        hf_cutoff: 0.2,
        settling_band,
        ts: 0.1,
        reference_change: 0.3,
    };
    let rng = Rng::new(7);
    let value = |l: usize, k: usize, what: u32| -> f64 {
        let v = 2.0 * rng.uniform(l as u64, k as u32, what) - 1.0;
        // Some repeated inputs, so that some increments are exactly zero.
        if what == 2 && k % 5 == 3 {
            2.0 * rng.uniform(l as u64, k as u32 - 1, what) - 1.0
        } else {
            v
        }
    };
    let lanes = |k: usize, what: u32| Lanes::<L>(std::array::from_fn(|l| value(l, k, what)));
    let mut blocked = <BlockedMetrics<L, W> as Accumulate<_>>::new(setup, lanes(0, 0));
    let mut scalar: Vec<MetricsAcc<f64>> = (0..L)
        .map(|l| MetricsAcc::new(setup, value(l, 0, 0)))
        .collect();
    for k in 0..steps {
        let eta = [lanes(k, 3), lanes(k, 4)];
        blocked.update(k, lanes(k, 0), lanes(k, 1), lanes(k, 2), &eta);
        for (l, acc) in scalar.iter_mut().enumerate() {
            let eta = [value(l, k, 3), value(l, k, 4)];
            acc.update(k, value(l, k, 0), value(l, k, 1), value(l, k, 2), &eta);
        }
    }
    let got = blocked.finish(steps);
    for (l, acc) in scalar.iter().enumerate() {
        let want = acc.finish(steps);
        let pairs = got.into_array().into_iter().zip(want.into_array());
        for (i, (g, w)) in pairs.enumerate() {
            assert_eq!(
                g.0[l].to_bits(),
                w.to_bits(),
                "L {L} W {W} steps {steps} transient {transient} lane {l} metric {i}: {} vs {w}",
                g.0[l]
            );
        }
    }
    // The data exercise the sign-change count (on windows long enough to have some).
    assert!(scalar[0].finish(steps).du_sign_changes > 0.0 || steps < transient + 20);
}

#[test]
fn blocked_metrics_give_the_per_lane_bits() {
    for (steps, transient) in [
        (37, 0),
        (37, 3),
        (37, 7),
        (37, 8),
        (37, 36),
        (8, 2),
        (5, 1),
        (64, 20),
    ] {
        // Errors in [-1, 1]: a band of 0.9 leaves some steps inside, some outside.
        for band in [SettlingBand::Absolute(0.9), SettlingBand::Relative(0.5)] {
            blocked_equals_per_lane::<16, 2>(steps, transient, band);
            blocked_equals_per_lane::<16, 4>(steps, transient, band);
            blocked_equals_per_lane::<16, 8>(steps, transient, band);
            // The engine's batch and group.
            blocked_equals_per_lane::<{ crate::engine::BATCH }, GROUP>(steps, transient, band);
            // Not a whole number of groups: taken in step by step.
            blocked_equals_per_lane::<3, 2>(steps, transient, band);
            blocked_equals_per_lane::<1, 8>(steps, transient, band);
        }
    }
}

/// The metrics of a run given by its errors and inputs (`s = 0`, no `eta`).
fn metrics_of(e: &[f64], u: &[f64], transient: usize) -> MetricValues<f64> {
    let setup = MetricSetup {
        transient,
        hf_cutoff: 0.25,
        settling_band: DEFAULT_SETTLING_BAND,
        ts: 1.0,
        reference_change: 0.0,
    };
    let mut acc = MetricsAcc::<f64>::new(&setup, e[0]);
    for (k, (&e, &u)) in e.iter().zip(u).enumerate() {
        acc.update(k, e, 0.0, u, &[]);
    }
    acc.finish(e.len())
}

#[test]
fn rms_error_of_errors_too_large_to_square_is_finite() {
    // The oracle: the RMS scaled by the largest error, sqrt(mean((e / m)^2)) m.
    let oracle = |e: &[f64]| {
        let m = e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mean = e.iter().map(|x| (x / m) * (x / m)).sum::<f64>() / e.len() as f64;
        mean.sqrt() * m
    };
    let u = vec![0.5; 40];
    for e in [
        vec![1e200; 40],
        (0..40)
            .map(|k| (k as f64 - 17.5) * 3e300)
            .collect::<Vec<_>>(),
        (0..40)
            .map(|k| if k % 7 == 0 { -f64::MAX } else { 1.0 })
            .collect(),
        (0..40).map(|k| 1.5e154 * (k as f64).sin()).collect(),
    ] {
        let got = metrics_of(&e, &u, 0).rms_error;
        let want = oracle(&e);
        assert!(
            got.is_finite() && (got - want).abs() <= 1e-15 * want,
            "{got} vs {want}"
        );
        // The window only: the same over the second half.
        let got = metrics_of(&e, &u, 20).rms_error;
        let want = oracle(&e[20..]);
        assert!((got - want).abs() <= 1e-15 * want, "{got} vs {want}");
    }
    // Below the overflow the plain sum's bits, as before.
    let e: Vec<f64> = (0..40).map(|k| 1e150 * (k as f64 * 0.3).cos()).collect();
    let n = 40.0;
    let sum = e.iter().fold(0.0f64, |acc, x| x.mul_add(*x, acc));
    assert_eq!(
        metrics_of(&e, &u, 0).rms_error.to_bits(),
        (sum / n).sqrt().to_bits()
    );
    // An error that is itself infinite gives an infinite RMS.
    let mut e = vec![1.0; 40];
    e[3] = f64::INFINITY;
    assert_eq!(metrics_of(&e, &u, 0).rms_error, f64::INFINITY);
}

#[test]
fn hf_share_of_an_input_at_zero_is_zero() {
    let e = vec![0.1; 50];
    // u = 0 throughout the window (not before it): no energy, so no share of it.
    let mut u = vec![0.0; 50];
    u[..10].fill(3.0);
    let m = metrics_of(&e, &u, 25);
    assert_eq!((m.hf_share, m.effort, m.tv_u), (0.0, 0.0, 0.0));
    // Otherwise the ratio as before: an alternating input is nearly all high-frequency.
    let u: Vec<f64> = (0..50)
        .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let share = metrics_of(&e, &u, 25).hf_share;
    assert!(share > 0.9 && share <= 1.5, "{share}");
}
