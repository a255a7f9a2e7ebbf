//! Sparse multivariate polynomials with exact rational coefficients.
//!
//! This is the representation in which the generator does all of the
//! paper's algebra: expansion of `p_i` and `z_i`, collection of the monomials
//! of λ into θ, and differentiation along the camera twist. Variables are
//! plain indices into a [`crate::symbols::Symbols`] table; a [`Mono`] is a
//! sorted list of `(variable, exponent)` pairs, so equal monomials compare
//! equal and iteration order is deterministic (everything is a `BTreeMap`).
//!
//! ```
//! use vs_derive::poly::{Poly, Rat};
//! let x = Poly::var(0);
//! let y = Poly::var(1);
//! let p = (&x + &y).mul(&(&x - &y)); // x² − y²
//! assert_eq!(p.len(), 2);
//! assert_eq!(p.diff(0), Poly::var(0).scale(Rat::int(2)));
//! ```
use std::cell::Cell;
use std::collections::BTreeMap;
use std::fmt;

/// Largest number of terms a product of two polynomials may have before the
/// generator stops (the bound `len(a) · len(b)`, checked before multiplying;
/// also the largest sum). The built-in features reach at most 1 684
/// (angle_persp; `limits_have_margin_on_the_builtins` in `vs-derive/tests/it/limits.rs`
/// prints them all), so 200 000 leaves a margin of over 100× and stops a
/// runaway expansion within seconds.
pub const MAX_TERMS: usize = 200_000;

/// Why an exact computation could not be completed: recorded by the arithmetic
/// itself (a sticky flag, like an IEEE overflow flag) and turned into a located
/// [`crate::Error`] at the next stage boundary (after each DSL item, after the
/// derivation, after each simplified function).
///
/// Why a flag and not `Result` on every `+` and `·`: the polynomial algebra is
/// used through operator-like methods in hundreds of places (the interpreter's
/// two algebras, the derivation's formulas, the simplifier); a flag keeps those
/// formulas readable while guaranteeing that no stage hands on a wrong result:
/// after a trouble the values are meaningless (zero) and the stage's check
/// reports it before they are used. The flag is per thread, as each generation
/// runs on one thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trouble {
    /// A numerator or denominator left `i128` (|x| ≥ 2¹²⁷).
    Overflow,
    /// A polynomial would have had this many terms (more than [`MAX_TERMS`]).
    TooManyTerms(usize),
}

thread_local! {
    static TROUBLE: Cell<Option<Trouble>> = const { Cell::new(None) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

/// The largest product bound `len(a) · len(b)` (or sum length) computed on this
/// thread since the last call, and reset it: how close a feature comes to
/// [`MAX_TERMS`] (for measuring the limits).
pub fn take_peak_terms() -> usize {
    PEAK.with(|c| c.take())
}

/// Raise this thread's [`take_peak_terms`] to at least `n` (for work done on other
/// threads on this one's behalf).
pub fn note_peak_terms(n: usize) {
    peak(n)
}

fn peak(n: usize) {
    PEAK.with(|c| c.set(c.get().max(n)));
}

fn note(t: Trouble) {
    TROUBLE.with(|c| {
        if c.get().is_none() {
            c.set(Some(t));
        }
    });
}

/// The first [`Trouble`] since the last call, and clear it.
pub fn take_trouble() -> Option<Trouble> {
    TROUBLE.with(|c| c.take())
}

impl Trouble {
    /// What went wrong, for an error message.
    pub fn message(self) -> String {
        match self {
            Trouble::Overflow => {
                "an exact coefficient does not fit in 128-bit rationals (numerator or denominator of 2^127 or more)"
                    .to_string()
            }
            Trouble::TooManyTerms(n) => format!(
                "the expansion grew too large: a polynomial of up to {n} terms (the limit is {MAX_TERMS})"
            ),
        }
    }
    /// What to do about it.
    pub fn help(self) -> &'static str {
        match self {
            Trouble::Overflow => {
                "the generator computes exactly and the coefficients grew too large (large constants, or repeated doubling or squaring); scale them down: a constant factor common to p and z cancels in y = p / z"
            }
            Trouble::TooManyTerms(_) => {
                "lower the degree of p and z in the unknowns (fewer factors per product, e.g. share factors between p and z or cancel them), or split the feature into several features"
            }
        }
    }
}

fn overflow() -> Rat {
    note(Trouble::Overflow);
    Rat::ZERO
}

/// Index of a variable in the generator's symbol table.
pub type Var = u32;

/// An exact rational number `num / den`, `den > 0`, in lowest terms.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Rat {
    num: i128,
    den: i128,
}

fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

#[allow(clippy::should_implement_trait)] // by-value helpers on a Copy type, used as methods
impl Rat {
    /// Zero.
    pub const ZERO: Rat = Rat { num: 0, den: 1 };
    /// One.
    pub const ONE: Rat = Rat { num: 1, den: 1 };

    /// `num / den` in lowest terms. `den` must not be zero. A result that does
    /// not fit (only `2^127 / 1`, from `i128::MIN / -1`) records
    /// [`Trouble::Overflow`].
    pub fn new(num: i128, den: i128) -> Rat {
        assert!(den != 0, "zero denominator");
        let (a, b) = (num.unsigned_abs(), den.unsigned_abs());
        let g = gcd(a, b).max(1);
        let (n, d) = (a / g, b / g);
        let (Ok(n), Ok(d)) = (i128::try_from(n), i128::try_from(d)) else {
            return overflow();
        };
        Rat {
            num: if (num < 0) != (den < 0) { -n } else { n },
            den: d,
        }
    }
    /// An integer.
    pub fn int(n: i128) -> Rat {
        Rat { num: n, den: 1 }
    }
    /// Numerator (sign carried here).
    pub fn num(self) -> i128 {
        self.num
    }
    /// Denominator (always positive).
    pub fn den(self) -> i128 {
        self.den
    }
    /// Is this zero?
    pub fn is_zero(self) -> bool {
        self.num == 0
    }
    /// Is this one?
    pub fn is_one(self) -> bool {
        self.num == 1 && self.den == 1
    }
    /// Value as `f64`.
    pub fn to_f64(self) -> f64 {
        self.num as f64 / self.den as f64
    }
    /// Sum (checked: [`Trouble::Overflow`] instead of a wrong value).
    pub fn add(self, o: Rat) -> Rat {
        if self.den == 1 && o.den == 1 {
            return self.num.checked_add(o.num).map_or_else(overflow, Rat::int);
        }
        let (Some(a), Some(b), Some(d)) = (
            self.num.checked_mul(o.den),
            o.num.checked_mul(self.den),
            self.den.checked_mul(o.den),
        ) else {
            return overflow();
        };
        a.checked_add(b).map_or_else(overflow, |n| Rat::new(n, d))
    }
    /// Product (checked: [`Trouble::Overflow`] instead of a wrong value).
    pub fn mul(self, o: Rat) -> Rat {
        let (Some(n), Some(d)) = (self.num.checked_mul(o.num), self.den.checked_mul(o.den)) else {
            return overflow();
        };
        if d == 1 {
            Rat::int(n)
        } else {
            Rat::new(n, d)
        }
    }
    /// Negation (checked).
    pub fn neg(self) -> Rat {
        match self.num.checked_neg() {
            Some(num) => Rat { num, den: self.den },
            None => overflow(),
        }
    }
    /// Reciprocal (`self` must not be zero).
    pub fn recip(self) -> Rat {
        Rat::new(self.den, self.num)
    }
    /// Absolute value (checked).
    pub fn abs(self) -> Rat {
        match self.num.checked_abs() {
            Some(num) => Rat { num, den: self.den },
            None => overflow(),
        }
    }
}

impl fmt::Display for Rat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

/// A monomial: sorted `(variable, exponent)` pairs, exponents ≥ 1.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug, Default)]
pub struct Mono(pub Vec<(Var, u32)>);

