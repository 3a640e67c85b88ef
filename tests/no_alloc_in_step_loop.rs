//! The step loop allocates nothing: a run of 10 steps and a run of 10,000 steps make
//! the same number of heap allocations (all of them before the loop).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcHorizon, SmpcPaper};
use smpc_rs::disturbance::{Disturbance, Process};
use smpc_rs::engine::{run_batch, Study, BATCH};
use smpc_rs::step_api::{BoundLaw, Preview};
use smpc_rs::uncertainty::Uncertainty;
use smpc_rs::{simulate, BuiltinPlant, Plant, RunConfig, Scenario, Signal, Smpc};

struct Counting;

thread_local! {
    // Per thread, so that tests running in parallel do not count each other's allocations.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_for(plant: &BuiltinPlant, steps: usize) -> usize {
    let ctrl = SmpcPaper::selected_by(
        &Smpc::new(SmpcConfig {
            u_min: Some(-1.0),
            u_max: Some(1.0),
            ..SmpcConfig::new(vec![-0.5])
        })
        .unwrap(),
    )
    .unwrap();
    let reference: Vec<f64> = (0..steps + 2).map(|k| (k as f64 * 0.01).sin()).collect();
    let eta0 = vec![0.1; plant.eta_dim()];
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.05),
        x0: &[0.1, 0.0],
        eta0: Some(&eta0),
        threshold: f64::INFINITY,
    };
    let before = ALLOCATIONS.with(Cell::get);
    let tr = simulate(plant, plant, &ctrl, &cfg).unwrap();
    let after = ALLOCATIONS.with(Cell::get);
    assert!(tr.divergence.is_none());
    after - before
}

#[test]
fn expression_plants_allocate_nothing_in_the_loop_either() {
    let params = vec![("a".to_owned(), 0.5), ("b".to_owned(), 0.2)];
    let plant = BuiltinPlant::Expression(
        smpc_rs::plant::ExpressionPlant::new(
            2,
            1,
            "(a/b)*sin(x1) + b*x2^2 + 0.1*tanh(eta1)",
            "1 + a/(1 + x1^2)",
            &["0.5*eta1 + b*x2".to_owned()],
            "a*b",
            params,
            &[],
        )
        .unwrap(),
    );
    assert_eq!(allocations_for(&plant, 10), allocations_for(&plant, 10_000));
}

#[test]
fn allocation_count_does_not_grow_with_steps() {
    for kind in BuiltinPlant::KINDS {
        // A stable internal dynamics for the non-minimum-phase plant, so the long run runs through.
        let stable: &[(&str, f64)] = if *kind == "NonMinimumPhase" {
            &[("c", 0.5)]
        } else {
            &[]
        };
        let plant = BuiltinPlant::new(kind, stable).unwrap();
        let short = allocations_for(&plant, 10);
        let long = allocations_for(&plant, 10_000);
        assert_eq!(short, long, "{kind}: allocations inside the step loop");
        assert!(short > 0, "the counter works");
    }
}

/// Allocations of one W1-like batch of `BATCH` runs (drawn parameters, Gaussian
/// disturbance: the Monte Carlo path, whose metrics are taken in blocks).
fn batch_allocations_for(steps: usize) -> usize {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(vec![-0.5])).unwrap()).unwrap();
    let reference: Vec<f64> = (0..steps + 2)
        .map(|k| 0.1 * (k as f64 * 0.01).sin())
        .collect();
    let cfg = RunConfig {
        steps,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.0),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: 1e6,
    };
    let gaussian = Process::Gaussian {
        mean: 0.05,
        std: 0.01,
    };
    let scenario = Scenario {
        disturbance: Disturbance::matched(gaussian),
        // T, K and alpha drawn per run.
        uncertainty: (1..4).map(|p| (p, Uncertainty::Uniform(0.05))).collect(),
        transient: steps / 2,
        ..cfg.scenario(&ship).unwrap()
    };
    let study = Study {
        plant: &ship,
        model: &ship,
        controller: &ctrl,
        scenario: &scenario,
    };
    let runs: [u64; BATCH] = std::array::from_fn(|l| l as u64);
    let before = ALLOCATIONS.with(Cell::get);
    let out = run_batch::<SmpcPaper, BATCH>(&study, &runs, &mut [const { None }; BATCH]);
    let after = ALLOCATIONS.with(Cell::get);
    assert!(out
        .metrics
        .iter()
        .all(|m| m.divergence.is_none() && m.rms_error.is_finite()));
    after - before
}

#[test]
fn batches_allocate_nothing_in_the_loop() {
    // On a thread with a large stack: a test build inlines the 32-lane loop into one
    // frame larger than a test thread's 2 MiB.
    let (short, long) = std::thread::Builder::new()
        .stack_size(32 << 20)
        .spawn(|| (batch_allocations_for(10), batch_allocations_for(10_000)))
        .unwrap()
        .join()
        .unwrap();
    assert_eq!(short, long, "allocations inside the batch loop");
    assert!(short > 0, "the counter works");
}

