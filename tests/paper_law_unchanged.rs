//! With no rate limits and horizon 1 (the defaults), `Smpc` runs the paper's one-step law
//! ([`SmpcPaper`]) as it was before rate limits and horizons existed, bit for bit: a copy
//! of that law, kept here as it was written, runs through `simulate` and `monte_carlo`
//! beside it
//! and every recorded series agrees to the last bit, on every built-in plant, with and
//! without bounds, weight, model mismatch, uncertainty and noise.

use smpc_rs::control::{
    sliding_prediction, ControlStep, Controller, InputBounds, Observation, SelectedLaw,
    SlidingPrediction, SmpcConfig, SmpcPaper,
};
use smpc_rs::disturbance::{Disturbance, Process};
use smpc_rs::engine::Study;
use smpc_rs::lanes::Real;
use smpc_rs::montecarlo::{monte_carlo, RunControl};
use smpc_rs::uncertainty::Uncertainty;
use smpc_rs::{
    simulate, BuiltinPlant, Plant, RunConfig, Scenario, Signal, SlidingSurface, Smpc, Trajectory,
};

/// The one-step law (6)-(14) as `Smpc` computed it before rate limits existed.
struct PaperLaw {
    surface: SlidingSurface,
    gamma: f64,
    sigma: f64,
    weight: f64,
    bounds: InputBounds,
}

#[derive(Clone, Debug)]
struct PaperMemory<V> {
    s_m: Option<V>,
    law_gain: Option<V>,
}

impl PaperLaw {
    fn new(p: &SmpcConfig) -> Self {
        PaperLaw {
            surface: SlidingSurface::new(p.lam.clone()).unwrap(),
            gamma: p.gamma,
            sigma: p.sigma,
            weight: p.weight,
            bounds: InputBounds::new(p.u_min, p.u_max).unwrap(),
        }
    }
}

