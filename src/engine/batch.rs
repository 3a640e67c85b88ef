//! One batch from start to end: the per-run draws, the lanes' plant and model, the
//! step loop, and each lane's result.

use super::checks::{stop, LaneState};
use super::instance::run_loop;
use super::step_loop::LoopArgs;
use super::{BatchOutput, DivergenceReason, RunMetrics, Study, Trajectory};
use crate::control::Controller;
use crate::cpu::Build;
use crate::interrupt::Interrupt;
use crate::lanes::{Lanes, Real};
use crate::plant::BuiltinPlant;
use crate::random::Rng;

/// Runs the batch in the build `build` (see [`super::run_batch_until`]).
///
/// # Safety
/// The CPU must support `build`.
#[inline(always)]
pub(super) unsafe fn run<C: Controller, const L: usize>(
    build: Build,
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    stop_now: Interrupt<'_>,
) -> BatchOutput<L> {
    let sc = study.scenario;
    let rng = Rng::new(sc.seed);

    // Per-run draws: true plant parameters (invalid draws stop the run at k = 0).
    let mut alive = [true; L];
    let mut divergence: [Option<(usize, DivergenceReason)>; L] = [None; L];
    let params = study.draw_params(&rng, runs);
    let (valid, lane_params) = study.valid_params(&params);
    for l in 0..L {
        if !valid[l] {
            stop(
                &mut divergence[l],
                &mut alive[l],
                0,
                DivergenceReason::InvalidParameters,
            );
        }
        // A spare lane (its run is an earlier lane's: see `run_batch`) is not run.
        if runs[..l].contains(&runs[l]) {
            alive[l] = false;
        }
    }
    let plant: BuiltinPlant<Lanes<L>> = study.plant.map_values(|j, _| lane_params[j]);
    let model: BuiltinPlant<Lanes<L>> = study.model.map_values(|_, v| Lanes::splat(v));

    let lanes = LaneState {
        alive: &mut alive,
        divergence: &mut divergence,
    };
    let args = LoopArgs {
        study,
        runs,
        recorders,
        plant: &plant,
        model: &model,
        lanes,
        stop_now,
    };
    // SAFETY: the caller's guarantee.
    let Some(values) = (unsafe { run_loop(build, args) }) else {
        return BatchOutput {
            metrics: [RunMetrics::default(); L],
            params,
            interrupted: true,
        };
    };

    let metrics = std::array::from_fn(|l| {
        if alive[l] {
            RunMetrics::from(values.map(|v| v.0[l]))
        } else {
            RunMetrics {
                divergence: divergence[l],
                ..RunMetrics::default()
            }
        }
    });
    for (l, rec) in recorders.iter_mut().enumerate() {
        if let Some(tr) = rec {
            tr.divergence = divergence[l];
        }
    }
    BatchOutput {
        metrics,
        params,
        interrupted: false,
    }
}
