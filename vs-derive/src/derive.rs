//! The paper's algebra on the expanded polynomials (§III, §IV.B–C, DESIGN §2–3).
//!
//! From the rows `y_i = p_i / z_i` of a [`Model`]:
//! - θ: the distinct monomials of λ of degree ≥ 1 in all `p_i`, `z_i`, in
//!   **graded lexicographic order**: by total degree, then by the exponent
//!   vector over λ (parameters in declaration order, components in order)
//!   compared lexicographically, larger exponent first. So for a point `x`:
//!   `x.x, x.y, x.z`; degree two starts `x1.x^2, x1.x*x1.y, ...`.
//! - `p_i = ξ_i θ + ς_i`, `z_i = η_i θ + γ_i` (eq. 18–19).
//! - Derivatives along the camera twist by the motion rules `Ṙ = R[ω]×`,
//!   `ċ = v + c × ω` (DESIGN §1); measured signals, K and y are constant.
//! - `A_c[i,:] = ∂p_i/∂ξ − y_i ∂z_i/∂ξ` (m × 6, affine in θ), `∂ẑ_i/∂ξ`,
//!   `Y_c` (6 × dim θ, eq. 16), `W`, `ζ` (eq. 20–21).
use crate::identify::{Overflow, Structural};
use crate::model::Model;
use crate::poly::{Mono, Poly, Rat, Var};
use crate::reduce::{Parameterization, Reduced, Reduction};
use crate::symbols::{Sym, Symbols};

/// Everything derived symbolically for one feature.
#[derive(Clone, Debug)]
pub struct Derived {
    /// θ's monomials, as monomials in the λ variables; in the reduced form the base
    /// (pivot) monomial of each entry θ_b,j (its full combination is `theta_of[j]`).
    pub theta: Vec<Mono>,
    /// `ξ[i][k]`: coefficient of θ_k in p_i.
    pub xi: Vec<Vec<Poly>>,
    /// `ς[i]`: θ-free part of p_i.
    pub varsigma: Vec<Poly>,
    /// `η[i][k]`: coefficient of θ_k in z_i.
    pub eta: Vec<Vec<Poly>>,
    /// `γ[i]`: θ-free part of z_i.
    pub gamma: Vec<Poly>,
    /// `ẑ_i = η_i θ + γ_i`, over θ variables.
    pub z_hat: Vec<Poly>,
    /// `A_c[i][j]`, over θ and y variables.
    pub a_c: Vec<Vec<Poly>>,
    /// `∂ẑ_i/∂ξ_j`, over θ variables.
    pub dz: Vec<Vec<Poly>>,
    /// `Y_c[j][k]`, over y, Δy and b variables.
    pub y_c: Vec<Vec<Poly>>,
    /// `Y_c[j][k]` as eq. 16 writes it, `Σ_i w2_i ∂η_ik/∂ξ_j − w1_i ∂ξ_ik/∂ξ_j`, over
    /// the row weights ([`weight_var`]) instead of y, Δy and b: the same values, with
    /// each row's `b_i Δy_i` factors computed once instead of expanded into every term.
    pub y_c_weighted: Vec<Vec<Poly>>,
    /// `W[i][k] = y_i η_ik − ξ_ik`.
    pub w: Vec<Vec<Poly>>,
    /// `ζ_i = y_i γ_i − ς_i`.
    pub zeta: Vec<Poly>,
    /// θ as polynomials in λ (the monomial map; `G` times the raw monomials in the
    /// reduced form).
    pub theta_of: Vec<Poly>,
    /// The structural reduction applied to the raw monomials, if any: then θ is
    /// `θ_b = G θ_raw` and [`Derived::theta`] holds the base monomials.
    pub reduction: Option<Reduction>,
    /// `ς = γ = 0` for every row: θ and sθ give the same image for any s ≠ 0.
    pub homogeneous: bool,
}

impl Derived {
    /// The outputs of `w_zeta`: W's rows (`m × dim θ`, row by row), then ζ.
    pub(crate) fn w_zeta_polys(&self) -> Vec<Poly> {
        let mut wz = self.w.concat();
        wz.extend(self.zeta.iter().cloned());
        wz
    }

