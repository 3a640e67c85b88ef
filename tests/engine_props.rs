//! Property tests of the engine step and the controller step with arbitrary floats (issue
//! #16): any bit pattern for the controller's parameters, the plant's parameters, the
//! initial state, the reference, the disturbance and the divergence threshold.
//!
//! - A controller or plant is built (`new`) or refused with an error: no panic.
//! - `simulate` returns an error, or a run whose entries are finite before its divergence
//!   step and NaN from it on (and a run without a divergence is finite throughout).
//! - A bound law's step returns finite inputs, or an error that leaves its state as it was.
//!
//! `PROPTEST_CASES` sets the number of cases per property (default 4096; docs/reliability.md
//! records a longer run).

use proptest::prelude::*;
use smpc_rs::control::{
    BuiltinController, ReachingLawConfig, ReachingLawSmc, SelectedLaw, SmpcConfig, SmpcHorizon,
    SmpcPaper, SmpcRate,
};
use smpc_rs::step_api::{BuiltinLaw, Preview};
use smpc_rs::{simulate, BuiltinPlant, Plant, RunConfig, Signal, Smpc, Trajectory};

/// Any double half the time (NaN, infinities, subnormals, huge), a moderate one otherwise.
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::num::f64::ANY,
        -2.0..2.0f64,
        prop::sample::select(vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            1e-300,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE
        ]),
    ]
}

/// A value in `valid` three times in four, any float otherwise (so that most cases build a
/// controller, and every parameter is hostile in some).
fn param(valid: std::ops::Range<f64>) -> impl Strategy<Value = f64> {
    prop_oneof![3 => valid, 1 => float()]
}

/// `None` half the time, else as [`param`].
fn optional(valid: std::ops::Range<f64>) -> impl Strategy<Value = Option<f64>> {
    prop::option::of(param(valid))
}

fn smpc_config() -> impl Strategy<Value = SmpcConfig> {
    (
        prop::collection::vec(param(-0.99..0.99), 1),
        (param(-0.99..0.99), param(0.0..0.99), param(0.0..1e-6)),
        (
            optional(-5.0..-1.0),
            optional(1.0..5.0),
            optional(0.01..1.0),
            optional(-1.0..-0.01),
        ),
        (
            param(-1.0..1.0),
            prop_oneof![3 => 1..=3i64, 1 => any::<i64>()],
            param(0.0..1.0),
            prop_oneof![1 => Just(0.0), 1 => param(0.0..1.99)],
        ),
    )
        .prop_map(
            |(
                lam,
                (gamma, sigma, weight),
                (u_min, u_max, du_max, du_min),
                (u_prev0, horizon, rate_weight, integral_gain),
            )| {
                SmpcConfig {
                    lam,
                    gamma,
                    sigma,
                    weight,
                    u_min,
                    u_max,
                    du_max,
                    du_min,
                    u_prev0,
                    horizon,
                    rate_weight,
                    integral_gain,
                }
            },
        )
}

fn reaching_config() -> impl Strategy<Value = ReachingLawConfig> {
    (
        prop::collection::vec(param(-0.99..0.99), 1),
        (
            param(0.01..5.0),
            param(0.0..0.1),
            param(0.01..0.1),
            optional(0.01..1.0),
        ),
        (
            optional(-5.0..-1.0),
            optional(1.0..5.0),
            optional(0.01..1.0),
            optional(-1.0..-0.01),
            param(-1.0..1.0),
        ),
    )
        .prop_map(
            |(lam, (q, eps, ts, phi), (u_min, u_max, du_max, du_min, u_prev0))| ReachingLawConfig {
                lam,
                q,
                eps,
                ts,
                u_min,
                u_max,
                phi,
                du_max,
                du_min,
                u_prev0,
            },
        )
}

/// A built-in plant of relative degree 2, one parameter set to an arbitrary float (or an error).
fn plant() -> impl Strategy<Value = Option<BuiltinPlant>> {
    (0usize..4, 0usize..5, float(), any::<bool>()).prop_map(|(kind, param, value, change)| {
        let kind = [
            "ShipCourse",
            "Manipulator",
            "InternalBenchmark",
            "NonMinimumPhase",
        ][kind];
        let nominal = BuiltinPlant::new(kind, &[]).expect("the defaults are valid");
        if !change {
            return Some(nominal);
        }
        let names = nominal.param_names().to_vec();
        let name = &names[param % names.len()];
        BuiltinPlant::new(kind, &[(&name[..], value)]).ok()
    })
}

