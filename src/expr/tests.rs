//! Unit tests of the parser, the compiler and the evaluator.

use super::instr::{table, Src};
use super::*;

fn src(table: u8, index: u32) -> Src {
    Src { table, index }
}

/// The stack the fused postfix code of `source` needs (over `x1, x2, eta1` and `k`).
fn postfix_need(source: &str) -> usize {
    let params = vec!["k".to_owned()];
    let postfix = parse::parse("f", source, &scope(&params)).unwrap();
    let (code, hoisted) = compile::hoist_and_fuse(&postfix);
    std::iter::once(&code)
        .chain(&hoisted)
        .map(|c| compile::stack_need(c))
        .max()
        .unwrap()
}

fn scope(params: &[String]) -> Scope<'_> {
    Scope {
        r: 2,
        eta_dim: 1,
        params,
    }
}

fn eval(src: &str) -> f64 {
    let params = vec!["k".to_owned()];
    Program::compile("f", src, &scope(&params))
        .unwrap()
        .eval(&[0.5, -2.0], &[3.0], &[10.0])
}

#[test]
fn precedence_associativity_and_functions() {
    assert_eq!(eval("1 + 2 * 3"), 7.0);
    assert_eq!(eval("2 ^ 3 ^ 2"), 512.0);
    assert_eq!(eval("-x1^2"), -0.25);
    assert_eq!(eval("(1 + 2) * 3 - 4 / 8"), 8.5);
    assert_eq!(eval("k * x2 + eta1"), -17.0);
    assert_eq!(eval("1e-3 * 2.5E2"), 0.25);
    assert_eq!(eval("atan2(1, 1) * 4"), std::f64::consts::PI);
    assert_eq!(
        eval("min(x1, x2) + max(x1, x2) + pow(2, 10) + sign(x2) + abs(x2)"),
        0.5 - 2.0 + 1024.0 - 1.0 + 2.0
    );
    assert!(
        (eval("sin(pi/2) + cos(0) + tanh(0) + exp(log(e)) + sqrt(16)")
            - (6.0 + std::f64::consts::E))
            .abs()
            < 1e-15
    );
    assert_eq!(eval("--x1"), 0.5);
    // integer powers by multiplication, as written by hand
    let x: f64 = -2.0;
    assert_eq!(eval("x2^3").to_bits(), (x * x * x).to_bits());
    assert_eq!(eval("x2^-2"), 0.25);
    assert_eq!(eval("x2^0"), 1.0);
    assert_eq!(eval("x1^0.5"), 0.5f64.sqrt());
    assert_eq!(eval("2^3^2"), 512.0);
    // parameter-only parts are hoisted, with the same bits as inline
    let params = vec!["ts".to_owned(), "T".to_owned()];
    let sc = Scope {
        r: 2,
        eta_dim: 0,
        params: &params,
    };
    let prog = Program::compile("f", "(ts/T - 1)*x1 + (2 - ts/T)*x2 + ts^2", &sc).unwrap();
    assert_eq!(prog.hoisted.len(), 3);
    // The postfix code `H0 x1 * H1 x2 * + H2 +` is three instructions of the
    // accumulator machine.
    let (h, x) = (|i| src(table::HOISTED, i), |i| src(table::XI, i));
    assert_eq!(
        prog.code,
        [
            Op::LoadArith(h(0), Arith::Mul, x(0)),
            Op::WithPair(Arith::Add, h(1), Arith::Mul, x(1)),
            Op::With(Arith::Add, h(2)),
        ]
    );
    let (ts, t, x1, x2) = (0.1f64, 114.64f64, -0.05f64, 0.013f64);
    let want = (ts / t - 1.0) * x1 + (2.0 - ts / t) * x2 + ts * ts;
    assert_eq!(
        prog.eval(&[x1, x2], &[], &[ts, t]).to_bits(),
        want.to_bits()
    );
}

