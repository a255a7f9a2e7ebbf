//! The generated functions derived from the factored model ([`crate::model::Factored`]):
//! the coefficients of θ's monomials as the definition factors them, instead of the
//! expanded polynomials (issue 14). [`crate::compile`] keeps each such function only
//! where it is smaller than the one from the expanded polynomials and computes the same
//! values at random points.
//!
//! - `z_hat`, `w_zeta`: built directly on the coefficient DAG (`ẑ = η θ + γ`,
//!   `W = y η − ξ`, `ζ = y γ − ς`).
//! - `w_zeta` of a feature whose θ is the products of two parameters' components, also
//!   Jacobian first over a cut of the definition's DAG ([`bilinear`]: `W_ab = A_a ·
//!   X_b` for angle_persp).
//! - `w_zeta` of a feature whose θ is λ itself, also by reverse accumulation on the
//!   definition's own expressions ([`adjoint`]: `W_i = ∂(y_i z_i − p_i)/∂λ`, each row's
//!   adjoint carried back once through the definition's linear maps and shared by the
//!   row's entries).
//! - `a_c`, `dz_dxi`, `y_c`: two levels. Each coefficient is written as a polynomial
//!   over *atoms*, the sums that a product in the definition multiplies (e.g.
//!   `α_j = ν1ᵀA_j` in `η_jk = α_j β_k`), and over the known quantities outside them;
//!   its twist derivative is taken by the chain rule (DESIGN §1's motion rules for R and
//!   c, and an atom's derivative forward-mode on the DAG). An atom's derivative enters
//!   the outer polynomials in its *moving form*: expanded, collected by the monomials
//!   of the quantities that do not move (intrinsics, measurements), each cofactor (a
//!   sum of products of R and c) made monic and one atom by its value. So
//!   `d(ν1ᵀA_a) = ν1_y k₁₁ μ_a` and `d(A_a)_y = k₁₁ μ_a` share the atom `μ_a` (here
//!   the z component of the moment column that ω_x rotates into view) instead of being
//!   two unrelated atoms: angle_persp `y_c` 1311 → 997. The existing simplifier
//!   (Horner and CSE) then runs on these small outer polynomials, where it finds
//!   `Σ_j dα_j (Σ_k β_k θ_jk)` (in `y_c` with the atoms taking Horner's ties before
//!   the model's variables: 969 → 826); [`crate::simplify::distribute`] moves a
//!   factor that Horner took out of every entry into the shared sums it multiplies
//!   (997 → 969), and the atoms' expressions are put back. A sum that is the only sum
//!   of its product and a linear combination of atoms is written as that combination
//!   ([`Atoms::poly`]: centroid `y_c` 812 → 703).
// Index loops mirror the math (rows i, twist directions j, θ entries k).
#![allow(clippy::needless_range_loop)]

use rustc_hash::FxHashMap;

use crate::compile::{Function, FunctionKind};
use crate::expr::{Dag, Node, NodeId};
use crate::model::{LamAlg, LamPoly};
use crate::poly::{Mono, Poly, Rat, Var};
use crate::symbols::Sym;
use crate::Analysis;

/// What the factored forms need of an [`Analysis`]: the layout, the factored rows'
/// coefficient DAG and their `p_i`, `z_i`, and θ's monomials. It holds no source
/// spans, so the functions can be built on worker threads.
#[derive(Clone)]
pub(crate) struct Input<'a> {
    syms: crate::symbols::Symbols,
    dag: &'a Dag,
    /// `(p_i, z_i)` of each row.
    rows: Vec<(&'a LamPoly, &'a LamPoly)>,
    theta: &'a [Mono],
    /// The rows with λ as inputs, nothing expanded ([`adjoint`]).
    lambda: Option<&'a crate::model::LambdaRows>,
    /// The declared parameter of each λ component (index into λ).
    param_of: Vec<usize>,
}

