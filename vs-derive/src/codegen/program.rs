//! A register-machine evaluator of generated functions: a user's feature file runs at
//! close to compiled speed with no Rust toolchain at run time.
//!
//! [`Program::new`] lowers one or several [`Function`](crate::compile::Function)s of a [`Compiled`] feature to a
//! compact bytecode; [`Program::eval`] runs it without allocating:
//!
//! ```
//! use vs_derive::codegen::program::Program;
//! use vs_derive::compile::FunctionKind;
//! let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../features/point.vs")).unwrap();
//! let c = vs_derive::compile_str(&src, None).unwrap();
//! let p = Program::new(&c, &[FunctionKind::ThetaOf]).unwrap();
//! let lambda = [0.1, 0.2, 2.0];
//! let mut theta = vec![0.0; p.outputs()];
//! let mut regs = p.regs();
//! p.eval(&[&lambda], &mut theta, &mut regs).unwrap();
//! assert_eq!(theta.len(), 3);
//! ```
//!
//! **Same values as the compiled code.** The lowering starts from the very expression
//! trees that [`super::body`] renders as Rust ([`body::lower`]): the same sums in the
//! same grouping, the same products in the same order, the same literals, the same
//! inverse of K. Rust does not reassociate or contract floating-point operations, so
//! every instruction rounds exactly as the compiled code does and the results are the
//! same bits (NaN payloads and signs aside). The rewrites applied on the way are exact
//! in IEEE arithmetic: negations are carried as a sign and folded into additions
//! (`a + (−b)` is `a − b`) and products (`(−a)·b` is `−(a·b)`), never distributed over a
//! sum (which would change the sign of a zero); `1·x` is `x`; identical instructions
//! on identical operands are computed once (also across the functions of one program);
//! `a·b + c`, `a·b − c`, `c − a·b`, `a·b ± c·d` are single instructions that round after
//! each operation, as the separate ones do.
//!
//! **Machine.** One `f64` frame per call (the caller's `regs`, [`Program::regs_len`]
//! long): the inputs are copied to its start, then the constants, then the outputs,
//! then the temporaries, whose registers are reused once their value is dead, so the
//! frame stays small (a few KiB for the largest built-in function, in L1). Every operand
//! is a frame index, checked against the frame size when the program is built. The
//! instruction computing an output writes it in place in the output area (an output
//! that is an input, a constant or a repeated value is copied there after the run), so
//! [`Program::eval_in`] returns the outputs as one slice of the frame and
//! [`Program::eval_into`] copies them straight into the caller's slices. Instructions
//! run in [`Design`]'s way (see there and docs/program.md for the measured comparison).
//!
//! **Errors, never panics.** [`Program::eval`] checks the number and lengths of the
//! input slices, of `out` and of `regs` on entry and returns a [`ProgramError`] on a
//! mismatch (then `out` is untouched); any finite or non-finite input values are fine
//! (they propagate as IEEE arithmetic does, as in the compiled code).
use super::body::{self, Expr};
use crate::compile::{Compiled, FunctionKind, Input};
use crate::poly::Var;
use crate::symbols::Sym;
use rustc_hash::FxHashMap;
use std::ops::{IndexMut, Range};

/// How the instructions are dispatched (both compute the same bits; docs/program.md
/// has the measured speed of each).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Design {
    /// One `match` per instruction, in the emitter's (depth-first) order.
    Match,
    /// Instructions scheduled into runs of one opcode (a dependency-respecting list
    /// schedule that keeps the current opcode while any of its instructions is ready),
    /// each run a tight loop without dispatch: one `match` per run.
    #[default]
    Runs,
    /// Runs as in [`Design::Runs`], scheduled by level instead: every instruction at its
    /// depth in the DAG (1 + its deepest operand's), runs of one opcode within a level, so
    /// that no instruction of a run depends on another of the same run (more
    /// instruction-level parallelism, more runs).
    Levels,
}

/// Why a program could not be built or run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ProgramError {
    /// `eval` got `got` input slices, the program takes `expected`.
    InputCount {
        /// Number of inputs the program takes.
        expected: usize,
        /// Number given.
        got: usize,
    },
    /// An input slice has the wrong length.
    InputLen {
        /// Which input.
        input: Input,
        /// Its length in this feature.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// `out` has the wrong length.
    OutputLen {
        /// Number of outputs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// `regs` is shorter than [`Program::regs_len`].
    RegsLen {
        /// The least length.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// The program would need more than `u32::MAX` frame slots.
    TooLarge,
    /// The feature has no such function (`from_image` of a feature that is not an
    /// image quantity).
    Missing(FunctionKind),
}

impl std::fmt::Display for ProgramError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProgramError::InputCount { expected, got } => {
                write!(f, "{got} input slices given, the program takes {expected}")
            }
            ProgramError::InputLen {
                input,
                expected,
                got,
            } => write!(f, "input {input:?} has length {got}, expected {expected}"),
            ProgramError::OutputLen { expected, got } => {
                write!(f, "output slice has length {got}, expected {expected}")
            }
            ProgramError::RegsLen { expected, got } => {
                write!(
                    f,
                    "register slice has length {got}, needs at least {expected}"
                )
            }
            ProgramError::TooLarge => f.write_str("program too large for u32 frame indices"),
            ProgramError::Missing(k) => write!(f, "the feature has no `{k}`"),
        }
    }
}

impl std::error::Error for ProgramError {}

/// Opcodes. `d` is the destination, `a, b, c, e` the operands, in this order in the
/// operand lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
enum Op {
    /// `a + b`
    Add,
    /// `a − b`
    Sub,
    /// `a · b`
    Mul,
    /// `a / b`
    Div,
    /// `−a`
    Neg,
    /// `√a`
    Sqrt,
    /// `a·b + c`
    MulAdd,
    /// `a·b − c`
    MulSub,
    /// `c − a·b`
    SubMul,
    /// `a·b + c·e`
    MulMulAdd,
    /// `a·b − c·e`
    MulMulSub,
}

