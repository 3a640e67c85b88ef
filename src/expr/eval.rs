//! The evaluator: the accumulator machine of [`Op`] over any [`Real`].

use std::mem::MaybeUninit;

use super::instr::{table, Op, Src};
use super::{Fn1, Fn2, Program, MAX_STACK};
use crate::cpu::widest_build;
use crate::lanes::Real;

/// The values a program reads: the evaluator's arguments and the program's literals,
/// each table's length checked against the program's needs (so a [`Src`] reads
/// without a bounds check or a branch per kind).
struct Tables<'a, V> {
    slices: [&'a [V]; 4],
    consts: &'a [f64],
}

impl<V: Real> Tables<'_, V> {
    /// The argument value `s` reads (`s` not a literal).
    #[inline(always)]
    fn arg(&self, s: Src) -> &V {
        // SAFETY: `table < 4` for every non-literal source (`lower`), and
        // `eval_prepared` checked that each table holds more than its largest index.
        unsafe {
            self.slices
                .get_unchecked(s.table as usize)
                .get_unchecked(s.index as usize)
        }
    }

    /// The literal `s` reads (`s` a literal).
    #[inline(always)]
    fn literal(&self, s: Src) -> f64 {
        // SAFETY: `lower` made `index` an index of `consts`, which this program owns.
        unsafe { *self.consts.get_unchecked(s.index as usize) }
    }
}

/// The value of `s` (bounds-checked: the path of a program that is one load).
#[inline(always)]
fn load_checked<V: Real>(s: Src, slices: [&[V]; 4], consts: &[f64]) -> V {
    let i = s.index as usize;
    match s.table {
        table::CONST => V::splat(consts[i]),
        t => slices[t as usize][i],
    }
}

/// `a ^ n` by repeated multiplication (`1 / a^|n|` for negative `n`; `a^0 = 1`).
#[inline(always)]
fn powi<V: Real>(a: V, n: i32) -> V {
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

#[inline(always)]
fn call1<V: Real>(f: Fn1, a: V) -> V {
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

#[inline(always)]
fn call2<V: Real>(f: Fn2, a: V, b: V) -> V {
    match f {
        Fn2::Pow => a.powf(b),
        Fn2::Atan2 => a.atan2(b),
        Fn2::Min => a.min(b),
        Fn2::Max => a.max(b),
    }
}

impl Program {
    /// Evaluates with the values [`Program::prepare`] returned. No allocation.
    ///
    /// A value of one lane (`f64`, `Lanes<1>`) is evaluated as an `f64` (each lane's
    /// operations are the scalar ones in the same order, so the bits do not change).
    ///
    /// # Panics
    ///
    /// If `xi`, `eta`, `params` or `hoisted` is shorter than the program reads (the
    /// scope it was compiled in, the values of [`Program::prepare`]).
    #[inline(always)]
    pub fn eval_prepared<V: Real>(&self, xi: &[V], eta: &[V], params: &[V], hoisted: &[V]) -> V {
        let slices = [xi, eta, params, hoisted];
        // One load (a state, a parameter, a literal, a hoisted value: the ship's `g`,
        // most right-hand sides of state-space models): no machine to set up.
        if let [Op::Load(a)] = self.code[..] {
            return load_checked(a, slices, &self.consts);
        }
        for (s, &need) in slices.iter().zip(&self.needs) {
            assert!(
                s.len() >= need,
                "an expression reads {need} values of a table of {}",
                s.len()
            );
        }
        let t = Tables {
            slices,
            consts: &self.consts,
        };
        // SAFETY: `widest_build` chose the build because the CPU supports it.
        unsafe { run_in(widest_build(V::WIDTH), self, &t) }
    }

    /// The accumulator machine over `W`, its operands read by `load`.
    #[inline(always)]
    fn run<W: Real>(&self, load: impl Fn(Src) -> W) -> W {
        let mut stack = [MaybeUninit::<W>::uninit(); MAX_STACK];
        let mut sp = 0usize;
        // `compile` checked that the postfix code's stack fits (the accumulator machine
        // holds one value fewer) and that every pop follows a push.
        macro_rules! push {
            ($v:expr) => {{
                // SAFETY: `sp < MAX_STACK` (the depth was checked at compile time).
                unsafe { *stack.get_unchecked_mut(sp) = MaybeUninit::new($v) };
                sp += 1;
            }};
        }
        macro_rules! pop {
            () => {{
                sp -= 1;
                // SAFETY: slot `sp` was written by an earlier push (checked at compile time).
                unsafe { stack.get_unchecked(sp).assume_init() }
            }};
        }
        let (first, rest) = self.code.split_first().expect("a program has code");
        let mut acc = match *first {
            Op::Load(a) => load(a),
            Op::LoadArith(a, op, b) => op.apply(load(a), load(b)),
            _ => unreachable!("code starts with a load"),
        };
        for op in rest {
            acc = match *op {
                Op::Load(a) => {
                    push!(acc);
                    load(a)
                }
                Op::LoadArith(a, op, b) => {
                    push!(acc);
                    op.apply(load(a), load(b))
                }
                Op::With(op, a) => op.apply(acc, load(a)),
                Op::WithPair(op, a, op2, b) => op.apply(acc, op2.apply(load(a), load(b))),
                Op::Arith(op) => op.apply(pop!(), acc),
                Op::Neg => -acc,
                Op::Pow => pop!().powf(acc),
                Op::PowI(n) => powi(acc, n),
                Op::PowIArith(n, op) => op.apply(pop!(), powi(acc, n)),
                Op::Call1(f) => call1(f, acc),
                Op::Call2(f) => call2(f, pop!(), acc),
            };
        }
        acc
    }
}

/// The program over the tables `t`: a value of one lane (`f64`, `Lanes<1>`) evaluated as an
/// `f64`.
#[inline(always)]
fn run_tables<V: Real>(program: &Program, t: &Tables<'_, V>) -> V {
    if V::PLAIN {
        // `Lanes<1>` is 64 bytes (cache-line aligned): moved as an `f64` instead.
        return V::splat(program.run(|s| {
            if s.table == table::CONST {
                t.literal(s)
            } else {
                t.arg(s).lane(0)
            }
        }));
    }
    program.run(|s| {
        if s.table == table::CONST {
            V::splat(t.literal(s))
        } else {
            *t.arg(s)
        }
    })
}

crate::cpu::per_build! {
    /// [`run_tables`] in the build `build`: the machine is compiled once per value type
    /// and build, out of line (a call per program; inlined at every place a plant is
    /// evaluated, its copies made the step loops several times larger).
    fn run_in[run_portable, run_avx2, run_avx512]
    <V: Real>
    (program: &Program, t: &Tables<'_, V>) -> V = run_tables;
}