impl Mono {
    /// The monomial 1.
    pub fn one() -> Mono {
        Mono(Vec::new())
    }
    /// A single variable.
    pub fn var(v: Var) -> Mono {
        Mono(vec![(v, 1)])
    }
    /// Total degree.
    pub fn degree(&self) -> u32 {
        self.0.iter().map(|&(_, e)| e).sum()
    }
    /// Exponent of `v`.
    pub fn exp(&self, v: Var) -> u32 {
        self.0
            .iter()
            .find(|&&(w, _)| w == v)
            .map(|&(_, e)| e)
            .unwrap_or(0)
    }
    /// Product of two monomials.
    pub fn mul(&self, o: &Mono) -> Mono {
        let (a, b) = (&self.0, &o.0);
        let mut out = Vec::with_capacity(a.len() + b.len());
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].0.cmp(&b[j].0) {
                std::cmp::Ordering::Less => {
                    out.push(a[i]);
                    i += 1;
                }
                std::cmp::Ordering::Greater => {
                    out.push(b[j]);
                    j += 1;
                }
                std::cmp::Ordering::Equal => {
                    out.push((a[i].0, a[i].1 + b[j].1));
                    i += 1;
                    j += 1;
                }
            }
        }
        out.extend_from_slice(&a[i..]);
        out.extend_from_slice(&b[j..]);
        Mono(out)
    }
    /// Split into the part whose variables satisfy `pred` and the rest.
    pub fn split(&self, pred: impl Fn(Var) -> bool) -> (Mono, Mono) {
        let (a, b): (Vec<_>, Vec<_>) = self.0.iter().partition(|&&(v, _)| pred(v));
        (Mono(a), Mono(b))
    }
    /// Divide by `v^1`; `None` if `v` does not occur.
    pub fn div_var(&self, v: Var) -> Option<Mono> {
        let mut out = self.0.clone();
        let pos = out.iter().position(|&(w, _)| w == v)?;
        if out[pos].1 == 1 {
            out.remove(pos);
        } else {
            out[pos].1 -= 1;
        }
        Some(Mono(out))
    }
    /// Greatest common divisor of two monomials.
    pub fn gcd(&self, o: &Mono) -> Mono {
        Mono(
            self.0
                .iter()
                .filter_map(|&(v, e)| {
                    let f = o.exp(v);
                    (f > 0).then_some((v, e.min(f)))
                })
                .collect(),
        )
    }
    /// Quotient by a divisor monomial (caller guarantees divisibility).
    pub fn div(&self, d: &Mono) -> Mono {
        Mono(
            self.0
                .iter()
                .filter_map(|&(v, e)| {
                    let f = d.exp(v);
                    (e > f).then_some((v, e - f))
                })
                .collect(),
        )
    }
}

/// A sparse polynomial `Σ c_m m` with rational coefficients.
///
/// Stored as its terms sorted by monomial, each monomial once, no zero coefficient
/// (so equal polynomials are equal values, and sums merge in one pass).
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug, Default)]
pub struct Poly {
    terms: Vec<(Mono, Rat)>,
}

