//! Arithmetic expressions for user-defined plants: a small Pratt parser that checks
//! an expression once, a compiler to a postfix program, and an evaluator over any
//! [`Real`] (so a batch of lanes pays the interpretation cost once per operation).
//!
//! Grammar: numbers (`1e-3`), names (variables, parameters, `pi`, `e`), `+ - * / ^`
//! (`^` right-associative and binding tighter than unary minus: `-x^2 = -(x^2)`),
//! parentheses and calls `f(a)` / `f(a, b)`.

use std::mem::MaybeUninit;

use crate::error::{Error, Result};
use crate::lanes::Real;

/// The deepest evaluation stack an expression may need.
pub const MAX_STACK: usize = 32;

/// One-argument functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fn1 {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Log,
    Sqrt,
    Abs,
    Sign,
}

/// Two-argument functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fn2 {
    Atan2,
    Min,
    Max,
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
    Const(f64),
    Xi(usize),
    Eta(usize),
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
    Add,
    Sub,
    Mul,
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
    Push(Operand),
    Neg,
    /// `a op b` of the two values on top of the stack.
    Arith(Arith),
    /// `a op v` of the value on top of the stack and an operand: an [`Instr::Arith`]
    /// whose right side is an operand, read without pushing and popping it (the same
    /// operation on the same values, so the same bits; for 32 lanes each push and pop
    /// moves 256 bytes).
    ArithWith(Arith, Operand),
    Pow,
    /// `a ^ n` for a literal integer `n`, `|n| <= 16`, by repeated multiplication
    /// (`x^3 = (x*x)*x`, as a hand-written model would compute it, and far cheaper than `powf`).
    PowI(i32),
    Call1(Fn1),
    Call2(Fn2),
}

impl Instr {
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

/// An expression tree, rebuilt from postfix code to find the hoistable sub-expressions.
enum Node {
    Leaf(Instr),
    Unary(Instr, Box<Node>),
    Binary(Instr, Box<Node>, Box<Node>),
}

impl Node {
    /// The tree of the parser's postfix code (before hoisting and fusing).
    fn from_postfix(code: &[Instr]) -> Node {
        let mut stack: Vec<Node> = Vec::new();
        for &ins in code {
            let node = match ins {
                Instr::Push(_) => Node::Leaf(ins),
                Instr::Neg | Instr::PowI(_) | Instr::Call1(_) => {
                    Node::Unary(ins, Box::new(stack.pop().expect("checked")))
                }
                Instr::ArithWith(..) => unreachable!("the parser emits no fused instructions"),
                _ => {
                    let b = stack.pop().expect("checked");
                    let a = stack.pop().expect("checked");
                    Node::Binary(ins, Box::new(a), Box::new(b))
                }
            };
            stack.push(node);
        }
        stack.pop().expect("an expression has one value")
    }

    /// Whether the node depends on parameters and constants only.
    fn invariant(&self) -> bool {
        match self {
            Node::Leaf(i) => !i.reads_state(),
            Node::Unary(_, a) => a.invariant(),
            Node::Binary(_, a, b) => a.invariant() && b.invariant(),
        }
    }

    fn postfix(&self, out: &mut Vec<Instr>) {
        match self {
            Node::Leaf(i) => out.push(*i),
            Node::Unary(i, a) => {
                a.postfix(out);
                out.push(*i);
            }
            Node::Binary(i, a, b) => {
                a.postfix(out);
                b.postfix(out);
                out.push(*i);
            }
        }
    }

    /// Postfix code with every maximal invariant sub-expression (more than a leaf)
    /// replaced by `Hoisted(k)`, its own code pushed to `hoisted`, and every arithmetic
    /// operation whose right side is a single push fused with it (`ArithWith`).
    fn emit(&self, out: &mut Vec<Instr>, hoisted: &mut Vec<Program>) {
        if self.invariant() && !matches!(self, Node::Leaf(_)) {
            let mut code = Vec::new();
            self.postfix(&mut code);
            out.push(Instr::Push(Operand::Hoisted(hoisted.len())));
            hoisted.push(Program {
                code,
                hoisted: Vec::new(),
            });
            return;
        }
        match self {
            Node::Leaf(i) => out.push(*i),
            Node::Unary(i, a) => {
                a.emit(out, hoisted);
                out.push(*i);
            }
            Node::Binary(i, a, b) => {
                a.emit(out, hoisted);
                b.emit(out, hoisted);
                match (*i, out.last()) {
                    (Instr::Arith(op), Some(&Instr::Push(v))) => {
                        out.pop();
                        out.push(Instr::ArithWith(op, v));
                    }
                    _ => out.push(*i),
                }
            }
        }
    }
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

/// The source as shown in an error: whole if short, else a window around `at`.
fn excerpt(source: &str, at: usize) -> String {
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
    depth: usize,
    max_depth: usize,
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
        text: excerpt(source, at),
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
            text: excerpt(self.source, at),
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

    fn emit(&mut self, ins: Instr, pushes: isize) {
        self.code.push(ins);
        self.depth = (self.depth as isize + pushes) as usize;
        self.max_depth = self.max_depth.max(self.depth);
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
            Token::Num(v) => self.emit(Instr::Push(Operand::Const(v)), 1),
            Token::Op('-') => {
                self.expression(PREFIX_MINUS)?;
                self.emit(Instr::Neg, 0);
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
                        self.emit(Instr::PowI(n as i32), 0);
                        continue;
                    }
                    _ => Instr::Pow,
                },
            };
            self.emit(ins, -1);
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
            self.emit(Instr::Push(Operand::Param(j)), 1);
        } else if name == "pi" {
            self.emit(Instr::Push(Operand::Const(std::f64::consts::PI)), 1);
        } else if name == "e" {
            self.emit(Instr::Push(Operand::Const(std::f64::consts::E)), 1);
        } else if let Some(i) = index("x").filter(|&i| (1..=self.scope.r).contains(&i)) {
            self.emit(Instr::Push(Operand::Xi(i - 1)), 1);
        } else if let Some(i) = index("eta").filter(|&i| (1..=self.scope.eta_dim).contains(&i)) {
            self.emit(Instr::Push(Operand::Eta(i - 1)), 1);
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
                format!("parameters {}", self.scope.params.join(", "))
            };
            return Err(self.err(
                at,
                format!("unknown name {name:?} (known: {vars}, {params}, pi, e)"),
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
                    format!("unknown function {name:?} (known: {})", known.join(" ")),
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
            (Some(f), _) => self.emit(Instr::Call1(f), 0),
            (_, Some(f)) => self.emit(Instr::Call2(f), -1),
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
            depth: 0,
            max_depth: 0,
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
        if p.max_depth > MAX_STACK {
            return Err(p.err(
                0,
                format!(
                    "nests too deeply (needs a stack of {}, at most {MAX_STACK})",
                    p.max_depth
                ),
            ));
        }
        let tree = Node::from_postfix(&p.code);
        let (mut code, mut hoisted) = (Vec::new(), Vec::new());
        tree.emit(&mut code, &mut hoisted);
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
        let deep = "1+(".repeat(40) + "1" + &")".repeat(40);
        assert!(err(&deep).contains("nests too deeply"));
        // no input can overflow the parser's stack
        let very_deep = "(".repeat(100_000) + "x1" + &")".repeat(100_000);
        assert!(err(&very_deep).contains("nests too deeply (more than 200 levels)"));
        assert!(err(&"-".repeat(100_000)).contains("nests too deeply"));
    }
}
