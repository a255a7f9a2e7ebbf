//! Evaluation of a feature definition: from the DSL to `p_i`, `z_i`.
//!
//! The same walk over the DSL runs over three algebras:
//! - [`PolyAlg`]: exact polynomials in λ and the known quantities (R, c, K,
//!   K⁻¹, measured signals). Only polynomial operations are allowed, so a
//!   square root or a division by something that is not a number is an error
//!   here, with the location.
//! - [`DagAlg`]: numeric expressions of the true geometry (R, t, K, λ), used
//!   for `observe` (what the simulator's camera measures). Everything is
//!   allowed.
//! - [`LamAlg`]: polynomials in λ whose coefficients are expressions of the known
//!   quantities, products unexpanded ([`Factored`]): the structure the definition
//!   wrote, from which `compile` builds `z_hat` and `w_zeta` when that form is
//!   smaller than the one from the expanded polynomials.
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
mod algebra;
mod builtins;
mod env;
mod image;

pub use algebra::{Algebra, DagAlg, LamAlg, LamPoly, PolyAlg};
pub use builtins::{Arity, Builtin, Where, CONSTANTS};
pub use env::{parse_decimal, Val};
pub(crate) use image::inv_k;
pub use image::{ImageModel, NotImage};

use crate::dsl::{span_of, FeatureDef, Item, ParamKind};
use crate::error::{Error, Result};
use crate::expr::{Dag, NodeId};
use crate::poly::{Poly, Rat};
use crate::symbols::{Sym, Symbols};
use env::{Env, Frame, Mode};
use proc_macro2::Span;
use std::collections::BTreeMap;
use syn::{BinOp, Expr};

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

/// The output rows of a definition, and where each one's output is declared.
type Rows<S> = (Vec<Row<S>>, Vec<Span>);

/// One output row `y_i = p_i / z_i`.
#[derive(Clone, Debug)]
pub struct Row<S> {
    /// Name of the output this row belongs to, with the component index when vector-valued.
    pub name: String,
    /// Numerator.
    pub p: S,
    /// Generalized depth.
    pub z: S,
}

/// The rows `p_i`, `z_i` of the definition in a symbolic algebra (camera-frame
/// quantities as symbols, each measured signal its symbol `s_k`).
fn symbolic_rows<A: Algebra>(
    def: &FeatureDef,
    params: &[Param],
    measured: &[Measured],
    alg: &mut A,
) -> Result<Rows<A::S>> {
    let mut env = Env {
        alg,
        params,
        names: BTreeMap::new(),
        mode: Mode::Model,
        frame: Frame::Symbolic,
        image: None,
    };
    run_items(def, &mut env, &mut |env, i, _expr| {
        let mm = &measured[i];
        let vals: Vec<A::S> = (0..mm.len)
            .map(|k| env.alg.sym(Sym::S(mm.offset + k)))
            .collect();
        Ok(if mm.scalar {
            Val::Scalar(vals[0].clone())
        } else {
            Val::Vector(vals)
        })
    })
}

/// A feature evaluated in the algebras of the module docs.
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
    /// y and the measured signals from the images of the parameters (the generated
    /// `from_image`), or why the feature is not an image quantity ([`ImageModel`]).
    pub image: std::result::Result<ImageModel, NotImage>,
    /// The rows as the definition factors them ([`LamAlg`]: polynomials in λ whose
    /// coefficients keep the products of known quantities), for the functions whose
    /// factored form is smaller than the one from the expanded polynomials; `None` if
    /// that evaluation failed (the expanded form is used then).
    pub factored: Option<Factored>,
    /// The rows as expression DAGs over every variable, λ included (the definition's
    /// own structure, nothing expanded), for derivatives by reverse accumulation
    /// (`factored::adjoint`); `None` if that evaluation failed.
    pub lambda: Option<LambdaRows>,
}

/// The rows of a [`Model`] in the algebra [`DagAlg`] with λ as inputs.
#[derive(Clone, Debug)]
pub struct LambdaRows {
    /// The expressions of `p_i` and `z_i`.
    pub dag: Dag,
    /// `(p_i, z_i)` of each row.
    pub rows: Vec<(NodeId, NodeId)>,
}

