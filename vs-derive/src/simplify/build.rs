//! A hash-consed node store with canonical constructors and rollback.
//!
//! [`Builder`] is the scratch form of a [`Dag`] used by all simplification
//! passes. It differs from `Dag` in three ways:
//!
//! * its constructors ([`Builder::add`], [`Builder::mul`], [`Builder::neg`])
//!   put every node in a canonical form (operands sorted by id, signs pulled
//!   out of products, all-negative sums turned into a negated sum, constants
//!   folded), so that equal subexpressions built along different paths get the
//!   same id;
//! * it can be rolled back to an earlier length ([`Builder::rollback`]), which
//!   lets a pass try an alternative, measure its *marginal* cost (the
//!   operations of the nodes it really added) and undo it;
//! * it compacts to the nodes that the roots need ([`Builder::compact`]);
//!   passes hand such node lists to each other, and only the end of the
//!   pipeline builds a `Dag` ([`to_dag`]).
use crate::expr::{Dag, Node, NodeId, Ops};
use crate::poly::{Rat, Var};
use rustc_hash::{FxHashMap, FxHasher};
use std::hash::Hasher;

/// Hash-consed node store (see the module docs).
#[derive(Clone, Debug, Default)]
pub(crate) struct Builder {
    nodes: Vec<Node>,
    /// Creation serial of each node, so that stale memo entries (pointing at
    /// an id that was rolled back and reused) can be recognized.
    serial: Vec<u64>,
    next_serial: u64,
    /// hash of a node → the newest node with that hash; older ones with the
    /// same hash are chained through `chain` (so nodes are stored once)
    index: FxHashMap<u64, NodeId>,
    chain: Vec<NodeId>,
}

const NONE: NodeId = NodeId::MAX;

fn hash_node(n: &Node) -> u64 {
    use std::hash::Hash;
    let mut h = FxHasher::default();
    n.hash(&mut h);
    h.finish()
}

/// Operation cost of one node, with the rules of [`crate::expr::Ops`].
pub(crate) fn node_cost(nodes: &[Node], n: &Node) -> usize {
    match n {
        Node::Input(_) | Node::Const(_) | Node::Neg(_) => 0,
        Node::Add(v) => v.len().saturating_sub(1),
        Node::Mul(v) => {
            let trivial = v
                .iter()
                .filter(|&&o| matches!(&nodes[o], Node::Const(c) if c.abs().is_one()))
                .count();
            (v.len() - 1).saturating_sub(trivial)
        }
        Node::Sub(..) | Node::Div(..) | Node::Sqrt(_) => 1,
    }
}

impl Builder {
    /// An empty builder.
    pub(crate) fn new() -> Builder {
        Builder::default()
    }

    /// A builder holding a copy of `dag` (same ids).
    pub(crate) fn from_dag(dag: &Dag) -> Builder {
        let mut b = Builder::new();
        for n in dag.nodes() {
            b.intern(n.clone());
        }
        b
    }

    /// Number of nodes.
    pub(crate) fn len(&self) -> usize {
        self.nodes.len()
    }

