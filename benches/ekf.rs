//! One EKF step (predict with the exact Jacobian, update in Joseph form) on the paper's
//! ship with its disturbance state: issue #22's budget is 20 us per step with the
//! estimator. Run with `cargo bench --bench ekf`.

use criterion::{criterion_group, criterion_main, Criterion};
use smpc_rs::estimation::{Ekf, EkfConfig};
use smpc_rs::BuiltinPlant;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let config = EkfConfig {
        process_noise: vec![0.0, 0.0, 0.0, 0.0, 1e-12, 0.0, 0.0, 0.0, 1e-12],
        measurement_noise: vec![7.6e-7],
        x0: None,
        d0: 0.0,
        p0: None,
        disturbance: true,
        measured: vec![],
    };
    let mut ekf = Ekf::new(&plant, config).unwrap();
    ekf.step(&[0.0], None).unwrap();
    let mut k = 0u32;
    c.bench_function("ekf_step_ship", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let y = [1e-3 * f64::from(k % 7)];
            ekf.step(black_box(&y), black_box(Some(0.01))).unwrap();
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