impl<'a> Input<'a> {
    /// The factored rows of the model (`None` when the model has none).
    pub(crate) fn of(analysis: &'a Analysis) -> Option<Input<'a>> {
        let m = &analysis.model;
        let f = m
            .factored
            .as_ref()
            .filter(|f| f.rows.len() == m.rows.len())?;
        Some(Input {
            syms: m.syms,
            dag: &f.dag,
            rows: f.rows.iter().map(|r| (&r.p, &r.z)).collect(),
            theta: &analysis.derived.theta,
            lambda: m.lambda.as_ref().filter(|l| l.rows.len() == m.rows.len()),
            param_of: m
                .params
                .iter()
                .enumerate()
                .flat_map(|(i, p)| std::iter::repeat_n(i, p.kind.component_names().len()))
                .collect(),
        })
    }

    /// An algebra over a copy of the coefficient DAG, to build on.
    fn alg(&self) -> LamAlg {
        LamAlg {
            syms: self.syms,
            dag: self.dag.clone(),
        }
    }
}

/// `z_hat` or `w_zeta` from the factored rows of the model ([`crate::model::Factored`]),
/// with ξ, η, ς, γ the coefficients of θ's monomials (the base monomials in the
/// reduced form, whose columns the reduction keeps) as the definition factors them:
/// `ẑ_i = Σ_k η_ik θ_k + γ_i`; `W[i][k] = y_i η_ik − ξ_ik` and `ζ_i = y_i γ_i − ς_i`.
/// `None` without factored rows, or for another kind.
pub(crate) fn direct(input: &Input, kind: FunctionKind) -> Option<Function> {
    if !matches!(kind, FunctionKind::ZHat | FunctionKind::WZeta) {
        return None;
    }
    let mut alg = input.alg();
    let zero = alg.dag.constant(Rat::ZERO);
    let one = Mono::one();
    let coef = |p: &LamPoly, k: &Mono| p.get(k).copied().unwrap_or(zero);
    // y η − ξ
    let term = |alg: &mut LamAlg, y: NodeId, eta: NodeId, xi: NodeId| {
        let yeta = alg.cmul(y, eta);
        let nxi = alg.cneg(xi);
        alg.cadd(yeta, nxi)
    };
    let syms = input.syms;
    let mut input_node = |s: Sym| alg.dag.input(syms.var(s));
    let ys: Vec<NodeId> = (0..input.rows.len())
        .map(|i| input_node(Sym::Y(i)))
        .collect();
    let th: Vec<NodeId> = (0..input.theta.len())
        .map(|k| input_node(Sym::Theta(k)))
        .collect();
    let mut roots = Vec::new();
    match kind {
        FunctionKind::ZHat => {
            for (_, z) in &input.rows {
                let mut acc = coef(z, &one);
                for (k, mono) in input.theta.iter().enumerate() {
                    let t = alg.cmul(coef(z, mono), th[k]);
                    acc = alg.cadd(acc, t);
                }
                roots.push(acc);
            }
        }
        FunctionKind::WZeta => {
            for (i, (p, z)) in input.rows.iter().enumerate() {
                for k in input.theta {
                    let (eta, xi) = (coef(z, k), coef(p, k));
                    roots.push(term(&mut alg, ys[i], eta, xi));
                }
            }
            for (i, (p, z)) in input.rows.iter().enumerate() {
                let (gamma, varsigma) = (coef(z, &one), coef(p, &one));
                roots.push(term(&mut alg, ys[i], gamma, varsigma));
            }
        }
        _ => return None,
    }
    Some(function(kind, &alg.dag, &roots))
}

/// `w_zeta` by reverse accumulation on the definition's own expressions
/// ([`crate::model::LambdaRows`]), for a feature whose θ monomials have degree 1 or 2
/// in λ: `W_ik` is the coefficient of θ_k in `s_i = y_i z_i − p_i`, the Taylor
/// coefficient at λ = 0: `∂s_i/∂λ_a` for θ_k = λ_a, `∂²s_i/∂λ_a∂λ_b` for λ_a λ_b
/// (half of it for λ_a²). The adjoint of `s_i` is carried back through the definition's
/// operations once per row, so a linear map the definition applies (`K⁻ᵀ`, `Rᵀ`, a
/// cross product) is applied to the row's adjoint once and shared by all of θ's
/// entries; for a product λ_a λ_b the gradient `∂s_i/∂λ_a` is then differentiated
/// along λ_b (forward mode, memoized per node and variable) and λ set to 0. Each
/// direction λ_b goes back through the λ_a side's linear maps on its own: for angle
/// (R's rows, no map) this beats the coefficients ([`direct`]: `W_ik = y_i η_ik −
/// ξ_ik`), for angle_persp (K⁻ᵀ, Rᵀ and `c × ·` per direction) it does not, and the
/// smaller form is kept. `ζ_i = y_i γ_i − ς_i` as in [`direct`]. `None` for another
/// kind, a θ monomial of degree 3 or more, or a division or a root on the way.
pub(crate) fn adjoint(input: &Input, kind: FunctionKind) -> Option<Function> {
    use crate::model::{Algebra, DagAlg};
    if kind != FunctionKind::WZeta {
        return None;
    }
    let lam = input.lambda?;
    let syms = input.syms;
    // θ's monomials as their λ factors, with multiplicity (degree 1 or 2)
    let factors: Vec<Vec<Var>> = input
        .theta
        .iter()
        .map(|m| {
            let mut f = Vec::new();
            for &(v, e) in &m.0 {
                if !syms.is_lambda(v) {
                    return None;
                }
                f.extend(std::iter::repeat_n(v, e as usize));
            }
            (1..=2).contains(&f.len()).then_some(f)
        })
        .collect::<Option<_>>()?;
    let n0 = lam.dag.len();
    let dep = depends(&lam.dag, |v| syms.is_lambda(v));
    let mut alg = DagAlg {
        syms,
        dag: lam.dag.clone(),
    };
    let zero = alg.constant(Rat::ZERO);
    let half = alg.constant(Rat::new(1, 2));
    let mut roots = Vec::new();
    let mut terms: Vec<Vec<NodeId>> = vec![Vec::new(); n0];
    let mut grad: FxHashMap<Var, NodeId> = FxHashMap::default();
    let mut lam_ops = LambdaOps::default();
    for i in 0..lam.rows.len() {
        row_adjoint(&mut alg, lam, i, &dep, None, &mut terms, &mut grad)?;
        for f in &factors {
            let g = grad.get(&f[0]).copied().unwrap_or(zero);
            let w = match f[..] {
                [_] => lam_ops.at_zero(&mut alg, g),
                [a, b] => {
                    let d = lam_ops.d(&mut alg, g, b)?;
                    let w = lam_ops.at_zero(&mut alg, d);
                    if a == b {
                        signed_mul(&mut alg, half, w)
                    } else {
                        w
                    }
                }
                _ => unreachable!("degree 1 or 2"),
            };
            roots.push(w);
        }
    }
    push_zeta(input, &mut alg, &mut roots);
    Some(function(kind, &alg.dag, &roots))
}

/// `w_zeta` of a feature whose θ monomials are all products `λ_a λ_b` of a component
/// of one parameter P and one of another Q, *Jacobian first*: `W_ab = Σ_u (∂u/∂λ_a)
/// (∂ū/∂λ_b)` at λ = 0, over a cut of the definition's DAG between P and the rest
/// (nodes that depend on P and not on Q, used by a node that depends on Q; a cut node
/// is dropped where the nodes below it that P reaches are in the cut already, so the
/// cut is as low as that makes it smaller). `ū` is the adjoint of `s_i = y_i z_i − p_i`
/// at u, carried back from s once per row and no further than the cut. For
/// angle_persp the cut is the two components of `a = xy(K⁻ᵀ m₁)`, `∂u/∂λ_a` the
/// columns `A_a`, and `W_ab = A_a · (y (ν2ᵀA_b) ν1 − A_b)`, a 2-vector per b and a dot
/// product per entry, where [`direct`] computes `y α_a β_b − A_a·A_b` per entry and
/// [`adjoint`] carries each b's vector back through K⁻ᵀ, Rᵀ and `c × ·`. Exact: s
/// depends on P only through the cut, and a cut node does not depend on Q, so
/// `∂²s/∂λ_a∂λ_b = Σ_u ∂u/∂λ_a ∂ū/∂λ_b`. `ζ_i = y_i γ_i − ς_i` as in [`direct`].
/// `None` for another kind, another θ, or a division or a root on the way.
pub(crate) fn bilinear(input: &Input, kind: FunctionKind) -> Option<Function> {
    use crate::model::{Algebra, DagAlg};
    if kind != FunctionKind::WZeta {
        return None;
    }
    let lam = input.lambda?;
    let syms = input.syms;
    let param = |v: Var| match syms.sym(v) {
        Sym::Lambda(i) => input.param_of.get(i).copied(),
        _ => None,
    };
    // θ's monomials as (a, b), a of P and b of Q, the same P and Q for all
    let pairs: Vec<(Var, Var)> = input
        .theta
        .iter()
        .map(|m| match m.0[..] {
            [(a, 1), (b, 1)] => Some((a, b)),
            _ => None,
        })
        .collect::<Option<_>>()?;
    let (pp, pq) = (param(pairs.first()?.0)?, param(pairs.first()?.1)?);
    if pp == pq
        || pairs
            .iter()
            .any(|&(a, b)| param(a) != Some(pp) || param(b) != Some(pq))
    {
        return None;
    }
    let dag = &lam.dag;
    let dep = depends(dag, |v| syms.is_lambda(v));
    let dep_p = depends(dag, |v| param(v) == Some(pp));
    let dep_q = depends(dag, |v| param(v) == Some(pq));
    let p_only = |n: NodeId| dep_p[n] && !dep_q[n];
    let mut cut = vec![false; dag.len()];
    for (n, node) in dag.nodes().iter().enumerate() {
        if !p_only(n) {
            node.operands()
                .filter(|&o| p_only(o))
                .for_each(|o| cut[o] = true);
        }
    }
    // a row that does not depend on Q has no such product
    if lam.rows.iter().any(|&(p, z)| p_only(p) || p_only(z)) {
        return None;
    }
    // lowered: a cut node whose P-dependent operands reach the cut on every path
    for n in (0..dag.len()).rev() {
        if cut[n] && reaches_only(dag, n, &cut, &dep_p) {
            cut[n] = false;
        }
    }
    let n0 = dag.len();
    let mut alg = DagAlg {
        syms,
        dag: dag.clone(),
    };
    let zero = alg.constant(Rat::ZERO);
    let mut roots = Vec::new();
    let mut terms: Vec<Vec<NodeId>> = vec![Vec::new(); n0];
    let mut grad: FxHashMap<Var, NodeId> = FxHashMap::default();
    let mut lam_ops = LambdaOps::default();
    let cut_nodes: Vec<NodeId> = (0..n0).filter(|&n| cut[n]).collect();
    for i in 0..lam.rows.len() {
        row_adjoint(&mut alg, lam, i, &dep, Some(&cut), &mut terms, &mut grad)?;
        for &(a, b) in &pairs {
            let mut w = zero;
            for &u in &cut_nodes {
                let Some(&ub) = grad.get(&(Var::MAX - u as Var)) else {
                    continue;
                };
                let du = lam_ops.d(&mut alg, u, a)?;
                let du = lam_ops.at_zero(&mut alg, du);
                let dub = lam_ops.d(&mut alg, ub, b)?;
                let dub = lam_ops.at_zero(&mut alg, dub);
                let t = alg.mul(&du, &dub);
                w = alg.add(&w, &t);
            }
            roots.push(w);
        }
    }
    push_zeta(input, &mut alg, &mut roots);
    Some(function(kind, &alg.dag, &roots))
}

/// The adjoint of row i's `s_i = y_i z_i − p_i` carried back over `lam`'s DAG
/// ([`accumulate_to`], stopping at `stop`), the adjoints of the inputs (and stops) in
/// `grad`.
fn row_adjoint(
    alg: &mut crate::model::DagAlg,
    lam: &crate::model::LambdaRows,
    i: usize,
    dep: &[bool],
    stop: Option<&[bool]>,
    terms: &mut [Vec<NodeId>],
    grad: &mut FxHashMap<Var, NodeId>,
) -> Option<()> {
    use crate::model::Algebra;
    let (p, z) = lam.rows[i];
    let y = alg.sym(Sym::Y(i));
    let minus_one = alg.constant(Rat::int(-1));
    terms.iter_mut().for_each(Vec::clear);
    grad.clear();
    terms[z].push(y);
    terms[p].push(minus_one);
    accumulate_to(alg, &lam.dag, dep, stop, terms, grad)
}

/// `ζ_i = y_i γ_i − ς_i` of every row, from the coefficients (copied into `alg`),
/// appended to `roots`.
fn push_zeta(input: &Input, alg: &mut crate::model::DagAlg, roots: &mut Vec<NodeId>) {
    use crate::model::Algebra;
    let zero = alg.constant(Rat::ZERO);
    let mut copied = FxHashMap::default();
    let one = Mono::one();
    for (i, (p, z)) in input.rows.iter().enumerate() {
        let coef = |q: &LamPoly| q.get(&one).copied();
        let gamma = coef(z).map(|n| copy_into(input.dag, n, &mut alg.dag, &mut copied));
        let varsigma = coef(p).map(|n| copy_into(input.dag, n, &mut alg.dag, &mut copied));
        let y = alg.sym(Sym::Y(i));
        let yg = gamma.map_or(zero, |g| alg.mul(&y, &g));
        roots.push(varsigma.map_or(yg, |v| alg.sub(&yg, &v)));
    }
}

/// Whether every path from node `n` down through nodes that `dep` marks meets a node
/// `cut` marks before it reaches an input (n itself not counted).
fn reaches_only(dag: &Dag, n: NodeId, cut: &[bool], dep: &[bool]) -> bool {
    let mut stack: Vec<NodeId> = dag.operands(n).filter(|&o| dep[o]).collect();
    let mut seen = FxHashMap::default();
    while let Some(m) = stack.pop() {
        if cut[m] || seen.insert(m, ()).is_some() {
            continue;
        }
        if matches!(dag.node(m), Node::Input(_)) {
            return false;
        }
        stack.extend(dag.operands(m).filter(|&o| dep[o]));
    }
    true
}

/// Forward derivatives along a λ variable and the value at λ = 0 of nodes of a
/// [`crate::model::DagAlg`] DAG (memoized; zeros folded by the algebra).
#[derive(Default)]
struct LambdaOps {
    d: FxHashMap<(NodeId, Var), NodeId>,
    zero: FxHashMap<NodeId, NodeId>,
}

impl LambdaOps {
    /// `∂n/∂v`; `None` through a division or a root that depends on v.
    fn d(&mut self, alg: &mut crate::model::DagAlg, n: NodeId, v: Var) -> Option<NodeId> {
        use crate::model::Algebra;
        if let Some(&x) = self.d.get(&(n, v)) {
            return Some(x);
        }
        let zero = alg.constant(Rat::ZERO);
        let out = match alg.dag.node(n).clone() {
            Node::Const(_) => zero,
            Node::Input(w) => alg.constant(if w == v { Rat::ONE } else { Rat::ZERO }),
            Node::Neg(a) => {
                let da = self.d(alg, a, v)?;
                alg.neg(&da)
            }
            Node::Add(xs) => {
                let mut acc = zero;
                for x in xs {
                    let dx = self.d(alg, x, v)?;
                    acc = alg.add(&acc, &dx);
                }
                acc
            }
            Node::Sub(a, b) => {
                let (da, db) = (self.d(alg, a, v)?, self.d(alg, b, v)?);
                alg.sub(&da, &db)
            }
            Node::Mul(xs) => {
                let mut acc = zero;
                for (j, &x) in xs.iter().enumerate() {
                    let mut t = self.d(alg, x, v)?;
                    for (l, &o) in xs.iter().enumerate() {
                        if l != j {
                            t = signed_mul(alg, t, o);
                        }
                    }
                    acc = alg.add(&acc, &t);
                }
                acc
            }
            Node::Div(..) | Node::Sqrt(_) => {
                let free = alg
                    .dag
                    .reachable(&[n])
                    .into_iter()
                    .all(|m| !matches!(alg.dag.node(m), Node::Input(w) if *w == v));
                if !free {
                    return None;
                }
                zero
            }
        };
        self.d.insert((n, v), out);
        Some(out)
    }

