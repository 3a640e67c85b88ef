//! Criterion benchmarks of the core: one SMPC step and one closed-loop run of the
//! paper's ship example. Run with `cargo bench`.

use criterion::{criterion_group, criterion_main, Criterion};
use smpc_rs::control::{Controller, InputBounds, Observation};
use smpc_rs::{simulate, BuiltinPlant, RunConfig, ShipCourse, Signal, Smpc};
use std::hint::black_box;

fn ship_controller() -> Smpc {
    Smpc::new(vec![-0.5], 0.5, 0.5, 0.0, InputBounds::unbounded()).unwrap()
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
            };
            black_box(ctrl.step(&ship, &mut memory, &obs))
        })
    });
}

fn bench_run(c: &mut Criterion) {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = ship_controller();
    let steps = 2000;
    let ts = ShipCourse::default().ts;
    let reference: Vec<f64> = (0..steps + 2)
        .map(|k| 0.1 * (2.0 * std::f64::consts::PI * k as f64 * ts / 60.0).sin())
        .collect();
    c.bench_function("simulate_ship_2000_steps", |b| {
        b.iter(|| {
            let cfg = RunConfig {
                steps,
                reference: Signal::Samples(&reference),
                disturbance: Signal::Constant(0.05),
                x0: &[-0.05, 0.0],
                eta0: None,
                threshold: f64::INFINITY,
            };
            black_box(simulate(&ship, &ship, &ctrl, &cfg).unwrap())
        })
    });
}

criterion_group!(benches, bench_step, bench_run);
criterion_main!(benches);
