//! Straight-line Rust for a simplified [`Dag`]: `let` temporaries for the
//! shared nodes, one expression per root.
//!
//! Rules:
//! * a node used more than once (by other nodes or as several roots) gets a
//!   `let tK = …;`, `K` counting in evaluation order; so does a node whose
//!   inlined expression would nest too deeply ([`MAX_DEPTH`]); everything
//!   else is inlined into its single user;
//! * sums are flattened through inlined sums and negations and written with
//!   `+`/`-` (`Neg` is folded into the adjacent addition); up to four terms
//!   as a left-to-right chain, more as a balanced tree (a long chain is
//!   latency bound and the compiler may not reassociate it); products alike;
//! * constants are single `f64` literals, `Rat::to_f64` printed with `{:?}`
//!   (shortest round-trip form), e.g. `0.3333333333333333`;
//! * inputs come from the caller's `input` callback, which must return an
//!   expression that binds at least as tightly as a method call (a path, a
//!   field, an index such as `r[0][1]`), or wrap it in parentheses.
//!
//! Output depends only on the DAG, so it is deterministic.
use super::layout::Doc;
use crate::expr::{Dag, Node, NodeId};
use crate::poly::{Rat, Var};
use proc_macro2::TokenStream;

/// Deepest nesting of inlined operations before a temporary is introduced.
pub const MAX_DEPTH: usize = 12;

/// Sums and products with more operands than this are written as balanced trees.
pub const MAX_CHAIN: usize = 4;

/// Precedence levels of an emitted expression.
const SUM: u8 = 0;
const PROD: u8 = 1;
const UNARY: u8 = 2;
const ATOM: u8 = 3;

/// An emitted expression and how tightly it binds.
struct E {
    prec: u8,
    doc: Doc,
}

impl E {
    fn atom(doc: Doc) -> E {
        E { prec: ATOM, doc }
    }
    /// The expression, parenthesized unless it binds at least as tightly as `min`.
    fn at(self, min: u8) -> Doc {
        if self.prec < min {
            Doc::Wrap("(", Box::new(self.doc), ")")
        } else {
            self.doc
        }
    }
}

/// Where the emitted code takes its float functions from (`sqrt`, the only one the
/// generator emits; everything else is `+ - * /` and core's `f64::is_finite`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Math {
    /// `f64::sqrt(x)`: needs `std` (the default).
    #[default]
    Std,
    /// `::libm::sqrt(x)`: `core` only, for `#![no_std]` crates, which must depend on
    /// the `libm` crate. Its `sqrt` is correctly rounded, as `f64::sqrt` is, so the
    /// values are the same bits.
    Libm,
}

/// An emitted expression: exactly the operations, in the order and grouping, of the
/// Rust that [`emit`] writes for it (so that an evaluator of these trees, such as
/// [`super::program`], computes the same floating-point values as the compiled code).
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A generator variable (rendered by the caller's `input` callback).
    Input(Var),
    /// A constant literal: the magnitude is `c.abs().to_f64()` printed with `{:?}`, a
    /// negative constant is that literal negated (see `literal`).
    Const(Rat),
    /// The temporary `tK` defined by the K-th statement.
    Temp(usize),
    /// `-a`.
    Neg(Box<Expr>),
    /// `a + b`.
    Add(Box<Expr>, Box<Expr>),
    /// `a - b`.
    Sub(Box<Expr>, Box<Expr>),
    /// `a * b`.
    Mul(Box<Expr>, Box<Expr>),
    /// `a / b`.
    Div(Box<Expr>, Box<Expr>),
    /// `sqrt(a)`.
    Sqrt(Box<Expr>),
    /// `a·b + c` (`madd(a, b, c)`), `a·b − c` (`msub`) or `c − a·b` (`nmadd`): one fused
    /// multiply-add (one rounding, `f64::mul_add`), by helpers that the module defines
    /// ([`MADD_HELPER`]). Only in code emitted by [`emit_fused`] (the robot dynamics); a
    /// feature's code never has it.
    MulAdd(Fused, Box<Expr>, Box<Expr>, Box<Expr>),
}

