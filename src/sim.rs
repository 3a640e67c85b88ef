//! One closed-loop run: the engine's batch of one lane, with recording on. There
//! is no second implementation of the loop: `simulate` and run `i` of a Monte
//! Carlo study with the same draws produce the same trajectory.

use crate::control::{with_controller, BuiltinController, Controller};
use crate::disturbance::{Disturbance, Process};
use crate::engine::{run_batch_until, Study, Trajectory};
use crate::error::{Error, Result};
use crate::estimation::Ekf;
use crate::interrupt::Interrupt;
use crate::metrics::DEFAULT_SETTLING_BAND;
use crate::plant::{BuiltinPlant, Plant};
use crate::scenario::{Scenario, Signal};

/// Default cutoff of the high-frequency share metric: the upper half of the band.
pub const DEFAULT_HF_CUTOFF: f64 = 0.25;

/// Everything about one deterministic run except plant, model and controller.
#[derive(Debug, Clone, Copy)]
pub struct RunConfig<'a> {
    /// Number of steps `k = 0 .. steps-1`.
    pub steps: usize,
    /// `y_d(k)`; samples must cover `k = 0 .. steps + r - 1` (the law needs `y_d(k + r)`).
    pub reference: Signal<'a>,
    /// The physical (matched) disturbance `d(k)`; samples must cover `k = 0 .. steps - 1`.
    pub disturbance: Signal<'a>,
    /// `xi(0)`, length `r`.
    pub x0: &'a [f64],
    /// `eta(0)`, length `eta_dim`; `None` is zero.
    pub eta0: Option<&'a [f64]>,
    /// Stop when `|xi|`, `|eta|` or `|u|` exceeds this; `f64::INFINITY` stops only on non-finite values.
    pub threshold: f64,
}

impl<'a> RunConfig<'a> {
    /// The run as a scenario of the engine: a matched disturbance, no noise, no draws
    /// ([`Error::OutOfMemory`] if the disturbance's samples cannot be copied).
    pub fn scenario(&self, plant: &BuiltinPlant) -> Result<Scenario<'a>> {
        let process = match self.disturbance {
            Signal::Constant(v) => Process::Constant(v),
            Signal::Samples(s) => {
                let mut copy = Vec::new();
                copy.try_reserve_exact(s.len())
                    .map_err(|_| Error::OutOfMemory {
                        what: format!("a copy of disturbance ({} samples)", s.len()),
                        bytes: 8 * s.len() as u128,
                    })?;
                copy.extend_from_slice(s);
                Process::Sequence(copy)
            }
        };
        Ok(Scenario {
            steps: self.steps,
            reference: self.reference,
            disturbance: Disturbance::matched(process),
            measurement_noise: 0.0,
            estimator: None,
            x0: self.x0.to_vec(),
            x0_spread: Vec::new(),
            eta0: self
                .eta0
                .map_or_else(|| vec![0.0; Plant::<f64>::eta_dim(plant)], <[f64]>::to_vec),
            eta0_spread: Vec::new(),
            uncertainty: Vec::new(),
            seed: 0,
            transient: 0,
            threshold: self.threshold,
            hf_cutoff: DEFAULT_HF_CUTOFF,
            settling_band: DEFAULT_SETTLING_BAND,
            ts: plant.sample_time(),
        })
    }
}

/// What the law of a run sees: the state itself, or the output through an estimator
/// (docs/theory.md, section 16), measured with noise drawn from `seed`'s streams.
#[derive(Debug, Clone, Copy)]
pub struct Sensor<'a> {
    /// The filter the law reads (its copy starts from the prior); `None`: the state.
    pub estimator: Option<&'a Ekf>,
    /// Standard deviation of the noise on every measured value (with an estimator) or
    /// on every `xi_i` (without).
    pub measurement_noise: f64,
    /// The key of the noise draws (run 0 of a study with this seed has the same noise).
    pub seed: u64,
}

impl Sensor<'_> {
    /// The whole state, exactly, as in the paper.
    pub const STATE: Sensor<'static> = Sensor {
        estimator: None,
        measurement_noise: 0.0,
        seed: 0,
    };
}

/// Runs one closed loop of `plant` under `controller` (built on `model`) and records it.
/// A run whose state, input or model gain becomes invalid stops and is flagged in
/// [`Trajectory::divergence`].
pub fn simulate<C: Controller>(
    plant: &BuiltinPlant,
    model: &BuiltinPlant,
    controller: &C,
    cfg: &RunConfig,
) -> Result<Trajectory> {
    simulate_until(
        plant,
        model,
        controller,
        cfg,
        Sensor::STATE,
        Interrupt::NEVER,
    )
}