    /// `n` at λ = 0 (n itself where it has no λ).
    fn at_zero(&mut self, alg: &mut crate::model::DagAlg, n: NodeId) -> NodeId {
        use crate::model::Algebra;
        if let Some(&x) = self.zero.get(&n) {
            return x;
        }
        let syms = alg.syms;
        let node = alg.dag.node(n).clone();
        let out = match node {
            Node::Input(w) if syms.is_lambda(w) => alg.constant(Rat::ZERO),
            Node::Const(_) | Node::Input(_) => n,
            _ => {
                let ops: Vec<NodeId> = node.operands().collect();
                let at: Vec<NodeId> = ops.iter().map(|&o| self.at_zero(alg, o)).collect();
                if at == ops {
                    n
                } else {
                    match node {
                        Node::Neg(_) => alg.neg(&at[0]),
                        Node::Add(_) => {
                            let z = alg.constant(Rat::ZERO);
                            at.iter().fold(z, |acc, x| alg.add(&acc, x))
                        }
                        Node::Sub(..) => alg.sub(&at[0], &at[1]),
                        Node::Mul(_) => {
                            let one = alg.constant(Rat::ONE);
                            at.iter().fold(one, |acc, x| alg.mul(&acc, x))
                        }
                        Node::Div(..) => alg.dag.add(Node::Div(at[0], at[1])),
                        Node::Sqrt(_) => alg.dag.add(Node::Sqrt(at[0])),
                        Node::Const(_) | Node::Input(_) => unreachable!("leaves above"),
                    }
                }
            }
        };
        self.zero.insert(n, out);
        out
    }
}

/// Which nodes of `dag` depend on an input `on` selects (operands precede their users).
fn depends(dag: &Dag, on: impl Fn(Var) -> bool) -> Vec<bool> {
    let mut dep = vec![false; dag.len()];
    for (n, node) in dag.nodes().iter().enumerate() {
        dep[n] = match node {
            Node::Input(v) => on(*v),
            _ => node.operands().any(|o| dep[o]),
        };
    }
    dep
}

/// Reverse accumulation over the first `dep.len()` nodes of `src` (which `alg.dag`
/// starts with): `terms[n]` holds the contributions to node n's adjoint (its seeds);
/// they are summed (negated ones last, so that the sum subtracts them) and carried back
/// to the operands of every node that depends on the variables differentiated
/// (`dep[n]`), and each such input's adjoint is put in `grad`. `None` on a division or
/// a root on the way (not differentiated here).
fn accumulate(
    alg: &mut crate::model::DagAlg,
    src: &Dag,
    dep: &[bool],
    terms: &mut [Vec<NodeId>],
    grad: &mut FxHashMap<Var, NodeId>,
) -> Option<()> {
    accumulate_to(alg, src, dep, None, terms, grad)
}

/// [`accumulate`], stopping at the nodes `stop` marks: their adjoints are put in `grad`
/// under `Var::MAX − n` (node n) and carried no further.
fn accumulate_to(
    alg: &mut crate::model::DagAlg,
    src: &Dag,
    dep: &[bool],
    stop: Option<&[bool]>,
    terms: &mut [Vec<NodeId>],
    grad: &mut FxHashMap<Var, NodeId>,
) -> Option<()> {
    use crate::model::Algebra;
    for n in (0..dep.len()).rev() {
        if terms[n].is_empty() || !dep[n] {
            continue;
        }
        // the adjoint of node n: its terms summed, subtracted where negated
        let mut t = std::mem::take(&mut terms[n]);
        t.sort_by_key(|&x| matches!(alg.dag.node(x), Node::Neg(_)));
        let a = t[1..].iter().fold(t[0], |acc, x| alg.add(&acc, x));
        if stop.is_some_and(|s| s[n]) {
            grad.insert(Var::MAX - n as Var, a);
            continue;
        }
        match src.node(n) {
            Node::Input(v) => {
                grad.insert(*v, a);
            }
            Node::Add(xs) => {
                for &x in xs.iter().filter(|&&x| dep[x]) {
                    terms[x].push(a);
                }
            }
            Node::Sub(x, w) => {
                if dep[*x] {
                    terms[*x].push(a);
                }
                if dep[*w] {
                    let na = alg.neg(&a);
                    terms[*w].push(na);
                }
            }
            Node::Neg(x) => {
                let na = alg.neg(&a);
                terms[*x].push(na);
            }
            Node::Mul(xs) => {
                for (j, &x) in xs.iter().enumerate().filter(|&(_, &x)| dep[x]) {
                    let mut d = a;
                    for (l, o) in xs.iter().enumerate() {
                        if l != j {
                            d = signed_mul(alg, d, *o);
                        }
                    }
                    terms[x].push(d);
                }
            }
            Node::Div(..) | Node::Sqrt(_) | Node::Const(_) => return None,
        }
    }
    Some(())
}

/// `a_c` or `dz_dxi` by reverse accumulation on the coefficient DAG, one pass per row.
/// Row i of `a_c` is the twist gradient of the scalar `f_i = ς_i − y_i γ_i + Σ_k θ_k
/// (ξ_ik − y_i η_ik)` (y and θ held), row i of `dz_dxi` that of `ẑ_i = γ_i + Σ_k θ_k
/// η_ik`: the adjoint of `f_i` is carried back from the coefficients (seeded with θ_k,
/// −y_i θ_k, 1, −y_i) to R and c, and the twist components are `∂f/∂v_j`, `∂f/∂ω_k`
/// of R and c's rates (DESIGN §1, [`crate::derive::rate_of`]), the rotation part
/// grouped as `Σ_ml e_kml (Rᵀ ∂f/∂R)_ml`. Where [`TwoLevel`] takes the six twist
/// derivatives of every atom (forward mode) and contracts them with θ, this contracts
/// with θ first: for angle_persp's 36 products of two lines' coordinates, a 2 × 6
/// matrix's adjoint instead of 6 × 12 derivatives. `None` for another kind, or where a
/// coefficient that moves with the camera has a division or a root.
pub(crate) fn reverse(input: &Input, kind: FunctionKind) -> Option<Function> {
    use crate::model::{Algebra, DagAlg};
    let ac = match kind {
        FunctionKind::AC => true,
        FunctionKind::DzDxi => false,
        _ => return None,
    };
    let syms = input.syms;
    let src = input.dag;
    let n0 = src.len();
    let dep = depends(src, |v| matches!(syms.sym(v), Sym::R(..) | Sym::C(_)));
    // the rotation's rates: (R [e_k]×)_il = Σ_m e[k][m][l] R_im, read off rate_of
    let mut e = [[[Rat::ZERO; 3]; 3]; 3];
    for k in 0..3 {
        for l in 0..3 {
            for (m, c) in crate::derive::rate_of(&syms, Sym::R(0, l), 3 + k).terms() {
                match m.0.as_slice() {
                    [(v, 1)] => match syms.sym(*v) {
                        Sym::R(0, mm) => e[k][mm][l] = *c,
                        _ => return None,
                    },
                    _ => return None,
                }
            }
        }
    }
    // c's rates: ċ_a for each twist component j (a polynomial in c), v and ω alike
    let c_rates: [[Poly; 3]; 6] = std::array::from_fn(|j| {
        std::array::from_fn(|a| crate::derive::rate_of(&syms, Sym::C(a), j))
    });
    let index: FxHashMap<&Mono, usize> = input
        .theta
        .iter()
        .enumerate()
        .map(|(k, m)| (m, k))
        .collect();
    let mut alg = DagAlg {
        syms,
        dag: src.clone(),
    };
    let one = Mono::one();
    let mut roots = Vec::new();
    let mut terms: Vec<Vec<NodeId>> = vec![Vec::new(); n0];
    let mut grad: FxHashMap<Var, NodeId> = FxHashMap::default();
    for (i, &(p, z)) in input.rows.iter().enumerate() {
        terms.iter_mut().for_each(Vec::clear);
        grad.clear();
        let y = alg.sym(Sym::Y(i));
        let ny = alg.neg(&y);
        // seeds: θ_k (1 for the θ-free part), times −y_i for z's in a_c
        let parts: &[(&LamPoly, bool)] = if ac {
            &[(p, false), (z, true)]
        } else {
            &[(z, false)]
        };
        for &(q, scaled) in parts {
            for (m, &n) in q {
                if !dep[n] {
                    continue;
                }
                let w = if *m == one {
                    alg.constant(Rat::ONE)
                } else {
                    match index.get(m) {
                        Some(&k) => alg.sym(Sym::Theta(k)),
                        None => continue,
                    }
                };
                terms[n].push(if scaled {
                    signed_mul(&mut alg, w, ny)
                } else {
                    w
                });
            }
        }
        accumulate(&mut alg, src, &dep, &mut terms, &mut grad)?;
        let zero = alg.constant(Rat::ZERO);
        let g = |s: Sym| grad.get(&syms.var(s)).copied().unwrap_or(zero);
        let c: [NodeId; 3] = std::array::from_fn(|a| g(Sym::C(a)));
        // N_ml = Σ_i R_im ∂f/∂R_il, where a rate uses it
        let mut nml = [[None; 3]; 3];
        for m in 0..3 {
            for l in 0..3 {
                if (0..3).all(|k| e[k][m][l].is_zero()) {
                    continue;
                }
                let mut acc = zero;
                for r in 0..3 {
                    let gr = g(Sym::R(r, l));
                    let rv = alg.sym(Sym::R(r, m));
                    let t = signed_mul(&mut alg, rv, gr);
                    acc = alg.add(&acc, &t);
                }
                nml[m][l] = Some(acc);
            }
        }
        for j in 0..6 {
            let mut acc = zero;
            for a in 0..3 {
                for (mono, coef) in c_rates[j][a].terms() {
                    let mut t = alg.constant(*coef);
                    for &(v, pow) in &mono.0 {
                        for _ in 0..pow {
                            let x = alg.dag.input(v);
                            t = signed_mul(&mut alg, t, x);
                        }
                    }
                    let t = signed_mul(&mut alg, t, c[a]);
                    acc = alg.add(&acc, &t);
                }
            }
            if j >= 3 {
                for m in 0..3 {
                    for l in 0..3 {
                        let (coef, Some(x)) = (e[j - 3][m][l], nml[m][l]) else {
                            continue;
                        };
                        if coef.is_zero() {
                            continue;
                        }
                        let k = alg.constant(coef);
                        let t = signed_mul(&mut alg, k, x);
                        acc = alg.add(&acc, &t);
                    }
                }
            }
            roots.push(acc);
        }
    }
    Some(function(kind, &alg.dag, &roots))
}

/// `a · b`, a factor −1 as a negation and a negated `a` as the negated product (so that
/// the sum it enters subtracts it, instead of computing `x · (−1)` or `(−x) · b`).
fn signed_mul(alg: &mut crate::model::DagAlg, a: NodeId, b: NodeId) -> NodeId {
    use crate::model::Algebra;
    let minus_one = |n: NodeId| matches!(alg.dag.node(n), Node::Const(x) if *x == Rat::int(-1));
    if let Node::Neg(x) = *alg.dag.node(a) {
        // −x · b = −(x · b): the sign stays outside, where a sum subtracts it
        let p = signed_mul(alg, x, b);
        return alg.neg(&p);
    }
    match (minus_one(a), minus_one(b)) {
        (true, _) => alg.neg(&b),
        (_, true) => alg.neg(&a),
        _ => alg.mul(&a, &b),
    }
}

/// The function of `kind` computing `roots` of `dag` (only the nodes they need, nodes of
/// equal value merged: [`crate::simplify::value_numbered`]).
fn function(kind: FunctionKind, dag: &Dag, roots: &[NodeId]) -> Function {
    let (dag, roots) = crate::simplify::value_numbered(dag, roots);
    Function {
        kind,
        inputs: kind.inputs(),
        ops: dag.ops(&roots),
        dag,
        roots,
        polys: None,
    }
}

/// Largest expansion of an atom's derivative written in its moving form
/// ([`Atoms::moving_form`]); a larger one stays one atom.
const MOVING_FORM_TERMS: usize = 400;

/// First variable id of the atoms (far above the model's variables).
const ATOM_BASE: Var = 1 << 24;

/// Is `v` an atom (not a model variable, not a weight)?
fn is_atom(v: Var) -> bool {
    (ATOM_BASE..crate::derive::WEIGHT_BASE).contains(&v)
}

/// The two-level form of the factored model: atoms (DAG nodes standing for one
/// variable each in the outer polynomials) and their twist derivatives.
struct Atoms {
    syms: crate::symbols::Symbols,
    alg: LamAlg,
    /// The node of each atom variable (`ATOM_BASE + index`).
    nodes: Vec<NodeId>,
    /// The atom of each node seen, and whether it is the atom's negation.
    index: FxHashMap<NodeId, (Var, bool)>,
    /// The atom of each value (residues of its node).
    by_value: FxHashMap<[u64; 2], Var>,
    residues: crate::simplify::numbering::Residues,
    /// Outer polynomial of a node (memo).
    polys: FxHashMap<NodeId, Poly>,
    /// Expansion of a node ([`expand`], memo; `None`: too large or not a polynomial).
    expanded: FxHashMap<NodeId, Option<Poly>>,
    /// Twist derivative `d_j` of a node (memo; `None`: not differentiable here).
    derivs: FxHashMap<(NodeId, usize), Option<NodeId>>,
    /// May a sum under a product that is a linear combination of atoms be written as
    /// that combination instead of an atom of its own? Not inside a product of two
    /// sums or more (see [`Atoms::poly`]).
    linear: bool,
}

impl Atoms {
    /// The atom of node `n`: one variable per value (`crate::simplify::numbering`), so
    /// that two sums of equal value are one variable, a sum equal to another's negation
    /// is that variable negated, and a sum that is identically zero (the chain rule
    /// through a cross product leaves some) is 0.
    fn atom(&mut self, n: NodeId) -> Poly {
        let (v, neg) = match self.index.get(&n) {
            Some(&seen) => seen,
            None => {
                let key = self.residues.of(&self.alg.dag, n);
                if key == Some([0, 0]) {
                    return Poly::zero();
                }
                let found = key.and_then(|k| {
                    let negk = crate::simplify::numbering::negated(k);
                    self.by_value
                        .get(&k)
                        .map(|&v| (v, false))
                        .or_else(|| self.by_value.get(&negk).map(|&v| (v, true)))
                });
                let atom = found.unwrap_or_else(|| {
                    self.nodes.push(n);
                    let v = ATOM_BASE + (self.nodes.len() - 1) as Var;
                    if let Some(k) = key {
                        self.by_value.insert(k, v);
                    }
                    (v, false)
                });
                self.index.insert(n, atom);
                atom
            }
        };
        let p = Poly::var(v);
        if neg {
            p.neg()
        } else {
            p
        }
    }

