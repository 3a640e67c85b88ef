//! One closed-loop run of a plant under a controller (possibly built on a
//! different model of the plant): the step loop everything else drives.

use crate::control::{Controller, Observation};
use crate::error::{all_finite, finite, Error, Result};
use crate::plant::Plant;

/// A scalar signal over steps: a constant or samples (indexed by step).
#[derive(Debug, Clone, Copy)]
pub enum Signal<'a> {
    Constant(f64),
    Samples(&'a [f64]),
}

impl Signal<'_> {
    #[inline]
    fn at(&self, k: usize) -> f64 {
        match self {
            Signal::Constant(v) => *v,
            Signal::Samples(s) => s[k],
        }
    }

    /// Checks finiteness and that there are at least `needed` samples.
    fn validate(&self, name: &str, needed: usize, why: &str) -> Result<()> {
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

/// Everything about one run except plant, model and controller.
#[derive(Debug, Clone, Copy)]
pub struct RunConfig<'a> {
    /// Number of steps `k = 0 .. steps-1`.
    pub steps: usize,
    /// `y_d(k)`; samples must cover `k = 0 .. steps + r - 1` (the law needs `y_d(k + r)`).
    pub reference: Signal<'a>,
    /// The physical disturbance `d(k)`; samples must cover `k = 0 .. steps - 1`.
    pub disturbance: Signal<'a>,
    /// `xi(0)`, length `r`.
    pub x0: &'a [f64],
    /// `eta(0)`, length `eta_dim`; `None` is zero.
    pub eta0: Option<&'a [f64]>,
}

/// Why a run stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DivergenceReason {
    /// `xi` or `eta` became NaN or infinite.
    NonFiniteState,
    /// The law produced a NaN or infinite input.
    NonFiniteInput,
    /// The model's input gain `g` was zero or not finite (the paper assumes `g != 0`).
    InvalidGain,
}

impl DivergenceReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            DivergenceReason::NonFiniteState => "non-finite state",
            DivergenceReason::NonFiniteInput => "non-finite input",
            DivergenceReason::InvalidGain => "zero or non-finite input gain g",
        }
    }
}

/// A recorded run. Entry `k` of each series is the value at step `k`; from the
/// divergence step on, the state, input and sliding series are NaN (the applied
/// reference and disturbance are kept).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub steps: usize,
    pub r: usize,
    pub eta_dim: usize,
    /// `xi(k)`, row-major `(steps, r)`.
    pub x: Vec<f64>,
    /// `eta(k)`, row-major `(steps, eta_dim)`.
    pub eta: Vec<f64>,
    pub y: Vec<f64>,
    pub u: Vec<f64>,
    /// `s(k)`, eq. (6).
    pub s: Vec<f64>,
    /// `s_bar(k) = s(k) - s_m(k)`, eq. (9) (0 at `k = 0`).
    pub s_bar: Vec<f64>,
    pub y_ref: Vec<f64>,
    pub d: Vec<f64>,
    /// The step at which the run stopped, and why.
    pub divergence: Option<(usize, DivergenceReason)>,
}

/// Checks that plant, model, controller and run configuration fit together.
fn validate<P: Plant, M: Plant, C: Controller>(
    plant: &P,
    model: &M,
    controller: &C,
    cfg: &RunConfig,
) -> Result<()> {
    let (r, m) = (plant.r(), plant.eta_dim());
    if cfg.steps == 0 {
        return Err(Error::out_of_range("steps", "an integer >= 1", 0.0));
    }
    if controller.r() != r {
        return Err(Error::Length {
            name: "lam".to_owned(),
            expected: format!(
                "the plant has relative degree r = {r}, so lam needs r - 1 = {} entries",
                r - 1
            ),
            got: controller.r() - 1,
        });
    }
    if model.r() != r || model.eta_dim() != m {
        return Err(Error::Mismatch(format!(
            "model must have the plant's shape (r = {r}, eta_dim = {m}), got r = {}, eta_dim = {}",
            model.r(),
            model.eta_dim()
        )));
    }
    if cfg.x0.len() != r {
        return Err(Error::Length {
            name: "x0".to_owned(),
            expected: format!("the plant has r = {r} states xi = [y(0) .. y(r-1)]"),
            got: cfg.x0.len(),
        });
    }
    all_finite("x0", cfg.x0)?;
    if let Some(eta0) = cfg.eta0 {
        if eta0.len() != m {
            return Err(Error::Length {
                name: "eta0".to_owned(),
                expected: format!("the plant has eta_dim = {m} internal states"),
                got: eta0.len(),
            });
        }
        all_finite("eta0", eta0)?;
    }
    cfg.reference
        .validate("reference", cfg.steps + r, "y_d(0) .. y_d(steps + r - 1)")?;
    cfg.disturbance
        .validate("disturbance", cfg.steps, "d(0) .. d(steps - 1)")
}

