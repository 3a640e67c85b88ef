//! Scenario S2's horizon law (the paper's ship at ts = 1 s, a 0.2 rad course change,
//! d = 0.05, rudder +-35 deg and +-2.32 deg/s, 1200 s; `smpc_rs.apps.constrained.HORIZON_LAW`:
//! Lambda = -0.9, gamma = sigma = 0, N = 25) through `smpc_rs::simulate`, for instruction
//! counts (`valgrind --tool=callgrind target/release/horizon_s2 1`) and native timing
//! (`cargo run --release -- 21`: the median of 21 runs). Prints the time per step and a
//! checksum of the inputs (the same bits before and after a change that keeps them).
//!
//! `cargo run --release -- REPS [N]` (defaults 21, 25); `-- paper REPS`: the paper's law
//! instead (criterion's `simulate_ship_2000_steps`: the ship at ts = 0.1 s, Lambda = -0.5,
//! gamma = sigma = 0.5, W1's reference, 2000 steps), to check that the horizon law's code
//! costs the default law nothing; `-- batch`: a W1-like study of 256 runs x 2000 steps on
//! one thread (+-5 % `T`, `K`, `alpha`; `d = 0.05 + 0.01 n`), the studies' loop.

use std::time::Instant;

use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcHorizon, SmpcPaper};
use smpc_rs::disturbance::{Disturbance, Process};
use smpc_rs::engine::Study;
use smpc_rs::montecarlo::{monte_carlo, RunControl};
use smpc_rs::uncertainty::Uncertainty;
use smpc_rs::{simulate, BuiltinPlant, RunConfig, Scenario, Signal, Smpc};

/// W1's reference: `0.1 sin(2 pi k ts / 60 s)` at ts = 0.1 s, `steps + 2` samples.
fn w1_reference(steps: usize) -> Vec<f64> {
    (0..steps + 2)
        .map(|k| 0.1 * (2.0 * std::f64::consts::PI * k as f64 * 0.1 / 60.0).sin())
        .collect()
}

/// The paper's law of W1 (`Lambda = -0.5`, `gamma = sigma = 0.5`, unbounded).
fn w1_law() -> SmpcPaper {
    SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(vec![-0.5])).expect("law")).unwrap()
}

/// A W1-like study on one thread: the time per run-step and a checksum of the metrics.
fn batch() {
    let ship = BuiltinPlant::new("ShipCourse", &[]).expect("ship");
    let law = w1_law();
    let (steps, runs) = (2000, 256);
    let reference = w1_reference(steps);
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.0),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: 1e6,
    };
    let scenario = Scenario {
        disturbance: Disturbance::matched(Process::Gaussian {
            mean: 0.05,
            std: 0.01,
        }),
        uncertainty: (1..4).map(|p| (p, Uncertainty::Uniform(0.05))).collect(),
        transient: steps / 2,
        ..cfg.scenario(&ship).expect("scenario")
    };
    let study = Study {
        plant: &ship,
        model: &ship,
        controller: &law,
        scenario: &scenario,
    };
    let t = Instant::now();
    let out = monte_carlo(&study, 0, runs, &[], Some(1), &RunControl::default()).expect("study");
    let seconds = t.elapsed().as_secs_f64();
    let checksum = out
        .metrics
        .iter()
        .fold(0u64, |h, m| h.rotate_left(5) ^ m.rms_error.to_bits());
    println!(
        "batch: {:.3} ns per run-step ({runs} runs x {steps} steps, 1 thread); rms_error checksum {checksum:016x}",
        seconds * 1e9 / (runs * steps) as f64
    );
}

/// The paper's law on W1's ship, `reps` runs of 2000 steps.
fn paper(reps: usize) {
    let ship = BuiltinPlant::new("ShipCourse", &[]).expect("ship");
    let law = w1_law();
    let steps = 2000;
    let reference = w1_reference(steps);
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.05),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let mut times = Vec::with_capacity(reps);
    let mut checksum = 0u64;
    for _ in 0..reps {
        let t = Instant::now();
        let run = simulate(&ship, &ship, &law, &cfg).expect("run");
        times.push(t.elapsed().as_secs_f64());
        checksum = run
            .u
            .iter()
            .fold(0u64, |h, u| h.rotate_left(5) ^ u.to_bits());
    }
    times.sort_by(f64::total_cmp);
    println!(
        "paper law: median {:.2} us per run of {steps} steps, min {:.2} (of {reps}); u checksum {checksum:016x}",
        times[reps / 2] * 1e6,
        times[0] * 1e6
    );
}

fn main() {
    let mut args = std::env::args().skip(1).peekable();
    match args.peek().map(String::as_str) {
        Some("paper") => {
            args.next();
            return paper(args.next().map_or(21, |a| a.parse().expect("REPS")));
        }
        Some("batch") => return batch(),
        _ => {}
    }
    let reps: usize = args.next().map_or(21, |a| a.parse().expect("REPS"));
    let n: i64 = args.next().map_or(25, |a| a.parse().expect("N"));
    let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).expect("ship");
    let (rudder, rate) = (35f64.to_radians(), 2.32f64.to_radians());
    let smpc = Smpc::new(SmpcConfig {
        lam: vec![-0.9],
        gamma: 0.0,
        sigma: 0.0,
        weight: 0.0,
        u_min: Some(-rudder),
        u_max: Some(rudder),
        du_max: Some(rate),
        du_min: None,
        u_prev0: 0.0,
        horizon: n,
        rate_weight: 0.0,
    })
    .expect("law");
    // The law `horizon = n` selects, as the registry's dispatch runs it.
    let law = SmpcHorizon::selected_by(&smpc).expect("horizon > 1");
    let steps = 1200;
    let cfg = RunConfig {
        steps,
        reference: Signal::Constant(0.2),
        disturbance: Signal::Constant(0.05),
        x0: &[0.0, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let mut times = Vec::with_capacity(reps);
    let mut run = None;
    for _ in 0..reps {
        let t = Instant::now();
        run = Some(simulate(&ship, &ship, &law, &cfg).expect("run"));
        times.push(t.elapsed().as_secs_f64());
    }
    let run = run.expect("reps >= 1");
    times.sort_by(f64::total_cmp);
    let checksum = run
        .u
        .iter()
        .fold(0u64, |h, u| h.rotate_left(5) ^ u.to_bits());
    let iae: f64 = run.y.iter().map(|y| (y - 0.2).abs()).sum();
    println!(
        "N = {n}: median {:.2} us/step, min {:.2} (of {reps}); IAE {iae:.6}; u checksum {checksum:016x}",
        times[reps / 2] / steps as f64 * 1e6,
        times[0] / steps as f64 * 1e6,
    );
}