/// Which multiply-add an [`Expr::MulAdd`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fused {
    /// `a·b + c`.
    Add,
    /// `a·b − c`.
    SubC,
    /// `c − a·b`.
    SubAb,
}

impl Fused {
    fn helper(self) -> &'static str {
        match self {
            Fused::Add => "madd(",
            Fused::SubC => "msub(",
            Fused::SubAb => "nmadd(",
        }
    }
}

/// The helpers of a module with code from [`emit_fused`]: `madd`, `msub` and `nmadd`,
/// always `f64::mul_add` (one rounding), for the fused forms, which run only where the
/// code is compiled with a fused multiply-add instruction (x86-64 with the `fma` target
/// feature, in the whole build or in one `#[target_feature(enable = "fma")]` function
/// chosen at run time; aarch64 always), where each is one instruction (elsewhere it
/// would be a libm call); and `mad`, `nmad` for code that runs on every target (the
/// `sin_cos` helper): `mul_add` where the whole build has FMA, the product and the sum
/// otherwise.
pub const MADD_HELPER: &str = r#"
/// `a·b + c` rounded once (`f64::mul_add`): one FMA instruction in code compiled with
/// the `fma` target feature (and on aarch64), a libm call elsewhere.
#[inline(always)]
pub fn madd(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, c)
}
/// `a·b − c` rounded once, as `madd`.
#[inline(always)]
pub fn msub(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, -c)
}
/// `c − a·b` rounded once, as `madd`.
#[inline(always)]
pub fn nmadd(a: f64, b: f64, c: f64) -> f64 {
    (-a).mul_add(b, c)
}
/// `a·b + c` for code that runs on every target: `madd` where the build has FMA
/// (x86-64 with the `fma` target feature, aarch64), the product and the sum otherwise.
#[inline(always)]
pub fn mad(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(any(target_feature = "fma", target_arch = "aarch64"))]
    return a.mul_add(b, c);
    #[cfg(not(any(target_feature = "fma", target_arch = "aarch64")))]
    return a * b + c;
}
/// `c − a·b` for code that runs on every target, as `mad`.
#[inline(always)]
pub fn nmad(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(any(target_feature = "fma", target_arch = "aarch64"))]
    return (-a).mul_add(b, c);
    #[cfg(not(any(target_feature = "fma", target_arch = "aarch64")))]
    return c - a * b;
}
"#;

/// `e` with every sum or difference that has a product as an operand written as a
/// multiply-add: `x·y + c` and `c + x·y` as `madd(x, y, c)`, `x·y − c` as
/// `msub(x, y, c)`, `c − x·y` as `nmadd(x, y, c)` (without FMA the same operations on
/// the same values as before, with it one rounding fewer).
pub fn fuse_mul_add(e: Expr) -> Expr {
    let b = |e: Expr| Box::new(e);
    match e {
        Expr::Add(l, r) => match (fuse_mul_add(*l), fuse_mul_add(*r)) {
            (Expr::Mul(x, y), c) | (c, Expr::Mul(x, y)) => Expr::MulAdd(Fused::Add, x, y, b(c)),
            (l, r) => Expr::Add(b(l), b(r)),
        },
        Expr::Sub(l, r) => match (fuse_mul_add(*l), fuse_mul_add(*r)) {
            (c, Expr::Mul(x, y)) => Expr::MulAdd(Fused::SubAb, x, y, b(c)),
            (Expr::Mul(x, y), c) => Expr::MulAdd(Fused::SubC, x, y, b(c)),
            (l, r) => Expr::Sub(b(l), b(r)),
        },
        Expr::Neg(a) => Expr::Neg(b(fuse_mul_add(*a))),
        Expr::Mul(x, y) => Expr::Mul(b(fuse_mul_add(*x)), b(fuse_mul_add(*y))),
        Expr::Div(x, y) => Expr::Div(b(fuse_mul_add(*x)), b(fuse_mul_add(*y))),
        Expr::Sqrt(a) => Expr::Sqrt(b(fuse_mul_add(*a))),
        Expr::MulAdd(k, x, y, c) => Expr::MulAdd(
            k,
            b(fuse_mul_add(*x)),
            b(fuse_mul_add(*y)),
            b(fuse_mul_add(*c)),
        ),
        leaf => leaf,
    }
}

