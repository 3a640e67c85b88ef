//! Arithmetic expressions for user-defined plants: a small Pratt parser that checks
//! an expression once, a compiler to a postfix program, and an evaluator over any
//! [`Real`] (so a batch of lanes pays the interpretation cost once per operation).
//!
//! Grammar: numbers (`1e-3`), names (variables, parameters, `pi`, `e`), `+ - * / ^`
//! (`^` right-associative and binding tighter than unary minus: `-x^2 = -(x^2)`),
//! parentheses and calls `f(a)` / `f(a, b)`.

use std::mem::MaybeUninit;

use crate::error::{quoted, Error, Result};
use crate::lanes::Real;

/// The deepest evaluation stack an expression may need.
pub const MAX_STACK: usize = 32;

/// One-argument functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fn1 {
    /// `sin(a)`, `a` in radians.
    Sin,
    /// `cos(a)`, `a` in radians.
    Cos,
    /// `tan(a)`, `a` in radians.
    Tan,
    /// `asin(a)`, in `[-pi/2, pi/2]`; NaN outside `[-1, 1]`.
    Asin,
    /// `acos(a)`, in `[0, pi]`; NaN outside `[-1, 1]`.
    Acos,
    /// `atan(a)`, in `(-pi/2, pi/2)`.
    Atan,
    /// `sinh(a)`.
    Sinh,
    /// `cosh(a)`.
    Cosh,
    /// `tanh(a)`.
    Tanh,
    /// `exp(a)`.
    Exp,
    /// `log(a)`: the natural logarithm; NaN for `a < 0`.
    Log,
    /// `sqrt(a)`; NaN for `a < 0`.
    Sqrt,
    /// `abs(a)`.
    Abs,
    /// `sign(a)`: `-1`, `0` or `1` (`sign(0) = 0`, NaN stays NaN), as in [`Real::sign`].
    Sign,
}

/// Two-argument functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fn2 {
    /// `atan2(a, b)`: the angle of the point `(b, a)`, in `[-pi, pi]`.
    Atan2,
    /// `min(a, b)` (the other one if either is NaN, as `f64::min`).
    Min,
    /// `max(a, b)` (the other one if either is NaN, as `f64::max`).
    Max,
    /// `pow(a, b) = a^b` by `powf`, whatever `b` is (unlike `^` with a small integer literal).
    Pow,
}

const FUNCTIONS1: [(&str, Fn1); 14] = [
    ("sin", Fn1::Sin),
    ("cos", Fn1::Cos),
    ("tan", Fn1::Tan),
    ("asin", Fn1::Asin),
    ("acos", Fn1::Acos),
    ("atan", Fn1::Atan),
    ("sinh", Fn1::Sinh),
    ("cosh", Fn1::Cosh),
    ("tanh", Fn1::Tanh),
    ("exp", Fn1::Exp),
    ("log", Fn1::Log),
    ("sqrt", Fn1::Sqrt),
    ("abs", Fn1::Abs),
    ("sign", Fn1::Sign),
];
const FUNCTIONS2: [(&str, Fn2); 4] = [
    ("atan2", Fn2::Atan2),
    ("min", Fn2::Min),
    ("max", Fn2::Max),
    ("pow", Fn2::Pow),
];

/// A value an instruction reads directly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Operand {
    /// A literal number, or `pi` / `e`.
    Const(f64),
    /// State `x_{i+1}` of `xi` (the name `x1` is `Xi(0)`).
    Xi(usize),
    /// Internal state `eta_{i+1}` (the name `eta1` is `Eta(0)`).
    Eta(usize),
    /// The `j`-th named parameter of the [`Scope`] (0-based).
    Param(usize),
    /// A value computed from parameters and constants only, once per batch (see [`Program::prepare`]).
    Hoisted(usize),
}

impl Operand {
    #[inline(always)]
    fn load<V: Real>(self, xi: &[V], eta: &[V], params: &[V], hoisted: &[V]) -> V {
        match self {
            Operand::Const(c) => V::splat(c),
            Operand::Xi(i) => xi[i],
            Operand::Eta(i) => eta[i],
            Operand::Param(j) => params[j],
            Operand::Hoisted(j) => hoisted[j],
        }
    }

    fn is_state(self) -> bool {
        matches!(self, Operand::Xi(_) | Operand::Eta(_))
    }
}

