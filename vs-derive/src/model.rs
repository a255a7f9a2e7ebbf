//! Evaluation of a feature definition: from the DSL to `p_i`, `z_i`.
//!
//! The same walk over the DSL runs over two algebras:
//! - [`PolyAlg`]: exact polynomials in λ and the known quantities (R, c, K,
//!   K⁻¹, measured signals). Only polynomial operations are allowed, so a
//!   square root or a division by something that is not a number is an error
//!   here, with the location.
//! - [`DagAlg`]: numeric expressions of the true geometry (R, t, K, λ), used
//!   for `observe` (what the simulator's camera measures). Everything is
//!   allowed.
//!
//! # Built-in functions
//!
//! | name | argument → result | where |
//! |---|---|---|
//! | `cam(p)` | point: `Rᵀx − c`; direction: `Rᵀu`; line: `[Rᵀu; Rᵀm − c × Rᵀu]` | model |
//! | `proj(v)` | 3-vector → `K̄ v` (first two rows of K) | both |
//! | `xy(v)` | first two components | both |
//! | `dir(L)`, `moment(L)` | 6-vector → its first / last three components | both |
//! | `dot(a, b)`, `cross(a, b)`, `cross2(a, b)` | vector products (`cross2 = a0 b1 − a1 b0`) | both |
//! | `det3(a, b, c)` | determinant of the columns `a, b, c` | both |
//! | `det(M)`, `transpose(M)` | 3 × 3 matrices; `K`, `Kinv` are the intrinsics and their inverse | both |
//! | `sum(a, b, ...)`, `prod(a, b, ...)` | any number of operands | both |
//! | `vec(a, b, ...)`, `[a, b, ...]` | build a vector from scalars | both |
//! | `image(x)` | pixel coordinates of a point (2) | measured |
//! | `image_line(l)` | homogeneous image line `K⁻ᵀ m_c` of a line (3) | measured |
//! | `image_dir(u)` | orthographic image direction `(Rᵀu)[0..2]` of a direction (2) | measured |
//! | `norm(v)`, `normalize(v)`, `sqrt(s)` | not polynomial: measured signals only | measured |
//!
//! Components: `v.x`, `v.y`, `v.z`, `v[i]`, `v[a..b]`.
use crate::dsl::{span_of, FeatureDef, Item, ParamKind};
use crate::error::{Error, Result};
use crate::expr::{Dag, Node, NodeId};
use crate::poly::{Poly, Rat};
use crate::symbols::{Sym, Symbols};
use proc_macro2::Span;
use std::collections::BTreeMap;
use syn::{BinOp, Expr, Lit, UnOp};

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

/// A value of the DSL.
#[derive(Clone, Debug)]
pub enum Val<S> {
    /// A scalar.
    Scalar(S),
    /// A column vector.
    Vector(Vec<S>),
    /// A matrix, by rows.
    Matrix(Vec<Vec<S>>),
    /// A reference to a geometric parameter (index into the parameter list).
    Param(usize),
}

impl<S> Val<S> {
    fn describe(&self) -> String {
        match self {
            Val::Scalar(_) => "a scalar".into(),
            Val::Vector(v) => format!("a {}-vector", v.len()),
            Val::Matrix(m) => format!(
                "a {}×{} matrix",
                m.len(),
                m.first().map(|r| r.len()).unwrap_or(0)
            ),
            Val::Param(_) => "a geometric parameter".into(),
        }
    }
}

/// A declared unknown parameter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Param {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: ParamKind,
    /// Offset of its first component in λ.
    pub offset: usize,
}

/// A declared measured signal.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Measured {
    /// Name.
    pub name: String,
    /// Offset of its first component in the measured vector `s`.
    pub offset: usize,
    /// Number of scalar components (1 for a scalar).
    pub len: usize,
    /// Whether it is a scalar (as opposed to a vector of length 1).
    pub scalar: bool,
}

/// What part of a feature is being evaluated.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Mode {
    /// A measured signal: only image quantities.
    Measured,
    /// `let` and `output`: the model.
    Model,
}

/// Which camera-coordinate formula to use.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Frame {
    /// `x_c = Rᵀ x − c` (what the generator differentiates).
    Symbolic,
    /// `x_c = Rᵀ (x − t)` (what the simulated camera computes).
    Numeric,
}

struct Env<'a, A: Algebra> {
    alg: &'a mut A,
    params: &'a [Param],
    names: BTreeMap<String, Val<A::S>>,
    mode: Mode,
    frame: Frame,
}

fn s_of<S: Clone>(v: &Val<S>, span: Span, what: &str) -> Result<S> {
    match v {
        Val::Scalar(s) => Ok(s.clone()),
        other => Err(Error::at(
            span,
            format!(
                "dimension mismatch: {what} needs a scalar, found {}",
                other.describe()
            ),
        )),
    }
}