    /// dim θ of the raw monomials (equal to `theta.len()` when not reduced).
    pub fn raw_dim(&self) -> usize {
        self.reduction
            .as_ref()
            .map_or(self.theta.len(), |r| r.raw_theta.len())
    }
    /// The raw monomials.
    pub fn raw_theta(&self) -> &[Mono] {
        self.reduction
            .as_ref()
            .map_or(&self.theta[..], |r| &r.raw_theta[..])
    }
    /// The identifiability analysis of the raw monomials: for a reduced feature
    /// the analysis that reduced it, otherwise computed now
    /// ([`crate::identify::analyze_parts`]).
    ///
    /// # Errors
    /// [`Overflow`] if the exact arithmetic overflows.
    pub fn structural(&self, model: &Model) -> Result<Structural, Overflow> {
        match &self.reduction {
            Some(r) => Ok(r.structural.clone()),
            None => crate::identify::analyze_parts(
                model,
                &self.xi,
                &self.eta,
                &self.varsigma,
                &self.gamma,
            ),
        }
    }
    /// `G` (dim θ × raw dim) as exact rationals: the identity when not reduced.
    pub fn g(&self) -> Vec<Vec<Rat>> {
        match &self.reduction {
            Some(r) => r.structural.g.clone(),
            None => {
                let n = self.theta.len();
                (0..n)
                    .map(|j| {
                        (0..n)
                            .map(|k| if j == k { Rat::ONE } else { Rat::ZERO })
                            .collect()
                    })
                    .collect()
            }
        }
    }
}

/// Readable names of θ's entries: the monomial, or for a reduced entry the
/// combination of raw monomials it stands for, e.g. `x1.x*x2.y + x1.y*x2.x`.
pub fn theta_names(model: &Model, d: &Derived) -> Vec<String> {
    let names = lambda_names(model);
    let raw: Vec<String> = d
        .raw_theta()
        .iter()
        .map(|m| monomial_name_in(&names, m))
        .collect();
    d.g()
        .iter()
        .map(|row| combination_text(row.iter().zip(&raw).map(|(&c, n)| (n.as_str(), c))))
        .collect()
}

/// `a + 2*b - 1/3*c` from `(term, coefficient)` pairs (zero coefficients skipped,
/// unit magnitudes not written); `0` when there is no term.
pub fn combination_text<S: AsRef<str>>(terms: impl IntoIterator<Item = (S, Rat)>) -> String {
    let mut s = String::new();
    for (name, c) in terms {
        if c.is_zero() {
            continue;
        }
        let neg = c.num() < 0;
        if s.is_empty() {
            if neg {
                s.push('-');
            }
        } else {
            s.push_str(if neg { " - " } else { " + " });
        }
        if !c.abs().is_one() {
            s.push_str(&format!("{}*", c.abs()));
        }
        s.push_str(name.as_ref());
    }
    if s.is_empty() {
        s.push('0');
    }
    s
}

/// Time derivative of a polynomial in the known quantities, split by twist
/// component: returns `∂P/∂ξ_j` for j = 0..6 (linear v first, then ω).
pub fn twist_partials(syms: &Symbols, p: &Poly) -> [Poly; 6] {
    let mut out: [Poly; 6] = Default::default();
    for v in p.vars() {
        let dp = match syms.sym(v) {
            Sym::R(..) | Sym::C(_) => p.diff(v),
            _ => continue,
        };
        for (j, o) in out.iter_mut().enumerate() {
            let rate = rate_of(syms, syms.sym(v), j);
            if !rate.is_zero() {
                o.add_assign(&dp.mul(&rate));
            }
        }
    }
    out
}

/// Coefficient of twist component `j` in the time derivative of a known quantity.
pub(crate) fn rate_of(syms: &Symbols, s: Sym, j: usize) -> Poly {
    let r = |i: usize, k: usize| Poly::var(syms.var(Sym::R(i, k)));
    let c = |i: usize| Poly::var(syms.var(Sym::C(i)));
    match s {
        // Ṙ = R [ω]×, [ω]× = Σ_k ω_k [e_k]×; ([e_k]×)_{ml} = ε_{m k l}... written out:
        Sym::R(i, l) if j >= 3 => {
            let k = j - 3;
            // (R [e_k]×)_{il} = Σ_m R_im ([e_k]×)_{ml}, ([e_k]×)_{ml} = −ε_{kml}
            let mut acc = Poly::zero();
            for m in 0..3 {
                let e = -levi(k, m, l);
                if e != 0 {
                    acc.add_assign(&r(i, m).scale(Rat::int(e)));
                }
            }
            acc
        }
        // ċ = v + c × ω: (c × e_k)_i = ε_{i a k} c_a
        Sym::C(i) => {
            if j < 3 {
                if i == j {
                    Poly::constant(Rat::ONE)
                } else {
                    Poly::zero()
                }
            } else {
                let k = j - 3;
                let mut acc = Poly::zero();
                for a in 0..3 {
                    let e = levi(i, a, k);
                    if e != 0 {
                        acc.add_assign(&c(a).scale(Rat::int(e)));
                    }
                }
                acc
            }
        }
        _ => Poly::zero(),
    }
}