/// The four arithmetic operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arith {
    /// `a + b`.
    Add,
    /// `a - b`.
    Sub,
    /// `a * b`.
    Mul,
    /// `a / b`.
    Div,
}

impl Arith {
    #[inline(always)]
    fn apply<V: Real>(self, a: V, b: V) -> V {
        match self {
            Arith::Add => a + b,
            Arith::Sub => a - b,
            Arith::Mul => a * b,
            Arith::Div => a / b,
        }
    }
}

/// One instruction of a compiled expression (a stack machine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Instr {
    /// Pushes the operand's value.
    Push(Operand),
    /// `-a` of the value on top of the stack (unary minus).
    Neg,
    /// `a op b` of the two values on top of the stack.
    Arith(Arith),
    /// `a op v` of the value on top of the stack and an operand: an [`Instr::Arith`]
    /// whose right side is an operand, read without pushing and popping it (the same
    /// operation on the same values, so the same bits; for 32 lanes each push and pop
    /// moves 256 bytes).
    ArithWith(Arith, Operand),
    /// `a ^ b` of the two values on top of the stack, by `powf` (a non-integer or large
    /// exponent, or one that is not a literal).
    Pow,
    /// `a ^ n` for a literal integer `n`, `|n| <= 16`, by repeated multiplication
    /// (`x^3 = (x*x)*x`, as a hand-written model would compute it, and far cheaper than `powf`).
    PowI(i32),
    /// `f(a)` of the value on top of the stack.
    Call1(Fn1),
    /// `f(a, b)` of the two values on top of the stack (`b` on top).
    Call2(Fn2),
}

impl Instr {
    /// How many values the instruction pops (each pushes one).
    fn pops(&self) -> usize {
        match self {
            Instr::Push(_) => 0,
            Instr::Neg | Instr::PowI(_) | Instr::Call1(_) | Instr::ArithWith(..) => 1,
            Instr::Arith(_) | Instr::Pow | Instr::Call2(_) => 2,
        }
    }

    /// Whether the instruction reads a state variable.
    fn reads_state(&self) -> bool {
        match self {
            Instr::Push(v) | Instr::ArithWith(_, v) => v.is_state(),
            _ => false,
        }
    }
}

/// What names mean in an expression.
#[derive(Debug, Clone)]
pub struct Scope<'a> {
    /// `x1 .. xr` are allowed for `i <= r` (0: none).
    pub r: usize,
    /// `eta1 .. eta_m` for `i <= m`.
    pub eta_dim: usize,
    /// The parameter names, in the order of the values the program is evaluated with
    /// (they shadow `pi`, `e`, `x<i>` and `eta<i>`; [`ExpressionPlant`](crate::plant::ExpressionPlant)
    /// rejects such names).
    pub params: &'a [String],
}

/// A checked, compiled expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    code: Vec<Instr>,
    /// Sub-expressions of parameters and constants only (`ts/T`, `alpha/(T*ts)`, ...):
    /// loop-invariant, so computed once per batch by [`Program::prepare`], each with
    /// the same operations in the same order as inline (the same bits).
    hoisted: Vec<Program>,
}