    /// The outer polynomial of `n`: sums, negations and products expanded, a sum that
    /// a product multiplies an atom, except that a sum whose own outer polynomial is
    /// linear in atoms (`2 R₁₂R₂₂ a₇ + R₂₂² a₆` in centroid, over the atoms of
    /// `K R`'s columns) is written as that combination where it is the only sum of its
    /// product: the chain rule then sees the R and c it multiplies directly, and the
    /// combination's atoms are shared with the other coefficients (centroid `a_c`
    /// 554 → 469, `y_c` 812 → 703). Two sums or more in one product stay atoms:
    /// written out, `α_a β_b` with `α_a = ν1ᵀA_a` would multiply out into four
    /// products per entry (angle_persp `y_c` 969 → 2057, area_paper `a_c` 755 → 1004
    /// measured that way).
    fn poly(&mut self, n: NodeId, top: bool) -> Option<Poly> {
        if top {
            if let Some(p) = self.polys.get(&n) {
                return Some(p.clone());
            }
        }
        let p = match self.alg.dag.node(n).clone() {
            Node::Const(c) => Poly::constant(c),
            Node::Input(v) => Poly::var(v),
            Node::Neg(a) => self.poly(a, top)?.neg(),
            Node::Add(v) if top => {
                let mut acc = Poly::zero();
                for x in v {
                    acc.add_assign(&self.poly(x, true)?);
                }
                acc
            }
            Node::Sub(a, b) if top => &self.poly(a, true)? - &self.poly(b, true)?,
            Node::Add(_) | Node::Sub(..) if self.linear => {
                // a linear combination of atoms is written as one
                let q = self.poly(n, true)?;
                let atoms = |m: &Mono| -> u32 {
                    m.0.iter()
                        .filter(|(v, _)| is_atom(*v))
                        .map(|(_, e)| e)
                        .sum()
                };
                if q.terms().all(|(m, _)| atoms(m) <= 1) && q.vars().into_iter().any(is_atom) {
                    q
                } else {
                    self.atom(n)
                }
            }
            Node::Add(_) | Node::Sub(..) => self.atom(n),
            Node::Mul(v) => {
                // a product of two sums or more keeps them atoms (written out, they
                // would multiply out)
                let sum = |d: &Dag, mut x: NodeId| {
                    while let Node::Neg(a) = d.node(x) {
                        x = *a;
                    }
                    matches!(d.node(x), Node::Add(_) | Node::Sub(..))
                };
                let sums = v.iter().filter(|&&x| sum(&self.alg.dag, x)).count();
                let linear = self.linear;
                let mut acc = Poly::constant(Rat::ONE);
                for x in v {
                    self.linear = linear && sums < 2;
                    let f = self.poly(x, false);
                    self.linear = linear;
                    acc = acc.mul(&f?);
                }
                acc
            }
            Node::Div(..) | Node::Sqrt(_) => return None,
        };
        if top {
            self.polys.insert(n, p.clone());
        }
        Some(p)
    }