    /// The node with id `id`.
    pub(crate) fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id]
    }

    /// Creation serial of node `id`.
    pub(crate) fn serial(&self, id: NodeId) -> u64 {
        self.serial[id]
    }

    /// Insert `n` as it is (no canonicalization) or find it.
    pub(crate) fn intern(&mut self, n: Node) -> NodeId {
        let h = hash_node(&n);
        let head = self.index.get(&h).copied().unwrap_or(NONE);
        let mut at = head;
        while at != NONE {
            if self.nodes[at] == n {
                return at;
            }
            at = self.chain[at];
        }
        let id = self.nodes.len();
        self.nodes.push(n);
        self.chain.push(head);
        self.serial.push(self.next_serial);
        self.next_serial += 1;
        self.index.insert(h, id);
        id
    }

    /// Drop every node with id `>= len`.
    pub(crate) fn rollback(&mut self, len: usize) {
        // nodes go in the reverse order of insertion, so each is the head
        // of its hash chain when it goes
        while self.nodes.len() > len {
            let n = self.nodes.pop().expect("non-empty");
            self.serial.pop();
            let prev = self.chain.pop().expect("same length");
            let h = hash_node(&n);
            if prev == NONE {
                self.index.remove(&h);
            } else {
                self.index.insert(h, prev);
            }
        }
    }

    /// An input.
    pub(crate) fn input(&mut self, v: Var) -> NodeId {
        self.intern(Node::Input(v))
    }

    /// A constant (negative constants are stored as `Neg(Const(|c|))`).
    pub(crate) fn constant(&mut self, c: Rat) -> NodeId {
        if c.num() < 0 {
            let a = self.intern(Node::Const(c.abs()));
            self.intern(Node::Neg(a))
        } else {
            self.intern(Node::Const(c))
        }
    }

    fn as_const(&self, id: NodeId) -> Option<Rat> {
        match &self.nodes[id] {
            Node::Const(c) => Some(*c),
            Node::Neg(a) => match &self.nodes[*a] {
                Node::Const(c) => Some(c.neg()),
                _ => None,
            },
            _ => None,
        }
    }

    /// `−a`, with `−(−a) = a`.
    pub(crate) fn neg(&mut self, a: NodeId) -> NodeId {
        match &self.nodes[a] {
            Node::Neg(b) => *b,
            Node::Const(c) if c.is_zero() => a,
            _ => self.intern(Node::Neg(a)),
        }
    }

    /// `±a`.
    pub(crate) fn signed(&mut self, neg: bool, a: NodeId) -> NodeId {
        if neg {
            self.neg(a)
        } else {
            a
        }
    }

    /// Canonical sum: zeros dropped, constants folded, operands sorted,
    /// an all-negative sum written as the negation of a positive one.
    pub(crate) fn add(&mut self, mut ops: Vec<NodeId>) -> NodeId {
        let mut k = Rat::ZERO;
        ops.retain(|&o| match self.as_const(o) {
            Some(c) => {
                k = k.add(c);
                false
            }
            None => true,
        });
        if !k.is_zero() {
            let c = self.constant(k);
            ops.push(c);
        }
        match ops.len() {
            0 => return self.constant(Rat::ZERO),
            1 => return ops[0],
            _ => {}
        }
        if ops.iter().all(|&o| matches!(self.nodes[o], Node::Neg(_))) {
            let inner: Vec<NodeId> = ops
                .iter()
                .map(|&o| match self.nodes[o] {
                    Node::Neg(a) => a,
                    _ => unreachable!(),
                })
                .collect();
            let s = self.add(inner);
            return self.neg(s);
        }
        ops.sort_unstable();
        self.intern(Node::Add(ops))
    }

    /// Canonical product: signs pulled out (`(−a)·b = −(a·b)`), constants
    /// folded into one positive factor (1 dropped), operands sorted.
    pub(crate) fn mul(&mut self, ops: Vec<NodeId>) -> NodeId {
        let mut neg = false;
        let mut k = Rat::ONE;
        let mut rest = Vec::with_capacity(ops.len());
        for o in ops {
            if let Some(c) = self.as_const(o) {
                k = k.mul(c);
                continue;
            }
            match self.nodes[o] {
                Node::Neg(a) => {
                    neg = !neg;
                    rest.push(a);
                }
                _ => rest.push(o),
            }
        }
        if k.is_zero() {
            return self.constant(Rat::ZERO);
        }
        if k.num() < 0 {
            neg = !neg;
            k = k.abs();
        }
        if !k.is_one() || rest.is_empty() {
            let c = self.constant(k);
            rest.push(c);
        }
        let p = if rest.len() == 1 {
            rest[0]
        } else {
            rest.sort_unstable();
            self.intern(Node::Mul(rest))
        };
        self.signed(neg, p)
    }

    /// `v^e` as repeated products (`v^4 = v²·v²`), `e ≥ 1`.
    pub(crate) fn pow(&mut self, v: Var, e: u32) -> NodeId {
        debug_assert!(e >= 1);
        if e == 1 {
            return self.input(v);
        }
        let a = self.pow(v, e / 2);
        let b = self.pow(v, e - e / 2);
        let mut ops = vec![a, b];
        ops.sort_unstable();
        self.intern(Node::Mul(ops))
    }

    /// Operations of the nodes with id `>= since` that `root` needs: the
    /// marginal cost of having built `root` after the builder had `since` nodes.
    pub(crate) fn marginal_ops(&self, root: NodeId, since: usize) -> usize {
        self.marginal_ops_of(&[root], since)
    }

    /// [`Builder::marginal_ops`] for several roots.
    pub(crate) fn marginal_ops_of(&self, roots: &[NodeId], since: usize) -> usize {
        let mut seen = vec![false; self.nodes.len().saturating_sub(since)];
        let mut stack: Vec<NodeId> = roots.iter().copied().filter(|&r| r >= since).collect();
        let mut total = 0;
        while let Some(id) = stack.pop() {
            if seen[id - since] {
                continue;
            }
            seen[id - since] = true;
            let n = &self.nodes[id];
            total += node_cost(&self.nodes, n);
            n.operands().for_each(|o| {
                if o >= since {
                    stack.push(o)
                }
            });
        }
        total
    }

    /// Ids reachable from `roots`, ascending.
    pub(crate) fn reachable(&self, roots: &[NodeId]) -> Vec<NodeId> {
        reachable(&self.nodes, roots)
    }

    /// The nodes `roots` need, in the same relative order, and the roots'
    /// new ids (no hashing: the nodes are distinct already).
    pub(crate) fn compact(&self, roots: &[NodeId]) -> Nodes {
        let live = self.reachable(roots);
        let mut map = vec![usize::MAX; self.nodes.len()];
        let mut nodes = Vec::with_capacity(live.len());
        for id in live {
            map[id] = nodes.len();
            nodes.push(self.nodes[id].map_ids(|o| map[o]));
        }
        let r = roots.iter().map(|&r| map[r]).collect();
        (nodes, r)
    }
}

