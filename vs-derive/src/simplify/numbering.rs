//! Exact value numbering: nodes that compute the same polynomial are merged, whatever
//! their shapes.
//!
//! Hash-consing merges nodes that are *written* the same; a derivation leaves behind
//! nodes that are equal without being written the same: `(a − b) + (b − a)` from the
//! chain rule through a cross product (zero), `x·(y + z)` next to `x·y + x·z`, a sum
//! built in two orders. Every node is evaluated exactly, in the field of integers
//! modulo the prime `p = 2⁶¹ − 1`, at two pseudo-random points (each input variable a
//! fixed pseudo-random residue, so the result is deterministic); nodes whose two
//! residues agree are taken as equal, a node whose residues are the negated ones of an
//! earlier node as its negation, and a node whose residues are both zero as the
//! constant 0. The DAG is then rebuilt bottom-up with each class computed once (by its
//! first member) and zeros folded away (`x·0`, `x + 0`, `0 − x`).
//!
//! Why this is sound: two different polynomials of degree d agree at a uniformly
//! random point of 𝔽ₚ with probability at most d / p (Schwartz–Zippel), here about
//! 10⁻¹⁷ for the degrees of a regressor, squared for two points. It is also checked:
//! the functions built on the rebuilt DAG are compared with the expanded polynomials
//! at random real points before they are kept ([`crate::compile`]). Rational constants
//! map to 𝔽ₚ exactly (their denominators are far below p); a division by a residue 0
//! and a square root have no value here and are never merged (nor is anything that
//! depends on them).
use rustc_hash::{FxHashMap, FxHashSet};

use super::build::{reachable, Builder, Nodes};
use crate::expr::{Node, NodeId};
use crate::poly::{Rat, Var};

/// The prime modulus, a Mersenne prime.
const P: u64 = (1 << 61) - 1;

fn reduce(x: u128) -> u64 {
    // x = hi·2⁶¹ + lo ≡ hi + lo (mod 2⁶¹ − 1)
    let s = (x & u128::from(P)) + (x >> 61);
    let s = (s & u128::from(P)) + (s >> 61);
    let s = s as u64;
    if s >= P {
        s - P
    } else {
        s
    }
}

fn add(a: u64, b: u64) -> u64 {
    let s = a + b;
    if s >= P {
        s - P
    } else {
        s
    }
}

fn neg(a: u64) -> u64 {
    if a == 0 {
        0
    } else {
        P - a
    }
}

fn mul(a: u64, b: u64) -> u64 {
    reduce(u128::from(a) * u128::from(b))
}

fn pow(mut a: u64, mut e: u64) -> u64 {
    let mut r = 1;
    while e > 0 {
        if e & 1 == 1 {
            r = mul(r, a);
        }
        a = mul(a, a);
        e >>= 1;
    }
    r
}

/// `1 / a` (Fermat), `None` for 0.
fn inv(a: u64) -> Option<u64> {
    (a != 0).then(|| pow(a, P - 2))
}

fn of_int(x: i128) -> u64 {
    x.rem_euclid(i128::from(P)) as u64
}

fn of_rat(c: Rat) -> Option<u64> {
    Some(mul(of_int(c.num()), inv(of_int(c.den()))?))
}

/// The residue of input `v` at point `k` (splitmix64 of the variable and the point).
fn input(v: Var, k: u64) -> u64 {
    let z = (u64::from(v) + 1)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(k.wrapping_mul(0xD1B5_4A32_D192_ED03));
    crate::identify::sampler::mix64(z) % P
}

/// A node's residues at the two points (`None`: no value here).
type Value = Option<[u64; 2]>;

fn value(node: &Node, val: &[Value]) -> Value {
    value_with(node, &|i| val[i])
}

fn value_with(node: &Node, val: &dyn Fn(NodeId) -> Value) -> Value {
    let each = |f: &dyn Fn(usize) -> Option<u64>| -> Value { Some([f(0)?, f(1)?]) };
    match node {
        Node::Input(v) => each(&|k| Some(input(*v, k as u64))),
        Node::Const(c) => {
            let x = of_rat(*c)?;
            Some([x, x])
        }
        Node::Add(o) => each(&|k| o.iter().try_fold(0, |s, &i| Some(add(s, val(i)?[k])))),
        Node::Mul(o) => each(&|k| o.iter().try_fold(1, |s, &i| Some(mul(s, val(i)?[k])))),
        Node::Neg(a) => each(&|k| Some(neg(val(*a)?[k]))),
        Node::Sub(a, b) => each(&|k| Some(add(val(*a)?[k], neg(val(*b)?[k])))),
        Node::Div(a, b) => each(&|k| Some(mul(val(*a)?[k], inv(val(*b)?[k])?))),
        Node::Sqrt(_) => None,
    }
}

