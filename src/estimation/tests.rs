//! The Jacobians against hand-derived ones and finite differences, and the filter's
//! steps against the scalar Kalman filter written out.

use nalgebra::DMatrix;

use super::{Ekf, EkfConfig, Transition};
use crate::plant::{
    BuiltinPlant, ExpressionPlant, Integration, InternalBenchmark, Plant, ShipCourse,
    StateSpaceEquations, StateSpacePlant,
};

/// The map's next state and Jacobian at `(z, d, u)`.
fn linearised(plant: &BuiltinPlant, z: &[f64], d: f64, u: f64) -> (Vec<f64>, DMatrix<f64>) {
    let mut map = Transition::new(plant, true).unwrap();
    let n = map.dim();
    let mut next = vec![0.0; n];
    let mut jac = DMatrix::zeros(n + 1, n + 1);
    map.predict(z, d, u, &mut next, &mut jac);
    (next, jac.rows(0, n).into_owned())
}

fn assert_close(got: &DMatrix<f64>, want: &DMatrix<f64>, tol: f64) {
    let err = (got - want).amax();
    assert!(err <= tol * want.amax().max(1.0), "{got} vs {want}: {err}");
}

#[test]
fn the_ships_jacobian_is_the_derivative_of_26() {
    let ship = ShipCourse::default();
    let (x1, x2, d, u) = (0.2, 0.23, 0.05, -0.1);
    let (next, jac) = linearised(&BuiltinPlant::ShipCourse(ship.clone()), &[x1, x2], d, u);
    let a = ship.ts / ship.T;
    let c = ship.alpha / (ship.T * ship.ts);
    let g = ship.ts * ship.ts * ship.K / ship.T;
    let cube = 3.0 * c * (x2 - x1) * (x2 - x1);
    let want = DMatrix::from_row_slice(2, 3, &[0.0, 1.0, 0.0, a - 1.0 + cube, 2.0 - a - cube, -g]);
    assert_close(&jac, &want, 1e-14);
    // The value is the plant's own f64 evaluation, to the bit.
    let (f, gain) = ship.drift_gain(&[x1, x2], &[]);
    assert_eq!(next[0].to_bits(), x2.to_bits());
    assert_eq!(
        next[1].to_bits(),
        (f + gain * u + ship.disturbance_gain() * d).to_bits()
    );
}

#[test]
fn internal_dynamics_differentiate_with_the_chain() {
    let p = InternalBenchmark::default();
    let (x1, x2, e1, e2, d, u) = (0.3, -0.4, 0.5, 0.2, 0.1, 0.7);
    let (_, jac) = linearised(
        &BuiltinPlant::InternalBenchmark(p.clone()),
        &[x1, x2, e1, e2],
        d,
        u,
    );
    let q = 1.0 + x1 * x1;
    let sech2 = 1.0 - e1.tanh() * e1.tanh();
    let want = DMatrix::from_row_slice(
        4,
        5,
        &[
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            p.a1 * x1.cos() - 2.0 * p.b1 * x1 * u / (q * q),
            p.a2,
            p.a3 * sech2,
            0.0,
            1.0,
            0.0,
            p.c2 * x2.cos(),
            p.c1,
            0.0,
            0.0,
            p.c4 * e1 * (1.0 - x1 * x1) / (q * q),
            0.0,
            p.c4 * x1 / q,
            p.c3,
            0.0,
        ],
    );
    assert_close(&jac, &want, 1e-14);
}

/// The paper's ship (25) as a state-space plant (psi, r), the sources over slots as the
/// Python layer writes them.
fn ship_ode(integration: Integration) -> BuiltinPlant {
    let equations = StateSpaceEquations {
        states: vec!["psi".into(), "r".into()],
        lets: vec![],
        dynamics: vec![
            "eta2".into(),
            "(par2*(eta3 - eta4) - eta2 - par3*eta2^3)/par1".into(),
        ],
        intermediates: vec![],
        linearised: false,
        coordinates: vec!["eta1".into(), "eta1 + 0.1*eta2".into()],
        f: "eta1 + 0.2*eta2 - 0.01*(eta2 + par3*eta2^3)/par1".into(),
        g: "0.01*par2/par1".into(),
        dgain: "-0.01*par2/par1".into(),
        ts: 0.1,
        integration,
        uses_d: true,
    };
    let params = vec![
        ("T".into(), 114.64),
        ("K".into(), 0.063),
        ("alpha".into(), 30.0),
    ];
    BuiltinPlant::StateSpace(StateSpacePlant::new(equations, params).unwrap())
}