    /// `d_j n` on the DAG (forward mode; R and c move by DESIGN §1, everything else is
    /// constant).
    fn deriv(&mut self, n: NodeId, j: usize) -> Option<NodeId> {
        if let Some(d) = self.derivs.get(&(n, j)) {
            return *d;
        }
        let zero = self.alg.dag.constant(Rat::ZERO);
        let d = match self.alg.dag.node(n).clone() {
            Node::Const(_) => Some(zero),
            Node::Input(v) => {
                let syms = self.syms;
                let rate = match syms.sym(v) {
                    s @ (Sym::R(..) | Sym::C(_)) => crate::derive::rate_of(&syms, s, j),
                    _ => Poly::zero(),
                };
                Some(self.dag_of(&rate))
            }
            Node::Neg(a) => self.deriv(a, j).map(|x| self.alg.cneg(x)),
            Node::Add(v) => {
                let mut acc = zero;
                for x in v {
                    let dx = self.deriv(x, j)?;
                    acc = self.alg.cadd(acc, dx);
                }
                Some(acc)
            }
            Node::Sub(a, b) => {
                let (da, db) = (self.deriv(a, j)?, self.deriv(b, j)?);
                let ndb = self.alg.cneg(db);
                Some(self.alg.cadd(da, ndb))
            }
            Node::Mul(v) => {
                let mut acc = zero;
                for (i, &x) in v.iter().enumerate() {
                    let mut t = self.deriv(x, j)?;
                    for (k, &o) in v.iter().enumerate() {
                        if k != i {
                            t = self.alg.cmul(t, o);
                        }
                    }
                    acc = self.alg.cadd(acc, t);
                }
                Some(acc)
            }
            Node::Div(..) | Node::Sqrt(_) => None,
        };
        self.derivs.insert((n, j), d);
        d
    }