impl Expr {
    /// The `f64` value of a constant literal, as the compiled code has it.
    pub fn const_value(c: Rat) -> f64 {
        let x = c.abs().to_f64();
        if c.num() < 0 {
            -x
        } else {
            x
        }
    }
}

/// The straight-line code of a DAG as expression trees: `lets[k]` defines the
/// temporary `tK` (in order; it uses only earlier temporaries), `roots[i]` is the
/// expression of root `i`.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The temporaries' definitions, in evaluation order.
    pub lets: Vec<Expr>,
    /// One expression per root.
    pub roots: Vec<Expr>,
}

/// Emit `let` statements and one expression per root (see the module docs), as tokens;
/// `input` renders a generator variable.
pub fn emit(
    dag: &Dag,
    roots: &[NodeId],
    input: &dyn Fn(Var) -> TokenStream,
) -> (Vec<TokenStream>, Vec<TokenStream>) {
    emit_with(dag, roots, input, Math::Std)
}

/// [`emit`], taking float functions from `math`.
pub fn emit_with(
    dag: &Dag,
    roots: &[NodeId],
    input: &dyn Fn(Var) -> TokenStream,
    math: Math,
) -> (Vec<TokenStream>, Vec<TokenStream>) {
    tokens(&lower(dag, roots), input, math, false)
}

/// [`emit`] with every sum of a product written as a multiply-add ([`fuse_mul_add`]):
/// the module must define `madd` ([`MADD_HELPER`]). For the robot dynamics, whose
/// products and sums come in pairs (rotations, inertias, the `Lᵀ D L` solve): on a
/// target with FMA about 1.5× fewer instructions.
pub fn emit_fused(
    dag: &Dag,
    roots: &[NodeId],
    input: &dyn Fn(Var) -> TokenStream,
) -> (Vec<TokenStream>, Vec<TokenStream>) {
    // sums as chains, not balanced trees: `a·b + c·d + e·f` is then two multiply-adds
    // and a product (`madd(e, f, madd(c, d, a·b))`), where a balanced tree of longer
    // sums leaves a product unfused in each half (the code is bound by its instruction
    // count, not by the latency of the longer chains)
    tokens(&lower_with(dag, roots, usize::MAX), input, Math::Std, true)
}

/// `body` as tokens: `let tK = …;` per temporary and one expression per root, each tree
/// written as a multiply-add where it can be ([`fuse_mul_add`]) if `fuse`.
fn tokens(
    body: &Body,
    input: &dyn Fn(Var) -> TokenStream,
    math: Math,
    fuse: bool,
) -> (Vec<TokenStream>, Vec<TokenStream>) {
    let input = |v: Var| input(v).to_string();
    let r = Renderer {
        input: &input,
        math,
    };
    let text = |e: &Expr| {
        if fuse {
            r.render(&fuse_mul_add(e.clone()))
        } else {
            r.render(e)
        }
        .doc
        .flat_string()
    };
    let parse = |s: String| s.parse::<TokenStream>().expect("emitted code is Rust");
    (
        body.lets
            .iter()
            .enumerate()
            .map(|(k, e)| parse(format!("let t{k} = {};", text(e))))
            .collect(),
        body.roots.iter().map(|e| parse(text(e))).collect(),
    )
}

/// [`emit_with`] as laid-out code ([`Doc`]s): the expression defining each temporary
/// `tK`, in order, and one expression per root. `input` must return an expression
/// that binds at least as tightly as a method call.
pub fn emit_docs(
    dag: &Dag,
    roots: &[NodeId],
    input: &dyn Fn(Var) -> String,
    math: Math,
) -> (Vec<Doc>, Vec<Doc>) {
    let body = lower(dag, roots);
    let r = Renderer { input, math };
    let lets = body.lets.iter().map(|e| r.render(e).doc).collect();
    let exprs = body.roots.iter().map(|e| r.render(e).doc).collect();
    (lets, exprs)
}

