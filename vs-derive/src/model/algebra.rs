//! The scalar algebras the interpreter runs over: exact polynomials
//! ([`PolyAlg`], for the model), numeric expressions ([`DagAlg`], for
//! `observe`) and λ-polynomials with expression coefficients ([`LamAlg`], the
//! factored form of the model).
use crate::error::{Error, Result};
use crate::expr::{Dag, Node, NodeId};
use crate::poly::{Poly, Rat};
use crate::symbols::{Sym, Symbols};
use proc_macro2::Span;

/// Scalar operations the evaluator needs.
pub trait Algebra {
    /// A scalar value.
    type S: Clone;
    /// A rational constant.
    fn constant(&mut self, c: Rat) -> Self::S;
    /// A known quantity or unknown.
    fn sym(&mut self, s: Sym) -> Self::S;
    /// `a + b`.
    fn add(&mut self, a: &Self::S, b: &Self::S) -> Self::S;
    /// `a · b`.
    fn mul(&mut self, a: &Self::S, b: &Self::S) -> Self::S;
    /// `−a`.
    fn neg(&mut self, a: &Self::S) -> Self::S;
    /// `a / b`, or why it is not allowed.
    fn div(&mut self, a: &Self::S, b: &Self::S, span: Span) -> Result<Self::S>;
    /// `√a`, or why it is not allowed.
    fn sqrt(&mut self, a: &Self::S, span: Span) -> Result<Self::S>;
    /// `a − b`.
    fn sub(&mut self, a: &Self::S, b: &Self::S) -> Self::S {
        let nb = self.neg(b);
        self.add(a, &nb)
    }
}

/// Exact polynomial algebra.
pub struct PolyAlg {
    /// Variable layout.
    pub syms: Symbols,
}

impl Algebra for PolyAlg {
    type S = Poly;
    fn constant(&mut self, c: Rat) -> Poly {
        Poly::constant(c)
    }
    fn sym(&mut self, s: Sym) -> Poly {
        Poly::var(self.syms.var(s))
    }
    fn add(&mut self, a: &Poly, b: &Poly) -> Poly {
        a + b
    }
    fn mul(&mut self, a: &Poly, b: &Poly) -> Poly {
        a.mul(b)
    }
    fn neg(&mut self, a: &Poly) -> Poly {
        a.neg()
    }
    fn sub(&mut self, a: &Poly, b: &Poly) -> Poly {
        a - b
    }
    fn div(&mut self, a: &Poly, b: &Poly, span: Span) -> Result<Poly> {
        match b.as_constant() {
            Some(c) if !c.is_zero() => Ok(a.scale(c.recip())),
            Some(_) => Err(Error::at(span, "division by zero")),
            None => Err(Error::at(
                span,
                "division by an expression that is not a number: p and z must be polynomials",
            )
            .help(
                "write the feature as one `output y = P / Z;` with the whole denominator in Z, \
                 or turn a known ratio into a `measured` signal",
            )),
        }
    }
    fn sqrt(&mut self, _a: &Poly, span: Span) -> Result<Poly> {
        Err(Error::at(span, "a square root (or norm) of the geometry is not polynomial").help(
            "use a measured unit vector instead, e.g. `measured d = normalize(image(x1) - image(x2));` \
             and `dot(d, v)` for the length of v (paper eq. 35)",
        ))
    }
}

/// Numeric expression algebra over a hash-consed [`Dag`].
pub struct DagAlg {
    /// Variable layout.
    pub syms: Symbols,
    /// The expressions built so far.
    pub dag: Dag,
}