    /// Node `n` (a twist derivative) as an outer polynomial over the fixed quantities
    /// and atoms of the moving ones: its expansion collected by the monomials of the
    /// quantities that do not move (intrinsics, measurements), each cofactor (a
    /// polynomial of R and c) made monic and an atom by its value, so that two
    /// derivatives that are multiples of one sum of R and c share its atom.
    fn moving_form(&mut self, n: NodeId) -> Option<Poly> {
        let syms = self.syms;
        let moving = |v: Var| matches!(syms.sym(v), Sym::R(..) | Sym::C(_));
        let full = expand(&self.alg.dag, n, &mut self.expanded)?;
        let mut out = Poly::zero();
        for (fixed, mp) in full.collect_by(|v| !moving(v)) {
            let (m0, c0) = mp.terms().next().map(|(m, c)| (m.clone(), *c))?;
            let g = mp.terms().fold(m0, |g, (m, _)| g.gcd(m));
            let mut monic = Poly::zero();
            for (m, c) in mp.terms() {
                monic.add_term(m.div(&g), c.mul(c0.recip()));
            }
            let a = if monic.len() == 1 {
                monic
            } else {
                let node = self.dag_of(&monic);
                self.atom(node)
            };
            out.add_assign(&a.mul(&Poly::term(fixed.mul(&g), c0)));
        }
        Some(out)
    }