/// Allocations of `steps` steps of a bound law (the step API) after its first step, for
/// a single law and a batch of 16 lanes on the ship: none.
fn bound_law_allocations(lanes: usize, steps: usize) -> usize {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let ctrl = SmpcPaper::selected_by(
        &Smpc::new(SmpcConfig {
            u_min: Some(-0.6),
            u_max: Some(0.6),
            ..SmpcConfig::new(vec![-0.5])
        })
        .unwrap(),
    )
    .unwrap();
    let mut law = BoundLaw::new(ctrl, ship, lanes).unwrap();
    let xi: Vec<f64> = (0..2 * lanes).map(|i| 0.001 * i as f64).collect();
    let preview = [0.1, 0.1, 0.1];
    let mut u = vec![0.0; lanes];
    law.step(&xi, &[], Preview::Shared(&preview), &mut u)
        .unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    for _ in 0..steps {
        law.step(&xi, &[], Preview::Shared(&preview), &mut u)
            .unwrap();
    }
    let after = ALLOCATIONS.with(Cell::get);
    assert!(u.iter().all(|v| v.is_finite()) && law.k() == steps as u64 + 1);
    after - before
}

#[test]
fn bound_law_steps_allocate_nothing() {
    for lanes in [1, 16] {
        assert_eq!(bound_law_allocations(lanes, 1000), 0, "{lanes} lane(s)");
    }
}

/// The horizon law of scenario S2 (the ship at `ts = 1 s`, rudder stops and rate, 25 steps
/// planned): the plan, the rollout's buffers and the per-thread workspace of the QPs grow
/// on the first step and are reused after it. The law `horizon = 25` selects, as the
/// registry's dispatch runs it.
fn horizon_law() -> SmpcHorizon {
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
        horizon: 25,
        rate_weight: 0.0,
        integral_gain: 0.0,
    })
    .unwrap();
    SmpcHorizon::selected_by(&smpc).expect("horizon 25 selects the horizon law")
}

/// Allocations of one S2 run of `steps` steps through `simulate`.
fn horizon_allocations_for(steps: usize) -> usize {
    let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
    let ctrl = horizon_law();
    let cfg = RunConfig {
        steps,
        reference: Signal::Constant(0.2),
        disturbance: Signal::Constant(0.05),
        x0: &[0.0, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let before = ALLOCATIONS.with(Cell::get);
    let tr = simulate(&ship, &ship, &ctrl, &cfg).unwrap();
    let after = ALLOCATIONS.with(Cell::get);
    assert!(tr.divergence.is_none() && tr.u.iter().all(|u| u.is_finite()));
    after - before
}

#[test]
fn horizon_law_allocates_nothing_in_the_loop() {
    // The first run on this thread grows its QP workspace; the runs measured reuse it.
    horizon_allocations_for(1);
    // 600 steps: the manoeuvre (limits entering and leaving the working sets) and the
    // steady state.
    let (short, long) = (horizon_allocations_for(10), horizon_allocations_for(600));
    assert_eq!(short, long, "allocations inside the step loop");
    assert!(short > 0, "the counter works");
}

/// Allocations of a batch of `BATCH` S2 runs with drawn `T`, `K` (the Monte Carlo path).
fn horizon_batch_allocations_for(steps: usize) -> usize {
    let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
    let ctrl = horizon_law();
    let cfg = RunConfig {
        steps,
        reference: Signal::Constant(0.2),
        disturbance: Signal::Constant(0.05),
        x0: &[0.0, 0.0],
        eta0: None,
        threshold: 1e6,
    };
    let scenario = Scenario {
        uncertainty: (1..3).map(|p| (p, Uncertainty::Uniform(0.1))).collect(),
        transient: steps / 2,
        ..cfg.scenario(&ship).unwrap()
    };
    let study = Study {
        plant: &ship,
        model: &ship,
        controller: &ctrl,
        scenario: &scenario,
    };
    let runs: [u64; BATCH] = std::array::from_fn(|l| l as u64);
    let before = ALLOCATIONS.with(Cell::get);
    let out = run_batch::<SmpcHorizon, BATCH>(&study, &runs, &mut [const { None }; BATCH]);
    let after = ALLOCATIONS.with(Cell::get);
    assert!(out.metrics.iter().all(|m| m.divergence.is_none()));
    after - before
}

#[test]
fn horizon_batches_allocate_nothing_in_the_loop() {
    let (short, long) = std::thread::Builder::new()
        .stack_size(32 << 20)
        .spawn(|| {
            horizon_batch_allocations_for(1);
            (
                horizon_batch_allocations_for(10),
                horizon_batch_allocations_for(120),
            )
        })
        .unwrap()
        .join()
        .unwrap();
    assert_eq!(short, long, "allocations inside the batch loop");
    assert!(short > 0, "the counter works");
}

#[test]
fn horizon_bound_law_steps_allocate_nothing() {
    let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
    for lanes in [1, 16] {
        let mut law = BoundLaw::new(horizon_law(), ship.clone(), lanes).unwrap();
        let xi: Vec<f64> = (0..2 * lanes).map(|i| 0.001 * i as f64).collect();
        let preview = [0.2, 0.2, 0.2];
        let mut u = vec![0.0; lanes];
        // Two steps first: the law steps from one memory into the other and swaps them,
        // and each grows its plan's buffers once.
        for _ in 0..2 {
            law.step(&xi, &[], Preview::Shared(&preview), &mut u)
                .unwrap();
        }
        let before = ALLOCATIONS.with(Cell::get);
        for _ in 0..200 {
            law.step(&xi, &[], Preview::Shared(&preview), &mut u)
                .unwrap();
        }
        let after = ALLOCATIONS.with(Cell::get);
        assert!(u.iter().all(|v| v.is_finite()) && law.k() == 202);
        assert_eq!(after - before, 0, "{lanes} lane(s)");
    }
}
