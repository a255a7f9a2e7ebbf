//! Distributing a factor into shared subexpressions:
//! `c·(x₁·S₁ + x₂·S₂) → x₁·(c·S₁) + x₂·(c·S₂)`.
//!
//! Horner takes the variable common to all terms of a polynomial out first, so a
//! regressor entry written over shared sums `S_b` comes out as `c·(x_a·S_b + x_b·S_a)`:
//! one multiplication by `c` per entry. Where the same `S_b` appears with the same `c`
//! in many entries, `c·S_b` computed once and shared is cheaper: the multiplication by
//! `c` then happens once per shared sum instead of once per entry. Whether it is
//! cheaper depends on how often each `c·S` recurs across all outputs, which one
//! polynomial's Horner cannot see; this pass decides it on the whole DAG: for each
//! input variable `c`, the sites whose products `c·S` enough other sites share (an
//! estimate), all of them rewritten in one rebuild, kept only if the exact operation
//! count of all roots goes down (else one variable at a time, the first that pays).
use crate::expr::{Dag, Node, NodeId};
use crate::poly::Var;

/// The DAG with factors distributed where that lowers `dag.ops(roots)`; never
/// raises it. Deterministic: the variables are tried in increasing order.
pub(crate) fn distribute(dag: &Dag, roots: &[NodeId]) -> (Dag, Vec<NodeId>) {
    let (mut dag, mut roots) = dag.restricted(roots);
    let mut best = dag.ops(&roots).total();
    let mut keep = |d: Dag, r: Vec<NodeId>, dag: &mut Dag, roots: &mut Vec<NodeId>| {
        let ops = d.ops(&r).total();
        let better = ops < best;
        if better {
            (*dag, *roots, best) = (d, r, ops);
        }
        better
    };
    // every variable's chosen sites in one rebuild, twice (a pushed factor can make
    // new sites); where that does not pay, one variable at a time
    let mut all_paid = false;
    for _round in 0..2 {
        let mut sites: Vec<NodeId> = sites_by_var(&dag, &roots)
            .into_values()
            .flat_map(chosen)
            .collect();
        sites.sort_unstable();
        if sites.is_empty() {
            break;
        }
        let (d, r) = rewrite(&dag, &roots, &sites);
        if !keep(d, r, &mut dag, &mut roots) {
            break;
        }
        all_paid = true;
    }
    if !all_paid {
        // after a rewrite the sites are found again in the new DAG, from the next
        // variable on
        let mut from: Var = 0;
        'vars: loop {
            let by_var = sites_by_var(&dag, &roots);
            for (&v, sites) in by_var.range(from..) {
                let sites = chosen(sites.clone());
                if sites.is_empty() {
                    continue;
                }
                let (d, r) = rewrite(&dag, &roots, &sites);
                if keep(d, r, &mut dag, &mut roots) {
                    from = v + 1;
                    continue 'vars;
                }
            }
            break;
        }
    }
    (dag, roots)
}

/// The most that [`distribute`] can save on this DAG: each site `c·A` saves at most
/// its one multiplication (one round; a second round is rare and small).
pub(crate) fn distribute_bound(dag: &Dag, roots: &[NodeId]) -> usize {
    dag.reachable(roots)
        .into_iter()
        .filter(|&id| site(dag, id).is_some())
        .count()
}

/// Is `n` a sum (the `A` of a site `c·A`)?
fn is_sum(dag: &Dag, n: NodeId) -> bool {
    matches!(dag.node(n), Node::Add(_) | Node::Sub(..))
}

/// A site `c·A` (its node) and the nodes that `c` would multiply in it
/// ([`target`]), deduplicated.
type Site = (NodeId, Vec<NodeId>);

