//! The planner's iteration against its converged plan, its builds against each other,
//! and non-finite data.

use super::condensing::LaneWork;
use super::*;
use crate::cpu::{widest_build, Build};
use crate::plant::{BuiltinPlant, Integration, StateSpaceEquations, StateSpacePlant};

/// The start of a plan at `s(k)` and `u(k-1)`, with no correction and no estimate.
fn start(s: f64, u_prev: f64) -> PlanStart<f64> {
    PlanStart {
        s,
        s_bar: 0.0,
        u_prev,
        disturbance: None,
    }
}

/// The S2 ship (ts = 1 s) with the rudder's stops and rate, horizon 30.
fn s2(n: usize) -> Horizon {
    let surface = SlidingSurface::new(vec![-0.9]).unwrap();
    let (box_, rate) = (35f64.to_radians(), 2.32f64.to_radians());
    Horizon::new(
        n,
        &surface,
        0.0,
        0.3,
        0.0,
        1e-8,
        (-box_, box_),
        (-rate, rate),
    )
}

struct Case {
    plant: BuiltinPlant,
    xi: Vec<f64>,
    eta: Vec<f64>,
    yd: f64,
    u_prev: f64,
}

/// A state-space plant from its equations over the slots of `plant::state_space` (state
/// `eta1 ..`, then `u`, `d`) and its normal form as derived by hand, with `par1 = a`.
fn state_space(
    dynamics: &[&str],
    (coordinates, f, g, dgain): (&[&str], &str, &str, &str),
    ts: f64,
    integration: Integration,
    a: f64,
) -> BuiltinPlant {
    let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let equations = StateSpaceEquations {
        states: (1..=dynamics.len()).map(|i| format!("x{i}")).collect(),
        lets: vec![],
        dynamics: strings(dynamics),
        intermediates: vec![],
        linearised: false,
        coordinates: strings(coordinates),
        f: f.into(),
        g: g.into(),
        dgain: dgain.into(),
        ts,
        integration,
        uses_d: true,
    };
    BuiltinPlant::StateSpace(StateSpacePlant::new(equations, vec![("a".into(), a)]).unwrap())
}

/// The paper's (25) as a state-space plant with one Euler step per sample (ts = 1 s):
/// its normal form is (26) (docs/theory.md, Section 12.1).
fn ship_ode() -> BuiltinPlant {
    let (k, t) = (0.063, 114.64);
    let rhs = format!("(par1*(eta3 - eta4) - eta2 - 30*eta2^3)/{t}");
    let f = format!("eta1 + 2*eta2 - (eta2 + 30*eta2^3)/{t}");
    let (g, dgain) = (format!("par1/{t}"), format!("-par1/{t}"));
    let normal = (
        &["eta1", "eta1 + eta2"][..],
        f.as_str(),
        g.as_str(),
        dgain.as_str(),
    );
    state_space(
        &["eta2", &rhs],
        normal,
        1.0,
        Integration::Euler { substeps: 1 },
        k,
    )
}

/// Relative degree 1 with a second state that the input moves too (the internal state
/// depends on the plan, 11.5), integrated by RK4 (ts = 0.1), and a discrete one whose
/// second state is nonlinear in `u`.
fn u_moved_states() -> [BuiltinPlant; 2] {
    let rk4 = state_space(
        &["-eta1 + eta2 + eta3", "-2*eta2 + par1*sin(eta1) + eta3"],
        (&["eta1"], "eta1 + 0.1*(eta2 - eta1)", "0.1", "0"),
        0.1,
        Integration::Rk4 { substeps: 4 },
        0.5,
    );
    let discrete = state_space(
        &[
            "0.8*eta1 + 0.3*eta2 + 0.5*eta3",
            "par1*sin(eta1) + 0.7*eta2 + 0.4*tanh(eta3)",
        ],
        (&["eta1"], "0.8*eta1 + 0.3*eta2", "0.5", "0"),
        1.0,
        Integration::Discrete,
        0.2,
    );
    [rk4, discrete]
}

fn cases() -> Vec<Case> {
    let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
    let [rk4, discrete] = u_moved_states();
    let arm = BuiltinPlant::new("Manipulator", &[("ts", 0.05)]).unwrap();
    let internal = BuiltinPlant::new("InternalBenchmark", &[]).unwrap();
    vec![
        // At rest, 0.2 rad to go: the plan runs into the rate and then the stops.
        Case {
            plant: ship.clone(),
            xi: vec![0.0, 0.0],
            eta: vec![],
            yd: 0.2,
            u_prev: 0.0,
        },
        // Turning toward the course at speed: the plan must counter-steer in time.
        Case {
            plant: ship,
            xi: vec![0.1, 0.115],
            eta: vec![],
            yd: 0.2,
            u_prev: 0.6,
        },
        Case {
            plant: arm,
            xi: vec![1.2, 1.25],
            eta: vec![],
            yd: 0.0,
            u_prev: 0.3,
        },
        Case {
            plant: internal,
            xi: vec![0.5, -0.4],
            eta: vec![0.3, -0.2],
            yd: 0.1,
            u_prev: -0.2,
        },
        // Models that advance themselves: eta is the state x, xi = xi(x).
        Case {
            plant: ship_ode(),
            xi: vec![0.1, 0.1 + 0.015],
            eta: vec![0.1, 0.015],
            yd: 0.2,
            u_prev: 0.6,
        },
        Case {
            plant: rk4,
            xi: vec![0.4],
            eta: vec![0.4, -0.3],
            yd: -0.3,
            u_prev: 0.2,
        },
        Case {
            plant: discrete,
            xi: vec![0.4],
            eta: vec![0.4, -0.3],
            yd: -0.3,
            u_prev: 0.2,
        },
    ]
}