/// `a op b`, appended to `a`'s chain when `a` is a chain of the same level.
fn binary(a: E, level: u8, op: &'static str, b: Doc) -> Doc {
    match (a.prec == level, a.doc) {
        (true, Doc::Chain(first, mut rest)) => {
            rest.push((op, b));
            Doc::Chain(first, rest)
        }
        (_, doc) => {
            let a = E { prec: a.prec, doc }.at(level);
            Doc::Chain(Box::new(a), vec![(op, b)])
        }
    }
}

/// The expression trees that [`emit`] renders (see the module docs for the rules).
pub fn lower(dag: &Dag, roots: &[NodeId]) -> Body {
    lower_with(dag, roots, MAX_CHAIN)
}

/// [`lower`] with sums and products of more than `max_chain` operands as balanced
/// trees (chains up to it).
fn lower_with(dag: &Dag, roots: &[NodeId], max_chain: usize) -> Body {
    let nodes = dag.nodes();
    let live = dag.reachable(roots);
    let mut uses = vec![0usize; nodes.len()];
    for &id in &live {
        for o in dag.operands(id) {
            uses[o] += 1;
        }
    }
    for &r in roots {
        uses[r] += 1;
    }
    let leafish = |id: NodeId| match &nodes[id] {
        Node::Input(_) | Node::Const(_) => true,
        Node::Neg(a) => matches!(nodes[*a], Node::Input(_) | Node::Const(_)),
        _ => false,
    };
    // which nodes get a temporary; depth of the inlined expression
    let mut named = vec![false; nodes.len()];
    let mut depth = vec![0usize; nodes.len()];
    for &id in &live {
        if leafish(id) {
            continue;
        }
        let d = 1 + dag
            .operands(id)
            .map(|o| if named[o] { 0 } else { depth[o] })
            .max()
            .unwrap_or(0);
        if uses[id] >= 2 || d > MAX_DEPTH {
            named[id] = true;
        } else {
            depth[id] = d;
        }
    }
    let mut em = Emitter {
        nodes,
        max_chain,
        temps: vec![None; nodes.len()],
    };
    let mut lets = Vec::new();
    for &id in &live {
        if !named[id] {
            continue;
        }
        lets.push(em.render(id));
        em.temps[id] = Some(lets.len() - 1);
    }
    let roots = roots.iter().map(|&r| em.operand(r)).collect();
    Body { lets, roots }
}

/// Renders [`Expr`]s as laid-out code, parenthesizing by precedence.
struct Renderer<'a> {
    input: &'a dyn Fn(Var) -> String,
    math: Math,
}

impl Renderer<'_> {
    fn render(&self, e: &Expr) -> E {
        match e {
            Expr::Input(v) => E::atom(Doc::Text((self.input)(*v))),
            Expr::Temp(k) => E::atom(Doc::Text(format!("t{k}"))),
            Expr::Const(c) => E {
                prec: if c.num() < 0 { UNARY } else { ATOM },
                doc: Doc::Text(literal(*c)),
            },
            Expr::Neg(a) => E {
                prec: UNARY,
                doc: Doc::Prefix("-".into(), Box::new(self.render(a).at(UNARY))),
            },
            Expr::Add(a, b) => self.binary(a, SUM, " + ", b, PROD),
            Expr::Sub(a, b) => self.binary(a, SUM, " - ", b, PROD),
            Expr::Mul(a, b) => self.binary(a, PROD, " * ", b, UNARY),
            Expr::Div(a, b) => self.binary(a, PROD, " / ", b, UNARY),
            Expr::Sqrt(a) => {
                let open = match self.math {
                    Math::Std => "f64::sqrt(",
                    Math::Libm => "::libm::sqrt(",
                };
                E::atom(Doc::Wrap(open, Box::new(self.render(a).doc), ")"))
            }
            Expr::MulAdd(k, a, b, c) => E::atom(Doc::List(
                k.helper(),
                vec![self.render(a).doc, self.render(b).doc, self.render(c).doc],
                ")",
            )),
        }
    }

    /// `a op b` at precedence `level`, `b` binding at least as tightly as `right`.
    fn binary(&self, a: &Expr, level: u8, op: &'static str, b: &Expr, right: u8) -> E {
        let b = self.render(b).at(right);
        E {
            prec: level,
            doc: binary(self.render(a), level, op, b),
        }
    }
}

