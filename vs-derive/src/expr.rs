//! Hash-consed expression DAG: the form in which simplified code is held
//! between the polynomial core and code generation.
//!
//! Every node is stored once ([`Dag::add`] returns the existing id for a node
//! that is already there), so a subexpression shared by several outputs of a
//! generated function is computed once. Node ids are dense indices in
//! insertion order, and a node's operands always have smaller ids, so the
//! node list is already a valid evaluation order.
//!
//! ```
//! use vs_derive::expr::{Dag, Node};
//! use vs_derive::poly::Rat;
//! let mut d = Dag::new();
//! let x = d.add(Node::Input(0));
//! let y = d.add(Node::Input(1));
//! let s1 = d.add(Node::Add(vec![x, y]));
//! let s2 = d.add(Node::Add(vec![x, y]));
//! assert_eq!(s1, s2); // shared, not duplicated
//! let p = d.add(Node::Mul(vec![s1, s1]));
//! assert_eq!(d.eval(&[p], &|v| [2.0, 3.0][v as usize])[0], 25.0);
//! let _ = Rat::ONE;
//! ```
use crate::poly::{Rat, Var};
use rustc_hash::FxHashMap;

/// Index of a node in a [`Dag`].
pub type NodeId = usize;

/// One operation. Operand lists of `Add`/`Mul` have at least two entries.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// A generator variable (an input of the generated function).
    Input(Var),
    /// An exact constant.
    Const(Rat),
    /// Sum of the operands.
    Add(Vec<NodeId>),
    /// Product of the operands.
    Mul(Vec<NodeId>),
    /// Negation.
    Neg(NodeId),
    /// Difference `a − b`.
    Sub(NodeId, NodeId),
    /// Quotient `a / b` (only in `observe`-style numeric code, never in regressors).
    Div(NodeId, NodeId),
    /// Square root (only in measured-signal code).
    Sqrt(NodeId),
}

impl Node {
    /// The operand ids, in order, left to right (none for an input or a constant).
    pub fn operands(&self) -> impl Iterator<Item = NodeId> + '_ {
        let (many, two, n): (&[NodeId], [NodeId; 2], usize) = match self {
            Node::Input(_) | Node::Const(_) => (&[], [0, 0], 0),
            Node::Add(v) | Node::Mul(v) => (v, [0, 0], 0),
            Node::Neg(a) | Node::Sqrt(a) => (&[], [*a, 0], 1),
            Node::Sub(a, b) | Node::Div(a, b) => (&[], [*a, *b], 2),
        };
        many.iter().copied().chain(two.into_iter().take(n))
    }

    /// The same operation on the operands `f(id)` (operands in order, left to right).
    pub fn map_ids(&self, mut f: impl FnMut(NodeId) -> NodeId) -> Node {
        match self {
            Node::Input(v) => Node::Input(*v),
            Node::Const(c) => Node::Const(*c),
            Node::Add(v) => Node::Add(v.iter().map(|&x| f(x)).collect()),
            Node::Mul(v) => Node::Mul(v.iter().map(|&x| f(x)).collect()),
            Node::Neg(a) => Node::Neg(f(*a)),
            Node::Sqrt(a) => Node::Sqrt(f(*a)),
            Node::Sub(a, b) => {
                let a = f(*a);
                Node::Sub(a, f(*b))
            }
            Node::Div(a, b) => {
                let a = f(*a);
                Node::Div(a, f(*b))
            }
        }
    }
}

/// Counts of floating-point operations, as reported by `vs inspect`.
///
/// An n-ary sum of k operands counts k − 1 additions, a subtraction one
/// addition, an n-ary product k − 1 multiplications (factors ±1 are free).
/// Negations are not counted: they are a sign-bit flip that the compiler folds
/// into the adjacent addition (`a + (−b)` is `a − b`).
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default, Hash)]
pub struct Ops {
    /// Additions and subtractions.
    pub add: usize,
    /// Multiplications.
    pub mul: usize,
    /// Divisions.
    pub div: usize,
    /// Square roots.
    pub sqrt: usize,
}

impl Ops {
    /// Total number of counted operations.
    pub fn total(&self) -> usize {
        self.add + self.mul + self.div + self.sqrt
    }
}

impl std::ops::Add for Ops {
    type Output = Ops;
    fn add(self, o: Ops) -> Ops {
        Ops {
            add: self.add + o.add,
            mul: self.mul + o.mul,
            div: self.div + o.div,
            sqrt: self.sqrt + o.sqrt,
        }
    }
}

/// Ids of the nodes of a node list reachable from `roots`, ascending; the operands may
/// come before or after their users (a working copy being rewritten).
pub(crate) fn reachable_in(nodes: &[Node], roots: &[NodeId]) -> Vec<NodeId> {
    let mut seen = vec![false; nodes.len()];
    let mut stack: Vec<NodeId> = roots.to_vec();
    while let Some(id) = stack.pop() {
        if seen[id] {
            continue;
        }
        seen[id] = true;
        stack.extend(nodes[id].operands());
    }
    (0..nodes.len()).filter(|&i| seen[i]).collect()
}

