//! Criterion benchmarks of the core (issue 6). Run with `cargo bench`.
//!
//! - `smpc_step_ship`: one SMPC step (law + model) on one run;
//! - `bound_law_step_ship`, `bound_law_batch/ship_10000_lanes`: one step of the step API's
//!   bound law, single and for 10,000 lanes;
//! - `simulate_ship_2000_steps`: one recorded 2000-step closed loop (`simulate`);
//! - `simulate_ship_rate_limited_2000_steps`, `simulate_ship_horizon_10_200_steps`: the
//!   same with the rudder's stops and rate limit, by the one-step law and by the horizon
//!   law (`N = 10`, 200 steps);
//! - `batch_lanes_w1`: one batch of `BATCH` lanes of W1 (2000 steps, Gaussian noise);
//! - `w1_threads_{1,2}`: the whole W1 study (20,000 runs x 2000 steps) through
//!   `montecarlo::monte_carlo`, on 1 and 2 threads;
//! - `gaussian_sampler_batch_2000_steps`: the disturbance sampler alone for `BATCH` lanes, as the loop calls it.
//!
//! The `Expression` plant vs the built-in ship is in `benches/expression.rs`.
//!
//! Under `cargo test --all-targets` criterion runs each benchmark once; W1 then uses
//! 320 runs instead of 20,000 so the test suite stays fast.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use smpc_rs::control::{
    Controller, Observation, SelectedLaw, SmpcConfig, SmpcHorizon, SmpcPaper, SmpcRate,
};
use smpc_rs::disturbance::{Disturbance, DisturbanceLanes, Process};
use smpc_rs::engine::{run_batch, Study, BATCH};
use smpc_rs::montecarlo::{monte_carlo, RunControl};
use smpc_rs::random::Rng;
use smpc_rs::step_api::{BoundLaw, Preview};
use smpc_rs::uncertainty::Uncertainty;
use smpc_rs::{simulate, BuiltinPlant, RunConfig, Scenario, ShipCourse, Signal, Smpc};
use std::hint::black_box;

const STEPS: usize = 2000;
const TS: f64 = 0.1;

/// True under `cargo bench` (criterion's measuring mode), false under `cargo test`.
fn measuring() -> bool {
    std::env::args().any(|a| a == "--bench")
}

fn ship_controller() -> SmpcPaper {
    SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap()).unwrap()
}

/// The law on the ship with a rudder's stops (+-0.6 rad) and rate limit (0.05 rad per
/// sample), `horizon` steps planned; `Lambda = -0.9`, `gamma = sigma = 0` as S2's
/// horizon law.
fn limited_controller(horizon: i64) -> Smpc {
    Smpc::new(SmpcConfig {
        u_min: Some(-0.6),
        u_max: Some(0.6),
        du_max: Some(0.05),
        horizon,
        gamma: 0.0,
        sigma: 0.0,
        ..SmpcConfig::new(vec![-0.9])
    })
    .unwrap()
}

/// W1's reference `y_d(k) = 0.1 sin(2 pi k ts / 60)`, `k = 0 .. steps + 1`.
fn w1_reference() -> Vec<f64> {
    (0..STEPS + 2)
        .map(|k| 0.1 * (2.0 * std::f64::consts::PI * k as f64 * TS / 60.0).sin())
        .collect()
}

/// W1 (issue 6): +-5 % uniform on T, K, alpha; d = 0.05 + 0.01 n(k); metrics over the second half.
fn w1_scenario(reference: &[f64]) -> Scenario<'_> {
    Scenario {
        steps: STEPS,
        reference: Signal::Samples(reference),
        disturbance: Disturbance::matched(Process::Gaussian {
            mean: 0.05,
            std: 0.01,
        }),
        measurement_noise: 0.0,
        estimator: None,
        x0: vec![-0.05, 0.0],
        x0_spread: Vec::new(),
        eta0: Vec::new(),
        eta0_spread: Vec::new(),
        // ShipCourse parameters in declaration order: ts, T, K, alpha.
        uncertainty: (1..4).map(|i| (i, Uncertainty::Uniform(0.05))).collect(),
        seed: 0,
        transient: STEPS / 2,
        threshold: 1e6,
        hf_cutoff: 0.25,
        settling_band: smpc_rs::metrics::DEFAULT_SETTLING_BAND,
        ts: 0.1,
    }
}