/// Levi-Civita symbol ε_ijk.
fn levi(i: usize, j: usize, k: usize) -> i128 {
    match (i, j, k) {
        (0, 1, 2) | (1, 2, 0) | (2, 0, 1) => 1,
        (0, 2, 1) | (2, 1, 0) | (1, 0, 2) => -1,
        _ => 0,
    }
}

/// Compare two λ-monomials in θ's canonical order (see the module docs).
fn theta_order(nl: usize, a: &Mono, b: &Mono) -> std::cmp::Ordering {
    a.degree().cmp(&b.degree()).then_with(|| {
        for v in 0..nl as u32 {
            let (ea, eb) = (a.exp(v), b.exp(v));
            if ea != eb {
                return eb.cmp(&ea);
            }
        }
        std::cmp::Ordering::Equal
    })
}

/// Run the whole derivation in the raw parameterization.
///
/// # Errors
/// [`DeriveError::TooManyMonomials`] past [`MAX_THETA`] (the raw form does no
/// exact reduction, so never [`DeriveError::Overflow`]).
pub fn derive(model: &Model) -> Result<Derived, DeriveError> {
    derive_with(model, Parameterization::Raw)
}

/// Largest number of raw monomials (dim θ before reduction) the generator
/// accepts: the built-in features have at most 159 (area_paper), and the
/// regressor Y_c alone has 6 · dim θ entries.
pub const MAX_THETA: usize = 1000;

/// Why the derivation stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeriveError {
    /// The exact reduction overflowed `i128` (use the raw parameterization).
    Overflow(Overflow),
    /// p and z have this many distinct λ-monomials (more than [`MAX_THETA`]).
    TooManyMonomials(usize),
}

impl From<Overflow> for DeriveError {
    fn from(o: Overflow) -> DeriveError {
        DeriveError::Overflow(o)
    }
}

impl std::fmt::Display for DeriveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeriveError::Overflow(o) => o.fmt(f),
            DeriveError::TooManyMonomials(n) => write!(
                f,
                "p and z have {n} distinct monomials of the unknowns, so dim θ = {n} (the limit is {MAX_THETA})"
            ),
        }
    }
}

impl std::error::Error for DeriveError {}

