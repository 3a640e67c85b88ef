//! Arithmetic expressions for user-defined plants: a small Pratt parser that checks
//! an expression once (`lex.rs`, `parse.rs`: postfix code), a compiler (`compile.rs`:
//! parameter-only parts hoisted, fused instructions of an accumulator machine), and an
//! evaluator over any [`Real`] (`eval.rs`: a batch of lanes pays the interpretation cost
//! once per operation).
//!
//! Grammar: numbers (`1e-3`), names (variables, parameters, `pi`, `e`), `+ - * / ^`
//! (`^` right-associative and binding tighter than unary minus: `-x^2 = -(x^2)`),
//! parentheses and calls `f(a)` / `f(a, b)`.

mod compile;
mod eval;
mod instr;
mod lex;
mod parse;
#[cfg(test)]
mod tests;

use instr::Op;
pub use instr::{Arith, Instr, Operand};
pub(crate) use parse::excerpt;
pub use parse::MAX_NESTING;

use crate::error::{Error, Result};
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
    /// The evaluator's code (see [`Op`]); it starts with a load.
    code: Vec<Op>,
    /// The literals the code reads.
    consts: Vec<f64>,
    /// How many values of `xi`, `eta`, the parameters and the prepared values the code
    /// reads (checked once per evaluation).
    needs: [usize; 4],
    /// Sub-expressions of parameters and constants only (`ts/T`, `alpha/(T*ts)`, ...):
    /// loop-invariant, so computed once per batch by [`Program::prepare`], each with
    /// the same operations in the same order as inline (the same bits).
    hoisted: Vec<Program>,
}

impl Program {
    /// Parses and checks `source` (called `name` in error messages) against `scope`.
    pub fn compile(name: &str, source: &str, scope: &Scope) -> Result<Self> {
        let postfix = parse::parse(name, source, scope)?;
        let (code, hoisted) = compile::hoist_and_fuse(&postfix);
        let need = std::iter::once(&code)
            .chain(&hoisted)
            .map(|c| compile::stack_need(c))
            .max()
            .unwrap_or(0);
        if need > MAX_STACK {
            return Err(Error::Expression {
                name: name.to_owned(),
                text: source.to_owned(),
                position: 0,
                problem: format!("nests too deeply (needs a stack of {need}, at most {MAX_STACK})"),
            });
        }
        Ok(Program {
            hoisted: hoisted
                .iter()
                .map(|h| Program::lowered(h, Vec::new()))
                .collect(),
            ..Program::lowered(&code, Vec::new())
        })
    }

    fn lowered(code: &[Instr], hoisted: Vec<Program>) -> Program {
        let compile::Lowered {
            code,
            consts,
            needs,
        } = compile::lower(code);
        Program {
            code,
            consts,
            needs,
            hoisted,
        }
    }

    /// Whether the program reads any state variable.
    pub fn reads_state(&self) -> bool {
        self.needs[0] > 0 || self.needs[1] > 0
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
}