/// Rewrites the parser's postfix code for evaluation: every maximal sub-expression of
/// parameters and constants only (more than a single push) becomes `Hoisted(k)`, its own
/// code (unchanged) the `k`-th hoisted program, and every arithmetic operation whose
/// right side is a single push is fused with it (`ArithWith`).
///
/// One pass to find each value's sub-expression (its code is the contiguous range from
/// `start` to the instruction that computes it), one to emit: linear time and no
/// recursion, so no length of expression can overflow the stack.
fn hoist_and_fuse(code: &[Instr]) -> (Vec<Instr>, Vec<Program>) {
    let n = code.len();
    let (mut start, mut invariant, mut parent) = (vec![0; n], vec![true; n], vec![None; n]);
    let mut stack: Vec<usize> = Vec::new();
    for (i, ins) in code.iter().enumerate() {
        start[i] = i;
        invariant[i] = !ins.reads_state();
        // Operands come off the stack right to left, so the last one popped starts the range.
        for _ in 0..ins.pops() {
            let operand = stack
                .pop()
                .expect("the parser emits well-formed postfix code");
            parent[operand] = Some(i);
            invariant[i] &= invariant[operand];
            start[i] = start[operand];
        }
        stack.push(i);
    }
    // `hoist_end[s] = Some(i)`: the hoisted sub-expression `code[s..=i]` (they are disjoint).
    let mut hoist_end = vec![None; n];
    for i in 0..n {
        let maximal = parent[i].is_none_or(|p| !invariant[p]);
        if invariant[i] && start[i] < i && maximal {
            hoist_end[start[i]] = Some(i);
        }
    }
    let (mut out, mut hoisted) = (Vec::with_capacity(n), Vec::new());
    let mut i = 0;
    while i < n {
        if let Some(end) = hoist_end[i] {
            out.push(Instr::Push(Operand::Hoisted(hoisted.len())));
            hoisted.push(Program {
                code: code[i..=end].to_vec(),
                hoisted: Vec::new(),
            });
            i = end + 1;
            continue;
        }
        match (code[i], out.last()) {
            (Instr::Arith(op), Some(&Instr::Push(v))) => {
                out.pop();
                out.push(Instr::ArithWith(op, v));
            }
            (ins, _) => out.push(ins),
        }
        i += 1;
    }
    (out, hoisted)
}

/// The deepest evaluation stack `code` needs.
fn stack_need(code: &[Instr]) -> usize {
    let (mut depth, mut most) = (0usize, 0usize);
    for ins in code {
        depth = depth + 1 - ins.pops();
        most = most.max(depth);
    }
    most
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Num(f64),
    Name(String),
    Op(char),
    LParen,
    RParen,
    Comma,
    End,
}

/// Names for a message: each cut (see [`quoted`]), at most 8 of them, unquoted.
fn shown_list(names: &[&str]) -> String {
    let mut shown: Vec<String> = names
        .iter()
        .take(8)
        .map(|n| {
            let q = quoted(n);
            if q.len() == n.len() + 2 {
                (*n).to_owned() // short: as written
            } else {
                q
            }
        })
        .collect();
    if names.len() > 8 {
        shown.push(format!("... ({} in all)", names.len()));
    }
    shown.join(", ")
}

/// The source as an error message shows it: whole if short, else a window around
/// the character index `at`.
pub(crate) fn excerpt(source: &str, at: usize) -> String {
    let chars: Vec<char> = source.chars().collect();
    if chars.len() <= 80 {
        return source.to_owned();
    }
    let start = at.saturating_sub(30).min(chars.len());
    let end = (at + 30).min(chars.len());
    let head = if start > 0 { "..." } else { "" };
    let tail = if end < chars.len() { "..." } else { "" };
    format!(
        "{head}{}{tail}",
        chars[start..end].iter().collect::<String>()
    )
}

struct Parser<'s> {
    tokens: Vec<(Token, usize)>,
    pos: usize,
    name: &'s str,
    source: &'s str,
    scope: &'s Scope<'s>,
    code: Vec<Instr>,
    /// Recursion depth of `expression`, bounded so that no input can overflow the stack.
    nesting: usize,
}

/// The deepest nesting of parentheses, calls and unary operators the parser accepts.
pub const MAX_NESTING: usize = 200;

fn lex(name: &str, source: &str) -> Result<Vec<(Token, usize)>> {
    let chars: Vec<char> = source.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let err = |at: usize, problem: String| Error::Expression {
        name: name.to_owned(),
        text: source.to_owned(),
        position: at,
        problem,
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text: String = chars[start..i].iter().collect();
            let value = text
                .parse::<f64>()
                .map_err(|_| err(start, format!("malformed number {text:?}")))?;
            if value.is_infinite() {
                return Err(err(
                    start,
                    format!(
                        "the number {text} is too large for a double (at most {:e})",
                        f64::MAX
                    ),
                ));
            }
            out.push((Token::Num(value), start));
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push((Token::Name(chars[start..i].iter().collect()), start));
        } else {
            let tok = match c {
                '+' | '-' | '*' | '/' | '^' => Token::Op(c),
                '(' => Token::LParen,
                ')' => Token::RParen,
                ',' => Token::Comma,
                _ => return Err(err(i, format!("unexpected character {c:?}"))),
            };
            out.push((tok, i));
            i += 1;
        }
    }
    out.push((Token::End, chars.len()));
    Ok(out)
}