impl Op {
    const ALL: [Op; 11] = [
        Op::Add,
        Op::Sub,
        Op::Mul,
        Op::Div,
        Op::Neg,
        Op::Sqrt,
        Op::MulAdd,
        Op::MulSub,
        Op::SubMul,
        Op::MulMulAdd,
        Op::MulMulSub,
    ];
    fn arity(self) -> usize {
        match self {
            Op::Neg | Op::Sqrt => 1,
            Op::Add | Op::Sub | Op::Mul | Op::Div => 2,
            Op::MulAdd | Op::MulSub | Op::SubMul => 3,
            Op::MulMulAdd | Op::MulMulSub => 4,
        }
    }
}

/// A value while lowering: an input element (flat index over the inputs), a constant
/// (index in the table) or an instruction's result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum V {
    In(u32),
    Const(u32),
    Ins(u32),
}

/// A value and a pending negation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct S {
    v: V,
    neg: bool,
}

impl S {
    fn pos(v: V) -> S {
        S { v, neg: false }
    }
}

const NONE: V = V::Const(u32::MAX);

/// Instruction list under construction, hash-consed.
#[derive(Default)]
struct Lowering {
    consts: Vec<f64>,
    const_ix: FxHashMap<u64, u32>,
    ins: Vec<(Op, [V; 4])>,
    ins_ix: FxHashMap<(Op, [V; 4]), u32>,
}

impl Lowering {
    /// The table entry of the value `x` (keyed by its bits).
    fn const_slot(&mut self, x: f64) -> u32 {
        let n = self.consts.len() as u32;
        let i = *self.const_ix.entry(x.to_bits()).or_insert(n);
        if i == n {
            self.consts.push(x);
        }
        i
    }

    /// A constant as a magnitude in the table and a sign.
    fn constant(&mut self, x: f64) -> S {
        S {
            v: V::Const(self.const_slot(x.abs())),
            neg: x.is_sign_negative(),
        }
    }

    fn ins(&mut self, op: Op, mut args: [V; 4]) -> V {
        if matches!(op, Op::Add | Op::Mul) && args[1] < args[0] {
            args.swap(0, 1); // IEEE addition and multiplication commute
        }
        let n = self.ins.len() as u32;
        let i = *self.ins_ix.entry((op, args)).or_insert(n);
        if i == n {
            self.ins.push((op, args));
        }
        V::Ins(i)
    }

    /// The value with its sign applied.
    fn value(&mut self, s: S) -> V {
        if !s.neg {
            return s.v;
        }
        match s.v {
            V::Const(i) => V::Const(self.const_slot(-self.consts[i as usize])),
            // −(c·x) = (−c)·x and −(c/x) = (−c)/x exactly: no negation instruction
            V::Ins(i) => match self.ins[i as usize] {
                (Op::Mul, [V::Const(c), x, ..]) | (Op::Mul, [x, V::Const(c), ..]) => {
                    let nc = V::Const(self.const_slot(-self.consts[c as usize]));
                    self.ins(Op::Mul, [nc, x, NONE, NONE])
                }
                (Op::Div, [V::Const(c), x, ..]) => {
                    let nc = V::Const(self.const_slot(-self.consts[c as usize]));
                    self.ins(Op::Div, [nc, x, NONE, NONE])
                }
                _ => self.ins(Op::Neg, [s.v, NONE, NONE, NONE]),
            },
            v => self.ins(Op::Neg, [v, NONE, NONE, NONE]),
        }
    }

    /// `Some(negative)` if `s` is the constant ±1.
    fn unit(&self, s: S) -> Option<bool> {
        match s.v {
            V::Const(i) if self.consts[i as usize].abs() == 1.0 => {
                Some(s.neg != (self.consts[i as usize] < 0.0))
            }
            _ => None,
        }
    }

    fn add(&mut self, a: S, b: S) -> S {
        match (a.neg, b.neg) {
            (false, false) => S::pos(self.ins(Op::Add, [a.v, b.v, NONE, NONE])),
            (false, true) => S::pos(self.ins(Op::Sub, [a.v, b.v, NONE, NONE])),
            (true, false) => S::pos(self.ins(Op::Sub, [b.v, a.v, NONE, NONE])),
            // (−a) + (−b) is not −(a + b) for a = +0, b = −0: negate one operand
            (true, true) => {
                let na = self.value(a);
                S::pos(self.ins(Op::Sub, [na, b.v, NONE, NONE]))
            }
        }
    }

    fn sub(&mut self, a: S, b: S) -> S {
        self.add(
            a,
            S {
                v: b.v,
                neg: !b.neg,
            },
        )
    }

    fn mul(&mut self, a: S, b: S) -> S {
        if let Some(n) = self.unit(a) {
            return S {
                v: b.v,
                neg: b.neg != n,
            };
        }
        if let Some(n) = self.unit(b) {
            return S {
                v: a.v,
                neg: a.neg != n,
            };
        }
        S {
            v: self.ins(Op::Mul, [a.v, b.v, NONE, NONE]),
            neg: a.neg != b.neg,
        }
    }

    fn div(&mut self, a: S, b: S) -> S {
        S {
            v: self.ins(Op::Div, [a.v, b.v, NONE, NONE]),
            neg: a.neg != b.neg,
        }
    }

    fn sqrt(&mut self, a: S) -> S {
        let a = self.value(a);
        S::pos(self.ins(Op::Sqrt, [a, NONE, NONE, NONE]))
    }

