//! Simplification: polynomials to a small shared DAG.
//!
//! The pipeline ([`simplify`]) has four steps, each measurable on its own:
//!
//! 1. [`lower_all`]: every polynomial is normalized (`p = ± c · m · q`:
//!    `c` the most frequent absolute coefficient, `m` the monomial GCD, sign
//!    so that `q`'s first term is positive) and `q` is lowered by greedy
//!    multivariate Horner (the variable occurring in most terms first, ties
//!    by index); monomials are chains of products over their prefixes, so
//!    `x·y·z` and `x·y·w` share `x·y`. For each top-level polynomial two
//!    alternatives are also tried (collecting by a block of mutually
//!    exclusive linear variables, as θ is in `ξ θ + ς`; a plain sum of
//!    products) and one is kept if it adds clearly fewer operations to what
//!    the DAG already holds. All outputs go into one hash-consed DAG with
//!    canonical operand order, so equal subexpressions are computed once.
//! 2. [`factor`]: the same greedy Horner once more, on the DAG, with shared
//!    nodes in the role of variables (`x·s + y·s → (x + y)·s`).
//! 3. [`rewrite`]: bounded equality saturation with egg on small single-use
//!    regions (see [`EggConfig`]); a result is kept only if it is strictly
//!    cheaper.
//! 4. [`fold_neg`]: negated summands become subtractions (also run before
//!    egg: `a − b − c` as `a − (b + c)` can share `b + c`).
//!
//! [`value_numbered`] is the last step of the forms derived on the factored definition
//! (`crate::factored`) and of `Y_c` in eq. 16's form (`compile::regressor`), not of the
//! expanded forms above (where it found 5 operations in all): nodes of equal value are
//! merged, whatever their shapes, by exact evaluation in a prime field at two
//! pseudo-random points.
//!
//! `shared_pairs` (`pairs.rs`) is the last step of every generated function, whichever
//! form won (`crate::compile`): a pair of operands that several n-ary sums (products)
//! contain, e.g. `2·y` in `2·y·X` and `2·y·Z`, is computed once.
//!
//! All steps are deterministic: no hash-map iteration order reaches the
//! output, and egg is limited by node and iteration counts, never by time.
//! (Compare results by `dag.nodes()`: `Dag`'s own `Debug` also prints its
//! index map, whose order is random.)
//!
//! Measured on the built-in features (54 functions, 40 263 terms; see
//! `bench/README.md`): naive sums of products 293 664 operations, greedy
//! Horner per output 62 061, with sharing 17 657, with the alternatives
//! 16 720, after `factor` 16 380, after egg 16 373 (`sympy.cse`: 93 299).
//!
//! ```
//! use vs_derive::poly::Poly;
//! use vs_derive::simplify::simplify;
//! let (x, y, z) = (Poly::var(0), Poly::var(1), Poly::var(2));
//! // x·y + x·z + y·z·x·x  ->  x·(y + z + x·y·z) or similar
//! let p = &(&x.mul(&y) + &x.mul(&z)) + &x.pow(2).mul(&y).mul(&z);
//! let (dag, roots) = simplify(std::slice::from_ref(&p));
//! assert!(dag.ops(&roots).total() < 7);
//! let at = |v: u32| [1.5, -2.0, 0.25][v as usize];
//! assert!((dag.eval(&roots, &at)[0] - p.eval(&at)).abs() < 1e-12);
//! ```
mod build;
mod distribute;
mod factor;
mod lower;
pub(crate) mod numbering;
mod pairs;
mod saturate;
#[cfg(test)]
pub(crate) mod testdata;
#[cfg(test)]
mod tests;

pub(crate) use distribute::{distribute, distribute_bound};
pub(crate) use pairs::shared_pairs;
pub use saturate::EggStats;

use crate::expr::{Dag, NodeId, Ops};
use crate::poly::Poly;
use build::{Builder, Nodes};

/// How [`lower_all_with`] lowers each polynomial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// Greedy multivariate Horner only.
    Greedy,
    /// Plain sum of products (monomials still shared through the DAG): the
    /// baseline that Horner is measured against.
    SumOfProducts,
    /// Per polynomial, greedy Horner, linear-block collection or (for up to
    /// 64 terms) a sum of products, whichever adds the fewest operations to
    /// the DAG built so far; an alternative must save more than 4 operations
    /// to replace greedy, since the choice is myopic (what one output gains
    /// can leave later outputs less to share).
    Best,
}

