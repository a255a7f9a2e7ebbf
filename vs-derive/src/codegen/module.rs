//! Rendering of a [`Compiled`] feature as a Rust module.
//!
//! Each feature becomes `pub mod NAME { ... }` with its constants, fixed-size
//! functions (inputs by reference, outputs by value, no heap, no panic on
//! finite input) and, when a runtime path is given, an implementation of the
//! runtime's `Feature` trait on the unit struct `Feature`.
use super::body;
use crate::compile::{Compiled, Function, FunctionKind, Input};
use crate::poly::Var;
use crate::symbols::{Sym, Symbols};
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote, ToTokens};

fn lit(n: usize) -> proc_macro2::Literal {
    proc_macro2::Literal::usize_unsuffixed(n)
}

fn render_var(syms: &Symbols, kind: FunctionKind) -> impl Fn(Var) -> syn::Expr + '_ {
    move |v: Var| {
        let (name, idx): (&str, &[usize]) = match syms.sym(v) {
            // `from_image` reads its λ slots as the images of the parameters
            Sym::Lambda(i) if kind == FunctionKind::FromImage => ("image", &[i / 3, i % 3]),
            Sym::Lambda(i) => ("lambda", &[i]),
            Sym::R(i, j) => ("r", &[i, j]),
            Sym::C(i) => ("c", &[i]),
            Sym::T(i) => ("t", &[i]),
            Sym::K(i, j) => ("k", &[i, j]),
            Sym::Kinv(i, j) => ("ki", &[i, j]),
            Sym::S(i) => ("s", &[i]),
            Sym::Y(i) => ("y", &[i]),
            Sym::Dy(i) => ("dy", &[i]),
            Sym::B(i) => ("b", &[i]),
            Sym::Theta(i) => ("theta", &[i]),
            Sym::Xi(i) => ("xi", &[i]),
        };
        indexed(name, idx)
    }
}

/// `name[i][j]…` as a syntax tree.
fn indexed(name: &str, idx: &[usize]) -> syn::Expr {
    let path = syn::Expr::Path(syn::ExprPath {
        attrs: Vec::new(),
        qself: None,
        path: Ident::new(name, Span::call_site()).into(),
    });
    idx.iter().fold(path, |e, &i| {
        syn::Expr::Index(syn::ExprIndex {
            attrs: Vec::new(),
            expr: Box::new(e),
            bracket_token: Default::default(),
            index: Box::new(syn::Expr::Lit(syn::ExprLit {
                attrs: Vec::new(),
                lit: syn::Lit::Int(lit(i).into()),
            })),
        })
    })
}

/// `[a, b, …]`.
fn array(elems: impl IntoIterator<Item = syn::Expr>) -> syn::Expr {
    syn::Expr::Array(syn::ExprArray {
        attrs: Vec::new(),
        bracket_token: Default::default(),
        elems: elems.into_iter().collect(),
    })
}

/// `(a, b)`.
fn pair(a: syn::Expr, b: syn::Expr) -> syn::Expr {
    syn::Expr::Tuple(syn::ExprTuple {
        attrs: Vec::new(),
        paren_token: Default::default(),
        elems: [a, b].into_iter().collect(),
    })
}

/// Rows of `n` expressions each, as an array of arrays (`rows` rows of `[]` when `n` is 0).
fn matrix(roots: Vec<syn::Expr>, n: usize, rows: usize) -> syn::Expr {
    if n == 0 {
        return array((0..rows).map(|_| array([])));
    }
    let mut it = roots.into_iter();
    array((0..rows).map(|_| array(it.by_ref().take(n))))
}

fn uses_kinv(f: &Function, syms: &Symbols) -> bool {
    f.dag
        .nodes()
        .iter()
        .any(|n| matches!(n, crate::expr::Node::Input(v) if matches!(syms.sym(*v), Sym::Kinv(..))))
}