/// The invariants of a run: finite entries before the divergence step, NaN from it on.
///
/// One exception, by design (docs/reliability.md, "Kept as is"): a sliding variable `s` or
/// `s_bar` that overflows to infinity while the state and the applied input stay finite (a
/// reference sample near `f64::MAX`, the law's infinite input clipped by a bound or a rate
/// limit) does not stop the run; it is allowed here only when a reference sample, a state
/// or an input of the run is beyond 1e300.
fn check(tr: &Trajectory, reference: &[f64]) {
    let valid = tr.divergence.map_or(tr.steps, |(k, _)| k);
    assert!(valid <= tr.steps);
    let (r, m) = (tr.r, tr.eta_dim);
    let near_overflow = |k: usize| {
        reference.iter().take(k + r + 1).any(|v| v.abs() > 1e300)
            || tr.x[..(k + 1) * r].iter().any(|v| v.abs() > 1e300)
            || tr.u[..=k].iter().any(|v| v.abs() > 1e300)
    };
    for k in 0..tr.steps {
        let sliding = [tr.s[k], tr.s_bar[k]];
        let values = [tr.y[k], tr.u[k]]
            .into_iter()
            .chain(tr.x[k * r..(k + 1) * r].iter().copied())
            .chain(tr.eta[k * m..(k + 1) * m].iter().copied());
        for v in values {
            if k < valid {
                assert!(v.is_finite(), "step {k} of {valid} valid steps: {v}");
            } else {
                assert!(v.is_nan(), "step {k}, after the divergence at {valid}: {v}");
            }
        }
        for v in sliding {
            if k < valid {
                assert!(
                    v.is_finite() || (v.is_infinite() && near_overflow(k)),
                    "step {k} of {valid}: s or s_bar {v}"
                );
            } else {
                assert!(v.is_nan(), "step {k}, after the divergence at {valid}: {v}");
            }
        }
    }
}

fn run<C: smpc_rs::control::Controller>(
    plant: &BuiltinPlant,
    ctrl: &C,
    steps: usize,
    x0: &[f64],
    reference: &[f64],
    disturbance: f64,
    threshold: f64,
) {
    let eta0 = vec![0.1; Plant::<f64>::eta_dim(plant)];
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(reference),
        disturbance: Signal::Constant(disturbance),
        x0,
        eta0: Some(&eta0),
        threshold,
    };
    if let Ok(tr) = simulate(plant, plant, ctrl, &cfg) {
        check(&tr, reference);
    }
}

fn step_law(
    ctrl: BuiltinController,
    plant: BuiltinPlant,
    lanes: usize,
    samples: &[(Vec<f64>, f64)],
) {
    let (r, m) = (Plant::<f64>::r(&plant), Plant::<f64>::eta_dim(&plant));
    let Ok(mut law) = BuiltinLaw::new(ctrl, plant, lanes) else {
        return;
    };
    let mut u: Vec<f64> = vec![0.0; lanes];
    let eta = vec![0.2; lanes * m];
    for (xi, reference) in samples {
        let xi: Vec<f64> = xi.iter().cycle().take(lanes * r).copied().collect();
        let before = law.state();
        match law.step(&xi, &eta, Preview::Constant(*reference), &mut u) {
            Ok(()) => assert!(u.iter().all(|v: &f64| v.is_finite()), "{u:?}"),
            Err(_) => assert_eq!(law.state(), before, "a failed step changed the law"),
        }
    }
}

/// Cases per property: `PROPTEST_CASES`, else 4096 (a case costs ~0.1 ms in a quick build;
/// 256 did not find the overflow excluded in [`check`], 100,000 did).
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4096)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn smpc_with_arbitrary_floats_runs_or_refuses(
        config in smpc_config(),
        plant in plant(),
        steps in 1usize..20,
        x0 in prop::collection::vec(float(), 2),
        reference in prop::collection::vec(float(), 22),
        disturbance in float(),
        threshold in prop_oneof![Just(f64::INFINITY), float()],
        lanes in 1usize..11,
        samples in prop::collection::vec((prop::collection::vec(float(), 2), float()), 1..6),
    ) {
        let (Ok(ctrl), Some(plant)) = (Smpc::new(config), plant) else {
            return Ok(());
        };
        // The law the parameters select, as the registry's dispatch runs it.
        if let Some(law) = SmpcHorizon::selected_by(&ctrl) {
            run(&plant, &law, steps, &x0, &reference, disturbance, threshold);
        } else if let Some(law) = SmpcRate::selected_by(&ctrl) {
            run(&plant, &law, steps, &x0, &reference, disturbance, threshold);
        } else {
            let law = SmpcPaper::selected_by(&ctrl).expect("one of the three laws");
            run(&plant, &law, steps, &x0, &reference, disturbance, threshold);
        }
        step_law(ctrl.into(), plant, lanes, &samples);
    }

    #[test]
    fn the_reaching_law_with_arbitrary_floats_runs_or_refuses(
        config in reaching_config(),
        plant in plant(),
        steps in 1usize..20,
        x0 in prop::collection::vec(float(), 2),
        reference in prop::collection::vec(float(), 22),
        disturbance in float(),
        threshold in prop_oneof![Just(f64::INFINITY), float()],
        lanes in 1usize..11,
        samples in prop::collection::vec((prop::collection::vec(float(), 2), float()), 1..6),
    ) {
        let (Ok(ctrl), Some(plant)) = (ReachingLawSmc::new(config), plant) else {
            return Ok(());
        };
        run(&plant, &ctrl, steps, &x0, &reference, disturbance, threshold);
        step_law(ctrl.into(), plant, lanes, &samples);
    }
}

/// The generators reach the interesting part: a good share of the configurations build.
#[test]
fn valid_configurations_are_generated() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let built = (0..400)
        .filter(|_| {
            let config = smpc_config()
                .new_tree(&mut runner)
                .expect("a tree")
                .current();
            Smpc::new(config).is_ok()
        })
        .count();
    assert!(built >= 40, "only {built} of 400 configurations were valid");
}