/// Binding powers: (left, right) for infix operators.
fn infix_power(op: char) -> (u8, u8) {
    match op {
        '+' | '-' => (1, 2),
        '*' | '/' => (3, 4),
        _ => (7, 6), // '^', right-associative
    }
}
const PREFIX_MINUS: u8 = 5;

impl Parser<'_> {
    fn err(&self, at: usize, problem: String) -> Error {
        Error::Expression {
            name: self.name.to_owned(),
            text: self.source.to_owned(),
            position: at,
            problem,
        }
    }

    fn peek(&self) -> &(Token, usize) {
        &self.tokens[self.pos]
    }

    fn next(&mut self) -> (Token, usize) {
        let t = self.tokens[self.pos].clone();
        self.pos += 1;
        t
    }

    fn expect(&mut self, want: Token, what: &str) -> Result<()> {
        let (tok, at) = self.next();
        if tok == want {
            Ok(())
        } else {
            Err(self.err(at, format!("expected {what}, found {}", describe(&tok))))
        }
    }

    fn expression(&mut self, min_power: u8) -> Result<()> {
        self.nesting += 1;
        if self.nesting > MAX_NESTING {
            let at = self.peek().1;
            return Err(self.err(
                at,
                format!("nests too deeply (more than {MAX_NESTING} levels)"),
            ));
        }
        let out = self.operand_and_operators(min_power);
        self.nesting -= 1;
        out
    }

    fn operand_and_operators(&mut self, min_power: u8) -> Result<()> {
        let (tok, at) = self.next();
        match tok {
            Token::Num(v) => self.code.push(Instr::Push(Operand::Const(v))),
            Token::Op('-') => {
                self.expression(PREFIX_MINUS)?;
                self.code.push(Instr::Neg);
            }
            Token::Op('+') => self.expression(PREFIX_MINUS)?,
            Token::LParen => {
                self.expression(0)?;
                self.expect(Token::RParen, "')'")?;
            }
            Token::Name(name) => self.name(&name, at)?,
            other => {
                return Err(self.err(
                    at,
                    format!(
                        "expected a number, a name or '(', found {}",
                        describe(&other)
                    ),
                ))
            }
        }
        loop {
            let (tok, _) = self.peek().clone();
            let op = match tok {
                Token::Op(op) => op,
                Token::RParen | Token::Comma | Token::End => return Ok(()),
                other => {
                    let at = self.peek().1;
                    return Err(self.err(
                        at,
                        format!("expected an operator, found {}", describe(&other)),
                    ));
                }
            };
            let (left, right) = infix_power(op);
            if left < min_power {
                return Ok(());
            }
            self.next();
            self.expression(right)?;
            let ins = match op {
                '+' => Instr::Arith(Arith::Add),
                '-' => Instr::Arith(Arith::Sub),
                '*' => Instr::Arith(Arith::Mul),
                '/' => Instr::Arith(Arith::Div),
                _ => match self.code.last() {
                    Some(&Instr::Push(Operand::Const(n)))
                        if n.fract() == 0.0 && n.abs() <= 16.0 =>
                    {
                        self.code.pop();
                        self.code.push(Instr::PowI(n as i32));
                        continue;
                    }
                    _ => Instr::Pow,
                },
            };
            self.code.push(ins);
        }
    }

    fn name(&mut self, name: &str, at: usize) -> Result<()> {
        if self.peek().0 == Token::LParen {
            return self.call(name, at);
        }
        let index = |prefix: &str| {
            name.strip_prefix(prefix)
                .and_then(|n| n.parse::<usize>().ok())
        };
        if let Some(j) = self.scope.params.iter().position(|p| p == name) {
            self.code.push(Instr::Push(Operand::Param(j)));
        } else if name == "pi" {
            self.code
                .push(Instr::Push(Operand::Const(std::f64::consts::PI)));
        } else if name == "e" {
            self.code
                .push(Instr::Push(Operand::Const(std::f64::consts::E)));
        } else if let Some(i) = index("x").filter(|&i| (1..=self.scope.r).contains(&i)) {
            self.code.push(Instr::Push(Operand::Xi(i - 1)));
        } else if let Some(i) = index("eta").filter(|&i| (1..=self.scope.eta_dim).contains(&i)) {
            self.code.push(Instr::Push(Operand::Eta(i - 1)));
        } else {
            let range = |prefix: &str, n: usize| match n {
                1 => format!("{prefix}1"),
                n => format!("{prefix}1..{prefix}{n}"),
            };
            let vars = match (self.scope.r, self.scope.eta_dim) {
                (0, 0) => "no state variables".to_owned(),
                (r, 0) => range("x", r),
                (0, m) => range("eta", m),
                (r, m) => format!("{}, {}", range("x", r), range("eta", m)),
            };
            let params = if self.scope.params.is_empty() {
                "no parameters".to_owned()
            } else {
                let names: Vec<&str> = self.scope.params.iter().map(String::as_str).collect();
                format!("parameters {}", shown_list(&names))
            };
            return Err(self.err(
                at,
                format!(
                    "unknown name {} (known: {vars}, {params}, pi, e)",
                    quoted(name)
                ),
            ));
        }
        Ok(())
    }

    fn call(&mut self, name: &str, at: usize) -> Result<()> {
        let f1 = FUNCTIONS1.iter().find(|(n, _)| *n == name).map(|(_, f)| *f);
        let f2 = FUNCTIONS2.iter().find(|(n, _)| *n == name).map(|(_, f)| *f);
        let arity = match (f1, f2) {
            (Some(_), _) => 1,
            (_, Some(_)) => 2,
            _ => {
                let known: Vec<&str> = FUNCTIONS1
                    .iter()
                    .map(|(n, _)| *n)
                    .chain(FUNCTIONS2.iter().map(|(n, _)| *n))
                    .collect();
                return Err(self.err(
                    at,
                    format!(
                        "unknown function {} (known: {})",
                        quoted(name),
                        known.join(" ")
                    ),
                ));
            }
        };
        self.next(); // '('
        let mut args = 0;
        if self.peek().0 != Token::RParen {
            loop {
                self.expression(0)?;
                args += 1;
                if self.peek().0 == Token::Comma {
                    self.next();
                } else {
                    break;
                }
            }
        }
        self.expect(Token::RParen, "')' or ','")?;
        if args != arity {
            return Err(self.err(
                at,
                format!(
                    "{name} takes {arity} argument{}, got {args}",
                    if arity == 1 { "" } else { "s" }
                ),
            ));
        }
        match (f1, f2) {
            (Some(f), _) => self.code.push(Instr::Call1(f)),
            (_, Some(f)) => self.code.push(Instr::Call2(f)),
            _ => unreachable!("arity was found above"),
        }
        Ok(())
    }
}