impl<A: Algebra> Env<'_, A> {
    fn vec_of(
        &mut self,
        v: Val<A::S>,
        span: Span,
        n: Option<usize>,
        what: &str,
    ) -> Result<Vec<A::S>> {
        let v = match v {
            Val::Vector(v) => v,
            Val::Param(i) => self.param_vec(i),
            other => {
                return Err(Error::at(
                    span,
                    format!(
                        "dimension mismatch: {what} needs a vector, found {}",
                        other.describe()
                    ),
                ))
            }
        };
        if let Some(n) = n {
            if v.len() != n {
                return Err(Error::at(
                    span,
                    format!(
                        "dimension mismatch: {what} needs a {n}-vector, found a {}-vector",
                        v.len()
                    ),
                ));
            }
        }
        Ok(v)
    }

    fn param_vec(&mut self, i: usize) -> Vec<A::S> {
        let p = &self.params[i];
        (0..p.kind.len())
            .map(|k| self.alg.sym(Sym::Lambda(p.offset + k)))
            .collect()
    }

    fn zero(&mut self) -> A::S {
        self.alg.constant(Rat::ZERO)
    }

    fn k_matrix(&mut self, inv: bool) -> Vec<Vec<A::S>> {
        (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| {
                        if i > j {
                            self.alg.constant(Rat::ZERO)
                        } else if i == 2 {
                            self.alg.constant(Rat::ONE)
                        } else if inv {
                            self.alg.sym(Sym::Kinv(i, j))
                        } else {
                            self.alg.sym(Sym::K(i, j))
                        }
                    })
                    .collect()
            })
            .collect()
    }

    fn rot_t_times(&mut self, v: &[A::S]) -> Vec<A::S> {
        // Rᵀ v: component i = Σ_j R[j][i] v_j
        (0..3)
            .map(|i| {
                let mut acc = self.zero();
                for (j, vj) in v.iter().enumerate() {
                    let r = self.alg.sym(Sym::R(j, i));
                    let t = self.alg.mul(&r, vj);
                    acc = self.alg.add(&acc, &t);
                }
                acc
            })
            .collect()
    }

    fn cross(&mut self, a: &[A::S], b: &[A::S]) -> Vec<A::S> {
        let c = |s: &mut Self, i: usize, j: usize| {
            let x = s.alg.mul(&a[i], &b[j]);
            let y = s.alg.mul(&a[j], &b[i]);
            s.alg.sub(&x, &y)
        };
        vec![c(self, 1, 2), c(self, 2, 0), c(self, 0, 1)]
    }

    fn dot(&mut self, a: &[A::S], b: &[A::S]) -> A::S {
        let mut acc = self.zero();
        for (x, y) in a.iter().zip(b) {
            let t = self.alg.mul(x, y);
            acc = self.alg.add(&acc, &t);
        }
        acc
    }

    fn matvec(&mut self, m: &[Vec<A::S>], v: &[A::S]) -> Vec<A::S> {
        m.iter().map(|row| self.dot(row, v)).collect()
    }

    /// Camera coordinates of a parameter.
    fn cam(&mut self, i: usize) -> Vec<A::S> {
        let kind = self.params[i].kind;
        let lam = self.param_vec(i);
        let syms_t: Vec<A::S> = (0..3).map(|k| self.alg.sym(Sym::T(k))).collect();
        match kind {
            ParamKind::Point => match self.frame {
                Frame::Symbolic => {
                    let rx = self.rot_t_times(&lam);
                    (0..3)
                        .map(|k| {
                            let c = self.alg.sym(Sym::C(k));
                            self.alg.sub(&rx[k], &c)
                        })
                        .collect()
                }
                Frame::Numeric => {
                    let d: Vec<A::S> = (0..3).map(|k| self.alg.sub(&lam[k], &syms_t[k])).collect();
                    self.rot_t_times(&d)
                }
            },
            ParamKind::Direction => self.rot_t_times(&lam),
            ParamKind::Line => {
                let uc = self.rot_t_times(&lam[..3]);
                let mc = match self.frame {
                    Frame::Symbolic => {
                        let rm = self.rot_t_times(&lam[3..]);
                        let c: Vec<A::S> = (0..3).map(|k| self.alg.sym(Sym::C(k))).collect();
                        let cxu = self.cross(&c, &uc);
                        (0..3)
                            .map(|k| self.alg.sub(&rm[k], &cxu[k]))
                            .collect::<Vec<_>>()
                    }
                    Frame::Numeric => {
                        let txu = self.cross(&syms_t, &lam[..3]);
                        let d: Vec<A::S> =
                            (0..3).map(|k| self.alg.sub(&lam[3 + k], &txu[k])).collect();
                        self.rot_t_times(&d)
                    }
                };
                uc.into_iter().chain(mc).collect()
            }
        }
    }

    fn param_arg(&self, v: &Val<A::S>, span: Span, f: &str, kinds: &[ParamKind]) -> Result<usize> {
        match v {
            Val::Param(i) if kinds.contains(&self.params[*i].kind) => Ok(*i),
            Val::Param(i) => Err(Error::at(
                span,
                format!(
                    "`{f}` needs a parameter of kind {}, but `{}` is a {}",
                    kinds
                        .iter()
                        .map(|k| format!("`{}`", k.name()))
                        .collect::<Vec<_>>()
                        .join(" or "),
                    self.params[*i].name,
                    self.params[*i].kind.name()
                ),
            )),
            other => Err(Error::at(
                span,
                format!(
                    "`{f}` needs a geometric parameter (declared with `param`), found {}",
                    other.describe()
                ),
            )),
        }
    }

    fn measured_only(&self, f: &str, span: Span) -> Result<()> {
        if self.mode == Mode::Measured {
            Ok(())
        } else if matches!(f, "norm" | "normalize" | "sqrt") {
            // polynomial algebra reports the real reason; numeric observe must agree
            Err(Error::at(
                span,
                format!("`{f}` of the geometry is not polynomial"),
            )
            .help(
                "use a measured unit vector instead, e.g. `measured d = normalize(image(x1) - image(x2));` \
                 and `dot(d, v)` for the length of v (paper eq. 35)",
            ))
        } else {
            Err(Error::at(
                span,
                format!(
                    "`{f}` is an image measurement and can only be used in a `measured` signal"
                ),
            )
            .help(format!(
                "declare `measured NAME = ...{f}(...)...;` and use NAME here"
            )))
        }
    }

    fn eval(&mut self, e: &Expr) -> Result<Val<A::S>> {
        let span = span_of(e);
        match e {
            Expr::Paren(p) => self.eval(&p.expr),
            Expr::Group(g) => self.eval(&g.expr),
            Expr::Lit(l) => Ok(Val::Scalar(self.alg.constant(lit_rat(&l.lit, span)?))),
            Expr::Path(p) => {
                let id = p.path.get_ident().ok_or_else(|| {
                    Error::at(span, "expected a plain name").help("paths like `a::b` are not part of the DSL")
                })?;
                self.lookup(&id.to_string(), span)
            }
            Expr::Unary(u) => {
                let v = self.eval(&u.expr)?;
                match u.op {
                    UnOp::Neg(_) => self.map(v, span, |alg, s| alg.neg(s)),
                    _ => Err(Error::at(span, "only unary minus is supported")),
                }
            }
            Expr::Binary(b) => {
                let l = self.eval(&b.left)?;
                let r = self.eval(&b.right)?;
                self.binary(&b.op, l, r, span)
            }
            Expr::Field(f) => {
                let v = self.eval(&f.base)?;
                let idx = match &f.member {
                    syn::Member::Named(n) => match n.to_string().as_str() {
                        "x" => 0,
                        "y" => 1,
                        "z" => 2,
                        other => {
                            return Err(Error::at(
                                n.span(),
                                format!("unknown component `.{other}`: use `.x`, `.y`, `.z` or `[i]`"),
                            ))
                        }
                    },
                    syn::Member::Unnamed(i) => i.index as usize,
                };
                let v = self.vec_of(v, span, None, "a component access")?;
                v.get(idx).cloned().map(Val::Scalar).ok_or_else(|| {
                    Error::at(span, format!("dimension mismatch: component {idx} of a {}-vector", v.len()))
                })
            }
            Expr::Index(ix) => {
                let v = self.eval(&ix.expr)?;
                let v = self.vec_of(v, span, None, "indexing")?;
                match &*ix.index {
                    Expr::Range(r) => {
                        let a = r.start.as_deref().map(usize_lit).transpose()?.unwrap_or(0);
                        let b = r.end.as_deref().map(usize_lit).transpose()?.unwrap_or(v.len());
                        let b = if matches!(r.limits, syn::RangeLimits::Closed(_)) { b + 1 } else { b };
                        if a >= b || b > v.len() {
                            return Err(Error::at(
                                span,
                                format!("dimension mismatch: range {a}..{b} of a {}-vector", v.len()),
                            ));
                        }
                        Ok(Val::Vector(v[a..b].to_vec()))
                    }
                    i => {
                        let k = usize_lit(i)?;
                        v.get(k).cloned().map(Val::Scalar).ok_or_else(|| {
                            Error::at(span, format!("dimension mismatch: index {k} of a {}-vector", v.len()))
                        })
                    }
                }
            }
            Expr::Array(a) => {
                let mut out = Vec::new();
                for el in &a.elems {
                    let v = self.eval(el)?;
                    out.push(s_of(&v, span_of(el), "a vector element")?);
                }
                Ok(Val::Vector(out))
            }
            Expr::Call(c) => {
                let name = match &*c.func {
                    Expr::Path(p) => p.path.get_ident().map(|i| i.to_string()),
                    _ => None,
                }
                .ok_or_else(|| Error::at(span, "expected a built-in function name"))?;
                let takes_param = matches!(name.as_str(), "image" | "image_line" | "image_dir" | "cam");
                let mut args = Vec::new();
                for a in &c.args {
                    let direct = match a {
                        Expr::Path(p) if takes_param => p
                            .path
                            .get_ident()
                            .and_then(|id| self.params.iter().position(|q| *id == q.name)),
                        _ => None,
                    };
                    let v = match direct {
                        Some(i) => Val::Param(i),
                        None => self.eval(a)?,
                    };
                    args.push((v, span_of(a)));
                }
                self.call(&name, args, span)
            }
            Expr::MethodCall(m) => Err(Error::at(
                m.method.span(),
                format!("method calls are not supported: write `{}(v, ...)`", m.method),
            )),
            _ => Err(Error::at(span, "this expression is not part of the feature DSL").help(
                "use numbers, names, + - * /, built-in calls, `v.x`, `v[i]`, `v[a..b]` and `[a, b]`",
            )),
        }
    }

    fn lookup(&mut self, name: &str, span: Span) -> Result<Val<A::S>> {
        if let Some(v) = self.names.get(name) {
            return Ok(v.clone());
        }
        if let Some(i) = self.params.iter().position(|p| p.name == name) {
            if self.mode == Mode::Measured {
                return Err(Error::at(
                    span,
                    format!(
                        "measured signal uses the geometry `{name}` directly, which the camera cannot see"
                    ),
                )
                .help(format!(
                    "compute measured signals from image quantities: `image({name})`, `image_line({name})` or `image_dir({name})`"
                )));
            }
            return Ok(Val::Param(i));
        }
        match name {
            "K" => return Ok(Val::Matrix(self.k_matrix(false))),
            "Kinv" => return Ok(Val::Matrix(self.k_matrix(true))),
            _ => {}
        }
        let mut known: Vec<&str> = self.names.keys().map(String::as_str).collect();
        known.extend(self.params.iter().map(|p| p.name.as_str()));
        known.extend(["K", "Kinv"]);
        Err(Error::at(span, format!("unknown name `{name}`"))
            .help(format!("names in scope here: {}", known.join(", "))))
    }

    fn map(
        &mut self,
        v: Val<A::S>,
        span: Span,
        f: impl Fn(&mut A, &A::S) -> A::S,
    ) -> Result<Val<A::S>> {
        Ok(match v {
            Val::Scalar(s) => Val::Scalar(f(self.alg, &s)),
            Val::Vector(v) => Val::Vector(v.iter().map(|s| f(self.alg, s)).collect()),
            Val::Matrix(m) => Val::Matrix(
                m.iter()
                    .map(|r| r.iter().map(|s| f(self.alg, s)).collect())
                    .collect(),
            ),
            Val::Param(i) => {
                let v = self.param_vec(i);
                let _ = span;
                Val::Vector(v.iter().map(|s| f(self.alg, s)).collect())
            }
        })
    }

    fn binary(&mut self, op: &BinOp, l: Val<A::S>, r: Val<A::S>, span: Span) -> Result<Val<A::S>> {
        let l = self.deparam(l);
        let r = self.deparam(r);
        match op {
            BinOp::Add(_) | BinOp::Sub(_) => {
                let sub = matches!(op, BinOp::Sub(_));
                let f = |alg: &mut A, a: &A::S, b: &A::S| if sub { alg.sub(a, b) } else { alg.add(a, b) };
                match (l, r) {
                    (Val::Scalar(a), Val::Scalar(b)) => Ok(Val::Scalar(f(self.alg, &a, &b))),
                    (Val::Vector(a), Val::Vector(b)) if a.len() == b.len() => Ok(Val::Vector(
                        a.iter().zip(&b).map(|(x, y)| f(self.alg, x, y)).collect(),
                    )),
                    (l, r) => Err(Error::at(
                        span,
                        format!(
                            "dimension mismatch: cannot {} {} and {}",
                            if sub { "subtract" } else { "add" },
                            l.describe(),
                            r.describe()
                        ),
                    )),
                }
            }
            BinOp::Mul(_) => match (l, r) {
                (Val::Scalar(a), Val::Scalar(b)) => Ok(Val::Scalar(self.alg.mul(&a, &b))),
                (Val::Scalar(a), Val::Vector(v)) | (Val::Vector(v), Val::Scalar(a)) => {
                    Ok(Val::Vector(v.iter().map(|x| self.alg.mul(&a, x)).collect()))
                }
                (Val::Scalar(a), Val::Matrix(m)) | (Val::Matrix(m), Val::Scalar(a)) => Ok(Val::Matrix(
                    m.iter().map(|r| r.iter().map(|x| self.alg.mul(&a, x)).collect()).collect(),
                )),
                (Val::Matrix(m), Val::Vector(v)) if m.first().map(|r| r.len()) == Some(v.len()) => {
                    Ok(Val::Vector(self.matvec(&m, &v)))
                }
                (Val::Matrix(a), Val::Matrix(b)) if a.first().map(|r| r.len()) == Some(b.len()) => {
                    let cols = b.first().map(|r| r.len()).unwrap_or(0);
                    let mut out = Vec::new();
                    for row in &a {
                        let mut orow = Vec::new();
                        for j in 0..cols {
                            let col: Vec<A::S> = b.iter().map(|r| r[j].clone()).collect();
                            orow.push(self.dot(row, &col));
                        }
                        out.push(orow);
                    }
                    Ok(Val::Matrix(out))
                }
                (l, r) => Err(Error::at(
                    span,
                    format!(
                        "dimension mismatch: cannot multiply {} by {} (use `dot(a, b)` for vectors)",
                        l.describe(),
                        r.describe()
                    ),
                )),
            },
            BinOp::Div(_) => {
                let b = s_of(&r, span, "the divisor")?;
                match l {
                    Val::Scalar(a) => Ok(Val::Scalar(self.alg.div(&a, &b, span)?)),
                    Val::Vector(v) => {
                        let mut out = Vec::new();
                        for x in &v {
                            out.push(self.alg.div(x, &b, span)?);
                        }
                        Ok(Val::Vector(out))
                    }
                    other => Err(Error::at(span, format!("cannot divide {}", other.describe()))),
                }
            }
            _ => Err(Error::at(span, "only + - * / are supported")),
        }
    }

    fn deparam(&mut self, v: Val<A::S>) -> Val<A::S> {
        match v {
            Val::Param(i) => Val::Vector(self.param_vec(i)),
            v => v,
        }
    }

    fn call(&mut self, f: &str, args: Vec<(Val<A::S>, Span)>, span: Span) -> Result<Val<A::S>> {
        let arity = |n: usize| -> Result<()> {
            if args.len() == n {
                Ok(())
            } else {
                Err(Error::at(
                    span,
                    format!("`{f}` takes {n} argument(s), found {}", args.len()),
                ))
            }
        };
        match f {
            "cam" => {
                arity(1)?;
                if self.mode == Mode::Measured {
                    return Err(Error::at(
                        span,
                        "a measured signal cannot use `cam(...)`: camera coordinates need the depth, which the image does not show",
                    )
                    .help("use `image(x)` (pixels), `image_line(l)` or `image_dir(u)`"));
                }
                let i = self.param_arg(&args[0].0, args[0].1, f, &[ParamKind::Point, ParamKind::Direction, ParamKind::Line])?;
                Ok(Val::Vector(self.cam(i)))
            }
            "image" | "image_line" | "image_dir" => {
                arity(1)?;
                self.measured_only(f, span)?;
                let kind = match f {
                    "image" => ParamKind::Point,
                    "image_line" => ParamKind::Line,
                    _ => ParamKind::Direction,
                };
                let i = self.param_arg(&args[0].0, args[0].1, f, &[kind])?;
                let c = self.cam(i);
                Ok(Val::Vector(match kind {
                    ParamKind::Point => {
                        let p = self.proj(&c);
                        let mut out = Vec::new();
                        for x in &p {
                            out.push(self.alg.div(x, &c[2], span)?);
                        }
                        out
                    }
                    ParamKind::Line => {
                        let ki = self.k_matrix(true);
                        let kit: Vec<Vec<A::S>> =
                            (0..3).map(|i| (0..3).map(|j| ki[j][i].clone()).collect()).collect();
                        self.matvec(&kit, &c[3..])
                    }
                    ParamKind::Direction => c[..2].to_vec(),
                }))
            }
            "proj" => {
                arity(1)?;
                let v = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`proj`")?;
                Ok(Val::Vector(self.proj(&v)))
            }
            "xy" => {
                arity(1)?;
                let v = self.vec_of(args[0].0.clone(), args[0].1, None, "`xy`")?;
                if v.len() < 2 {
                    return Err(Error::at(args[0].1, "dimension mismatch: `xy` needs at least 2 components"));
                }
                Ok(Val::Vector(v[..2].to_vec()))
            }
            "dir" | "moment" => {
                arity(1)?;
                let v = self.vec_of(args[0].0.clone(), args[0].1, Some(6), &format!("`{f}`"))?;
                Ok(Val::Vector(if f == "dir" { v[..3].to_vec() } else { v[3..].to_vec() }))
            }
            "dot" => {
                arity(2)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, None, "`dot`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(a.len()), "`dot` (same length as the first)")?;
                Ok(Val::Scalar(self.dot(&a, &b)))
            }
            "cross" => {
                arity(2)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`cross`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(3), "`cross`")?;
                Ok(Val::Vector(self.cross(&a, &b)))
            }
            "cross2" => {
                arity(2)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(2), "`cross2`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(2), "`cross2`")?;
                let x = self.alg.mul(&a[0], &b[1]);
                let y = self.alg.mul(&a[1], &b[0]);
                Ok(Val::Scalar(self.alg.sub(&x, &y)))
            }
            "det3" => {
                arity(3)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`det3`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(3), "`det3`")?;
                let c = self.vec_of(args[2].0.clone(), args[2].1, Some(3), "`det3`")?;
                let bxc = self.cross(&b, &c);
                Ok(Val::Scalar(self.dot(&a, &bxc)))
            }
            "det" | "transpose" => {
                arity(1)?;
                let m = match &args[0].0 {
                    Val::Matrix(m) if m.len() == 3 && m.iter().all(|r| r.len() == 3) => m.clone(),
                    other => {
                        return Err(Error::at(
                            args[0].1,
                            format!("dimension mismatch: `{f}` needs a 3×3 matrix, found {}", other.describe()),
                        ))
                    }
                };
                if f == "transpose" {
                    return Ok(Val::Matrix(
                        (0..3).map(|i| (0..3).map(|j| m[j][i].clone()).collect()).collect(),
                    ));
                }
                let cols: Vec<Vec<A::S>> = (0..3).map(|j| (0..3).map(|i| m[i][j].clone()).collect()).collect();
                let bxc = self.cross(&cols[1], &cols[2]);
                Ok(Val::Scalar(self.dot(&cols[0], &bxc)))
            }
            "sum" | "prod" => {
                if args.is_empty() {
                    return Err(Error::at(span, format!("`{f}` needs at least one argument")));
                }
                let mut it = args.into_iter();
                let (first, _) = it.next().expect("non-empty");
                let mut acc = self.deparam(first);
                for (v, sp) in it {
                    let op: BinOp = if f == "sum" {
                        BinOp::Add(Default::default())
                    } else {
                        BinOp::Mul(Default::default())
                    };
                    acc = self.binary(&op, acc, v, sp)?;
                }
                Ok(acc)
            }
            "vec" => {
                let mut out = Vec::new();
                for (v, sp) in &args {
                    out.push(s_of(v, *sp, "`vec`")?);
                }
                Ok(Val::Vector(out))
            }
            "norm" | "normalize" | "sqrt" => {
                arity(1)?;
                self.measured_only(f, span)?;
                if f == "sqrt" {
                    let s = s_of(&args[0].0, args[0].1, "`sqrt`")?;
                    return Ok(Val::Scalar(self.alg.sqrt(&s, span)?));
                }
                let v = self.vec_of(args[0].0.clone(), args[0].1, None, &format!("`{f}`"))?;
                let n2 = self.dot(&v, &v);
                let n = self.alg.sqrt(&n2, span)?;
                if f == "norm" {
                    return Ok(Val::Scalar(n));
                }
                let mut out = Vec::new();
                for x in &v {
                    out.push(self.alg.div(x, &n, span)?);
                }
                Ok(Val::Vector(out))
            }
            other => Err(Error::at(span, format!("unknown function `{other}`")).help(
                "built-ins: cam, proj, xy, dir, moment, dot, cross, cross2, det3, det, transpose, \
                 sum, prod, vec; in measured signals also image, image_line, image_dir, norm, normalize, sqrt",
            )),
        }
    }

    fn proj(&mut self, v: &[A::S]) -> Vec<A::S> {
        let k = self.k_matrix(false);
        self.matvec(&k[..2], v)
    }
}