/// The residues of a growing DAG's nodes, computed once each (for keying nodes by value
/// while the DAG is built: [`crate::factored`]'s atoms).
#[derive(Default)]
pub(crate) struct Residues {
    val: Vec<Option<Value>>,
}

impl Residues {
    /// Node `n`'s residues at the two points (`None`: no value here).
    pub(crate) fn of(&mut self, dag: &crate::expr::Dag, n: NodeId) -> Option<[u64; 2]> {
        if self.val.len() < dag.len() {
            self.val.resize(dag.len(), None);
        }
        let mut stack = vec![n];
        while let Some(&x) = stack.last() {
            if self.val[x].is_some() {
                stack.pop();
                continue;
            }
            let before = stack.len();
            stack.extend(dag.operands(x).filter(|&o| self.val[o].is_none()));
            if stack.len() == before {
                let v = value_with(dag.node(x), &|o| self.val[o].flatten());
                self.val[x] = Some(v);
                stack.pop();
            }
        }
        self.val[n].flatten()
    }
}

/// `−k`.
pub(crate) fn negated(k: [u64; 2]) -> [u64; 2] {
    [neg(k[0]), neg(k[1])]
}

/// The part of `nodes` that `roots` need, with every set of nodes of equal value
/// computed once (module docs). The operation count never grows: a node is either
/// replaced by an earlier one of the same value (or its negation, which is free), by
/// 0, or rebuilt with fewer operands.
/// `None` when there is nothing to merge (no two live nodes of equal or opposite
/// value, no non-constant zero): then the DAG is as small as this pass makes it.
pub(crate) fn numbered(nodes: &[Node], roots: &[NodeId]) -> Option<Nodes> {
    let live = reachable(nodes, roots);
    let mut val: Vec<Value> = vec![None; nodes.len()];
    // the values, and whether anything can merge (often nothing does: then no rebuild)
    let mut seen: FxHashSet<[u64; 2]> = FxHashSet::default();
    let mut any = false;
    for &id in &live {
        let v = value(&nodes[id], &val);
        val[id] = v;
        let Some(k) = v else { continue };
        let constant = matches!(nodes[id], Node::Const(_));
        any |= (k == [0, 0] && !constant)
            || seen.contains(&k)
            || (!constant && seen.contains(&negated(k)));
        seen.insert(k);
    }
    if !any {
        return None;
    }
    let mut map = vec![usize::MAX; nodes.len()];
    let mut b = Builder::new();
    let mut class: FxHashMap<[u64; 2], NodeId> = FxHashMap::default();
    let zero = b.constant(Rat::ZERO);
    // the constants first, so that an expression equal to one becomes the constant
    for &id in &live {
        if let Node::Const(c) = nodes[id] {
            map[id] = b.constant(c);
            if let Some(k) = val[id] {
                class.entry(k).or_insert(map[id]);
            }
        }
    }
    for &id in &live {
        if matches!(nodes[id], Node::Const(_)) {
            continue;
        }
        let v = val[id];
        if let Some(k) = v {
            if k == [0, 0] {
                map[id] = zero;
                continue;
            }
            if let Some(&r) = class.get(&k) {
                map[id] = r;
                continue;
            }
            if let Some(&r) = class.get(&negated(k)) {
                map[id] = b.neg(r);
                continue;
            }
        }
        let new = match &nodes[id] {
            Node::Add(o) => b.add(o.iter().map(|&x| map[x]).collect()),
            Node::Mul(o) => b.mul(o.iter().map(|&x| map[x]).collect()),
            Node::Neg(a) => b.neg(map[*a]),
            Node::Sub(x, y) => match (map[*x], map[*y]) {
                (x, y) if y == zero => x,
                (x, y) if x == zero => b.neg(y),
                (x, y) => b.intern(Node::Sub(x, y)),
            },
            other => b.intern(other.map_ids(|x| map[x])),
        };
        map[id] = new;
        if let Some(k) = v {
            class.insert(k, new);
            // a product that came out negated: its positive part is the negated class
            if let Node::Neg(inner) = *b.node(new) {
                class.entry(negated(k)).or_insert(inner);
            }
        }
    }
    let r: Vec<NodeId> = roots.iter().map(|&r| map[r]).collect();
    Some(b.compact(&r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Dag;

    fn nodes_of(dag: &Dag) -> Vec<Node> {
        dag.nodes().to_vec()
    }

    #[test]
    fn field_arithmetic() {
        let a = P - 3;
        assert_eq!(add(a, 5), 2);
        assert_eq!(mul(a, inv(a).unwrap()), 1);
        assert_eq!(mul(of_int(-1), of_int(-1)), 1);
        assert_eq!(of_rat(Rat::new(1, 2)).map(|h| add(h, h)), Some(1));
        assert_eq!(inv(0), None);
    }

    /// `(a·b − c·d) + (c·d − a·b)` is zero, `x·(y + z)` and `x·y + x·z` are one value,
    /// and nothing else is merged.
    #[test]
    fn merges_equal_values_and_only_those() {
        let mut d = Dag::new();
        let [a, b, c, e] = [0, 1, 2, 3].map(|v| d.input(v));
        let ab = d.add(Node::Mul(vec![a, b]));
        let ce = d.add(Node::Mul(vec![c, e]));
        let s1 = d.add(Node::Sub(ab, ce));
        let s2 = d.add(Node::Sub(ce, ab));
        let zero_sum = d.add(Node::Add(vec![s1, s2]));
        let bc = d.add(Node::Add(vec![b, c]));
        let factored = d.add(Node::Mul(vec![a, bc]));
        let ac = d.add(Node::Mul(vec![a, c]));
        let expanded = d.add(Node::Add(vec![ab, ac]));
        let w = d.add(Node::Mul(vec![zero_sum, e]));
        let kept = d.add(Node::Add(vec![w, s1]));
        let roots = [zero_sum, factored, expanded, kept, s2];
        let before = d.ops(&roots).total();
        let (n, r) = numbered(&nodes_of(&d), &roots).unwrap();
        let (nd, r) = super::super::build::to_dag((n, r));
        assert!(matches!(nd.node(r[0]), Node::Const(c) if c.is_zero()));
        assert_eq!(r[1], r[2], "one value, one node");
        assert_eq!(
            nd.node(r[4]),
            &Node::Neg(r[3]),
            "s2 = −s1, and 0·e + s1 = s1"
        );
        assert!(nd.ops(&r).total() < before);
        // the same values as before at a real point
        let at = |v: Var| [0.3, -1.7, 2.25, 0.5][v as usize];
        let (x, y) = (d.eval(&roots, &at), nd.eval(&r, &at));
        assert!(
            x.iter().zip(&y).all(|(p, q)| (p - q).abs() < 1e-12),
            "{x:?} {y:?}"
        );
        // different polynomials stay apart
        let mut d = Dag::new();
        let [a, b] = [0, 1].map(|v| d.input(v));
        let p = d.add(Node::Mul(vec![a, b]));
        let q = d.add(Node::Add(vec![a, b]));
        assert!(
            numbered(&nodes_of(&d), &[p, q, a]).is_none(),
            "nothing to merge"
        );
    }

    /// `Residues` (keys for a growing DAG): equal values give equal keys, a negation
    /// the negated key, a zero sum the zero key, and nodes added later are keyed too.
    #[test]
    fn residues_key_nodes_by_value() {
        let mut d = Dag::new();
        let [a, b] = [0, 1].map(|v| d.input(v));
        let ab = d.add(Node::Sub(a, b));
        let ba = d.add(Node::Sub(b, a));
        let mut r = Residues::default();
        let (kab, kba) = (r.of(&d, ab).unwrap(), r.of(&d, ba).unwrap());
        assert_eq!(kba, negated(kab));
        let z = d.add(Node::Add(vec![ab, ba]));
        assert_eq!(r.of(&d, z), Some([0, 0]));
        let na = d.add(Node::Neg(a));
        let other = d.add(Node::Add(vec![na, b]));
        assert_eq!(r.of(&d, other), Some(kba));
        let s = d.add(Node::Sqrt(a));
        assert_eq!(r.of(&d, s), None);
    }

    /// A square root has no value in 𝔽ₚ: two of them are never merged unless written
    /// the same, and nothing built on one is.
    #[test]
    fn square_roots_are_opaque() {
        let mut d = Dag::new();
        let [a, b] = [0, 1].map(|v| d.input(v));
        let ab = d.add(Node::Mul(vec![a, b]));
        let ba = d.add(Node::Mul(vec![b, a]));
        let s1 = d.add(Node::Sqrt(ab));
        let s2 = d.add(Node::Sqrt(ba));
        let (n, r) = numbered(&nodes_of(&d), &[s1, s2]).unwrap();
        // the products merge, so the roots are written the same and hash-consed
        assert_eq!(r[0], r[1]);
        assert_eq!(n.iter().filter(|x| matches!(x, Node::Sqrt(_))).count(), 1);
    }
}
