//! The tracing scalar: every arithmetic operation on an [`X`] is recorded on a
//! thread-local [`Tape`] instead of being computed, with constant folding and
//! hash-consing.
//!
//! * **Constant folding**: `x·0 = 0`, `x·1 = x`, `x·(−1) = −x`, `x ± 0 = x`,
//!   `0 − x = −x`, `x − x = 0`, `−(−x) = x`, and any operation on two constants is
//!   computed at generation time (in `f64`, as the generic code would at run time).
//!   `x·0 = 0` assumes finite inputs (the generated functions are only specified
//!   for finite states).
//! * **Sign normalization**: negations are pulled out of products and sums
//!   (`(−a)·b = −(a·b)`, `a + (−b) = a − b`, `−(a − b) = b − a`) and constants in
//!   products are kept positive, so `0.425·s` and `−0.425·s` share one product.
//! * **Pythagoras**: `r c² + r s² = r` and `k₁ c² + k₂ s² = k₁ + (k₂ − k₁) s²` for the
//!   sine and cosine of one joint angle (an inertia symmetric about a joint axis
//!   turns with it).
//! * **Numeric value numbering**: a new operation whose values at a few fixed random
//!   inputs vanish, or equal ± those of an earlier node, is 0 or that node (see
//!   [`Tape`]); this finds the identities the structural rules miss.
//! * **Hash-consing**: an operation already on the tape (same operator, same
//!   operands, commutative operands in id order) is not recorded twice, so shared
//!   subexpressions are computed once.
//!
//! Node ids are dense in recording order and operands always precede their users,
//! so the tape is an evaluation order and the output is deterministic.

use std::cell::RefCell;
use std::collections::HashMap;

/// An input of a generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Leaf {
    /// `q[i]` (rad or m).
    Q(usize),
    /// `qd[i]` (rad/s or m/s).
    Qd(usize),
    /// `tau[i]` (N·m or N).
    Tau(usize),
    /// `sin(q[i])`.
    Sin(usize),
    /// `cos(q[i])`.
    Cos(usize),
    /// `armature[i]`: the reflected rotor inertia of joint i (kg·m² or kg), added to
    /// `H[i][i]`.
    Armature(usize),
}

/// One recorded operation; operands are ids of earlier nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Op {
    /// An input.
    Input(Leaf),
    /// A constant, by its bits (`-0.0` is stored as `0.0`).
    Const(u64),
    /// `a + b`.
    Add(u32, u32),
    /// `a − b`.
    Sub(u32, u32),
    /// `a · b`.
    Mul(u32, u32),
    /// `a / b`.
    Div(u32, u32),
    /// `−a`.
    Neg(u32),
}

/// Number of sample points of the numeric value numbering ([`Tape`]).
const POINTS: usize = 4;

/// Relative tolerance of the numeric value numbering, against each node's magnitude
/// bound (a few hundred roundings of the largest intermediate term).
const VALUE_TOL: f64 = 1e-13;

impl Op {
    /// The value of this operation, with `leaf(l)` the value of input `l` and
    /// `operand(id)` that of an earlier node.
    fn apply(self, leaf: &dyn Fn(Leaf) -> f64, operand: impl Fn(u32) -> f64) -> f64 {
        match self {
            Op::Input(l) => leaf(l),
            Op::Const(b) => f64::from_bits(b),
            Op::Add(a, b) => operand(a) + operand(b),
            Op::Sub(a, b) => operand(a) - operand(b),
            Op::Mul(a, b) => operand(a) * operand(b),
            Op::Div(a, b) => operand(a) / operand(b),
            Op::Neg(a) => -operand(a),
        }
    }
}

/// The recorded operations of one traced function.
///
/// Besides hash-consing by structure, every node is evaluated at `POINTS` (4)
/// fixed pseudo-random inputs (joint angles with their sines and cosines,
/// velocities, torques, armatures), with a bound of the magnitude of its terms. A
/// new operation whose values vanish at every point relative to that bound is the
/// constant 0, one whose values are those of an earlier node (to `VALUE_TOL`, 1e-13,
/// of the bound) is that node: identities the structural rules miss
/// (`s·(c·k) = c·(s·k)`, an inertia that turns with its joint) are found as in
/// polynomial identity testing, and their consequences fold. The generated functions are checked numerically against the
/// generic algorithm and Pinocchio's data all the same.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    ops: Vec<Op>,
    index: HashMap<Op, u32>,
    /// Values at the sample points, and magnitude bounds, per node.
    vals: Vec<([f64; POINTS], [f64; POINTS])>,
    /// Nodes by their value at the first point (key: ordered bits).
    by_value: std::collections::BTreeMap<i64, Vec<u32>>,
}