fn bench_step(c: &mut Criterion) {
    let ship = ShipCourse::default();
    let ctrl = ship_controller();
    let xi = [-0.05, -0.049];
    let xi_tilde = [-0.05, -0.049];
    c.bench_function("smpc_step_ship", |b| {
        let mut memory = ctrl.memory::<f64>();
        b.iter(|| {
            let obs = Observation {
                xi: black_box(&xi),
                eta: &[],
                xi_tilde: black_box(&xi_tilde),
                yd_ahead: 0.0,
                disturbance: None,
                linearised_at: None,
            };
            black_box(ctrl.step(&ship, &mut memory, &obs))
        })
    });
    // The step API: one sample through a bound law (input checks, the law, the commit).
    let model = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let mut law = BoundLaw::new(ship_controller(), model.clone(), 1).unwrap();
    let preview = [0.0; 3];
    let mut u = [0.0];
    c.bench_function("bound_law_step_ship", |b| {
        b.iter(|| {
            law.step(black_box(&xi), &[], Preview::Shared(&preview), &mut u)
                .unwrap();
            black_box(u[0])
        })
    });
    // A batch of 10,000 lanes per call (per-lane cost = time / 10,000).
    let lanes = 10_000;
    let mut batch = BoundLaw::new(ship_controller(), model, lanes).unwrap();
    let states: Vec<f64> = (0..2 * lanes).map(|i| -0.05 + 1e-6 * i as f64).collect();
    let mut us = vec![0.0; lanes];
    let mut group = c.benchmark_group("bound_law_batch");
    group.throughput(Throughput::Elements(lanes as u64));
    group.bench_function("ship_10000_lanes", |b| {
        b.iter(|| {
            batch
                .step(black_box(&states), &[], Preview::Shared(&preview), &mut us)
                .unwrap();
            black_box(us[0])
        })
    });
    group.finish();
}

fn bench_run(c: &mut Criterion) {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = ship_controller();
    let reference = w1_reference();
    let mut g = c.benchmark_group("run");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.bench_function("simulate_ship_2000_steps", |b| {
        b.iter(|| {
            let cfg = RunConfig {
                steps: STEPS,
                reference: Signal::Samples(&reference),
                disturbance: Signal::Constant(0.05),
                x0: &[-0.05, 0.0],
                eta0: None,
                threshold: f64::INFINITY,
            };
            black_box(simulate(&ship, &ship, &ctrl, &cfg).unwrap())
        })
    });
    g.finish();
}

/// `simulate` of the ship with the rudder's limits: the rate-limited one-step law over
/// 2000 steps, the horizon law (`N = 10`) over 200.
fn bench_limited(c: &mut Criterion) {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let reference = w1_reference();
    let cfg = |steps| RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.05),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let mut g = c.benchmark_group("run");
    g.throughput(Throughput::Elements(STEPS as u64));
    let limited = SmpcRate::selected_by(&limited_controller(1)).unwrap();
    g.bench_function("simulate_ship_rate_limited_2000_steps", |b| {
        b.iter(|| black_box(simulate(&ship, &ship, &limited, &cfg(STEPS)).unwrap()))
    });
    let steps = STEPS / 10;
    g.throughput(Throughput::Elements(steps as u64));
    let planned = SmpcHorizon::selected_by(&limited_controller(10)).unwrap();
    g.bench_function("simulate_ship_horizon_10_200_steps", |b| {
        b.iter(|| black_box(simulate(&ship, &ship, &planned, &cfg(steps)).unwrap()))
    });
    g.finish();
}