impl Poly {
    /// The zero polynomial.
    pub fn zero() -> Poly {
        Poly::default()
    }
    /// A constant.
    pub fn constant(c: Rat) -> Poly {
        Poly::term(Mono::one(), c)
    }
    /// A single variable.
    pub fn var(v: Var) -> Poly {
        Poly::term(Mono::var(v), Rat::ONE)
    }
    /// `c · m`.
    pub fn term(m: Mono, c: Rat) -> Poly {
        if c.is_zero() {
            return Poly::zero();
        }
        Poly {
            terms: vec![(m, c)],
        }
    }
    /// The polynomial of terms in any order, equal monomials added up.
    fn from_terms(mut t: Vec<(Mono, Rat)>) -> Poly {
        t.sort_by(|a, b| a.0.cmp(&b.0));
        let mut out: Vec<(Mono, Rat)> = Vec::with_capacity(t.len());
        for (m, c) in t {
            match out.last_mut() {
                Some(last) if last.0 == m => last.1 = last.1.add(c),
                _ => out.push((m, c)),
            }
        }
        out.retain(|(_, c)| !c.is_zero());
        Poly { terms: out }
    }
    /// The polynomial with each variable `v` renamed `f(v)`; `f` must be one-to-one.
    ///
    /// ```
    /// use vs_derive::poly::Poly;
    /// let (x, y) = (Poly::var(0), Poly::var(1));
    /// let p = &x.mul(&y.pow(2)) - &x; // x·y² − x
    /// let swapped = p.renamed(|v| 1 - v); // y·x² − y
    /// assert_eq!(swapped, &y.mul(&x.pow(2)) - &y);
    /// assert_eq!(swapped.renamed(|v| 1 - v), p);
    /// ```
    pub fn renamed(&self, f: impl Fn(Var) -> Var) -> Poly {
        let terms = self
            .terms
            .iter()
            .map(|(m, c)| {
                let mut vs: Vec<(Var, u32)> = m.0.iter().map(|&(v, e)| (f(v), e)).collect();
                vs.sort_unstable();
                (Mono(vs), *c)
            })
            .collect();
        Poly::from_terms(terms)
    }
    /// Number of terms.
    pub fn len(&self) -> usize {
        self.terms.len()
    }
    /// Is this the zero polynomial?
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }
    /// Same as [`Poly::is_zero`]: no terms.
    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }
    /// The constant value, if the polynomial is constant.
    pub fn as_constant(&self) -> Option<Rat> {
        match self.terms.as_slice() {
            [] => Some(Rat::ZERO),
            [(m, c)] => m.0.is_empty().then_some(*c),
            _ => None,
        }
    }
    /// Terms in canonical (sorted) order.
    pub fn terms(&self) -> impl Iterator<Item = (&Mono, &Rat)> {
        self.terms.iter().map(|(m, c)| (m, c))
    }
    /// Add `c · m` in place.
    pub fn add_term(&mut self, m: Mono, c: Rat) {
        if c.is_zero() {
            return;
        }
        match self.terms.binary_search_by(|(k, _)| k.cmp(&m)) {
            Ok(i) => {
                let n = self.terms[i].1.add(c);
                if n.is_zero() {
                    self.terms.remove(i);
                } else {
                    self.terms[i].1 = n;
                }
            }
            Err(i) => self.terms.insert(i, (m, c)),
        }
    }
    /// Add another polynomial in place.
    pub fn add_assign(&mut self, o: &Poly) {
        if o.terms.is_empty() {
            return;
        }
        let a = std::mem::take(&mut self.terms);
        let mut out = Vec::with_capacity(a.len() + o.terms.len());
        let mut b = o.terms.iter().peekable();
        for (m, c) in a {
            while let Some((m2, c2)) = b.next_if(|(m2, _)| *m2 < m) {
                out.push((m2.clone(), *c2));
            }
            match b.next_if(|(m2, _)| *m2 == m) {
                Some((_, c2)) => {
                    let n = c.add(*c2);
                    if !n.is_zero() {
                        out.push((m, n));
                    }
                }
                None => out.push((m, c)),
            }
        }
        out.extend(b.cloned());
        self.terms = out;
        peak(self.terms.len());
        if self.terms.len() > MAX_TERMS {
            note(Trouble::TooManyTerms(self.terms.len()));
            self.terms.clear();
        }
    }
    /// Product. A product that could exceed [`MAX_TERMS`] terms is not computed:
    /// it records [`Trouble::TooManyTerms`] and is zero.
    pub fn mul(&self, o: &Poly) -> Poly {
        let bound = self.terms.len().saturating_mul(o.terms.len());
        peak(bound);
        if bound > MAX_TERMS {
            note(Trouble::TooManyTerms(bound));
            return Poly::zero();
        }
        let mut t = Vec::with_capacity(bound);
        for (m1, c1) in &self.terms {
            for (m2, c2) in &o.terms {
                t.push((m1.mul(m2), c1.mul(*c2)));
            }
        }
        Poly::from_terms(t)
    }
    /// Multiply by a rational constant.
    pub fn scale(&self, c: Rat) -> Poly {
        if c.is_zero() {
            return Poly::zero();
        }
        let mut p = Poly {
            terms: self
                .terms
                .iter()
                .map(|(m, k)| (m.clone(), k.mul(c)))
                .collect(),
        };
        // (a product is zero only where the exact arithmetic overflowed)
        p.terms.retain(|(_, c)| !c.is_zero());
        p
    }
    /// Negation.
    pub fn neg(&self) -> Poly {
        self.scale(Rat::int(-1))
    }
    /// Integer power.
    pub fn pow(&self, e: u32) -> Poly {
        let mut out = Poly::constant(Rat::ONE);
        for _ in 0..e {
            out = out.mul(self);
        }
        out
    }
    /// Partial derivative with respect to `v`.
    pub fn diff(&self, v: Var) -> Poly {
        let mut t = Vec::new();
        for (m, c) in &self.terms {
            let e = m.exp(v);
            if e > 0 {
                let dm = m.div_var(v).expect("exponent checked");
                t.push((dm, c.mul(Rat::int(e as i128))));
            }
        }
        Poly::from_terms(t)
    }
    /// Variables that occur, sorted.
    pub fn vars(&self) -> Vec<Var> {
        let mut vs: Vec<Var> = self
            .terms
            .iter()
            .flat_map(|(m, _)| m.0.iter().map(|&(v, _)| v))
            .collect();
        vs.sort_unstable();
        vs.dedup();
        vs
    }
    /// Does any term contain a variable satisfying `pred`?
    pub fn depends_on(&self, pred: impl Fn(Var) -> bool) -> bool {
        self.terms
            .iter()
            .any(|(m, _)| m.0.iter().any(|&(v, _)| pred(v)))
    }
    /// Group the terms by the part of their monomial made of variables
    /// satisfying `pred`: `self = Σ_k key_k · coef_k`, returned sorted by key.
    pub fn collect_by(&self, pred: impl Fn(Var) -> bool) -> BTreeMap<Mono, Poly> {
        let mut groups: BTreeMap<Mono, Vec<(Mono, Rat)>> = BTreeMap::new();
        for (m, c) in &self.terms {
            let (key, rest) = m.split(&pred);
            groups.entry(key).or_default().push((rest, *c));
        }
        groups
            .into_iter()
            .map(|(k, t)| (k, Poly::from_terms(t)))
            .filter(|(_, p)| !p.is_zero())
            .collect()
    }
    /// Coefficient of `v¹` in a polynomial that is at most linear in `v`
    /// (terms of higher degree in `v` are a caller bug and are reported as `None`).
    pub fn linear_coeff(&self, v: Var) -> Option<Poly> {
        let mut t = Vec::new();
        for (m, c) in &self.terms {
            match m.exp(v) {
                0 => {}
                1 => t.push((m.div_var(v).expect("checked"), *c)),
                _ => return None,
            }
        }
        Some(Poly::from_terms(t))
    }
    /// Substitute polynomials for some variables (`map(v)` returns `Some(p)` to replace `v`).
    pub fn substitute(&self, map: &dyn Fn(Var) -> Option<Poly>) -> Poly {
        let mut out = Poly::zero();
        for (m, c) in &self.terms {
            let mut acc = Poly::constant(*c);
            let mut keep = Mono::one();
            for &(v, e) in &m.0 {
                match map(v) {
                    Some(p) => acc = acc.mul(&p.pow(e)),
                    None => keep = keep.mul(&Mono(vec![(v, e)])),
                }
            }
            out.add_assign(&acc.mul(&Poly::term(keep, Rat::ONE)));
        }
        out
    }
    /// Evaluate with `val(v)` giving each variable's value.
    pub fn eval(&self, val: &dyn Fn(Var) -> f64) -> f64 {
        self.terms
            .iter()
            .map(|(m, c)| {
                m.0.iter().fold(c.to_f64(), |acc, &(v, e)| {
                    // (powi of 1 is the value itself: skip the call)
                    let x = val(v);
                    acc * if e == 1 { x } else { x.powi(e as i32) }
                })
            })
            .sum()
    }
}

