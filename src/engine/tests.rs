//! The builds agree bit for bit, and the engine runs each lane with its own draws.

use super::dispatch::run_batch_in;
use super::*;
use crate::control::registry::fixtures::paper;
use crate::control::{Smpc, SmpcConfig, SmpcPaper};
use crate::cpu::Build;
use crate::disturbance::{Disturbance, Process};
use crate::interrupt::{chunk, Interrupt};
use crate::plant::BuiltinPlant;
use crate::random::Rng;
use crate::scenario::{Scenario, Signal};
use crate::uncertainty::Uncertainty;

fn same_bits(a: &RunMetrics, b: &RunMetrics, what: &str) {
    assert!(a.rms_error.is_finite(), "{what}");
    for (x, y) in [
        (a.rms_error, b.rms_error),
        (a.tv_u, b.tv_u),
        (a.hf_share, b.hf_share),
        (a.max_abs_u, b.max_abs_u),
    ] {
        assert_eq!(x.to_bits(), y.to_bits(), "{what}");
    }
}

/// Runs `study` through the portable loop, the dispatched one and (where the CPU has
/// it) the AVX2 one, checks they agree bit for bit, and returns the portable result.
/// On a thread with a 16 MiB stack: unoptimised (test) builds inline the whole loop
/// into one frame, larger than a test thread's 2 MiB (release frames are ~30 KB).
fn assert_builds_agree(study: &Study<SmpcPaper>, runs: &[u64; BATCH]) -> BatchOutput<BATCH> {
    on_big_stack(|| builds_agree(study, runs))
}

/// Runs `f` on a thread with a 16 MiB stack (see [`assert_builds_agree`]); a panic
/// in `f` fails the test with its message.
fn on_big_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .stack_size(16 << 20)
            .spawn_scoped(scope, f)
            .expect("a test thread")
            .join()
            .unwrap_or_else(|e| std::panic::resume_unwind(e))
    })
}

fn builds_agree(study: &Study<SmpcPaper>, runs: &[u64; BATCH]) -> BatchOutput<BATCH> {
    let never = Interrupt::NEVER;
    // SAFETY: every CPU runs the portable build.
    let portable = unsafe {
        run_batch_in(
            Build::Portable,
            study,
            runs,
            &mut [const { None }; BATCH],
            never,
        )
    };
    let mut builds = vec![run_batch(study, runs, &mut [const { None }; BATCH])];
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: checked just above.
            builds.push(unsafe {
                run_batch_in(
                    Build::Avx2,
                    study,
                    runs,
                    &mut [const { None }; BATCH],
                    never,
                )
            });
        }
    }
    for (i, out) in builds.iter().enumerate() {
        for l in 0..BATCH {
            same_bits(
                &portable.metrics[l],
                &out.metrics[l],
                &format!("build {i} lane {l}"),
            );
        }
    }
    portable
}

/// `steps` steps of the ship's shape (r = 2) with no reference, disturbance, noise,
/// spread or uncertainty, metrics over the second half: tests override what they need.
fn plain_scenario(steps: usize) -> Scenario<'static> {
    Scenario {
        steps,
        reference: Signal::Constant(0.0),
        disturbance: Disturbance::default(),
        measurement_noise: 0.0,
        estimator: None,
        x0: vec![0.0, 0.0],
        x0_spread: Vec::new(),
        eta0: Vec::new(),
        eta0_spread: Vec::new(),
        uncertainty: Vec::new(),
        seed: 0,
        transient: steps / 2,
        threshold: 1e6,
        hf_cutoff: 0.25,
        settling_band: crate::metrics::DEFAULT_SETTLING_BAND,
        ts: 0.1,
    }
}

/// W1's ship (its own loop instance, with the precomputed kernel): every build gives
/// the same bits, and a lane's result does not depend on its batch.
#[test]
fn ship_loop_builds_agree_bit_for_bit() {
    let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = paper(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap());
    let reference: Vec<f64> = (0..402).map(|k| 0.1 * (k as f64 * 0.01).sin()).collect();
    let scenario = Scenario {
        reference: Signal::Samples(&reference),
        disturbance: Disturbance::matched(Process::Gaussian {
            mean: 0.05,
            std: 0.01,
        }),
        x0: vec![-0.05, 0.0],
        uncertainty: (1..4).map(|i| (i, Uncertainty::Uniform(0.05))).collect(),
        seed: 3,
        ..plain_scenario(400)
    };
    let study = Study {
        plant: &plant,
        model: &plant,
        controller: &ctrl,
        scenario: &scenario,
    };
    let runs: [u64; BATCH] = std::array::from_fn(|l| 7 + l as u64);
    let portable = assert_builds_agree(&study, &runs);
    for (l, &run) in runs.iter().enumerate() {
        let single = run_batch(&study, &[run], &mut [None]);
        same_bits(
            &portable.metrics[l],
            &single.metrics[0],
            &format!("lane {l} alone"),
        );
    }
}