impl Algebra for DagAlg {
    type S = NodeId;
    fn constant(&mut self, c: Rat) -> NodeId {
        self.dag.constant(c)
    }
    fn sym(&mut self, s: Sym) -> NodeId {
        let v = self.syms.var(s);
        self.dag.input(v)
    }
    fn add(&mut self, a: &NodeId, b: &NodeId) -> NodeId {
        match (self.dag.node(*a), self.dag.node(*b)) {
            (Node::Const(x), _) if x.is_zero() => *b,
            (_, Node::Const(y)) if y.is_zero() => *a,
            (_, Node::Neg(nb)) => {
                let nb = *nb;
                self.dag.add(Node::Sub(*a, nb))
            }
            _ => self.dag.add(Node::Add(vec![*a, *b])),
        }
    }
    fn mul(&mut self, a: &NodeId, b: &NodeId) -> NodeId {
        match (self.dag.node(*a), self.dag.node(*b)) {
            (Node::Const(x), _) if x.is_zero() => *a,
            (_, Node::Const(y)) if y.is_zero() => *b,
            (Node::Const(x), _) if x.is_one() => *b,
            (_, Node::Const(y)) if y.is_one() => *a,
            _ => self.dag.add(Node::Mul(vec![*a, *b])),
        }
    }
    fn neg(&mut self, a: &NodeId) -> NodeId {
        match self.dag.node(*a) {
            Node::Const(x) => {
                let x = x.neg();
                self.dag.constant(x)
            }
            Node::Neg(b) => *b,
            _ => self.dag.add(Node::Neg(*a)),
        }
    }
    fn sub(&mut self, a: &NodeId, b: &NodeId) -> NodeId {
        match (self.dag.node(*a), self.dag.node(*b)) {
            (_, Node::Const(y)) if y.is_zero() => *a,
            (Node::Const(x), _) if x.is_zero() => self.neg(b),
            _ => self.dag.add(Node::Sub(*a, *b)),
        }
    }
    fn div(&mut self, a: &NodeId, b: &NodeId, _span: Span) -> Result<NodeId> {
        Ok(self.dag.add(Node::Div(*a, *b)))
    }
    fn sqrt(&mut self, a: &NodeId, _span: Span) -> Result<NodeId> {
        Ok(self.dag.add(Node::Sqrt(*a)))
    }
}

/// A polynomial in the unknowns λ whose coefficients are numeric expressions of the
/// known quantities (R, c, K, the measured signals) in a shared [`Dag`]: `p` and `z`
/// as the feature's definition factors them, expanded in λ only. A missing monomial
/// has coefficient zero.
pub type LamPoly = std::collections::BTreeMap<crate::poly::Mono, NodeId>;

/// The algebra of [`LamPoly`]: the feature evaluated without expanding the products of
/// known quantities, so that the coefficient of `λ_a λ_b` in `(ν1ᵀa)(ν2ᵀb)` stays the
/// product of the shared factors `(ν1ᵀA_a)(ν2ᵀB_b)`. Commutative operands are sorted
/// and signs pulled out of products, so equal coefficients are one node.
pub struct LamAlg {
    /// Variable layout.
    pub syms: Symbols,
    /// The coefficient expressions built so far.
    pub dag: Dag,
}

