//! Monte Carlo studies: many runs of one study, in batches of [`BATCH`] lanes, on a
//! rayon pool. Run `i`'s result depends only on `(seed, i)`: not on the batch it
//! lands in, the thread count, or how runs are split across calls (`first_run`).
//! Memory is per run (metrics and drawn parameters), plus the trajectories asked for.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use crate::control::Controller;
use crate::engine::{run_batch, RunMetrics, Study, Trajectory, BATCH};
use crate::error::{Error, Result};
use crate::plant::Plant;

/// Shared between a running study and whoever watches it: cancel, and progress.
#[derive(Debug, Default)]
pub struct RunControl {
    /// Set to stop: batches not yet started are skipped.
    pub cancel: AtomicBool,
    /// Runs finished so far.
    pub done: AtomicU64,
}

/// What a study returns, in run order.
#[derive(Debug, Clone)]
pub struct MonteCarloOutput {
    /// Each run's metrics, one per run from `first_run` on ([`RunMetrics::default`]
    /// for a run a cancelled study skipped).
    pub metrics: Vec<RunMetrics>,
    /// Row-major `(runs, n_params)`: each run's true plant parameters (NaN for a skipped
    /// run; empty for a plant without parameters).
    pub params: Vec<f64>,
    /// `(run index, trajectory)` for each recorded run, by run index.
    pub trajectories: Vec<(u64, Trajectory)>,
    /// True if [`RunControl::cancel`] was set by the end of the study: batches not yet
    /// started then were skipped (possibly none, if it came after the last one).
    pub cancelled: bool,
}

/// Stack of each worker thread. An optimised build's batch frame is kilobytes, but an
/// unoptimised one (tests, debug builds of programs using the crate) inlines the whole
/// step loop into one frame of several MiB, above the 2 MiB threads get by default.
const WORKER_STACK: usize = 32 << 20;

/// Checks a study's arguments as [`monte_carlo`] does before it runs anything: the
/// scenario against the plant, model and controller, `runs >= 1`, `first_run + runs`
/// within 64 bits, every `record` index in `[first_run, first_run + runs)`, `threads != 0`.
pub fn check<C: Controller>(
    study: &Study<C>,
    first_run: u64,
    runs: usize,
    record: &[u64],
    threads: Option<usize>,
) -> Result<()> {
    study
        .scenario
        .validate(study.plant, study.model, study.controller)?;
    if runs == 0 {
        return Err(Error::out_of_range("runs", "an integer >= 1", runs));
    }
    let last = first_run.checked_add(runs as u64 - 1).ok_or_else(|| {
        Error::out_of_range(
            "first_run",
            "such that first_run + runs fits in 64 bits",
            first_run,
        )
    })?;
    if let Some(&bad) = record.iter().find(|&&i| i < first_run || i > last) {
        return Err(Error::out_of_range(
            "record",
            &format!(
                "run indices in [first_run, first_run + runs) = [{first_run}, {})",
                last as u128 + 1
            ),
            bad,
        ));
    }
    if threads == Some(0) {
        return Err(Error::out_of_range(
            "threads",
            "an integer >= 1 or None (all cores)",
            0usize,
        ));
    }
    Ok(())
}

/// Runs `first_run .. first_run + runs` of `study` on `threads` threads (`None`: all cores).
/// `record` lists run indices whose full trajectories are kept.
pub fn monte_carlo<C: Controller + Sync>(
    study: &Study<C>,
    first_run: u64,
    runs: usize,
    record: &[u64],
    threads: Option<usize>,
    control: &RunControl,
) -> Result<MonteCarloOutput> {
    check(study, first_run, runs, record, threads)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .stack_size(WORKER_STACK)
        .build()
        .map_err(|e| Error::Resource(format!("threads: could not start the thread pool: {e}")))?;

    let n_params = study.plant.param_names().len();
    let (r, m, steps) = (
        Plant::<f64>::r(study.plant),
        Plant::<f64>::eta_dim(study.plant),
        study.scenario.steps,
    );
    let mut metrics = vec![RunMetrics::default(); runs];
    // One row of `stride` per run; a plant without parameters still gets a (dummy) column,
    // so that the row chunks below pair with the batches.
    let stride = n_params.max(1);
    let mut params = vec![f64::NAN; runs * stride];
    let recorded = Mutex::new(Vec::new());

    pool.install(|| {
        metrics
            .par_chunks_mut(BATCH)
            .zip(params.par_chunks_mut(BATCH * stride))
            .enumerate()
            .for_each(|(b, (metrics, params))| {
                if control.cancel.load(Ordering::Relaxed) {
                    return;
                }
                let start = first_run + (b * BATCH) as u64;
                let n = metrics.len();
                // A partial last batch repeats its last run in the spare lanes (results discarded).
                let lanes: [u64; BATCH] = std::array::from_fn(|l| start + l.min(n - 1) as u64);
                // Studies without recorded runs allocate nothing here (this vector is ~8 kB).
                let mut traces: Vec<Option<Trajectory>> = if record.is_empty() {
                    Vec::new()
                } else {
                    (0..BATCH)
                        .map(|l| {
                            (l < n && record.contains(&lanes[l]))
                                .then(|| Trajectory::new(steps, r, m))
                        })
                        .collect()
                };
                let mut recorders: [Option<&mut Trajectory>; BATCH] = [const { None }; BATCH];
                for (slot, trace) in recorders.iter_mut().zip(traces.iter_mut()) {
                    *slot = trace.as_mut();
                }
                let out = run_batch::<C, BATCH>(study, &lanes, &mut recorders);
                metrics.copy_from_slice(&out.metrics[..n]);
                for (l, row) in params.chunks_mut(stride).enumerate() {
                    for (slot, drawn) in row.iter_mut().zip(&out.params) {
                        *slot = drawn.0[l];
                    }
                }
                let kept: Vec<(u64, Trajectory)> = traces
                    .into_iter()
                    .enumerate()
                    .filter_map(|(l, t)| t.map(|t| (lanes[l], t)))
                    .collect();
                if !kept.is_empty() {
                    recorded
                        .lock()
                        .expect("no panics while holding the lock")
                        .extend(kept);
                }
                control.done.fetch_add(n as u64, Ordering::Relaxed);
            });
    });

    if n_params == 0 {
        params.clear();
    }
    let mut trajectories = recorded
        .into_inner()
        .expect("no panics while holding the lock");
    trajectories.sort_by_key(|(i, _)| *i);
    trajectories.dedup_by_key(|(i, _)| *i);
    Ok(MonteCarloOutput {
        metrics,
        params,
        trajectories,
        cancelled: control.cancel.load(Ordering::Relaxed),
    })
}