/// [`simulate`] with the law seeing the plant through `sensor`, asking `stop_now` between
/// chunks of steps ([`crate::interrupt`]): a run it stops is [`Error::Interrupted`].
pub fn simulate_until<C: Controller>(
    plant: &BuiltinPlant,
    model: &BuiltinPlant,
    controller: &C,
    cfg: &RunConfig,
    sensor: Sensor<'_>,
    stop_now: Interrupt<'_>,
) -> Result<Trajectory> {
    // Checked here, not as a Sequence process, so the message names `disturbance`.
    cfg.disturbance
        .validate("disturbance", cfg.steps, "d(0) .. d(steps - 1)")?;
    let scenario = Scenario {
        estimator: sensor.estimator,
        measurement_noise: sensor.measurement_noise,
        seed: sensor.seed,
        ..cfg.scenario(plant)?
    };
    simulate_scenario(plant, model, controller, &scenario, 0, stop_now)
}

/// Run `run` of a scenario, recorded: the trajectory behind run `run`'s Monte Carlo
/// metrics (or [`Error::Interrupted`] if `stop_now` stopped it).
pub fn simulate_scenario<C: Controller>(
    plant: &BuiltinPlant,
    model: &BuiltinPlant,
    controller: &C,
    scenario: &Scenario,
    run: u64,
    stop_now: Interrupt<'_>,
) -> Result<Trajectory> {
    scenario.validate(plant, model, controller)?;
    let study = Study {
        plant,
        model,
        controller,
        scenario,
    };
    let mut tr = Trajectory::try_new(
        scenario.steps,
        Plant::<f64>::r(plant),
        Plant::<f64>::eta_dim(plant),
        stop_now,
    )?;
    let out = run_batch_until::<C, 1>(&study, &[run], &mut [Some(&mut tr)], stop_now);
    if out.interrupted {
        return Err(Error::Interrupted);
    }
    Ok(tr)
}

impl BuiltinController {
    /// [`simulate`] of the law these parameters select (an `Smpc` with rate limits runs
    /// as [`SmpcRate`](crate::control::SmpcRate), with `horizon > 1` as
    /// [`SmpcHorizon`](crate::control::SmpcHorizon)), as Python's `simulate` runs it: the
    /// entry for Rust code that holds any controller.
    pub fn simulate(
        &self,
        plant: &BuiltinPlant,
        model: &BuiltinPlant,
        cfg: &RunConfig,
    ) -> Result<Trajectory> {
        with_controller!(self, c => simulate(plant, model, c, cfg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::registry::fixtures::{self, smpc};
    use crate::control::{SelectedLaw, Smpc, SmpcConfig, SmpcHorizon, SmpcRate};

    /// `BuiltinController::simulate` runs the selected law: the same bits as that law's
    /// type through `simulate`.
    #[test]
    fn builtin_simulate_runs_the_selected_law() {
        let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
        let cfg = RunConfig {
            steps: 60,
            reference: Signal::Constant(0.2),
            disturbance: Signal::Constant(0.05),
            x0: &[0.0, 0.0],
            eta0: None,
            threshold: f64::INFINITY,
        };
        let with = |du_max: Option<f64>, horizon: i64| {
            Smpc::new(SmpcConfig {
                lam: vec![-0.9],
                u_min: Some(-0.6),
                u_max: Some(0.6),
                du_max,
                horizon,
                ..smpc().params().clone()
            })
            .unwrap()
        };
        let paper = with(None, 1);
        let rate = with(Some(0.04), 1);
        let horizon = with(Some(0.04), 10);
        let want = [
            simulate(&ship, &ship, &fixtures::paper(&paper), &cfg)
                .unwrap()
                .u,
            simulate(&ship, &ship, &SmpcRate::selected_by(&rate).unwrap(), &cfg)
                .unwrap()
                .u,
            simulate(
                &ship,
                &ship,
                &SmpcHorizon::selected_by(&horizon).unwrap(),
                &cfg,
            )
            .unwrap()
            .u,
        ];
        for (c, want) in [paper, rate, horizon].into_iter().zip(want) {
            let got = BuiltinController::from(c)
                .simulate(&ship, &ship, &cfg)
                .unwrap()
                .u;
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want));
        }
    }
}