#[test]
fn errors_name_the_expression_the_position_and_the_problem() {
    let params = vec!["k".to_owned()];
    let err = |src: &str| {
        Program::compile("g", src, &scope(&params))
            .unwrap_err()
            .to_string()
    };
    assert!(err("x1 + y").contains("g = \"x1 + y\": at position 5: unknown name \"y\" (known: x1..x2, eta1, parameters k, pi, e)"), "{}", err("x1 + y"));
    assert!(err("x3").contains("unknown name \"x3\""));
    assert!(err("sin(x1, x2)").contains("at position 0: sin takes 1 argument, got 2"));
    assert!(err("atan2(x1)").contains("atan2 takes 2 arguments, got 1"));
    assert!(err("foo(x1)").contains("unknown function \"foo\""));
    assert!(err("x1 +").contains(
        "at position 4: expected a number, a name or '(', found the end of the expression"
    ));
    assert!(err("(x1").contains("expected ')'"));
    assert!(err("x1 x2").contains("at position 3: expected an operator, found name \"x2\""));
    assert!(err("x1 $ 2").contains("at position 3: unexpected character '$'"));
    assert!(err("x1)").contains("unexpected ')' after a complete expression"));
    // A literal beyond the doubles is refused, not read as inf (a tiny one is 0, as in numpy).
    assert!(err("x1 * 1e99999").contains(
        "at position 5: the number 1e99999 is too large for a double (at most 1.7976931348623157e308)"
    ));
    assert!(err("2e308").contains("the number 2e308 is too large"));
    assert_eq!(eval("1e308 + 1e-99999"), 1e308);
    let deep = "1+(".repeat(40) + "1" + &")".repeat(40);
    assert!(err(&deep).contains("nests too deeply"));
    // no input can overflow the parser's stack
    let very_deep = "(".repeat(100_000) + "x1" + &")".repeat(100_000);
    assert!(err(&very_deep).contains("nests too deeply (more than 200 levels)"));
    assert!(err(&"-".repeat(100_000)).contains("nests too deeply"));
}

#[test]
fn long_flat_expressions_compile_in_linear_time_without_recursion() {
    // A 200,000-term chain: the parser loops over it, and hoisting and fusing
    // are linear passes (a recursive compiler overflowed the stack here).
    let params = vec!["k".to_owned()];
    let terms = 200_000;
    let ones = vec!["1"; terms].join("+");
    let prog = Program::compile("f", &ones, &scope(&params)).unwrap();
    assert_eq!(prog.eval(&[0.5, -2.0], &[3.0], &[10.0]), terms as f64);
    // All constant: hoisted whole, so the per-step code is one load.
    assert_eq!(prog.code, [Op::Load(src(table::HOISTED, 0))]);
    let states = vec!["x1"; terms].join("+");
    let prog = Program::compile("f", &states, &scope(&params)).unwrap();
    assert_eq!(prog.eval(&[0.5, -2.0], &[3.0], &[10.0]), terms as f64 * 0.5);
    // x1 then (terms - 1) fused additions: a stack of one (the accumulator alone);
    // the first addition is fused with the load.
    assert_eq!(prog.code.len(), terms - 1);
    assert_eq!(postfix_need(&states), 1);
    let mixed = vec!["k*x1"; terms].join("-");
    let prog = Program::compile("f", &mixed, &scope(&params)).unwrap();
    let want = (1..terms).fold(10.0 * 0.5, |acc, _| acc - 10.0 * 0.5);
    assert_eq!(prog.eval(&[0.5, -2.0], &[3.0], &[10.0]), want);
}

