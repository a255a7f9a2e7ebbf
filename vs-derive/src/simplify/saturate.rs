//! Bounded equality saturation (egg) on small single-use regions of the DAG.
//!
//! A *region* is a node together with the descendants that only it uses
//! (use count 1), stopping at inputs, constants and shared nodes, which become
//! opaque leaves. Regions whose size (in binary operations, negations
//! included) is at most [`EggConfig::max_region`] and that contain a sum
//! with two products sharing a factor (the only pattern on which the rule set
//! below can lower the operation count) are saturated with commutativity,
//! associativity, factoring distributivity and sign rules, under node and
//! iteration limits only, so the result is deterministic. The extracted term
//! replaces the region only if its *marginal* operation count in the rebuilt
//! DAG (what it adds beyond the nodes that exist already) is strictly lower.
//!
//! `a + (−b) → a − b` is not an egg rule here: it is cost-neutral under
//! [`crate::expr::Ops`] and is applied to the whole DAG afterwards by
//! [`super::fold_neg`].
use super::build::{reachable, use_counts, Builder, Nodes};
use super::EggConfig;
use crate::expr::{Node, NodeId};
use crate::poly::Rat;
use egg::{
    define_language, rewrite, CostFunction, Extractor, Id, Language, RecExpr, Rewrite, Runner,
};
use rustc_hash::FxHashMap;
use std::fmt;
use std::str::FromStr;

/// A leaf of a region (input, shared node): `t<k>`, local numbering.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Debug)]
pub(crate) struct Leaf(pub u32);

impl fmt::Display for Leaf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "t{}", self.0)
    }
}

impl FromStr for Leaf {
    type Err = ();
    fn from_str(s: &str) -> Result<Leaf, ()> {
        s.strip_prefix('t')
            .and_then(|d| d.parse().ok())
            .map(Leaf)
            .ok_or(())
    }
}

/// A non-negative rational constant, written `n` or `n/d`.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Debug)]
pub(crate) struct Cst(pub Rat);

impl fmt::Display for Cst {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl FromStr for Cst {
    type Err = ();
    fn from_str(s: &str) -> Result<Cst, ()> {
        let (n, d) = match s.split_once('/') {
            Some((n, d)) => (n, d),
            None => (s, "1"),
        };
        let n: i128 = n.parse().map_err(|_| ())?;
        let d: i128 = d.parse().map_err(|_| ())?;
        if d == 0 {
            return Err(());
        }
        Ok(Cst(Rat::new(n, d)))
    }
}

define_language! {
    /// The term language of the egg pass.
    pub(crate) enum Lang {
        "+" = Add([Id; 2]),
        "*" = Mul([Id; 2]),
        "neg" = Neg(Id),
        Const(Cst),
        Leaf(Leaf),
    }
}

/// The rule set (see the module docs).
fn rules(expand: bool) -> Vec<Rewrite<Lang, ()>> {
    let mut r: Vec<Rewrite<Lang, ()>> = vec![
        rewrite!("comm-add"; "(+ ?a ?b)" => "(+ ?b ?a)"),
        rewrite!("comm-mul"; "(* ?a ?b)" => "(* ?b ?a)"),
        rewrite!("assoc-add"; "(+ ?a (+ ?b ?c))" => "(+ (+ ?a ?b) ?c)"),
        rewrite!("assoc-mul"; "(* ?a (* ?b ?c))" => "(* (* ?a ?b) ?c)"),
        rewrite!("factor"; "(+ (* ?a ?b) (* ?a ?c))" => "(* ?a (+ ?b ?c))"),
        rewrite!("neg-neg"; "(neg (neg ?a))" => "?a"),
        rewrite!("neg-mul-neg"; "(* (neg ?a) (neg ?b))" => "(* ?a ?b)"),
        rewrite!("neg-add"; "(+ (neg ?a) (neg ?b))" => "(neg (+ ?a ?b))"),
        rewrite!("mul-one"; "(* ?a 1)" => "?a"),
        rewrite!("add-zero"; "(+ ?a 0)" => "?a"),
    ];
    r.extend(rewrite!("neg-mul"; "(* ?a (neg ?b))" <=> "(neg (* ?a ?b))"));
    if expand {
        r.push(rewrite!("expand"; "(* ?a (+ ?b ?c))" => "(+ (* ?a ?b) (* ?a ?c))"));
    }
    r
}

/// Cost: (counted operations, term size); negation is free, as in `Ops`.
struct OpCost;

impl CostFunction<Lang> for OpCost {
    type Cost = (usize, usize);
    fn cost<C>(&mut self, enode: &Lang, mut costs: C) -> Self::Cost
    where
        C: FnMut(Id) -> Self::Cost,
    {
        let op = match enode {
            Lang::Add(_) | Lang::Mul(_) => 1,
            _ => 0,
        };
        enode.fold((op, 1), |(a, b), id| {
            let (c, d) = costs(id);
            (a + c, b + d)
        })
    }
}

/// What the egg pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EggStats {
    /// Regions small enough for egg.
    pub regions: usize,
    /// Regions that passed the pre-filter (a sum of products sharing a factor).
    pub candidates: usize,
    /// Saturations actually run (the rest were answered from the cache).
    pub runs: usize,
    /// Regions whose egg result was kept.
    pub improved: usize,
    /// Operations saved (marginal count before minus after, summed).
    pub saved: usize,
}

