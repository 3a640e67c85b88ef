//! An `Expression` copy of the ship against the built-in `ShipCourse`, side by side:
//! one batch of `BATCH` lanes (2000 steps, the studies' loop) and one recorded
//! 2000-step `simulate` (W1's law and reference; issue #21's target for a state-space
//! ship: at most 1.5x per step). Run with `cargo bench --bench expression`;
//! `benchmarks/expression_ship` is the same comparison for callgrind.

use criterion::{criterion_group, criterion_main, Criterion};
use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcPaper};
use smpc_rs::engine::{run_batch, Study, BATCH};
use smpc_rs::plant::ExpressionPlant;
use smpc_rs::{simulate, BuiltinPlant, RunConfig, Signal, Smpc};
use std::hint::black_box;

fn ship_expression() -> BuiltinPlant {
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
            &[],
        )
        .unwrap(),
    )
}

fn law() -> SmpcPaper {
    SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap()).unwrap()
}

fn plants() -> [(&'static str, BuiltinPlant); 2] {
    [
        (
            "builtin_ship",
            BuiltinPlant::new("ShipCourse", &[]).unwrap(),
        ),
        ("expression_ship", ship_expression()),
    ]
}

fn bench_batch(c: &mut Criterion) {
    let ctrl = law();
    let steps = 2000;
    let mut group = c.benchmark_group("batch_of_runs_2000_steps");
    for (name, plant) in plants() {
        let cfg = RunConfig {
            steps,
            reference: Signal::Constant(0.0),
            disturbance: Signal::Constant(0.05),
            x0: &[-0.05, 0.0],
            eta0: None,
            threshold: 1e6,
        };
        let scenario = cfg.scenario(&plant).unwrap();
        let study = Study {
            plant: &plant,
            model: &plant,
            controller: &ctrl,
            scenario: &scenario,
        };
        let runs: [u64; BATCH] = std::array::from_fn(|l| l as u64);
        group.bench_function(name, |b| {
            b.iter(|| black_box(run_batch(&study, &runs, &mut [const { None }; BATCH])))
        });
    }
    group.finish();
}

fn bench_simulate(c: &mut Criterion) {
    let ctrl = law();
    let steps = 2000;
    let reference: Vec<f64> = (0..steps + 2)
        .map(|k| 0.1 * (2.0 * std::f64::consts::PI * k as f64 * 0.1 / 60.0).sin())
        .collect();
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.05),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let mut group = c.benchmark_group("simulate_2000_steps");
    for (name, plant) in plants() {
        group.bench_function(name, |b| {
            b.iter(|| black_box(simulate(&plant, &plant, &ctrl, &cfg).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_batch, bench_simulate);
criterion_main!(benches);
