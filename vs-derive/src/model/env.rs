//! The interpreter: evaluates DSL expressions (names, operators, components,
//! indexing, arrays, calls) over an [`Algebra`]; the built-in functions are in
//! [`super::builtins`].
use super::algebra::Algebra;
use super::Param;
use crate::dsl::span_of;
use crate::error::{Error, Result};
use crate::poly::Rat;
use crate::symbols::Sym;
use proc_macro2::Span;
use std::collections::BTreeMap;
use syn::{BinOp, Expr, Lit, UnOp};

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
    pub(super) fn describe(&self) -> String {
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

/// What part of a feature is being evaluated.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Mode {
    /// A measured signal: only image quantities.
    Measured,
    /// `let` and `output`: the model.
    Model,
}

/// Which camera-coordinate formula to use.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Frame {
    /// `x_c = Rᵀ x − c` (what the generator differentiates).
    Symbolic,
    /// `x_c = Rᵀ (x − t)` (what the simulated camera computes).
    Numeric,
    /// `x_c` from the image of each parameter (its homogeneous pixel, image line or
    /// image direction) and what the image does not show ([`ImageLayout`]).
    Image,
}

/// Where the image frame ([`Frame::Image`]) finds its inputs, in the `λ` slots of its
/// algebra: the image of parameter `i` at slots `3i..3i + 3`, then per parameter a block
/// of what the image does not show (its base-frame coordinates, for a direct use of the
/// parameter; a line's direction, a direction's depth component), at `hidden[i]`.
pub(super) struct ImageLayout {
    /// Offset of each parameter's hidden block.
    pub(super) hidden: Vec<usize>,
    /// Hidden quantities are the constant 0 (the emitted function) instead of inputs
    /// (the invariance check).
    pub(super) zero_hidden: bool,
}

pub(super) struct Env<'a, A: Algebra> {
    pub(super) alg: &'a mut A,
    pub(super) params: &'a [Param],
    pub(super) names: BTreeMap<String, Val<A::S>>,
    pub(super) mode: Mode,
    pub(super) frame: Frame,
    /// The inputs of [`Frame::Image`] (`None` in the other frames).
    pub(super) image: Option<ImageLayout>,
}

pub(super) fn s_of<S: Clone>(v: &Val<S>, span: Span, what: &str) -> Result<S> {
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
    pub(super) fn vec_of(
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

    pub(super) fn param_vec(&mut self, i: usize) -> Vec<A::S> {
        if self.frame == Frame::Image {
            // the base-frame coordinates are not in the image: unknowns of their own
            return (0..self.params[i].kind.len())
                .map(|k| self.hidden(i, k))
                .collect();
        }
        let p = &self.params[i];
        (0..p.kind.len())
            .map(|k| self.alg.sym(Sym::Lambda(p.offset + k)))
            .collect()
    }

    /// Component `k` of parameter `i`'s image (a homogeneous 3-vector, [`Frame::Image`]).
    pub(super) fn image_in(&mut self, i: usize, k: usize) -> A::S {
        self.alg.sym(Sym::Lambda(3 * i + k))
    }

    /// Hidden quantity `k` of parameter `i` ([`ImageLayout`]): an input, or 0.
    pub(super) fn hidden(&mut self, i: usize, k: usize) -> A::S {
        match &self.image {
            Some(l) if !l.zero_hidden => {
                let at = l.hidden[i] + k;
                self.alg.sym(Sym::Lambda(at))
            }
            _ => self.zero(),
        }
    }

    pub(super) fn zero(&mut self) -> A::S {
        self.alg.constant(Rat::ZERO)
    }

    pub(super) fn eval(&mut self, e: &Expr) -> Result<Val<A::S>> {
        crate::limits::recursion(|| self.eval_here(e))
    }

    /// A chain `a ∘ b ∘ c ∘ …` of binary operators (a left-deep tree) in a loop:
    /// its length is not a recursion depth. Every node of the chain starts
    /// where its leftmost operand does, so that one span locates them all.
    fn eval_chain(&mut self, top: &syn::ExprBinary) -> Result<Val<A::S>> {
        let mut spine = vec![top];
        let mut first = &*top.left;
        while let Expr::Binary(b) = first {
            spine.push(b);
            first = &*b.left;
        }
        let span = span_of(first);
        let mut acc = self.eval(first)?;
        for b in spine.into_iter().rev() {
            let r = self.eval(&b.right)?;
            acc = self.binary(&b.op, acc, r, span)?;
        }
        Ok(acc)
    }

    fn eval_here(&mut self, e: &Expr) -> Result<Val<A::S>> {
        if let Expr::Binary(b) = e {
            return self.eval_chain(b);
        }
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
                let takes_param = super::builtins::Builtin::named(&name).is_some_and(|b| b.takes_param());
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

    pub(super) fn lookup(&mut self, name: &str, span: Span) -> Result<Val<A::S>> {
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
        known.extend(super::builtins::CONSTANTS);
        Err(Error::at(span, format!("unknown name `{name}`"))
            .help(format!("names in scope here: {}", known.join(", "))))
    }

    pub(super) fn map(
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

    pub(super) fn binary(
        &mut self,
        op: &BinOp,
        l: Val<A::S>,
        r: Val<A::S>,
        span: Span,
    ) -> Result<Val<A::S>> {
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

    pub(super) fn deparam(&mut self, v: Val<A::S>) -> Val<A::S> {
        match v {
            Val::Param(i) => Val::Vector(self.param_vec(i)),
            v => v,
        }
    }
}

pub(super) fn lit_rat(l: &Lit, span: Span) -> Result<Rat> {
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
        Rat::int(n.checked_mul(p)?)
    } else {
        Rat::new(n, p)
    })
}

pub(super) fn usize_lit(e: &Expr) -> Result<usize> {
    match e {
        Expr::Lit(syn::ExprLit {
            lit: Lit::Int(i), ..
        }) => i
            .base10_parse::<usize>()
            .map_err(|_| Error::at(i.span(), "expected a small non-negative integer")),
        _ => Err(Error::at(span_of(e), "an index must be an integer literal")),
    }
}
