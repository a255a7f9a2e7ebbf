//! Common operand pairs of sums and products: the last step of every generated
//! function ([`crate::compile`]).
//!
//! Hash-consing shares equal *nodes*, and Horner's monomial chains share equal
//! *prefixes*; neither shares a part of two n-ary products or sums that is not a
//! whole operand: `2·y·a·b` and `2·y·c` are two products of 3 and 2 multiplications,
//! where `t = 2·y` once makes them 2 and 1. [`shared_pairs`] is the greedy pairing of
//! sympy's `cse` (its `match_common_args`) and of the common-subexpression passes of
//! compilers: among the sums (and, apart, the products) of three operands or more, the
//! pair of operands that the most of them contain becomes a node of its own, used by
//! all of them; repeated while a pair saves an operation. A pair used by n nodes saves
//! n − 1 operations, n where a node of that pair exists already. Exact (commutativity
//! and associativity only); deterministic (ties by operand ids). `area_paper::w_zeta`:
//! `2·y·X` and `4·y·c_z·Z` products over many X and Z.
use crate::expr::{Dag, Node, NodeId};
use rustc_hash::FxHashMap;
use std::collections::BTreeMap;

/// Largest sum or product whose operand pairs are counted: a node of k operands has
/// k(k − 1)/2 pairs, and a sum of a thousand terms (an expanded form's) would have half
/// a million. The built-ins' forms, raw and reduced, have at most 12 (after writing in
/// the single-use operands); a longer node is left as it is, its pairs unshared.
const MAX_OPERANDS: usize = 32;

/// Which associative operation a node list belongs to.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Debug)]
enum Kind {
    Add,
    Mul,
}

