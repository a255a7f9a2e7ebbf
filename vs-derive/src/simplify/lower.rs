//! Polynomials to DAG nodes: content and monomial extraction, greedy
//! multivariate Horner, and a per-polynomial choice between strategies by
//! marginal cost.
//!
//! Every polynomial is first *normalized*: `p = ± c · m · q` with `c > 0`
//! rational (the most frequent absolute coefficient, so that as many of
//! `q`'s coefficients as possible are ±1), `m` the monomial GCD of the terms,
//! and `q`'s first term (in monomial order) positive. Only `q` is lowered by a strategy; the node for `q` depends on
//! `q` alone, so `p`, `−p`, `3p` and `x·p` all share it, and `a − b` and
//! `b − a` share their sum through a `Neg`.
//!
//! Greedy Horner on `q`: take the variable that occurs in the most terms
//! (ties: the smallest index), write `q = v · Q + R`, normalize and recurse on
//! `Q` and `R` (the chain of remainders `R` is unrolled into a loop). Powers come out as repeated products (`v^4 = v²·v²`, `v²`
//! shared).
use super::build::Builder;
use super::Strategy;
use crate::expr::NodeId;
use crate::poly::{Mono, Poly, Rat, Var};
use rustc_hash::FxHashMap;

/// Terms of a polynomial: distinct monomials, non-zero coefficients, sorted.
pub(crate) type Terms = Vec<(Mono, Rat)>;

/// `p = (−1)^neg · content · gcd · q`.
struct Normal {
    neg: bool,
    content: Rat,
    gcd: Mono,
    q: Terms,
}

/// Normalize a non-empty, sorted list of terms.
fn normalize(mut t: Terms) -> Normal {
    debug_assert!(!t.is_empty());
    // monomial gcd
    let mut g = t[0].0.clone();
    for (m, _) in &t[1..] {
        if g.0.is_empty() {
            break;
        }
        g.0.retain_mut(|(v, e)| {
            let f = m.exp(*v);
            *e = (*e).min(f);
            f > 0
        });
    }
    // scale: the most frequent absolute coefficient (ties: the smallest), so
    // that as many coefficients of q as possible are ±1; this choice is
    // invariant under scaling p, so p and k·p share q
    let mut abs: Vec<Rat> = t.iter().map(|(_, c)| c.abs()).collect();
    abs.sort_unstable();
    let mut content = abs[0];
    let mut best = 0usize;
    let mut i = 0;
    while i < abs.len() {
        let mut j = i;
        while j < abs.len() && abs[j] == abs[i] {
            j += 1;
        }
        if j - i > best {
            best = j - i;
            content = abs[i];
        }
        i = j;
    }
    let neg = t[0].1.num() < 0;
    let scale = content.recip();
    let trivial_scale = scale.is_one();
    if !g.0.is_empty() {
        for (m, _) in t.iter_mut() {
            // divide by g in place
            m.0.retain_mut(|(v, e)| {
                *e -= g.exp(*v);
                *e > 0
            });
        }
        t.sort_unstable_by(|a, b| a.0.cmp(&b.0));
    }
    if !trivial_scale || neg {
        let s = if neg { scale.neg() } else { scale };
        for (_, c) in t.iter_mut() {
            *c = c.mul(s);
        }
    }
    Normal {
        neg,
        content,
        gcd: g,
        q: t,
    }
}

/// Memo entry: the node for a normalized `q`, valid while that node lives.
#[derive(Clone, Copy)]
struct Memo {
    id: NodeId,
    serial: u64,
}

/// Lowers polynomials into a [`Builder`].
pub(crate) struct Lowerer<'b> {
    pub(crate) b: &'b mut Builder,
    memo: FxHashMap<Terms, Memo>,
}