/// The sites `c·A` (a product of an input `c` and a sum `A`) reachable from `roots`,
/// by variable `c`, in id order.
fn sites_by_var(dag: &Dag, roots: &[NodeId]) -> std::collections::BTreeMap<Var, Vec<Site>> {
    let mut by_var: std::collections::BTreeMap<Var, Vec<Site>> = Default::default();
    for id in dag.reachable(roots) {
        if let Some((c, _, a)) = site(dag, id) {
            let mut ts: Vec<NodeId> = terms(dag, a).into_iter().map(|t| target(dag, t)).collect();
            ts.sort_unstable();
            ts.dedup();
            by_var.entry(c).or_default().push((id, ts));
        }
    }
    by_var
}

/// `(c, c's node, A)` if node `id` is `c·A` with `c` an input and `A` a sum.
fn site(dag: &Dag, id: NodeId) -> Option<(Var, NodeId, NodeId)> {
    let Node::Mul(ops) = dag.node(id) else {
        return None;
    };
    let [a, b] = ops[..] else { return None };
    let input = |n: NodeId| match dag.node(n) {
        Node::Input(v) => Some(*v),
        _ => None,
    };
    match (input(a), input(b)) {
        (Some(v), None) if is_sum(dag, b) => Some((v, a, b)),
        (None, Some(v)) if is_sum(dag, a) => Some((v, b, a)),
        _ => None,
    }
}

/// The node of sum `a`'s term `t` that `c` multiplies when pushed in ([`push_term`]).
fn target(dag: &Dag, t: NodeId) -> NodeId {
    match dag.node(t) {
        Node::Neg(x) => target(dag, *x),
        Node::Mul(fs) => fs
            .iter()
            .rev()
            .find(|&&f| !matches!(dag.node(f), Node::Input(_) | Node::Const(_)))
            .copied()
            .unwrap_or(t),
        _ => t,
    }
}

/// The terms of sum node `a`.
fn terms(dag: &Dag, a: NodeId) -> Vec<NodeId> {
    match dag.node(a) {
        Node::Add(v) => v.clone(),
        Node::Sub(x, y) => vec![*x, *y],
        _ => vec![a],
    }
}

/// The sites of one variable `c` worth rewriting: each saves its multiplication by
/// `c` and shares the cost of the products `c·S` it needs with the other chosen sites
/// that need them; a site whose share is a whole multiplication or more is dropped,
/// until none is. Their node ids, in order.
fn chosen(mut sites: Vec<Site>) -> Vec<NodeId> {
    loop {
        let mut uses: rustc_hash::FxHashMap<NodeId, usize> = Default::default();
        for (_, ts) in &sites {
            for &t in ts {
                *uses.entry(t).or_default() += 1;
            }
        }
        let before = sites.len();
        sites.retain(|(_, ts)| ts.iter().map(|t| 1.0 / uses[t] as f64).sum::<f64>() < 1.0);
        if sites.len() == before {
            return sites.into_iter().map(|(id, _)| id).collect();
        }
    }
}

/// The chosen sites `c·A` (node ids of `dag`) rewritten as `A`'s terms each
/// multiplied by `c`, inside the term's last composite factor where it has one.
fn rewrite(dag: &Dag, roots: &[NodeId], sites: &[NodeId]) -> (Dag, Vec<NodeId>) {
    let mut out = Dag::new();
    let mut new_id = vec![usize::MAX; dag.len()];
    for id in dag.reachable(roots) {
        let node = dag.node(id).map_ids(|o| new_id[o]);
        let n = out.add(node);
        new_id[id] = match site(&out, n) {
            Some((_, cn, a)) if sites.binary_search(&id).is_ok() => push_sum(&mut out, cn, a),
            _ => n,
        };
    }
    let roots = roots.iter().map(|&r| new_id[r]).collect();
    (out, roots)
}

