//! Structural identifiability of θ and the reduced (base) parameterization.
//!
//! θ's monomials enter the rows only through `p_i = ξ_i θ + ς_i` and
//! `z_i = η_i θ + γ_i`, whose coefficients `ξ_ik`, `η_ik` are polynomials in the
//! known quantities (R, c, K, measured signals). Stack, for each monomial θ_k,
//! the exact rational coefficients of all `ξ_ik` and `η_ik` into one column
//! `C_k`. If some columns are linearly dependent, e.g. `C_d = C_a` for two
//! monomials whose coefficient functions coincide, no image can tell θ_d from
//! θ_a: only `θ_a + θ_d` is seen. This is the same situation as the base
//! inertial parameters of robot dynamics, and it has the same remedy.
//!
//! [`structural`] row-reduces `C` exactly (rational arithmetic, no tolerance):
//! the pivot columns, taken in θ's order, are the *base* monomials, and the
//! non-zero rows of the reduced row echelon form are the matrix `G` with
//! `C = C_base G`. Hence
//!
//! ```text
//! ξ θ = ξ_base (G θ),   η θ = η_base (G θ),   θ_b = G θ,
//! ```
//!
//! so `p` and `z` are linear in `θ_b` with the coefficients of the base columns,
//! exactly, and every generated function can be written in θ_b
//! ([`reduce`]). `G` has the identity in the base columns; a dependent monomial's
//! column of `G` gives its exact relation to the base ones.
//!
//! The analysis treats the known quantities as free variables. Relations that
//! hold only because R is a rotation or a measured signal is a unit vector are
//! not seen here; they show up in the numerical (generic) rank of the stacked
//! `W_j` at a true geometry (`vs inspect --identifiability`). So does the scale
//! of a *homogeneous* feature (ς = γ = 0: `θ` and `sθ` give the same image).
//!
//! ```
//! let a = vs_derive::analyze_str(
//!     "feature two {
//!          param a: point;
//!          param b: point;
//!          let ca = cam(a);
//!          let cb = cam(b);
//!          output y = (proj(ca) * cb.z + proj(cb) * ca.z) / (2 * ca.z * cb.z);
//!      }",
//!     None,
//! ).unwrap();
//! let s = vs_derive::identify::structural(&a.derived).unwrap();
//! // the midpoint sees a and b only through a + b and a_i b_j + a_j b_i
//! assert_eq!((s.dim, s.rank), (15, 9));
//! assert_eq!(a.derived.theta.len(), 9); // the default form is the reduced one
//! //! ```
use crate::derive::Derived;
use crate::poly::{Mono, Poly, Rat};
use std::collections::BTreeMap;

/// The exact structural analysis of θ (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Structural {
    /// dim θ (raw monomials).
    pub dim: usize,
    /// Rank of the coefficient map θ ↦ (ξθ, ηθ) = dim θ_b.
    pub rank: usize,
    /// The base monomials: indices into θ of the pivot columns, increasing.
    pub base: Vec<usize>,
    /// `G` (rank × dim): `θ_b = G θ`; `G[j][base[j]] = 1` and `G[j][base[l]] = 0`
    /// for `l ≠ j`.
    pub g: Vec<Vec<Rat>>,
    /// `ς = γ = 0` for every row: θ and sθ give the same image for any s ≠ 0.
    pub homogeneous: bool,
}

/// A dependent monomial and its exact relation to the base ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Relation {
    /// Index into θ of the dependent monomial d.
    pub dependent: usize,
    /// `C_d = Σ c · C_base[j]` as `(base index into θ, c)`.
    pub combination: Vec<(usize, Rat)>,
}

/// The exact arithmetic overflowed `i128` (the feature's coefficients are too
/// large for the exact analysis).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Overflow;

impl std::fmt::Display for Overflow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "exact identifiability analysis overflowed 128-bit rationals; use the raw parameterization"
        )
    }
}

