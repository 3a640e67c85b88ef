//! Disturbance processes `d(k)` and where they enter the plant.
//!
//! Each process draws from the counter-based [`Rng`] keyed by `(seed, run, step)`,
//! so run `i` sees the same disturbance whatever batch, thread or call it runs in.
//! A disturbance is a sum of terms; each term enters the matched channel (the
//! plant's disturbance input of the `x_r` equation, scaled by its disturbance
//! gain) or an unmatched one (added to `x_i(k+1)`, `i < r`, or to `eta_i(k+1)`).

use crate::error::{number, Error, Result};
use crate::lanes::{Lanes, Real};
use crate::random::{stream, Rng, PER_RUN};

/// One scalar process over steps `k`.
#[derive(Debug, Clone, PartialEq)]
pub enum Process {
    /// `d(k) = value`.
    Constant(f64),
    /// White Gaussian: `d(k) = mean + std * n(k)`, fresh every step.
    Gaussian {
        /// Mean of `d(k)`.
        mean: f64,
        /// Standard deviation of `d(k)`, `>= 0`.
        std: f64,
    },
    /// White uniform on `(low, high)`, fresh every step.
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end, `>= low` (`low == high` is the constant `low`).
        high: f64,
    },
    /// `d(k) = amplitude * sin(2 pi k / period + phase)`, `period` in steps; `phase = None`
    /// draws a phase uniformly in `(0, 2 pi)` per run.
    Sine {
        /// Amplitude, in the units of `d`.
        amplitude: f64,
        /// Period in steps (`> 0`, need not be an integer).
        period: f64,
        /// Phase at `k = 0` (rad); `None`: drawn per run.
        phase: Option<f64>,
    },
    /// `d(0) = 0`, `d(k+1) = clip(d(k) + step_std * n(k), -bound, bound)`.
    RandomWalk {
        /// Standard deviation of one step's increment, `>= 0`.
        step_std: f64,
        /// The walk is clipped to `[-bound, bound]`, `bound > 0` (`inf`: unbounded).
        bound: f64,
    },
    /// The same samples for every run; must cover every step.
    Sequence(Vec<f64>),
}

/// Where a term enters the plant (indices are 1-based, as in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// The plant's disturbance input: `x_r(k+1) += disturbance_gain * d(k)`.
    Matched,
    /// `x_i(k+1) += d(k)`, `1 <= i < r` (unmatched).
    Chain(usize),
    /// `eta_i(k+1) += d(k)`, `1 <= i <= eta_dim` (unmatched).
    Eta(usize),
}

/// One term of a disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// The term's `d(k)`.
    pub process: Process,
    /// The equation it is added to.
    pub channel: Channel,
}

/// A sum of terms. The empty sum is no disturbance.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Disturbance {
    /// The terms, each drawing from its own stream (`stream::DISTURBANCE + j` for term `j`).
    pub terms: Vec<Term>,
}

fn check(ok: bool, name: &str, allowed: &str, got: f64) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::out_of_range(name, allowed, got))
    }
}