/// Runs `f` on W1's study: the nominal ship, the controller and the W1 scenario.
fn with_w1_study<R>(f: impl FnOnce(&Study<SmpcPaper>) -> R) -> R {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = ship_controller();
    let reference = w1_reference();
    let scenario = w1_scenario(&reference);
    f(&Study {
        plant: &ship,
        model: &ship,
        controller: &ctrl,
        scenario: &scenario,
    })
}

fn bench_batch(c: &mut Criterion) {
    with_w1_study(|study| bench_batch_of(c, study));
}

fn bench_batch_of(c: &mut Criterion, study: &Study<SmpcPaper>) {
    let runs: [u64; BATCH] = std::array::from_fn(|l| l as u64);
    let mut g = c.benchmark_group("batch");
    g.throughput(Throughput::Elements((STEPS * BATCH) as u64));
    g.bench_function("batch_lanes_w1", |b| {
        b.iter(|| {
            black_box(run_batch::<SmpcPaper, BATCH>(
                study,
                black_box(&runs),
                &mut [const { None }; BATCH],
            ))
        })
    });
    g.finish();
}

fn bench_w1(c: &mut Criterion) {
    with_w1_study(|study| bench_w1_of(c, study));
}

fn bench_w1_of(c: &mut Criterion, study: &Study<SmpcPaper>) {
    let runs = if measuring() { 20_000 } else { 320 };
    let mut g = c.benchmark_group("w1");
    g.sample_size(10);
    g.throughput(Throughput::Elements((runs * STEPS) as u64));
    for threads in [1, 2] {
        g.bench_function(format!("w1_threads_{threads}"), |b| {
            b.iter(|| {
                let control = RunControl::default();
                black_box(monte_carlo(study, 0, runs, &[], Some(threads), &control).unwrap())
            })
        });
    }
    g.finish();
}

/// The sampler as the step loop runs it: `steps` steps of one Gaussian term for `BATCH`
/// lanes (summed, so nothing is optimised away).
#[inline(always)]
fn sampler_loop(dist: &Disturbance, rng: &Rng, runs: &[u64; BATCH]) -> [f64; BATCH] {
    let mut lanes = DisturbanceLanes::<BATCH>::new(dist, rng, runs);
    let mut acc = [0.0; BATCH];
    for k in 0..STEPS {
        let v = lanes.sample(dist, 0, rng, black_box(runs), k);
        for (a, x) in acc.iter_mut().zip(v.0) {
            *a += x;
        }
    }
    acc
}

/// [`sampler_loop`] compiled for AVX-512, the build the engine runs its batches in.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn sampler_loop_avx512(dist: &Disturbance, rng: &Rng, runs: &[u64; BATCH]) -> [f64; BATCH] {
    sampler_loop(dist, rng, runs)
}

fn bench_sampler(c: &mut Criterion) {
    let dist = Disturbance::matched(Process::Gaussian {
        mean: 0.05,
        std: 0.01,
    });
    let rng = Rng::new(0);
    let runs: [u64; BATCH] = std::array::from_fn(|l| l as u64);
    #[cfg(target_arch = "x86_64")]
    let avx512 = std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("fma");
    let mut g = c.benchmark_group("sampler");
    g.throughput(Throughput::Elements((STEPS * BATCH) as u64));
    g.bench_function("gaussian_sampler_batch_2000_steps", |b| {
        b.iter(|| {
            #[cfg(target_arch = "x86_64")]
            if avx512 {
                // SAFETY: the CPU has these features, checked above.
                return black_box(unsafe { sampler_loop_avx512(&dist, &rng, &runs) });
            }
            black_box(sampler_loop(&dist, &rng, &runs))
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    bench_step,
    bench_run,
    bench_limited,
    bench_batch,
    bench_w1,
    bench_sampler
);
criterion_main!(benches);