fn lit_rat(l: &Lit, span: Span) -> Result<Rat> {
    let text = match l {
        Lit::Int(i) => i.base10_digits().to_string(),
        Lit::Float(f) => f.base10_digits().to_string(),
        _ => return Err(Error::at(span, "only numeric literals are allowed")),
    };
    parse_decimal(&text)
        .ok_or_else(|| Error::at(span, format!("cannot read the number `{text}` exactly")))
}

/// Parse a decimal literal (`12`, `0.25`, `1e-3`) into an exact rational.
pub fn parse_decimal(t: &str) -> Option<Rat> {
    let (mant, exp) = match t.find(['e', 'E']) {
        Some(i) => (&t[..i], t[i + 1..].parse::<i32>().ok()?),
        None => (t, 0),
    };
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    let digits = format!("{int}{frac}");
    let n: i128 = digits.parse().ok()?;
    let e = exp - frac.len() as i32;
    if e.unsigned_abs() > 30 {
        return None;
    }
    let p = 10i128.pow(e.unsigned_abs());
    Some(if e >= 0 {
        Rat::int(n * p)
    } else {
        Rat::new(n, p)
    })
}

fn usize_lit(e: &Expr) -> Result<usize> {
    match e {
        Expr::Lit(syn::ExprLit {
            lit: Lit::Int(i), ..
        }) => i
            .base10_parse::<usize>()
            .map_err(|_| Error::at(i.span(), "expected a small non-negative integer")),
        _ => Err(Error::at(span_of(e), "an index must be an integer literal")),
    }
}

