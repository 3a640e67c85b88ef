//! Everything about a study except plant, model and controller: run length,
//! reference, disturbance, noise, initial states, uncertainty, seed, metric window
//! and divergence threshold, with its validation against the plant.

use crate::control::Controller;
use crate::disturbance::{Channel, Disturbance, Process};
use crate::error::{all_finite, finite, Error, Result};
use crate::estimation::Ekf;
use crate::metrics::{MetricSetup, SettlingBand};
use crate::plant::{BuiltinPlant, Plant};
use crate::uncertainty::Uncertainty;

/// A scalar signal over steps: a constant or samples (indexed by step).
#[derive(Debug, Clone, Copy)]
pub enum Signal<'a> {
    /// The same value at every step.
    Constant(f64),
    /// `samples[k]` at step `k`; validated to cover the steps a run reads.
    Samples(&'a [f64]),
}

impl Signal<'_> {
    /// The value at step `k` (panics past the samples: call [`Signal::validate`] first).
    #[inline(always)]
    pub fn at(&self, k: usize) -> f64 {
        match self {
            Signal::Constant(v) => *v,
            Signal::Samples(s) => s[k],
        }
    }

    /// Checks finiteness and that there are at least `needed` samples.
    pub fn validate(&self, name: &str, needed: usize, why: &str) -> Result<()> {
        match self {
            Signal::Constant(v) => finite(name, *v).map(|_| ()),
            Signal::Samples(s) => {
                if s.len() < needed {
                    return Err(Error::Length {
                        name: name.to_owned(),
                        expected: format!("at least {needed} samples are needed ({why})"),
                        got: s.len(),
                    });
                }
                all_finite(name, &s[..needed])
            }
        }
    }
}

/// The longest run, `2^31` steps: the random draws are indexed by a 32-bit step counter
/// (with a few steps of look-ahead), so longer runs would repeat their noise.
pub const MAX_STEPS: usize = 1 << 31;

/// `steps`' allowed range, as the error messages say it.
pub const STEPS_ALLOWED: &str =
    "an integer in [1, 2**31] (the random draws count steps in 32 bits)";

/// The conditions every run of a study shares; per-run randomness is keyed by `seed`.
#[derive(Debug, Clone)]
pub struct Scenario<'a> {
    /// Steps `k = 0 .. steps - 1`.
    pub steps: usize,
    /// `y_d(k)`, needed for `k = 0 .. steps + r - 1`.
    pub reference: Signal<'a>,
    /// The disturbance terms and their channels.
    pub disturbance: Disturbance,
    /// Standard deviation of white Gaussian noise on each measured `xi_i` (0 = none); with
    /// an estimator, on each value the estimator measures instead.
    pub measurement_noise: f64,
    /// The filter every run's law sees the plant through (each run its own copy, from the
    /// prior; docs/theory.md, section 16); `None`: the law reads the state.
    pub estimator: Option<&'a Ekf>,
    /// `xi(0) = [y(0) .. y(r-1)]`, length `r`: every run's nominal initial state.
    pub x0: Vec<f64>,
    /// Per component of `x0`, the half-width `w_i` of a uniform spread: each run starts
    /// from `x0_i + w_i U(-1, 1)` (empty = none).
    pub x0_spread: Vec<f64>,
    /// `eta(0)`, length `eta_dim`: the nominal initial internal state.
    pub eta0: Vec<f64>,
    /// The spread of `eta0`, as `x0_spread` is of `x0`.
    pub eta0_spread: Vec<f64>,
    /// Per-run draws of true plant parameters, by parameter index.
    pub uncertainty: Vec<(usize, Uncertainty)>,
    /// Key of every random draw ([`crate::random::Rng`]): with the run index, it fixes
    /// a run's disturbance, noise, initial state and parameters.
    pub seed: u64,
    /// Metrics cover `k in [transient, steps)` (some the whole run).
    pub transient: usize,
    /// A run stops when `|xi|`, `|eta|` or `|u|` exceeds this (infinite: only non-finite).
    pub threshold: f64,
    /// Cutoff of the high-frequency share metric, cycles per step in (0, 0.5).
    pub hf_cutoff: f64,
    /// The band of the `settling_time` metric.
    pub settling_band: SettlingBand,
    /// The sampling period, the time unit of `settling_time` and `iae` (1: in steps).
    pub ts: f64,
}

/// The estimator's model must have the plant's coordinates: its measured states are read
/// from the true state, and its estimate is the law's state.
fn check_estimator(filter: &Ekf, plant: &BuiltinPlant) -> Result<()> {
    let state_space = matches!(plant, BuiltinPlant::StateSpace(_));
    let (r, m) = (Plant::<f64>::r(plant), Plant::<f64>::eta_dim(plant));
    if filter.is_state_space() != state_space || (filter.r(), filter.law_eta_dim()) != (r, m) {
        return Err(Error::Mismatch(format!(
            "estimator: its model ({}, r = {}, {} internal value(s)) does not have the plant's \
             coordinates ({}, r = {r}, {m}): build the EKF on a model of the plant",
            if filter.is_state_space() {
                "a StateSpace model"
            } else {
                "a normal-form model"
            },
            filter.r(),
            filter.law_eta_dim(),
            if state_space {
                "a StateSpace plant"
            } else {
                "a normal-form plant"
            },
        )));
    }
    Ok(())
}

fn check_len(name: &str, got: usize, want: usize, what: &str) -> Result<()> {
    if got == want {
        Ok(())
    } else {
        Err(Error::Length {
            name: name.to_owned(),
            expected: format!("{what} ({want})"),
            got,
        })
    }
}