    fn expr(&mut self, e: &Expr, temps: &[S], var: &mut dyn FnMut(&mut Self, Var) -> S) -> S {
        match e {
            Expr::Input(v) => var(self, *v),
            Expr::Const(c) => self.constant(Expr::const_value(*c)),
            Expr::Temp(k) => temps[*k],
            Expr::Neg(a) => {
                let a = self.expr(a, temps, var);
                S {
                    v: a.v,
                    neg: !a.neg,
                }
            }
            Expr::Add(a, b) => {
                let (a, b) = (self.expr(a, temps, var), self.expr(b, temps, var));
                self.add(a, b)
            }
            Expr::Sub(a, b) => {
                let (a, b) = (self.expr(a, temps, var), self.expr(b, temps, var));
                self.sub(a, b)
            }
            Expr::Mul(a, b) => {
                let (a, b) = (self.expr(a, temps, var), self.expr(b, temps, var));
                self.mul(a, b)
            }
            Expr::Div(a, b) => {
                let (a, b) = (self.expr(a, temps, var), self.expr(b, temps, var));
                self.div(a, b)
            }
            Expr::Sqrt(a) => {
                let a = self.expr(a, temps, var);
                self.sqrt(a)
            }
            // only in the robot dynamics' fused code (`body::emit_fused`), never in a
            // feature's: a product and a sum, as `madd` computes without FMA
            Expr::MulAdd(k, a, b, c) => {
                let (a, b) = (self.expr(a, temps, var), self.expr(b, temps, var));
                let p = self.mul(a, b);
                let c = self.expr(c, temps, var);
                match k {
                    body::Fused::Add => self.add(p, c),
                    body::Fused::SubC => self.sub(p, c),
                    body::Fused::SubAb => self.sub(c, p),
                }
            }
        }
    }
}

/// The lowered code in one of the [`Design`]s, with frame indices of type `I`.
#[derive(Clone, Debug)]
enum Code<I> {
    Match(Vec<Ins<I>>),
    Runs(Runs<I>),
}

/// [`Design::Runs`]: `(opcode, length)` runs and the operand lists by arity, `[d, a, …]`.
#[derive(Clone, Debug)]
struct Runs<I> {
    runs: Vec<(Op, u32)>,
    un: Vec<[I; 2]>,
    bin: Vec<[I; 3]>,
    tern: Vec<[I; 4]>,
    quad: Vec<[I; 5]>,
}

/// The code of a program: `u16` frame indices into a fixed frame of [`FRAME16`]
/// slots (indexing needs no bounds check: every `u16` is in range) when the frame fits,
/// else `u32` indices into the caller's slice (bounds-checked).
#[derive(Clone, Debug)]
enum Coded {
    Narrow(Code<u16>),
    Wide(Code<u32>),
}

/// Frame length of a program whose frame fits `u16` indices (all built-ins: at most a
/// few hundred slots are touched; the rest of the slice is never read or written).
pub const FRAME16: usize = 1 << 16;

/// One instruction of [`Design::Match`].
#[derive(Clone, Copy, Debug)]
enum Ins<I> {
    Add(I, I, I),
    Sub(I, I, I),
    Mul(I, I, I),
    Div(I, I, I),
    Neg(I, I),
    Sqrt(I, I),
    MulAdd(I, I, I, I),
    MulSub(I, I, I, I),
    SubMul(I, I, I, I),
    MulMulAdd(I, I, I, I, I),
    MulMulSub(I, I, I, I, I),
}

/// Counts of a program's instructions and frame, for reports and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Instructions executed per call.
    pub instructions: usize,
    /// Of which fused (`a·b ± c`, `c − a·b`, `a·b ± c·d`).
    pub fused: usize,
    /// Floating-point operations per call (a fused instruction counts each of its operations).
    pub flops: usize,
    /// Dispatches per call: instructions for [`Design::Match`], runs for [`Design::Runs`].
    pub dispatches: usize,
    /// Constants in the table.
    pub constants: usize,
    /// Frame slots used (inputs, constants, temporaries).
    pub frame: usize,
}

/// A compiled register-machine program for one or several generated functions of a
/// feature (see the module docs).
#[derive(Clone, Debug)]
pub struct Program {
    kinds: Vec<FunctionKind>,
    inputs: Vec<Input>,
    /// Frame offset of each input's first element, and its length.
    input_at: Vec<(u32, u32)>,
    /// Frame offset of the constants.
    const_at: u32,
    consts: Vec<f64>,
    frame: u32,
    code: Coded,
    /// Frame offset of the outputs (contiguous, in output order) and their number.
    out_at: u32,
    n_out: u32,
    /// Outputs copied in after the run, `(to, from)`: those that are inputs, constants
    /// or a value already output earlier (the other outputs are written in place).
    copies: Vec<(u32, u32)>,
    /// Output range of each function, in `kinds` order.
    ranges: Vec<Range<usize>>,
    stats: Stats,
}

/// Length of an input array of feature `c` (row-major for matrices).
pub fn input_len(c: &Compiled, i: Input) -> usize {
    let m = &c.analysis.model;
    match i {
        Input::R | Input::K => 9,
        Input::T | Input::C => 3,
        Input::Lambda => m.syms.nl,
        Input::S => m.syms.ns,
        Input::Y | Input::Dy | Input::B => m.rows.len(),
        Input::Theta => c.analysis.derived.theta.len(),
        Input::Image => 3 * m.params.len(),
    }
}

impl Program {
    /// The functions `kinds` of `c` as one program ([`Design::default`]): its inputs are
    /// the union of theirs, in [`Input`]'s declaration order ([`Program::inputs`]),
    /// its outputs theirs one after the other ([`Program::output_range`]).
    ///
    /// # Errors
    /// [`ProgramError::TooLarge`] if the frame would not fit `u32` indices;
    /// [`ProgramError::Missing`] for `from_image` of a feature that is not an image
    /// quantity.
    pub fn new(c: &Compiled, kinds: &[FunctionKind]) -> Result<Program, ProgramError> {
        Program::with_design(c, kinds, Design::default())
    }

