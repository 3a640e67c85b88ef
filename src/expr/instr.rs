//! The two instruction sets: the parser's postfix code ([`Instr`], a stack machine, as
//! written) and the evaluator's ([`Op`], an accumulator machine with fused instructions,
//! which [`super::compile`] lowers the postfix code to).

use super::{Fn1, Fn2};
use crate::lanes::Real;

/// A value an instruction reads directly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Operand {
    /// A literal number, or `pi` / `e`.
    Const(f64),
    /// State `x_{i+1}` of `xi` (the name `x1` is `Xi(0)`).
    Xi(usize),
    /// Internal state `eta_{i+1}` (the name `eta1` is `Eta(0)`).
    Eta(usize),
    /// The `j`-th named parameter of the [`Scope`](super::Scope) (0-based).
    Param(usize),
    /// A value computed from parameters and constants only, once per batch (see
    /// [`Program::prepare`](super::Program::prepare)).
    Hoisted(usize),
}

impl Operand {
    pub(super) fn is_state(self) -> bool {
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
    pub(super) fn apply<V: Real>(self, a: V, b: V) -> V {
        match self {
            Arith::Add => a + b,
            Arith::Sub => a - b,
            Arith::Mul => a * b,
            Arith::Div => a / b,
        }
    }
}

/// One instruction of the parser's postfix code (a stack machine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Instr {
    /// Pushes the operand's value.
    Push(Operand),
    /// `-a` of the value on top of the stack (unary minus).
    Neg,
    /// `a op b` of the two values on top of the stack.
    Arith(Arith),
    /// `a op v` of the value on top of the stack and an operand: an [`Instr::Arith`]
    /// whose right side is an operand, read without pushing and popping it.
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
    pub(super) fn pops(&self) -> usize {
        match self {
            Instr::Push(_) => 0,
            Instr::Neg | Instr::PowI(_) | Instr::Call1(_) | Instr::ArithWith(..) => 1,
            Instr::Arith(_) | Instr::Pow | Instr::Call2(_) => 2,
        }
    }

    /// Whether the instruction reads a state variable.
    pub(super) fn reads_state(&self) -> bool {
        match self {
            Instr::Push(v) | Instr::ArithWith(_, v) => v.is_state(),
            _ => false,
        }
    }
}

/// Which values a [`Src`] indexes: the evaluator's arguments, then the program's literals.
pub(super) mod table {
    /// `xi`.
    pub const XI: u8 = 0;
    /// `eta`.
    pub const ETA: u8 = 1;
    /// The parameters.
    pub const PARAM: u8 = 2;
    /// The prepared (hoisted) values.
    pub const HOISTED: u8 = 3;
    /// The program's literals (`f64`, broadcast where read).
    pub const CONST: u8 = 4;
}

/// An operand as the evaluator reads it: value `index` of one of the tables of
/// [`table`], without a branch per kind (the tables' lengths are checked once per
/// evaluation against the program's needs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Src {
    pub(super) table: u8,
    pub(super) index: u32,
}

/// One instruction of the evaluator: an accumulator machine. The value on top of the
/// postfix code's stack is kept in the accumulator `acc` (a register for one lane), the
/// values under it in a stack; fused instructions do what a short run of postfix
/// instructions does, with the same IEEE operations in the same order (the same bits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    /// Pushes `acc`; `acc = a`.
    Load(Src),
    /// Pushes `acc`; `acc = a op b` (`Push a, ArithWith(op, b)`: `x2 - x1`, `c*x1`).
    LoadArith(Src, Arith, Src),
    /// `acc = acc op a` ([`Instr::ArithWith`]).
    With(Arith, Src),
    /// `acc = acc op (a op2 b)` (`Push a, ArithWith(op2, b), Arith(op)`: `... + c*x2`).
    WithPair(Arith, Src, Arith, Src),
    /// `acc = pop op acc` ([`Instr::Arith`]).
    Arith(Arith),
    /// `acc = -acc`.
    Neg,
    /// `acc = pop ^ acc` by `powf`.
    Pow,
    /// `acc = acc ^ n` by repeated multiplication ([`Instr::PowI`]).
    PowI(i32),
    /// `acc = pop op acc ^ n` (`PowI(n), Arith(op)`: `c*(x2 - x1)^3`).
    PowIArith(i32, Arith),
    /// `acc = f(acc)`.
    Call1(Fn1),
    /// `acc = f(pop, acc)`.
    Call2(Fn2),
}
