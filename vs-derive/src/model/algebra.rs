//! The scalar algebras the interpreter runs over: exact polynomials
//! ([`PolyAlg`], for the model) and numeric expressions ([`DagAlg`], for
//! `observe`).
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