/// A node list (operands before users, no duplicates) and root ids: the
/// form in which the passes hand their results to each other.
pub(crate) type Nodes = (Vec<Node>, Vec<NodeId>);

/// A [`Dag`] holding `nodes` (same ids).
pub(crate) fn to_dag((nodes, roots): Nodes) -> (Dag, Vec<NodeId>) {
    let mut dag = Dag::new();
    for n in nodes {
        dag.add(n);
    }
    (dag, roots)
}

/// [`crate::expr::Dag::ops`] on a node list.
pub(crate) fn ops_of(nodes: &[Node], roots: &[NodeId]) -> Ops {
    let mut ops = Ops::default();
    for id in reachable(nodes, roots) {
        let c = node_cost(nodes, &nodes[id]);
        match &nodes[id] {
            Node::Mul(_) => ops.mul += c,
            Node::Div(..) => ops.div += c,
            Node::Sqrt(_) => ops.sqrt += c,
            _ => ops.add += c,
        }
    }
    ops
}

/// Ids reachable from `roots` in a node list whose operands precede their
/// users, ascending.
pub(crate) fn reachable(nodes: &[Node], roots: &[NodeId]) -> Vec<NodeId> {
    let mut seen = vec![false; nodes.len()];
    for &r in roots {
        seen[r] = true;
    }
    for id in (0..nodes.len()).rev() {
        if seen[id] {
            nodes[id].operands().for_each(|o| seen[o] = true);
        }
    }
    (0..nodes.len()).filter(|&i| seen[i]).collect()
}

/// Number of uses of each node among the nodes reachable from `roots`,
/// counting each occurrence in `roots` as a use.
pub(crate) fn use_counts(nodes: &[Node], roots: &[NodeId]) -> Vec<usize> {
    let mut uses = vec![0usize; nodes.len()];
    for id in reachable(nodes, roots) {
        nodes[id].operands().for_each(|o| uses[o] += 1);
    }
    for &r in roots {
        uses[r] += 1;
    }
    uses
}

/// The operands of a sum split into the plain ones and those that `negated` says are a
/// negation (given as what they negate): `a + b + (−c)` into `[a, b]` and `[c]`.
pub(crate) fn split_negated(
    ops: Vec<NodeId>,
    negated: impl Fn(NodeId) -> Option<NodeId>,
) -> (Vec<NodeId>, Vec<NodeId>) {
    let (mut pos, mut neg) = (Vec::new(), Vec::new());
    for o in ops {
        match negated(o) {
            Some(a) => neg.push(a),
            None => pos.push(o),
        }
    }
    (pos, neg)
}

/// Rewrite every `Add` that has negated operands into a `Sub` (or a negated
/// sum), so that negations are folded into the adjacent addition:
/// `a + b + (−c) + (−d)` becomes `(a + b) − (c + d)`. A subtraction counts
/// as an addition, so the count never grows, and it drops when `c + d`
/// exists already.
pub(crate) fn fold_neg(nodes: &[Node], roots: &[NodeId]) -> Nodes {
    let mut b = Builder::new();
    let mut map = vec![usize::MAX; nodes.len()];
    for id in reachable(nodes, roots) {
        let n = nodes[id].map_ids(|o| map[o]);
        map[id] = match n {
            Node::Add(ops) => {
                let (pos, neg) = split_negated(ops, |o| match b.node(o) {
                    Node::Neg(a) => Some(*a),
                    _ => None,
                });
                if neg.is_empty() {
                    b.add(pos)
                } else if pos.is_empty() {
                    let s = b.add(neg);
                    b.neg(s)
                } else {
                    let p = b.add(pos);
                    let q = b.add(neg);
                    b.intern(Node::Sub(p, q))
                }
            }
            other => b.intern(other),
        };
    }
    let r: Vec<NodeId> = roots.iter().map(|&r| map[r]).collect();
    b.compact(&r)
}