impl<'b> Lowerer<'b> {
    pub(crate) fn new(b: &'b mut Builder) -> Lowerer<'b> {
        Lowerer {
            b,
            memo: FxHashMap::default(),
        }
    }

    /// `±c · m · core`.
    fn scale_mono(&mut self, neg: bool, c: Rat, m: &Mono, core: NodeId) -> NodeId {
        let mut f = Vec::with_capacity(m.0.len() + 2);
        if !c.is_one() {
            f.push(self.b.constant(c));
        }
        if !m.0.is_empty() {
            f.push(self.monomial(m));
        }
        f.push(core);
        let p = self.b.mul(f);
        self.b.signed(neg, p)
    }

    /// A monomial as a chain of products over its prefixes in variable
    /// order, `((x·y)·z)·w`: the same count as one flat product, and
    /// monomials with a common prefix share it (`x·y·z`, `x·y·w`).
    fn monomial(&mut self, m: &Mono) -> NodeId {
        let mut acc = self.b.pow(m.0[0].0, m.0[0].1);
        for &(v, e) in &m.0[1..] {
            let p = self.b.pow(v, e);
            acc = self.b.mul(vec![acc, p]);
        }
        acc
    }

    /// Lower any list of terms (sorted, possibly empty) with greedy Horner.
    fn terms(&mut self, t: Terms) -> NodeId {
        self.terms_times(t, None)
    }

    /// `v · t` (or just `t`), lowered with greedy Horner.
    fn terms_times(&mut self, t: Terms, v: Option<Var>) -> NodeId {
        if t.is_empty() {
            return self.b.constant(Rat::ZERO);
        }
        let n = normalize(t);
        let core = self.greedy(n.q);
        let g = match v {
            Some(v) => n.gcd.mul(&Mono::var(v)),
            None => n.gcd,
        };
        self.scale_mono(n.neg, n.content, &g, core)
    }

    /// Greedy Horner on a normalized `q` (memoized when small).
    fn greedy(&mut self, q: Terms) -> NodeId {
        if q.len() == 1 {
            // normalized single term: the constant 1
            debug_assert!(q[0].0 .0.is_empty() && q[0].1.is_one());
            return self.b.constant(Rat::ONE);
        }
        if q.len() > MEMO_MAX {
            // big sub-polynomials rarely repeat, and hashing them is costly;
            // when they do repeat, hash-consing still shares the result
            return self.greedy_uncached(q);
        }
        if let Some(m) = self.memo.get(&q) {
            if m.id < self.b.len() && self.b.serial(m.id) == m.serial {
                return m.id;
            }
        }
        let id = self.greedy_uncached(q.clone());
        let serial = self.b.serial(id);
        self.memo.insert(q, Memo { id, serial });
        id
    }

    /// `q = v₀·Q₀ + (v₁·Q₁ + (… + S))`: each `vₖ` the variable in most of
    /// the remaining terms, each `Qₖ` lowered recursively, `S` (no variable
    /// left in two terms) a sum of products. This is the recursion
    /// `q = v·Q + R` with the chain of remainders `R` unrolled, and the
    /// variable counts updated as terms leave instead of recounted.
    fn greedy_uncached(&mut self, q: Terms) -> NodeId {
        let mut counts = Counts::new(&q);
        let mut rest = q;
        let mut parts: Vec<NodeId> = Vec::new();
        while !rest.is_empty() {
            let (v, c) = counts.max();
            if c <= 1 {
                parts.push(self.sop_terms(rest));
                break;
            }
            let mut qv = Vec::with_capacity(c);
            let mut r = Vec::with_capacity(rest.len() - c);
            for (mut m, k) in rest {
                match m.0.binary_search_by_key(&v, |&(w, _)| w) {
                    Ok(pos) => {
                        counts.remove(&m);
                        // divide by v in place
                        if m.0[pos].1 == 1 {
                            m.0.remove(pos);
                        } else {
                            m.0[pos].1 -= 1;
                        }
                        qv.push((m, k));
                    }
                    Err(_) => r.push((m, k)),
                }
            }
            qv.sort_unstable_by(|a, b| a.0.cmp(&b.0));
            parts.push(self.terms_times(qv, Some(v)));
            rest = r;
        }
        let mut acc = parts.pop().expect("q has terms");
        while let Some(p) = parts.pop() {
            acc = self.b.add(vec![p, acc]);
        }
        acc
    }

    /// A list of terms (non-empty) as a normalized sum of products.
    fn sop_terms(&mut self, t: Terms) -> NodeId {
        let n = normalize(t);
        let core = if n.q.len() == 1 {
            self.b.constant(Rat::ONE)
        } else {
            self.sum_of_products(&n.q)
        };
        self.scale_mono(n.neg, n.content, &n.gcd, core)
    }

    /// Plain sum of products (each monomial a flat product of powers).
    fn sum_of_products(&mut self, q: &Terms) -> NodeId {
        let one = self.b.constant(Rat::ONE);
        let ops: Vec<NodeId> = q
            .iter()
            .map(|(m, c)| self.scale_mono(c.num() < 0, c.abs(), m, one))
            .collect();
        self.b.add(ops)
    }

    /// Collect by a block of variables that are linear and never multiply
    /// each other (as θ is in `p = ξ θ + ς`): `q = Σ_s s · C_s + R`, each
    /// `C_s` and `R` by greedy Horner. `None` if no such block of two or more
    /// variables covers at least half of the terms.
    fn linear_block(&mut self, q: &Terms) -> Option<NodeId> {
        let block = linear_block(q)?;
        let mut groups: Vec<Terms> = vec![Vec::new(); block.len()];
        let mut rest = Vec::new();
        'terms: for (m, c) in q {
            for &(v, _) in &m.0 {
                if let Ok(k) = block.binary_search(&v) {
                    groups[k].push((m.div_var(v).expect("occurs"), *c));
                    continue 'terms;
                }
            }
            rest.push((m.clone(), *c));
        }
        let mut ops = Vec::with_capacity(block.len() + 1);
        for (k, mut g) in groups.into_iter().enumerate() {
            if g.is_empty() {
                continue;
            }
            g.sort_unstable_by(|a, b| a.0.cmp(&b.0));
            ops.push(self.terms_times(g, Some(block[k])));
        }
        if !rest.is_empty() {
            ops.push(self.terms(rest));
        }
        Some(self.b.add(ops))
    }