/// Deterministic value in [0, 1) for `(leaf, point)`.
fn unit(tag: u64, i: usize, k: usize) -> f64 {
    let mut z = tag
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add((i as u64) << 8 | k as u64)
        .wrapping_add(0x2545_f491_4f6c_dd1d);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// The value of input `l` at sample point `k`.
fn leaf_value(l: Leaf, k: usize) -> f64 {
    let angle = |i| std::f64::consts::PI * (2.0 * unit(1, i, k) - 1.0);
    match l {
        Leaf::Q(i) => angle(i),
        Leaf::Sin(i) => angle(i).sin(),
        Leaf::Cos(i) => angle(i).cos(),
        Leaf::Qd(i) => 3.0 * (2.0 * unit(2, i, k) - 1.0),
        Leaf::Tau(i) => 30.0 * (2.0 * unit(3, i, k) - 1.0),
        Leaf::Armature(i) => 0.2 + unit(4, i, k),
    }
}

/// Order-preserving integer key of an `f64`.
fn key(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    if b < 0 {
        b ^ i64::MAX
    } else {
        b
    }
}

impl Tape {
    /// All operations in evaluation order.
    pub fn ops(&self) -> &[Op] {
        &self.ops
    }

    /// The constant value of node `id`, if it is a constant.
    pub fn constant(&self, id: u32) -> Option<f64> {
        match self.ops[id as usize] {
            Op::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    /// Evaluates the nodes `roots` with `leaf(l)` the value of input `l` (for tests
    /// and the numeric self-check of the generator).
    pub fn eval(&self, roots: &[X], leaf: &dyn Fn(Leaf) -> f64) -> Vec<f64> {
        let mut v: Vec<f64> = Vec::with_capacity(self.ops.len());
        for op in &self.ops {
            let x = op.apply(leaf, |i| v[i as usize]);
            v.push(x);
        }
        roots.iter().map(|r| v[r.0 as usize]).collect()
    }

    fn push(&mut self, op: Op) -> X {
        if let Some(&id) = self.index.get(&op) {
            return X(id);
        }
        let (v, m) = self.values_of(op);
        if matches!(op, Op::Add(..) | Op::Sub(..) | Op::Mul(..) | Op::Div(..)) {
            if (0..POINTS).all(|k| v[k].abs() <= VALUE_TOL * m[k]) {
                return self.konst(0.0);
            }
            if let Some(id) = self.same_value(&v, &m) {
                return X(id);
            }
            if let Some(id) = self.same_value(&v.map(|x| -x), &m) {
                return match self.ops[id as usize] {
                    Op::Neg(x) => X(x),
                    _ => self.push(Op::Neg(id)),
                };
            }
        }
        let id = u32::try_from(self.ops.len()).expect("fewer than 2^32 operations");
        self.ops.push(op);
        self.index.insert(op, id);
        self.vals.push((v, m));
        self.by_value.entry(key(v[0])).or_default().push(id);
        X(id)
    }

    /// Values and magnitude bounds of `op` at the sample points.
    fn values_of(&self, op: Op) -> ([f64; POINTS], [f64; POINTS]) {
        let (val, mag) = (
            |i: u32| self.vals[i as usize].0,
            |i: u32| self.vals[i as usize].1,
        );
        let mut v = [0.0; POINTS];
        let mut m = [0.0; POINTS];
        for k in 0..POINTS {
            v[k] = op.apply(&|l| leaf_value(l, k), |i| val(i)[k]);
            // a bound of the magnitude of the terms summed on the way to this node
            m[k] = match op {
                Op::Input(_) | Op::Const(_) => v[k].abs(),
                Op::Add(a, b) | Op::Sub(a, b) => mag(a)[k] + mag(b)[k],
                Op::Mul(a, b) => mag(a)[k] * mag(b)[k],
                Op::Div(a, b) => (mag(a)[k] / val(b)[k].abs()).max(v[k].abs()),
                Op::Neg(a) => mag(a)[k],
            };
        }
        (v, m)
    }

    /// An earlier node with the values `v` (bounds `m`) at every sample point.
    fn same_value(&self, v: &[f64; POINTS], m: &[f64; POINTS]) -> Option<u32> {
        let tol0 = VALUE_TOL * m[0];
        let range = key(v[0] - tol0)..=key(v[0] + tol0);
        for ids in self.by_value.range(range).map(|(_, ids)| ids) {
            for &id in ids {
                let (w, n) = &self.vals[id as usize];
                if (0..POINTS).all(|k| (v[k] - w[k]).abs() <= VALUE_TOL * m[k].max(n[k])) {
                    return Some(id);
                }
            }
        }
        None
    }

    fn konst(&mut self, c: f64) -> X {
        let c = if c == 0.0 { 0.0 } else { c };
        self.push(Op::Const(c.to_bits()))
    }

    fn op(&self, x: X) -> Op {
        self.ops[x.0 as usize]
    }

    fn neg(&mut self, a: X) -> X {
        match self.op(a) {
            Op::Const(b) => self.konst(-f64::from_bits(b)),
            Op::Neg(x) => X(x),
            Op::Sub(x, y) => self.push(Op::Sub(y, x)),
            _ => self.push(Op::Neg(a.0)),
        }
    }

    /// `x` as `c + (±y)`: the constant part of a sum or difference with one constant
    /// operand (so that constants collect: `(x + c1) + c2 = x + (c1 + c2)`).
    fn affine(&self, x: X) -> (f64, Option<(bool, X)>) {
        let k = |i: u32| match self.ops[i as usize] {
            Op::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        };
        match self.op(x) {
            Op::Const(b) => (f64::from_bits(b), None),
            Op::Add(p, q) => match (k(p), k(q)) {
                (Some(c), None) => (c, Some((false, X(q)))),
                (None, Some(c)) => (c, Some((false, X(p)))),
                _ => (0.0, Some((false, x))),
            },
            Op::Sub(p, q) => match (k(p), k(q)) {
                (Some(c), None) => (c, Some((true, X(q)))),
                (None, Some(c)) => (-c, Some((false, X(p)))),
                _ => (0.0, Some((false, x))),
            },
            _ => (0.0, Some((false, x))),
        }
    }

    /// `c + (±a) ± (±b)` (`minus`: subtract the second).
    fn affine_sum(&mut self, c: f64, a: Option<(bool, X)>, b: Option<(bool, X)>, minus: bool) -> X {
        let b = b.map(|(n, x)| (n != minus, x));
        let rest = match (a, b) {
            (None, None) => None,
            (Some((n, x)), None) | (None, Some((n, x))) => Some((n, x)),
            (Some((false, x)), Some((false, y))) => Some((false, self.add_raw(x, y))),
            (Some((false, x)), Some((true, y))) => Some((false, self.sub_raw(x, y))),
            (Some((true, x)), Some((false, y))) => Some((false, self.sub_raw(y, x))),
            (Some((true, x)), Some((true, y))) => Some((true, self.add_raw(x, y))),
        };
        match rest {
            None => self.konst(c),
            Some((n, x)) if c == 0.0 => {
                if n {
                    self.neg(x)
                } else {
                    x
                }
            }
            Some((n, x)) => {
                let k = self.konst(c);
                if n {
                    self.sub_raw(k, x)
                } else {
                    self.add_raw(k, x)
                }
            }
        }
    }

    fn add(&mut self, a: X, b: X) -> X {
        let ((ca, ra), (cb, rb)) = (self.affine(a), self.affine(b));
        if ca == 0.0 && cb == 0.0 {
            return self.add_raw(a, b);
        }
        self.affine_sum(ca + cb, ra, rb, false)
    }

    fn sub(&mut self, a: X, b: X) -> X {
        let ((ca, ra), (cb, rb)) = (self.affine(a), self.affine(b));
        if ca == 0.0 && cb == 0.0 {
            return self.sub_raw(a, b);
        }
        self.affine_sum(ca - cb, ra, rb, true)
    }

    /// `x / f` when `x` is the product `f · y` (either operand order).
    fn factor_out(&self, x: X, f: X) -> Option<X> {
        match self.op(x) {
            Op::Mul(p, q) if p == f.0 => Some(X(q)),
            Op::Mul(p, q) if q == f.0 => Some(X(p)),
            _ => None,
        }
    }

    /// `x / f²` when `x` is `f · (f · r)`, `(f · f) · r` or `f · f` (then `r = 1`).
    fn factor_out_square(&mut self, x: X, f: X) -> Option<X> {
        if let Some(y) = self.factor_out(x, f) {
            if y == f {
                return Some(self.konst(1.0));
            }
            if let Some(r) = self.factor_out(y, f) {
                return Some(r);
            }
        }
        if let Op::Mul(p, q) = self.op(x) {
            let ff = self.index.get(&Op::Mul(f.0, f.0)).copied();
            if Some(p) == ff {
                return Some(X(q));
            }
            if Some(q) == ff {
                return Some(X(p));
            }
        }
        None
    }

    /// `r c² + r s² = r` and `k₁ c² + k₂ s² = k₁ + (k₂ − k₁) s²` (constants k) for the
    /// sine and cosine of one joint angle, in either order.
    fn pythagoras(&mut self, a: X, b: X) -> Option<X> {
        for (x, y) in [(a, b), (b, a)] {
            let Op::Mul(p, q) = self.op(x) else { continue };
            for f in [p, q] {
                let Op::Input(Leaf::Cos(i)) = self.ops[f as usize] else {
                    continue;
                };
                let Some(&sin) = self.index.get(&Op::Input(Leaf::Sin(i))) else {
                    continue;
                };
                let (c, s) = (X(f), X(sin));
                let (Some(r1), Some(r2)) =
                    (self.factor_out_square(x, c), self.factor_out_square(y, s))
                else {
                    continue;
                };
                if r1 == r2 {
                    return Some(r1);
                }
                if let (Op::Const(k1), Op::Const(k2)) = (self.op(r1), self.op(r2)) {
                    let (k1, k2) = (f64::from_bits(k1), f64::from_bits(k2));
                    let ss = self.mul(s, s);
                    let t = self.scale(k2 - k1, ss);
                    let k = self.konst(k1);
                    return Some(self.add_raw(k, t));
                }
            }
        }
        None
    }

    fn add_raw(&mut self, a: X, b: X) -> X {
        if let Some(x) = self.pythagoras(a, b) {
            return x;
        }
        match (self.op(a), self.op(b)) {
            (Op::Const(x), Op::Const(y)) => self.konst(f64::from_bits(x) + f64::from_bits(y)),
            (Op::Const(x), _) if f64::from_bits(x) == 0.0 => b,
            (_, Op::Const(y)) if f64::from_bits(y) == 0.0 => a,
            (Op::Neg(x), Op::Neg(y)) => {
                let s = self.add_raw(X(x), X(y));
                self.neg(s)
            }
            (_, Op::Neg(y)) => self.sub_raw(a, X(y)),
            (Op::Neg(x), _) => self.sub_raw(b, X(x)),
            _ if a == b => self.scale(2.0, a),
            _ => {
                let (p, q) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                self.push(Op::Add(p.0, q.0))
            }
        }
    }

    fn sub_raw(&mut self, a: X, b: X) -> X {
        if a == b {
            return self.konst(0.0);
        }
        match (self.op(a), self.op(b)) {
            (Op::Const(x), Op::Const(y)) => self.konst(f64::from_bits(x) - f64::from_bits(y)),
            (_, Op::Const(y)) if f64::from_bits(y) == 0.0 => a,
            (Op::Const(x), _) if f64::from_bits(x) == 0.0 => self.neg(b),
            (_, Op::Neg(y)) => self.add_raw(a, X(y)),
            (Op::Neg(x), _) => {
                let s = self.add_raw(X(x), b);
                self.neg(s)
            }
            _ => self.push(Op::Sub(a.0, b.0)),
        }
    }

    fn mul(&mut self, a: X, b: X) -> X {
        match (self.op(a), self.op(b)) {
            (Op::Const(x), Op::Const(y)) => self.konst(f64::from_bits(x) * f64::from_bits(y)),
            (Op::Const(x), _) => self.scale(f64::from_bits(x), b),
            (_, Op::Const(y)) => self.scale(f64::from_bits(y), a),
            (Op::Neg(x), Op::Neg(y)) => self.mul(X(x), X(y)),
            (Op::Neg(x), _) => {
                let p = self.mul(X(x), b);
                self.neg(p)
            }
            (_, Op::Neg(y)) => {
                let p = self.mul(a, X(y));
                self.neg(p)
            }
            _ => {
                let (p, q) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                self.push(Op::Mul(p.0, q.0))
            }
        }
    }

    /// `c · x` for a constant `c`.
    fn scale(&mut self, c: f64, x: X) -> X {
        if let Op::Const(b) = self.op(x) {
            return self.konst(c * f64::from_bits(b));
        }
        if c == 0.0 {
            return self.konst(0.0);
        }
        if c == 1.0 {
            return x;
        }
        if c == -1.0 {
            return self.neg(x);
        }
        if c < 0.0 {
            let p = self.scale(-c, x);
            return self.neg(p);
        }
        if let Op::Neg(y) = self.op(x) {
            let p = self.scale(c, X(y));
            return self.neg(p);
        }
        // c · (k · y) = (c k) · y for a constant k.
        if let Op::Mul(p, q) = self.op(x) {
            for (k, y) in [(p, q), (q, p)] {
                if let Op::Const(b) = self.ops[k as usize] {
                    return self.scale(c * f64::from_bits(b), X(y));
                }
            }
        }
        let k = self.konst(c);
        let (p, q) = if k.0 <= x.0 { (k, x) } else { (x, k) };
        self.push(Op::Mul(p.0, q.0))
    }

    fn div(&mut self, a: X, b: X) -> X {
        match (self.op(a), self.op(b)) {
            (Op::Const(x), Op::Const(y)) => self.konst(f64::from_bits(x) / f64::from_bits(y)),
            (_, Op::Const(y)) if f64::from_bits(y) == 1.0 => a,
            (Op::Const(x), _) if f64::from_bits(x) == 0.0 => a,
            _ => self.push(Op::Div(a.0, b.0)),
        }
    }
}

thread_local! {
    static TAPE: RefCell<Option<Tape>> = const { RefCell::new(None) };
}

fn with<R>(f: impl FnOnce(&mut Tape) -> R) -> R {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        let tape = t
            .as_mut()
            .expect("traced arithmetic outside robot::trace::record");
        f(tape)
    })
}

/// Runs `f` with a fresh tape on this thread and returns the tape and `f`'s outputs.
/// Not reentrant (a nested `record` panics; the generator never nests).
pub fn record<R>(f: impl FnOnce() -> R) -> (Tape, R) {
    TAPE.with(|t| {
        let prev = t.borrow_mut().replace(Tape::default());
        assert!(prev.is_none(), "nested robot::trace::record");
    });
    // Restore the empty state even if `f` panics.
    struct Reset;
    impl Drop for Reset {
        fn drop(&mut self) {
            TAPE.with(|t| t.borrow_mut().take());
        }
    }
    let guard = Reset;
    let out = f();
    let tape = TAPE.with(|t| t.borrow_mut().take()).unwrap_or_default();
    drop(guard);
    (tape, out)
}

/// A traced scalar: a node id on the current tape (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct X(pub u32);

impl X {
    /// A constant.
    pub fn c(v: f64) -> X {
        with(|t| t.konst(v))
    }
    /// An input.
    pub fn leaf(l: Leaf) -> X {
        with(|t| t.push(Op::Input(l)))
    }
    /// Zero.
    pub fn zero() -> X {
        X::c(0.0)
    }
}

impl std::ops::Add for X {
    type Output = X;
    fn add(self, o: X) -> X {
        with(|t| t.add(self, o))
    }
}

impl std::ops::Sub for X {
    type Output = X;
    fn sub(self, o: X) -> X {
        with(|t| t.sub(self, o))
    }
}

impl std::ops::Mul for X {
    type Output = X;
    fn mul(self, o: X) -> X {
        with(|t| t.mul(self, o))
    }
}

impl std::ops::Div for X {
    type Output = X;
    fn div(self, o: X) -> X {
        with(|t| t.div(self, o))
    }
}

impl std::ops::Neg for X {
    type Output = X;
    fn neg(self) -> X {
        with(|t| t.neg(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folding_and_sharing() {
        let (tape, out) = record(|| {
            let q = X::leaf(Leaf::Q(0));
            let s = X::leaf(Leaf::Sin(0));
            let zero = X::c(0.0);
            let one = X::c(1.0);
            let a = q * one + zero; // q
            let b = -(-q); // q
            let c = q * zero; // 0
            let d = X::c(0.425) * s;
            let e = X::c(-0.425) * s; // −d
            let f = s * X::c(0.425) + q; // shares d
            let g = X::c(2.0) * X::c(3.0) - q; // 6 − q
            (a, b, c, d, e, f, g)
        });
        let (a, b, c, d, e, f, g) = out;
        assert_eq!(a, b);
        assert_eq!(tape.constant(c.0), Some(0.0));
        assert_eq!(tape.ops()[e.0 as usize], Op::Neg(d.0));
        let Op::Add(x, y) = tape.ops()[f.0 as usize] else {
            panic!("a sum")
        };
        assert!(x == d.0 || y == d.0);
        let v = tape.eval(&[g, e], &|l| match l {
            Leaf::Q(_) => 2.0,
            _ => 0.5,
        });
        assert_eq!(v, vec![4.0, -0.2125]);
        // Inputs, 0, 1, 0.425, sin, product, negation, sum, 6, difference: nothing else.
        let muls = tape
            .ops()
            .iter()
            .filter(|o| matches!(o, Op::Mul(..)))
            .count();
        assert_eq!(muls, 1);
    }

    #[test]
    fn value_numbering_finds_identities_the_rules_miss() {
        let (tape, (d, e, f, g, h)) = record(|| {
            let (s, c) = (X::leaf(Leaf::Sin(1)), X::leaf(Leaf::Cos(1)));
            let k = X::c(0.25);
            let a = s * (c * k);
            let b = c * (s * k); // the same product, associated otherwise
            let d = a - b; // 0
            let qd = X::leaf(Leaf::Qd(0));
            let e = (qd + s) * (qd - s) - (qd * qd - s * s); // 0
            let f = s * (c * X::c(1.0 + 1e-9)) - c * s; // not 0: 1e-9 s c
            let g = -(qd * s) + (s * qd) * X::c(2.0); // qd s
            let h = c * (c * qd) - qd + s * (qd * s); // 0 (Pythagoras, not in the rule's form)
            (d, e, f, g, h)
        });
        assert_eq!(tape.constant(d.0), Some(0.0));
        assert_eq!(tape.constant(e.0), Some(0.0));
        assert_eq!(tape.constant(h.0), Some(0.0));
        assert_eq!(tape.constant(f.0), None);
        let v = tape.eval(&[f], &|l| match l {
            Leaf::Sin(_) => 0.6,
            Leaf::Cos(_) => 0.8,
            _ => 1.0,
        })[0];
        assert!((v - 0.48e-9).abs() < 1e-15, "{v}");
        // g is the product node s·qd itself
        assert!(
            matches!(tape.ops()[g.0 as usize], Op::Mul(..)),
            "{:?}",
            tape.ops()[g.0 as usize]
        );
    }

    #[test]
    fn sine_and_cosine_squares_combine() {
        let (tape, (a, b, k)) = record(|| {
            let (s, c) = (X::leaf(Leaf::Sin(2)), X::leaf(Leaf::Cos(2)));
            let r = X::leaf(Leaf::Qd(0));
            let k = X::c(0.25);
            let a = c * (c * r) + s * (s * r); // r
            let b = (s * s) * X::c(2.0) + c * (X::c(0.5) * c); // 0.5 + 1.5 s²
            (a, b, k)
        });
        assert_eq!(tape.ops()[a.0 as usize], Op::Input(Leaf::Qd(0)));
        let _ = k;
        let v = tape.eval(&[b], &|l| match l {
            Leaf::Sin(_) => 0.6,
            Leaf::Cos(_) => 0.8,
            _ => 1.0,
        })[0];
        assert!((v - (0.5 + 1.5 * 0.36)).abs() < 1e-15, "{v}");
        // 0.5 + 1.5 s²: one product s·s, one scaling, one sum.
        let Op::Add(..) = tape.ops()[b.0 as usize] else {
            panic!("a sum, got {:?}", tape.ops()[b.0 as usize])
        };
    }
}