struct Pass<'a> {
    nodes: &'a [Node],
    cfg: &'a EggConfig,
    rules: Vec<Rewrite<Lang, ()>>,
    /// region shape → best extracted term (`None`: no improvement found)
    cache: FxHashMap<Vec<Lang>, Option<RecExpr<Lang>>>,
    stats: EggStats,
}

/// Binary-operation size of a node inside an egg term.
fn size(n: &Node) -> usize {
    match n {
        Node::Input(_) | Node::Const(_) => 0,
        Node::Add(v) | Node::Mul(v) => v.len() - 1,
        Node::Neg(_) => 1,
        Node::Sub(..) => 2,
        // opaque for egg
        Node::Div(..) | Node::Sqrt(_) => 0,
    }
}

fn is_region_op(n: &Node) -> bool {
    matches!(
        n,
        Node::Add(_) | Node::Mul(_) | Node::Neg(_) | Node::Sub(..)
    )
}

/// Run the bounded egg pass over `dag` (see the module docs).
pub(crate) fn rewrite(nodes: &[Node], roots: &[NodeId], cfg: &EggConfig) -> (Nodes, EggStats) {
    let live = reachable(nodes, roots);
    let uses = use_counts(nodes, roots);
    let mut is_root = vec![false; nodes.len()];
    for &r in roots {
        is_root[r] = true;
    }
    // the unique user of each single-use node
    let mut parent = vec![usize::MAX; nodes.len()];
    for &id in &live {
        nodes[id].operands().for_each(|o| parent[o] = id);
    }
    let inner = |o: NodeId| uses[o] == 1 && !is_root[o] && is_region_op(&nodes[o]);
    // size of the single-use tree below each node (saturating at a bound)
    let cap = cfg.max_region + 1;
    let mut tree = vec![0usize; nodes.len()];
    for &id in &live {
        let n = &nodes[id];
        if !is_region_op(n) {
            continue;
        }
        let mut s = size(n);
        n.operands().for_each(|o| {
            if inner(o) {
                s += tree[o];
            }
        });
        tree[id] = s.min(cap);
    }
    let eligible = |id: NodeId| is_region_op(&nodes[id]) && tree[id] <= cfg.max_region;

    let mut pass = Pass {
        nodes,
        cfg,
        rules: rules(cfg.expand),
        cache: FxHashMap::default(),
        stats: EggStats::default(),
    };
    let mut b = Builder::new();
    let mut map = vec![usize::MAX; nodes.len()];
    for &id in &live {
        let n = &nodes[id];
        if eligible(id) {
            let covered = inner(id) && eligible(parent[id]);
            if covered {
                continue;
            }
            map[id] = pass.region(&mut b, &map, id, &inner);
        } else {
            let m = n.map_ids(|o| map[o]);
            map[id] = rebuild(&mut b, m);
        }
    }
    let r: Vec<NodeId> = roots.iter().map(|&r| map[r]).collect();
    (b.compact(&r), pass.stats)
}

/// Insert a node with already translated operands, canonicalizing it.
fn rebuild(b: &mut Builder, n: Node) -> NodeId {
    match n {
        Node::Input(v) => b.input(v),
        Node::Const(c) => b.constant(c),
        Node::Add(v) => b.add(v),
        Node::Mul(v) => b.mul(v),
        Node::Neg(a) => b.neg(a),
        other => b.intern(other),
    }
}

