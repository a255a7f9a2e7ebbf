//! The reduced (base) parameterization: θ_b = G θ_raw from the identifiability
//! analysis of [`crate::identify`], applied to the coefficient rows.
//!
//! This sits between [`crate::identify`] (which knows nothing of the derivation)
//! and [`crate::derive`] (which calls [`reduce`] once, before the twist
//! derivatives): `identify` → `reduce` → `derive`, no cycle.
use crate::identify::{Overflow, Structural};
use crate::model::Model;
use crate::poly::{Mono, Poly, Rat};

/// Which parameter vector the generated code uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Parameterization {
    /// θ = the distinct λ-monomials of p and z (the paper's choice).
    Raw,
    /// θ_b = G θ_raw, the base parameters of [`crate::identify`]: the raw form
    /// when every monomial is structurally identifiable, fewer entries otherwise.
    #[default]
    Reduced,
}

/// How the reduced θ_b relates to the raw monomials.
#[derive(Clone, Debug, PartialEq)]
pub struct Reduction {
    /// The raw monomials, in θ's canonical order.
    pub raw_theta: Vec<Mono>,
    /// The exact analysis: `G`, the base monomials, the relations.
    pub structural: Structural,
}

/// The coefficient rows in the chosen parameterization.
#[derive(Clone, Debug)]
pub struct Reduced {
    /// θ's monomials (raw) or the base monomials (reduced).
    pub theta: Vec<Mono>,
    /// `ξ[i][k]`: coefficient of θ_k in p_i.
    pub xi: Vec<Vec<Poly>>,
    /// `η[i][k]`: coefficient of θ_k in z_i.
    pub eta: Vec<Vec<Poly>>,
    /// θ as polynomials in λ.
    pub theta_of: Vec<Poly>,
    /// The reduction applied, if any (None when raw or already full rank).
    pub reduction: Option<Reduction>,
}

/// Express the raw coefficient rows (`xi`, `eta` over the raw monomials `theta`,
/// θ-free parts `varsigma`, `gamma`) in the parameterization `param`: the pivot
/// columns are kept and `θ_b = G θ`.
///
/// # Errors
/// [`Overflow`] if the exact analysis overflows (never for [`Parameterization::Raw`]).
pub fn reduce(
    model: &Model,
    param: Parameterization,
    theta: Vec<Mono>,
    xi: Vec<Vec<Poly>>,
    eta: Vec<Vec<Poly>>,
    varsigma: &[Poly],
    gamma: &[Poly],
) -> Result<Reduced, Overflow> {
    let raw_of = |t: &Mono| Poly::term(t.clone(), Rat::ONE);
    let st = match param {
        Parameterization::Raw => None,
        Parameterization::Reduced => Some(crate::identify::analyze_parts(
            model, &xi, &eta, varsigma, gamma,
        )?),
    };
    Ok(match st {
        Some(st) if !st.is_full_rank() => {
            let pick = |rows: &[Vec<Poly>]| -> Vec<Vec<Poly>> {
                rows.iter()
                    .map(|r| st.base.iter().map(|&k| r[k].clone()).collect())
                    .collect()
            };
            let theta_of =
                st.g.iter()
                    .map(|row| {
                        let mut p = Poly::zero();
                        for (k, c) in row.iter().enumerate() {
                            if !c.is_zero() {
                                p.add_assign(&raw_of(&theta[k]).scale(*c));
                            }
                        }
                        p
                    })
                    .collect();
            let base = st.base.iter().map(|&k| theta[k].clone()).collect();
            let (xi_b, eta_b) = (pick(&xi), pick(&eta));
            Reduced {
                theta: base,
                xi: xi_b,
                eta: eta_b,
                theta_of,
                reduction: Some(Reduction {
                    raw_theta: theta,
                    structural: st,
                }),
            }
        }
        _ => Reduced {
            theta_of: theta.iter().map(raw_of).collect(),
            theta,
            xi,
            eta,
            reduction: None,
        },
    })
}