fn param_tokens(i: Input) -> TokenStream {
    match i {
        Input::R => quote! { r: &[[f64; 3]; 3] },
        Input::T => quote! { t: &[f64; 3] },
        Input::C => quote! { c: &[f64; 3] },
        Input::K => quote! { k: &[[f64; 3]; 3] },
        Input::Lambda => quote! { lambda: &[f64; LAMBDA_DIM] },
        Input::S => quote! { s: &[f64; MEAS_DIM] },
        Input::Y => quote! { y: &[f64; M] },
        Input::Dy => quote! { dy: &[f64; M] },
        Input::B => quote! { b: &[f64; M] },
        Input::Theta => quote! { theta: &[f64; THETA_DIM] },
        Input::Image => quote! { image: &[[f64; 3]; N_PARAMS] },
    }
}

/// Statements computing `f`'s roots, and the root expressions.
fn body_of(f: &Function, syms: &Symbols, math: body::Math) -> (Vec<syn::Stmt>, Vec<syn::Expr>) {
    let (mut stmts, roots) = body::emit_syn(&f.dag, &f.roots, &render_var(syms, f.kind), math);
    if uses_kinv(f, syms) {
        stmts.insert(0, syn::parse_quote! { let ki = inv_k(k); });
    }
    (stmts, roots)
}

fn doc_attr(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| format!(" {l}"));
    quote! { #(#[doc = #lines])* }
}

/// Rust tokens of the module for one feature.
///
/// `runtime` is the path of the runtime crate whose `feature::Feature` trait
/// the module implements (e.g. `::vs_runtime`), or `None` for a standalone module.
pub fn module_tokens(c: &Compiled, runtime: Option<&RuntimePath>) -> TokenStream {
    module_tokens_with(c, runtime, body::Math::Std)
}

/// [`module_tokens`], taking float functions from `math` ([`body::Math::Libm`]: a
/// `core`-only module for `#![no_std]` crates that depend on `libm`).
pub fn module_tokens_with(
    c: &Compiled,
    runtime: Option<&RuntimePath>,
    math: body::Math,
) -> TokenStream {
    module_item(c, runtime, math).into_token_stream()
}

/// Formatted source of [`module_tokens`] (what `vs gen` prints and build scripts write).
pub fn module_source(c: &Compiled, runtime: Option<&RuntimePath>) -> String {
    format_items(vec![syn::Item::Mod(module_item(
        c,
        runtime,
        body::Math::Std,
    ))])
}