impl Pass<'_> {
    /// Translate the region rooted at `id` into `b`, through egg if it helps.
    fn region(
        &mut self,
        b: &mut Builder,
        map: &[NodeId],
        id: NodeId,
        inner: &dyn Fn(NodeId) -> bool,
    ) -> NodeId {
        self.stats.regions += 1;
        let start = b.len();
        let orig = self.copy(b, map, id, inner);
        let candidate = self.has_shared_factor(id, inner)
            || (self.cfg.expand && self.has_sum_in_product(id, inner, false));
        if !candidate {
            return orig;
        }
        self.stats.candidates += 1;
        // the region as an egg term, leaves numbered in order of appearance
        let mut leaves: Vec<NodeId> = Vec::new();
        let mut expr = RecExpr::default();
        self.to_egg(id, inner, &mut expr, &mut leaves);
        let key = expr.as_ref().to_vec();
        let best = match self.cache.get(&key) {
            Some(r) => r.clone(),
            None => {
                let r = self.saturate(&expr);
                self.cache.insert(key, r.clone());
                r
            }
        };
        let Some(best) = best else { return orig };
        let before = b.marginal_ops(orig, start);
        b.rollback(start);
        let leaf_ids: Vec<NodeId> = leaves.iter().map(|&l| map[l]).collect();
        let new = from_egg(b, &best, &leaf_ids);
        let after = b.marginal_ops(new, start);
        if after < before {
            self.stats.improved += 1;
            self.stats.saved += before - after;
            new
        } else {
            b.rollback(start);
            self.copy(b, map, id, inner)
        }
    }

    /// Insert the region as it is.
    fn copy(
        &self,
        b: &mut Builder,
        map: &[NodeId],
        id: NodeId,
        inner: &dyn Fn(NodeId) -> bool,
    ) -> NodeId {
        let n = &self.nodes[id];
        let mut local = |o: NodeId| {
            if inner(o) {
                self.copy(b, map, o, inner)
            } else {
                map[o]
            }
        };
        let m = match n {
            Node::Add(v) => Node::Add(v.iter().map(|&o| local(o)).collect()),
            Node::Mul(v) => Node::Mul(v.iter().map(|&o| local(o)).collect()),
            Node::Neg(a) => Node::Neg(local(*a)),
            Node::Sub(x, y) => {
                let x = local(*x);
                let y = local(*y);
                Node::Sub(x, y)
            }
            other => other.map_ids(|o| map[o]),
        };
        rebuild(b, m)
    }

    /// Does a sum in the region have two product terms with a common factor?
    fn has_shared_factor(&self, id: NodeId, inner: &dyn Fn(NodeId) -> bool) -> bool {
        let n = &self.nodes[id];
        let is_sum = matches!(n, Node::Add(_) | Node::Sub(..));
        if is_sum {
            let mut terms = Vec::new();
            self.sum_terms(id, inner, &mut terms);
            let mut seen: Vec<NodeId> = Vec::new();
            for t in terms {
                let mut f = Vec::new();
                self.factors(t, inner, &mut f);
                if f.len() < 2 {
                    continue;
                }
                f.sort_unstable();
                f.dedup();
                if f.iter().any(|x| seen.binary_search(x).is_ok()) {
                    return true;
                }
                seen.extend(f);
                seen.sort_unstable();
            }
        }
        let mut found = false;
        n.operands().for_each(|o| {
            if !found && inner(o) {
                found = self.has_shared_factor(o, inner);
            }
        });
        found
    }

    /// Is there a product with a sum operand below a sum (something that
    /// distributing and re-factoring could restructure)?
    fn has_sum_in_product(
        &self,
        id: NodeId,
        inner: &dyn Fn(NodeId) -> bool,
        below_sum: bool,
    ) -> bool {
        let n = &self.nodes[id];
        let is_sum = matches!(n, Node::Add(_) | Node::Sub(..));
        if below_sum {
            if let Node::Mul(v) = n {
                if v.iter()
                    .any(|&o| inner(o) && matches!(self.nodes[o], Node::Add(_) | Node::Sub(..)))
                {
                    return true;
                }
            }
        }
        let mut found = false;
        n.operands().for_each(|o| {
            if !found && inner(o) {
                found = self.has_sum_in_product(o, inner, below_sum || is_sum);
            }
        });
        found
    }

    fn sum_terms(&self, id: NodeId, inner: &dyn Fn(NodeId) -> bool, out: &mut Vec<NodeId>) {
        match &self.nodes[id] {
            Node::Add(v) => v.iter().for_each(|&o| self.sum_term(o, inner, out)),
            Node::Sub(a, c) => {
                self.sum_term(*a, inner, out);
                self.sum_term(*c, inner, out);
            }
            _ => out.push(id),
        }
    }

    fn sum_term(&self, o: NodeId, inner: &dyn Fn(NodeId) -> bool, out: &mut Vec<NodeId>) {
        if !inner(o) {
            out.push(o);
            return;
        }
        match &self.nodes[o] {
            Node::Neg(a) => self.sum_term(*a, inner, out),
            Node::Add(_) | Node::Sub(..) => self.sum_terms(o, inner, out),
            _ => out.push(o),
        }
    }

    fn factors(&self, id: NodeId, inner: &dyn Fn(NodeId) -> bool, out: &mut Vec<NodeId>) {
        match &self.nodes[id] {
            Node::Mul(v) if inner(id) => {
                for &o in v {
                    if inner(o) {
                        self.factors(o, inner, out);
                    } else {
                        out.push(o);
                    }
                }
            }
            Node::Neg(a) if inner(*a) => self.factors(*a, inner, out),
            _ => out.push(id),
        }
    }

    /// Append the region below `id` to `expr`; returns its egg id.
    fn to_egg(
        &self,
        id: NodeId,
        inner: &dyn Fn(NodeId) -> bool,
        expr: &mut RecExpr<Lang>,
        leaves: &mut Vec<NodeId>,
    ) -> Id {
        let n = &self.nodes[id];
        let child = |o: NodeId, expr: &mut RecExpr<Lang>, leaves: &mut Vec<NodeId>| -> Id {
            if inner(o) {
                return self.to_egg(o, inner, expr, leaves);
            }
            match &self.nodes[o] {
                Node::Const(c) => expr.add(Lang::Const(Cst(*c))),
                _ => {
                    let k = match leaves.iter().position(|&l| l == o) {
                        Some(k) => k,
                        None => {
                            leaves.push(o);
                            leaves.len() - 1
                        }
                    };
                    expr.add(Lang::Leaf(Leaf(k as u32)))
                }
            }
        };
        match n {
            Node::Add(v) | Node::Mul(v) => {
                let is_add = matches!(n, Node::Add(_));
                let mut acc = child(v[0], expr, leaves);
                for &o in &v[1..] {
                    let c = child(o, expr, leaves);
                    acc = expr.add(if is_add {
                        Lang::Add([acc, c])
                    } else {
                        Lang::Mul([acc, c])
                    });
                }
                acc
            }
            Node::Neg(a) => {
                let c = child(*a, expr, leaves);
                expr.add(Lang::Neg(c))
            }
            Node::Sub(a, c) => {
                let x = child(*a, expr, leaves);
                let y = child(*c, expr, leaves);
                let ny = expr.add(Lang::Neg(y));
                expr.add(Lang::Add([x, ny]))
            }
            _ => unreachable!("not a region operation"),
        }
    }

    /// Saturate and extract; `None` unless the tree cost went down.
    fn saturate(&mut self, expr: &RecExpr<Lang>) -> Option<RecExpr<Lang>> {
        self.stats.runs += 1;
        let runner = Runner::default()
            .with_node_limit(self.cfg.node_limit)
            .with_iter_limit(self.cfg.iter_limit)
            // never the limiting factor: only nodes and iterations decide
            .with_time_limit(std::time::Duration::from_secs(1 << 30))
            .with_expr(expr)
            .run(&self.rules);
        let ex = Extractor::new(&runner.egraph, OpCost);
        let (cost, best) = ex.find_best(runner.roots[0]);
        let before = OpCost.cost_rec(expr);
        (cost.0 < before.0).then_some(best)
    }
}

