//! Rendering of a [`Compiled`] feature as a Rust module.
//!
//! Each feature becomes `pub mod NAME { ... }` with its constants, fixed-size
//! functions (inputs by reference, outputs by value, no heap, no panic on
//! finite input) and, when a runtime path is given, an implementation of the
//! runtime's `Feature` trait on the unit struct `Feature`.
//!
//! The module is written as formatted text ([`super::layout`]); the tokens of
//! [`module_tokens`] (for the inline macro) are that text, lexed.
use super::body;
use super::layout::{Doc, Writer};
use crate::compile::{Compiled, Function, FunctionKind, Input};
use crate::poly::Var;
use crate::symbols::{Sym, Symbols};
use proc_macro2::TokenStream;

/// Indentation of the module's items and of the function bodies.
const ITEM: usize = 4;
const BODY: usize = 8;

fn render_var(syms: &Symbols, kind: FunctionKind) -> impl Fn(Var) -> String + '_ {
    move |v: Var| match syms.sym(v) {
        // `from_image` reads its λ slots as the images of the parameters
        Sym::Lambda(i) if kind == FunctionKind::FromImage => format!("image[{}][{}]", i / 3, i % 3),
        Sym::Lambda(i) => format!("lambda[{i}]"),
        Sym::R(i, j) => format!("r[{i}][{j}]"),
        Sym::C(i) => format!("c[{i}]"),
        Sym::T(i) => format!("t[{i}]"),
        Sym::K(i, j) => format!("k[{i}][{j}]"),
        Sym::Kinv(i, j) => format!("ki[{i}][{j}]"),
        Sym::S(i) => format!("s[{i}]"),
        Sym::Y(i) => format!("y[{i}]"),
        Sym::Dy(i) => format!("dy[{i}]"),
        Sym::B(i) => format!("b[{i}]"),
        Sym::Theta(i) => format!("theta[{i}]"),
        Sym::Xi(i) => format!("xi[{i}]"),
    }
}

/// `[a, b, …]`.
fn array(elems: impl IntoIterator<Item = Doc>) -> Doc {
    Doc::List("[", elems.into_iter().collect(), "]")
}

/// `(a, b)`.
fn pair(a: Doc, b: Doc) -> Doc {
    Doc::List("(", vec![a, b], ")")
}

/// Rows of `n` expressions each, as an array of arrays (`rows` rows of `[]` when `n` is 0).
fn matrix(roots: Vec<Doc>, n: usize, rows: usize) -> Doc {
    if n == 0 {
        return array((0..rows).map(|_| array([])));
    }
    let mut it = roots.into_iter();
    array((0..rows).map(|_| array(it.by_ref().take(n))))
}

/// Does `dag` read K⁻¹ (so that the function needs `let ki = inv_k(k);`)?
fn uses_kinv(dag: &crate::expr::Dag, syms: &Symbols) -> bool {
    dag.nodes()
        .iter()
        .any(|n| matches!(n, crate::expr::Node::Input(v) if matches!(syms.sym(*v), Sym::Kinv(..))))
}

/// The Rust return type of a generated function.
fn return_type(kind: FunctionKind) -> &'static str {
    match kind {
        FunctionKind::Observe => "Observation",
        FunctionKind::ThetaOf => "[f64; THETA_DIM]",
        FunctionKind::ZHat => "[f64; M]",
        FunctionKind::AC | FunctionKind::DzDxi => "[[f64; 6]; M]",
        FunctionKind::YC => "[[f64; THETA_DIM]; 6]",
        FunctionKind::FromImage => "([f64; M], [f64; MEAS_DIM])",
        FunctionKind::WZeta => "([[f64; THETA_DIM]; M], [f64; M])",
    }
}

fn param_text(i: Input) -> &'static str {
    match i {
        Input::R => "r: &[[f64; 3]; 3]",
        Input::T => "t: &[f64; 3]",
        Input::C => "c: &[f64; 3]",
        Input::K => "k: &[[f64; 3]; 3]",
        Input::Lambda => "lambda: &[f64; LAMBDA_DIM]",
        Input::S => "s: &[f64; MEAS_DIM]",
        Input::Y => "y: &[f64; M]",
        Input::Dy => "dy: &[f64; M]",
        Input::B => "b: &[f64; M]",
        Input::Theta => "theta: &[f64; THETA_DIM]",
        Input::Image => "image: &[[f64; 3]; N_PARAMS]",
    }
}

