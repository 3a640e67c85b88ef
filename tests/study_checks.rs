//! `montecarlo::check` is what `monte_carlo` checks before it runs: the same error for
//! every argument it refuses, and `Ok` for a study it runs (the distributed helpers call it
//! through the bindings before submitting anything).

use smpc_rs::control::{SelectedLaw, Smpc, SmpcConfig, SmpcPaper};
use smpc_rs::engine::Study;
use smpc_rs::montecarlo::{check, monte_carlo, RunControl};
use smpc_rs::plant::BuiltinPlant;
use smpc_rs::scenario::Signal;
use smpc_rs::sim::RunConfig;

fn smpc(lam: Vec<f64>) -> SmpcPaper {
    SmpcPaper::selected_by(&Smpc::new(SmpcConfig::new(lam)).unwrap()).unwrap()
}

/// A study's run arguments, and the start of the message refusing them.
struct Call<'a> {
    ctrl: &'a SmpcPaper,
    first_run: u64,
    runs: usize,
    record: &'a [u64],
    threads: Option<usize>,
    message: &'a str,
}

impl<'a> Call<'a> {
    fn new(
        ctrl: &'a SmpcPaper,
        first_run: u64,
        runs: usize,
        record: &'a [u64],
        threads: Option<usize>,
        message: &'a str,
    ) -> Self {
        Call {
            ctrl,
            first_run,
            runs,
            record,
            threads,
            message,
        }
    }
}

#[test]
fn check_refuses_what_monte_carlo_refuses_and_passes_what_it_runs() {
    let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let (good, mismatched) = (smpc(vec![-0.5]), smpc(vec![-0.5, 0.1]));
    let cfg = RunConfig {
        steps: 40,
        reference: Signal::Constant(0.1),
        disturbance: Signal::Constant(0.0),
        x0: &[0.0, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let scenario = cfg.scenario(&plant).unwrap();
    let study = |ctrl| Study {
        plant: &plant,
        model: &plant,
        controller: ctrl,
        scenario: &scenario,
    };
    let refused = [
        Call::new(&good, 0, 0, &[], None, "runs must be an integer >= 1"),
        Call::new(
            &good,
            u64::MAX - 3,
            5,
            &[],
            None,
            "first_run must be such that first_run + runs fits in 64 bits",
        ),
        Call::new(
            &good,
            10,
            5,
            &[12, 15],
            None,
            "record must be run indices in [first_run, first_run + runs) = [10, 15), got 15",
        ),
        Call::new(
            &good,
            10,
            5,
            &[9],
            None,
            "record must be run indices in [first_run, first_run + runs) = [10, 15), got 9",
        ),
        Call::new(
            &good,
            0,
            5,
            &[],
            Some(0),
            "threads must be an integer >= 1 or None (all cores)",
        ),
        Call::new(&mismatched, 0, 5, &[], None, "lam has length 2"),
    ];
    for c in refused {
        let s = study(c.ctrl);
        let checked = check(&s, c.first_run, c.runs, c.record, c.threads).unwrap_err();
        let ran = monte_carlo(
            &s,
            c.first_run,
            c.runs,
            c.record,
            c.threads,
            &RunControl::default(),
        )
        .unwrap_err();
        assert_eq!(checked, ran);
        assert!(checked.to_string().starts_with(c.message), "{checked}");
    }
    let s = study(&good);
    check(&s, 10, 5, &[10, 14], Some(1)).unwrap();
    let out = monte_carlo(&s, 10, 5, &[10, 14], Some(1), &RunControl::default()).unwrap();
    assert_eq!(out.metrics.len(), 5);
    assert_eq!(
        out.trajectories.iter().map(|t| t.0).collect::<Vec<_>>(),
        [10, 14]
    );
}