    /// Lower `p` and return its node.
    pub(crate) fn lower(&mut self, p: &Poly, strategy: Strategy) -> NodeId {
        let t: Terms = p.terms().map(|(m, c)| (m.clone(), *c)).collect();
        if t.is_empty() {
            return self.b.constant(Rat::ZERO);
        }
        if strategy == Strategy::SumOfProducts {
            // the baseline: terms as they are, nothing factored out
            return self.sum_of_products(&t);
        }
        let n = normalize(t);
        let core = self.core(n.q, strategy);
        self.scale_mono(n.neg, n.content, &n.gcd, core)
    }

    fn core(&mut self, q: Terms, strategy: Strategy) -> NodeId {
        match strategy {
            Strategy::Greedy => return self.greedy(q),
            Strategy::SumOfProducts | Strategy::Best => {}
        }
        if q.len() <= 2 {
            return self.greedy(q);
        }
        // Greedy first (the usual winner, kept without a rebuild), then the
        // alternatives. Ties go to greedy, then to the earlier alternative.
        let start = self.b.len();
        let g = self.greedy(q.clone());
        let gc = self.b.marginal_ops(g, start);
        if gc <= ALT_MARGIN {
            // an alternative must save more than ALT_MARGIN of greedy's gc operations
            return g;
        }
        let end = self.b.len();
        let mut best: Option<(usize, u8)> = None;
        for alt in [1u8, 2] {
            let bound = best.map_or(gc, |(c, _)| c);
            // (a sum of products beats Horner only on small polynomials
            // whose monomials exist already; it needs `len − 1` additions)
            if alt == 2 && (q.len() > bound || q.len() > SOP_TRIAL_MAX) {
                continue;
            }
            let here = self.b.len();
            let r = self.alternative(alt, &q);
            if let Some(r) = r {
                // marginal cost from `start`, counting greedy's nodes only
                // where this alternative uses them
                let c = self.b.marginal_ops(r, start);
                if c + ALT_MARGIN < bound {
                    best = Some((c, alt));
                }
            }
            self.b.rollback(here);
        }
        debug_assert_eq!(self.b.len(), end);
        match best {
            None => g,
            Some((_, alt)) => {
                self.b.rollback(start);
                self.alternative(alt, &q).expect("found before")
            }
        }
    }

