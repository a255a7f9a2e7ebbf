//! From an [`Analysis`] to simplified functions: the DAG of every generated
//! function, its inputs and its operation count.
//!
//! This is the one place that decides what each generated function computes;
//! [`crate::codegen`] only renders it, and [`Function::eval`] interprets it
//! (for `vs eval` on a user's feature file and for the generator's tests).
use crate::error::{Error, Result};
use crate::expr::{Dag, NodeId, Ops};
use crate::poly::{Poly, Var};
use crate::symbols::Sym;
use crate::Analysis;

/// An input array of a generated function.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Hash)]
pub enum Input {
    /// `r: &[[f64; 3]; 3]`, camera rotation in the base frame.
    R,
    /// `t: &[f64; 3]`, camera origin in the base frame (m).
    T,
    /// `c: &[f64; 3]`, `c = Rᵀ t` (m).
    C,
    /// `k: &[[f64; 3]; 3]`, intrinsics (pixels).
    K,
    /// `lambda: &[f64; LAMBDA_DIM]`, geometry (base frame).
    Lambda,
    /// `s: &[f64; MEAS_DIM]`, measured signals.
    S,
    /// `y: &[f64; M]`, feature value.
    Y,
    /// `dy: &[f64; M]`, image error `y − y_d`.
    Dy,
    /// `b: &[f64; M]`, diagonal of B.
    B,
    /// `theta: &[f64; THETA_DIM]`, parameter estimate.
    Theta,
    /// `image: &[[f64; 3]; N_PARAMS]`, the image of each parameter (homogeneous
    /// pixels: a point's pixel, a line's image line, a direction's image direction).
    Image,
}

/// Which generated function: one per function of a generated feature module
/// whose body is derived from the feature (`check_depth` and the `Feature`
/// trait methods are fixed wrappers, not compiled).
#[derive(Clone, Copy, PartialEq, Eq, Debug, Hash, PartialOrd, Ord)]
pub enum FunctionKind {
    /// `observe`: y, s, z and the point pixels of the true geometry (numeric).
    Observe,
    /// `theta_of`: θ of a geometry λ.
    ThetaOf,
    /// `z_hat`: ẑ = η θ + γ.
    ZHat,
    /// `a_c`: the depth-independent interaction matrix (m × 6).
    AC,
    /// `dz_dxi`: ∂ẑ/∂ξ (m × 6).
    DzDxi,
    /// `y_c`: the regressor, camera form (6 × dim θ).
    YC,
    /// `w_zeta`: W (m × dim θ) and ζ (m).
    WZeta,
    /// `from_image`: y and s from the images of the parameters. Only for a feature
    /// that is an image quantity ([`Compiled::from_image`]), so not in
    /// [`FunctionKind::ALL`].
    FromImage,
}

impl FunctionKind {
    /// Every kind, in emission order.
    pub const ALL: [FunctionKind; 7] = [
        FunctionKind::Observe,
        FunctionKind::ThetaOf,
        FunctionKind::ZHat,
        FunctionKind::AC,
        FunctionKind::DzDxi,
        FunctionKind::YC,
        FunctionKind::WZeta,
    ];

    /// Its name in the generated module.
    pub fn name(self) -> &'static str {
        match self {
            FunctionKind::Observe => "observe",
            FunctionKind::ThetaOf => "theta_of",
            FunctionKind::ZHat => "z_hat",
            FunctionKind::AC => "a_c",
            FunctionKind::DzDxi => "dz_dxi",
            FunctionKind::YC => "y_c",
            FunctionKind::WZeta => "w_zeta",
            FunctionKind::FromImage => "from_image",
        }
    }

    /// Its inputs, in signature order.
    pub fn inputs(self) -> Vec<Input> {
        use Input::*;
        match self {
            FunctionKind::Observe => vec![R, T, K, Lambda],
            FunctionKind::ThetaOf => vec![Lambda],
            FunctionKind::ZHat | FunctionKind::DzDxi => vec![R, C, K, S, Theta],
            FunctionKind::AC => vec![R, C, K, S, Y, Theta],
            FunctionKind::YC => vec![R, C, K, S, Y, Dy, B],
            FunctionKind::WZeta => vec![R, C, K, S, Y],
            FunctionKind::FromImage => vec![K, Image],
        }
    }

    /// The kind named `name` in the generated module, if any.
    pub fn from_name(name: &str) -> Option<FunctionKind> {
        FunctionKind::ALL
            .into_iter()
            .chain([FunctionKind::FromImage])
            .find(|k| k.name() == name)
    }
}