fn describe(tok: &Token) -> String {
    match tok {
        Token::Num(v) => format!("number {v}"),
        Token::Name(n) => format!("name {n:?}"),
        Token::Op(c) => format!("'{c}'"),
        Token::LParen => "'('".into(),
        Token::RParen => "')'".into(),
        Token::Comma => "','".into(),
        Token::End => "the end of the expression".into(),
    }
}

impl Program {
    /// Parses and checks `source` (called `name` in error messages) against `scope`.
    pub fn compile(name: &str, source: &str, scope: &Scope) -> Result<Self> {
        let tokens = lex(name, source)?;
        let mut p = Parser {
            tokens,
            pos: 0,
            name,
            source,
            scope,
            code: Vec::new(),
            nesting: 0,
        };
        p.expression(0)?;
        let (tok, at) = p.next();
        if tok != Token::End {
            return Err(p.err(
                at,
                format!("unexpected {} after a complete expression", describe(&tok)),
            ));
        }
        let (code, hoisted) = hoist_and_fuse(&p.code);
        let need = std::iter::once(&code)
            .chain(hoisted.iter().map(|h| &h.code))
            .map(|c| stack_need(c))
            .max()
            .unwrap_or(0);
        if need > MAX_STACK {
            return Err(p.err(
                0,
                format!("nests too deeply (needs a stack of {need}, at most {MAX_STACK})"),
            ));
        }
        Ok(Program { code, hoisted })
    }

    /// Whether the program reads any state variable.
    pub fn reads_state(&self) -> bool {
        self.code.iter().any(Instr::reads_state)
    }

