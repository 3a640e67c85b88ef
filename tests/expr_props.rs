//! Property tests of the expression parser and compiler (`smpc_rs::expr`).
//!
//! - Generated expression trees, printed with as few parentheses as the grammar
//!   allows (and some redundant ones), compile, and evaluate over `f64` and over lanes
//!   to the bits a plain recursive evaluator of the tree gives (`f64`, and lanes of
//!   1, 4 and 32).
//! - Arbitrary strings (characters, or tokens of the grammar) and long or deeply nested
//!   inputs compile to a value or to an error: no panic, no stack overflow.
//!
//! `PROPTEST_CASES` sets the number of cases per property (default 256; the long-chain
//! property runs an eighth of them): a few seconds in a debug build. docs/reliability.md
//! records a longer run.

use proptest::prelude::*;
use smpc_rs::expr::{Program, Scope};
use smpc_rs::lanes::Lanes;

const PARAMS: [&str; 2] = ["k", "ts"];
const FN1: [&str; 14] = [
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log", "sqrt",
    "abs", "sign",
];
const FN2: [&str; 4] = ["atan2", "min", "max", "pow"];

/// An expression as the grammar describes it.
#[derive(Debug, Clone)]
enum Expr {
    /// A literal: non-negative, as the lexer reads them (`-2` is `Neg(2)`).
    Num(f64),
    /// `x1 x2 eta1 k ts pi e`.
    Name(&'static str),
    Neg(Box<Expr>),
    /// `+ - * / ^`.
    Bin(char, Box<Expr>, Box<Expr>),
    Call1(&'static str, Box<Expr>),
    Call2(&'static str, Box<Expr>, Box<Expr>),
}

/// Binding strength: `+ -` < `* /` < unary minus < `^` < atoms.
fn precedence(e: &Expr) -> u8 {
    match e {
        Expr::Bin('+' | '-', ..) => 1,
        Expr::Bin('*' | '/', ..) => 2,
        Expr::Neg(_) => 3,
        Expr::Bin(..) => 4,
        _ => 5,
    }
}

/// The text of `e`; `extra` picks where to add redundant parentheses (bit per node).
fn print(e: &Expr, extra: &mut impl Iterator<Item = bool>) -> String {
    let wrap = |s: String, need: bool, extra: &mut dyn Iterator<Item = bool>| {
        if need || extra.next().unwrap_or(false) {
            format!("({s})")
        } else {
            s
        }
    };
    match e {
        Expr::Num(v) => format!("{v:?}"),
        Expr::Name(n) => (*n).to_owned(),
        Expr::Neg(a) => {
            let need = precedence(a) < 3;
            format!("-{}", wrap(print(a, extra), need, extra))
        }
        Expr::Bin(op, a, b) => {
            let p = precedence(e);
            let right_assoc = *op == '^';
            // `^` binds tighter than a unary minus on its left: `(-a)^b`; a unary minus
            // on its right (`a^-b`) is bracketed as well, for simplicity.
            let need_a = precedence(a) < p || (precedence(a) == p && right_assoc);
            let need_b = precedence(b) < p || (precedence(b) == p && !right_assoc);
            let sa = wrap(print(a, extra), need_a, extra);
            let sb = wrap(print(b, extra), need_b, extra);
            format!("{sa} {op} {sb}")
        }
        Expr::Call1(f, a) => format!("{f}({})", print(a, extra)),
        Expr::Call2(f, a, b) => format!("{f}({}, {})", print(a, extra), print(b, extra)),
    }
}

/// The state and parameters a value is computed at.
#[derive(Debug)]
struct Point {
    xi: [f64; 2],
    eta: [f64; 1],
    params: [f64; 2],
}

/// The reference: each node evaluated the obvious way, with the compiler's documented
/// choices (`a ^ n` for a literal integer `|n| <= 16` by repeated multiplication,
/// `sign(0) = 0`, `log` natural).
fn reference(e: &Expr, at: &Point) -> f64 {
    match e {
        Expr::Num(v) => *v,
        Expr::Name(n) => match *n {
            "x1" => at.xi[0],
            "x2" => at.xi[1],
            "eta1" => at.eta[0],
            "k" => at.params[0],
            "ts" => at.params[1],
            "pi" => std::f64::consts::PI,
            "e" => std::f64::consts::E,
            other => unreachable!("no name {other}"),
        },
        Expr::Neg(a) => -reference(a, at),
        Expr::Bin(op, a, b) => {
            let x = reference(a, at);
            match (op, &**b) {
                ('^', Expr::Num(n)) if n.fract() == 0.0 && *n <= 16.0 => {
                    let n = *n as u32;
                    if n == 0 {
                        1.0
                    } else {
                        (1..n).fold(x, |p, _| p * x)
                    }
                }
                _ => {
                    let y = reference(b, at);
                    match op {
                        '+' => x + y,
                        '-' => x - y,
                        '*' => x * y,
                        '/' => x / y,
                        _ => x.powf(y),
                    }
                }
            }
        }
        Expr::Call1(f, a) => {
            let x = reference(a, at);
            match *f {
                "sin" => x.sin(),
                "cos" => x.cos(),
                "tan" => x.tan(),
                "asin" => x.asin(),
                "acos" => x.acos(),
                "atan" => x.atan(),
                "sinh" => x.sinh(),
                "cosh" => x.cosh(),
                "tanh" => x.tanh(),
                "exp" => x.exp(),
                "log" => x.ln(),
                "sqrt" => x.sqrt(),
                "abs" => x.abs(),
                _ if x > 0.0 => 1.0,
                _ if x < 0.0 => -1.0,
                _ => x, // sign: 0 (of either sign) and NaN are kept
            }
        }
        Expr::Call2(f, a, b) => {
            let (x, y) = (reference(a, at), reference(b, at));
            match *f {
                "atan2" => x.atan2(y),
                "min" => x.min(y),
                "max" => x.max(y),
                _ => x.powf(y),
            }
        }
    }
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn literal() -> impl Strategy<Value = f64> {
    prop_oneof![
        (0u32..=20).prop_map(f64::from),
        0.0f64..10.0,
        (1u32..1000, -12i32..12).prop_map(|(m, e)| m as f64 * 10f64.powi(e)),
    ]
}

/// Trees up to `depth` levels deep.
fn expr_of_depth(depth: u32) -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        literal().prop_map(Expr::Num),
        prop::sample::select(vec!["x1", "x2", "eta1", "k", "ts", "pi", "e"]).prop_map(Expr::Name),
    ];
    leaf.prop_recursive(depth, 64, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| Expr::Neg(Box::new(a))),
            (
                prop::sample::select(vec!['+', '-', '*', '/', '^']),
                inner.clone(),
                inner.clone()
            )
                .prop_map(|(op, a, b)| Expr::Bin(op, Box::new(a), Box::new(b))),
            // integer powers, computed by multiplication
            (inner.clone(), 0u32..=17).prop_map(|(a, n)| Expr::Bin(
                '^',
                Box::new(a),
                Box::new(Expr::Num(n.into()))
            )),
            (prop::sample::select(FN1.to_vec()), inner.clone())
                .prop_map(|(f, a)| Expr::Call1(f, Box::new(a))),
            (prop::sample::select(FN2.to_vec()), inner.clone(), inner)
                .prop_map(|(f, a, b)| Expr::Call2(f, Box::new(a), Box::new(b))),
        ]
    })
}