/// `dag`'s part that `roots` need, with common operand pairs of its sums and products
/// shared (module docs); the same DAG where no pair saves an operation.
pub(crate) fn shared_pairs(dag: &Dag, roots: &[NodeId]) -> (Dag, Vec<NodeId>) {
    let reach = dag.reachable(roots);
    // working copy: the nodes, the pairs added after them (ids from dag.len())
    let mut nodes: Vec<Node> = dag.nodes().to_vec();
    let is_free =
        |nodes: &[Node], o: NodeId| matches!(&nodes[o], Node::Const(c) if c.abs().is_one());
    let kind = |n: &Node| match n {
        Node::Add(_) => Some(Kind::Add),
        Node::Mul(_) => Some(Kind::Mul),
        _ => None,
    };
    // A single-use sum, difference or negation that a sum adds is written into it,
    // signs carried (and likewise a single-use product or negation that a product
    // multiplies): its operands are then pairs to share too, at the same count.
    let uses = super::build::use_counts(&nodes, roots);
    let mut negs: BTreeMap<NodeId, NodeId> = BTreeMap::new();
    // users before operands: a node's single-use operands are still as they were
    let single = |o: NodeId| uses.get(o) == Some(&1);
    let mut terms: Vec<(bool, NodeId)> = Vec::new();
    // (negated, node, whether every node between it and the user is single-use)
    let mut stack: Vec<(bool, NodeId, bool)> = Vec::new();
    // a node written into its user is not visited again (it is no longer reachable;
    // visiting it would make a chain of single-use sums quadratic)
    let mut absorbed = vec![false; nodes.len()];
    for &id in reach.iter().rev() {
        if absorbed[id] {
            continue;
        }
        let k = match &nodes[id] {
            Node::Add(_) | Node::Sub(..) => Kind::Add,
            Node::Mul(_) => Kind::Mul,
            _ => continue,
        };
        terms.clear();
        stack.clear();
        let mut changed = false;
        match &nodes[id] {
            Node::Sub(a, b) => {
                stack.extend([(true, *b, true), (false, *a, true)]);
                changed = true;
            }
            n => {
                stack.extend(n.operands().map(|o| (false, o, true)));
                stack.reverse();
            }
        }
        let mut product_neg = false;
        while let Some((neg, o, chain)) = stack.pop() {
            let open = chain && single(o);
            match (&nodes[o], k) {
                (Node::Neg(x), _) => {
                    stack.push((!neg, *x, open));
                    changed = true;
                }
                (Node::Add(xs), Kind::Add) if open => {
                    // each summand of −(a + b) is negated
                    stack.extend(xs.iter().rev().map(|&x| (neg, x, true)));
                    changed = true;
                    absorbed[o] = true;
                }
                (Node::Mul(xs), Kind::Mul) if open => {
                    // −(a·b) is one sign for the product, not one per factor
                    product_neg ^= neg;
                    stack.extend(xs.iter().rev().map(|&x| (false, x, true)));
                    changed = true;
                    absorbed[o] = true;
                }
                (Node::Sub(a, b), Kind::Add) if open => {
                    stack.push((!neg, *b, true));
                    stack.push((neg, *a, true));
                    changed = true;
                    absorbed[o] = true;
                }
                (_, Kind::Mul) => {
                    product_neg ^= neg;
                    terms.push((false, o));
                }
                _ => terms.push((neg, o)),
            }
        }
        if !changed {
            continue;
        }
        let ops: Vec<NodeId> = terms
            .iter()
            .map(|&(neg, o)| {
                if !neg {
                    return o;
                }
                *negs.entry(o).or_insert_with(|| {
                    nodes.push(Node::Neg(o));
                    nodes.len() - 1
                })
            })
            .collect();
        nodes[id] = match k {
            Kind::Add => Node::Add(ops),
            Kind::Mul if product_neg => {
                nodes.push(Node::Mul(ops));
                Node::Neg(nodes.len() - 1)
            }
            Kind::Mul => Node::Mul(ops),
        };
    }
    let reach = crate::expr::reachable_in(&nodes, roots);
    // the n-ary nodes to pair within (three counted operands or more) and the
    // existing two-operand nodes (a pair that costs nothing more)
    let mut long: Vec<NodeId> = Vec::new();
    let mut existing: BTreeMap<(Kind, NodeId, NodeId), NodeId> = BTreeMap::new();
    for &id in &reach {
        let Some(k) = kind(&nodes[id]) else { continue };
        let ops: Vec<NodeId> = nodes[id].operands().collect();
        let counted = ops.iter().filter(|&&o| !is_free(&nodes, o)).count();
        if (3..=MAX_OPERANDS).contains(&counted) {
            long.push(id);
        } else if ops.len() == 2 {
            existing.insert((k, ops[0].min(ops[1]), ops[0].max(ops[1])), id);
        }
    }
    if long.is_empty() {
        return dag.restricted(roots);
    }
    // how many long nodes contain each pair (once per node), and which, kept up to
    // date as pairs are taken
    type Key = (Kind, NodeId, NodeId);
    let pairs_of = |nodes: &[Node], id: NodeId| -> Vec<Key> {
        let Some(k) = kind(&nodes[id]) else {
            return Vec::new();
        };
        let mut ops: Vec<NodeId> = nodes[id]
            .operands()
            .filter(|&o| !is_free(nodes, o))
            .collect();
        if ops.len() < 2 {
            return Vec::new();
        }
        ops.sort_unstable();
        let mut keys = Vec::with_capacity(ops.len() * (ops.len() - 1) / 2);
        for i in 0..ops.len() {
            for j in i + 1..ops.len() {
                keys.push((k, ops[i], ops[j]));
            }
        }
        keys.sort_unstable();
        keys.dedup();
        keys
    };
    let mut count: FxHashMap<Key, usize> = FxHashMap::default();
    let mut holders: FxHashMap<Key, Vec<NodeId>> = FxHashMap::default();
    for &id in &long {
        for key in pairs_of(&nodes, id) {
            *count.entry(key).or_insert(0) += 1;
            holders.entry(key).or_default().push(id);
        }
    }
    // the pairs by gain, largest first, ties by the smallest key (deterministic); an
    // entry whose gain is no longer the pair's is skipped (a fresh one was pushed)
    let gain = |existing: &BTreeMap<Key, NodeId>, key: &Key, n: usize| {
        (n + usize::from(existing.contains_key(key))).saturating_sub(1)
    };
    let mut heap: std::collections::BinaryHeap<(usize, std::cmp::Reverse<Key>)> = count
        .iter()
        .map(|(key, &n)| (gain(&existing, key, n), std::cmp::Reverse(*key)))
        .filter(|&(g, _)| g > 0)
        .collect();
    if heap.is_empty() {
        return dag.restricted(roots);
    }
    while let Some((g, std::cmp::Reverse(key))) = heap.pop() {
        let n = count.get(&key).copied().unwrap_or(0);
        if n == 0 || gain(&existing, &key, n) != g {
            continue;
        }
        let (k, a, b) = key;
        let pair = *existing.entry(key).or_insert_with(|| {
            nodes.push(match k {
                Kind::Add => Node::Add(vec![a, b]),
                Kind::Mul => Node::Mul(vec![a, b]),
            });
            nodes.len() - 1
        });
        let mut applied = 0;
        let mut changed: Vec<Key> = Vec::new();
        let mut users = holders.remove(&key).unwrap_or_default();
        users.sort_unstable();
        users.dedup();
        for id in users {
            let old = pairs_of(&nodes, id);
            let ops = match (&mut nodes[id], k) {
                (Node::Add(ops), Kind::Add) | (Node::Mul(ops), Kind::Mul) => ops,
                _ => continue,
            };
            let (Some(ia), Some(ib)) = (
                ops.iter().position(|&o| o == a),
                ops.iter().rposition(|&o| o == b),
            ) else {
                continue;
            };
            if ia == ib {
                continue;
            }
            ops.remove(ia.max(ib));
            ops.remove(ia.min(ib));
            ops.push(pair);
            applied += 1;
            for old_key in old {
                if let Some(n) = count.get_mut(&old_key) {
                    *n -= 1;
                    changed.push(old_key);
                }
            }
            for new_key in pairs_of(&nodes, id) {
                *count.entry(new_key).or_insert(0) += 1;
                // pairs with the new node (the others' holders have this node already)
                if new_key.1 == pair || new_key.2 == pair {
                    holders.entry(new_key).or_default().push(id);
                }
                changed.push(new_key);
            }
        }
        if applied == 0 {
            count.remove(&key);
        }
        changed.sort_unstable();
        changed.dedup();
        for key in changed {
            let n = count.get(&key).copied().unwrap_or(0);
            let g = gain(&existing, &key, n);
            if n > 0 && g > 0 {
                heap.push((g, std::cmp::Reverse(key)));
            }
        }
    }
    // rebuilt in dependency order (pairs come after the nodes that use them)
    let mut out = Dag::new();
    let mut new_id: Vec<Option<NodeId>> = vec![None; nodes.len()];
    for &r in roots {
        let mut stack = vec![(r, false)];
        while let Some((id, ready)) = stack.pop() {
            if new_id[id].is_some() {
                continue;
            }
            if ready {
                let node = nodes[id].map_ids(|o| new_id[o].expect("operands first"));
                new_id[id] = Some(match node {
                    // negated summands as one subtraction: a + b − (c + d)
                    Node::Add(ops) => {
                        let (mut pos, mut neg) =
                            super::build::split_negated(ops, |o| match out.node(o) {
                                Node::Neg(a) => Some(*a),
                                _ => None,
                            });
                        // in id order, as the simplifier's builder writes sums
                        pos.sort_unstable();
                        neg.sort_unstable();
                        match (pos.is_empty(), neg.is_empty()) {
                            (_, true) => out.add(Node::Add(pos)),
                            (true, false) => {
                                let s = out.add(Node::Add(neg));
                                out.add(Node::Neg(s))
                            }
                            (false, false) => {
                                let (p, q) = (out.add(Node::Add(pos)), out.add(Node::Add(neg)));
                                out.add(Node::Sub(p, q))
                            }
                        }
                    }
                    node => out.add(node),
                });
            } else {
                stack.push((id, true));
                // operands left to right, as the original DAG had them
                let ops: Vec<NodeId> = nodes[id].operands().collect();
                stack.extend(ops.into_iter().rev().map(|o| (o, false)));
            }
        }
    }
    let roots: Vec<NodeId> = roots.iter().map(|&r| new_id[r].expect("built")).collect();
    (out, roots)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly::Rat;

    /// Values at a few points, to compare a DAG before and after.
    fn values(d: &Dag, roots: &[NodeId]) -> Vec<f64> {
        (0..3)
            .flat_map(|t| d.eval(roots, &|v| 0.3 + f64::from(v) * 0.7 - f64::from(t) * 1.1))
            .collect()
    }

    /// `2·y·a_i·b_i` over five i, written as products of single-use chains in two
    /// groupings, and `y·c − y·d − e` sums: the pairs `2·y` and `y·c`… are shared,
    /// the values stay, and the count drops by what the module docs say.
    #[test]
    fn shares_pairs_of_products_and_sums() {
        let mut d = Dag::new();
        let two = d.constant(Rat::int(2));
        let y = d.input(0);
        let mut roots = Vec::new();
        for i in 0..5 {
            let (a, b) = (d.input(10 + i), d.input(20 + i));
            // (2·a)·(y·b) and 2·(y·(a·b)) alternately: no common node
            let p = if i % 2 == 0 {
                let l = d.add(Node::Mul(vec![two, a]));
                let r = d.add(Node::Mul(vec![y, b]));
                d.add(Node::Mul(vec![l, r]))
            } else {
                let ab = d.add(Node::Mul(vec![a, b]));
                let yab = d.add(Node::Mul(vec![y, ab]));
                d.add(Node::Mul(vec![two, yab]))
            };
            roots.push(p);
        }
        // sums u − v + w_i and (u − v) is not a node: u + w_i − v
        let (u, v) = (d.input(1), d.input(2));
        for i in 0..4 {
            let w = d.input(30 + i);
            let s = d.add(Node::Add(vec![u, w]));
            roots.push(d.add(Node::Sub(s, v)));
        }
        // y·(−(2·a_i)) for three more a_i: one sign for the product
        for i in 0..3 {
            let a = d.input(40 + i);
            let m = d.add(Node::Mul(vec![two, a]));
            let n = d.add(Node::Neg(m));
            roots.push(d.add(Node::Mul(vec![y, n])));
        }
        let before = d.ops(&roots).total();
        // 5 products of 4 factors (3 each), 4 sums of 3 (2 each), 3 of 3 factors
        assert_eq!(before, 5 * 3 + 4 * 2 + 3 * 2);
        let (e, r) = shared_pairs(&d, &roots);
        // 2·y once, then 2 per product and 1 per negated product; u − v once, then 1
        // per sum
        assert_eq!(e.ops(&r).total(), 1 + 5 * 2 + 3 + 1 + 4);
        let (x, z) = (values(&d, &roots), values(&e, &r));
        assert!(x
            .iter()
            .zip(&z)
            .all(|(p, q)| (p - q).abs() <= 1e-12 * p.abs().max(1.0)));
    }

    /// Random DAGs of sums, differences, negations and products (operands drawn from
    /// the inputs and earlier nodes, constants among them): the values stay (to
    /// rounding) and the count never grows.
    #[test]
    fn random_dags_keep_their_values_and_never_grow() {
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = |n: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as usize) % n
        };
        let mut saved = 0;
        for _ in 0..200 {
            let mut d = Dag::new();
            let mut pool: Vec<NodeId> = (0..5).map(|v| d.input(v)).collect();
            pool.push(d.constant(Rat::int(2)));
            pool.push(d.constant(Rat::new(-1, 2)));
            for _ in 0..40 {
                let pick = |next: &mut dyn FnMut(usize) -> usize, pool: &[NodeId]| {
                    // mostly recent nodes, so that chains form
                    let k = pool.len();
                    pool[k - 1 - next(k.min(10))]
                };
                let node = match next(5) {
                    0 | 1 => {
                        let n = 2 + next(3);
                        Node::Add((0..n).map(|_| pick(&mut next, &pool)).collect())
                    }
                    2 => Node::Mul((0..2 + next(2)).map(|_| pick(&mut next, &pool)).collect()),
                    3 => Node::Sub(pick(&mut next, &pool), pick(&mut next, &pool)),
                    _ => Node::Neg(pick(&mut next, &pool)),
                };
                let id = d.add(node);
                pool.push(id);
            }
            let roots: Vec<NodeId> = pool[pool.len() - 8..].to_vec();
            let (e, r) = shared_pairs(&d, &roots);
            let (before, after) = (d.ops(&roots).total(), e.ops(&r).total());
            assert!(after <= before, "{after} > {before}");
            saved += before - after;
            // to rounding: against the largest value (sums of large products cancel)
            let (x, z) = (values(&d, &roots), values(&e, &r));
            let scale = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            if scale.is_finite() && scale < 1e100 {
                for (p, q) in x.iter().zip(&z) {
                    assert!((p - q).abs() <= 1e-12 * scale, "{p} against {q}");
                }
            }
        }
        // the generator makes shared pairs often enough for this to be exercised
        assert!(saved > 50, "{saved} operations saved in all");
    }

    /// A pair that only one node contains saves nothing: the DAG keeps its count, and a
    /// product shared by two users is not written into either.
    #[test]
    fn keeps_what_pairing_cannot_improve() {
        let mut d = Dag::new();
        let x: Vec<NodeId> = (0..6).map(|v| d.input(v)).collect();
        let shared = d.add(Node::Mul(vec![x[0], x[1]]));
        let p = d.add(Node::Mul(vec![shared, x[2], x[3]]));
        let q = d.add(Node::Mul(vec![shared, x[4], x[5]]));
        let roots = [p, q];
        let (e, r) = shared_pairs(&d, &roots);
        assert_eq!(e.ops(&r).total(), d.ops(&roots).total());
        assert_eq!(values(&e, &r), values(&d, &roots));
    }
}
