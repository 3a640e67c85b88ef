//! Which compiled instance of the step loop a batch runs. The loop is compiled once per
//! plant type: the ship (the workload studies are made of) gets its own instances, every
//! other plant and model pairing runs through the [`BuiltinPlant`] enum.

use super::checks::LaneState;
use super::state::Fixed;
use super::step_loop::step_loop;
use super::{Study, Trajectory};
use crate::control::Controller;
use crate::interrupt::Interrupt;
use crate::lanes::Lanes;
use crate::metrics::{BlockedMetrics, MetricValues, MetricsAcc, GROUP};
use crate::plant::BuiltinPlant;

/// Runs the step loop for `plant` (the lanes' true plants) and `model` (the controller's,
/// the same in every lane) and returns the lanes' metrics (`None` if `stop_now` stopped it).
///
/// The ship runs with its coefficients precomputed (`kernel`) and its state (r = 2, no
/// eta) in fixed-size arrays, so that the state stays in registers across steps; other
/// plants keep vectors. A batch without recorded runs gets an instance without the
/// recording code. A single run (`simulate`, latency-bound) takes its metrics in step by
/// step ([`MetricsAcc`]), a batch in blocks ([`BlockedMetrics`]: short of registers,
/// and the fixed-size state only pays with the metrics out of the way). `ESTIMATE`: the
/// study has an estimator, which runs the generic instance with the estimator stage.
#[inline(always)]
pub(super) fn run_loop<C: Controller, const L: usize, const ESTIMATE: bool>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    plant: &BuiltinPlant<Lanes<L>>,
    model: &BuiltinPlant<Lanes<L>>,
    lanes: LaneState<'_, L>,
    stop_now: Interrupt<'_>,
) -> Option<MetricValues<Lanes<L>>> {
    if ESTIMATE {
        // With an estimator: the generic instance (the filters' cost is the step's).
        return estimated_loop(study, runs, recorders, plant, model, lanes, stop_now);
    }
    match (plant, study.model) {
        (BuiltinPlant::ShipCourse(p), BuiltinPlant::ShipCourse(m)) => {
            let (p, m) = (p.kernel(), m.splat_kernel());
            macro_rules! ship_loop {
                ($a:ty, $record:literal) => {
                    step_loop::<_, _, _, Fixed<L, 2>, Fixed<L, 0>, $a, L, $record, false>(
                        study, runs, recorders, &p, &m, lanes, stop_now,
                    )
                };
            }
            if L == 1 {
                ship_loop!(MetricsAcc<Lanes<L>>, true)
            } else if recorders.iter().all(Option::is_none) {
                ship_loop!(BlockedMetrics<L, GROUP>, false)
            } else {
                ship_loop!(BlockedMetrics<L, GROUP>, true)
            }
        }
        _ => generic_loop::<_, L, false>(study, runs, recorders, plant, model, lanes, stop_now),
    }
}

/// The generic instance, with the estimator stage or without.
#[inline(always)]
fn generic_loop<C: Controller, const L: usize, const ESTIMATE: bool>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    plant: &BuiltinPlant<Lanes<L>>,
    model: &BuiltinPlant<Lanes<L>>,
    lanes: LaneState<'_, L>,
    stop_now: Interrupt<'_>,
) -> Option<MetricValues<Lanes<L>>> {
    type Buffers<const L: usize> = Vec<Lanes<L>>;
    step_loop::<_, _, _, Buffers<L>, Buffers<L>, BlockedMetrics<L, GROUP>, L, true, ESTIMATE>(
        study, runs, recorders, plant, model, lanes, stop_now,
    )
}

/// [`generic_loop`] with the estimator stage (out of line in debug builds, whose frames
/// would otherwise hold both instances' buffers on one thread's stack).
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
fn estimated_loop<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    plant: &BuiltinPlant<Lanes<L>>,
    model: &BuiltinPlant<Lanes<L>>,
    lanes: LaneState<'_, L>,
    stop_now: Interrupt<'_>,
) -> Option<MetricValues<Lanes<L>>> {
    generic_loop::<_, L, true>(study, runs, recorders, plant, model, lanes, stop_now)
}