impl std::fmt::Display for FunctionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One generated function.
#[derive(Clone, Debug)]
pub struct Function {
    /// Which function it is.
    pub kind: FunctionKind,
    /// Its inputs, in signature order.
    pub inputs: Vec<Input>,
    /// The expressions of all outputs, shared.
    pub dag: Dag,
    /// One root per scalar output, in output order (row-major for matrices).
    pub roots: Vec<NodeId>,
    /// The unsimplified polynomials (None for `observe`, which is built numerically).
    pub polys: Option<Vec<Poly>>,
    /// Operation count of the simplified code.
    pub ops: Ops,
}

impl Function {
    /// Its name in the generated module.
    pub fn name(&self) -> &'static str {
        self.kind.name()
    }
    /// Evaluate with `val` giving each generator variable's value.
    pub fn eval(&self, val: &dyn Fn(Var) -> f64) -> Vec<f64> {
        self.dag.eval(&self.roots, val)
    }

    /// The input array and index of variable `v` (`None` for `Kinv`, derived from
    /// `K`, and for ξ): the model's layout, except that `from_image` reads its λ slots
    /// as the images of the parameters ([`crate::model::ImageModel`]).
    pub fn slot(&self, syms: &crate::symbols::Symbols, v: Var) -> Option<(Input, usize)> {
        Some(match syms.sym(v) {
            Sym::Lambda(i) if self.kind == FunctionKind::FromImage => (Input::Image, i),
            Sym::Lambda(i) => (Input::Lambda, i),
            Sym::R(i, j) => (Input::R, 3 * i + j),
            Sym::C(i) => (Input::C, i),
            Sym::T(i) => (Input::T, i),
            Sym::K(i, j) => (Input::K, 3 * i + j),
            Sym::S(i) => (Input::S, i),
            Sym::Y(i) => (Input::Y, i),
            Sym::Dy(i) => (Input::Dy, i),
            Sym::B(i) => (Input::B, i),
            Sym::Theta(i) => (Input::Theta, i),
            Sym::Kinv(..) | Sym::Xi(_) => return None,
        })
    }
}

/// A feature ready for code generation.
#[derive(Clone, Debug)]
pub struct Compiled {
    /// The analysis it came from.
    pub analysis: Analysis,
    /// Generated functions, in emission order ([`FunctionKind::ALL`]).
    pub functions: Vec<Function>,
    /// `from_image` (y and s from the images of the parameters), or why the feature is
    /// not an image quantity.
    pub from_image: std::result::Result<Function, crate::model::NotImage>,
}

impl Compiled {
    /// The function of this kind ([`compile`] emits every kind once, in
    /// [`FunctionKind::ALL`]'s order).
    ///
    /// # Panics
    /// For [`FunctionKind::FromImage`] of a feature that is not an image quantity (use
    /// [`Compiled::get`]).
    pub fn function(&self, kind: FunctionKind) -> &Function {
        self.get(kind)
            .expect("from_image of a feature that is not an image quantity")
    }

    /// The function of this kind, if the feature has it (every kind but
    /// [`FunctionKind::FromImage`] always).
    pub fn get(&self, kind: FunctionKind) -> Option<&Function> {
        match kind {
            FunctionKind::FromImage => self.from_image.as_ref().ok(),
            k => self.functions.get(k as usize),
        }
    }

    /// The functions of the generated module: [`Compiled::functions`], then
    /// `from_image` when the feature has it.
    pub fn all_functions(&self) -> impl Iterator<Item = &Function> {
        self.functions.iter().chain(self.from_image.as_ref().ok())
    }
}

fn poly_function(
    feature: &str,
    kind: FunctionKind,
    inputs: Vec<Input>,
    polys: Vec<Poly>,
) -> Result<Function> {
    crate::progress::report(crate::progress::Stage::Simplify(kind));
    let (dag, roots) = crate::simplify::simplify(&polys);
    if let Some(t) = crate::poly::take_trouble() {
        return Err(Error::plain(format!(
            "feature `{feature}`, function `{}`: while simplifying: {}",
            kind.name(),
            t.message()
        ))
        .help(t.help()));
    }
    if dag.nodes().len() > MAX_DAG_NODES {
        return Err(Error::plain(format!(
            "feature `{feature}`, function `{}`: the simplified code has {} nodes (the limit is {MAX_DAG_NODES})",
            kind.name(),
            dag.nodes().len()
        ))
        .help("lower the degree of p and z in the unknowns, or split the feature into several features"));
    }
    let ops = dag.ops(&roots);
    Ok(Function {
        kind,
        inputs,
        dag,
        roots,
        polys: Some(polys),
        ops,
    })
}