struct Emitter<'a> {
    nodes: &'a [Node],
    /// Longest sum or product written as a chain (longer ones are balanced trees).
    max_chain: usize,
    temps: Vec<Option<usize>>,
}

/// A constant as an `f64` literal that round-trips (`{:?}`, e.g. `0.3333333333333333`),
/// with its sign.
pub(crate) fn literal(c: Rat) -> String {
    let x = c.abs().to_f64();
    let mut s = format!("{x:?}");
    if !s.contains(['.', 'e', 'E']) {
        // (`{:?}` of a finite f64 always has one; keep it a float literal regardless)
        s.push_str(".0");
    }
    if c.num() < 0 {
        s.insert(0, '-');
    }
    s
}

impl Emitter<'_> {
    /// Is `id` written in place (not a temporary)?
    fn inline(&self, id: NodeId) -> bool {
        self.temps[id].is_none()
    }

    /// `id` as an operand: its temporary, or its inlined expression.
    fn operand(&self, id: NodeId) -> Expr {
        if let Some(t) = self.temps[id] {
            return Expr::Temp(t);
        }
        self.render(id)
    }

    /// The expression of node `id` itself (operands by [`Self::operand`]).
    fn render(&self, id: NodeId) -> Expr {
        match &self.nodes[id] {
            Node::Input(v) => Expr::Input(*v),
            Node::Const(c) => Expr::Const(*c),
            Node::Add(_) | Node::Sub(..) => self.sum(id, false),
            Node::Neg(a) => {
                if self.inline(*a) && matches!(self.nodes[*a], Node::Add(_) | Node::Sub(..)) {
                    self.sum(*a, true)
                } else {
                    Expr::Neg(Box::new(self.operand(*a)))
                }
            }
            Node::Mul(_) => self.product(id),
            Node::Div(a, b) => Expr::Div(Box::new(self.operand(*a)), Box::new(self.operand(*b))),
            Node::Sqrt(a) => Expr::Sqrt(Box::new(self.operand(*a))),
        }
    }

    /// Signed terms of the inlined sum below `id`.
    fn sum_terms(&self, id: NodeId, neg: bool, out: &mut Vec<(bool, NodeId)>) {
        match &self.nodes[id] {
            Node::Add(v) => v.iter().for_each(|&o| self.sum_term(o, neg, out)),
            Node::Sub(a, b) => {
                self.sum_term(*a, neg, out);
                self.sum_term(*b, !neg, out);
            }
            _ => out.push((neg, id)),
        }
    }

    fn sum_term(&self, o: NodeId, neg: bool, out: &mut Vec<(bool, NodeId)>) {
        if self.inline(o) {
            match &self.nodes[o] {
                Node::Add(_) | Node::Sub(..) => return self.sum_terms(o, neg, out),
                Node::Neg(a) => return self.sum_term(*a, !neg, out),
                _ => {}
            }
        }
        out.push((neg, o))
    }

    fn sum(&self, id: NodeId, neg: bool) -> Expr {
        let mut terms = Vec::new();
        self.sum_terms(id, neg, &mut terms);
        let terms: Vec<(bool, Expr)> = terms
            .into_iter()
            .map(|(n, o)| {
                // a negative constant term is a positive one subtracted
                match &self.nodes[o] {
                    Node::Const(c) if c.num() < 0 && self.temps[o].is_none() => {
                        (!n, Expr::Const(c.abs()))
                    }
                    _ => (n, self.operand(o)),
                }
            })
            .collect();
        let (n, e) = if terms.len() <= self.max_chain {
            chain(terms)
        } else {
            balanced(terms)
        };
        if n {
            Expr::Neg(Box::new(e))
        } else {
            e
        }
    }

    fn product(&self, id: NodeId) -> Expr {
        let mut factors = Vec::new();
        let mut neg = false;
        self.factors(id, &mut factors, &mut neg);
        // constants first, then inputs, otherwise in operand order
        factors.sort_by_key(|&o| match self.nodes[o] {
            Node::Const(_) => 0,
            Node::Input(_) => 1,
            _ => 2,
        });
        let fs: Vec<Expr> = factors.into_iter().map(|o| self.operand(o)).collect();
        let e = if fs.len() <= self.max_chain {
            let mut it = fs.into_iter();
            let first = it.next().expect("a product has operands");
            it.fold(first, |acc, f| Expr::Mul(Box::new(acc), Box::new(f)))
        } else {
            balanced_product(fs)
        };
        if neg {
            Expr::Neg(Box::new(e))
        } else {
            e
        }
    }

    fn factors(&self, id: NodeId, out: &mut Vec<NodeId>, neg: &mut bool) {
        let Node::Mul(v) = &self.nodes[id] else {
            unreachable!()
        };
        for &o in v {
            if self.inline(o) {
                match &self.nodes[o] {
                    Node::Mul(_) => {
                        self.factors(o, out, neg);
                        continue;
                    }
                    Node::Neg(a) => {
                        *neg = !*neg;
                        if self.inline(*a) && matches!(self.nodes[*a], Node::Mul(_)) {
                            self.factors(*a, out, neg);
                        } else {
                            out.push(*a);
                        }
                        continue;
                    }
                    _ => {}
                }
            }
            out.push(o);
        }
    }
}