/// A string literal.
fn string(s: &str) -> String {
    format!("{s:?}")
}

/// `pub const NAME: TYPE = VALUE;`, the value an array of texts.
fn const_list(w: &mut Writer, doc: &str, head: &str, items: Vec<String>) {
    w.doc(ITEM, doc);
    w.stmt(ITEM, head, &array(items.into_iter().map(Doc::Text)), ";");
}

/// `fn name(params) -> ret {` at `indent`, the parameters one per line when the line
/// would pass the margin.
fn signature(w: &mut Writer, indent: usize, head: &str, params: &[&str], ret: &str) {
    let one = format!("{head}({}) -> {ret} {{", params.join(", "));
    if indent + one.chars().count() <= super::layout::MARGIN {
        w.line(indent, &one);
        return;
    }
    w.line(indent, &format!("{head}("));
    for p in params {
        w.line(indent + 4, &format!("{p},"));
    }
    w.line(indent, &format!(") -> {ret} {{"));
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
    module_source_with(c, runtime, math)
        .parse()
        .expect("the generated module is Rust")
}

/// Formatted source of the module (what `vs gen` prints and build scripts write).
pub fn module_source(c: &Compiled, runtime: Option<&RuntimePath>) -> String {
    module_source_with(c, runtime, body::Math::Std)
}