fn expr() -> impl Strategy<Value = Expr> {
    expr_of_depth(8)
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        -3.0f64..3.0,
        Just(0.0),
        Just(-0.0),
        (-100i32..100).prop_map(f64::from)
    ]
}

fn point() -> impl Strategy<Value = Point> {
    ([value(), value()], [value()], [value(), value()]).prop_map(|(xi, eta, params)| Point {
        xi,
        eta,
        params,
    })
}

fn scope(params: &[String]) -> Scope<'_> {
    Scope {
        r: 2,
        eta_dim: 1,
        params,
    }
}

fn names() -> Vec<String> {
    PARAMS.iter().map(|p| (*p).to_owned()).collect()
}

/// The characters expressions are made of, and a few others.
const ASCII: &str = "0123456789.eE+-*/^(), \txyzakstpinocmgqrlbhdu_$#";

/// Tokens of the grammar and near misses, for strings that get past the lexer.
const TOKENS: [&str; 30] = [
    "x1", "x2", "x3", "eta1", "eta2", "k", "ts", "pi", "e", "y", "sin", "atan2", "pow", "foo", "(",
    ")", ",", "+", "-", "*", "/", "^", "1", "2.5", "1e3", "16", "17", ".5", " ", "$",
];

proptest! {
    #[test]
    fn generated_trees_evaluate_to_the_reference(
        e in expr(),
        parens in prop::collection::vec(any::<bool>(), 0..64),
        at in point(),
        others in prop::collection::vec(point(), 3),
    ) {
        let text = print(&e, &mut parens.into_iter());
        let params = names();
        // A tree of depth 8 nests at most 8 levels and needs a stack of at most 9.
        let prog = Program::compile("f", &text, &scope(&params))
            .map_err(|err| TestCaseError::fail(format!("{text}: {err}")))?;
        let want = reference(&e, &at);
        let got = prog.eval(&at.xi, &at.eta, &at.params);
        prop_assert!(same(got, want), "{text} at {:?} {:?} {:?}: {got} != {want}", at.xi, at.eta, at.params);
        // Four runs in lock-step: each lane as its own run.
        let lanes: Vec<&Point> = std::iter::once(&at).chain(&others).collect();
        let gather = |f: &dyn Fn(&Point) -> f64| Lanes::<4>(std::array::from_fn(|l| f(lanes[l])));
        let xi = [gather(&|p| p.xi[0]), gather(&|p| p.xi[1])];
        let eta = [gather(&|p| p.eta[0])];
        let params = [gather(&|p| p.params[0]), gather(&|p| p.params[1])];
        let batch = prog.eval(&xi, &eta, &params);
        for (l, p) in lanes.iter().enumerate() {
            let want = reference(&e, p);
            prop_assert!(same(batch.0[l], want), "{text}, lane {l}: {} != {want}", batch.0[l]);
        }
        // One lane (evaluated as an `f64`) and a batch's 32 lanes, the four points
        // repeated: the same bits.
        let one = |v: f64| Lanes::<1>([v]);
        let single = prog.eval(&[one(at.xi[0]), one(at.xi[1])], &[one(at.eta[0])], &[one(at.params[0]), one(at.params[1])]);
        prop_assert!(same(single.0[0], reference(&e, &at)), "{text}, Lanes<1>");
        let wide = |f: &dyn Fn(&Point) -> f64| Lanes::<32>(std::array::from_fn(|l| f(lanes[l % 4])));
        let xi = [wide(&|p| p.xi[0]), wide(&|p| p.xi[1])];
        let eta = [wide(&|p| p.eta[0])];
        let params = [wide(&|p| p.params[0]), wide(&|p| p.params[1])];
        let batch = prog.eval(&xi, &eta, &params);
        for l in 0..32 {
            let want = reference(&e, lanes[l % 4]);
            prop_assert!(same(batch.0[l], want), "{text}, lane {l} of 32: {} != {want}", batch.0[l]);
        }
    }

    #[test]
    fn arbitrary_strings_compile_or_fail_cleanly(
        chars in prop::collection::vec(
            prop_oneof![any::<char>(), prop::sample::select(ASCII.chars().collect::<Vec<_>>())],
            0..60,
        ),
    ) {
        let text: String = chars.into_iter().collect();
        let params = names();
        if let Ok(prog) = Program::compile("f", &text, &scope(&params)) {
            prog.eval(&[0.5, -1.0], &[2.0], &[3.0, 0.1]);
        }
    }

    #[test]
    fn token_soup_compiles_or_fails_cleanly(
        tokens in prop::collection::vec(prop::sample::select(TOKENS.to_vec()), 0..80),
        at in point(),
    ) {
        let text = tokens.concat();
        let params = names();
        match Program::compile("f", &text, &scope(&params)) {
            Ok(prog) => {
                prog.eval(&at.xi, &at.eta, &at.params);
            }
            Err(err) => {
                let msg = err.to_string();
                prop_assert!(msg.starts_with("f = "), "{msg}");
                prop_assert!(msg.len() < 400, "{msg}");
            }
        }
    }

    #[test]
    fn long_and_deep_inputs_never_overflow_the_stack(
        pattern in prop::sample::select(vec!["(", "-", "+", "x1^", "x1+", "x1*(", "sin(", "min(x1,", "1-"]),
        count in 1usize..20_000,
        close in any::<bool>(),
    ) {
        let mut text = pattern.repeat(count) + "x1";
        let opens = pattern.matches('(').count() * count;
        if close {
            text.push_str(&")".repeat(opens));
        }
        let params = names();
        if let Ok(prog) = Program::compile("f", &text, &scope(&params)) {
            prop_assert!(prog.eval(&[0.5, -1.0], &[2.0], &[3.0, 0.1]).is_finite(), "{pattern} x {count}");
        }
    }

}