    /// [`Program::new`] with the given dispatch design.
    ///
    /// # Errors
    /// As [`Program::new`].
    pub fn with_design(
        c: &Compiled,
        kinds: &[FunctionKind],
        design: Design,
    ) -> Result<Program, ProgramError> {
        Program::with_options(c, kinds, design, false)
    }

    /// [`Program::with_design`]; `wide`: `u32` frame indices into a frame of exactly
    /// the size used, bounds-checked, even when the frame fits the unchecked `u16`
    /// frame of [`FRAME16`] slots (the only form of a program whose frame does not fit;
    /// for tests and for measuring what the unchecked frame gains).
    ///
    /// # Errors
    /// As [`Program::new`].
    pub fn with_options(
        c: &Compiled,
        kinds: &[FunctionKind],
        design: Design,
        wide: bool,
    ) -> Result<Program, ProgramError> {
        let syms = c.analysis.model.syms;
        let funcs: Vec<&crate::compile::Function> = kinds
            .iter()
            .map(|&k| c.get(k).ok_or(ProgramError::Missing(k)))
            .collect::<Result<_, _>>()?;
        let mut inputs: Vec<Input> = funcs
            .iter()
            .flat_map(|f| f.inputs.iter().copied())
            .collect();
        inputs.sort_by_key(|&i| i as u8);
        inputs.dedup();
        let mut input_at = Vec::with_capacity(inputs.len());
        let mut at = 0usize;
        for &i in &inputs {
            let n = input_len(c, i);
            input_at.push((at, n));
            at += n;
        }
        let n_in = at;
        let elem = |i: Input, k: usize| -> Option<u32> {
            let p = inputs.iter().position(|&x| x == i)?;
            let (o, n) = input_at[p];
            (k < n).then(|| (o + k) as u32)
        };
        let mut lo = Lowering::default();
        let mut kinv: Option<[[S; 3]; 3]> = None;
        let mut out_s: Vec<S> = Vec::new();
        let mut ranges = Vec::new();
        for f in funcs {
            let b = body::lower(&f.dag, &f.roots);
            let mut var = |lo: &mut Lowering, v: Var| -> S {
                let (input, k) = match (f.slot(&syms, v), syms.sym(v)) {
                    (Some(slot), _) => slot,
                    (None, Sym::Kinv(i, j)) => {
                        let ki = *kinv.get_or_insert_with(|| {
                            let k = |i: usize| S::pos(V::In(elem(Input::K, i).unwrap_or(0)));
                            inv_k(lo, [k(0), k(1), k(2), k(4), k(5)])
                        });
                        return ki[i][j];
                    }
                    // ξ: never in a generated function (compile checks it); NaN if it were
                    (None, _) => return lo.constant(f64::NAN),
                };
                match elem(input, k) {
                    Some(e) => S::pos(V::In(e)),
                    None => lo.constant(f64::NAN),
                }
            };
            let mut temps = Vec::with_capacity(b.lets.len());
            for e in &b.lets {
                let s = lo.expr(e, &temps, &mut var);
                temps.push(s);
            }
            let start = out_s.len();
            for e in &b.roots {
                let s = lo.expr(e, &temps, &mut var);
                out_s.push(s);
            }
            ranges.push(start..out_s.len());
        }
        let outs: Vec<V> = out_s.into_iter().map(|s| lo.value(s)).collect();
        let Lowering { consts, ins, .. } = lo;
        let (ins, live) = fuse(ins, &outs);
        let order = match design {
            Design::Match => live,
            Design::Runs => schedule_runs(&ins, &live),
            Design::Levels => schedule_levels(&ins, &live),
        };
        // frame: inputs, constants, outputs, temporaries. An output computed by an
        // instruction (the first output of that value) is written in place by it; the
        // others (inputs, constants, repeated values) are copied in after the run.
        let const_at = n_in;
        let out_at = n_in + consts.len();
        let temp_at = out_at + outs.len();
        let mut pinned: FxHashMap<u32, u32> = FxHashMap::default();
        let mut copied: Vec<(usize, V)> = Vec::new();
        for (k, &o) in outs.iter().enumerate() {
            let at = (out_at + k) as u32;
            match o {
                V::Ins(i) if !pinned.contains_key(&i) => {
                    pinned.insert(i, at);
                }
                v => copied.push((k, v)),
            }
        }
        let (slot_of, frame) = allocate(&ins, &order, &outs, temp_at, &pinned);
        if frame > u32::MAX as usize {
            return Err(ProgramError::TooLarge);
        }
        let map = |v: V| -> u32 {
            match v {
                V::In(i) => i,
                V::Const(i) => (const_at + i as usize) as u32,
                V::Ins(i) => slot_of[i as usize],
            }
        };
        let mut stats = Stats {
            instructions: order.len(),
            constants: consts.len(),
            frame,
            ..Stats::default()
        };
        for &i in &order {
            let op = ins[i as usize].0;
            stats.flops += match op {
                Op::MulAdd | Op::MulSub | Op::SubMul => 2,
                Op::MulMulAdd | Op::MulMulSub => 3,
                _ => 1,
            };
            if op.arity() > 2 {
                stats.fused += 1;
            }
        }
        let encoded: Vec<(Op, [u32; 5])> = order
            .iter()
            .map(|&i| {
                let (op, a) = ins[i as usize];
                let [a, b, c, e] = a.map(|v| if v == NONE { 0 } else { map(v) });
                (op, [slot_of[i as usize], a, b, c, e])
            })
            .collect();
        let code = if frame <= FRAME16 && !wide {
            let narrow = encode(&encoded, design, |x| x as u16);
            stats.dispatches = narrow.dispatches();
            Coded::Narrow(narrow)
        } else {
            let wide = encode(&encoded, design, |x| x);
            stats.dispatches = wide.dispatches();
            Coded::Wide(wide)
        };
        let copies = copied
            .iter()
            .map(|&(k, v)| ((out_at + k) as u32, map(v)))
            .collect();
        Ok(Program {
            kinds: kinds.to_vec(),
            input_at: input_at
                .iter()
                .map(|&(o, n)| (o as u32, n as u32))
                .collect(),
            inputs,
            const_at: const_at as u32,
            consts,
            frame: frame as u32,
            code,
            out_at: out_at as u32,
            n_out: outs.len() as u32,
            copies,
            ranges,
            stats,
        })
    }