impl std::error::Error for Overflow {}

fn cmul(a: Rat, b: Rat) -> Result<Rat, Overflow> {
    let n = a.num().checked_mul(b.num()).ok_or(Overflow)?;
    let d = a.den().checked_mul(b.den()).ok_or(Overflow)?;
    Ok(Rat::new(n, d))
}

fn csub(a: Rat, b: Rat) -> Result<Rat, Overflow> {
    let n1 = a.num().checked_mul(b.den()).ok_or(Overflow)?;
    let n2 = b.num().checked_mul(a.den()).ok_or(Overflow)?;
    let d = a.den().checked_mul(b.den()).ok_or(Overflow)?;
    Ok(Rat::new(n1.checked_sub(n2).ok_or(Overflow)?, d))
}

fn cadd(a: Rat, b: Rat) -> Result<Rat, Overflow> {
    csub(a, b.neg())
}

fn cdiv(a: Rat, b: Rat) -> Result<Rat, Overflow> {
    cmul(a, b.recip())
}

/// Key of one coefficient: row i, p (0) or z (1), monomial in the known quantities.
type Key = (usize, u8, Mono);
type Column = BTreeMap<Key, Rat>;

fn column(xi_all: &[Vec<Poly>], eta_all: &[Vec<Poly>], k: usize) -> Column {
    let mut col = Column::new();
    for (i, (xi, eta)) in xi_all.iter().zip(eta_all).enumerate() {
        for (which, poly) in [(0u8, &xi[k]), (1u8, &eta[k])] {
            for (mono, c) in poly.terms() {
                col.insert((i, which, mono.clone()), *c);
            }
        }
    }
    col
}

/// `a − c · b` on sparse columns.
fn axpy(a: &mut Column, c: Rat, b: &Column) -> Result<(), Overflow> {
    for (key, v) in b {
        let cur = a.get(key).copied().unwrap_or(Rat::ZERO);
        let new = csub(cur, cmul(c, *v)?)?;
        if new.is_zero() {
            a.remove(key);
        } else {
            a.insert(key.clone(), new);
        }
    }
    Ok(())
}

/// Exact structural analysis of the raw monomials of a derived feature (see the
/// module docs). For a feature derived in the reduced form this is the analysis
/// that produced it.
///
/// # Errors
/// [`Overflow`] if an exact coefficient leaves `i128` (not seen on the built-ins).
pub fn structural(d: &Derived) -> Result<Structural, Overflow> {
    match &d.reduction {
        Some(r) => Ok(r.structural.clone()),
        None => structural_parts(&d.xi, &d.eta, &d.varsigma, &d.gamma),
    }
}

