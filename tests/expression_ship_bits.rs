//! The `Expression` copy of the ship (the docstring of `sr.models.Expression`) gives the
//! bits it gave before the evaluator became an accumulator machine with fused
//! instructions: a recorded 2000-step `simulate`, its inputs and outputs folded into a
//! checksum taken with the stack machine (main at 60b4884), and a batch of lanes
//! against single runs.

use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcPaper};
use smpc_rs::engine::{run_batch, Study, Trajectory};
use smpc_rs::interrupt::Interrupt;
use smpc_rs::plant::ExpressionPlant;
use smpc_rs::{simulate, BuiltinPlant, RunConfig, Signal, Smpc};

const STEPS: usize = 2000;

fn ship() -> BuiltinPlant {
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

fn checksum(run: &Trajectory) -> u64 {
    run.u
        .iter()
        .chain(&run.y)
        .fold(0u64, |h, v| h.rotate_left(5) ^ v.to_bits())
}

#[test]
fn the_expression_ship_gives_the_bits_it_gave_before() {
    // W1's reference and law, d = 0.05 (benchmarks/expression_ship: `simulate expr`).
    let reference: Vec<f64> = (0..STEPS + 2)
        .map(|k| 0.1 * (2.0 * std::f64::consts::PI * k as f64 * 0.1 / 60.0).sin())
        .collect();
    let cfg = RunConfig {
        steps: STEPS,
        reference: Signal::Samples(&reference),
        disturbance: Signal::Constant(0.05),
        x0: &[-0.05, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let (plant, ctrl) = (ship(), law());
    let run = simulate(&plant, &plant, &ctrl, &cfg).unwrap();
    assert_eq!(checksum(&run), 0x6b6e_f878_5971_5e63);

    // The same run in every lane of a batch (its lanes evaluate the programs over
    // `Lanes<32>`), recorded: the same bits as the single run.
    let scenario = cfg.scenario(&plant).unwrap();
    let study = Study {
        plant: &plant,
        model: &plant,
        controller: &ctrl,
        scenario: &scenario,
    };
    let mut recorded: Vec<Trajectory> = (0..32)
        .map(|_| Trajectory::try_new(STEPS, 2, 0, Interrupt::NEVER).unwrap())
        .collect();
    let mut recorders: [Option<&mut Trajectory>; 32] = [const { None }; 32];
    for (slot, tr) in recorders.iter_mut().zip(recorded.iter_mut()) {
        *slot = Some(tr);
    }
    let distinct: [u64; 32] = std::array::from_fn(|l| l as u64);
    // A debug build's batch loop needs more than a test thread's stack.
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn_scoped(scope, || run_batch(&study, &distinct, &mut recorders))
            .unwrap()
            .join()
            .unwrap();
    });
    for tr in &recorded {
        assert_eq!(checksum(tr), checksum(&run));
    }
}
