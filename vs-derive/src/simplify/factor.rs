//! Horner over DAG nodes: factor shared nodes out of sums.
//!
//! Lowering applies Horner to the *input variables*. Afterwards the DAG
//! holds shared nodes (a cofactor that several Horner steps produced) that
//! are common factors of terms of one sum: `x·s + y·s + …` with `s` shared.
//! This pass flattens every sum (through single-use sums and negations) into
//! signed terms, each a multiset of factors (through single-use products),
//! and applies the same greedy Horner to them, with DAG nodes in the role of
//! variables: the factor in the most terms first (ties: smallest id). The
//! result replaces the sum only if its marginal operation count is strictly
//! lower. Egg does the same on small regions with more freedom; this pass
//! handles sums of any size, in time linear in their size.
use super::build::{reachable, use_counts, Builder, Nodes};
use crate::expr::{Node, NodeId};

/// Factor shared nodes out of sums; returns the new DAG, its roots and the
/// number of operations saved.
pub(crate) fn factor_sums(nodes: &[Node], roots: &[NodeId]) -> (Nodes, usize) {
    let live = reachable(nodes, roots);
    let uses = use_counts(nodes, roots);
    let mut is_root = vec![false; nodes.len()];
    for &r in roots {
        is_root[r] = true;
    }
    let single = |o: NodeId| uses[o] == 1 && !is_root[o];
    // nodes flattened into the sum or product above them
    let mut covered = vec![false; nodes.len()];
    for &id in live.iter().rev() {
        match &nodes[id] {
            Node::Add(v) if !covered[id] => {
                for &o in v {
                    mark_term(nodes, &single, &mut covered, o);
                }
            }
            Node::Mul(v) if !covered[id] => {
                for &o in v {
                    mark_factor(nodes, &single, &mut covered, o);
                }
            }
            _ => {}
        }
    }
    let mut b = Builder::new();
    let mut map = vec![usize::MAX; nodes.len()];
    let mut saved = 0usize;
    let cx = Cx {
        nodes,
        single: &single,
    };
    for &id in &live {
        if covered[id] {
            continue;
        }
        map[id] = match &nodes[id] {
            Node::Add(_) => {
                let start = b.len();
                let orig = cx.copy(&mut b, &map, id);
                let mut terms = Vec::new();
                cx.terms(id, false, &mut terms);
                let terms: Vec<(bool, Vec<NodeId>)> = terms
                    .into_iter()
                    .map(|(neg, t)| {
                        let mut f = Vec::new();
                        cx.factors(t, &mut f);
                        let mut f: Vec<NodeId> = f.into_iter().map(|o| map[o]).collect();
                        f.sort_unstable();
                        (neg, f)
                    })
                    .collect();
                if !has_common_factor(&terms) {
                    orig
                } else {
                    let before = b.marginal_ops(orig, start);
                    b.rollback(start);
                    let new = horner(&mut b, terms);
                    let after = b.marginal_ops(new, start);
                    if after < before {
                        saved += before - after;
                        new
                    } else {
                        b.rollback(start);
                        cx.copy(&mut b, &map, id)
                    }
                }
            }
            Node::Mul(_) => cx.copy(&mut b, &map, id),
            n => {
                let m = n.map_ids(|o| map[o]);
                match m {
                    Node::Input(v) => b.input(v),
                    Node::Const(c) => b.constant(c),
                    Node::Neg(a) => b.neg(a),
                    other => b.intern(other),
                }
            }
        };
    }
    let r: Vec<NodeId> = roots.iter().map(|&r| map[r]).collect();
    (b.compact(&r), saved)
}

fn mark_term(nodes: &[Node], single: &dyn Fn(NodeId) -> bool, covered: &mut [bool], o: NodeId) {
    if !single(o) {
        return;
    }
    match &nodes[o] {
        Node::Add(v) => {
            covered[o] = true;
            for &x in v {
                mark_term(nodes, single, covered, x);
            }
        }
        Node::Neg(a) => {
            covered[o] = true;
            mark_term(nodes, single, covered, *a);
        }
        Node::Mul(v) => {
            covered[o] = true;
            for &x in v {
                mark_factor(nodes, single, covered, x);
            }
        }
        _ => {}
    }
}

fn mark_factor(nodes: &[Node], single: &dyn Fn(NodeId) -> bool, covered: &mut [bool], o: NodeId) {
    if single(o) {
        if let Node::Mul(v) = &nodes[o] {
            covered[o] = true;
            for &x in v {
                mark_factor(nodes, single, covered, x);
            }
        }
    }
}

struct Cx<'a> {
    nodes: &'a [Node],
    single: &'a dyn Fn(NodeId) -> bool,
}