/// Limits of the egg pass. Only sizes and iteration counts, so that the
/// result never depends on the machine's speed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EggConfig {
    /// Largest region handed to egg, in binary operations (negations count).
    pub max_region: usize,
    /// E-graph node limit (checked by egg after each rule's application).
    pub node_limit: usize,
    /// Iteration limit.
    pub iter_limit: usize,
    /// Also distribute (`a·(b + c) → a·b + a·c`), so that egg can undo and
    /// redo Horner's choices inside a region, not only factor further.
    pub expand: bool,
}

impl Default for EggConfig {
    fn default() -> Self {
        EggConfig {
            max_region: 12,
            node_limit: 4_000,
            iter_limit: 8,
            expand: false,
        }
    }
}

/// Configuration of [`simplify_with`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Config {
    /// Lowering strategy.
    pub strategy: Strategy,
    /// Run [`factor`] (Horner over shared DAG nodes).
    pub factor: bool,
    /// The egg pass, or `None` to skip it.
    pub egg: Option<EggConfig>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            strategy: Strategy::Best,
            factor: true,
            egg: Some(EggConfig::default()),
        }
    }
}

/// Operation counts along the pipeline (all with sharing, as [`Dag::ops`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Report {
    /// Each polynomial as a plain sum of products, nothing shared
    /// ([`naive_ops`]).
    pub naive: Ops,
    /// After lowering (step 1).
    pub lowered: Ops,
    /// After [`factor`] (equal to `lowered` when it is off).
    pub factored: Ops,
    /// After the first [`fold_neg`] (which can only lower the count, by
    /// sharing the negated part of a sum).
    pub folded: Ops,
    /// After egg (step 2); equal to `folded` when egg is off.
    pub rewritten: Ops,
    /// After the final [`fold_neg`]: what the DAG costs.
    pub final_: Ops,
    /// What the egg pass did.
    pub egg: EggStats,
}

/// Lower one polynomial into `dag` (greedy Horner or an alternative, by
/// marginal cost as in [`Strategy::Best`]) and return its node.
///
/// Copies `dag` into a scratch builder, so the cost is linear in the DAG's
/// size: to lower many polynomials use [`lower_all`].
pub fn lower(dag: &mut Dag, p: &Poly) -> NodeId {
    let mut b = Builder::from_dag(dag);
    let old = b.len();
    let root = lower::Lowerer::new(&mut b).lower(p, Strategy::Best);
    // append the new nodes; ids are the same because `dag` has the same nodes
    for id in old..b.len() {
        let got = dag.add(b.node(id).clone());
        debug_assert_eq!(got, id);
    }
    root
}

/// Lower all polynomials into one shared DAG ([`Strategy::Best`]).
pub fn lower_all(polys: &[Poly]) -> (Dag, Vec<NodeId>) {
    lower_all_with(polys, Strategy::Best)
}

/// [`lower_all`] with an explicit strategy.
pub fn lower_all_with(polys: &[Poly], strategy: Strategy) -> (Dag, Vec<NodeId>) {
    build::to_dag(lower_nodes(polys, strategy))
}

fn lower_nodes(polys: &[Poly], strategy: Strategy) -> Nodes {
    let mut b = Builder::new();
    let mut l = lower::Lowerer::new(&mut b);
    let roots: Vec<NodeId> = polys.iter().map(|p| l.lower(p, strategy)).collect();
    b.compact(&roots)
}

/// Bounded egg pass on small regions of `dag`; returns the rewritten DAG,
/// its roots and what was done. Never increases `dag.ops(roots)`.
pub fn rewrite(dag: &Dag, roots: &[NodeId], cfg: &EggConfig) -> (Dag, Vec<NodeId>, EggStats) {
    let (n, st) = saturate::rewrite(dag.nodes(), roots, cfg);
    let (d, r) = build::to_dag(n);
    (d, r, st)
}

/// Horner over DAG nodes: factor nodes that are common to several terms of
/// a sum out of it (`x·s + y·s → (x + y)·s` for a shared `s`), for sums of
/// any size; a sum is replaced only if that is strictly cheaper.
pub fn factor(dag: &Dag, roots: &[NodeId]) -> (Dag, Vec<NodeId>) {
    build::to_dag(factor::factor_sums(dag.nodes(), roots).0)
}

/// Turn `a + (−b)` into `a − b` throughout. Never increases the operation
/// count; it can lower it, since the negated part becomes a sum of its own
/// that may already exist (`a − b − c` as `a − (b + c)`).
pub fn fold_neg(dag: &Dag, roots: &[NodeId]) -> (Dag, Vec<NodeId>) {
    build::to_dag(build::fold_neg(dag.nodes(), roots))
}