/// The surface of case `c`: `s = x_1` at `r = 1`, (6) with `lambda = -0.9` at `r = 2`.
fn surface(c: &Case) -> SlidingSurface {
    SlidingSurface::new(vec![-0.9; c.xi.len() - 1]).unwrap()
}

/// The horizon law of [`s2`] on the surface of case `c`.
fn law(c: &Case, n: usize) -> Horizon {
    let h = s2(n);
    let mut coeffs = surface(c).lam().to_vec();
    coeffs.push(1.0);
    Horizon { coeffs, ..h }
}

/// One sample of case `c`'s plant with input `u`, its own way.
fn advance(c: &Case, xi: &mut [f64], eta: &mut Vec<f64>, u: f64) {
    if c.plant.advances_itself() {
        let mut scratch = vec![0.0; Plant::<f64>::scratch_len(&c.plant)];
        c.plant.advance(xi, eta, &mut scratch, u, 0.0);
        return;
    }
    let (f, g) = c.plant.drift_gain(xi, eta);
    let mut eta_next = vec![0.0; eta.len()];
    c.plant.internal(xi, eta, &mut eta_next);
    xi.rotate_left(1);
    *xi.last_mut().unwrap() = f + g * u;
    *eta = eta_next;
}

fn observe(c: &Case) -> (Vec<f64>, f64) {
    let tilde: Vec<f64> = c.xi.iter().map(|x| x - c.yd).collect();
    let s = surface(c).value(&tilde);
    (tilde, s)
}

/// The observation of case `c` with tracking error `tilde` (from [`observe`]).
fn observation<'a>(c: &'a Case, tilde: &'a [f64]) -> Observation<'a, f64> {
    Observation {
        xi: &c.xi,
        eta: &c.eta,
        xi_tilde: tilde,
        yd_ahead: c.yd,
        disturbance: None,
        linearised_at: None,
    }
}

/// Along a closed-loop run (warm started as in the law), each step's plan after at most
/// SQP_MAX_SOLVES Gauss-Newton steps against the same iteration from the same memory
/// run to convergence (50 steps, tolerance 0): the input applied agrees to 1e-9 rad, on
/// the ship and on the more nonlinear manipulator and internal-dynamics plants, and on
/// models that advance themselves.
#[test]
fn capped_iteration_applies_the_converged_input() {
    for c in cases() {
        let h = law(&c, 30);
        let (mut xi, mut eta) = (c.xi.clone(), c.eta.clone());
        let mut memory = h.memory::<f64>(c.u_prev);
        let mut u_prev = c.u_prev;
        let mut worst = 0.0f64;
        for _ in 0..60 {
            let tilde: Vec<f64> = xi.iter().map(|x| x - c.yd).collect();
            let s = surface(&c).value(&tilde);
            let obs = Observation {
                xi: &xi,
                eta: &eta,
                xi_tilde: &tilde,
                yd_ahead: c.yd,
                disturbance: None,
                linearised_at: None,
            };
            let mut converged = memory.clone();
            h.plan(&c.plant, &obs, start(s, u_prev), &mut converged, 50, 0.0);
            let u = h.step(&c.plant, &obs, start(s, u_prev), &mut memory);
            assert!(u.is_finite());
            worst = worst.max((u - converged.plan[0]).abs());
            advance(&c, &mut xi, &mut eta, u);
            u_prev = u;
        }
        assert!(
            worst <= 1e-9,
            "{}: inputs differ by {worst}",
            c.plant.kind()
        );
    }
}

/// The portable and the AVX2 + FMA build of the per-lane algebra give the same bits.
#[test]
fn builds_agree_bit_for_bit() {
    for c in cases() {
        let h = law(&c, 30);
        let (tilde, s) = observe(&c);
        let obs = observation(&c, &tilde);
        let mut memory = h.memory::<f64>(c.u_prev);
        let advance = ModelSize::of::<f64, _>(&c.plant).advance_scratch;
        memory
            .scratch
            .resize(30, c.xi.len(), c.eta.len(), advance, 1);
        h.rollout(
            &c.plant,
            &obs,
            start(s, c.u_prev),
            &memory.plan,
            &mut memory.scratch,
        );
        let mut work = LaneWork::default();
        work.resize(30, c.xi.len() + c.eta.len());
        let mut portable = memory.plan.clone();
        let a = h.solve_lane_portable(0, &memory.scratch, c.u_prev, &mut portable, &mut work);
        #[cfg(target_arch = "x86_64")]
        if widest_build(1) != Build::Portable {
            let mut wide = memory.plan.clone();
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            let b =
                unsafe { h.solve_lane_avx2(0, &memory.scratch, c.u_prev, &mut wide, &mut work) };
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&portable), bits(&wide), "{}", c.plant.kind());
        }
    }
}