#[test]
fn stack_need_counts_integer_powers_as_in_place() {
    // `x1^2` is `Push x1, PowI(2)`: a stack of 1 per term, 2 for the sum.
    let params = vec![];
    let sum = vec!["x1^2"; 31].join("+");
    let prog = Program::compile("f", &sum, &scope(&params)).unwrap();
    assert_eq!(postfix_need(&sum), 2);
    assert_eq!(prog.eval(&[0.5, -2.0], &[3.0], &[]), 31.0 * 0.25);
    let sum = vec!["x1^2"; 1000].join("+");
    assert!(Program::compile("f", &sum, &scope(&params)).is_ok());
    // What is checked is the stack the code needs: 33 pending left operands
    // (the innermost `x1+x1` is one push and a fused add).
    let deep = "x1+(".repeat(33) + "x1" + &")".repeat(33);
    let msg = Program::compile("f", &deep, &scope(&params))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("nests too deeply (needs a stack of 33, at most 32)"),
        "{msg}"
    );
    let fits = "x1+(".repeat(32) + "x1" + &")".repeat(32);
    assert!(Program::compile("f", &fits, &scope(&params)).is_ok());
}

#[test]
fn the_ship_is_seven_instructions_with_the_bits_of_the_written_order() {
    let params: Vec<String> = ["ts", "T", "K", "alpha"].map(String::from).to_vec();
    let sc = Scope {
        r: 2,
        eta_dim: 0,
        params: &params,
    };
    let f = "(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3";
    let prog = Program::compile("f", f, &sc).unwrap();
    let (h, x) = (|i| src(table::HOISTED, i), |i| src(table::XI, i));
    use Arith::{Add, Mul, Sub};
    assert_eq!(
        prog.code,
        [
            Op::LoadArith(h(0), Mul, x(0)),
            Op::WithPair(Add, h(1), Mul, x(1)),
            Op::Load(h(2)),
            Op::LoadArith(x(1), Sub, x(0)),
            Op::PowIArith(3, Mul),
            Op::Arith(Sub),
        ]
    );
    let (ts, t, alpha) = (0.1f64, 114.64f64, 30.0f64);
    for (x1, x2) in [
        (-0.05f64, 0.013f64),
        (0.3, -0.2),
        (1e-3, 2e-3),
        (2.5, -7.25),
    ] {
        let dx = x2 - x1;
        let want = (ts / t - 1.0) * x1 + (2.0 - ts / t) * x2 - alpha / (t * ts) * (dx * dx * dx);
        let got = prog.eval(&[x1, x2], &[], &[ts, t, 0.063, alpha]);
        assert_eq!(got.to_bits(), want.to_bits(), "at ({x1}, {x2})");
    }
}

#[test]
fn every_fused_instruction_gives_the_bits_of_the_written_order() {
    // Each fused form, beside the same operations written out in Rust.
    let params = vec!["k".to_owned()];
    let (x1, x2, eta1, k) = (0.37f64, -1.93f64, 2.71f64, 10.3f64);
    let at = |source: &str| {
        Program::compile("f", source, &scope(&params))
            .unwrap()
            .eval(&[x1, x2], &[eta1], &[k])
            .to_bits()
    };
    let cases: [(&str, f64); 11] = [
        ("x2 - x1", x2 - x1),
        ("eta1 / x2 * k", eta1 / x2 * k),
        ("x1 * k + x2 * eta1", x1 * k + x2 * eta1),
        ("x1 - x2 / eta1", x1 - x2 / eta1),
        (
            "eta1 - k * (x2 - x1)^3",
            eta1 - k * ((x2 - x1) * (x2 - x1) * (x2 - x1)),
        ),
        ("x1 / x2^-2", x1 / x2.powf(-2.0)),
        ("x1 / x2^(0-2)", x1 / x2.powf(0.0 - 2.0)),
        ("x1 + (x2 * 3 - eta1 * 0.1)", x1 + (x2 * 3.0 - eta1 * 0.1)),
        (
            "-x1 + sin(x2) * atan2(eta1, x1)",
            -x1 + x2.sin() * eta1.atan2(x1),
        ),
        (
            "x1 ^ x2 ^ 0.5 + min(x1, x2)",
            x1.powf(x2.powf(0.5)) + x1.min(x2),
        ),
        (
            "2 * pi * x1 - k / 7",
            2.0 * std::f64::consts::PI * x1 - k / 7.0,
        ),
    ];
    for (source, want) in cases {
        assert_eq!(at(source), want.to_bits(), "{source}");
    }
}