impl Cx<'_> {
    /// Signed terms of the sum `id` (old ids).
    fn terms(&self, id: NodeId, neg: bool, out: &mut Vec<(bool, NodeId)>) {
        match &self.nodes[id] {
            Node::Add(v) => {
                for &o in v {
                    if (self.single)(o) {
                        match &self.nodes[o] {
                            Node::Add(_) => {
                                self.terms(o, neg, out);
                                continue;
                            }
                            Node::Neg(a) if (self.single)(*a) => {
                                self.terms_neg(*a, !neg, out);
                                continue;
                            }
                            Node::Neg(a) => {
                                out.push((!neg, *a));
                                continue;
                            }
                            _ => {}
                        }
                    }
                    out.push((neg, o));
                }
            }
            _ => out.push((neg, id)),
        }
    }

    fn terms_neg(&self, a: NodeId, neg: bool, out: &mut Vec<(bool, NodeId)>) {
        match &self.nodes[a] {
            Node::Add(_) => self.terms(a, neg, out),
            _ => out.push((neg, a)),
        }
    }

    /// Factors of a term (old ids), through single-use products.
    fn factors(&self, t: NodeId, out: &mut Vec<NodeId>) {
        match &self.nodes[t] {
            Node::Mul(v) if (self.single)(t) => {
                for &o in v {
                    if (self.single)(o) && matches!(self.nodes[o], Node::Mul(_)) {
                        self.factors(o, out);
                    } else {
                        out.push(o);
                    }
                }
            }
            _ => out.push(t),
        }
    }

    /// Rebuild the node as it was, including the nodes flattened into it.
    fn copy(&self, b: &mut Builder, map: &[NodeId], id: NodeId) -> NodeId {
        let n = &self.nodes[id];
        let mut ops = Vec::new();
        n.operands().for_each(|o| ops.push(o));
        let ops: Vec<NodeId> = ops
            .into_iter()
            .map(|o| {
                if map[o] == usize::MAX {
                    self.copy(b, map, o)
                } else {
                    map[o]
                }
            })
            .collect();
        match n {
            Node::Add(_) => b.add(ops),
            Node::Mul(_) => b.mul(ops),
            Node::Neg(_) => b.neg(ops[0]),
            Node::Input(v) => b.input(*v),
            Node::Const(c) => b.constant(*c),
            Node::Sub(..) => b.intern(Node::Sub(ops[0], ops[1])),
            Node::Div(..) => b.intern(Node::Div(ops[0], ops[1])),
            Node::Sqrt(_) => b.intern(Node::Sqrt(ops[0])),
        }
    }
}

/// Is there a factor that occurs in two terms of which one has two factors?
fn has_common_factor(terms: &[(bool, Vec<NodeId>)]) -> bool {
    let mut all: Vec<NodeId> = terms
        .iter()
        .flat_map(|(_, f)| {
            let mut u = f.clone();
            u.dedup();
            u
        })
        .collect();
    all.sort_unstable();
    all.windows(2).any(|w| w[0] == w[1])
}

/// Greedy Horner over factor multisets (new ids, each sorted).
fn horner(b: &mut Builder, terms: Vec<(bool, Vec<NodeId>)>) -> NodeId {
    let mut rest = terms;
    let mut parts = Vec::new();
    while !rest.is_empty() {
        // the factor in most terms (ties: smallest id)
        let mut all: Vec<NodeId> = rest
            .iter()
            .flat_map(|(_, f)| {
                let mut u = f.clone();
                u.dedup();
                u
            })
            .collect();
        all.sort_unstable();
        let mut best = (usize::MAX, 0usize);
        let mut i = 0;
        while i < all.len() {
            let mut j = i;
            while j < all.len() && all[j] == all[i] {
                j += 1;
            }
            if j - i > best.1 {
                best = (all[i], j - i);
            }
            i = j;
        }
        if best.1 < 2 {
            let ops: Vec<NodeId> = rest
                .into_iter()
                .map(|(neg, f)| {
                    let p = b.mul(f);
                    b.signed(neg, p)
                })
                .collect();
            parts.push(b.add(ops));
            break;
        }
        let f = best.0;
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for (neg, mut fs) in rest {
            match fs.binary_search(&f) {
                Ok(k) => {
                    fs.remove(k);
                    with.push((neg, fs));
                }
                Err(_) => without.push((neg, fs)),
            }
        }
        let inner = horner(b, with);
        parts.push(b.mul(vec![f, inner]));
        rest = without;
    }
    let mut acc = parts.pop().expect("terms");
    while let Some(p) = parts.pop() {
        acc = b.add(vec![p, acc]);
    }
    acc
}
