//! One EKF step (predict with the exact Jacobian, update in Joseph form) on the paper's
//! ship with its disturbance state, as `ShipCourse` and as the `StateSpace` ship ODE with
//! RK4 (4 substeps): issue #22's budget is 20 us per step with the estimator. Run with
//! `cargo bench --bench ekf`.

use criterion::{criterion_group, criterion_main, Criterion};
use smpc_rs::estimation::{Ekf, EkfConfig};
use smpc_rs::plant::{Integration, StateSpaceEquations, StateSpacePlant};
use smpc_rs::BuiltinPlant;
use std::hint::black_box;

fn ship_ode() -> BuiltinPlant {
    let equations = StateSpaceEquations {
        states: vec!["psi".into(), "r".into()],
        lets: vec![],
        dynamics: vec![
            "eta2".into(),
            "(par2*(eta3 - eta4) - eta2 - par3*eta2^3)/par1".into(),
        ],
        coordinates: vec!["eta1".into(), "eta1 + 0.1*eta2".into()],
        f: "eta1 + 0.2*eta2 - 0.01*(eta2 + par3*eta2^3)/par1".into(),
        g: "0.01*par2/par1".into(),
        dgain: "-0.01*par2/par1".into(),
        ts: 0.1,
        integration: Integration::Rk4 { substeps: 4 },
        uses_d: true,
    };
    let params = vec![
        ("T".into(), 114.64),
        ("K".into(), 0.063),
        ("alpha".into(), 30.0),
    ];
    BuiltinPlant::StateSpace(StateSpacePlant::new(equations, params).unwrap())
}

fn bench(c: &mut Criterion) {
    let plants = [
        ("ship", BuiltinPlant::new("ShipCourse", &[]).unwrap()),
        ("statespace_ship_rk4", ship_ode()),
    ];
    for (name, plant) in plants {
        let config = EkfConfig {
            process_noise: vec![1e-10, 0.0, 0.0, 0.0, 1e-8, 0.0, 0.0, 0.0, 1e-8],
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
        c.bench_function(&format!("ekf_step_{name}"), |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let y = 1e-3 * f64::from(k % 7);
                ekf.step(black_box(&[y]), black_box(Some(0.01))).unwrap();
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