    /// A polynomial of the model's variables as a DAG node.
    fn dag_of(&mut self, p: &Poly) -> NodeId {
        let mut acc = self.alg.dag.constant(Rat::ZERO);
        for (m, c) in p.terms() {
            let mut t = self.alg.dag.constant(*c);
            for &(v, e) in &m.0 {
                for _ in 0..e {
                    let x = self.alg.dag.input(v);
                    t = self.alg.cmul(t, x);
                }
            }
            acc = self.alg.cadd(acc, t);
        }
        acc
    }

    /// `d_j` of a row's outer polynomials, for j = 0..6.
    fn row_derivatives(&mut self, (xi, eta, vs, gam): &RowPolys) -> Option<Vec<RowPolys>> {
        (0..6)
            .map(|j| {
                let dxi = xi
                    .iter()
                    .map(|p| self.deriv_poly(p, j))
                    .collect::<Option<_>>()?;
                let deta = eta
                    .iter()
                    .map(|p| self.deriv_poly(p, j))
                    .collect::<Option<_>>()?;
                Some((dxi, deta, self.deriv_poly(vs, j)?, self.deriv_poly(gam, j)?))
            })
            .collect()
    }

    /// `d_j` of an outer polynomial: the chain rule over its variables (R, c by their
    /// rates, an atom by the atom of its derivative).
    fn deriv_poly(&mut self, p: &Poly, j: usize) -> Option<Poly> {
        let syms = self.syms;
        let mut out = Poly::zero();
        for v in p.vars() {
            let rate = if is_atom(v) {
                let n = self.nodes[(v - ATOM_BASE) as usize];
                let d = self.deriv(n, j)?;
                match self.moving_form(d) {
                    Some(p) => p,
                    None => self.poly(d, false)?,
                }
            } else {
                match syms.sym(v) {
                    s @ (Sym::R(..) | Sym::C(_)) => crate::derive::rate_of(&syms, s, j),
                    _ => continue,
                }
            };
            if !rate.is_zero() {
                out.add_assign(&p.diff(v).mul(&rate));
            }
        }
        Some(out)
    }
}

/// Outer polynomials of one row's coefficients: ξ and η per θ entry, then ς and γ.
type RowPolys = (Vec<Poly>, Vec<Poly>, Poly, Poly);

/// The two-level form of the module docs, built once per feature and shared by its
/// functions: the atoms, each row's outer polynomials and their six twist derivatives.
pub(crate) struct TwoLevel {
    at: Atoms,
    /// Dimension of θ.
    pdim: usize,
    rows: Vec<RowPolys>,
    /// `d_j` of each row's outer polynomials (`dr[i][j]`); `None` where a coefficient
    /// is not differentiable here.
    dr: Option<Vec<Vec<RowPolys>>>,
}

impl TwoLevel {
    /// The atoms and outer polynomials of the factored model; `None` without factored
    /// rows, where a coefficient is not a polynomial of sums and products, or when no
    /// sum is under a product (the outer polynomials would be the expanded ones).
    pub(crate) fn new(input: &Input) -> Option<TwoLevel> {
        let mut at = Atoms {
            syms: input.syms,
            alg: input.alg(),
            nodes: Vec::new(),
            index: FxHashMap::default(),
            by_value: FxHashMap::default(),
            residues: Default::default(),
            polys: FxHashMap::default(),
            expanded: FxHashMap::default(),
            derivs: FxHashMap::default(),
            linear: true,
        };
        let one = Mono::one();
        let mut rows = Vec::new();
        for &(p, z) in &input.rows {
            let mut get = |p: &LamPoly, k: &Mono| match p.get(k) {
                Some(&n) => at.poly(n, true),
                None => Some(Poly::zero()),
            };
            let xi: Vec<Poly> = input
                .theta
                .iter()
                .map(|k| get(p, k))
                .collect::<Option<_>>()?;
            let eta: Vec<Poly> = input
                .theta
                .iter()
                .map(|k| get(z, k))
                .collect::<Option<_>>()?;
            let (vs, gam) = (get(p, &one)?, get(z, &one)?);
            rows.push((xi, eta, vs, gam));
        }
        if at.nodes.is_empty() {
            return None;
        }
        let dr = rows.iter().map(|r| at.row_derivatives(r)).collect();
        Some(TwoLevel {
            at,
            pdim: input.theta.len(),
            rows,
            dr,
        })
    }