/// Run the whole derivation in the chosen parameterization.
///
/// # Errors
/// [`DeriveError::Overflow`] if the exact reduction overflows (the raw form
/// never does), [`DeriveError::TooManyMonomials`] past [`MAX_THETA`].
#[allow(clippy::needless_range_loop)] // index algebra reads like the paper's formulas
pub fn derive_with(model: &Model, param: Parameterization) -> Result<Derived, DeriveError> {
    let syms = model.syms;
    let m = model.rows.len();
    let is_l = |v| syms.is_lambda(v);
    let p_groups: Vec<_> = model.rows.iter().map(|r| r.p.collect_by(is_l)).collect();
    let z_groups: Vec<_> = model.rows.iter().map(|r| r.z.collect_by(is_l)).collect();
    let mut theta: Vec<Mono> = p_groups
        .iter()
        .chain(&z_groups)
        .flat_map(|g| g.keys().filter(|k| k.degree() > 0).cloned())
        .collect();
    theta.sort_by(|a, b| theta_order(syms.nl, a, b));
    theta.dedup();
    let rawdim = theta.len();
    if rawdim > MAX_THETA {
        return Err(DeriveError::TooManyMonomials(rawdim));
    }
    let coef = |g: &std::collections::BTreeMap<Mono, Poly>, k: &Mono| {
        g.get(k).cloned().unwrap_or_default()
    };
    let xi: Vec<Vec<Poly>> = p_groups
        .iter()
        .map(|g| theta.iter().map(|t| coef(g, t)).collect())
        .collect();
    debug_assert!(xi.iter().all(|r| r.len() == rawdim));
    let eta: Vec<Vec<Poly>> = z_groups
        .iter()
        .map(|g| theta.iter().map(|t| coef(g, t)).collect())
        .collect();
    let varsigma: Vec<Poly> = p_groups.iter().map(|g| coef(g, &Mono::one())).collect();
    let gamma: Vec<Poly> = z_groups.iter().map(|g| coef(g, &Mono::one())).collect();
    let homogeneous = varsigma.iter().all(Poly::is_zero) && gamma.iter().all(Poly::is_zero);

    // the base parameters: keep the pivot columns, θ_b = G θ (reduce.rs)
    let Reduced {
        theta,
        xi,
        eta,
        theta_of,
        reduction,
    } = crate::reduce::reduce(model, param, theta, xi, eta, &varsigma, &gamma)?;
    let pdim = theta.len();

    let th = |k: usize| Poly::var(syms.var(Sym::Theta(k)));
    let y = |i: usize| Poly::var(syms.var(Sym::Y(i)));
    let affine = |c: &[Poly], c0: &Poly| {
        let mut acc = c0.clone();
        for (k, ck) in c.iter().enumerate() {
            if !ck.is_zero() {
                acc.add_assign(&ck.mul(&th(k)));
            }
        }
        acc
    };

    // twist partials of every coefficient
    let dxi: Vec<Vec<[Poly; 6]>> = xi
        .iter()
        .map(|r| r.iter().map(|p| twist_partials(&syms, p)).collect())
        .collect();
    let deta: Vec<Vec<[Poly; 6]>> = eta
        .iter()
        .map(|r| r.iter().map(|p| twist_partials(&syms, p)).collect())
        .collect();
    let dvs: Vec<[Poly; 6]> = varsigma.iter().map(|p| twist_partials(&syms, p)).collect();
    let dgam: Vec<[Poly; 6]> = gamma.iter().map(|p| twist_partials(&syms, p)).collect();

    let mut a_c = Vec::with_capacity(m);
    let mut dz = Vec::with_capacity(m);
    // A_c^{(k)}[i][j] = ∂ξ_ik/∂ξ_j − y_i ∂η_ik/∂ξ_j
    let ack = |i: usize, k: usize, j: usize| &dxi[i][k][j] - &deta[i][k][j].mul(&y(i));
    for i in 0..m {
        let mut arow = Vec::with_capacity(6);
        let mut drow = Vec::with_capacity(6);
        for j in 0..6 {
            let cs: Vec<Poly> = (0..pdim).map(|k| ack(i, k, j)).collect();
            let c0 = &dvs[i][j] - &dgam[i][j].mul(&y(i));
            arow.push(affine(&cs, &c0));
            let ds: Vec<Poly> = (0..pdim).map(|k| deta[i][k][j].clone()).collect();
            drow.push(affine(&ds, &dgam[i][j]));
        }
        a_c.push(arow);
        dz.push(drow);
    }
    // Y_c in eq. 16's form over the row weights, and expanded: the weights substituted
    let y_c_weighted = weighted_regressor(m, pdim, |i, k, j| (&dxi[i][k][j], &deta[i][k][j]));
    let y_c: Vec<Vec<Poly>> = y_c_weighted
        .iter()
        .map(|row| {
            row.iter()
                .map(|p| p.substitute(&|v| weight(&mut crate::model::PolyAlg { syms }, v)))
                .collect()
        })
        .collect();
    let w: Vec<Vec<Poly>> = (0..m)
        .map(|i| {
            (0..pdim)
                .map(|k| &eta[i][k].mul(&y(i)) - &xi[i][k])
                .collect()
        })
        .collect();
    let zeta: Vec<Poly> = (0..m)
        .map(|i| &gamma[i].mul(&y(i)) - &varsigma[i])
        .collect();
    let z_hat: Vec<Poly> = (0..m).map(|i| affine(&eta[i], &gamma[i])).collect();
    Ok(Derived {
        theta,
        xi,
        varsigma,
        eta,
        gamma,
        z_hat,
        a_c,
        dz,
        y_c,
        y_c_weighted,
        w,
        zeta,
        theta_of,
        reduction,
        homogeneous,
    })
}