impl std::ops::Add for &Poly {
    type Output = Poly;
    fn add(self, o: &Poly) -> Poly {
        let mut out = self.clone();
        out.add_assign(o);
        out
    }
}

impl std::ops::Sub for &Poly {
    type Output = Poly;
    fn sub(self, o: &Poly) -> Poly {
        let mut out = self.clone();
        out.add_assign(&o.neg());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rational_arithmetic_is_exact() {
        let a = Rat::new(1, 3);
        let b = Rat::new(1, 6);
        assert_eq!(a.add(b), Rat::new(1, 2));
        assert_eq!(a.mul(b), Rat::new(1, 18));
        assert_eq!(Rat::new(2, -4), Rat::new(-1, 2));
    }

    #[test]
    fn expansion_cancels() {
        let x = Poly::var(0);
        let y = Poly::var(1);
        let s = &x + &y;
        let d = &x - &y;
        let p = s.mul(&d);
        let q = &x.pow(2) - &y.pow(2);
        assert_eq!(p, q);
        assert!((&p - &q).is_zero());
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let x = Poly::var(0);
        let y = Poly::var(1);
        let p = &x.pow(3).mul(&y) + &y.pow(2).scale(Rat::new(1, 2));
        let dp = p.diff(0);
        let at = |v: f64| move |i: Var| if i == 0 { v } else { 0.7 };
        let h = 1e-6;
        let fd = (p.eval(&at(1.3 + h)) - p.eval(&at(1.3 - h))) / (2.0 * h);
        assert!((fd - dp.eval(&at(1.3))).abs() < 1e-8);
    }

    #[test]
    fn collect_by_groups_unknowns() {
        // p = 2 a x + b x + 3 y, unknowns x (0), y (1); knowns a (5), b (6)
        let (x, y, a, b) = (Poly::var(0), Poly::var(1), Poly::var(5), Poly::var(6));
        let p = &(&a.mul(&x).scale(Rat::int(2)) + &b.mul(&x)) + &y.scale(Rat::int(3));
        let g = p.collect_by(|v| v < 5);
        assert_eq!(g.len(), 2);
        assert_eq!(g[&Mono::var(0)], &a.scale(Rat::int(2)) + &b);
        assert_eq!(g[&Mono::var(1)], Poly::constant(Rat::int(3)));
    }
}