/// The module of [`module_tokens_with`] as a syntax tree. Its function bodies are
/// built as trees ([`body::emit_syn`]), not parsed: formatting them costs no parse.
pub fn module_item(c: &Compiled, runtime: Option<&RuntimePath>, math: body::Math) -> syn::ItemMod {
    let model = &c.analysis.model;
    let d = &c.analysis.derived;
    let syms = &model.syms;
    let name = format_ident!("{}", model.name);
    let name_str = &model.name;
    let m = lit(model.rows.len());
    let p = lit(d.theta.len());
    let nl = lit(syms.nl);
    let ns = lit(syms.ns);
    let npts = lit(model.observe_points.len());
    let lambda_names = crate::derive::lambda_names(model);
    let theta_names = crate::derive::theta_names(model, d);
    let raw_names: Vec<String> = d
        .raw_theta()
        .iter()
        .map(|t| crate::derive::monomial_name_in(&lambda_names, t))
        .collect();
    let raw_dim = lit(d.raw_dim());
    let g_entries: Vec<TokenStream> = d
        .g()
        .into_iter()
        .enumerate()
        .flat_map(|(j, row)| {
            row.into_iter()
                .enumerate()
                .filter(|(_, c)| !c.is_zero())
                .map(move |(k, c)| {
                    let (j, k, v) = (lit(j), lit(k), body::literal(c));
                    quote! { (#j, #k, #v) }
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let g_nnz = lit(g_entries.len());
    let homogeneous = d.homogeneous;
    let form = match &d.reduction {
        Some(r) => format!(
            "reduced: θ = G θ_raw, {} base parameters of {} monomials",
            r.structural.rank,
            r.raw_theta.len()
        ),
        None => "raw: θ = the monomials".to_string(),
    };
    let output_names: Vec<&str> = model.rows.iter().map(|r| r.name.as_str()).collect();
    let params = model.params.iter().map(|q| {
        let (n, k, o, l) = (&q.name, q.kind.name(), lit(q.offset), lit(q.kind.len()));
        quote! { (#n, #k, #o, #l) }
    });
    let nparams = lit(model.params.len());
    let meas = model.measured.iter().map(|q| {
        let (n, o, l) = (&q.name, lit(q.offset), lit(q.len));
        quote! { (#n, #o, #l) }
    });
    let nmeas = lit(model.measured.len());
    let doc = doc_attr(&format!(
        "{}\n\nGenerated by vs-derive from the feature definition `{}`: m = {}, dim θ = {} ({form}).",
        model.doc,
        model.name,
        model.rows.len(),
        d.theta.len()
    ));

    let mut fns: Vec<syn::Item> = Vec::new();
    let any_kinv = c.all_functions().any(|f| uses_kinv(f, syms))
        || model.observe.nodes().iter().any(
            |n| matches!(n, crate::expr::Node::Input(v) if matches!(syms.sym(*v), Sym::Kinv(..))),
        );
    let mr = model.rows.len();
    let pd = d.theta.len();
    for f in c.all_functions() {
        let params = f.inputs.iter().map(|&i| param_tokens(i));
        let (mut stmts, mut roots) = body_of(f, syms, math);
        let ops = &f.ops;
        let opsdoc = format!(
            " Operation count: {} add, {} mul, {} div, {} sqrt.",
            ops.add, ops.mul, ops.div, ops.sqrt
        );
        let fname = format_ident!("{}", f.name());
        let (doc, ret, value) = match f.kind {
            FunctionKind::Observe => {
                let pts = roots.split_off(2 * mr + syms.ns);
                let z = roots.split_off(mr + syms.ns);
                let s = roots.split_off(mr);
                let mut obs: syn::ExprStruct =
                    syn::parse_quote! { Observation { y: [], s: [], z: [], points: [] } };
                let mut pts = pts.into_iter();
                let n_pts = pts.len() / 3;
                let values = [
                    array(roots),
                    array(s),
                    array(z),
                    array((0..n_pts).map(|_| array(pts.by_ref().take(3)))),
                ];
                for (field, v) in obs.fields.iter_mut().zip(values) {
                    field.expr = v;
                }
                (
                    "What a camera at pose (r, t) sees of the true geometry `lambda`: the feature value y, \
                     the measured signals, the generalized depths z and the pixels and depth `(u, v, cz)` \
                     of every point parameter. `r`: camera rotation in the base frame, `t`: camera origin \
                     in the base frame (m), `k`: intrinsics (pixels). Used by the simulator; a real system \
                     gets y and s from its tracker.",
                    quote! { Observation },
                    syn::Expr::Struct(obs),
                )
            }
            FunctionKind::ThetaOf => (
                "θ of a guess of λ: the monomial map, times `G` in the reduced form (θ's order is `THETA_NAMES`).",
                quote! { [f64; THETA_DIM] },
                array(roots),
            ),
            FunctionKind::ZHat => (
                "Generalized depths ẑ = η θ + γ at θ (true depths at the true θ). `c = rᵀ t`.",
                quote! { [f64; M] },
                array(roots),
            ),
            FunctionKind::AC | FunctionKind::DzDxi => (
                if f.kind == FunctionKind::AC {
                    "Depth-independent interaction matrix, camera form (m × 6): `Z ẏ = A_c ξ` with ξ = (v, ω) \
                     the camera twist in the camera frame, linear part first (eq. 10). Affine in θ; at θ̂ it is Â_c."
                } else {
                    "∂ẑ_i/∂ξ (m × 6): how the generalized depth at θ changes along the camera twist ξ = (v, ω)."
                },
                quote! { [[f64; 6]; M] },
                matrix(roots, 6, mr),
            ),
            FunctionKind::YC => (
                "Regressor, camera form (6 × dim θ), eq. 16: `Y_c[:,k] = −A_c^(k)ᵀ B Δy − ½ Σ_i Δy_i (BΔy)_i ∂η_ik/∂ξ`, \
                 so that the torque error of the estimate is `J_cᵀ Y_c (θ̂ − θ)`. `dy = y − y_d`, `b` the diagonal of B.",
                quote! { [[f64; THETA_DIM]; 6] },
                matrix(roots, pd, 6),
            ),
            FunctionKind::FromImage => {
                let s = roots.split_off(mr);
                (
                    "y and the measured signals (laid out as in `MEASURED`) from what a camera image shows: \
                     `image[i]` is the image of parameter `i` (`PARAMS`' order), a homogeneous 3-vector in \
                     pixels: a point's pixel `(u, v, 1)`, a line's image line `K⁻ᵀ m_c` (the line \
                     `g · (u, v, 1) = 0`), a direction's image direction `(du, dv, 0)` (the paper's \
                     orthographic model); each up to a positive factor, lines and directions oriented as \
                     the model's. `k`: intrinsics (pixels). The generator checked that no output depends \
                     on what the image does not show (depths, a line's direction in its plane of sight).",
                    quote! { ([f64; M], [f64; MEAS_DIM]) },
                    pair(array(roots), array(s)),
                )
            }
            FunctionKind::WZeta => {
                let z = roots.split_off(mr * pd);
                (
                    "W (m × dim θ) and ζ (m) of an image (eq. 20–21): `e = W θ̂ + ζ = W (θ̂ − θ)`, zero at the true θ.",
                    quote! { ([[f64; THETA_DIM]; M], [f64; M]) },
                    pair(matrix(roots, pd, mr), array(z)),
                )
            }
        };
        let doc = doc_attr(&format!("{doc}\n\n{opsdoc}"));
        // the signature through the parser, the (long) body as built trees
        let mut item: syn::ItemFn = syn::parse_quote! {
            #doc
            #[inline]
            pub fn #fname(#(#params),*) -> #ret {}
        };
        stmts.push(syn::Stmt::Expr(value, None));
        item.block.stmts = stmts;
        fns.push(syn::Item::Fn(item));
    }
    let kinv_fn = if any_kinv {
        quote! {
            /// Inverse of an upper-triangular intrinsics matrix `k` (k[2] = [0, 0, 1]).
            #[inline]
            fn inv_k(k: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
                let a = 1.0 / k[0][0];
                let d = 1.0 / k[1][1];
                let b = -k[0][1] * a * d;
                [
                    [a, b, -(k[0][2] * a + k[1][2] * b)],
                    [0.0, d, -k[1][2] * d],
                    [0.0, 0.0, 1.0],
                ]
            }
        }
    } else {
        quote! {}
    };
    let not_image = match &c.from_image {
        Ok(_) => quote! { None },
        Err(e) => {
            let e = e.to_string();
            quote! { Some(#e) }
        }
    };
    let trait_impl = runtime.map(|rt| {
        let from_image = if c.from_image.is_ok() {
            quote! {
                let Ok(image) = <&[[f64; 3]; N_PARAMS]>::try_from(image) else {
                    return Err(#rt::feature::ImageError::Count { expected: N_PARAMS, found: image.len() });
                };
                #rt::feature::finite_image(from_image(k, image))
            }
        } else {
            quote! { Err(#rt::feature::ImageError::NotImage) }
        };
        quote! {
            impl #rt::feature::Feature<M, THETA_DIM, LAMBDA_DIM, MEAS_DIM> for Feature {
                const NAME: &'static str = NAME;
                const THETA_NAMES: [&'static str; THETA_DIM] = THETA_NAMES;
                const LAMBDA_NAMES: [&'static str; LAMBDA_DIM] = LAMBDA_NAMES;
                const PARAMS: &'static [(&'static str, &'static str, usize, usize)] = &PARAMS;
                const HOMOGENEOUS: bool = HOMOGENEOUS;
                fn observe(r: &[[f64; 3]; 3], t: &[f64; 3], k: &[[f64; 3]; 3], lambda: &[f64; LAMBDA_DIM]) -> #rt::feature::Observation<M, MEAS_DIM> {
                    let o = observe(r, t, k, lambda);
                    let (min_depth, bbox) = #rt::feature::bbox_of(&o.points);
                    #rt::feature::Observation { y: o.y, s: o.s, z: o.z, min_depth, bbox }
                }
                fn theta_of(lambda: &[f64; LAMBDA_DIM]) -> [f64; THETA_DIM] { theta_of(lambda) }
                fn z_hat(r: &[[f64; 3]; 3], c: &[f64; 3], k: &[[f64; 3]; 3], s: &[f64; MEAS_DIM], theta: &[f64; THETA_DIM]) -> [f64; M] { z_hat(r, c, k, s, theta) }
                fn a_c(r: &[[f64; 3]; 3], c: &[f64; 3], k: &[[f64; 3]; 3], s: &[f64; MEAS_DIM], y: &[f64; M], theta: &[f64; THETA_DIM]) -> [[f64; 6]; M] { a_c(r, c, k, s, y, theta) }
                fn dz_dxi(r: &[[f64; 3]; 3], c: &[f64; 3], k: &[[f64; 3]; 3], s: &[f64; MEAS_DIM], theta: &[f64; THETA_DIM]) -> [[f64; 6]; M] { dz_dxi(r, c, k, s, theta) }
                fn y_c(r: &[[f64; 3]; 3], c: &[f64; 3], k: &[[f64; 3]; 3], s: &[f64; MEAS_DIM], y: &[f64; M], dy: &[f64; M], b: &[f64; M]) -> [[f64; THETA_DIM]; 6] { y_c(r, c, k, s, y, dy, b) }
                fn w_zeta(r: &[[f64; 3]; 3], c: &[f64; 3], k: &[[f64; 3]; 3], s: &[f64; MEAS_DIM], y: &[f64; M]) -> ([[f64; THETA_DIM]; M], [f64; M]) { w_zeta(r, c, k, s, y) }
                const NOT_IMAGE: Option<&'static str> = NOT_IMAGE;
                fn from_image(k: &[[f64; 3]; 3], image: &[[f64; 3]]) -> Result<([f64; M], [f64; MEAS_DIM]), #rt::feature::ImageError> { #from_image }
            }
        }
    });
    let module = quote! {
        #doc
        #[allow(clippy::all, clippy::pedantic, unused_parens, unused_variables, non_snake_case)]
        pub mod #name {
            /// Feature name.
            pub const NAME: &str = #name_str;
            /// Number of rows of y.
            pub const M: usize = #m;
            /// Dimension of θ.
            pub const THETA_DIM: usize = #p;
            /// Number of unknown scalars λ.
            pub const LAMBDA_DIM: usize = #nl;
            /// Number of measured scalars.
            pub const MEAS_DIM: usize = #ns;
            /// Number of point parameters (reported by `observe` for field-of-view checks).
            pub const N_POINTS: usize = #npts;
            /// θ's entries as λ-monomials, in θ's order (graded lexicographic by base
            /// monomial); a reduced entry names its combination of raw monomials.
            pub const THETA_NAMES: [&str; THETA_DIM] = [#(#theta_names),*];
            /// Number of raw monomials (= `THETA_DIM` unless reduced).
            pub const RAW_THETA_DIM: usize = #raw_dim;
            /// The raw monomials, in their canonical order.
            pub const RAW_THETA_NAMES: [&str; RAW_THETA_DIM] = [#(#raw_names),*];
            /// The non-zero entries `(j, k, G[j][k])` of `θ = G θ_raw` (THETA_DIM × RAW_THETA_DIM,
            /// exact small rationals; the identity unless reduced): the image depends on θ_raw
            /// only through `G θ_raw`. See [`theta_from_raw`].
            pub const G_ENTRIES: [(usize, usize, f64); #g_nnz] = [#(#g_entries),*];

            /// `θ = G θ_raw`: this form's parameters from the raw monomials' values.
            pub fn theta_from_raw(raw: &[f64; RAW_THETA_DIM]) -> [f64; THETA_DIM] {
                let mut theta = [0.0; THETA_DIM];
                for &(j, k, g) in G_ENTRIES.iter() {
                    theta[j] += g * raw[k];
                }
                theta
            }
            /// `p` and `z` have no θ-free part: θ and sθ (s > 0) give the same image, so θ
            /// is identifiable at most up to scale.
            pub const HOMOGENEOUS: bool = #homogeneous;
            /// λ's components, in order.
            pub const LAMBDA_NAMES: [&str; LAMBDA_DIM] = [#(#lambda_names),*];
            /// Output rows, in y's order.
            pub const OUTPUTS: [&str; M] = [#(#output_names),*];
            /// Unknown parameters: (name, kind, offset in λ, length).
            pub const PARAMS: [(&str, &str, usize, usize); #nparams] = [#(#params),*];
            /// Measured signals: (name, offset in s, length).
            pub const MEASURED: [(&str, usize, usize); #nmeas] = [#(#meas),*];
            /// Number of unknown parameters (the images `from_image` takes).
            pub const N_PARAMS: usize = #nparams;
            /// `None` when y and s are image quantities (the module has `from_image`), else
            /// why not: the output, the parameter and what the image does not show of it.
            pub const NOT_IMAGE: Option<&str> = #not_image;

            /// What the camera sees (see [`observe`]).
            #[derive(Clone, Copy, Debug, PartialEq)]
            pub struct Observation {
                /// Feature value y.
                pub y: [f64; M],
                /// Measured signals, laid out as in `MEASURED`.
                pub s: [f64; MEAS_DIM],
                /// Generalized depths z.
                pub z: [f64; M],
                /// `(u, v, cz)` of each point parameter: pixels and camera depth (m).
                pub points: [[f64; 3]; N_POINTS],
            }

            /// The feature as a type, for code generic over features.
            #[derive(Clone, Copy, Debug, Default)]
            pub struct Feature;

            /// Index of the first generalized depth that is not strictly positive and finite
            /// (Assumption 2 of the paper), or `Ok(())`.
            #[inline]
            pub fn check_depth(z: &[f64; M]) -> Result<(), usize> {
                match z.iter().position(|v| !(*v > 0.0 && v.is_finite())) {
                    Some(i) => Err(i),
                    None => Ok(()),
                }
            }

        }
    };
    let mut module: syn::ItemMod = syn::parse2(module).expect("the module skeleton parses");
    let tail: syn::File =
        syn::parse2(quote! { #kinv_fn #trait_impl }).expect("the module's tail parses");
    let items = &mut module.content.as_mut().expect("an inline module").1;
    items.extend(fns);
    items.extend(tail.items);
    module
}

/// Pretty-printed source of a file holding the given modules.
pub fn format_file(tokens: TokenStream) -> String {
    match syn::parse2::<syn::File>(tokens.clone()) {
        Ok(file) => prettyplease::unparse(&file),
        Err(_) => tokens.to_string(),
    }
}

/// Pretty-printed source of a file holding the given items (e.g. [`module_item`]s),
/// the same text as [`format_file`] of their tokens.
pub fn format_items(items: Vec<syn::Item>) -> String {
    prettyplease::unparse(&syn::File {
        shebang: None,
        attrs: Vec::new(),
        items,
    })
}

/// The path of the runtime crate whose `feature::Feature` trait a generated
/// module implements (e.g. `::vs_runtime`), parsed and checked once
/// ([`RuntimePath::parse`]) wherever it comes from (builder, CLI, macro).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RuntimePath(syn::Path);

impl RuntimePath {
    /// The workspace's runtime crate, `::vs_runtime`.
    pub fn vs_runtime() -> RuntimePath {
        RuntimePath(syn::parse_quote!(::vs_runtime))
    }

    /// Parse a Rust path such as `::vs_runtime` or `crate::rt`.
    ///
    /// # Errors
    /// A located-less [`Error`](crate::Error) naming the text if it is not a Rust path.
    pub fn parse(p: &str) -> crate::error::Result<RuntimePath> {
        syn::parse_str::<syn::Path>(p).map(RuntimePath).map_err(|e| {
            crate::Error::plain(format!("runtime crate path `{p}` is not a Rust path: {e}"))
                .help("pass a path such as `::vs_runtime` (the crate that defines `feature::Feature`)")
        })
    }

    /// The parsed path.
    pub fn path(&self) -> &syn::Path {
        &self.0
    }
}

impl std::str::FromStr for RuntimePath {
    type Err = crate::Error;
    fn from_str(p: &str) -> crate::error::Result<RuntimePath> {
        RuntimePath::parse(p)
    }
}

impl quote::ToTokens for RuntimePath {
    fn to_tokens(&self, tokens: &mut TokenStream) {
        self.0.to_tokens(tokens);
    }
}
