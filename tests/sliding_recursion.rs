//! The law's algebra: with the exact model, `lambda = 0` and no bounds, the closed-loop
//! sliding variable obeys eq. (16), `s(k+1) = -gamma s(k) - sigma s_bar(k) + w(k)`,
//! and eq. (18), `s_bar(k) = w(k-1) - gamma s(k-1)`, with `w(k) = d_gain d(k)` the
//! matched disturbance, on every built-in plant, to rounding.

use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcPaper};
use smpc_rs::{simulate, BuiltinPlant, Plant, RunConfig, Signal, Smpc, Trajectory};

fn run(plant: &BuiltinPlant, gamma: f64, sigma: f64) -> Trajectory {
    let steps = 400;
    let reference: Vec<f64> = (0..steps + plant.r())
        .map(|k| 0.2 * (0.03 * k as f64).sin())
        .collect();
    let disturbance: Vec<f64> = (0..steps)
        .map(|k| 0.05 + 0.02 * (0.11 * k as f64).cos())
        .collect();
    let ctrl = SmpcPaper::selected_by(
        &Smpc::new(SmpcConfig {
            gamma,
            sigma,
            ..SmpcConfig::new(vec![-0.6])
        })
        .unwrap(),
    )
    .unwrap();
    let eta0 = vec![0.1; plant.eta_dim()];
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Samples(&disturbance),
        x0: &[0.1, -0.05],
        eta0: Some(&eta0),
        threshold: f64::INFINITY,
    };
    simulate(plant, plant, &ctrl, &cfg).unwrap()
}

fn plants() -> Vec<BuiltinPlant> {
    ["ShipCourse", "Manipulator", "InternalBenchmark"]
        .iter()
        .map(|k| BuiltinPlant::new(k, &[]).unwrap())
        .collect()
}

#[test]
#[allow(clippy::needless_range_loop)] // k indexes several series at k and k + 1
fn closed_loop_sliding_variable_obeys_eq_16_and_18() {
    for plant in plants() {
        for &(gamma, sigma) in &[(0.5, 0.5), (0.3, 0.0), (-0.4, 0.8), (0.9, 0.05)] {
            let tr = run(&plant, gamma, sigma);
            assert!(tr.divergence.is_none(), "{} diverged", plant.kind());
            let w: Vec<f64> = tr.d.iter().map(|d| plant.disturbance_gain() * d).collect();
            // Rounding scale: the largest state magnitude enters f, which the law cancels.
            let scale = tr.x.iter().fold(1e-3_f64, |m, v| m.max(v.abs()));
            let tol = 1e-12 * scale;
            assert_eq!(tr.s_bar[0], 0.0, "s_bar(0) = 0 by convention");
            for k in 0..tr.steps - 1 {
                let eq16 = -gamma * tr.s[k] - sigma * tr.s_bar[k] + w[k];
                assert!(
                    (tr.s[k + 1] - eq16).abs() <= tol,
                    "{} gamma={gamma} sigma={sigma} k={k}: s(k+1)={} eq16={eq16}",
                    plant.kind(),
                    tr.s[k + 1]
                );
                let eq18 = w[k] - gamma * tr.s[k];
                assert!(
                    (tr.s_bar[k + 1] - eq18).abs() <= tol,
                    "{} k={k}: eq. (18)",
                    plant.kind()
                );
            }
        }
    }
}

#[test]
fn sliding_variable_is_the_filter_of_the_tracking_error() {
    // s(k) = y~(k+1) + lambda_1 y~(k) for r = 2, computed from the recorded state.
    for plant in plants() {
        let tr = run(&plant, 0.5, 0.5);
        for k in 0..tr.steps {
            let (x1, x2) = (tr.x[2 * k], tr.x[2 * k + 1]);
            let yd0 = 0.2 * (0.03 * k as f64).sin();
            let yd1 = 0.2 * (0.03 * (k + 1) as f64).sin();
            let s = (x2 - yd1) - 0.6 * (x1 - yd0);
            assert!((tr.s[k] - s).abs() < 1e-14, "{} k={k}", plant.kind());
        }
    }
}

#[test]
fn divergence_is_flagged_not_raised() {
    // g = b0 + b1/(1+x1^2) = 0 everywhere: the law cannot divide by it.
    let plant = BuiltinPlant::new("InternalBenchmark", &[("b0", 0.0), ("b1", 0.0)]).unwrap();
    let ctrl = SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap()).unwrap();
    let cfg = RunConfig {
        steps: 10,
        reference: Signal::Constant(0.0),
        disturbance: Signal::Constant(0.0),
        x0: &[0.1, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let tr = simulate(&plant, &plant, &ctrl, &cfg).unwrap();
    assert_eq!(
        tr.divergence,
        Some((0, smpc_rs::DivergenceReason::InvalidGain))
    );
    assert!(tr.y.iter().all(|v| v.is_nan()));
    assert!(tr.d.iter().all(|&v| v == 0.0));
}

#[test]
fn a_study_of_a_plant_without_parameters_runs() {
    use smpc_rs::engine::Study;
    use smpc_rs::montecarlo::{monte_carlo, RunControl};
    use smpc_rs::plant::ExpressionPlant;
    let plant = BuiltinPlant::Expression(
        ExpressionPlant::new(2, 0, "0.5*x2", "1", &[], "1", Vec::new(), &[]).unwrap(),
    );
    let ctrl = SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap()).unwrap();
    let cfg = RunConfig {
        steps: 50,
        reference: Signal::Constant(0.1),
        disturbance: Signal::Constant(0.0),
        x0: &[0.0, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let scenario = cfg.scenario(&plant).unwrap();
    let study = Study {
        plant: &plant,
        model: &plant,
        controller: &ctrl,
        scenario: &scenario,
    };
    let out = monte_carlo(&study, 0, 37, &[], Some(1), &RunControl::default()).unwrap();
    assert_eq!(out.metrics.len(), 37);
    assert!(out.params.is_empty());
    assert!(out
        .metrics
        .iter()
        .all(|m| m.divergence.is_none() && m.rms_error.is_finite()));
}