/// A hash-consed DAG of [`Node`]s.
#[derive(Clone, Debug, Default)]
pub struct Dag {
    nodes: Vec<Node>,
    index: FxHashMap<Node, NodeId>,
}

impl Dag {
    /// An empty DAG.
    pub fn new() -> Dag {
        Dag::default()
    }
    /// Insert a node (or find the identical one) and return its id.
    ///
    /// Single-operand sums and products collapse to their operand.
    pub fn add(&mut self, node: Node) -> NodeId {
        match &node {
            Node::Add(v) | Node::Mul(v) if v.len() == 1 => return v[0],
            _ => {}
        }
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = self.nodes.len();
        self.nodes.push(node.clone());
        self.index.insert(node, id);
        id
    }
    /// The node with id `id`.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id]
    }
    /// All nodes in evaluation order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    /// Is the DAG empty?
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    /// A constant node.
    pub fn constant(&mut self, c: Rat) -> NodeId {
        self.add(Node::Const(c))
    }
    /// An input node.
    pub fn input(&mut self, v: Var) -> NodeId {
        self.add(Node::Input(v))
    }

    /// Ids of the nodes reachable from `roots`, in evaluation order.
    pub fn reachable(&self, roots: &[NodeId]) -> Vec<NodeId> {
        reachable_in(&self.nodes, roots)
    }

    /// The part of the DAG that `roots` need, with inputs replaced: `input(to, v)`
    /// returns the node in `to` that stands for input `v` (or `None` to keep it an
    /// input). Returns the new DAG and the roots' ids in it.
    pub fn substituted(
        &self,
        roots: &[NodeId],
        mut input: impl FnMut(&mut Dag, Var) -> Option<NodeId>,
    ) -> (Dag, Vec<NodeId>) {
        let mut new_id = vec![usize::MAX; self.nodes.len()];
        let mut out = Dag::new();
        for id in self.reachable(roots) {
            new_id[id] = match &self.nodes[id] {
                Node::Input(v) => match input(&mut out, *v) {
                    Some(n) => n,
                    None => out.add(Node::Input(*v)),
                },
                node => {
                    let node = node.map_ids(|o| new_id[o]);
                    out.add(node)
                }
            };
        }
        let roots = roots.iter().map(|r| new_id[*r]).collect();
        (out, roots)
    }

    /// The part of the DAG that `roots` need, as a DAG of its own (nodes in the same
    /// order) and the roots' ids in it.
    pub fn restricted(&self, roots: &[NodeId]) -> (Dag, Vec<NodeId>) {
        self.substituted(roots, |_, _| None)
    }

    /// Operand ids of node `id` ([`Node::operands`]).
    pub fn operands(&self, id: NodeId) -> impl Iterator<Item = NodeId> + '_ {
        self.nodes[id].operands()
    }

    /// Operation count of computing all `roots` once, sharing common nodes.
    pub fn ops(&self, roots: &[NodeId]) -> Ops {
        let mut ops = Ops::default();
        for id in self.reachable(roots) {
            match &self.nodes[id] {
                Node::Input(_) | Node::Const(_) => {}
                Node::Add(v) => ops.add += v.len() - 1,
                Node::Mul(v) => {
                    // multiplication by ±1 is free; by −1 becomes a negation
                    let trivial = v
                        .iter()
                        .filter(|&&o| matches!(&self.nodes[o], Node::Const(c) if c.abs().is_one()))
                        .count();
                    ops.mul += v.len() - 1 - trivial.min(v.len() - 1);
                }
                Node::Neg(_) => {}
                Node::Sub(..) => ops.add += 1,
                Node::Div(..) => ops.div += 1,
                Node::Sqrt(_) => ops.sqrt += 1,
            }
        }
        ops
    }

    /// Evaluate `roots` with `val(v)` the value of input `v`.
    pub fn eval(&self, roots: &[NodeId], val: &dyn Fn(Var) -> f64) -> Vec<f64> {
        let order = self.reachable(roots);
        let mut v = vec![f64::NAN; self.nodes.len()];
        for id in order {
            v[id] = match &self.nodes[id] {
                Node::Input(x) => val(*x),
                Node::Const(c) => c.to_f64(),
                Node::Add(o) => o.iter().map(|&i| v[i]).sum(),
                Node::Mul(o) => o.iter().map(|&i| v[i]).product(),
                Node::Neg(a) => -v[*a],
                Node::Sub(a, b) => v[*a] - v[*b],
                Node::Div(a, b) => v[*a] / v[*b],
                Node::Sqrt(a) => v[*a].sqrt(),
            };
        }
        roots.iter().map(|&r| v[r]).collect()
    }
}
