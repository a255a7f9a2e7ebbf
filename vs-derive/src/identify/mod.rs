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
//! [`structural_parts`] row-reduces `C` exactly (rational arithmetic, no tolerance):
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
//! ([`crate::reduce`]). `G` has the identity in the base columns; a dependent monomial's
//! column of `G` gives its exact relation to the base ones.
//!
//! The exact analysis treats the known quantities as free variables. Relations
//! that hold only because R is a rotation or a measured signal comes from a real
//! geometry are found by [`on_rotations`]: numerically, on random valid inputs,
//! with rational coefficients that are then verified at fresh inputs (one in
//! `angle_persp`: the reciprocal product `u1·m2 + m1·u2` of its lines is
//! invisible). [`analyze_parts`] composes both into one `G`; the generated code
//! is then exact on valid inputs, which is all it is ever given. What depends on
//! the true geometry (the scale of a *homogeneous* feature, ς = γ = 0, or
//! factors shared by p and z) no constant `G` can remove; it shows in the rank
//! of the stacked `W_j` (`vs inspect --identifiability`).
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
//! let s = a.derived.structural(&a.model).unwrap();
//! // the midpoint sees a and b only through a + b and a_i b_j + a_j b_i
//! assert_eq!((s.dim, s.rank), (15, 9));
//! assert_eq!(a.derived.theta.len(), 9); // the default form is the reduced one
//! ```
// index loops mirror the linear algebra
#![allow(clippy::needless_range_loop)]

mod exact;
mod numeric;
pub(crate) mod sampler;
#[cfg(test)]
mod tests;

pub use exact::{shared_depth_factors, structural_parts, SharedFactor};
pub use numeric::{on_rotations, OnRotations};
pub use sampler::Sampler;

use crate::poly::{Poly, Rat};
use exact::{cadd, cmul};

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
    /// Rank of the exact polynomial analysis alone (≥ `rank`).
    pub rank_exact: usize,
    /// Monomials (indices into θ) dependent only on valid inputs ([`on_rotations`]).
    pub on_rotations: Vec<usize>,
}

/// A dependent monomial and its relation to the base ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Relation {
    /// Index into θ of the dependent monomial d.
    pub dependent: usize,
    /// `C_d = Σ c · C_base[j]` as `(base index into θ, c)`.
    pub combination: Vec<(usize, Rat)>,
    /// The relation holds on valid inputs only (R a rotation, consistent measured
    /// signals), found numerically and verified ([`on_rotations`]), not exactly.
    pub on_rotations: bool,
}

/// The full analysis: [`structural_parts`], then [`on_rotations`] on the exact
/// base columns, composed (`G = G₂ G₁`).
///
/// # Errors
/// [`Overflow`] if the exact arithmetic overflows.
pub fn analyze_parts(
    model: &crate::model::Model,
    xi: &[Vec<Poly>],
    eta: &[Vec<Poly>],
    varsigma: &[Poly],
    gamma: &[Poly],
) -> Result<Structural, Overflow> {
    let st = structural_parts(xi, eta, varsigma, gamma)?;
    let pick = |rows: &[Vec<Poly>]| -> Vec<Vec<Poly>> {
        rows.iter()
            .map(|r| st.base.iter().map(|&k| r[k].clone()).collect())
            .collect()
    };
    let rot = on_rotations(model, &pick(xi), &pick(eta));
    if rot.base.len() == st.rank {
        return Ok(st);
    }
    // G = G₂ G₁
    let mut g = vec![vec![Rat::ZERO; st.dim]; rot.base.len()];
    for (j, row2) in rot.g.iter().enumerate() {
        for (l, &c2) in row2.iter().enumerate() {
            if c2.is_zero() {
                continue;
            }
            for (k, &c1) in st.g[l].iter().enumerate() {
                if !c1.is_zero() {
                    g[j][k] = cadd(g[j][k], cmul(c2, c1)?)?;
                }
            }
        }
    }
    let on_rot = (0..st.rank)
        .filter(|l| !rot.base.contains(l))
        .map(|l| st.base[l])
        .collect();
    Ok(Structural {
        dim: st.dim,
        rank: rot.base.len(),
        base: rot.base.iter().map(|&l| st.base[l]).collect(),
        g,
        homogeneous: st.homogeneous,
        rank_exact: st.rank,
        on_rotations: on_rot,
    })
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
                on_rotations: self.on_rotations.contains(&k),
            })
            .collect()
    }
}
