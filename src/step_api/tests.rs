//! A batch against single laws, bit for bit, and a checkpoint continuing a batch.

use super::*;
use crate::control::registry::fixtures::paper;
use crate::control::{Smpc, SmpcConfig, SmpcPaper};

fn smpc() -> SmpcPaper {
    paper(
        &Smpc::new(SmpcConfig {
            gamma: 0.4,
            sigma: 0.3,
            weight: 0.01,
            u_min: Some(-2.0),
            u_max: Some(2.0),
            ..SmpcConfig::new(vec![-0.6])
        })
        .unwrap(),
    )
}

/// Lane `l` of a batch (groups of 8 and single lanes) is a single law fed lane `l`'s
/// data, bit for bit; a checkpoint continues the batch exactly.
#[test]
fn batch_lanes_are_single_laws_and_checkpoints_continue() {
    let model = BuiltinPlant::new("InternalBenchmark", &[]).unwrap();
    let n = 2 * GROUP + 3;
    let mut batch = BoundLaw::new(smpc(), model.clone(), n).unwrap();
    let mut singles: Vec<_> = (0..n)
        .map(|_| BoundLaw::new(smpc(), model.clone(), 1).unwrap())
        .collect();
    let data = |k: usize, i: usize| ((k * 31 + i * 7) % 23) as f64 / 23.0 - 0.5;
    let mut saved = None;
    for k in 0..12 {
        let xi: Vec<f64> = (0..2 * n).map(|i| 0.3 * data(k, i)).collect();
        let eta: Vec<f64> = (0..2 * n).map(|i| 0.2 * data(k + 5, i)).collect();
        let preview: Vec<f64> = (0..3 * n).map(|i| 0.1 * data(k + 9, i)).collect();
        let mut u = vec![0.0; n];
        batch
            .step(
                &xi,
                &eta,
                Preview::PerLane {
                    samples: &preview,
                    stride: 3,
                },
                &mut u,
            )
            .unwrap();
        for (l, law) in singles.iter_mut().enumerate() {
            let mut one = [0.0];
            let p = Preview::Shared(&preview[3 * l..3 * l + 3]);
            law.step(&xi[2 * l..2 * l + 2], &eta[2 * l..2 * l + 2], p, &mut one)
                .unwrap();
            assert_eq!(u[l].to_bits(), one[0].to_bits(), "step {k} lane {l}");
            assert_eq!(batch.last()[l], law.last()[0]);
        }
        if k == 5 {
            saved = Some(batch.state());
        }
    }
    let mut resumed = BoundLaw::new(smpc(), model, n).unwrap();
    resumed.set_state(saved.as_ref().unwrap()).unwrap();
    assert_eq!(resumed.k(), 6);
    assert_eq!(resumed.state(), *saved.as_ref().unwrap());
}