    /// The hoisted (parameter-only) values for these parameters: once per batch.
    pub fn prepare<V: Real>(&self, params: &[V]) -> Vec<V> {
        self.hoisted
            .iter()
            .map(|h| h.eval_prepared(&[], &[], params, &[]))
            .collect()
    }

    /// Evaluates over `V` (one run or a batch of lanes), preparing the hoisted values
    /// on the way (allocates; the engine uses [`Program::eval_prepared`]).
    pub fn eval<V: Real>(&self, xi: &[V], eta: &[V], params: &[V]) -> V {
        self.eval_prepared(xi, eta, params, &self.prepare(params))
    }

    /// Evaluates with the values [`Program::prepare`] returned. No allocation.
    #[inline(always)]
    pub fn eval_prepared<V: Real>(&self, xi: &[V], eta: &[V], params: &[V], hoisted: &[V]) -> V {
        let mut stack = [MaybeUninit::<V>::uninit(); MAX_STACK];
        let mut sp = 0usize;
        // `compile` checked that every pop follows a push and the depth fits.
        macro_rules! pop {
            () => {{
                sp -= 1;
                // SAFETY: slot `sp` was written by an earlier push (checked at compile time).
                unsafe { stack[sp].assume_init() }
            }};
        }
        for ins in &self.code {
            let v = match *ins {
                Instr::Push(v) => v.load(xi, eta, params, hoisted),
                Instr::ArithWith(op, v) => op.apply(pop!(), v.load(xi, eta, params, hoisted)),
                Instr::Neg => -pop!(),
                Instr::PowI(n) => {
                    let a = pop!();
                    let mut p = if n == 0 { V::splat(1.0) } else { a };
                    for _ in 1..n.unsigned_abs() {
                        p = p * a;
                    }
                    if n < 0 {
                        V::splat(1.0) / p
                    } else {
                        p
                    }
                }
                Instr::Call1(f) => {
                    let a = pop!();
                    match f {
                        Fn1::Sin => a.sin(),
                        Fn1::Cos => a.cos(),
                        Fn1::Tan => a.tan(),
                        Fn1::Asin => a.asin(),
                        Fn1::Acos => a.acos(),
                        Fn1::Atan => a.atan(),
                        Fn1::Sinh => a.sinh(),
                        Fn1::Cosh => a.cosh(),
                        Fn1::Tanh => a.tanh(),
                        Fn1::Exp => a.exp(),
                        Fn1::Log => a.ln(),
                        Fn1::Sqrt => a.sqrt(),
                        Fn1::Abs => a.abs(),
                        Fn1::Sign => a.sign(),
                    }
                }
                binary => {
                    let b = pop!();
                    let a = pop!();
                    match binary {
                        Instr::Arith(op) => op.apply(a, b),
                        Instr::Pow | Instr::Call2(Fn2::Pow) => a.powf(b),
                        Instr::Call2(Fn2::Atan2) => a.atan2(b),
                        Instr::Call2(Fn2::Min) => a.min(b),
                        Instr::Call2(Fn2::Max) => a.max(b),
                        _ => unreachable!("unary instructions are handled above"),
                    }
                }
            };
            stack[sp] = MaybeUninit::new(v);
            sp += 1;
        }
        pop!()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        // Arithmetic with an operand on its right is one instruction.
        use Operand::{Hoisted, Xi};
        assert_eq!(
            prog.code,
            [
                Instr::Push(Hoisted(0)),
                Instr::ArithWith(Arith::Mul, Xi(0)),
                Instr::Push(Hoisted(1)),
                Instr::ArithWith(Arith::Mul, Xi(1)),
                Instr::Arith(Arith::Add),
                Instr::ArithWith(Arith::Add, Hoisted(2)),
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
        // All constant: hoisted whole, so the per-step code is one push.
        assert_eq!(prog.code, [Instr::Push(Operand::Hoisted(0))]);
        let states = vec!["x1"; terms].join("+");
        let prog = Program::compile("f", &states, &scope(&params)).unwrap();
        assert_eq!(prog.eval(&[0.5, -2.0], &[3.0], &[10.0]), terms as f64 * 0.5);
        // x1 then (terms - 1) fused additions: a stack of one.
        assert_eq!(prog.code.len(), terms);
        assert_eq!(stack_need(&prog.code), 1);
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
        assert_eq!(stack_need(&prog.code), 2);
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
}