/// Insert an extracted egg term into `b`; nested sums and products are
/// flattened into n-ary nodes.
fn from_egg(b: &mut Builder, e: &RecExpr<Lang>, leaves: &[NodeId]) -> NodeId {
    fn go(b: &mut Builder, e: &RecExpr<Lang>, leaves: &[NodeId], id: Id) -> NodeId {
        match &e[id] {
            Lang::Leaf(Leaf(k)) => leaves[*k as usize],
            Lang::Const(Cst(c)) => b.constant(*c),
            Lang::Neg(a) => {
                let a = go(b, e, leaves, *a);
                b.neg(a)
            }
            Lang::Add(_) | Lang::Mul(_) => {
                let is_add = matches!(&e[id], Lang::Add(_));
                let mut flat = Vec::new();
                let mut stack = vec![id];
                while let Some(x) = stack.pop() {
                    match (&e[x], is_add) {
                        (Lang::Add([p, q]), true) | (Lang::Mul([p, q]), false) => {
                            stack.push(*q);
                            stack.push(*p);
                        }
                        _ => flat.push(go(b, e, leaves, x)),
                    }
                }
                if is_add {
                    b.add(flat)
                } else {
                    b.mul(flat)
                }
            }
        }
    }
    let root = Id::from(e.as_ref().len() - 1);
    go(b, e, leaves, root)
}
