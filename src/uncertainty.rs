//! Plant uncertainty: each run draws its true plant parameters; the controller
//! keeps the nominal model. Draws are pure functions of `(seed, run, parameter)`.

use crate::error::{Error, Result};
use crate::lanes::Lanes;
use crate::random::{box_muller, stream, Rng, PER_RUN};

/// How one parameter `p` is drawn per run.
#[derive(Debug, Clone, PartialEq)]
pub enum Uncertainty {
    /// `p * (1 + rel * U(-1, 1))`.
    Uniform(f64),
    /// `p * (1 + rel_std * N(0, 1))`.
    Normal(f64),
    /// One of the given absolute values, each equally likely.
    Choice(Vec<f64>),
}

impl Uncertainty {
    /// Checks the spread (finite, `>= 0` and below 1, so that a relative draw keeps the
    /// parameter's sign, or nearly always for a normal one) or the values (non-empty,
    /// finite) for the plant parameter named `param` (named `uncertainty["param"]` in
    /// the error).
    pub fn validate(&self, param: &str) -> Result<()> {
        let bad = |allowed: &str, got: f64| {
            Err(Error::out_of_range(
                &format!("uncertainty[{param:?}]"),
                allowed,
                got,
            ))
        };
        match self {
            Uncertainty::Uniform(rel) if !(rel.is_finite() && *rel >= 0.0) => {
                bad("a relative half-width >= 0", *rel)
            }
            Uncertainty::Normal(s) if !(s.is_finite() && *s >= 0.0) => {
                bad("a relative standard deviation >= 0", *s)
            }
            // A level of 1 or more is a percentage written as a number (10 for 10 %) far
            // more often than meant: it draws the parameter as zero or of the other sign.
            Uncertainty::Uniform(rel) if *rel >= 1.0 => bad(
                &format!(
                    "a relative half-width below 1 ({param} (1 + rel U(-1, 1)) with rel >= 1 \
                     can be zero or change sign; 10 % is 0.1)"
                ),
                *rel,
            ),
            Uncertainty::Normal(s) if *s >= 1.0 => bad(
                &format!(
                    "a relative standard deviation below 1 ({param} (1 + rel_std N(0, 1)) with \
                     rel_std >= 1 changes sign in 16 % of runs or more; 10 % is 0.1)"
                ),
                *s,
            ),
            Uncertainty::Choice(v) if v.is_empty() => bad("a non-empty list of values", f64::NAN),
            Uncertainty::Choice(v) => {
                crate::error::all_finite(&format!("uncertainty[{param:?}]"), v)
            }
            _ => Ok(()),
        }
    }

    /// Run `run`'s value of the parameter with nominal value `nominal` (index `index`).
    #[inline]
    pub fn draw(&self, nominal: f64, rng: &Rng, run: u64, index: usize) -> f64 {
        let (u1, u2) = rng.uniforms(run, PER_RUN, stream::PARAMETER + index as u32);
        self.value_of(nominal, u1, u2)
    }

    /// [`Uncertainty::draw`] for the runs `runs` (one per lane) at once: lane `l` is
    /// exactly `draw(nominal, rng, runs[l], index)`, with the lanes' Philox calls vectorised.
    #[inline(always)]
    pub fn draw_lanes<const L: usize>(
        &self,
        nominal: f64,
        rng: &Rng,
        runs: &[u64; L],
        index: usize,
    ) -> Lanes<L> {
        let (mut u1, u2) = rng.uniform_pairs(runs, PER_RUN, stream::PARAMETER + index as u32);
        for (v, u2) in u1.0.iter_mut().zip(u2.0.iter()) {
            *v = self.value_of(nominal, *v, *u2);
        }
        u1
    }

    /// The drawn value from the two uniforms of the parameter's `(run, PER_RUN, stream)`
    /// (a uniform draw and a choice use the first; a normal is Box-Muller's first).
    #[inline(always)]
    fn value_of(&self, nominal: f64, u1: f64, u2: f64) -> f64 {
        match self {
            Uncertainty::Uniform(rel) => nominal * (1.0 + rel * (2.0 * u1 - 1.0)),
            Uncertainty::Normal(rel_std) => nominal * (1.0 + rel_std * box_muller(u1, u2).0),
            Uncertainty::Choice(values) => {
                values[((u1 * values.len() as f64) as usize).min(values.len() - 1)]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_draws_are_the_per_run_draws_and_follow_their_definitions() {
        let rng = Rng::new(77);
        let runs: [u64; 32] = std::array::from_fn(|l| 1000 + 37 * l as u64);
        let choice = Uncertainty::Choice(vec![1.0, 2.5, -4.0]);
        for (index, u) in [Uncertainty::Uniform(0.05), Uncertainty::Normal(0.1), choice]
            .iter()
            .enumerate()
        {
            let lanes = u.draw_lanes(3.0, &rng, &runs, index);
            for (l, &run) in runs.iter().enumerate() {
                let drawn = u.draw(3.0, &rng, run, index);
                assert_eq!(lanes.0[l].to_bits(), drawn.to_bits(), "{u:?} lane {l}");
                // The definitions, through the generator's scalar draws.
                let s = stream::PARAMETER + index as u32;
                let want = match u {
                    Uncertainty::Uniform(rel) => {
                        3.0 * (1.0 + rel * (2.0 * rng.uniform(run, PER_RUN, s) - 1.0))
                    }
                    Uncertainty::Normal(rel) => 3.0 * (1.0 + rel * rng.normal(run, PER_RUN, s)),
                    Uncertainty::Choice(v) => v[(rng.uniform(run, PER_RUN, s) * 3.0) as usize],
                };
                assert_eq!(drawn.to_bits(), want.to_bits(), "{u:?} run {run}");
            }
        }
    }

    #[test]
    fn relative_levels_of_one_or_more_are_refused_by_name() {
        for (u, ok) in [
            (Uncertainty::Uniform(0.999), true),
            (Uncertainty::Uniform(1.0), false),
            (Uncertainty::Uniform(10.0), false),
            (Uncertainty::Normal(0.999), true),
            (Uncertainty::Normal(1.0), false),
            (Uncertainty::Normal(10.0), false),
        ] {
            assert_eq!(u.validate("K").is_ok(), ok, "{u:?}");
        }
        let msg = Uncertainty::Uniform(10.0)
            .validate("K")
            .unwrap_err()
            .to_string();
        assert_eq!(
            msg,
            "uncertainty[\"K\"] must be a relative half-width below 1 (K (1 + rel U(-1, 1)) \
             with rel >= 1 can be zero or change sign; 10 % is 0.1), got 10"
        );
        let msg = Uncertainty::Normal(1.0)
            .validate("T")
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("uncertainty[\"T\"] must be a relative standard deviation below 1")
                && msg.ends_with("got 1"),
            "{msg}"
        );
        // Below 1 a uniform draw keeps the sign: 1 + rel (2 u - 1) > 0 for u in [0, 1).
        let rng = Rng::new(5);
        let runs: [u64; 32] = std::array::from_fn(|l| l as u64);
        for index in 0..64 {
            let drawn = Uncertainty::Uniform(0.999).draw_lanes(-0.063, &rng, &runs, index);
            assert!(drawn.0.iter().all(|&v| v < 0.0), "{drawn:?}");
        }
    }
}