/// [`module_source`], taking float functions from `math`.
pub fn module_source_with(c: &Compiled, runtime: Option<&RuntimePath>, math: body::Math) -> String {
    let model = &c.analysis.model;
    let d = &c.analysis.derived;
    let syms = &model.syms;
    let mr = model.rows.len();
    let pd = d.theta.len();
    let lambda_names = crate::derive::lambda_names(model);
    let form = match &d.reduction {
        Some(r) => format!(
            "reduced: θ = G θ_raw, {} base parameters of {} monomials",
            r.structural.rank,
            r.raw_theta.len()
        ),
        None => "raw: θ = the monomials".to_string(),
    };
    let mut w = Writer::new();
    w.doc(
        0,
        &format!(
            "{}\n\nGenerated by vs-derive from the feature definition `{}`: m = {}, dim θ = {} ({form}).",
            model.doc, model.name, mr, pd
        ),
    );
    w.line(
        0,
        "#[allow(clippy::all, clippy::pedantic, unused_parens, unused_variables, non_snake_case)]",
    );
    w.line(0, &format!("pub mod {} {{", model.name));
    let consts: [(&str, String); 6] = [
        (
            "Feature name.",
            format!("pub const NAME: &str = {};", string(&model.name)),
        ),
        (
            "Number of rows of y.",
            format!("pub const M: usize = {mr};"),
        ),
        (
            "Dimension of θ.",
            format!("pub const THETA_DIM: usize = {pd};"),
        ),
        (
            "Number of unknown scalars λ.",
            format!("pub const LAMBDA_DIM: usize = {};", syms.nl),
        ),
        (
            "Number of measured scalars.",
            format!("pub const MEAS_DIM: usize = {};", syms.ns),
        ),
        (
            "Number of point parameters (reported by `observe` for field-of-view checks).",
            format!(
                "pub const N_POINTS: usize = {};",
                model.observe_points.len()
            ),
        ),
    ];
    for (doc, line) in &consts {
        w.doc(ITEM, doc);
        w.line(ITEM, line);
    }
    const_list(
        &mut w,
        "θ's entries as λ-monomials, in θ's order (graded lexicographic by base\nmonomial); a reduced entry names its combination of raw monomials.",
        "pub const THETA_NAMES: [&str; THETA_DIM] = ",
        crate::derive::theta_names(model, d).iter().map(|n| string(n)).collect(),
    );
    w.doc(
        ITEM,
        "Number of raw monomials (= `THETA_DIM` unless reduced).",
    );
    w.line(
        ITEM,
        &format!("pub const RAW_THETA_DIM: usize = {};", d.raw_dim()),
    );
    const_list(
        &mut w,
        "The raw monomials, in their canonical order.",
        "pub const RAW_THETA_NAMES: [&str; RAW_THETA_DIM] = ",
        d.raw_theta()
            .iter()
            .map(|t| string(&crate::derive::monomial_name_in(&lambda_names, t)))
            .collect(),
    );
    let g_entries: Vec<String> = d
        .g()
        .into_iter()
        .enumerate()
        .flat_map(|(j, row)| {
            row.into_iter()
                .enumerate()
                .filter(|(_, c)| !c.is_zero())
                .map(move |(k, c)| format!("({j}, {k}, {})", body::literal(c)))
                .collect::<Vec<_>>()
        })
        .collect();
    const_list(
        &mut w,
        "The non-zero entries `(j, k, G[j][k])` of `θ = G θ_raw` (THETA_DIM × RAW_THETA_DIM,\nexact small rationals; the identity unless reduced): the image depends on θ_raw\nonly through `G θ_raw`. See [`theta_from_raw`].",
        &format!("pub const G_ENTRIES: [(usize, usize, f64); {}] = ", g_entries.len()),
        g_entries,
    );
    w.doc(
        ITEM,
        "`θ = G θ_raw`: this form's parameters from the raw monomials' values.",
    );
    for l in [
        "pub fn theta_from_raw(raw: &[f64; RAW_THETA_DIM]) -> [f64; THETA_DIM] {",
        "    let mut theta = [0.0; THETA_DIM];",
        "    for &(j, k, g) in G_ENTRIES.iter() {",
        "        theta[j] += g * raw[k];",
        "    }",
        "    theta",
        "}",
    ] {
        w.line(ITEM, l);
    }
    w.doc(ITEM, "`p` and `z` have no θ-free part: θ and sθ (s > 0) give the same image, so θ\nis identifiable at most up to scale.");
    w.line(
        ITEM,
        &format!("pub const HOMOGENEOUS: bool = {};", d.homogeneous),
    );
    const_list(
        &mut w,
        "λ's components, in order.",
        "pub const LAMBDA_NAMES: [&str; LAMBDA_DIM] = ",
        lambda_names.iter().map(|n| string(n)).collect(),
    );
    const_list(
        &mut w,
        "Output rows, in y's order.",
        "pub const OUTPUTS: [&str; M] = ",
        model.rows.iter().map(|r| string(&r.name)).collect(),
    );
    const_list(
        &mut w,
        "Unknown parameters: (name, kind, offset in λ, length).",
        &format!(
            "pub const PARAMS: [(&str, &str, usize, usize); {}] = ",
            model.params.len()
        ),
        model
            .params
            .iter()
            .map(|q| {
                format!(
                    "({}, {}, {}, {})",
                    string(&q.name),
                    string(q.kind.name()),
                    q.offset,
                    q.kind.len()
                )
            })
            .collect(),
    );
    const_list(
        &mut w,
        "Measured signals: (name, offset in s, length).",
        &format!(
            "pub const MEASURED: [(&str, usize, usize); {}] = ",
            model.measured.len()
        ),
        model
            .measured
            .iter()
            .map(|q| format!("({}, {}, {})", string(&q.name), q.offset, q.len))
            .collect(),
    );
    w.doc(
        ITEM,
        "Number of unknown parameters (the images `from_image` takes).",
    );
    w.line(
        ITEM,
        &format!("pub const N_PARAMS: usize = {};", model.params.len()),
    );
    w.doc(ITEM, "`None` when y and s are image quantities (the module has `from_image`), else\nwhy not: the output, the parameter and what the image does not show of it.");
    let not_image = match &c.from_image {
        Ok(_) => Doc::text("None"),
        Err(e) => Doc::Wrap("Some(", Box::new(Doc::Text(string(&e.to_string()))), ")"),
    };
    w.stmt(
        ITEM,
        "pub const NOT_IMAGE: Option<&str> = ",
        &not_image,
        ";",
    );
    w.out_str(FIXED_ITEMS);

    let any_kinv =
        c.all_functions().any(|f| uses_kinv(&f.dag, syms)) || uses_kinv(&model.observe, syms);
    for f in c.all_functions() {
        function(&mut w, f, syms, mr, pd, math);
    }
    if any_kinv {
        w.out_str(INV_K);
    }
    if let Some(rt) = runtime {
        let rt = rt.text();
        let from_image = if c.from_image.is_ok() {
            format!(
                "            let Ok(image) = <&[[f64; 3]; N_PARAMS]>::try_from(image) else {{
                return Err({rt}::feature::ImageError::Count {{
                    expected: N_PARAMS,
                    found: image.len(),
                }});
            }};
            {rt}::feature::finite_image(from_image(k, image))
"
            )
        } else {
            format!("            Err({rt}::feature::ImageError::NotImage)\n")
        };
        w.out_str(&TRAIT_HEAD.replace("{rt}", &rt));
        // the trait's functions call the module's, with the same parameters
        // (all but `observe`, whose trait method adds the bounding box; `from_image`,
        // not in ALL, checks its slice first: both in the templates)
        for kind in FunctionKind::ALL.into_iter().skip(1) {
            let params: Vec<&str> = kind.inputs().into_iter().map(param_text).collect();
            signature(
                &mut w,
                BODY,
                &format!("fn {}", kind.name()),
                &params,
                return_type(kind),
            );
            let args: Vec<&str> = params.iter().filter_map(|p| p.split(':').next()).collect();
            w.line(BODY + 4, &format!("{}({})", kind.name(), args.join(", ")));
            w.line(BODY, "}");
        }
        w.out_str(
            &TRAIT_TAIL
                .replace("{rt}", &rt)
                .replace("{from_image}", &from_image),
        );
    }
    w.line(0, "}");
    w.finish()
}