    /// The functions computed, in output order.
    pub fn kinds(&self) -> &[FunctionKind] {
        &self.kinds
    }
    /// The input slices [`Program::eval`] takes, in order.
    pub fn inputs(&self) -> &[Input] {
        &self.inputs
    }
    /// The length of each input slice, in [`Program::inputs`] order.
    pub fn input_lens(&self) -> impl Iterator<Item = usize> + '_ {
        self.input_at.iter().map(|&(_, n)| n as usize)
    }
    /// Number of outputs (all functions' scalar outputs, row-major, one function after the other).
    pub fn outputs(&self) -> usize {
        self.n_out as usize
    }
    /// Where the outputs of `kind` are in `out`, if the program computes it.
    pub fn output_range(&self, kind: FunctionKind) -> Option<Range<usize>> {
        let i = self.kinds.iter().position(|&k| k == kind)?;
        Some(self.ranges[i].clone())
    }
    /// The least length of [`Program::eval`]'s `regs`.
    pub fn regs_len(&self) -> usize {
        match self.code {
            Coded::Narrow(_) => FRAME16,
            Coded::Wide(_) => self.frame as usize,
        }
    }
    /// A register slice for [`Program::eval`] (allocate once, reuse for every call).
    pub fn regs(&self) -> Vec<f64> {
        vec![0.0; self.regs_len()]
    }
    /// Instruction and frame counts.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Evaluate: `inputs` in [`Program::inputs`] order (each of its
    /// [`Program::input_lens`] length, matrices row-major), `out` of
    /// [`Program::outputs`] length, `regs` at least [`Program::regs_len`] long (its
    /// contents do not matter). Never allocates, never panics.
    ///
    /// # Errors
    /// A [`ProgramError`] naming the first slice of the wrong length; nothing is written
    /// to `out` then.
    pub fn eval(
        &self,
        inputs: &[&[f64]],
        out: &mut [f64],
        regs: &mut [f64],
    ) -> Result<(), ProgramError> {
        self.eval_into(inputs, &mut [out], regs)
    }

    /// [`Program::eval`] with the outputs split over several slices: `outs`, one after
    /// the other, receive the outputs in order (e.g. one slice per function); their
    /// lengths must add up to [`Program::outputs`].
    ///
    /// # Errors
    /// As [`Program::eval`]; [`ProgramError::OutputLen`] (with the total length) if the
    /// lengths do not add up; nothing is written to `outs` then.
    pub fn eval_into(
        &self,
        inputs: &[&[f64]],
        outs: &mut [&mut [f64]],
        regs: &mut [f64],
    ) -> Result<(), ProgramError> {
        let total: usize = outs.iter().map(|o| o.len()).sum();
        if total != self.n_out as usize {
            return Err(ProgramError::OutputLen {
                expected: self.n_out as usize,
                got: total,
            });
        }
        let mut from = self.eval_in(inputs, regs)?;
        for o in outs.iter_mut() {
            let (a, rest) = from.split_at(o.len());
            copy_short(o, a);
            from = rest;
        }
        Ok(())
    }

    /// [`Program::eval`] without the output copy: the outputs, [`Program::outputs`] of
    /// them in order, are returned as the slice of `regs` where the program wrote them
    /// (valid until `regs` is used again).
    ///
    /// # Errors
    /// As [`Program::eval`] (no `out` to check).
    pub fn eval_in<'r>(
        &self,
        inputs: &[&[f64]],
        regs: &'r mut [f64],
    ) -> Result<&'r [f64], ProgramError> {
        if inputs.len() != self.inputs.len() {
            return Err(ProgramError::InputCount {
                expected: self.inputs.len(),
                got: inputs.len(),
            });
        }
        let (need, got) = (self.regs_len(), regs.len());
        let Some(r) = regs.get_mut(..need) else {
            return Err(ProgramError::RegsLen {
                expected: need,
                got,
            });
        };
        for ((x, &(_, n)), &input) in inputs.iter().zip(&self.input_at).zip(&self.inputs) {
            if x.len() != n as usize {
                return Err(ProgramError::InputLen {
                    input,
                    expected: n as usize,
                    got: x.len(),
                });
            }
        }
        for (x, &(o, n)) in inputs.iter().zip(&self.input_at) {
            let (o, n) = (o as usize, n as usize);
            copy_short(&mut r[o..o + n], x);
        }
        let c = self.const_at as usize;
        copy_short(&mut r[c..c + self.consts.len()], &self.consts);
        match &self.code {
            Coded::Narrow(code) => {
                let Ok(r) = <&mut [f64; FRAME16]>::try_from(&mut *r) else {
                    return Err(ProgramError::RegsLen {
                        expected: need,
                        got: need,
                    });
                };
                code.run(r);
                for &(to, from) in &self.copies {
                    r[to as u16 as usize] = r[from as u16 as usize];
                }
            }
            Coded::Wide(code) => {
                code.run(r);
                for &(to, from) in &self.copies {
                    let x = r.get(from as usize).copied().unwrap_or(f64::NAN);
                    if let Some(d) = r.get_mut(to as usize) {
                        *d = x;
                    }
                }
            }
        }
        let o = self.out_at as usize;
        // in the frame by construction
        r.get(o..o + self.n_out as usize)
            .ok_or(ProgramError::RegsLen {
                expected: need,
                got,
            })
    }
}