#[test]
fn a_runge_kutta_map_matches_central_differences() {
    let plant = ship_ode(Integration::Rk4 { substeps: 4 });
    let (z, d, u) = ([0.1, 0.02], 0.05, 0.3);
    let (next, jac) = linearised(&plant, &z, d, u);
    let mut map = Transition::new(&plant, true).unwrap();
    let mut scratch = DMatrix::zeros(3, 3);
    let eval = |map: &mut Transition, v: [f64; 3], scratch: &mut DMatrix<f64>| {
        let mut out = vec![0.0; 2];
        map.predict(&v[..2], v[2], u, &mut out, scratch);
        out
    };
    let h = 1e-6;
    let mut fd = DMatrix::zeros(2, 3);
    for j in 0..3 {
        let (mut up, mut down) = ([z[0], z[1], d], [z[0], z[1], d]);
        up[j] += h;
        down[j] -= h;
        let (a, b) = (
            eval(&mut map, up, &mut scratch),
            eval(&mut map, down, &mut scratch),
        );
        for i in 0..2 {
            fd[(i, j)] = (a[i] - b[i]) / (2.0 * h);
        }
    }
    assert_close(&jac, &fd, 1e-8);
    // The value is the plant's own sample.
    let (mut xi, mut x) = ([0.0; 2], z);
    let mut work = vec![0.0; Plant::<f64>::scratch_len(&plant)];
    plant.advance(&mut xi, &mut x, &mut work, u, d);
    assert_eq!(next, x.to_vec());
}

/// `x(k+1) = a x + b u + d`, `y = x`: one state, so the filter is the scalar Kalman filter.
fn scalar_plant() -> BuiltinPlant {
    let params = vec![("a".into(), 0.9), ("b".into(), 0.5)];
    BuiltinPlant::Expression(
        ExpressionPlant::new(1, 0, "a*x1", "b", &[], "1", params, &[]).unwrap(),
    )
}

fn config(q: Vec<f64>, r: f64, disturbance: bool) -> EkfConfig {
    EkfConfig {
        process_noise: q,
        measurement_noise: vec![r],
        x0: Some(vec![0.4]),
        d0: 0.0,
        p0: None,
        disturbance,
        measured: vec![],
    }
}

#[test]
fn a_linear_scalar_plant_gets_the_kalman_filter() {
    let (q, r, a, b) = (0.01, 0.04, 0.9, 0.5);
    let mut ekf = Ekf::new(&scalar_plant(), config(vec![q], r, false)).unwrap();
    let (mut x, mut p) = (0.4, 1.0);
    for (k, y) in [0.5, 0.3, 0.45, 0.1].into_iter().enumerate() {
        let u = (k > 0).then_some(0.2 * k as f64);
        ekf.step(&[y], u).unwrap();
        if let Some(u) = u {
            x = a * x + b * u;
            p = a * p * a + q;
        }
        let gain = p / (p + r);
        x += gain * (y - x);
        p = (1.0 - gain) * p * (1.0 - gain) + gain * r * gain;
        assert!((ekf.state()[0] - x).abs() < 1e-15, "{k}");
        assert!((ekf.covariance()[(0, 0)] - p).abs() < 1e-15, "{k}");
        assert!((ekf.gain()[(0, 0)] - gain).abs() < 1e-15, "{k}");
    }
    ekf.reset();
    assert_eq!((ekf.state(), ekf.covariance()[(0, 0)]), (&[0.4][..], 1.0));
}

#[test]
fn the_input_order_and_bad_inputs_are_refused_by_name() {
    let mut ekf = Ekf::new(
        &scalar_plant(),
        config(vec![0.0, 0.0, 0.0, 1e-4], 0.04, true),
    )
    .unwrap();
    let err = ekf.step(&[0.1], Some(0.0)).unwrap_err().to_string();
    assert!(err.starts_with("u must be None at the first step"), "{err}");
    let err = ekf.step(&[f64::NAN], None).unwrap_err().to_string();
    assert_eq!(err, "y must be finite, but entry 0 is NaN");
    let err = ekf.step(&[0.1, 0.2], None).unwrap_err().to_string();
    assert!(
        err.starts_with("y has length 2, but the EKF measures 1 value(s)"),
        "{err}"
    );
    ekf.step(&[0.1], None).unwrap();
    let err = ekf.step(&[0.1], None).unwrap_err().to_string();
    assert!(
        err.starts_with("u must be the input applied at the previous step"),
        "{err}"
    );
    assert_eq!(ekf.disturbance(), Some(0.0));
    let bad = |q: Vec<f64>, r: f64| {
        Ekf::new(&scalar_plant(), config(q, r, true))
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        bad(vec![1.0, 0.5, 0.0, 1.0], 0.1),
        "process_noise must be a symmetric matrix, got entry (1, 0) = 0 but (0, 1) = 0.5"
    );
    assert_eq!(
        bad(vec![1.0, 0.0, 0.0, -1.0], 0.1),
        "process_noise must be positive semi-definite (every eigenvalue >= 0), got a matrix \
         whose smallest eigenvalue is -1"
    );
    assert_eq!(
        bad(vec![1.0, 0.0, 0.0, 1.0], 0.0),
        "measurement_noise must be positive definite (every eigenvalue > 0), got a matrix \
         whose smallest eigenvalue is 0"
    );
    assert_eq!(
        bad(vec![1.0], 0.1),
        "process_noise has length 1, but it must be a 2 x 2 matrix (4 entries)"
    );
    let no_d = BuiltinPlant::Expression(
        ExpressionPlant::new(1, 0, "x1", "1", &[], "0", vec![], &[]).unwrap(),
    );
    let err = Ekf::new(&no_d, config(vec![1.0; 4], 0.1, true))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("its disturbance_gain is 0): use disturbance=False"),
        "{err}"
    );
}