/// Of a function kept so far (from the expanded polynomials, or a factored form that
/// matched them) and a factored alternative (if any), the one with fewer operations
/// ([`Ops::total`]; the kept one on a tie), after checking that the alternative
/// computes the same outputs at random points (to 1e-9 of the largest output); the kept
/// one when it does not. The polynomials stay those of the expanded form.
fn smaller(kept: Function, factored: Option<Function>) -> Function {
    let Some(mut f) = factored else {
        return kept;
    };
    if f.ops.total() >= kept.ops.total() || !agrees(&f, &kept) {
        return kept;
    }
    f.polys = kept.polys;
    f
}

/// `f` with the common operand pairs of its sums and products shared
/// ([`crate::simplify::shared_pairs`]), where that saves operations.
fn paired(f: Function) -> Function {
    let (dag, roots) = crate::simplify::shared_pairs(&f.dag, &f.roots);
    let ops = dag.ops(&roots);
    if ops.total() >= f.ops.total() {
        return f;
    }
    Function {
        dag,
        roots,
        ops,
        ..f
    }
}

/// Largest number of terms of `w_zeta`'s expanded polynomials that are simplified in a
/// second variable order too ([`r_last`]); the README table's are 28 to 210 terms, but
/// angle_persp's 1 040 (whose factored form wins by far).
const REORDER_TERMS: usize = 300;

/// Number of terms of `polys`.
fn terms(polys: &[Poly]) -> usize {
    polys.iter().map(Poly::len).sum()
}

/// The function of `kind` computing `polys`, simplified with the rotation's entries after every other
/// variable: greedy Horner takes out the most frequent variable first, ties by index,
/// and R's entries come first in the model's layout. For W, whose entries are
/// `y η − ξ` with R in every term, taking the measurements, intrinsics and camera
/// position out first leaves the products of R's entries innermost, shared by more
/// entries: `centroid::w_zeta` 233 → 228 (θ_b); the smaller of the two orders is kept
/// ([`smaller`]). `None` where the simplification reports trouble.
fn r_last(syms: &crate::symbols::Symbols, kind: FunctionKind, polys: &[Poly]) -> Option<Function> {
    use crate::symbols::Sym;
    let mut vars: Vec<Var> = polys.iter().flat_map(|p| p.vars()).collect();
    vars.sort_unstable();
    vars.dedup();
    vars.sort_by_key(|&v| matches!(syms.sym(v), Sym::R(..)));
    // renumbered far above the model's variables, in that order
    const BASE: Var = 1 << 23;
    let index: rustc_hash::FxHashMap<Var, Var> = vars
        .iter()
        .enumerate()
        .map(|(i, &v)| (v, BASE + i as Var))
        .collect();
    let renamed: Vec<Poly> = polys.iter().map(|p| p.renamed(|v| index[&v])).collect();
    let (dag, roots) = crate::simplify::simplify(&renamed);
    if crate::poly::take_trouble().is_some() {
        return None;
    }
    let (dag, roots) = dag.substituted(&roots, |to, v| Some(to.input(vars[(v - BASE) as usize])));
    Some(Function {
        ops: dag.ops(&roots),
        dag,
        roots,
        polys: None,
        kind,
        inputs: kind.inputs(),
    })
}

/// Whether `a` and `b` give the same outputs at three pseudo-random points (every
/// variable in [−1, 1]), to 1e-9 of the largest output.
fn agrees(a: &Function, b: &Function) -> bool {
    same_values(&|val| a.eval(val), &|val| b.eval(val))
}

/// Values of a function at the point `val`.
type Values<'a> = &'a dyn Fn(&dyn Fn(Var) -> f64) -> Vec<f64>;