/// Exact value numbering (evaluation in 𝔽ₚ, p = 2⁶¹ − 1, at two pseudo-random points;
/// module `numbering`): nodes that compute the
/// same polynomial, whatever their shapes, are computed once (`(a − b) + (b − a)` is
/// 0, `x·(y + z)` and `x·y + x·z` one node), then [`fold_neg`]. Never increases the
/// operation count.
pub fn value_numbered(dag: &Dag, roots: &[NodeId]) -> (Dag, Vec<NodeId>) {
    match numbering::numbered(dag.nodes(), roots) {
        Some(n) => build::to_dag(build::fold_neg(&n.0, &n.1)),
        None => dag.restricted(roots),
    }
}

/// The full pipeline with the default [`Config`].
pub fn simplify(polys: &[Poly]) -> (Dag, Vec<NodeId>) {
    let (d, r, _) = simplify_with(polys, &Config::default());
    (d, r)
}

/// The full pipeline: [`lower_all_with`], [`factor`], [`fold_neg`],
/// [`rewrite`], [`fold_neg`]. (Folding before egg matters: splitting
/// `a − b − c` into `a − (b + c)` lets `b + c` be shared with other outputs.)
pub fn simplify_with(polys: &[Poly], cfg: &Config) -> (Dag, Vec<NodeId>, Report) {
    let ops = |n: &Nodes| build::ops_of(&n.0, &n.1);
    let n = lower_nodes(polys, cfg.strategy);
    let lowered = ops(&n);
    let n = if cfg.factor {
        factor::factor_sums(&n.0, &n.1).0
    } else {
        n
    };
    let factored = ops(&n);
    let n = build::fold_neg(&n.0, &n.1);
    let folded = ops(&n);
    let (n, egg) = match &cfg.egg {
        Some(e) => saturate::rewrite(&n.0, &n.1, e),
        None => (n, EggStats::default()),
    };
    let rewritten = ops(&n);
    let n = build::fold_neg(&n.0, &n.1);
    let final_ = ops(&n);
    let (d, r) = build::to_dag(n);
    let report = Report {
        naive: naive_ops(polys),
        lowered,
        factored,
        folded,
        rewritten,
        final_,
        egg,
    };
    (d, r, report)
}

/// Operations of the polynomials written as plain sums of products with
/// nothing shared: `len − 1` additions per polynomial and, per term,
/// `degree − 1` multiplications plus one for a coefficient other than ±1.
pub fn naive_ops(polys: &[Poly]) -> Ops {
    let mut ops = Ops::default();
    for p in polys {
        ops.add += p.len().saturating_sub(1);
        for (m, c) in p.terms() {
            let d = m.degree() as usize;
            let coef = usize::from(!c.abs().is_one());
            ops.mul += (d + coef).saturating_sub(1);
        }
    }
    ops
}

/// One term `[coef_num, coef_den, [[var, exp], ...]]` (integers of up to 128 bits).
#[derive(serde::Serialize)]
struct JsonTerm<'a>(i128, i128, &'a [(crate::poly::Var, u32)]);

fn json_outputs(polys: &[Poly]) -> Vec<Vec<JsonTerm<'_>>> {
    polys
        .iter()
        .map(|p| {
            p.terms()
                .map(|(m, c)| JsonTerm(c.num(), c.den(), &m.0))
                .collect()
        })
        .collect()
}

/// The polynomials as JSON: a list of outputs, each a list of terms
/// `[coef_num, coef_den, [[var, exp], ...]]` (the input format of
/// `bench/sympy_compare.py`). Numbers are written as integers, which may
/// exceed 64 bits.
pub fn to_json(polys: &[Poly]) -> String {
    serde_json::to_string(&json_outputs(polys)).unwrap_or_default()
}

/// Operation counts of [`function_json`].
#[derive(serde::Serialize)]
struct JsonOps {
    add: usize,
    mul: usize,
    div: usize,
    sqrt: usize,
}

#[derive(serde::Serialize)]
struct JsonFunction<'a> {
    name: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    ops: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ops_detail: Option<JsonOps>,
    outputs: Vec<Vec<JsonTerm<'a>>>,
}

/// One entry of the list that `bench/sympy_compare.py` reads:
/// `{"name": ..., "ops": <our total>, "outputs": to_json(polys)}`.
pub fn function_json(name: &str, polys: &[Poly], ops: Option<Ops>) -> String {
    let f = JsonFunction {
        name,
        ops: ops.map(|o| o.total()),
        ops_detail: ops.map(|o| JsonOps {
            add: o.add,
            mul: o.mul,
            div: o.div,
            sqrt: o.sqrt,
        }),
        outputs: json_outputs(polys),
    };
    // serializing plain integers and strings cannot fail
    serde_json::to_string(&f).unwrap_or_default()
}
