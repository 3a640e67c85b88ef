//! The compiler: the parser's postfix code to the evaluator's, in linear passes (no
//! recursion, so no length of expression can overflow the stack). Parameter-only parts
//! are hoisted out (computed once per batch), arithmetic with an operand on its right
//! is fused with it, and the stack code is lowered to the accumulator machine of
//! [`Op`] with its fused instructions. Every rewrite keeps the IEEE operations and
//! their order, so the values are the same to the bit.

use super::instr::{table, Instr, Op, Operand, Src};

/// Rewrites the parser's postfix code for evaluation: every maximal sub-expression of
/// parameters and constants only (more than a single push) becomes `Hoisted(k)`, its own
/// code (fused, see below) the `k`-th hoisted program, and every arithmetic operation whose
/// right side is a single push is fused with it (`ArithWith`).
///
/// One pass to find each value's sub-expression (its code is the contiguous range from
/// `start` to the instruction that computes it), one to emit: linear time and no
/// recursion, so no length of expression can overflow the stack.
pub(super) fn hoist_and_fuse(code: &[Instr]) -> (Vec<Instr>, Vec<Vec<Instr>>) {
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
            hoisted.push(fuse(&code[i..=end]));
            i = end + 1;
            continue;
        }
        out.push(code[i]);
        i += 1;
    }
    (fuse(&out), hoisted)
}

/// Every arithmetic operation whose right side is a single push, fused with it (`ArithWith`).
fn fuse(code: &[Instr]) -> Vec<Instr> {
    let mut out = Vec::with_capacity(code.len());
    for &ins in code {
        match (ins, out.last()) {
            (Instr::Arith(op), Some(&Instr::Push(v))) => {
                out.pop();
                out.push(Instr::ArithWith(op, v));
            }
            (ins, _) => out.push(ins),
        }
    }
    out
}

/// The deepest evaluation stack `code` needs.
pub(super) fn stack_need(code: &[Instr]) -> usize {
    let (mut depth, mut most) = (0usize, 0usize);
    for ins in code {
        depth = depth + 1 - ins.pops();
        most = most.max(depth);
    }
    most
}

/// The evaluator's code of fused postfix code, with the literals it reads and how many
/// values of each argument table it reads (see [`Src`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Lowered {
    pub code: Vec<Op>,
    pub consts: Vec<f64>,
    /// One more than the largest index read in `xi`, `eta`, the parameters, the prepared values.
    pub needs: [usize; 4],
}

/// Lowers fused postfix code (it starts with a push, as every expression's does) to
/// the accumulator machine: `Push a` loads `a` into the accumulator (pushing the
/// previous value), an operation on the two values on top takes its left side from
/// the stack and its right from the accumulator, and short runs become one
/// instruction: `Push a, ArithWith(op, b)` is [`Op::LoadArith`], followed by
/// `Arith(op2)` it is [`Op::WithPair`]; `PowI(n), Arith(op)` is [`Op::PowIArith`].
pub(super) fn lower(code: &[Instr]) -> Lowered {
    let mut consts: Vec<f64> = Vec::new();
    let mut needs = [0usize; 4];
    let mut src = |v: Operand| {
        let (t, index) = match v {
            Operand::Const(c) => {
                consts.push(c);
                (table::CONST, consts.len() - 1)
            }
            Operand::Xi(i) => (table::XI, i),
            Operand::Eta(i) => (table::ETA, i),
            Operand::Param(j) => (table::PARAM, j),
            Operand::Hoisted(j) => (table::HOISTED, j),
        };
        if t != table::CONST {
            needs[t as usize] = needs[t as usize].max(index + 1);
        }
        Src {
            table: t,
            index: u32::try_from(index).expect("fewer than 2^32 operands of a kind"),
        }
    };
    let mut out = Vec::with_capacity(code.len());
    let mut i = 0;
    while i < code.len() {
        let (op, used) = match (code[i], code.get(i + 1), code.get(i + 2)) {
            (Instr::Push(a), Some(&Instr::ArithWith(op, b)), Some(&Instr::Arith(op2))) => {
                (Op::WithPair(op2, src(a), op, src(b)), 3)
            }
            (Instr::Push(a), Some(&Instr::ArithWith(op, b)), _) => {
                (Op::LoadArith(src(a), op, src(b)), 2)
            }
            (Instr::Push(a), ..) => (Op::Load(src(a)), 1),
            (Instr::ArithWith(op, b), ..) => (Op::With(op, src(b)), 1),
            (Instr::PowI(n), Some(&Instr::Arith(op)), _) => (Op::PowIArith(n, op), 2),
            (Instr::Arith(op), ..) => (Op::Arith(op), 1),
            (Instr::Neg, ..) => (Op::Neg, 1),
            (Instr::Pow, ..) => (Op::Pow, 1),
            (Instr::PowI(n), ..) => (Op::PowI(n), 1),
            (Instr::Call1(f), ..) => (Op::Call1(f), 1),
            (Instr::Call2(f), ..) => (Op::Call2(f), 1),
        };
        out.push(op);
        i += used;
    }
    Lowered {
        code: out,
        consts,
        needs,
    }
}