/// One output row `y_i = p_i / z_i`.
#[derive(Clone, Debug)]
pub struct Row<S> {
    /// Name of the output this row belongs to, with the component index when vector-valued.
    pub name: String,
    /// Numerator.
    pub p: S,
    /// Generalized depth.
    pub z: S,
    /// Where the output is declared.
    pub span: Span,
}

/// A feature evaluated in both algebras.
#[derive(Clone, Debug)]
pub struct Model {
    /// The feature's name.
    pub name: String,
    /// Its doc comment.
    pub doc: String,
    /// Unknown parameters, in declaration order.
    pub params: Vec<Param>,
    /// Measured signals, in declaration order.
    pub measured: Vec<Measured>,
    /// The variable layout.
    pub syms: Symbols,
    /// Symbolic rows (polynomials in λ and the known quantities).
    pub rows: Vec<Row<Poly>>,
    /// Numeric expressions of the true camera: `y`, `s`, `z` from (R, t, K, λ).
    pub observe: Dag,
    /// Roots in `observe`: the feature values `y_i`.
    pub observe_y: Vec<NodeId>,
    /// Roots in `observe`: the measured scalars.
    pub observe_s: Vec<NodeId>,
    /// Roots in `observe`: the generalized depths `z_i`.
    pub observe_z: Vec<NodeId>,
    /// Roots in `observe`: pixel coordinates and camera depth `(u, v, cz)`
    /// of every point parameter, in parameter order (for field-of-view checks).
    pub observe_points: Vec<[NodeId; 3]>,
}

