//! The solver decision for the horizon law (benchmark only; not part of smpc_rs's
//! dependency tree): the QPs of scenario S2 (the paper's ship at ts = 1 s, a 0.2 rad
//! course change, rudder +-35 deg and +-2.32 deg/s, horizon 30) solved by smpc_rs's dense
//! active-set method for box + rate constraints and by Clarabel (interior point, pure
//! Rust). The QPs are built the way the law builds them (docs/theory.md, 11.3): the ship
//! rolled forward along the inputs the law applied next, linearised by finite
//! differences of whole rollouts, `H = A^T A + rho D^T D`, `q = A^T (e - A v0) - rho u(k-1) e_0`.
//!
//! `cargo run --release` in this folder prints per-QP medians and the agreement.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use smpc_rs::control::planner::qp::{BoxRateQp, QpStatus, QpWorkspace};
use smpc_rs::control::{SelectedLaw, SmpcConfig, SmpcHorizon};
use smpc_rs::{simulate, BuiltinPlant, Plant, RunConfig, Signal, Smpc};

const N: usize = 30;
const LAM: f64 = -0.9;
const RATE_WEIGHT: f64 = 1e-8;

struct Qp {
    h: Vec<f64>,
    q: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    down: f64,
    up: f64,
    u_prev: f64,
}

impl Qp {
    fn problem(&self) -> BoxRateQp<'_> {
        BoxRateQp {
            h: &self.h,
            q: &self.q,
            lo: &self.lo,
            hi: &self.hi,
            down: self.down,
            up: self.up,
            u_prev: self.u_prev,
        }
    }
    fn cost(&self, v: &[f64]) -> f64 {
        let mut c = 0.0;
        for i in 0..N {
            c += self.q[i] * v[i];
            for j in 0..N {
                c += 0.5 * v[i] * self.h[i * N + j] * v[j];
            }
        }
        c
    }
}

/// The residuals `e_j = s^(k+j)` (gamma = sigma = 0) of the ship from `xi` along `v`.
fn residuals(ship: &BuiltinPlant, xi: [f64; 2], yd: f64, v: &[f64]) -> Vec<f64> {
    let mut x = xi;
    v.iter()
        .map(|&u| {
            let (f, g) = ship.drift_gain(&x, &[]);
            x = [x[1], f + g * u];
            (x[1] - yd) + LAM * (x[0] - yd)
        })
        .collect()
}

fn build(ship: &BuiltinPlant, xi: [f64; 2], u_prev: f64, v0: &[f64], limits: (f64, f64)) -> Qp {
    let (box_, rate) = limits;
    let e = residuals(ship, xi, 0.2, v0);
    // A[j][i] = d e_j / d v_i by central differences of whole rollouts.
    let mut a = vec![0.0; N * N];
    for i in 0..N {
        let delta = 1e-6;
        let (mut plus, mut minus) = (v0.to_vec(), v0.to_vec());
        plus[i] += delta;
        minus[i] -= delta;
        let (ep, em) = (
            residuals(ship, xi, 0.2, &plus),
            residuals(ship, xi, 0.2, &minus),
        );
        for j in 0..N {
            a[j * N + i] = (ep[j] - em[j]) / (2.0 * delta);
        }
    }
    let mut h = vec![0.0; N * N];
    let mut q = vec![0.0; N];
    for r in 0..N {
        let av: f64 = (0..N).map(|i| a[r * N + i] * v0[i]).sum();
        for i in 0..N {
            q[i] += a[r * N + i] * (e[r] - av);
            for j in 0..N {
                h[i * N + j] += a[r * N + i] * a[r * N + j];
            }
        }
    }
    for i in 0..N {
        h[i * N + i] += RATE_WEIGHT * if i + 1 < N { 2.0 } else { 1.0 };
        if i + 1 < N {
            h[i * N + i + 1] -= RATE_WEIGHT;
            h[(i + 1) * N + i] -= RATE_WEIGHT;
        }
    }
    q[0] -= RATE_WEIGHT * u_prev;
    let scale = (0..N).fold(0.0f64, |s, i| s.max(h[i * N + i]));
    h.iter_mut().for_each(|x| *x /= scale);
    q.iter_mut().for_each(|x| *x /= scale);
    Qp {
        h,
        q,
        lo: vec![-box_; N],
        hi: vec![box_; N],
        down: -rate,
        up: rate,
        u_prev,
    }
}