/// Whether `a` and `b` give the same values at three pseudo-random points (every
/// variable in [−1, 1]), to 1e-9 of `b`'s largest.
fn same_values(a: Values, b: Values) -> bool {
    (0..3u64).all(|trial| {
        let val = |v: Var| {
            let z = (u64::from(v) + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (trial << 40);
            (crate::identify::sampler::mix64(z) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (x, y) = (a(&val), b(&val));
        let scale = y.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        x.len() == y.len() && x.iter().zip(&y).all(|(p, q)| (p - q).abs() <= 1e-9 * scale)
    })
}

/// `y_c` simplified in eq. 16's form ([`crate::derive::Derived::y_c_weighted`]: each
/// row's `b_i Δy_i` weights computed once, not expanded into every term), the weights
/// then replaced by their expressions; checked against the expanded polynomials
/// `polys` at random points, and built from those when it does not match.
fn regressor(
    feature: &str,
    syms: &crate::symbols::Symbols,
    weighted: &[Vec<Poly>],
    polys: Vec<Poly>,
) -> Result<Function> {
    let kind = FunctionKind::YC;
    let f = poly_function(feature, kind, kind.inputs(), weighted.concat())?;
    let (dag, roots) = f
        .dag
        .substituted(&f.roots, |to, v| crate::derive::weight_node(to, syms, v));
    let (dag, roots) = crate::simplify::value_numbered(&dag, &roots);
    let f = Function {
        ops: dag.ops(&roots),
        dag,
        roots,
        polys: None,
        ..f
    };
    let eval_polys = |val: &dyn Fn(Var) -> f64| polys.iter().map(|p| p.eval(val)).collect();
    if !same_values(&|val| f.eval(val), &eval_polys) {
        return poly_function(feature, kind, kind.inputs(), polys);
    }
    Ok(Function {
        polys: Some(polys),
        ..f
    })
}

/// Whether `y_c`'s two-level form `f` ([`crate::factored::TwoLevel`]) can be kept
/// without simplifying eq. 16's form at all: eq. 16's polynomials `weighted` have more
/// than [`EXPANDED_TERMS_PER_OP`] times as many terms as `f` has operations
/// (simplified, they have had at least a fifth as many operations as terms on every
/// built-in, centroid's raw form the fewest with 804 for 3 453, so they would be
/// larger) and `f` computes the expanded polynomials `polys` at random points.
/// angle_persp: 4 816 terms against 826 operations, where eq. 16's form took a quarter
/// of the feature's generation time for 2 803 operations.
fn two_level_first(f: &Function, weighted: &[Vec<Poly>], polys: &[Poly]) -> bool {
    let n: usize = weighted.iter().map(|w| terms(w)).sum();
    let eval_polys = |val: &dyn Fn(Var) -> f64| polys.iter().map(|p| p.eval(val)).collect();
    f.ops.total() * EXPANDED_TERMS_PER_OP < n && same_values(&|val| f.eval(val), &eval_polys)
}

/// See [`two_level_first`].
const EXPANDED_TERMS_PER_OP: usize = 5;

/// Largest number of expression nodes of one simplified function. The built-in
/// features need at most 915 (angle_persp; `limits_have_margin_on_the_builtins` in
/// `vs-derive/tests/it/limits.rs` prints them), over 1000× less; a function this large
/// would be a source file of tens of megabytes.
pub const MAX_DAG_NODES: usize = 1_000_000;

/// Simplify every function of a feature.
///
/// # Errors
/// The exact arithmetic overflowed or grew past [`crate::poly::MAX_TERMS`]
/// while simplifying, or a function is larger than [`MAX_DAG_NODES`]: the
/// error names the feature and the function.
pub fn compile(analysis: Analysis) -> Result<Compiled> {
    use FunctionKind as F;
    let m = &analysis.model;
    let d = &analysis.derived;
    let name = m.name.as_str();
    let mut functions = Vec::new();
    let mut obs_roots: Vec<NodeId> = Vec::new();
    obs_roots.extend(&m.observe_y);
    obs_roots.extend(&m.observe_s);
    obs_roots.extend(&m.observe_z);
    obs_roots.extend(m.observe_points.iter().flatten());
    functions.push(Function {
        kind: F::Observe,
        inputs: F::Observe.inputs(),
        ops: m.observe.ops(&obs_roots),
        dag: m.observe.clone(),
        roots: obs_roots,
        polys: None,
    });
    // the smallest of the expanded form and the factored ones (crate::factored),
    // one job per function, on worker threads (the longest first)
    let factored = crate::factored::Input::of(&analysis);
    let two_level = factored.as_ref().and_then(crate::factored::TwoLevel::new);
    let wz = d.w_zeta_polys();
    let jobs = vec![
        (F::YC, d.y_c.concat()),
        (F::AC, d.a_c.concat()),
        (F::DzDxi, d.dz.concat()),
        (F::WZeta, wz),
        (F::ZHat, d.z_hat.clone()),
        (F::ThetaOf, d.theta_of.clone()),
    ];
    type Job = std::result::Result<Function, crate::error::Detached>;
    let best = |(kind, polys): (FunctionKind, Vec<Poly>)| -> (Job, usize) {
        let f = (|| {
            // y_c's two-level form first: where it is far smaller, eq. 16's form is
            // not simplified at all
            let two_yc = (kind == F::YC).then(|| {
                two_level
                    .as_ref()
                    .and_then(|t| t.function(kind, usize::MAX))
            });
            let two_yc = match two_yc {
                Some(Some(f)) if two_level_first(&f, &d.y_c_weighted, &polys) => {
                    return Ok(Function {
                        polys: Some(polys),
                        ..f
                    });
                }
                other => other,
            };
            let expanded = if kind == F::YC {
                regressor(name, &m.syms, &d.y_c_weighted, polys)?
            } else {
                poly_function(name, kind, kind.inputs(), polys)?
            };
            if kind == F::ThetaOf {
                return Ok(expanded);
            }
            // the forms built on the factored definition, each kept where smaller
            type Form = fn(&crate::factored::Input, FunctionKind) -> Option<Function>;
            let forms: [Form; 4] = [
                crate::factored::direct,
                crate::factored::adjoint,
                crate::factored::reverse,
                crate::factored::bilinear,
            ];
            // `w_zeta`'s forms (a few hundred operations at most) are compared with
            // their operand pairs shared, where the pairing changes which is smaller
            // (centroid 247 → 233); the larger functions' forms are compared as they
            // are and only the one kept is paired (three times the pairing time for
            // 10 operations in all)
            let pair_first = |f: Function| if kind == F::WZeta { paired(f) } else { f };
            let expanded = pair_first(expanded);
            // `w_zeta`'s expanded polynomials also in a second Horner order, R last
            let expanded = match (kind, &expanded.polys) {
                (F::WZeta, Some(polys)) if terms(polys) <= REORDER_TERMS => {
                    let alt = r_last(&m.syms, kind, polys);
                    smaller(expanded, alt.map(paired))
                }
                _ => expanded,
            };
            let direct = forms.iter().fold(expanded, |best, form| {
                smaller(
                    best,
                    factored
                        .as_ref()
                        .and_then(|f| form(f, kind))
                        .map(pair_first),
                )
            });
            let budget = direct.ops.total();
            let two = match two_yc {
                Some(two) => two,
                None => two_level.as_ref().and_then(|t| t.function(kind, budget)),
            };
            Ok(smaller(direct, two.map(pair_first)))
        })()
        // w_zeta's candidates were paired already
        .map(|f| if kind == F::WZeta { f } else { paired(f) })
        .map_err(Error::detach);
        // this thread's largest product, for the caller's (crate::poly::take_peak_terms)
        (f, crate::poly::take_peak_terms())
    };
    let order: Vec<FunctionKind> = jobs.iter().map(|(k, _)| *k).collect();
    let peak_before = crate::poly::take_peak_terms();
    let done = crate::limits::parallel_map(jobs, best);
    crate::poly::note_peak_terms(done.iter().map(|r| r.1).max().unwrap_or(0).max(peak_before));
    let mut done: Vec<Option<Job>> = done.into_iter().map(|r| Some(r.0)).collect();
    // in the module's order (FunctionKind::ALL, after `observe`)
    for kind in F::ALL.into_iter().skip(1) {
        let i = order
            .iter()
            .position(|&k| k == kind)
            .expect("a job per kind");
        functions.push(done[i].take().expect("one result per job")?);
    }
    let from_image = m.image.clone().map(|im| {
        let roots: Vec<NodeId> = im.y.iter().chain(&im.s).copied().collect();
        Function {
            kind: F::FromImage,
            inputs: F::FromImage.inputs(),
            ops: im.dag.ops(&roots),
            dag: im.dag,
            roots,
            polys: None,
        }
    });
    // sanity: the layout assigns every variable of every function to one of its inputs
    for f in functions.iter().chain(from_image.as_ref().ok()) {
        for &v in f.dag.nodes().iter().filter_map(|n| match n {
            crate::expr::Node::Input(v) => Some(v),
            _ => None,
        }) {
            debug_assert!(
                f.slot(&m.syms, v)
                    .map(|s| s.0)
                    .or(input_of(m.syms.sym(v)))
                    .is_some_and(|i| f.inputs.contains(&i)),
                "{}: variable {:?} is not an input",
                f.name(),
                m.syms.sym(v)
            );
        }
    }
    debug_assert!(functions
        .iter()
        .map(|f| f.kind)
        .eq(FunctionKind::ALL.into_iter()));
    Ok(Compiled {
        analysis,
        functions,
        from_image,
    })
}

/// Which input array a symbol lives in (`Kinv` is derived from `K`).
pub fn input_of(s: Sym) -> Option<Input> {
    Some(match s {
        Sym::Lambda(_) => Input::Lambda,
        Sym::R(..) => Input::R,
        Sym::C(_) => Input::C,
        Sym::T(_) => Input::T,
        Sym::K(..) | Sym::Kinv(..) => Input::K,
        Sym::S(_) => Input::S,
        Sym::Y(_) => Input::Y,
        Sym::Dy(_) => Input::Dy,
        Sym::B(_) => Input::B,
        Sym::Theta(_) => Input::Theta,
        Sym::Xi(_) => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reduce::Parameterization;

    /// The built-in features (`features/*.vs`).
    const BUILTINS: [&str; 9] = [
        "point",
        "line",
        "distance",
        "angle",
        "angle_persp",
        "centroid",
        "area_paper",
        "area_det",
        "points3",
    ];

    /// The analysis of built-in feature `name` (features/NAME.vs) in `param`.
    fn builtin(name: &str, param: Parameterization) -> crate::Analysis {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../features");
        let src = std::fs::read_to_string(dir.join(format!("{name}.vs"))).unwrap();
        crate::analyze_str_with(&src, None, param).unwrap()
    }

    /// The premise of [`two_level_first`]: simplified, eq. 16's form of `y_c` has at
    /// least 1 / [`EXPANDED_TERMS_PER_OP`] as many operations as terms on every
    /// built-in, raw and reduced (so where the two-level form has fewer operations than
    /// that, eq. 16's form cannot win). A feature that breaks it fails here.
    #[test]
    fn eq16_form_has_a_fifth_as_many_operations_as_terms() {
        for name in BUILTINS {
            for param in [Parameterization::Raw, Parameterization::Reduced] {
                let a = builtin(name, param);
                let w = a.derived.y_c_weighted.concat();
                let terms: usize = w.iter().map(Poly::len).sum();
                let f =
                    poly_function(name, FunctionKind::YC, FunctionKind::YC.inputs(), w).unwrap();
                let ops = f.ops.total();
                assert!(
                    ops * EXPANDED_TERMS_PER_OP >= terms,
                    "{name} {param:?}: {ops} operations for {terms} terms"
                );
            }
        }
    }

    /// Every built-in's `z_hat`, `a_c`, `dz_dxi`, `y_c` and `w_zeta`, raw and reduced,
    /// compute their polynomials at random points (whichever form was kept), and the
    /// factored form is kept where it is smaller than the expanded one: every one of them
    /// for angle and angle_persp, whose products of shared factors the expanded
    /// polynomials lose (angle_persp: `w_zeta` 839 operations expanded and simplified,
    /// about 250 factored; `z_hat` 614 against about 180; `a_c` 1296 against about 560
    /// and `dz_dxi` 1257 against about 350, both by reverse accumulation
    /// ([`crate::factored::reverse`]); `y_c` 2928 against about 830), and `w_zeta` for
    /// line.
    #[test]
    fn factored_functions_are_the_smaller_form_and_equal_their_polynomials() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../features");
        let mut factored = Vec::new();
        for name in BUILTINS {
            let src = std::fs::read_to_string(dir.join(format!("{name}.vs"))).unwrap();
            for param in [Parameterization::Raw, Parameterization::Reduced] {
                let c = crate::compile_str_with(&src, None, param).unwrap();
                for kind in [
                    FunctionKind::ZHat,
                    FunctionKind::AC,
                    FunctionKind::DzDxi,
                    FunctionKind::YC,
                    FunctionKind::WZeta,
                ] {
                    let f = c.function(kind);
                    let polys = f
                        .polys
                        .as_ref()
                        .expect("the function keeps its polynomials");
                    for trial in 0..4u32 {
                        let val = |v: Var| (f64::from(v * 7 + trial * 13) * 0.37).sin();
                        let got = f.eval(&val);
                        let want: Vec<f64> = polys.iter().map(|p| p.eval(&val)).collect();
                        let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                            assert!(
                                (g - w).abs() <= 1e-9 * scale,
                                "{name} {param:?} {kind} output {k}: {g} against {w}"
                            );
                        }
                    }
                    let expanded =
                        poly_function(name, kind, f.inputs.clone(), polys.clone()).unwrap();
                    let (ours, theirs) = (f.ops.total(), expanded.ops.total());
                    assert!(ours <= theirs, "{name} {kind}: the larger form kept");
                    if ours < theirs {
                        factored.push((name, param, kind, ours, theirs));
                    }
                }
            }
        }
        let kept = |n: &str, k: FunctionKind| factored.iter().any(|f| f.0 == n && f.2 == k);
        for n in ["angle", "line", "angle_persp"] {
            assert!(
                kept(n, FunctionKind::WZeta),
                "{n}: factored w_zeta not kept ({factored:?})"
            );
        }
        for n in ["angle", "angle_persp"] {
            for k in [
                FunctionKind::ZHat,
                FunctionKind::AC,
                FunctionKind::DzDxi,
                FunctionKind::YC,
            ] {
                assert!(kept(n, k), "{n}: factored {k} not kept ({factored:?})");
            }
        }
        let persp = |k: FunctionKind| {
            factored
                .iter()
                .find(|f| f.0 == "angle_persp" && f.1 == Parameterization::Reduced && f.2 == k)
                .map(|f| (f.3, f.4))
                .unwrap()
        };
        // (kind, ours below, the expanded form above)
        for (k, ours, expanded) in [
            (FunctionKind::WZeta, 300, 800),
            (FunctionKind::ZHat, 250, 550),
            (FunctionKind::AC, 650, 1200),
            (FunctionKind::DzDxi, 450, 1200),
            (FunctionKind::YC, 950, 2800),
        ] {
            let (o, e) = persp(k);
            assert!(o < ours && e > expanded, "angle_persp {k}: {o} against {e}");
        }
        // centroid's a_c and y_c from the two-level form with K R's combinations written
        // out (`factored::Atoms::poly`): 469 and 703 operations, 554 and 812 without
        let centroid = |k: FunctionKind| {
            factored
                .iter()
                .find(|f| f.0 == "centroid" && f.1 == Parameterization::Reduced && f.2 == k)
                .map(|f| f.3)
        };
        assert!(
            centroid(FunctionKind::AC).is_some_and(|o| o < 520),
            "{factored:?}"
        );
        assert!(
            centroid(FunctionKind::YC).is_some_and(|o| o < 760),
            "{factored:?}"
        );
    }

    /// `a_c` and `dz_dxi` by reverse accumulation on the coefficient DAG
    /// ([`crate::factored::reverse`]): for every built-in, raw and reduced, where it
    /// exists (kept or not), it equals the expanded polynomials at random points (R any
    /// matrix: no identity of rotations is used); it exists for every feature here (no
    /// coefficient that moves with the camera has a division), and for angle_persp it is
    /// the form kept, about half the two-level form (1141 operations before).
    #[test]
    fn reverse_a_c_and_dz_dxi_equal_their_polynomials() {
        for name in BUILTINS {
            for param in [Parameterization::Raw, Parameterization::Reduced] {
                let a = builtin(name, param);
                let input = crate::factored::Input::of(&a).unwrap();
                assert!(crate::factored::reverse(&input, FunctionKind::YC).is_none());
                for (kind, polys) in [
                    (FunctionKind::AC, a.derived.a_c.concat()),
                    (FunctionKind::DzDxi, a.derived.dz.concat()),
                ] {
                    let f = crate::factored::reverse(&input, kind)
                        .unwrap_or_else(|| panic!("{name} {param:?} {kind}: no reverse form"));
                    let eval_polys =
                        |val: &dyn Fn(Var) -> f64| polys.iter().map(|p| p.eval(val)).collect();
                    assert!(
                        same_values(&|val| f.eval(val), &eval_polys),
                        "{name} {param:?} {kind}"
                    );
                    if name == "angle_persp" {
                        let n = f.ops.total();
                        let most = if kind == FunctionKind::AC { 600 } else { 400 };
                        assert!(n <= most, "{name} {param:?} {kind}: {n} operations");
                    }
                }
            }
        }
    }

    /// `w_zeta` by reverse accumulation ([`crate::factored::adjoint`]): for line (θ is λ)
    /// it exists, equals the expanded polynomials at random points and is smaller than
    /// both the expanded form and the one from the coefficients (99 operations before:
    /// the row adjoints `K⁻¹(y_i e_z − e_i)`, carried back through `c × ·` and `Rᵀ`, are
    /// shared by the six entries of a row); for angle (θ products of two unknowns'
    /// coordinates) the mixed second derivatives, 51 operations against 63 from the
    /// coefficients; for centroid (θ of degree 3) there is none.
    #[test]
    fn adjoint_w_zeta_of_linear_and_bilinear_features() {
        let analysis = |name: &str| builtin(name, Parameterization::Raw);
        let a = analysis("line");
        let input = crate::factored::Input::of(&a).unwrap();
        let adj = crate::factored::adjoint(&input, FunctionKind::WZeta).unwrap();
        assert!(crate::factored::adjoint(&input, FunctionKind::ZHat).is_none());
        let wz = a.derived.w_zeta_polys();
        let expanded = poly_function(
            "line",
            FunctionKind::WZeta,
            FunctionKind::WZeta.inputs(),
            wz.clone(),
        )
        .unwrap();
        let direct = crate::factored::direct(&input, FunctionKind::WZeta).unwrap();
        let eval_polys = |val: &dyn Fn(Var) -> f64| wz.iter().map(|p| p.eval(val)).collect();
        assert!(same_values(&|val| adj.eval(val), &eval_polys));
        let (n, e, d) = (adj.ops.total(), expanded.ops.total(), direct.ops.total());
        assert!(
            n < e.min(d) && n <= 90,
            "adjoint {n}, expanded {e}, direct {d}"
        );
        // angle: θ the products of two directions' coordinates, W the mixed second
        // derivatives (the gradient along u1 differentiated along u2)
        let a = analysis("angle");
        let input = crate::factored::Input::of(&a).unwrap();
        let adj = crate::factored::adjoint(&input, FunctionKind::WZeta).unwrap();
        let wz = a.derived.w_zeta_polys();
        let eval_polys = |val: &dyn Fn(Var) -> f64| wz.iter().map(|p| p.eval(val)).collect();
        assert!(same_values(&|val| adj.eval(val), &eval_polys));
        let direct = crate::factored::direct(&input, FunctionKind::WZeta).unwrap();
        let (n, d) = (adj.ops.total(), direct.ops.total());
        assert!(n < d && n <= 55, "angle: adjoint {n}, direct {d}");
        // centroid: θ has monomials of degree 3, not handled
        let a = analysis("centroid");
        let input = crate::factored::Input::of(&a).unwrap();
        assert!(crate::factored::adjoint(&input, FunctionKind::WZeta).is_none());
    }

    /// [`r_last`]: `w_zeta`'s expanded polynomials in the second variable order compute
    /// the same values and, for the centroid (θ_b), fewer operations than in the
    /// model's order, both with their operand pairs shared.
    #[test]
    fn w_zeta_with_rotation_last_equals_its_polynomials_and_is_smaller_for_the_centroid() {
        let a = builtin("centroid", Parameterization::Reduced);
        let wz = a.derived.w_zeta_polys();
        let kind = FunctionKind::WZeta;
        let normal = paired(poly_function("centroid", kind, kind.inputs(), wz.clone()).unwrap());
        let alt = paired(r_last(&a.model.syms, kind, &wz).unwrap());
        let eval_polys = |val: &dyn Fn(Var) -> f64| wz.iter().map(|p| p.eval(val)).collect();
        assert!(same_values(&|val| alt.eval(val), &eval_polys));
        let (n, r) = (normal.ops.total(), alt.ops.total());
        assert!(r < n, "R last {r}, model's order {n}");
    }

    /// `w_zeta` Jacobian first ([`crate::factored::bilinear`]): for angle_persp (θ the
    /// products of two lines' coordinates, raw and reduced) it equals the expanded
    /// polynomials at random points and is smaller than the forms from the coefficients
    /// and by reverse accumulation (233 and 288 raw θ before it; 198 with it); for line
    /// (θ is λ) and centroid (θ of degree 3) there is none.
    #[test]
    fn bilinear_w_zeta_jacobian_first() {
        for param in [Parameterization::Raw, Parameterization::Reduced] {
            let a = builtin("angle_persp", param);
            let input = crate::factored::Input::of(&a).unwrap();
            let bil = crate::factored::bilinear(&input, FunctionKind::WZeta).unwrap();
            assert!(crate::factored::bilinear(&input, FunctionKind::ZHat).is_none());
            let wz = a.derived.w_zeta_polys();
            let eval_polys = |val: &dyn Fn(Var) -> f64| wz.iter().map(|p| p.eval(val)).collect();
            assert!(same_values(&|val| bil.eval(val), &eval_polys), "{param:?}");
            let direct = crate::factored::direct(&input, FunctionKind::WZeta).unwrap();
            let adj = crate::factored::adjoint(&input, FunctionKind::WZeta).unwrap();
            let (n, d, r) = (bil.ops.total(), direct.ops.total(), adj.ops.total());
            assert!(
                n < d.min(r) && n <= 200,
                "{param:?}: bilinear {n}, direct {d}, adjoint {r}"
            );
        }
        for name in ["line", "centroid"] {
            let a = builtin(name, Parameterization::Raw);
            let input = crate::factored::Input::of(&a).unwrap();
            assert!(crate::factored::bilinear(&input, FunctionKind::WZeta).is_none());
        }
    }
}
