//! Which compiled instance of the step loop a batch runs. The loop is compiled once per
//! plant type: the ship (the workload studies are made of) gets its own instances, every
//! other plant and model pairing runs through the [`BuiltinPlant`] enum.

use super::dispatch::{step_loop_in, step_loop_portable};
use super::state::Fixed;
use super::step_loop::{step_loop, LoopArgs};
use crate::control::Controller;
use crate::cpu::Build;
use crate::lanes::Lanes;
use crate::metrics::{BlockedMetrics, MetricValues, MetricsAcc, GROUP};
use crate::plant::BuiltinPlant;

/// The generic instance's state buffers (every plant but the ship's).
type Buffers<const L: usize> = Vec<Lanes<L>>;

/// Runs the step loop for `args.plant` (the lanes' true plants) and `args.model` (the
/// controller's, the same in every lane) in the build `build` and returns the lanes'
/// metrics (`None` if `stop_now` stopped it).
///
/// The ship runs with its coefficients precomputed (`kernel`) and its state (r = 2, no
/// eta) in fixed-size arrays, so that the state stays in registers across steps; other
/// plants keep vectors. A batch without recorded runs gets an instance without the
/// recording code. A single run (`simulate`, latency-bound) takes its metrics in step by
/// step ([`MetricsAcc`]), a batch in blocks ([`BlockedMetrics`]: short of registers,
/// and the fixed-size state only pays with the metrics out of the way). A study with an
/// estimator runs the generic instance with the estimator stage, in the portable build
/// only (the filters' cost is the step's; one build of that loop instead of three keeps
/// the release build's time down; the same bits on every build).
///
/// # Safety
/// The CPU must support `build`.
#[inline(always)]
pub(super) unsafe fn run_loop<C: Controller, const L: usize>(
    build: Build,
    args: LoopArgs<'_, '_, C, BuiltinPlant<Lanes<L>>, BuiltinPlant<Lanes<L>>, L>,
) -> Option<MetricValues<Lanes<L>>> {
    let LoopArgs {
        study,
        runs,
        recorders,
        plant,
        model,
        lanes,
        stop_now,
    } = args;
    type Blocked<const L: usize> = BlockedMetrics<L, GROUP>;
    if study.scenario.estimator.is_some() {
        return step_loop_portable::<_, _, _, Buffers<L>, Buffers<L>, Blocked<L>, L, true, true>(
            study, runs, recorders, plant, model, lanes, stop_now,
        );
    }
    match (plant, study.model) {
        (BuiltinPlant::ShipCourse(p), BuiltinPlant::ShipCourse(m)) => {
            let (p, m) = (p.kernel(), m.splat_kernel());
            let unrecorded = recorders.iter().all(Option::is_none);
            macro_rules! ship_loop {
                ($a:ty, $record:literal) => {
                    // Inlined into the batch's build ([`super::dispatch::batch_in`]).
                    step_loop::<_, _, _, Fixed<L, 2>, Fixed<L, 0>, $a, L, $record, false>(
                        study, runs, recorders, &p, &m, lanes, stop_now,
                    )
                };
            }
            if L == 1 {
                ship_loop!(MetricsAcc<Lanes<L>>, true)
            } else if unrecorded {
                ship_loop!(Blocked<L>, false)
            } else {
                ship_loop!(Blocked<L>, true)
            }
        }
        // SAFETY: the caller's guarantee.
        _ => unsafe {
            step_loop_in::<_, _, _, Buffers<L>, Buffers<L>, Blocked<L>, L, true, false>(
                build, study, runs, recorders, plant, model, lanes, stop_now,
            )
        },
    }
}