    /// `a_c`, `dz_dxi`, `y_c`, `z_hat` or `w_zeta` in the two-level form; `None` for
    /// another kind, where a coefficient is not differentiable here, or where this form
    /// cannot have fewer than `budget` operations: when the function's outer
    /// polynomials use no atom (they are the expanded ones), or when the atoms they
    /// use alone cost `budget` or more (the final code computes every one of them).
    pub(crate) fn function(&self, kind: FunctionKind, budget: usize) -> Option<Function> {
        let syms = self.at.syms;
        let var = |s: Sym| Poly::var(syms.var(s));
        let pdim = self.pdim;
        let needs_d = matches!(
            kind,
            FunctionKind::AC | FunctionKind::DzDxi | FunctionKind::YC
        );
        let (at, rows) = (&self.at, &self.rows);
        let dr: &[Vec<RowPolys>] = match &self.dr {
            Some(dr) if needs_d => dr,
            None if needs_d => return None,
            _ => &[],
        };
        let th = |k: usize| var(Sym::Theta(k));
        // A_c^{(k)}[i][j] = ∂ξ_ik/∂ξ_j − y_i ∂η_ik/∂ξ_j (as derive.rs)
        let ack = |i: usize, k: usize, j: usize| {
            let (dxi, deta, ..) = &dr[i][j];
            &dxi[k] - &deta[k].mul(&var(Sym::Y(i)))
        };
        let mut polys = Vec::new();
        match kind {
            // the outer polynomials of ẑ, W and ζ, no derivative
            FunctionKind::ZHat => {
                for (_, eta, _, gam) in rows {
                    let mut acc = gam.clone();
                    for (k, e) in eta.iter().enumerate() {
                        acc.add_assign(&e.mul(&th(k)));
                    }
                    polys.push(acc);
                }
            }
            FunctionKind::WZeta => {
                for (i, (xi, eta, ..)) in rows.iter().enumerate() {
                    for k in 0..pdim {
                        polys.push(&eta[k].mul(&var(Sym::Y(i))) - &xi[k]);
                    }
                }
                for (i, (_, _, vs, gam)) in rows.iter().enumerate() {
                    polys.push(&gam.mul(&var(Sym::Y(i))) - vs);
                }
            }
            FunctionKind::AC | FunctionKind::DzDxi => {
                for i in 0..self.rows.len() {
                    for j in 0..6 {
                        let (_, deta, dvs, dgam) = &dr[i][j];
                        let mut acc = if kind == FunctionKind::AC {
                            dvs - &dgam.mul(&var(Sym::Y(i)))
                        } else {
                            dgam.clone()
                        };
                        for k in 0..pdim {
                            let c = if kind == FunctionKind::AC {
                                ack(i, k, j)
                            } else {
                                deta[k].clone()
                            };
                            acc.add_assign(&c.mul(&th(k)));
                        }
                        polys.push(acc);
                    }
                }
            }
            FunctionKind::YC => {
                // eq. 16 over the row weights, as derive.rs's y_c_weighted
                let yc = crate::derive::weighted_regressor(self.rows.len(), pdim, |i, k, j| {
                    (&dr[i][j].0[k], &dr[i][j].1[k])
                });
                polys.extend(yc.into_iter().flatten());
            }
            _ => return None,
        }
        // a lower bound first: the atoms these polynomials use, computed alone
        let mut used: Vec<NodeId> = polys
            .iter()
            .flat_map(|p| p.vars())
            .filter(|&v| is_atom(v))
            .map(|v| at.nodes[(v - ATOM_BASE) as usize])
            .collect();
        used.sort_unstable();
        used.dedup();
        if used.is_empty() || at.alg.dag.ops(&used).total() >= budget {
            return None;
        }
        // Horner takes the variable in the most terms first, ties by smallest index. In
        // Y_c the atoms (twist derivatives of the definition's sums) go first, so that
        // what is left of an entry is a cofactor over the other atoms that the entries
        // of one column index share: renumbered below the model's variables for the
        // simplifier (angle_persp y_c 969 → 826; a_c, w_zeta and angle's y_c are
        // smaller in the model's order)
        let atoms_first = kind == FunctionKind::YC;
        let n_atoms = at.nodes.len() as Var;
        let polys: Vec<Poly> = if atoms_first {
            let renamed = |v: Var| {
                if is_atom(v) {
                    v - ATOM_BASE
                } else if v < ATOM_BASE {
                    v + n_atoms
                } else {
                    v
                }
            };
            polys.iter().map(|p| p.renamed(renamed)).collect()
        } else {
            polys
        };
        // the outer polynomials simplified, then each atom variable replaced by its node
        let (outer, oroots) = crate::simplify::simplify(&polys);
        if crate::poly::take_trouble().is_some() {
            return None;
        }
        // the outer part alone, less what distributing can save at most, against the
        // budget (putting the atoms back only adds to it; value numbering merges the
        // few equal nodes left, not enough to matter here)
        if outer.ops(&oroots).total()
            >= budget.saturating_add(crate::simplify::distribute_bound(&outer, &oroots))
        {
            return None;
        }
        let (outer, oroots) = crate::simplify::distribute(&outer, &oroots);
        let mut copied: FxHashMap<NodeId, NodeId> = FxHashMap::default();
        let (dag, roots) = outer.substituted(&oroots, |to, v| {
            let v = match atoms_first {
                true if v < n_atoms => v + ATOM_BASE,
                true if v < ATOM_BASE + n_atoms => return Some(to.input(v - n_atoms)),
                _ => v,
            };
            if is_atom(v) {
                let n = at.nodes[(v - ATOM_BASE) as usize];
                Some(copy_into(&at.alg.dag, n, to, &mut copied))
            } else {
                crate::derive::weight_node(to, &syms, v)
            }
        });
        Some(function(kind, &dag, &roots))
    }
}

/// Node `n` of `dag` expanded into a polynomial of the model's variables (memoized in
/// `memo`), `None` past [`MOVING_FORM_TERMS`] terms or through a division or root.
fn expand(dag: &Dag, n: NodeId, memo: &mut FxHashMap<NodeId, Option<Poly>>) -> Option<Poly> {
    if let Some(p) = memo.get(&n) {
        return p.clone();
    }
    let p = (|| {
        let p = match dag.node(n) {
            Node::Const(c) => Poly::constant(*c),
            Node::Input(v) => Poly::var(*v),
            Node::Neg(a) => expand(dag, *a, memo)?.neg(),
            Node::Add(v) => {
                let mut acc = Poly::zero();
                for &x in v {
                    acc.add_assign(&expand(dag, x, memo)?);
                }
                acc
            }
            Node::Sub(a, b) => &expand(dag, *a, memo)? - &expand(dag, *b, memo)?,
            Node::Mul(v) => {
                let mut acc = Poly::constant(Rat::ONE);
                for &x in v {
                    acc = acc.mul(&expand(dag, x, memo)?);
                    if acc.len() > MOVING_FORM_TERMS {
                        return None;
                    }
                }
                acc
            }
            Node::Div(..) | Node::Sqrt(_) => return None,
        };
        (p.len() <= MOVING_FORM_TERMS).then_some(p)
    })();
    memo.insert(n, p.clone());
    p
}

/// Copies node `n` of `from` (and what it needs) into `to`.
fn copy_into(
    from: &Dag,
    n: NodeId,
    to: &mut Dag,
    copied: &mut FxHashMap<NodeId, NodeId>,
) -> NodeId {
    if let Some(&c) = copied.get(&n) {
        return c;
    }
    let node = from.node(n).map_ids(|x| copy_into(from, x, to, copied));
    let id = to.add(node);
    copied.insert(n, id);
    id
}