impl LamAlg {
    fn is_const(&self, a: NodeId, c: Rat) -> bool {
        matches!(self.dag.node(a), Node::Const(x) if *x == c)
    }
    /// `a + b` of two coefficients.
    pub(crate) fn cadd(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if self.is_const(a, Rat::ZERO) {
            return b;
        }
        if self.is_const(b, Rat::ZERO) {
            return a;
        }
        match (self.dag.node(a).clone(), self.dag.node(b).clone()) {
            (Node::Const(x), Node::Const(y)) => self.dag.constant(x.add(y)),
            (_, Node::Neg(y)) => self.dag.add(Node::Sub(a, y)),
            (Node::Neg(x), _) => self.dag.add(Node::Sub(b, x)),
            _ => self
                .dag
                .add(Node::Add(if a <= b { vec![a, b] } else { vec![b, a] })),
        }
    }
    /// `−a` of a coefficient.
    pub(crate) fn cneg(&mut self, a: NodeId) -> NodeId {
        match self.dag.node(a).clone() {
            Node::Const(x) => self.dag.constant(x.neg()),
            Node::Neg(x) => x,
            Node::Sub(x, y) => self.dag.add(Node::Sub(y, x)),
            _ => self.dag.add(Node::Neg(a)),
        }
    }
    /// `a · b` of two coefficients, the sign outside.
    pub(crate) fn cmul(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if self.is_const(a, Rat::ZERO) || self.is_const(b, Rat::ZERO) {
            return self.dag.constant(Rat::ZERO);
        }
        if self.is_const(a, Rat::ONE) {
            return b;
        }
        if self.is_const(b, Rat::ONE) {
            return a;
        }
        let ((a, na), (b, nb)) = (self.unsigned(a), self.unsigned(b));
        if na || nb {
            // the product of the magnitudes, negated for one sign
            let p = self.cmul(a, b);
            return if na != nb { self.cneg(p) } else { p };
        }
        match (self.dag.node(a).clone(), self.dag.node(b).clone()) {
            (Node::Const(x), Node::Const(y)) => self.dag.constant(x.mul(y)),
            _ => self
                .dag
                .add(Node::Mul(if a <= b { vec![a, b] } else { vec![b, a] })),
        }
    }
    /// `a` as a magnitude and a sign: `−x` and a negative constant `−c` give `x`, `c`
    /// and `true`.
    fn unsigned(&mut self, a: NodeId) -> (NodeId, bool) {
        match self.dag.node(a).clone() {
            Node::Neg(x) => (x, true),
            Node::Const(c) if c.num() < 0 => (self.dag.constant(c.neg()), true),
            _ => (a, false),
        }
    }
}

impl Algebra for LamAlg {
    type S = LamPoly;
    fn constant(&mut self, c: Rat) -> LamPoly {
        let mut p = LamPoly::new();
        if !c.is_zero() {
            p.insert(crate::poly::Mono::one(), self.dag.constant(c));
        }
        p
    }
    fn sym(&mut self, s: Sym) -> LamPoly {
        let v = self.syms.var(s);
        let mut p = LamPoly::new();
        if self.syms.is_lambda(v) {
            p.insert(crate::poly::Mono::var(v), self.dag.constant(Rat::ONE));
        } else {
            p.insert(crate::poly::Mono::one(), self.dag.input(v));
        }
        p
    }
    fn add(&mut self, a: &LamPoly, b: &LamPoly) -> LamPoly {
        let mut out = a.clone();
        for (m, &cb) in b {
            let c = match out.get(m) {
                Some(&ca) => self.cadd(ca, cb),
                None => cb,
            };
            out.insert(m.clone(), c);
        }
        out
    }
    fn mul(&mut self, a: &LamPoly, b: &LamPoly) -> LamPoly {
        let mut out = LamPoly::new();
        for (ma, &ca) in a {
            for (mb, &cb) in b {
                let t = self.cmul(ca, cb);
                let m = ma.mul(mb);
                let c = match out.get(&m) {
                    Some(&c0) => self.cadd(c0, t),
                    None => t,
                };
                out.insert(m, c);
            }
        }
        out
    }
    fn neg(&mut self, a: &LamPoly) -> LamPoly {
        a.iter().map(|(m, &c)| (m.clone(), self.cneg(c))).collect()
    }
    fn div(&mut self, a: &LamPoly, b: &LamPoly, span: Span) -> Result<LamPoly> {
        // as the polynomial model: only by a nonzero number
        let c = match (b.len(), b.get(&crate::poly::Mono::one())) {
            (1, Some(&c)) => match self.dag.node(c) {
                Node::Const(x) if !x.is_zero() => x.recip(),
                _ => {
                    return Err(Error::at(
                        span,
                        "division by an expression that is not a number",
                    ))
                }
            },
            _ => {
                return Err(Error::at(
                    span,
                    "division by an expression that is not a number",
                ))
            }
        };
        let k = self.dag.constant(c);
        Ok(a.iter()
            .map(|(m, &x)| (m.clone(), self.cmul(k, x)))
            .collect())
    }
    fn sqrt(&mut self, _a: &LamPoly, span: Span) -> Result<LamPoly> {
        Err(Error::at(
            span,
            "a square root of the geometry is not polynomial",
        ))
    }
}