/// `c·A` with `c` pushed into each term of the sum `A`.
fn push_sum(dag: &mut Dag, c: NodeId, a: NodeId) -> NodeId {
    match dag.node(a).clone() {
        Node::Add(terms) => {
            let terms = terms.into_iter().map(|t| push_term(dag, c, t)).collect();
            dag.add(Node::Add(terms))
        }
        Node::Sub(x, y) => {
            let (x, y) = (push_term(dag, c, x), push_term(dag, c, y));
            dag.add(Node::Sub(x, y))
        }
        _ => mul(dag, c, a),
    }
}

/// `c·t`, with `c` multiplying `t`'s last composite factor where `t` is a product.
fn push_term(dag: &mut Dag, c: NodeId, t: NodeId) -> NodeId {
    match dag.node(t).clone() {
        Node::Neg(x) => {
            let x = push_term(dag, c, x);
            dag.add(Node::Neg(x))
        }
        Node::Mul(mut fs) => {
            // the factor `target` picks
            let composite = fs
                .iter()
                .rposition(|&f| !matches!(dag.node(f), Node::Input(_) | Node::Const(_)));
            match composite {
                Some(i) => {
                    fs[i] = mul(dag, c, fs[i]);
                    dag.add(Node::Mul(fs))
                }
                None => mul(dag, c, t),
            }
        }
        _ => mul(dag, c, t),
    }
}

/// `a·b` with the operands in id order, so that equal products are one node.
fn mul(dag: &mut Dag, a: NodeId, b: NodeId) -> NodeId {
    dag.add(Node::Mul(if a <= b { vec![a, b] } else { vec![b, a] }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `c·(x_a·S_b + x_b·S_a)` over all pairs: distributing `c` into the three shared
    /// sums saves a multiplication per entry and costs one per sum; the values stay.
    #[test]
    fn distributes_a_factor_shared_by_many_entries() {
        let mut d = Dag::new();
        let c = d.input(0);
        let x: Vec<NodeId> = (1..4).map(|v| d.input(v)).collect();
        let s: Vec<NodeId> = (0..3)
            .map(|i| {
                let (p, q) = (d.input(10 + i), d.input(20 + i));
                d.add(Node::Add(vec![p, q]))
            })
            .collect();
        let mut roots = Vec::new();
        for a in 0..3 {
            for b in 0..3 {
                let t1 = d.add(Node::Mul(vec![x[a], s[b]]));
                let t2 = d.add(Node::Mul(vec![x[b], s[a]]));
                let sum = d.add(Node::Add(vec![t1, t2]));
                roots.push(d.add(Node::Mul(vec![c, sum])));
            }
        }
        let (e, r) = distribute(&d, &roots);
        // the 9 products x_a·S_b are shared by the entries (a, b) and (b, a); before:
        // 3 sums S, 9 products, 9 entry sums, 9 multiplications by c; after: c·S_b
        // (3) instead of the last 9
        assert_eq!(d.ops(&roots).total(), 3 + 9 + 9 + 9);
        assert_eq!(e.ops(&r).total(), 3 + 3 + 9 + 9);
        let val = |v: Var| f64::from(v).mul_add(0.37, 0.5).sin();
        let (want, got) = (d.eval(&roots, &val), e.eval(&r, &val));
        for (w, g) in want.iter().zip(&got) {
            assert!((w - g).abs() < 1e-14, "{w} against {g}");
        }
    }

    /// A factor used once is left alone (distributing would add multiplications).
    #[test]
    fn leaves_a_single_site_alone() {
        let mut d = Dag::new();
        let (c, x, y, p, q) = (d.input(0), d.input(1), d.input(2), d.input(3), d.input(4));
        let s1 = d.add(Node::Add(vec![p, q]));
        let s2 = d.add(Node::Sub(p, q));
        let t1 = d.add(Node::Mul(vec![x, s1]));
        let t2 = d.add(Node::Mul(vec![y, s2]));
        let sum = d.add(Node::Add(vec![t1, t2]));
        let root = d.add(Node::Mul(vec![c, sum]));
        let (e, r) = distribute(&d, &[root]);
        assert_eq!(e.ops(&r), d.ops(&[root]));
    }
}