/// `a ± b` as a tree.
fn add_expr(a: Expr, b: Expr, minus: bool) -> Expr {
    if minus {
        Expr::Sub(Box::new(a), Box::new(b))
    } else {
        Expr::Add(Box::new(a), Box::new(b))
    }
}

/// Left-to-right chain starting with the first positive term; the sign
/// returned applies to the whole (all terms negative).
fn chain(terms: Vec<(bool, Expr)>) -> (bool, Expr) {
    let all_neg = terms.iter().all(|(n, _)| *n);
    let start = terms.iter().position(|(n, _)| !*n).unwrap_or(0);
    let mut terms: Vec<Option<(bool, Expr)>> = terms.into_iter().map(Some).collect();
    let (_, mut acc) = terms[start].take().expect("present");
    for (n, e) in terms.into_iter().flatten() {
        acc = add_expr(acc, e, n != all_neg);
    }
    (all_neg, acc)
}

/// Balanced sum of signed terms: `(sign, magnitude)`.
fn balanced(mut terms: Vec<(bool, Expr)>) -> (bool, Expr) {
    if terms.len() == 1 {
        return terms.pop().expect("one term");
    }
    let right = terms.split_off(terms.len().div_ceil(2));
    let (ln, l) = balanced(terms);
    let (rn, r) = balanced(right);
    match (ln, rn) {
        (false, false) => (false, add_expr(l, r, false)),
        (false, true) => (false, add_expr(l, r, true)),
        (true, false) => (false, add_expr(r, l, true)),
        (true, true) => (true, add_expr(l, r, false)),
    }
}