/// Non-finite data make the lane's plan NaN and stop it; nothing panics or loops.
#[test]
fn non_finite_lanes_stop() {
    let c = &cases()[0];
    let h = s2(8);
    let xi = [f64::NAN, 0.0];
    let obs = Observation {
        xi: &xi,
        eta: &[],
        xi_tilde: &xi,
        yd_ahead: 0.2,
        disturbance: None,
        linearised_at: None,
    };
    let mut memory = h.memory::<f64>(0.0);
    let u = h.step(&c.plant, &obs, start(f64::NAN, 0.0), &mut memory);
    assert!(u.is_nan());
}

/// A plan asked to stop (Ctrl-C) inside its step ends at the next ask with a finite plan
/// and the scope says it was cut short; one never stopped, or stopped only after it ended,
/// is the plan of a step outside any scope bit for bit. The QP is asked per iteration and
/// the lanes per solve, by units of work (an N = 128 iteration is a poll's worth).
#[test]
fn a_plan_stopped_from_outside_ends_at_the_next_ask() {
    use crate::interrupt::Interrupt;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let c = &cases()[0];
    let h = s2(128);
    let (tilde, s) = observe(c);
    let obs = observation(c, &tilde);
    let plan_with = |stop_now: Interrupt<'_>| {
        let mut memory = h.memory::<f64>(c.u_prev);
        let (u, cut) = stop_now.scope(|| h.step(&c.plant, &obs, start(s, c.u_prev), &mut memory));
        (u, memory.plan, cut)
    };
    let (u, plan, _) = plan_with(Interrupt::NEVER);
    let asks = AtomicUsize::new(0);
    let count = || asks.fetch_add(1, Ordering::Relaxed) == usize::MAX;
    let (u_asked, plan_asked, cut) = plan_with(Interrupt::new(&count));
    assert_eq!(u.to_bits(), u_asked.to_bits());
    assert!(
        plan.iter()
            .zip(&plan_asked)
            .all(|(a, b)| a.to_bits() == b.to_bits())
            && !cut
    );
    let asked = asks.into_inner();
    assert!(asked > 10, "asked {asked} times");
    let first = AtomicUsize::new(0);
    let at_first = || first.fetch_add(1, Ordering::Relaxed) == 0;
    let (u_cut, plan_cut, cut) = plan_with(Interrupt::new(&at_first));
    assert!(cut && u_cut.is_finite() && plan_cut.iter().all(|v| v.is_finite()));
    assert_eq!(first.into_inner(), 1);
}

/// The ship's ODE (25) under Euler is (26) (docs/theory.md, Section 12.1), so the horizon
/// law rolling its state forward by its own map plans as with `ShipCourse`, with and
/// without a held estimate (11.5: the state carries `d^ / g_d`): along a closed-loop
/// run the inputs agree to 1e-9 rad.
#[test]
fn the_ship_ode_plans_as_the_paper_ship() {
    let paper = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
    let ode = ship_ode();
    let surface = SlidingSurface::new(vec![-0.9]).unwrap();
    for disturbance in [None, Some(2e-5)] {
        let h = s2(30);
        let (mut ours, mut theirs) = (h.memory::<f64>(0.0), h.memory::<f64>(0.0));
        let (mut x, mut xi, mut u_prev) = (vec![0.19, 0.0], vec![0.0; 2], 0.0);
        let mut scratch = vec![0.0; Plant::<f64>::scratch_len(&ode)];
        let (rate, stop) = (2.32f64.to_radians(), 35f64.to_radians());
        let mut interior = 0;
        for _ in 0..60 {
            ode.coordinates(&x, &mut xi);
            let tilde: Vec<f64> = xi.iter().map(|v| v - 0.2).collect();
            let s = surface.value(&tilde);
            let obs = |eta| Observation {
                xi: &xi,
                eta,
                xi_tilde: &tilde,
                yd_ahead: 0.2,
                disturbance: None,
                linearised_at: None,
            };
            let start = PlanStart {
                disturbance,
                ..start(s, u_prev)
            };
            let u = h.step(&ode, &obs(&x), start, &mut ours);
            let expected = h.step(&paper, &obs(&[]), start, &mut theirs);
            assert!((u - expected).abs() <= 1e-9, "{u} vs {expected}");
            interior += usize::from((u - u_prev).abs() < 0.999 * rate && u.abs() < 0.999 * stop);
            ode.advance(&mut xi, &mut x, &mut scratch, u, 0.0);
            u_prev = u;
        }
        assert!(interior >= 10, "{interior} inputs inside the limits");
    }
}
