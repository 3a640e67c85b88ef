//! One study's fixed parts, and the per-run draws from them: the true plant
//! parameters (checked lane by lane) and the spread of the initial state.

use crate::control::Controller;
use crate::lanes::{Lanes, Real};
use crate::plant::BuiltinPlant;
use crate::random::{Rng, PER_RUN};
use crate::scenario::Scenario;

/// One study's fixed parts: the nominal true plant, the controller's model, the controller, the scenario.
pub struct Study<'a, C> {
    /// The true plant at its nominal parameters (runs may draw others).
    pub plant: &'a BuiltinPlant,
    /// The controller's model: the `f`, `g` it predicts with.
    pub model: &'a BuiltinPlant,
    /// The control law.
    pub controller: &'a C,
    /// Steps, reference, disturbances, draws, seed, metric window.
    pub scenario: &'a Scenario<'a>,
}

impl<C: Controller> Study<'_, C> {
    /// The true plant parameters of the runs `runs` (one per lane), in declaration
    /// order: nominal, or drawn (lane `l` of entry `p` is run `runs[l]`'s parameter `p`).
    /// Inlined so that the lane Philox calls get the batch loop's vector instructions.
    #[inline(always)]
    pub fn draw_params<const L: usize>(&self, rng: &Rng, runs: &[u64; L]) -> Vec<Lanes<L>> {
        let nominal = self.plant.param_values();
        let mut values: Vec<Lanes<L>> = nominal.iter().map(|&v| Lanes::splat(v)).collect();
        for (index, u) in &self.scenario.uncertainty {
            values[*index] = u.draw_lanes(nominal[*index], rng, runs, *index);
        }
        values
    }

    /// Which lanes drew valid parameters, and the parameters the lanes run with: their
    /// own draws where valid, the nominal ones elsewhere (those lanes stop at `k = 0`).
    /// Validated once per lane (validation formats names, so it is not free).
    #[inline(always)]
    pub(super) fn valid_params<const L: usize>(
        &self,
        params: &[Lanes<L>],
    ) -> ([bool; L], Vec<Lanes<L>>) {
        let nominal = self.plant.param_values();
        let mut drawn = vec![0.0; nominal.len()];
        let valid: [bool; L] = std::array::from_fn(|l| {
            for (v, p) in drawn.iter_mut().zip(params) {
                *v = p.0[l];
            }
            self.plant.validate_values(&drawn).is_ok()
        });
        let lane_params: Vec<Lanes<L>> = params
            .iter()
            .zip(&nominal)
            .map(|(p, &n)| Lanes(std::array::from_fn(|l| if valid[l] { p.0[l] } else { n })))
            .collect();
        (valid, lane_params)
    }
}

/// A lane's initial state component: nominal plus a uniform spread.
pub(super) fn spread_init<const L: usize>(
    nominal: &[f64],
    spread: &[f64],
    rng: &Rng,
    runs: &[u64; L],
    stream0: u32,
) -> Vec<Lanes<L>> {
    nominal
        .iter()
        .enumerate()
        .map(|(i, &v)| match spread.get(i) {
            Some(&w) if w > 0.0 => Lanes(std::array::from_fn(|l| {
                v + w * (2.0 * rng.uniform(runs[l], PER_RUN, stream0 + i as u32) - 1.0)
            })),
            _ => Lanes::splat(v),
        })
        .collect()
}