proptest! {
    // Long inputs cost more per case: an eighth of the cases.
    #![proptest_config(ProptestConfig {
        cases: ProptestConfig::default().cases.div_ceil(8),
        ..ProptestConfig::default()
    })]

    #[test]
    fn long_flat_chains_evaluate_left_to_right(
        terms in prop::collection::vec((prop::sample::select(vec!['+', '-', '*']), expr_of_depth(1)), 1..1000),
        at in point(),
    ) {
        // A chain of simple terms joined by `+ - *`, with its value by precedence
        // climbing done here by hand: sums of products, left to right.
        let text: String = terms
            .iter()
            .enumerate()
            .map(|(i, (op, e))| {
                let t = format!("({})", print(e, &mut std::iter::empty()));
                if i == 0 { t } else { format!(" {op} {t}") }
            })
            .collect();
        let params = names();
        let prog = match Program::compile("f", &text, &scope(&params)) {
            Ok(prog) => prog,
            Err(err) => {
                prop_assert!(err.to_string().contains("nests too deeply"), "{err}");
                return Ok(());
            }
        };
        let (mut sum, mut product) = (None::<f64>, reference(&terms[0].1, &at));
        let mut pending = '+';
        for (op, e) in &terms[1..] {
            let v = reference(e, &at);
            if *op == '*' {
                product *= v;
            } else {
                sum = Some(match (sum, pending) {
                    (None, _) => product,
                    (Some(s), '+') => s + product,
                    (Some(s), _) => s - product,
                });
                pending = *op;
                product = v;
            }
        }
        let want = match (sum, pending) {
            (None, _) => product,
            (Some(s), '+') => s + product,
            (Some(s), _) => s - product,
        };
        let got = prog.eval(&at.xi, &at.eta, &at.params);
        prop_assert!(same(got, want), "{got} != {want}");
    }
}