/// Clarabel on the same QP: `min 1/2 v^T H v + q^T v` s.t. `C v <= d` (box and rate rows).
fn clarabel(qp: &Qp) -> (Vec<f64>, SolverStatus) {
    let (mut pi, mut pj, mut pv) = (vec![], vec![], vec![]);
    for j in 0..N {
        for i in 0..=j {
            pi.push(i);
            pj.push(j);
            pv.push(qp.h[i * N + j]);
        }
    }
    let p = CscMatrix::new_from_triplets(N, N, pi, pj, pv);
    let (mut ai, mut aj, mut av, mut b) = (vec![], vec![], vec![], vec![]);
    let mut row = 0;
    for j in 0..N {
        for (sign, bound) in [(1.0, qp.hi[j]), (-1.0, -qp.lo[j])] {
            ai.push(row);
            aj.push(j);
            av.push(sign);
            b.push(bound);
            row += 1;
        }
        let shift = if j == 0 { qp.u_prev } else { 0.0 };
        for (sign, bound) in [(1.0, qp.up + shift), (-1.0, -qp.down - shift)] {
            ai.push(row);
            aj.push(j);
            av.push(sign);
            if j > 0 {
                ai.push(row);
                aj.push(j - 1);
                av.push(-sign);
            }
            b.push(bound);
            row += 1;
        }
    }
    let a = CscMatrix::new_from_triplets(row, N, ai, aj, av);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .unwrap();
    let cones = [NonnegativeConeT(row)];
    let mut solver = DefaultSolver::new(&p, &qp.q, &a, &b, &cones, settings).unwrap();
    solver.solve();
    (solver.solution.x.clone(), solver.solution.status)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
    let (box_, rate) = (35f64.to_radians(), 2.32f64.to_radians());
    let law = Smpc::new(SmpcConfig {
        gamma: 0.0,
        sigma: 0.0,
        u_min: Some(-box_),
        u_max: Some(box_),
        du_max: Some(rate),
        horizon: N as i64,
        rate_weight: RATE_WEIGHT,
        ..SmpcConfig::new(vec![LAM])
    })
    .unwrap();
    let law = SmpcHorizon::selected_by(&law).expect("horizon > 1");
    let steps = 200 + N;
    let cfg = RunConfig {
        steps,
        reference: Signal::Constant(0.2),
        disturbance: Signal::Constant(0.05),
        x0: &[0.0, 0.0],
        eta0: None,
        threshold: f64::INFINITY,
    };
    let run = simulate(&ship, &ship, &law, &cfg).unwrap();
    let qps: Vec<Qp> = (0..200)
        .map(|k| {
            let xi = [run.x[2 * k], run.x[2 * k + 1]];
            let u_prev = if k == 0 { 0.0 } else { run.u[k - 1] };
            build(&ship, xi, u_prev, &run.u[k..k + N], (box_, rate))
        })
        .collect();

    let reps = 20;
    let mut ws = QpWorkspace::default();
    let (mut active_warm, mut active_cold, mut iters_warm, mut iters_cold) =
        (vec![], vec![], 0usize, 0usize);
    let mut sol_active = vec![vec![0.0; N]; qps.len()];
    for (k, qp) in qps.iter().enumerate() {
        // The law's warm start: the previous step's solution shifted, its last input repeated.
        let warm: Vec<f64> = if k == 0 {
            vec![0.0; N]
        } else {
            let prev = &sol_active[k - 1];
            prev[1..].iter().chain(&prev[N - 1..]).copied().collect()
        };
        let mut tw = vec![];
        let mut tc = vec![];
        for _ in 0..reps {
            let mut v = warm.clone();
            let t = Instant::now();
            let st = qp.problem().solve(&mut v, &mut ws);
            tw.push(t.elapsed().as_secs_f64());
            assert_eq!(st, QpStatus::Optimal);
            sol_active[k] = v;
            let mut v = vec![qp.u_prev; N];
            let t = Instant::now();
            qp.problem().solve(&mut v, &mut ws);
            tc.push(t.elapsed().as_secs_f64());
        }
        let mut v = warm.clone();
        qp.problem().solve(&mut v, &mut ws);
        iters_warm += ws.iterations();
        let mut v = vec![qp.u_prev; N];
        qp.problem().solve(&mut v, &mut ws);
        iters_cold += ws.iterations();
        active_warm.push(median(tw));
        active_cold.push(median(tc));
    }
    let mut clar = vec![];
    let (mut worst_gap, mut worst_dx) = (0.0f64, 0.0f64);
    for (k, qp) in qps.iter().enumerate() {
        let mut t = vec![];
        let mut x = vec![];
        for _ in 0..reps.min(5) {
            let t0 = Instant::now();
            let (sol, status) = clarabel(qp);
            t.push(t0.elapsed().as_secs_f64());
            assert!(
                matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved),
                "{status:?}"
            );
            x = sol;
        }
        clar.push(median(t));
        let gap = qp.cost(&sol_active[k]) - qp.cost(&x);
        worst_gap = worst_gap.max(gap / (1.0 + qp.cost(&x).abs()));
        let dx = x
            .iter()
            .zip(&sol_active[k])
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        worst_dx = worst_dx.max(dx);
    }
    let us = |v: &[f64]| median(v.to_vec()) * 1e6;
    let transient = |v: &[f64]| median(v[..80].to_vec()) * 1e6;
    println!("S2 QPs: N = {N}, 200 steps (box + rate constraints, 4N rows)");
    println!("| solver | median us per QP | median, steps 0-79 (limits active) | active-set iterations per QP |");
    println!("|---|---|---|---|");
    println!(
        "| smpc_rs active set, warm start | {:.2} | {:.2} | {:.2} |",
        us(&active_warm),
        transient(&active_warm),
        iters_warm as f64 / qps.len() as f64
    );
    println!(
        "| smpc_rs active set, cold start | {:.2} | {:.2} | {:.2} |",
        us(&active_cold),
        transient(&active_cold),
        iters_cold as f64 / qps.len() as f64
    );
    println!(
        "| Clarabel 0.11.1 (default settings) | {:.1} | {:.1} | - |",
        us(&clar),
        transient(&clar)
    );
    println!(
        "ratio Clarabel / active set (warm): {:.0}x; largest cost excess of the active set over Clarabel (relative): {:.1e}; largest |v_active - v_clarabel|: {:.1e}",
        us(&clar) / us(&active_warm),
        worst_gap,
        worst_dx
    );
}