/// A batch's drawn parameters are each run's own draws (and the engine runs the
/// valid ones with them); a parameter listed twice is rejected.
#[test]
fn batch_parameters_are_the_per_run_draws() {
    let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = paper(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap());
    let mut scenario = Scenario {
        x0: vec![0.1, 0.0],
        // A 400 % spread of T makes some draws negative (invalid); K normal.
        uncertainty: vec![
            (1, Uncertainty::Uniform(4.0)),
            (2, Uncertainty::Normal(0.1)),
            (3, Uncertainty::Uniform(0.05)),
        ],
        seed: 5,
        ..plain_scenario(20)
    };
    let study = Study {
        plant: &plant,
        model: &plant,
        controller: &ctrl,
        scenario: &scenario,
    };
    let runs: [u64; BATCH] = std::array::from_fn(|l| 40 + 3 * l as u64);
    let out = on_big_stack(|| run_batch(&study, &runs, &mut [const { None }; BATCH]));
    let rng = Rng::new(5);
    let nominal = plant.param_values();
    let mut invalid = 0;
    for (l, &run) in runs.iter().enumerate() {
        let mut want = nominal.clone();
        for (i, u) in &scenario.uncertainty {
            want[*i] = u.draw(nominal[*i], &rng, run, *i);
        }
        let got: Vec<f64> = out.params.iter().map(|p| p.0[l]).collect();
        assert_eq!(got, want, "lane {l}");
        let bad = plant.validate_values(&want).is_err();
        invalid += bad as usize;
        let stopped = out.metrics[l].divergence.map(|(_, why)| why);
        assert_eq!(stopped == Some(DivergenceReason::InvalidParameters), bad);
    }
    assert!(invalid > 0 && invalid < BATCH, "{invalid} invalid draws");
    scenario.uncertainty.push((2, Uncertainty::Uniform(0.1)));
    let err = scenario.validate(&plant, &plant, &ctrl).unwrap_err();
    assert!(
        err.to_string().contains("\"K\" is given more than once"),
        "{err}"
    );
}

/// The AVX2 build of the loop and the portable one give the same bits.
#[test]
fn avx2_and_portable_loops_agree_bit_for_bit() {
    let plant = BuiltinPlant::new("InternalBenchmark", &[]).unwrap();
    let ctrl = paper(
        &Smpc::new(SmpcConfig {
            gamma: 0.4,
            sigma: 0.3,
            weight: 0.1,
            u_min: Some(-2.0),
            u_max: Some(2.0),
            ..SmpcConfig::new(vec![-0.6])
        })
        .unwrap(),
    );
    let scenario = Scenario {
        steps: 300,
        reference: Signal::Constant(0.1),
        disturbance: Disturbance::matched(Process::Gaussian {
            mean: 0.0,
            std: 0.05,
        }),
        measurement_noise: 1e-3,
        estimator: None,
        x0: vec![0.2, 0.0],
        x0_spread: vec![0.05, 0.05],
        eta0: vec![0.1, -0.1],
        eta0_spread: Vec::new(),
        uncertainty: vec![(3, Uncertainty::Uniform(0.2))],
        seed: 11,
        transient: 100,
        threshold: 1e6,
        hf_cutoff: 0.25,
        settling_band: crate::metrics::DEFAULT_SETTLING_BAND,
        ts: 1.0,
    };
    let study = Study {
        plant: &plant,
        model: &plant,
        controller: &ctrl,
        scenario: &scenario,
    };
    let runs: [u64; BATCH] = std::array::from_fn(|l| 100 + l as u64);
    assert_builds_agree(&study, &runs);
}

/// An interrupt is asked once per chunk of steps (never before the first), and the first
/// `true` stops the batch there: a recorded run's rows end at that chunk's start, and
/// one never interrupted is the uninterrupted run bit for bit.
#[test]
fn an_interrupt_stops_the_batch_between_chunks() {
    let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = paper(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap());
    let steps = 5 * chunk(1) + 7;
    let scenario = Scenario {
        x0: vec![-0.05, 0.0],
        reference: Signal::Constant(0.1),
        ..plain_scenario(steps)
    };
    let study = Study {
        plant: &plant,
        model: &plant,
        controller: &ctrl,
        scenario: &scenario,
    };
    let record = |stop_now: Interrupt<'_>| {
        let mut tr = Trajectory::try_new(steps, 2, 0, Interrupt::NEVER).unwrap();
        let out = on_big_stack(|| run_batch_until(&study, &[0], &mut [Some(&mut tr)], stop_now));
        (out, tr)
    };
    let polls = std::sync::atomic::AtomicUsize::new(0);
    let count = || {
        polls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        false
    };
    let (whole, full) = record(Interrupt::NEVER);
    let (asked, same) = record(Interrupt::new(&count));
    assert_eq!(polls.swap(0, std::sync::atomic::Ordering::Relaxed), 5);
    assert!(!whole.interrupted && !asked.interrupted);
    assert!(full.u.iter().all(|u| u.is_finite()));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&full.u), bits(&same.u));
    same_bits(&whole.metrics[0], &asked.metrics[0], "asked, never stopped");

    let third = || polls.fetch_add(1, std::sync::atomic::Ordering::Relaxed) == 2;
    let (stopped, partial) = record(Interrupt::new(&third));
    assert!(stopped.interrupted);
    assert!(stopped.metrics[0].rms_error.is_nan());
    let done = 3 * chunk(1);
    assert_eq!(bits(&partial.u[..done]), bits(&full.u[..done]));
    assert!(partial.u[done..].iter().all(|u| u.is_nan()));

    // A 32-lane batch is asked every chunk(32) steps.
    polls.store(0, std::sync::atomic::Ordering::Relaxed);
    let runs: [u64; BATCH] = std::array::from_fn(|l| l as u64);
    let lanes = on_big_stack(|| {
        run_batch_until(
            &study,
            &runs,
            &mut [const { None }; BATCH],
            Interrupt::new(&count),
        )
    });
    assert!(!lanes.interrupted);
    assert_eq!(polls.into_inner(), steps.div_ceil(chunk(BATCH)) - 1);
}