/// `d.copy_from_slice(s)` (same length) for the short slices of a call (a few to a few
/// hundred numbers): 4-number blocks and a remainder inline, where `copy_from_slice`
/// calls `memmove` (its call and size dispatch were a tenth of a small tick program).
#[inline(always)]
fn copy_short(d: &mut [f64], s: &[f64]) {
    let (mut dc, mut sc) = (d.chunks_exact_mut(4), s.chunks_exact(4));
    for (a, b) in (&mut dc).zip(&mut sc) {
        if let (Ok(a), Ok(b)) = (<&mut [f64; 4]>::try_from(a), <&[f64; 4]>::try_from(b)) {
            *a = *b;
        }
    }
    match (dc.into_remainder(), sc.remainder()) {
        ([a0], [b0]) => *a0 = *b0,
        ([a0, a1], [b0, b1]) => (*a0, *a1) = (*b0, *b1),
        ([a0, a1, a2], [b0, b1, b2]) => (*a0, *a1, *a2) = (*b0, *b1, *b2),
        _ => {}
    }
}

/// `inv_k` of the generated module, as the same operations: `k` = K[0][0], K[0][1],
/// K[0][2], K[1][1], K[1][2].
fn inv_k(lo: &mut Lowering, k: [S; 5]) -> [[S; 3]; 3] {
    let [k00, k01, k02, k11, k12] = k;
    let one = lo.constant(1.0);
    let zero = lo.constant(0.0);
    // let a = 1.0 / k[0][0]; let d = 1.0 / k[1][1]; let b = -k[0][1] * a * d;
    let a = lo.div(one, k00);
    let d = lo.div(one, k11);
    let nk01 = S {
        v: k01.v,
        neg: !k01.neg,
    };
    let b = lo.mul(nk01, a);
    let b = lo.mul(b, d);
    // -(k[0][2] * a + k[1][2] * b)
    let p = lo.mul(k02, a);
    let q = lo.mul(k12, b);
    let s = lo.add(p, q);
    let e02 = S {
        v: s.v,
        neg: !s.neg,
    };
    // -k[1][2] * d
    let nk12 = S {
        v: k12.v,
        neg: !k12.neg,
    };
    let e12 = lo.mul(nk12, d);
    [[a, b, e02], [zero, d, e12], [zero, zero, one]]
}

/// Dead-code elimination and fusion of single-use products into the sums that use
/// them. Returns the rewritten list and the live instructions in order.
fn fuse(mut ins: Vec<(Op, [V; 4])>, outs: &[V]) -> (Vec<(Op, [V; 4])>, Vec<u32>) {
    let n = ins.len();
    let mut uses = vec![0u32; n];
    let mut live = vec![false; n];
    for &o in outs {
        if let V::Ins(i) = o {
            uses[i as usize] += 1;
            live[i as usize] = true;
        }
    }
    for i in (0..n).rev() {
        if !live[i] {
            continue;
        }
        let (op, a) = ins[i];
        for &v in &a[..op.arity()] {
            if let V::Ins(j) = v {
                uses[j as usize] += 1;
                live[j as usize] = true;
            }
        }
    }
    let single_mul = |ins: &[(Op, [V; 4])], uses: &[u32], v: V| -> Option<[V; 2]> {
        match v {
            V::Ins(j) if uses[j as usize] == 1 && ins[j as usize].0 == Op::Mul => {
                let a = ins[j as usize].1;
                Some([a[0], a[1]])
            }
            _ => None,
        }
    };
    for i in 0..n {
        if !live[i] {
            continue;
        }
        let (op, [x, y, ..]) = ins[i];
        if !matches!(op, Op::Add | Op::Sub) {
            continue;
        }
        let mx = single_mul(&ins, &uses, x);
        let my = single_mul(&ins, &uses, y);
        let kill = |live: &mut Vec<bool>, v: V| {
            if let V::Ins(j) = v {
                live[j as usize] = false;
            }
        };
        let new = match (op, mx, my) {
            (Op::Add, Some([a, b]), Some([c, e])) => {
                kill(&mut live, x);
                kill(&mut live, y);
                (Op::MulMulAdd, [a, b, c, e])
            }
            (Op::Sub, Some([a, b]), Some([c, e])) => {
                kill(&mut live, x);
                kill(&mut live, y);
                (Op::MulMulSub, [a, b, c, e])
            }
            (Op::Add, Some([a, b]), None) => {
                kill(&mut live, x);
                (Op::MulAdd, [a, b, y, NONE])
            }
            (Op::Add, None, Some([a, b])) => {
                kill(&mut live, y);
                (Op::MulAdd, [a, b, x, NONE])
            }
            (Op::Sub, Some([a, b]), None) => {
                kill(&mut live, x);
                (Op::MulSub, [a, b, y, NONE])
            }
            (Op::Sub, None, Some([a, b])) => {
                kill(&mut live, y);
                (Op::SubMul, [a, b, x, NONE])
            }
            _ => continue,
        };
        ins[i] = new;
    }
    let order = (0..n as u32).filter(|&i| live[i as usize]).collect();
    (ins, order)
}

fn operands(ins: &[(Op, [V; 4])], i: u32) -> impl Iterator<Item = u32> + '_ {
    let (op, a) = &ins[i as usize];
    a[..op.arity()].iter().filter_map(|v| match v {
        V::Ins(j) => Some(*j),
        _ => None,
    })
}

