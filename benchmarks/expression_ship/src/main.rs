//! The ship of W1 as an `Expression` plant (the docstring of `sr.models.Expression`)
//! beside the built-in `ShipCourse`, per step, for instruction counts
//! (`valgrind --tool=callgrind target/release/expression_ship batch expr`) and native
//! timing. Prints the time per step and a checksum (the same bits before and after a
//! change that keeps them).
//!
//! `cargo run --release -- batch builtin|expr [REPS]`: a W1-like study of 256 runs x
//! 2000 steps on one thread through `monte_carlo` (+-5 % `T`, `K`, `alpha`;
//! `d = 0.05 + 0.01 n`), the median of REPS (default 1);
//! `-- simulate builtin|expr [REPS]`: `simulate` of 2000 steps (W1's law and reference,
//! `d = 0.05`), REPS runs (default 21), the median.
//! `-- batch|simulate both REPS`: the two plants alternated, REPS times each, the
//! medians and their ratio.

use std::time::Instant;

use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcPaper};
use smpc_rs::disturbance::{Disturbance, Process};
use smpc_rs::engine::Study;
use smpc_rs::montecarlo::{monte_carlo, RunControl};
use smpc_rs::plant::ExpressionPlant;
use smpc_rs::uncertainty::Uncertainty;
use smpc_rs::{simulate, BuiltinPlant, RunConfig, Scenario, Signal, Smpc};

const STEPS: usize = 2000;
const RUNS: usize = 256;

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

fn plant(which: &str) -> BuiltinPlant {
    match which {
        "builtin" => BuiltinPlant::new("ShipCourse", &[]).expect("ship"),
        "expr" => {
            let params = [("ts", 0.1), ("T", 114.64), ("K", 0.063), ("alpha", 30.0)]
                .iter()
                .map(|(n, v)| (n.to_string(), *v))
                .collect();
            BuiltinPlant::Expression(
                ExpressionPlant::new(
                    2,
                    0,
                    "(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
                    "ts^2*K/T",
                    &[],
                    "-ts^2*K/T",
                    params,
                )
                .expect("expression ship"),
            )
        }
        other => panic!("plant {other:?}: builtin or expr"),
    }
}

/// One W1-like study on one thread: seconds and a checksum of the metrics.
fn batch(ship: &BuiltinPlant) -> (f64, u64) {
    let law = w1_law();
    let reference = w1_reference(STEPS);
    let cfg = RunConfig {
        steps: STEPS,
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
        transient: STEPS / 2,
        ..cfg.scenario(ship).expect("scenario")
    };
    let study = Study {
        plant: ship,
        model: ship,
        controller: &law,
        scenario: &scenario,
    };
    let t = Instant::now();
    let out = monte_carlo(&study, 0, RUNS, &[], Some(1), &RunControl::default()).expect("study");
    let seconds = t.elapsed().as_secs_f64();
    let checksum = out.metrics.iter().fold(0u64, |h, m| {
        h.rotate_left(5) ^ m.rms_error.to_bits() ^ m.tv_u.to_bits().rotate_left(17)
    });
    (seconds / (RUNS * STEPS) as f64, checksum)
}

/// One `simulate` of 2000 steps: seconds and a checksum of the inputs.
fn single(ship: &BuiltinPlant) -> (f64, u64) {
    let law = w1_law();
    let reference = w1_reference(STEPS);
    let cfg = RunConfig {
        steps: STEPS,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.05),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let t = Instant::now();
    let run = simulate(ship, ship, &law, &cfg).expect("run");
    let seconds = t.elapsed().as_secs_f64();
    let checksum = run
        .u
        .iter()
        .chain(&run.y)
        .fold(0u64, |h, u| h.rotate_left(5) ^ u.to_bits());
    (seconds / STEPS as f64, checksum)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = args.first().map_or("batch", String::as_str);
    let which = args.get(1).map_or("expr", String::as_str);
    let run: fn(&BuiltinPlant) -> (f64, u64) = match mode {
        "batch" => batch,
        "simulate" => single,
        other => panic!("mode {other:?}: batch or simulate"),
    };
    let default_reps = if mode == "batch" { 1 } else { 21 };
    let reps: usize = args
        .get(2)
        .map_or(default_reps, |a| a.parse().expect("REPS"));
    if which == "both" {
        let (b, e) = (plant("builtin"), plant("expr"));
        let (mut tb, mut te) = (Vec::new(), Vec::new());
        let (mut cb, mut ce) = (0, 0);
        for _ in 0..reps {
            let (t, c) = run(&b);
            tb.push(t);
            cb = c;
            let (t, c) = run(&e);
            te.push(t);
            ce = c;
        }
        let (mb, me) = (median(tb), median(te));
        println!(
            "{mode}: builtin {:.3} ns/step (checksum {cb:016x}), expr {:.3} ns/step (checksum {ce:016x}), ratio {:.2}x (medians of {reps}, alternated)",
            mb * 1e9,
            me * 1e9,
            me / mb
        );
    } else {
        let ship = plant(which);
        let (mut times, mut checksum) = (Vec::new(), 0);
        for _ in 0..reps {
            let (t, c) = run(&ship);
            times.push(t);
            checksum = c;
        }
        println!(
            "{mode} {which}: median {:.3} ns/step (of {reps}); checksum {checksum:016x}",
            median(times) * 1e9
        );
    }
}