impl Controller for PaperLaw {
    type Memory<V: Real> = PaperMemory<V>;
    fn memory<V: Real>(&self) -> PaperMemory<V> {
        PaperMemory {
            s_m: None,
            law_gain: None,
        }
    }
    fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut PaperMemory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        let SlidingPrediction { s, known, g } = sliding_prediction(&self.surface, model, obs);
        let s_bar = memory.s_m.map_or(V::splat(0.0), |s_m| s - s_m);
        let reaching = s.mul_add(V::splat(self.gamma), known);
        let h = s_bar.mul_add(V::splat(self.sigma), reaching);
        let law_gain = match memory.law_gain {
            Some(k) => k,
            None => {
                let k = if self.weight == 0.0 {
                    -(V::splat(1.0) / g)
                } else {
                    -(g / (g * g + self.weight))
                };
                if model.gain_is_constant() {
                    memory.law_gain = Some(k);
                }
                k
            }
        };
        let u = self.bounds.clip(h * law_gain);
        memory.s_m = Some(g.mul_add(u, reaching));
        ControlStep { u, s, s_bar, g }
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_same(a: &Trajectory, b: &Trajectory, what: &str) {
    for (name, x, y) in [
        ("x", &a.x, &b.x),
        ("eta", &a.eta, &b.eta),
        ("u", &a.u, &b.u),
        ("s", &a.s, &b.s),
        ("s_bar", &a.s_bar, &b.s_bar),
    ] {
        assert_eq!(bits(x), bits(y), "{what}: {name} differs");
    }
    assert_eq!(a.divergence, b.divergence, "{what}");
}

/// The law `Smpc` runs with `params` (the paper's: they select it).
fn smpc_paper(params: &SmpcConfig) -> SmpcPaper {
    SmpcPaper::selected_by(&Smpc::new(params.clone()).unwrap()).unwrap()
}

/// The paper's parameters under test: exact law (14), weighted (13), bounded.
fn cases(g: f64) -> Vec<SmpcConfig> {
    let base = SmpcConfig::new(vec![-0.5]);
    vec![
        base.clone(),
        SmpcConfig {
            gamma: -0.4,
            sigma: 0.8,
            weight: 0.3 * g * g,
            ..base.clone()
        },
        SmpcConfig {
            gamma: 0.2,
            u_min: Some(-0.3),
            u_max: Some(0.4),
            ..base
        },
    ]
}

fn plants() -> Vec<(BuiltinPlant, BuiltinPlant, Vec<f64>)> {
    let ship = BuiltinPlant::new("ShipCourse", &[]).unwrap();
    let mismatched = ship.with_params(&[("K", 0.07), ("T", 100.0)]).unwrap();
    vec![
        (ship.clone(), ship.clone(), vec![]),
        (ship, mismatched, vec![]),
        (
            BuiltinPlant::new("Manipulator", &[]).unwrap(),
            BuiltinPlant::new("Manipulator", &[("m", 1.1)]).unwrap(),
            vec![],
        ),
        (
            BuiltinPlant::new("InternalBenchmark", &[]).unwrap(),
            BuiltinPlant::new("InternalBenchmark", &[]).unwrap(),
            vec![0.3, -0.2],
        ),
    ]
}

#[test]
fn default_smpc_is_the_paper_law_in_simulate() {
    let steps = 600;
    let reference: Vec<f64> = (0..steps + 2)
        .map(|k| 0.1 * (0.02 * k as f64).sin())
        .collect();
    let disturbance: Vec<f64> = (0..steps)
        .map(|k| 0.05 + 0.03 * (0.13 * k as f64).cos())
        .collect();
    for (plant, model, eta0) in plants() {
        let g = model.drift_gain(&[0.0, 0.0], &eta0).1;
        for params in cases(g) {
            let cfg = RunConfig {
                steps,
                reference: Signal::Samples(&reference),
                disturbance: Signal::Samples(&disturbance),
                x0: &[0.1, -0.05],
                eta0: Some(&eta0),
                threshold: f64::INFINITY,
            };
            let want = simulate(&plant, &model, &PaperLaw::new(&params), &cfg).unwrap();
            let got = simulate(&plant, &model, &smpc_paper(&params), &cfg).unwrap();
            assert_same(&got, &want, &format!("{} {params:?}", plant.kind()));
        }
    }
}

#[test]
fn default_smpc_is_the_paper_law_in_monte_carlo() {
    let steps = 400;
    let runs = 70; // two full batches and a partial one
    let record: Vec<u64> = (0..runs as u64).collect();
    for (plant, model, eta0) in plants() {
        let g = model.drift_gain(&[0.0, 0.0], &eta0).1;
        let uncertainty = (0..plant.param_values().len().min(3))
            .map(|i| (i, Uncertainty::Uniform(0.1)))
            .collect();
        let scenario = Scenario {
            steps,
            reference: Signal::Constant(0.05),
            disturbance: Disturbance::matched(Process::Gaussian {
                mean: 0.05,
                std: 0.02,
            }),
            measurement_noise: 1e-6,
            estimator: None,
            x0: vec![0.1, -0.05],
            x0_spread: vec![0.01, 0.01],
            eta0: eta0.clone(),
            eta0_spread: vec![],
            uncertainty,
            seed: 11,
            transient: steps / 2,
            threshold: 1e6,
            hf_cutoff: 0.25,
            settling_band: smpc_rs::metrics::DEFAULT_SETTLING_BAND,
            ts: plant.sample_time(),
        };
        for params in cases(g) {
            let paper = PaperLaw::new(&params);
            let smpc = smpc_paper(&params);
            let control = RunControl::default();
            let want = Study {
                plant: &plant,
                model: &model,
                controller: &paper,
                scenario: &scenario,
            };
            let want = monte_carlo(&want, 0, runs, &record, Some(2), &control).unwrap();
            let got = Study {
                plant: &plant,
                model: &model,
                controller: &smpc,
                scenario: &scenario,
            };
            let got = monte_carlo(&got, 0, runs, &record, Some(2), &control).unwrap();
            // Debug prints each f64 to round trip, so equal text is equal bits (NaN included).
            let text = |m: &[smpc_rs::RunMetrics]| format!("{m:?}");
            assert!(
                text(&got.metrics) == text(&want.metrics),
                "{}",
                plant.kind()
            );
            for ((i, a), (_, b)) in got.trajectories.iter().zip(&want.trajectories) {
                assert_same(a, b, &format!("{} run {i} {params:?}", plant.kind()));
            }
        }
    }
}