/// First variable id of the regressor's row weights, far above the model's variables
/// (and the atoms of `crate::factored`); not an input of any generated function.
pub const WEIGHT_BASE: Var = 1 << 30;

/// The row weights of eq. 16, `Y_c[j][k] = Σ_i w2_i ∂η_ik/∂ξ_j − w1_i ∂ξ_ik/∂ξ_j`:
/// `w1_i = b_i Δy_i` (`second` false) and `w2_i = b_i Δy_i (y_i − Δy_i / 2)`, from
/// `Y_c[:,k] = −A_c^(k)ᵀ B Δy − ½ Σ_i Δy_i (BΔy)_i ∂η_ik/∂ξ` with
/// `A_c^(k)[i][j] = ∂ξ_ik/∂ξ_j − y_i ∂η_ik/∂ξ_j`.
pub fn weight_var(i: usize, second: bool) -> Var {
    WEIGHT_BASE + 2 * i as Var + Var::from(second)
}

/// The value of weight variable `v` ([`weight_var`]) in `alg`, over y, Δy and b;
/// `None` if `v` is not a weight.
pub fn weight<A: crate::model::Algebra>(alg: &mut A, v: Var) -> Option<A::S> {
    let w = v.checked_sub(WEIGHT_BASE)?;
    let i = (w / 2) as usize;
    let (b, dy) = (alg.sym(Sym::B(i)), alg.sym(Sym::Dy(i)));
    let bdy = alg.mul(&b, &dy);
    if w % 2 == 0 {
        return Some(bdy);
    }
    let (y, half) = (alg.sym(Sym::Y(i)), alg.constant(Rat::new(1, 2)));
    let hdy = alg.mul(&half, &dy);
    let d = alg.sub(&y, &hdy);
    Some(alg.mul(&bdy, &d))
}

/// [`weight`] as a node of `dag`.
pub fn weight_node(
    dag: &mut crate::expr::Dag,
    syms: &Symbols,
    v: Var,
) -> Option<crate::expr::NodeId> {
    let mut alg = crate::model::DagAlg {
        syms: *syms,
        dag: std::mem::take(dag),
    };
    let n = weight(&mut alg, v);
    *dag = alg.dag;
    n
}

/// Eq. 16 over the row weights ([`weight_var`]): `Y_c[j][k] = Σ_i w2_i ∂η_ik/∂ξ_j −
/// w1_i ∂ξ_ik/∂ξ_j` (6 rows of `pdim`), from `partials(i, k, j) = (∂ξ_ik/∂ξ_j,
/// ∂η_ik/∂ξ_j)` of the `m` rows, in whichever polynomials they are written (the
/// expanded ones here, the factored form's outer ones in [`crate::factored`]).
pub(crate) fn weighted_regressor<'p>(
    m: usize,
    pdim: usize,
    partials: impl Fn(usize, usize, usize) -> (&'p Poly, &'p Poly),
) -> Vec<Vec<Poly>> {
    (0..6)
        .map(|j| {
            (0..pdim)
                .map(|k| {
                    let mut acc = Poly::zero();
                    for i in 0..m {
                        let (dxi, deta) = partials(i, k, j);
                        acc.add_assign(&dxi.mul(&Poly::var(weight_var(i, false))).neg());
                        acc.add_assign(&deta.mul(&Poly::var(weight_var(i, true))));
                    }
                    acc
                })
                .collect()
        })
        .collect()
}

/// Readable name of a λ-monomial, e.g. `x1.x*x2.y`, `u1.z^2`.
pub fn monomial_name(model: &Model, mono: &Mono) -> String {
    monomial_name_in(&lambda_names(model), mono)
}

/// [`monomial_name`] with λ's component names given ([`lambda_names`]).
pub(crate) fn monomial_name_in(names: &[String], mono: &Mono) -> String {
    mono.0
        .iter()
        .map(|&(v, e)| {
            let n = &names[v as usize];
            if e == 1 {
                n.clone()
            } else {
                format!("{n}^{e}")
            }
        })
        .collect::<Vec<_>>()
        .join("*")
}

/// Names of the λ components, e.g. `x1.x`, `l.mz`.
pub fn lambda_names(model: &Model) -> Vec<String> {
    model
        .params
        .iter()
        .flat_map(|p| {
            p.kind
                .component_names()
                .iter()
                .map(move |c| format!("{}.{c}", p.name))
        })
        .collect()
}