impl Process {
    /// Checks the process's parameters, and that a sequence covers `steps`.
    pub fn validate(&self, steps: usize) -> Result<()> {
        let fin = |v: f64| v.is_finite();
        match self {
            Process::Constant(v) => check(fin(*v), "Constant.value", "a finite number", *v),
            Process::Gaussian { mean, std } => {
                check(fin(*mean), "Gaussian.mean", "a finite number", *mean)?;
                check(
                    fin(*std) && *std >= 0.0,
                    "Gaussian.std",
                    "a finite number >= 0",
                    *std,
                )
            }
            Process::Uniform { low, high } => {
                check(fin(*low), "Uniform.low", "a finite number", *low)?;
                check(
                    fin(*high) && high >= low,
                    "Uniform.high",
                    &format!("finite and >= low = {}", number(*low)),
                    *high,
                )?;
                // The width scales every draw: it must be a double too.
                check(
                    fin(high - low),
                    "Uniform.high",
                    &format!(
                        "within f64::MAX of low = {} (high - low overflows)",
                        number(*low)
                    ),
                    *high,
                )
            }
            Process::Sine {
                amplitude,
                period,
                phase,
            } => {
                check(
                    fin(*amplitude),
                    "Sine.amplitude",
                    "a finite number",
                    *amplitude,
                )?;
                check(
                    fin(*period) && *period > 0.0,
                    "Sine.period",
                    "a finite number of steps > 0",
                    *period,
                )?;
                let p = phase.unwrap_or(0.0);
                check(fin(p), "Sine.phase", "a finite number or None", p)?;
                // The sine's argument, computed as `sample` does, must stay finite up to
                // the last step (it grows with k; a drawn phase is below 2 pi).
                let tau = std::f64::consts::TAU;
                let last = steps.saturating_sub(1) as f64;
                check(
                    fin(tau * last / period + phase.unwrap_or(tau).max(0.0)),
                    "Sine.period",
                    &format!(
                        "long enough that 2 pi k / period + phase is finite for every step \
                         (k up to {last}: a period of at least about {:.1e} steps)",
                        tau * last / f64::MAX
                    ),
                    *period,
                )
            }
            Process::RandomWalk { step_std, bound } => {
                check(
                    fin(*step_std) && *step_std >= 0.0,
                    "RandomWalk.step_std",
                    "a finite number >= 0",
                    *step_std,
                )?;
                check(
                    *bound > 0.0,
                    "RandomWalk.bound",
                    "a number > 0 (inf for none)",
                    *bound,
                )
            }
            Process::Sequence(v) => {
                if v.len() < steps {
                    return Err(Error::Length {
                        name: "Sequence".to_owned(),
                        expected: format!("it must cover every step (at least {steps} samples)"),
                        got: v.len(),
                    });
                }
                crate::error::all_finite("Sequence", &v[..steps])
            }
        }
    }
}

impl Disturbance {
    /// A single matched term.
    pub fn matched(process: Process) -> Self {
        Disturbance {
            terms: vec![Term {
                process,
                channel: Channel::Matched,
            }],
        }
    }

    /// Checks every term against the run length and the plant's shape.
    pub fn validate(&self, steps: usize, r: usize, eta_dim: usize) -> Result<()> {
        for term in &self.terms {
            term.process.validate(steps)?;
            match term.channel {
                Channel::Matched => {}
                Channel::Chain(i) if (1..r).contains(&i) => {}
                Channel::Eta(i) if (1..=eta_dim).contains(&i) => {}
                Channel::Chain(i) => {
                    return Err(Error::Mismatch(format!(
                        "disturbance channel x{i}: unmatched chain channels are x1 .. x{} (the plant has r = {r})",
                        r.saturating_sub(1)
                    )))
                }
                Channel::Eta(i) => {
                    return Err(Error::Mismatch(format!(
                        "disturbance channel eta{i}: the plant has eta_dim = {eta_dim}"
                    )))
                }
            }
        }
        Ok(())
    }
}

/// Steps of normals kept ready ahead of the loop (even).
pub const AHEAD: usize = 8;

/// Per-run state of a disturbance over `L` lanes: a phase or a walk value per term,
/// and per term the standard normals of the next [`AHEAD`] steps.
///
/// The per-step normal of term `j` at step `k` is `Rng::normal_pair(run, k & !1, stream)`'s
/// first value for even `k` and its second for odd `k`: one Philox call, one `ln` and one
/// square root serve two steps. It stays a pure function of `(seed, run, step, stream)`
/// (the even step numbers never meet the per-run slot `PER_RUN`, which is odd).
///
/// The pair for steps `k + AHEAD - 1, k + AHEAD` is drawn at (odd) step `k`: it depends
/// on nothing the loop computes, so the CPU draws it while the step's own chain of
/// dependent operations (the law's division, the plant) runs, and it is ready long
/// before it is needed.
#[derive(Debug, Clone)]
pub struct DisturbanceLanes<const L: usize> {
    state: Vec<[f64; L]>,
    /// `normals[j][k % AHEAD]`: term `j`'s normals at step `k` (in `Lanes`, aligned to
    /// a cache line, so no 512-bit load of them straddles two lines).
    normals: Vec<[Lanes<L>; AHEAD]>,
}