/// A list schedule of `live` (a topological order) that keeps emitting instructions of
/// the current opcode while any is ready, then switches to the opcode with the most
/// ready instructions; among the ready ones of an opcode, the earliest in `live` first.
fn schedule_runs(ins: &[(Op, [V; 4])], live: &[u32]) -> Vec<u32> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = ins.len();
    let mut pending = vec![0u32; n];
    let mut users: Vec<Vec<u32>> = vec![Vec::new(); n];
    for &i in live {
        for j in operands(ins, i) {
            pending[i as usize] += 1;
            users[j as usize].push(i);
        }
    }
    let mut ready: Vec<BinaryHeap<Reverse<(u32, u32)>>> = vec![BinaryHeap::new(); Op::ALL.len()];
    for &i in live {
        if pending[i as usize] == 0 {
            ready[ins[i as usize].0 as usize].push(Reverse((0, i)));
        }
    }
    let mut order = Vec::with_capacity(live.len());
    let mut cur = 0usize;
    while order.len() < live.len() {
        if ready[cur].is_empty() {
            cur = (0..ready.len())
                .max_by_key(|&k| (ready[k].len(), Reverse(k)))
                .unwrap_or(0);
            if ready[cur].is_empty() {
                break; // unreachable for a DAG
            }
        }
        let Some(Reverse((_, i))) = ready[cur].pop() else {
            break;
        };
        order.push(i);
        for &u in &users[i as usize] {
            pending[u as usize] -= 1;
            if pending[u as usize] == 0 {
                let at = order.len() as u32;
                ready[ins[u as usize].0 as usize].push(Reverse((at, u)));
            }
        }
    }
    order
}

/// `live` ordered by (depth, opcode, position): a topological order in which the runs of
/// one opcode are independent instructions.
fn schedule_levels(ins: &[(Op, [V; 4])], live: &[u32]) -> Vec<u32> {
    let mut depth = vec![0u32; ins.len()];
    for &i in live {
        depth[i as usize] = 1 + operands(ins, i)
            .map(|j| depth[j as usize])
            .max()
            .unwrap_or(0);
    }
    let mut order = live.to_vec();
    order.sort_by_key(|&i| (depth[i as usize], ins[i as usize].0, i));
    order
}

/// Registers for the instructions in `order`: a temporary's register is free again
/// after its last use (outputs stay to the end); an instruction in `pinned` (the first
/// of an output's value) gets that slot of the output area. Returns each instruction's
/// frame slot and the frame size.
fn allocate(
    ins: &[(Op, [V; 4])],
    order: &[u32],
    outs: &[V],
    temp_at: usize,
    pinned: &FxHashMap<u32, u32>,
) -> (Vec<u32>, usize) {
    let n = ins.len();
    let mut last = vec![usize::MAX; n];
    for (t, &i) in order.iter().enumerate() {
        for j in operands(ins, i) {
            last[j as usize] = t;
        }
    }
    for &o in outs {
        if let V::Ins(i) = o {
            last[i as usize] = usize::MAX - 1; // never freed
        }
    }
    let mut slot = vec![u32::MAX; n];
    let mut free: Vec<u32> = Vec::new();
    let mut next = temp_at;
    for (t, &i) in order.iter().enumerate() {
        // operands read before the destination is written: their registers may be reused
        let (op, a) = ins[i as usize];
        for (k, v) in a[..op.arity()].iter().enumerate() {
            if let V::Ins(j) = *v {
                let dup = a[..k].contains(v);
                if last[j as usize] == t && !dup {
                    free.push(slot[j as usize]);
                }
            }
        }
        if let Some(&at) = pinned.get(&i) {
            slot[i as usize] = at; // an output, never freed
            continue;
        }
        slot[i as usize] = match free.pop() {
            Some(s) => s,
            None => {
                next += 1;
                (next - 1).min(u32::MAX as usize) as u32
            }
        };
        if last[i as usize] == usize::MAX {
            // dead result (cannot happen after DCE): free at once
            free.push(slot[i as usize]);
        }
    }
    (slot, next)
}

/// The code of `encoded` (`(op, [d, a, b, c, e])` in order) in `design`, indices mapped by `ix`.
fn encode<I: Copy>(encoded: &[(Op, [u32; 5])], design: Design, ix: impl Fn(u32) -> I) -> Code<I> {
    match design {
        Design::Match => Code::Match(
            encoded
                .iter()
                .map(|&(op, x)| {
                    let [d, a, b, c, e] = x.map(&ix);
                    match op {
                        Op::Add => Ins::Add(d, a, b),
                        Op::Sub => Ins::Sub(d, a, b),
                        Op::Mul => Ins::Mul(d, a, b),
                        Op::Div => Ins::Div(d, a, b),
                        Op::Neg => Ins::Neg(d, a),
                        Op::Sqrt => Ins::Sqrt(d, a),
                        Op::MulAdd => Ins::MulAdd(d, a, b, c),
                        Op::MulSub => Ins::MulSub(d, a, b, c),
                        Op::SubMul => Ins::SubMul(d, a, b, c),
                        Op::MulMulAdd => Ins::MulMulAdd(d, a, b, c, e),
                        Op::MulMulSub => Ins::MulMulSub(d, a, b, c, e),
                    }
                })
                .collect(),
        ),
        Design::Runs | Design::Levels => {
            let mut r = Runs {
                runs: Vec::new(),
                un: Vec::new(),
                bin: Vec::new(),
                tern: Vec::new(),
                quad: Vec::new(),
            };
            for &(op, x) in encoded {
                let [d, a, b, c, e] = x.map(&ix);
                match op.arity() {
                    1 => r.un.push([d, a]),
                    2 => r.bin.push([d, a, b]),
                    3 => r.tern.push([d, a, b, c]),
                    _ => r.quad.push([d, a, b, c, e]),
                }
                match r.runs.last_mut() {
                    Some((o, n)) if *o == op => *n += 1,
                    _ => r.runs.push((op, 1)),
                }
            }
            Code::Runs(r)
        }
    }
}

/// A frame index type.
trait Ix: Copy {
    fn ix(self) -> usize;
}

impl Ix for u16 {
    #[inline(always)]
    fn ix(self) -> usize {
        self as usize
    }
}