impl Scenario<'_> {
    /// What the runs' metrics are computed with.
    pub fn metric_setup(&self) -> MetricSetup {
        MetricSetup {
            transient: self.transient,
            hf_cutoff: self.hf_cutoff,
            settling_band: self.settling_band,
            ts: self.ts,
            reference_change: self.reference.at(self.steps - 1) - self.reference.at(0),
        }
    }

    /// Checks the scenario against the plant, the controller's model and the controller.
    pub fn validate<C: Controller>(
        &self,
        plant: &BuiltinPlant,
        model: &BuiltinPlant,
        controller: &C,
    ) -> Result<()> {
        let (r, m) = (Plant::<f64>::r(plant), Plant::<f64>::eta_dim(plant));
        if !(1..=MAX_STEPS).contains(&self.steps) {
            return Err(Error::out_of_range("steps", STEPS_ALLOWED, self.steps));
        }
        check_lam_fits(controller.r(), r, "the plant")?;
        let (mr, mm) = (Plant::<f64>::r(model), Plant::<f64>::eta_dim(model));
        if mr != r || mm != m {
            return Err(Error::Mismatch(format!(
                "model must have the plant's shape (r = {r}, eta_dim = {m}), got r = {mr}, eta_dim = {mm}"
            )));
        }
        check_len(
            "x0",
            self.x0.len(),
            r,
            "the plant has r states xi = [y(0) .. y(r-1)]",
        )?;
        all_finite("x0", &self.x0)?;
        check_len(
            "eta0",
            self.eta0.len(),
            m,
            "the plant has eta_dim internal states",
        )?;
        all_finite("eta0", &self.eta0)?;
        for (name, spread, want) in [
            ("x0_spread", &self.x0_spread, r),
            ("eta0_spread", &self.eta0_spread, m),
        ] {
            if !spread.is_empty() {
                check_len(name, spread.len(), want, "one half-width per state")?;
            }
            if let Some(&v) = spread.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(Error::out_of_range(name, "finite half-widths >= 0", v));
            }
        }
        self.reference
            .validate("reference", self.steps + r, "y_d(0) .. y_d(steps + r - 1)")?;
        self.disturbance.validate(self.steps, r, m)?;
        if let BuiltinPlant::StateSpace(p) = plant {
            state_space_disturbance(p.equations().uses_d, &self.disturbance)?;
        }
        if !(self.measurement_noise.is_finite() && self.measurement_noise >= 0.0) {
            return Err(Error::out_of_range(
                "measurement_noise",
                "a finite standard deviation >= 0",
                self.measurement_noise,
            ));
        }
        if let Some(filter) = self.estimator {
            check_estimator(filter, plant)?;
        }
        let names = plant.param_names();
        for (index, _) in &self.uncertainty {
            let name = names.get(*index).ok_or_else(|| {
                Error::out_of_range(
                    "uncertainty parameter index",
                    &format!("below the plant's {} parameters", names.len()),
                    *index,
                )
            })?;
            if self.uncertainty.iter().filter(|(i, _)| i == index).count() > 1 {
                return Err(Error::Mismatch(format!(
                    "uncertainty: parameter {name:?} is given more than once"
                )));
            }
        }
        // The levels once the names are known to be right.
        for (index, u) in &self.uncertainty {
            u.validate(names[*index])?;
        }
        self.metric_setup().validate(self.steps)?;
        if self.threshold.is_nan() || self.threshold <= 0.0 {
            return Err(Error::out_of_range(
                "divergence_threshold",
                "a number > 0 (inf for none)",
                self.threshold,
            ));
        }
        // Checked last: a `PythonPlant`'s gain is a call of its dgain callable. (The
        // built-in and expression plants check theirs with their parameters; a run whose
        // drawn parameters give no finite gain stops at k = 0.)
        let d_gain = Plant::<f64>::disturbance_gain(plant);
        if !d_gain.is_finite() {
            return Err(Error::out_of_range(
                &format!("{}.dgain", plant.kind()),
                "finite at the plant's nominal parameters (d_gain d(k) enters x_r(k+1) every step)",
                d_gain,
            ));
        }
        Ok(())
    }
}

/// A state-space plant takes `d(k)` where its equations read `d`: no unmatched channels,
/// and no disturbance other than zero if its equations do not read `d` at all.
fn state_space_disturbance(uses_d: bool, disturbance: &Disturbance) -> Result<()> {
    for term in &disturbance.terms {
        if term.channel != Channel::Matched {
            return Err(Error::Mismatch(
                "disturbance channels other than the matched one are for normal-form plants: \
                 a StateSpace plant takes d(k) where its equations write d"
                    .to_owned(),
            ));
        }
        let zero = match &term.process {
            Process::Constant(v) => *v == 0.0,
            Process::Sequence(values) => values.iter().all(|v| *v == 0.0),
            _ => false,
        };
        if !uses_d && !zero {
            return Err(Error::Mismatch(
                "disturbance: the StateSpace plant's equations do not read d, so a disturbance \
                 would have no effect; write d where it enters the equations (rhs or update)"
                    .to_owned(),
            ));
        }
    }
    Ok(())
}

/// Checks that a controller built for relative degree `controller_r` fits `what` (the
/// plant, or a bound law's model) of relative degree `r`: the surface needs `r - 1`
/// coefficients.
pub(crate) fn check_lam_fits(controller_r: usize, r: usize, what: &str) -> Result<()> {
    if controller_r == r {
        return Ok(());
    }
    Err(Error::Mismatch(format!(
        "lam has length {}, but {what} has relative degree r = {r}, so lam needs r - 1 = {} entries",
        controller_r - 1,
        r - 1
    )))
}