/// The rows of a [`Model`] in the algebra [`LamAlg`].
#[derive(Clone, Debug)]
pub struct Factored {
    /// The coefficient expressions (over R, c, K, K⁻¹ and the measured signals).
    pub dag: Dag,
    /// `p_i` and `z_i` as polynomials in λ with coefficients in `dag`.
    pub rows: Vec<Row<LamPoly>>,
}

fn split_output(e: &Expr) -> (&Expr, Option<&Expr>) {
    match e {
        Expr::Binary(b) if matches!(b.op, BinOp::Div(_)) => (&b.left, Some(&b.right)),
        Expr::Paren(p) => split_output(&p.expr),
        _ => (e, None),
    }
}

/// The scalars of a measured signal's value and whether it is a scalar (not a vector of
/// length 1).
///
/// # Errors
/// A located error when the value is neither a scalar nor a vector.
fn measured_scalars<S: Clone>(v: &Val<S>, expr: &Expr) -> Result<(Vec<S>, bool)> {
    match v {
        Val::Scalar(s) => Ok((vec![s.clone()], true)),
        Val::Vector(v) => Ok((v.clone(), false)),
        other => Err(Error::at(
            span_of(expr),
            format!(
                "a measured signal must be a scalar or a vector, found {}",
                other.describe()
            ),
        )),
    }
}

/// How a pass binds the value of the i-th measured signal.
type MeasuredFn<'f, 'e, A> =
    dyn FnMut(&mut Env<'e, A>, usize, &Expr) -> Result<Val<<A as Algebra>::S>> + 'f;

fn run_items<'e, A: Algebra>(
    def: &FeatureDef,
    env: &mut Env<'e, A>,
    measured_vals: &mut MeasuredFn<'_, 'e, A>,
) -> Result<Rows<A::S>> {
    let mut rows = Vec::new();
    // where each row's output is declared
    let mut spans = Vec::new();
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
                    rows.push(Row { name: rname, p, z });
                    spans.push(name.span());
                }
            }
        }
        // the exact arithmetic's sticky flag (poly::Trouble), per item
        if let Some(t) = crate::poly::take_trouble() {
            return Err(trouble_at(item, t));
        }
    }
    Ok((rows, spans))
}

/// The located error of an exact-arithmetic [`Trouble`](crate::poly::Trouble)
/// while evaluating `item`.
fn trouble_at(item: &Item, t: crate::poly::Trouble) -> Error {
    let name = match item {
        Item::Param { name, .. }
        | Item::Measured { name, .. }
        | Item::Let { name, .. }
        | Item::Output { name, .. } => name,
    };
    Error::at(name.span(), format!("`{name}`: {}", t.message())).help(t.help())
}

/// Check the declarations and evaluate a feature into a [`Model`].
///
/// # Errors
/// A located [`Error`] for a bad declaration or expression, and for an exact
/// coefficient that overflows or an expansion past
/// [`MAX_TERMS`](crate::poly::MAX_TERMS) (at the item where it happened).
pub fn build(def: &FeatureDef) -> Result<Model> {
    // start with a clear flag: a trouble of an earlier, failed run is not ours
    let _ = crate::poly::take_trouble();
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
    let (rows_num, _) = {
        let mut env = Env {
            alg: &mut dalg,
            params: &params,
            names: BTreeMap::new(),
            mode: Mode::Model,
            frame: Frame::Numeric,
            image: None,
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
            let (vals, scalar) = measured_scalars(&v, expr)?;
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
    let (rows, spans) = symbolic_rows(def, &params, &measured, &mut PolyAlg { syms })?;
    // pass 3: symbolic, factored (the same items, λ expanded, the rest kept)
    let factored = {
        let mut lalg = LamAlg {
            syms,
            dag: Dag::new(),
        };
        symbolic_rows(def, &params, &measured, &mut lalg)
            .ok()
            .map(|(rows, _)| Factored {
                dag: lalg.dag,
                rows,
            })
    };
    // pass 4: symbolic, nothing expanded (λ as inputs too)
    let lambda = {
        let mut alg = DagAlg {
            syms,
            dag: Dag::new(),
        };
        symbolic_rows(def, &params, &measured, &mut alg)
            .ok()
            .map(|(rows, _)| LambdaRows {
                dag: alg.dag,
                rows: rows.iter().map(|r| (r.p, r.z)).collect(),
            })
    };
    for (row, &item_span) in rows.iter().zip(&spans) {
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
            image: None,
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
    let image = image::analyze(def, &params, syms);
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
        image,
        factored,
        lambda,
    })
}