fn split_output(e: &Expr) -> (&Expr, Option<&Expr>) {
    match e {
        Expr::Binary(b) if matches!(b.op, BinOp::Div(_)) => (&b.left, Some(&b.right)),
        Expr::Paren(p) => split_output(&p.expr),
        _ => (e, None),
    }
}

/// How a pass binds the value of the i-th measured signal.
type MeasuredFn<'f, 'e, A> =
    dyn FnMut(&mut Env<'e, A>, usize, &Expr) -> Result<Val<<A as Algebra>::S>> + 'f;

fn run_items<'e, A: Algebra>(
    def: &FeatureDef,
    env: &mut Env<'e, A>,
    measured_vals: &mut MeasuredFn<'_, 'e, A>,
) -> Result<Vec<Row<A::S>>> {
    let mut rows = Vec::new();
    let mut mi = 0;
    for item in &def.items {
        match item {
            Item::Param { .. } => {}
            Item::Measured { name, expr } => {
                env.mode = Mode::Measured;
                let v = measured_vals(env, mi, expr)?;
                mi += 1;
                env.mode = Mode::Model;
                env.names.insert(name.to_string(), v);
            }
            Item::Let { name, expr } => {
                let v = env.eval(expr)?;
                env.names.insert(name.to_string(), v);
            }
            Item::Output { name, expr } => {
                let (pe, ze) = split_output(expr);
                let p = env.eval(pe)?;
                let p = env.deparam(p);
                let z = match ze {
                    Some(ze) => {
                        let z = env.eval(ze)?;
                        Some((env.deparam(z), span_of(ze)))
                    }
                    None => None,
                };
                let ps: Vec<A::S> = match p {
                    Val::Scalar(s) => vec![s],
                    Val::Vector(v) => v,
                    other => {
                        return Err(Error::at(
                            span_of(pe),
                            format!(
                                "an output must be a scalar or a vector, found {}",
                                other.describe()
                            ),
                        ))
                    }
                };
                let zs: Vec<A::S> = match z {
                    None => vec![env.alg.constant(Rat::ONE); ps.len()],
                    Some((Val::Scalar(s), _)) => vec![s; ps.len()],
                    Some((Val::Vector(v), _)) if v.len() == ps.len() => v,
                    Some((other, sp)) => {
                        return Err(Error::at(
                            sp,
                            format!(
                                "dimension mismatch: the depth of a {}-row output must be a scalar or a {}-vector, found {}",
                                ps.len(),
                                ps.len(),
                                other.describe()
                            ),
                        ))
                    }
                };
                let n = ps.len();
                for (k, (p, z)) in ps.into_iter().zip(zs).enumerate() {
                    let rname = if n == 1 {
                        name.to_string()
                    } else {
                        format!("{name}[{k}]")
                    };
                    rows.push(Row {
                        name: rname,
                        p,
                        z,
                        span: name.span(),
                    });
                }
            }
        }
    }
    Ok(rows)
}