fn balanced_product(mut fs: Vec<Expr>) -> Expr {
    if fs.len() == 1 {
        return fs.pop().expect("one factor");
    }
    let right = fs.split_off(fs.len().div_ceil(2));
    Expr::Mul(
        Box::new(balanced_product(fs)),
        Box::new(balanced_product(right)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly::Poly;
    use crate::simplify::simplify;
    use quote::{format_ident, quote};

    fn render(polys: &[Poly]) -> (Vec<String>, Vec<String>) {
        let (d, r) = simplify(polys);
        let names = ["a", "b", "c", "d", "e", "f", "g", "h", "k", "l"];
        let input = |v: Var| -> TokenStream {
            let id = format_ident!("{}", names[v as usize]);
            quote! { x.#id }
        };
        let (lets, exprs) = emit(&d, &r, &input);
        (
            lets.iter().map(|t| t.to_string()).collect(),
            exprs.iter().map(|t| t.to_string()).collect(),
        )
    }

    fn norm(s: &str) -> String {
        s.parse::<TokenStream>().expect("valid tokens").to_string()
    }

    #[test]
    fn tiny_example_has_the_expected_shape() {
        let v = Poly::var;
        // p0 = a·b + a·c − 1/3 c,  p1 = b + c − a,  p2 = −a·b − a·c
        let bc = &v(1) + &v(2);
        let p0 = &v(0).mul(&bc) - &v(2).scale(Rat::new(1, 3));
        let p1 = &bc - &v(0);
        let p2 = v(0).mul(&bc).neg();
        let (lets, exprs) = render(&[p0, p1, p2]);
        assert_eq!(
            lets,
            vec![norm("let t0 = x.b + x.c;"), norm("let t1 = x.a * t0;")]
        );
        assert_eq!(
            exprs,
            vec![
                norm("t1 - 0.3333333333333333 * x.c"),
                norm("t0 - x.a"),
                norm("-t1"),
            ]
        );
    }

    #[test]
    fn long_sums_are_balanced_and_powers_are_products() {
        let v = Poly::var;
        // a + b + c + d + e − f: six terms, no common factor
        let mut p = Poly::zero();
        for k in 0..5 {
            p.add_assign(&v(k));
        }
        p.add_assign(&v(5).neg());
        let q = v(6).pow(3).scale(Rat::int(2));
        let (lets, exprs) = render(&[p, q]);
        assert!(lets.is_empty(), "{lets:?}");
        assert_eq!(exprs[0], norm("x.a + x.b + x.c + (x.d + x.e - x.f)"));
        assert_eq!(exprs[1], norm("2.0 * x.g * x.g * x.g"));
    }

    /// Evaluate an emitted expression: literals, `x[i]`, temporaries,
    /// `+ - *`, unary `-`, parentheses.
    fn eval_expr(e: &syn::Expr, x: &[f64], temps: &std::collections::HashMap<String, f64>) -> f64 {
        use syn::{BinOp, Expr, Lit, UnOp};
        match e {
            Expr::Lit(l) => match &l.lit {
                Lit::Float(f) => f.base10_parse().expect("float"),
                Lit::Int(i) => i.base10_parse::<i64>().expect("int") as f64,
                _ => panic!("literal"),
            },
            Expr::Paren(p) => eval_expr(&p.expr, x, temps),
            Expr::Unary(u) if matches!(u.op, UnOp::Neg(_)) => -eval_expr(&u.expr, x, temps),
            Expr::Binary(b) => {
                let (l, r) = (eval_expr(&b.left, x, temps), eval_expr(&b.right, x, temps));
                match b.op {
                    BinOp::Add(_) => l + r,
                    BinOp::Sub(_) => l - r,
                    BinOp::Mul(_) => l * r,
                    BinOp::Div(_) => l / r,
                    _ => panic!("operator"),
                }
            }
            Expr::Index(i) => {
                let Expr::Lit(syn::ExprLit {
                    lit: Lit::Int(k), ..
                }) = &*i.index
                else {
                    panic!("index")
                };
                x[k.base10_parse::<usize>().expect("index")]
            }
            Expr::Path(p) => temps[&p.path.get_ident().expect("ident").to_string()],
            Expr::Call(c) => {
                let a: Vec<f64> = c.args.iter().map(|a| eval_expr(a, x, temps)).collect();
                match quote! { #c }.to_string().split(' ').next() {
                    Some("madd") => a[0] * a[1] + a[2],
                    Some("msub") => a[0] * a[1] - a[2],
                    Some("nmadd") => a[2] - a[0] * a[1],
                    other => panic!("call {other:?}"),
                }
            }
            other => panic!("unexpected {}", quote! { #other }),
        }
    }

    /// [`emit`] or [`emit_fused`].
    type Emitter =
        fn(&Dag, &[NodeId], &dyn Fn(Var) -> TokenStream) -> (Vec<TokenStream>, Vec<TokenStream>);

    /// `polys` simplified and written by `emitter`, then parsed and evaluated at a point:
    /// every temporary defined once, in order, and every root equal to its polynomial.
    /// Returns the emitted code as text.
    fn check_emitted(name: &str, polys: &[Poly], emitter: Emitter) -> String {
        let (d, r) = simplify(polys);
        let input = |v: Var| -> TokenStream {
            let i = v as usize;
            quote! { x[#i] }
        };
        let (lets, exprs) = emitter(&d, &r, &input);
        let x: Vec<f64> = (0..2500)
            .map(|i| 0.5 + ((i * 7919) % 1000) as f64 / 1000.0)
            .collect();
        let mut temps = std::collections::HashMap::new();
        for (k, s) in lets.iter().enumerate() {
            let st: syn::Stmt =
                syn::parse2(s.clone()).unwrap_or_else(|e| panic!("{name}: {e}: {s}"));
            let syn::Stmt::Local(l) = st else {
                panic!("a let")
            };
            let syn::Pat::Ident(id) = &l.pat else {
                panic!("a name")
            };
            // every temporary is defined once, in order
            assert_eq!(id.ident.to_string(), format!("t{k}"));
            let v = eval_expr(&l.init.expect("init").expr, &x, &temps);
            temps.insert(id.ident.to_string(), v);
        }
        for (e, p) in exprs.iter().zip(polys) {
            let e: syn::Expr = syn::parse2(e.clone()).expect("an expression");
            let got = eval_expr(&e, &x, &temps);
            let want = p.eval(&|v| x[v as usize]);
            assert!(
                (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "{name}: {got} vs {want}"
            );
        }
        lets.iter()
            .chain(&exprs)
            .map(|t| t.to_string() + "\n")
            .collect()
    }

    #[test]
    fn workload_emits_valid_rust_that_computes_the_polynomials() {
        for (name, polys) in crate::simplify::testdata::workload() {
            check_emitted(&name, &polys, emit);
        }
    }

    /// The fused form ([`emit_fused`]): every `x·y ± c` a `madd`, and the same values
    /// as the polynomials (evaluating `madd(a, b, c)` as `a·b + c`).
    #[test]
    fn fused_emission_computes_the_polynomials_with_madd() {
        let mut fused = 0;
        for (name, polys) in crate::simplify::testdata::workload().into_iter().take(6) {
            let code = check_emitted(&name, &polys, emit_fused);
            // (token text: `madd (`, also the end of `nmadd (`)
            fused += code.matches("madd (").count() + code.matches("msub (").count();
        }
        assert!(fused > 100, "{fused} multiply-adds");
        // the shapes: a·b + c, c − a·b, a·b − c
        let f = |e: Expr| {
            let r = Renderer {
                input: &|v: Var| format!("x{v}"),
                math: Math::Std,
            };
            r.render(&fuse_mul_add(e)).doc.flat_string()
        };
        let (a, b, c) = (Expr::Input(0), Expr::Input(1), Expr::Input(2));
        let mul = Expr::Mul(Box::new(a), Box::new(b));
        let add = Expr::Add(Box::new(mul.clone()), Box::new(c.clone()));
        let sub = Expr::Sub(Box::new(c.clone()), Box::new(mul.clone()));
        let sub2 = Expr::Sub(Box::new(mul), Box::new(c));
        assert_eq!(f(add), "madd(x0, x1, x2)");
        assert_eq!(f(sub), "nmadd(x0, x1, x2)");
        assert_eq!(f(sub2), "msub(x0, x1, x2)");
    }

    #[test]
    fn libm_math_changes_only_the_sqrt_path() {
        let mut d = Dag::new();
        let a = d.input(0);
        let s = d.add(Node::Sqrt(a));
        let input = |_: Var| quote! { x };
        let std = emit(&d, &[s], &input).1[0].to_string();
        let libm = emit_with(&d, &[s], &input, Math::Libm).1[0].to_string();
        assert_eq!(std, norm("f64::sqrt(x)"));
        assert_eq!(libm, norm("::libm::sqrt(x)"));
    }

    #[test]
    fn emission_is_deterministic_and_parses() {
        let v = Poly::var;
        let mut polys = Vec::new();
        for k in 0..6u32 {
            let p = &(&v(k % 4).mul(&v((k + 1) % 5)).pow(2)
                + &v(7).scale(Rat::new(k as i128 - 2, 7)))
                - &v(8).mul(&v(9)).mul(&v(k % 3));
            polys.push(p);
        }
        let a = render(&polys);
        let b = render(&polys);
        assert_eq!(a, b);
        for s in a.0.iter() {
            syn::parse_str::<syn::Stmt>(s).expect("a statement");
        }
        for s in a.1.iter() {
            syn::parse_str::<syn::Expr>(s).expect("an expression");
        }
    }
}