/// Term `stream`'s standard normal at step `k` for every lane, from `ring` (see
/// [`DisturbanceLanes`]); steps must come in order from 0.
#[inline(always)]
fn ring_normal<const L: usize>(
    ring: &mut [Lanes<L>; AHEAD],
    rng: &Rng,
    runs: &[u64; L],
    k: usize,
    stream: u32,
) -> Lanes<L> {
    if k == 0 {
        for (i, pair) in ring.chunks_exact_mut(2).enumerate() {
            (pair[0], pair[1]) = rng.normal_pairs(runs, (2 * i) as u32, stream);
        }
    }
    let z = ring[k % AHEAD];
    if k % 2 == 1 {
        // Steps k - 1 and k are used: their slots take the pair AHEAD steps on.
        let start = k - 1 + AHEAD;
        (ring[start % AHEAD], ring[(start + 1) % AHEAD]) =
            rng.normal_pairs(runs, start as u32, stream);
    }
    z
}

impl<const L: usize> DisturbanceLanes<L> {
    /// The state at `k = 0` for the runs in `runs` (a phase per run for random-phase sines).
    pub fn new(dist: &Disturbance, rng: &Rng, runs: &[u64; L]) -> Self {
        let state = dist
            .terms
            .iter()
            .enumerate()
            .map(|(j, term)| match term.process {
                Process::Sine { phase: Some(p), .. } => [p; L],
                Process::Sine { phase: None, .. } => std::array::from_fn(|l| {
                    std::f64::consts::TAU
                        * rng.uniform(runs[l], PER_RUN, stream::DISTURBANCE + j as u32)
                }),
                _ => [0.0; L],
            })
            .collect();
        DisturbanceLanes {
            state,
            normals: vec![[Lanes::splat(0.0); AHEAD]; dist.terms.len()],
        }
    }

    /// Term `j`'s value at step `k` for every lane, advancing its state.
    #[inline(always)]
    pub fn sample(
        &mut self,
        dist: &Disturbance,
        j: usize,
        rng: &Rng,
        runs: &[u64; L],
        k: usize,
    ) -> Lanes<L> {
        let stream = stream::DISTURBANCE + j as u32;
        let step = k as u32;
        let state = &mut self.state[j];
        // Explicit loops rather than array::from_fn: they inline and vectorise.
        let mut out = Lanes::splat(0.0);
        match &dist.terms[j].process {
            Process::Constant(v) => out = Lanes::splat(*v),
            Process::Gaussian { mean, std } => {
                let z = ring_normal(&mut self.normals[j], rng, runs, k, stream);
                for (o, z) in out.0.iter_mut().zip(z.0.iter()) {
                    *o = mean + std * z;
                }
            }
            Process::Uniform { low, high } => {
                for (o, run) in out.0.iter_mut().zip(runs) {
                    *o = low + (high - low) * rng.uniform(*run, step, stream);
                }
            }
            Process::Sine {
                amplitude, period, ..
            } => {
                let arg = std::f64::consts::TAU * k as f64 / period;
                for (o, phase) in out.0.iter_mut().zip(state.iter()) {
                    *o = amplitude * (arg + phase).sin();
                }
            }
            Process::RandomWalk { step_std, bound } => {
                out = Lanes(*state);
                let z = ring_normal(&mut self.normals[j], rng, runs, k, stream);
                for (w, z) in state.iter_mut().zip(z.0.iter()) {
                    *w = (*w + step_std * z).clamp(-bound, *bound);
                }
            }
            Process::Sequence(v) => out = Lanes::splat(v[k]),
        }
        out
    }
}