    /// Alternative lowerings of a normalized `q`: 1 linear block, 2 sum of
    /// products.
    fn alternative(&mut self, alt: u8, q: &Terms) -> Option<NodeId> {
        match alt {
            1 => self.linear_block(q),
            _ => Some(self.sum_of_products(q)),
        }
    }
}

/// An alternative replaces greedy Horner only if it saves more than this
/// many operations: the choice is made per output, and a small local gain
/// often costs more later, when other outputs find fewer of greedy's nodes
/// to share (measured on the built-in features: margin 0 → 16447 ops in
/// total, 1 → 16444, 2 → 16396, 4 → 16380, 8 → 16462).
const ALT_MARGIN: usize = 4;

/// Sums of products are tried only on polynomials up to this many terms.
const SOP_TRIAL_MAX: usize = 64;

/// Sub-polynomials up to this many terms are memoized.
const MEMO_MAX: usize = 64;

/// Number of terms each variable occurs in.
struct Counts {
    vars: Vec<Var>,
    counts: Vec<usize>,
}

impl Counts {
    fn new(q: &Terms) -> Counts {
        let mut all: Vec<Var> = q
            .iter()
            .flat_map(|(m, _)| m.0.iter().map(|&(v, _)| v))
            .collect();
        all.sort_unstable();
        let mut vars = Vec::new();
        let mut counts = Vec::new();
        for v in all {
            if vars.last() == Some(&v) {
                *counts.last_mut().expect("same length") += 1;
            } else {
                vars.push(v);
                counts.push(1);
            }
        }
        Counts { vars, counts }
    }
    /// A term left: decrement its variables.
    fn remove(&mut self, m: &Mono) {
        for &(v, _) in &m.0 {
            let k = self.vars.binary_search(&v).expect("counted");
            self.counts[k] -= 1;
        }
    }
    /// The variable in the most terms (ties: smallest index) and its count.
    fn max(&self) -> (Var, usize) {
        let mut best = (Var::MAX, 0usize);
        for (k, &c) in self.counts.iter().enumerate() {
            if c > best.1 {
                best = (self.vars[k], c);
            }
        }
        best
    }
}

/// A set of variables, each of exponent 1 wherever it occurs, no two in one
/// term, chosen greedily by number of terms (ties: smallest index). Sorted.
fn linear_block(q: &Terms) -> Option<Vec<Var>> {
    // (var, exponent, term index), grouped by variable
    let mut occ: Vec<(Var, u32, usize)> = q
        .iter()
        .enumerate()
        .flat_map(|(k, (m, _))| m.0.iter().map(move |&(v, e)| (v, e, k)))
        .collect();
    occ.sort_unstable();
    // (count, var, range in occ) of the variables linear everywhere
    let mut cands: Vec<(usize, Var, usize, usize)> = Vec::new();
    let mut i = 0;
    while i < occ.len() {
        let v = occ[i].0;
        let mut j = i;
        let mut linear = true;
        while j < occ.len() && occ[j].0 == v {
            linear &= occ[j].1 == 1;
            j += 1;
        }
        if linear {
            cands.push((j - i, v, i, j));
        }
        i = j;
    }
    cands.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut covered = vec![false; q.len()];
    let mut block = Vec::new();
    let mut total = 0usize;
    for (n, v, lo, hi) in cands {
        if occ[lo..hi].iter().all(|&(_, _, k)| !covered[k]) {
            for &(_, _, k) in &occ[lo..hi] {
                covered[k] = true;
            }
            total += n;
            block.push(v);
        }
    }
    // worth a try only if the block structures most of q (θ-linear
    // polynomials: all terms but the θ-free part)
    if block.len() < 2 || total < 2 || 2 * total < q.len() {
        return None;
    }
    block.sort_unstable();
    Some(block)
}