/// Runs one closed loop: at each step the controller computes `u(k)` from the state
/// with `model`'s `f` and `g`, then `plant` advances by (1). No heap allocation
/// happens inside the step loop. A run whose state, input or model gain becomes
/// invalid stops and is flagged in [`Trajectory::divergence`].
pub fn simulate<P: Plant, M: Plant, C: Controller>(
    plant: &P,
    model: &M,
    controller: &C,
    cfg: &RunConfig,
) -> Result<Trajectory> {
    validate(plant, model, controller, cfg)?;
    let (steps, r, m) = (cfg.steps, plant.r(), plant.eta_dim());
    let nan = |n: usize| vec![f64::NAN; n];
    let mut tr = Trajectory {
        steps,
        r,
        eta_dim: m,
        x: nan(steps * r),
        eta: nan(steps * m),
        y: nan(steps),
        u: nan(steps),
        s: nan(steps),
        s_bar: nan(steps),
        y_ref: (0..steps).map(|k| cfg.reference.at(k)).collect(),
        d: (0..steps).map(|k| cfg.disturbance.at(k)).collect(),
        divergence: None,
    };

    let mut xi = cfg.x0.to_vec();
    let mut eta = cfg.eta0.map_or_else(|| vec![0.0; m], <[f64]>::to_vec);
    let mut eta_next = vec![0.0; m];
    let mut xi_tilde = vec![0.0; r];
    let mut memory = C::Memory::default();
    let d_gain = plant.disturbance_gain();

    for k in 0..steps {
        if !xi.iter().chain(&eta).all(|v| v.is_finite()) {
            tr.divergence = Some((k, DivergenceReason::NonFiniteState));
            break;
        }
        for (i, xt) in xi_tilde.iter_mut().enumerate() {
            *xt = xi[i] - cfg.reference.at(k + i);
        }
        let obs = Observation {
            xi: &xi,
            eta: &eta,
            xi_tilde: &xi_tilde,
            yd_ahead: cfg.reference.at(k + r),
        };
        let step = controller.step(model, &mut memory, &obs);
        if !(step.g.is_finite() && step.g != 0.0) {
            tr.divergence = Some((k, DivergenceReason::InvalidGain));
            break;
        }
        if !step.u.is_finite() {
            tr.divergence = Some((k, DivergenceReason::NonFiniteInput));
            break;
        }

        tr.x[k * r..(k + 1) * r].copy_from_slice(&xi);
        tr.eta[k * m..(k + 1) * m].copy_from_slice(&eta);
        tr.y[k] = xi[0];
        tr.u[k] = step.u;
        tr.s[k] = step.s;
        tr.s_bar[k] = step.s_bar;

        // Plant (1): shift the output chain, then x_r(k+1) = f + g u + d_gain d(k).
        let (f, g) = plant.drift_gain(&xi, &eta);
        plant.internal(&xi, &eta, &mut eta_next);
        xi.rotate_left(1);
        xi[r - 1] = f + g * step.u + d_gain * tr.d[k];
        std::mem::swap(&mut eta, &mut eta_next);
    }
    Ok(tr)
}