/// One generated function: doc, signature, the `let` temporaries and the value.
fn function(w: &mut Writer, f: &Function, syms: &Symbols, mr: usize, pd: usize, math: body::Math) {
    let (lets, mut roots) = body::emit_docs(&f.dag, &f.roots, &render_var(syms, f.kind), math);
    let (doc, value) = match f.kind {
        FunctionKind::Observe => {
            let pts = roots.split_off(2 * mr + syms.ns);
            let z = roots.split_off(mr + syms.ns);
            let s = roots.split_off(mr);
            let mut pts = pts.into_iter();
            let n_pts = pts.len() / 3;
            let field = |name: &'static str, v: Doc| Doc::Prefix(name.into(), Box::new(v));
            let fields = vec![
                field("y: ", array(roots)),
                field("s: ", array(s)),
                field("z: ", array(z)),
                field("points: ", array((0..n_pts).map(|_| array(pts.by_ref().take(3))))),
            ];
            (
                "What a camera at pose (r, t) sees of the true geometry `lambda`: the feature value y, \
                 the measured signals, the generalized depths z and the pixels and depth `(u, v, cz)` \
                 of every point parameter. `r`: camera rotation in the base frame, `t`: camera origin \
                 in the base frame (m), `k`: intrinsics (pixels). Used by the simulator; a real system \
                 gets y and s from its tracker.",
                Doc::Block("Observation {", fields, "}"),
            )
        }
        FunctionKind::ThetaOf => (
            "θ of a guess of λ: the monomial map, times `G` in the reduced form (θ's order is `THETA_NAMES`).",
            array(roots),
        ),
        FunctionKind::ZHat => (
            "Generalized depths ẑ = η θ + γ at θ (true depths at the true θ). `c = rᵀ t`.",
            array(roots),
        ),
        FunctionKind::AC | FunctionKind::DzDxi => (
            if f.kind == FunctionKind::AC {
                "Depth-independent interaction matrix, camera form (m × 6): `Z ẏ = A_c ξ` with ξ = (v, ω) \
                 the camera twist in the camera frame, linear part first (eq. 10). Affine in θ; at θ̂ it is Â_c."
            } else {
                "∂ẑ_i/∂ξ (m × 6): how the generalized depth at θ changes along the camera twist ξ = (v, ω)."
            },
            matrix(roots, 6, mr),
        ),
        FunctionKind::YC => (
            "Regressor, camera form (6 × dim θ), eq. 16: `Y_c[:,k] = −A_c^(k)ᵀ B Δy − ½ Σ_i Δy_i (BΔy)_i ∂η_ik/∂ξ`, \
             so that the torque error of the estimate is `J_cᵀ Y_c (θ̂ − θ)`. `dy = y − y_d`, `b` the diagonal of B.",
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
                pair(array(roots), array(s)),
            )
        }
        FunctionKind::WZeta => {
            let z = roots.split_off(mr * pd);
            (
                "W (m × dim θ) and ζ (m) of an image (eq. 20–21): `e = W θ̂ + ζ = W (θ̂ − θ)`, zero at the true θ.",
                pair(matrix(roots, pd, mr), array(z)),
            )
        }
    };
    let ops = &f.ops;
    w.doc(
        ITEM,
        &format!(
            "{doc}\n\n Operation count: {} add, {} mul, {} div, {} sqrt.",
            ops.add, ops.mul, ops.div, ops.sqrt
        ),
    );
    w.line(ITEM, "#[inline]");
    let params: Vec<&str> = f.inputs.iter().map(|&i| param_text(i)).collect();
    signature(
        w,
        ITEM,
        &format!("pub fn {}", f.name()),
        &params,
        return_type(f.kind),
    );
    if uses_kinv(&f.dag, syms) {
        w.line(BODY, "let ki = inv_k(k);");
    }
    for (k, d) in lets.iter().enumerate() {
        w.stmt(BODY, &format!("let t{k} = "), d, ";");
    }
    w.stmt(BODY, "", &value, "");
    w.line(ITEM, "}");
}

