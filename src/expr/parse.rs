//! The parser: tokens to postfix code (a Pratt parser that checks an expression once),
//! with the error messages that name the expression, the position and the problem.

use super::instr::{Arith, Instr, Operand};
use super::lex::{describe, lex, Token};
use super::{Fn1, Fn2, Scope};
use crate::error::{quoted, Error, Result};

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

/// Parses and checks `source` (called `name` in error messages) against `scope`: the
/// expression's postfix code, as written (no rewriting).
pub(super) fn parse(name: &str, source: &str, scope: &Scope) -> Result<Vec<Instr>> {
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
    Ok(p.code)
}