impl Ix for u32 {
    #[inline(always)]
    fn ix(self) -> usize {
        self as usize
    }
}

impl<I: Ix> Code<I> {
    fn dispatches(&self) -> usize {
        match self {
            Code::Match(c) => c.len(),
            Code::Runs(r) => r.runs.len(),
        }
    }

    /// Run on frame `r` (all indices are in range by construction: for `u16` indices and
    /// a [`FRAME16`] array the compiler knows it and checks nothing).
    #[inline]
    fn run<R: IndexMut<usize, Output = f64> + ?Sized>(&self, r: &mut R) {
        match self {
            Code::Match(c) => run_match(c, r),
            Code::Runs(c) => run_runs(c, r),
        }
    }
}

#[inline(always)]
fn run_match<I: Ix, R: IndexMut<usize, Output = f64> + ?Sized>(code: &[Ins<I>], r: &mut R) {
    for &ins in code {
        match ins {
            Ins::Add(d, a, b) => r[d.ix()] = r[a.ix()] + r[b.ix()],
            Ins::Sub(d, a, b) => r[d.ix()] = r[a.ix()] - r[b.ix()],
            Ins::Mul(d, a, b) => r[d.ix()] = r[a.ix()] * r[b.ix()],
            Ins::Div(d, a, b) => r[d.ix()] = r[a.ix()] / r[b.ix()],
            Ins::Neg(d, a) => r[d.ix()] = -r[a.ix()],
            Ins::Sqrt(d, a) => r[d.ix()] = r[a.ix()].sqrt(),
            Ins::MulAdd(d, a, b, c) => r[d.ix()] = r[a.ix()] * r[b.ix()] + r[c.ix()],
            Ins::MulSub(d, a, b, c) => r[d.ix()] = r[a.ix()] * r[b.ix()] - r[c.ix()],
            Ins::SubMul(d, a, b, c) => r[d.ix()] = r[c.ix()] - r[a.ix()] * r[b.ix()],
            Ins::MulMulAdd(d, a, b, c, e) => {
                r[d.ix()] = r[a.ix()] * r[b.ix()] + r[c.ix()] * r[e.ix()]
            }
            Ins::MulMulSub(d, a, b, c, e) => {
                r[d.ix()] = r[a.ix()] * r[b.ix()] - r[c.ix()] * r[e.ix()]
            }
        }
    }
}

/// The loops of [`run_runs`], one function per opcode (kept out of line: inlined into
/// one function, the eleven loops' state did not fit the registers and the frame
/// pointer was reloaded from the stack at every instruction; measured on the controller
/// tick, docs/program.md).
#[inline(never)]
fn loop1<I: Ix, R: IndexMut<usize, Output = f64> + ?Sized>(
    ops: &[[I; 2]],
    r: &mut R,
    f: impl Fn(f64) -> f64,
) {
    for &[d, a] in ops {
        r[d.ix()] = f(r[a.ix()]);
    }
}

#[inline(never)]
fn loop2<I: Ix, R: IndexMut<usize, Output = f64> + ?Sized>(
    ops: &[[I; 3]],
    r: &mut R,
    f: impl Fn(f64, f64) -> f64,
) {
    for &[d, a, b] in ops {
        r[d.ix()] = f(r[a.ix()], r[b.ix()]);
    }
}

#[inline(never)]
fn loop3<I: Ix, R: IndexMut<usize, Output = f64> + ?Sized>(
    ops: &[[I; 4]],
    r: &mut R,
    f: impl Fn(f64, f64, f64) -> f64,
) {
    for &[d, a, b, c] in ops {
        r[d.ix()] = f(r[a.ix()], r[b.ix()], r[c.ix()]);
    }
}

#[inline(never)]
fn loop4<I: Ix, R: IndexMut<usize, Output = f64> + ?Sized>(
    ops: &[[I; 5]],
    r: &mut R,
    f: impl Fn(f64, f64, f64, f64) -> f64,
) {
    for &[d, a, b, c, e] in ops {
        r[d.ix()] = f(r[a.ix()], r[b.ix()], r[c.ix()], r[e.ix()]);
    }
}

#[inline(always)]
fn run_runs<I: Ix, R: IndexMut<usize, Output = f64> + ?Sized>(code: &Runs<I>, r: &mut R) {
    let Runs {
        runs,
        un,
        bin,
        tern,
        quad,
    } = code;
    let (mut i1, mut i2, mut i3, mut i4) = (0usize, 0usize, 0usize, 0usize);
    macro_rules! run {
        ($looper:ident, $arr:ident, $i:ident, $n:expr, $f:expr) => {{
            let end = $i + $n as usize;
            $looper($arr.get($i..end).unwrap_or(&[]), r, $f);
            $i = end;
        }};
    }
    // The same operations in the same order as the generated Rust (bit-identical).
    for &(op, n) in runs {
        match op {
            Op::Add => run!(loop2, bin, i2, n, |a, b| a + b),
            Op::Sub => run!(loop2, bin, i2, n, |a, b| a - b),
            Op::Mul => run!(loop2, bin, i2, n, |a, b| a * b),
            Op::Div => run!(loop2, bin, i2, n, |a, b| a / b),
            Op::Neg => run!(loop1, un, i1, n, |a: f64| -a),
            Op::Sqrt => run!(loop1, un, i1, n, f64::sqrt),
            Op::MulAdd => run!(loop3, tern, i3, n, |a, b, c| a * b + c),
            Op::MulSub => run!(loop3, tern, i3, n, |a, b, c| a * b - c),
            Op::SubMul => run!(loop3, tern, i3, n, |a, b, c| c - a * b),
            Op::MulMulAdd => run!(loop4, quad, i4, n, |a, b, c, e| a * b + c * e),
            Op::MulMulSub => run!(loop4, quad, i4, n, |a, b, c, e| a * b - c * e),
        }
    }
}
