//! Monte Carlo studies: many runs of one study, in batches of [`BATCH`] lanes, on a
//! rayon pool. Run `i`'s result depends only on `(seed, i)`: not on the batch it
//! lands in, the thread count, or how runs are split across calls (`first_run`).
//! Memory is per run (metrics and drawn parameters), plus the trajectories asked for.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use rayon::prelude::*;
use rayon::ThreadPool;

use crate::control::Controller;
use crate::engine::{run_batch_until, RunMetrics, Study, Trajectory, BATCH};
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;
use crate::plant::Plant;

/// Shared between a running study and whoever watches it: cancel, and progress.
#[derive(Debug, Default)]
pub struct RunControl {
    /// Set to stop: batches not yet started are skipped, running ones stop within a
    /// chunk of steps ([`crate::interrupt`]).
    pub cancel: AtomicBool,
    /// Runs finished so far.
    pub done: AtomicU64,
}

/// What a study returns, in run order.
#[derive(Debug, Clone)]
pub struct MonteCarloOutput {
    /// Each run's metrics, one per run from `first_run` on ([`RunMetrics::default`]
    /// for a run a cancelled study skipped or stopped).
    pub metrics: Vec<RunMetrics>,
    /// Row-major `(runs, n_params)`: each run's true plant parameters (NaN for a skipped
    /// run; empty for a plant without parameters).
    pub params: Vec<f64>,
    /// `(run index, trajectory)` for each recorded run, by run index.
    pub trajectories: Vec<(u64, Trajectory)>,
    /// True if [`RunControl::cancel`] was set by the end of the study: the runs not
    /// finished by then hold [`RunMetrics::default`] (possibly none, if it came after the
    /// last one) and their recorded trajectories end early.
    pub cancelled: bool,
}

/// Stack of each worker thread. An optimised build's batch frame is kilobytes, but an
/// unoptimised one (tests, debug builds of programs using the crate) inlines the whole
/// step loop into one frame of several MiB, above the 2 MiB threads get by default.
const WORKER_STACK: usize = 32 << 20;

/// The studies' thread pools, one per thread count (0: all cores), each started once for
/// this process and kept: starting one cost a study of a few runs about 4 ms, which a sweep
/// paid at every grid point. A forked child finds its parent's pools without their threads
/// and starts its own (the parent's are leaked, never joined).
static POOLS: Mutex<KeptPools> = Mutex::new(KeptPools {
    pid: 0,
    pools: Vec::new(),
});

/// The kept pools by thread count, and the process that started them.
struct KeptPools {
    pid: u32,
    pools: Vec<(usize, Arc<ThreadPool>)>,
}

/// At most this many thread counts keep their pool (others are started per study).
const KEPT_POOLS: usize = 8;

/// The pool of `threads` worker threads (0: all cores) for a study, kept and shared with
/// later studies when `shared`. A study whose plant or model calls Python (a
/// `PythonPlant`) gets a pool of its own, as before the pools were kept: its callables may
/// run studies of their own, whose workers must not be the ones waiting in those
/// callables. The kept pools' workers never run Python, so they never wait on a study.
fn worker_pool(threads: usize, shared: bool) -> Result<Arc<ThreadPool>> {
    if !shared || rayon::current_thread_index().is_some() {
        return start_pool(threads);
    }
    let mut kept = POOLS.lock().unwrap_or_else(PoisonError::into_inner);
    let KeptPools { pid, pools } = &mut *kept;
    if *pid != std::process::id() {
        std::mem::forget(std::mem::take(pools));
        *pid = std::process::id();
    }
    if let Some((_, pool)) = pools.iter().find(|(n, _)| *n == threads) {
        return Ok(Arc::clone(pool));
    }
    let pool = start_pool(threads)?;
    if pools.len() < KEPT_POOLS {
        pools.push((threads, Arc::clone(&pool)));
    }
    Ok(pool)
}