/// The items that are the same in every module, after the constants.
const FIXED_ITEMS: &str = "    /// What the camera sees (see [`observe`]).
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
";

/// `inv_k`, in the modules whose functions use K⁻¹.
const INV_K: &str =
    "    /// Inverse of an upper-triangular intrinsics matrix `k` (k[2] = [0, 0, 1]).
    #[inline]
    fn inv_k(k: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
        let a = 1.0 / k[0][0];
        let d = 1.0 / k[1][1];
        let b = -k[0][1] * a * d;
        [[a, b, -(k[0][2] * a + k[1][2] * b)], [0.0, d, -k[1][2] * d], [0.0, 0.0, 1.0]]
    }
";

/// The runtime's `Feature` trait on `Feature`, up to its delegating methods (`{rt}`:
/// the runtime crate's path).
const TRAIT_HEAD: &str =
    "    impl {rt}::feature::Feature<M, THETA_DIM, LAMBDA_DIM, MEAS_DIM> for Feature {
        const NAME: &'static str = NAME;
        const THETA_NAMES: [&'static str; THETA_DIM] = THETA_NAMES;
        const LAMBDA_NAMES: [&'static str; LAMBDA_DIM] = LAMBDA_NAMES;
        const PARAMS: &'static [(&'static str, &'static str, usize, usize)] = &PARAMS;
        const HOMOGENEOUS: bool = HOMOGENEOUS;
        fn observe(
            r: &[[f64; 3]; 3],
            t: &[f64; 3],
            k: &[[f64; 3]; 3],
            lambda: &[f64; LAMBDA_DIM],
        ) -> {rt}::feature::Observation<M, MEAS_DIM> {
            let o = observe(r, t, k, lambda);
            let (min_depth, bbox) = {rt}::feature::bbox_of(&o.points);
            {rt}::feature::Observation {
                y: o.y,
                s: o.s,
                z: o.z,
                min_depth,
                bbox,
            }
        }
";

/// The rest of the trait implementation, after the delegating methods
/// (`{from_image}`: the body of `from_image`).
const TRAIT_TAIL: &str = "        const NOT_IMAGE: Option<&'static str> = NOT_IMAGE;
        fn from_image(
            k: &[[f64; 3]; 3],
            image: &[[f64; 3]],
        ) -> Result<([f64; M], [f64; MEAS_DIM]), {rt}::feature::ImageError> {
{from_image}        }
    }
";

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

    /// The path as Rust text, e.g. `::vs_runtime`.
    pub fn text(&self) -> String {
        use quote::ToTokens;
        // a path's tokens need no space between them
        self.0.to_token_stream().to_string().replace(' ', "")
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