/// [`structural`] on the coefficient polynomials: `xi[i][k]`, `eta[i][k]` of
/// θ_k in row i, and the θ-free parts `varsigma[i]`, `gamma[i]`.
///
/// # Errors
/// [`Overflow`] if an exact coefficient leaves `i128`.
#[allow(clippy::needless_range_loop)] // column index k is also θ's index
pub fn structural_parts(
    xi: &[Vec<Poly>],
    eta: &[Vec<Poly>],
    varsigma: &[Poly],
    gamma: &[Poly],
) -> Result<Structural, Overflow> {
    let dim = xi.first().map_or(0, Vec::len);
    // Fully reduced basis: vectors v_j with 1 at lead[j] and 0 at every other lead,
    // v_j = Σ_l t[j][l] C_{base[l]}.
    let mut basis: Vec<Column> = Vec::new();
    let mut lead: Vec<Key> = Vec::new();
    let mut t: Vec<Vec<Rat>> = Vec::new();
    let mut base: Vec<usize> = Vec::new();
    // for each dependent column: its coefficients over the base columns so far
    let mut dependent: Vec<Option<Vec<Rat>>> = vec![None; dim];
    for k in 0..dim {
        let mut x = column(xi, eta, k);
        let mut coef = vec![Rat::ZERO; basis.len()];
        for j in 0..basis.len() {
            if let Some(&c) = x.get(&lead[j]) {
                coef[j] = c;
                axpy(&mut x, c, &basis[j])?;
            }
        }
        if x.is_empty() {
            // C_k = Σ_j coef_j v_j = Σ_l (Σ_j coef_j t[j][l]) C_{base[l]}
            let mut comb = vec![Rat::ZERO; basis.len()];
            for (j, &c) in coef.iter().enumerate() {
                if !c.is_zero() {
                    for (l, cl) in comb.iter_mut().enumerate() {
                        *cl = cadd(*cl, cmul(c, t[j][l])?)?;
                    }
                }
            }
            dependent[k] = Some(comb);
            continue;
        }
        // new basis vector: (C_k − Σ coef_j v_j) / pivot
        let (key, piv) = x
            .iter()
            .next()
            .map(|(k, v)| (k.clone(), *v))
            .ok_or(Overflow)?;
        let scale = cdiv(Rat::ONE, piv)?;
        for v in x.values_mut() {
            *v = cmul(*v, scale)?;
        }
        let r = basis.len();
        let mut trow = vec![Rat::ZERO; r + 1];
        trow[r] = scale;
        for j in 0..r {
            for l in 0..r {
                let c = cmul(coef[j], t[j][l])?;
                trow[l] = csub(trow[l], cmul(c, scale)?)?;
            }
        }
        // eliminate the new lead from the existing vectors
        for j in 0..r {
            if let Some(&c) = basis[j].get(&key) {
                axpy(&mut basis[j], c, &x)?;
                let mut tj = t[j].clone();
                tj.push(Rat::ZERO);
                for l in 0..=r {
                    tj[l] = csub(tj[l], cmul(c, trow[l])?)?;
                }
                t[j] = tj;
            } else {
                t[j].push(Rat::ZERO);
            }
        }
        basis.push(x);
        lead.push(key);
        t.push(trow);
        base.push(k);
    }
    let rank = base.len();
    let mut g = vec![vec![Rat::ZERO; dim]; rank];
    for (j, &b) in base.iter().enumerate() {
        g[j][b] = Rat::ONE;
    }
    for (k, dep) in dependent.iter().enumerate() {
        if let Some(comb) = dep {
            for (l, &c) in comb.iter().enumerate() {
                g[l][k] = c;
            }
        }
    }
    let homogeneous = varsigma.iter().all(Poly::is_zero) && gamma.iter().all(Poly::is_zero);
    Ok(Structural {
        dim,
        rank,
        base,
        g,
        homogeneous,
    })
}

impl Structural {
    /// Is every monomial a base monomial (nothing to reduce)?
    pub fn is_full_rank(&self) -> bool {
        self.rank == self.dim
    }

    /// The dependent monomials with their exact relations, in θ's order.
    pub fn relations(&self) -> Vec<Relation> {
        (0..self.dim)
            .filter(|k| !self.base.contains(k))
            .map(|k| Relation {
                dependent: k,
                combination: self
                    .base
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| !self.g[*j][k].is_zero())
                    .map(|(j, &b)| (b, self.g[j][k]))
                    .collect(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn builtin(name: &str) -> crate::Analysis {
        let path = format!("{}/../features/{name}.vs", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(&path).unwrap();
        crate::analyze_str(&src, Some(std::path::Path::new(&path))).unwrap()
    }

    #[test]
    fn print_ranks() {
        for n in [
            "point",
            "line",
            "distance",
            "angle",
            "angle_persp",
            "centroid",
            "area_paper",
            "area_det",
            "points3",
        ] {
            let a = builtin(n);
            let s = structural(&a.derived).unwrap();
            eprintln!("{n}: {} / {} homogeneous {}", s.rank, s.dim, s.homogeneous);
        }
    }
}