/// A new pool of `threads` worker threads (0: all cores).
fn start_pool(threads: usize) -> Result<Arc<ThreadPool>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .stack_size(WORKER_STACK)
        .build()
        .map_err(|e| Error::Resource(format!("threads: could not start the thread pool: {e}")))?;
    Ok(Arc::new(pool))
}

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
/// `record` lists run indices whose full trajectories are kept. A cancel while the
/// result buffers are being filled, before any run, is [`Error::Interrupted`].
pub fn monte_carlo<C: Controller + Sync>(
    study: &Study<C>,
    first_run: u64,
    runs: usize,
    record: &[u64],
    threads: Option<usize>,
    control: &RunControl,
) -> Result<MonteCarloOutput> {
    check(study, first_run, runs, record, threads)?;
    let calls_python = Plant::<f64>::evaluates_per_run(study.plant)
        || Plant::<f64>::evaluates_per_run(study.model);
    let pool = worker_pool(threads.unwrap_or(0), !calls_python)?;

    let n_params = study.plant.param_names().len();
    let (r, m, steps) = (
        Plant::<f64>::r(study.plant),
        Plant::<f64>::eta_dim(study.plant),
        study.scenario.steps,
    );
    let cancelled = || control.cancel.load(Ordering::Relaxed);
    let stop_now = Interrupt::new(&cancelled);
    // The results' buffers, filled before the runs start (a cancel then stops the study
    // with `Error::Interrupted`).
    let results = || format!("runs = {runs} (metrics and drawn parameters)");
    let results_bytes = runs as u128 * crate::engine::core_bytes_per_run(n_params) as u128;
    let mut metrics = crate::memory::filled(
        runs,
        RunMetrics::default(),
        results,
        results_bytes,
        stop_now,
    )?;
    // One row of `stride` per run; a plant without parameters still gets a (dummy) column,
    // so that the row chunks below pair with the batches.
    let stride = n_params.max(1);
    let mut params = crate::memory::filled(
        runs.saturating_mul(stride),
        f64::NAN,
        results,
        results_bytes,
        stop_now,
    )?;
    let recorded = recorders(record, steps, r, m, stop_now)?;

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
                // This batch's recorded runs (each run is in one batch: the locks never wait).
                let first = recorded.partition_point(|(i, _)| *i < start);
                // `start + n` may be 2^64 (the last run is u64::MAX): count from `start`.
                let last =
                    first + recorded[first..].partition_point(|(i, _)| *i - start < n as u64);
                let mut guards: Vec<_> = recorded[first..last]
                    .iter()
                    .map(|(i, t)| (*i, t.lock().unwrap_or_else(PoisonError::into_inner)))
                    .collect();
                let mut recorders: [Option<&mut Trajectory>; BATCH] = [const { None }; BATCH];
                for (i, trace) in guards.iter_mut() {
                    recorders[(*i - start) as usize] = Some(&mut **trace);
                }
                let out = run_batch_until::<C, BATCH>(study, &lanes, &mut recorders, stop_now);
                if out.interrupted {
                    return;
                }
                metrics.copy_from_slice(&out.metrics[..n]);
                for (l, row) in params.chunks_mut(stride).enumerate() {
                    for (slot, drawn) in row.iter_mut().zip(&out.params) {
                        *slot = drawn.0[l];
                    }
                }
                control.done.fetch_add(n as u64, Ordering::Relaxed);
            });
    });

    if n_params == 0 {
        params.clear();
    }
    let trajectories = recorded
        .into_iter()
        .map(|(i, t)| (i, t.into_inner().unwrap_or_else(PoisonError::into_inner)))
        .collect();
    Ok(MonteCarloOutput {
        metrics,
        params,
        trajectories,
        cancelled: control.cancel.load(Ordering::Relaxed),
    })
}

/// The trajectories of the recorded runs `record` (sorted, each once), allocated before
/// the study starts so that a request too large fails at once.
fn recorders(
    record: &[u64],
    steps: usize,
    r: usize,
    eta_dim: usize,
    stop_now: Interrupt<'_>,
) -> Result<Vec<(u64, Mutex<Trajectory>)>> {
    let mut runs = record.to_vec();
    runs.sort_unstable();
    runs.dedup();
    let bytes = runs.len() as u128
        * steps as u128
        * crate::memory::trajectory_bytes_per_step(r, eta_dim) as u128;
    let too_big = || Error::OutOfMemory {
        what: format!("record: {} recorded runs of steps = {steps}", runs.len()),
        bytes,
    };
    let mut out = Vec::new();
    out.try_reserve_exact(runs.len()).map_err(|_| too_big())?;
    for &i in &runs {
        let trace = Trajectory::try_new(steps, r, eta_dim, stop_now).map_err(|e| match e {
            Error::OutOfMemory { .. } => too_big(),
            other => other,
        })?;
        out.push((i, Mutex::new(trace)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A thread count's pool is started once and kept, with that many threads; another
    /// count gets its own, and so do a study inside a worker and one that calls Python.
    #[test]
    fn a_thread_counts_pool_is_kept() {
        let pool = |n| worker_pool(n, true).unwrap();
        let (a, b, c) = (pool(3), pool(3), pool(5));
        assert!(Arc::ptr_eq(&a, &b) && !Arc::ptr_eq(&a, &c));
        assert_eq!((a.current_num_threads(), c.current_num_threads()), (3, 5));
        // From inside a worker, or for a study that calls Python, a pool of its own.
        let nested = a.install(|| pool(3));
        let own = worker_pool(3, false).unwrap();
        for other in [nested, own] {
            assert!(!Arc::ptr_eq(&a, &other) && other.current_num_threads() == 3);
        }
    }
}