/// Check the declarations and evaluate a feature into a [`Model`].
pub fn build(def: &FeatureDef) -> Result<Model> {
    let name = def.name.to_string();
    if name.starts_with(char::is_uppercase) || name == "self" || name == "crate" {
        return Err(Error::at(
            def.name.span(),
            format!("feature name `{name}` must be a lowercase identifier (it names a module)"),
        ));
    }
    // declarations
    let mut params: Vec<Param> = Vec::new();
    let mut seen: BTreeMap<String, Span> = BTreeMap::new();
    let reserved = ["K", "Kinv", "pi"];
    for item in &def.items {
        let id = match item {
            Item::Param { name, .. }
            | Item::Measured { name, .. }
            | Item::Let { name, .. }
            | Item::Output { name, .. } => name,
        };
        let s = id.to_string();
        if reserved.contains(&s.as_str()) {
            return Err(Error::at(
                id.span(),
                format!("`{s}` is a reserved name (the intrinsics)"),
            )
            .help("choose another name"));
        }
        if seen.insert(s.clone(), id.span()).is_some() {
            return Err(Error::at(id.span(), format!("`{s}` is defined twice"))
                .help("every param, measured, let and output needs its own name"));
        }
        if let Item::Param { name, kind } = item {
            let offset = params.iter().map(|p| p.kind.len()).sum();
            params.push(Param {
                name: name.to_string(),
                kind: *kind,
                offset,
            });
        }
    }
    if params.is_empty() {
        return Err(
            Error::at(def.name.span(), "the feature declares no unknown geometry")
                .help("add e.g. `param x: point;`"),
        );
    }
    if !def.items.iter().any(|i| matches!(i, Item::Output { .. })) {
        return Err(Error::at(def.name.span(), "the feature has no `output`")
            .help("add `output y = P / Z;`"));
    }
    let nl = params.iter().map(|p| p.kind.len()).sum();

    // pass 1: numeric (observe), also yields the measured shapes and m
    let mut dalg = DagAlg {
        syms: Symbols { nl, ns: 0, m: 0 },
        dag: Dag::new(),
    };
    let mut measured: Vec<Measured> = Vec::new();
    let mut observe_s = Vec::new();
    let rows_num = {
        let mut env = Env {
            alg: &mut dalg,
            params: &params,
            names: BTreeMap::new(),
            mode: Mode::Model,
            frame: Frame::Numeric,
        };
        let mut mnames: Vec<String> = def
            .items
            .iter()
            .filter_map(|i| match i {
                Item::Measured { name, .. } => Some(name.to_string()),
                _ => None,
            })
            .collect();
        mnames.reverse();
        run_items(def, &mut env, &mut |env, _i, expr| {
            let v = env.eval(expr)?;
            let v = env.deparam(v);
            let (vals, scalar) = match &v {
                Val::Scalar(s) => (vec![*s], true),
                Val::Vector(v) => (v.clone(), false),
                other => {
                    return Err(Error::at(
                        span_of(expr),
                        format!(
                            "a measured signal must be a scalar or a vector, found {}",
                            other.describe()
                        ),
                    ))
                }
            };
            let offset = measured.iter().map(|m| m.len).sum();
            measured.push(Measured {
                name: mnames.pop().unwrap_or_default(),
                offset,
                len: vals.len(),
                scalar,
            });
            observe_s.extend(vals);
            Ok(v)
        })?
    };
    let ns = measured.iter().map(|m| m.len).sum();
    let m = rows_num.len();
    let syms = Symbols { nl, ns, m };

    // pass 2: symbolic
    let mut palg = PolyAlg { syms };
    let rows = {
        let mut env = Env {
            alg: &mut palg,
            params: &params,
            names: BTreeMap::new(),
            mode: Mode::Model,
            frame: Frame::Symbolic,
        };
        let meas = measured.clone();
        run_items(def, &mut env, &mut |env, i, _expr| {
            let mm = &meas[i];
            let vals: Vec<Poly> = (0..mm.len)
                .map(|k| env.alg.sym(Sym::S(mm.offset + k)))
                .collect();
            Ok(if mm.scalar {
                Val::Scalar(vals[0].clone())
            } else {
                Val::Vector(vals)
            })
        })?
    };
    for row in &rows {
        let item_span = row.span;
        for (what, poly) in [("p", &row.p), ("z", &row.z)] {
            if poly.depends_on(|v| syms.is_lambda(v)) {
                continue;
            }
            if what == "p" && row.z.depends_on(|v| syms.is_lambda(v)) {
                continue;
            }
            return Err(Error::at(
                item_span,
                format!(
                    "output `{}` does not depend on the unknown geometry",
                    row.name
                ),
            )
            .help("an output must involve at least one `param` (through `cam(...)`)"));
        }
        if row.z.is_zero() {
            return Err(Error::at(
                item_span,
                format!("the depth of output `{}` is identically zero", row.name),
            ));
        }
    }

    // observe roots
    let mut observe_y = Vec::new();
    let mut observe_z = Vec::new();
    for r in &rows_num {
        let y = dalg.div(&r.p, &r.z, Span::call_site())?;
        observe_y.push(y);
        observe_z.push(r.z);
    }
    let mut observe_points = Vec::new();
    {
        let mut env = Env {
            alg: &mut dalg,
            params: &params,
            names: BTreeMap::new(),
            mode: Mode::Model,
            frame: Frame::Numeric,
        };
        for (i, p) in params.iter().enumerate() {
            if p.kind == ParamKind::Point {
                let c = env.cam(i);
                let p = env.proj(&c);
                let u = env.alg.div(&p[0], &c[2], Span::call_site())?;
                let v = env.alg.div(&p[1], &c[2], Span::call_site())?;
                observe_points.push([u, v, c[2]]);
            }
        }
    }
    Ok(Model {
        name,
        doc: def.doc.clone(),
        params,
        measured,
        syms,
        rows,
        observe: dalg.dag,
        observe_y,
        observe_s,
        observe_z,
        observe_points,
    })
}
