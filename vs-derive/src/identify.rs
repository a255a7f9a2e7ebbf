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
//! ([`reduce`]). `G` has the identity in the base columns; a dependent monomial's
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
//! let s = vs_derive::identify::analyze(&a.model, &a.derived).unwrap();
//! // the midpoint sees a and b only through a + b and a_i b_j + a_j b_i
//! assert_eq!((s.dim, s.rank), (15, 9));
//! assert_eq!(a.derived.theta.len(), 9); // the default form is the reduced one
//! //! ```
// index loops mirror the linear algebra
#![allow(clippy::needless_range_loop)]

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

/// [`analyze_parts`] of a derived feature's raw monomials (for a reduced feature,
/// the analysis that reduced it).
///
/// # Errors
/// [`Overflow`] if the exact arithmetic overflows.
pub fn analyze(model: &crate::model::Model, d: &Derived) -> Result<Structural, Overflow> {
    match &d.reduction {
        Some(r) => Ok(r.structural.clone()),
        None => analyze_parts(model, &d.xi, &d.eta, &d.varsigma, &d.gamma),
    }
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

/// The exact structural analysis (module docs) on the coefficient polynomials: `xi[i][k]`, `eta[i][k]` of
/// θ_k in row i, and the θ-free parts `varsigma[i]`, `gamma[i]`.
///
/// # Errors
/// [`Overflow`] if an exact coefficient leaves `i128`.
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
        rank_exact: rank,
        on_rotations: Vec::new(),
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
                on_rotations: self.on_rotations.contains(&k),
            })
            .collect()
    }
}

/// A factor that a row's p and z share: the camera depth `cam(x).z` of a point
/// parameter. y = p/z does not change if it is cancelled, but with it θ holds
/// directions that no image can identify, and they depend on the geometry, so no
/// constant `G` removes them (`area_paper`: its three null directions).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SharedFactor {
    /// Row index.
    pub row: usize,
    /// Name of the point parameter whose depth divides both p and z.
    pub param: String,
}

/// The camera depths of point parameters that divide both p and z of a row
/// (exact polynomial division).
pub fn shared_depth_factors(model: &crate::model::Model) -> Vec<SharedFactor> {
    use crate::symbols::Sym;
    let syms = model.syms;
    let mut out = Vec::new();
    for q in &model.params {
        if q.kind != crate::dsl::ParamKind::Point {
            continue;
        }
        // cam(x).z = (Rᵀ x)_z − c_z = Σ_a R[a][2] x_a − c_2
        let mut depth = Poly::var(syms.var(Sym::C(2))).neg();
        for a in 0..3 {
            let t = Poly::var(syms.var(Sym::R(a, 2)))
                .mul(&Poly::var(syms.var(Sym::Lambda(q.offset + a))));
            depth.add_assign(&t);
        }
        for (i, row) in model.rows.iter().enumerate() {
            if divides(&depth, &row.p) && divides(&depth, &row.z) {
                out.push(SharedFactor {
                    row: i,
                    param: q.name.clone(),
                });
            }
        }
    }
    out
}

/// Graded lexicographic comparison of monomials (a monomial order, unlike the
/// derived `Ord` of [`Mono`]).
fn grlex(a: &Mono, b: &Mono) -> std::cmp::Ordering {
    a.degree().cmp(&b.degree()).then_with(|| {
        // larger exponent of the smallest variable first
        let vars: std::collections::BTreeSet<u32> =
            a.0.iter().chain(&b.0).map(|&(v, _)| v).collect();
        for v in vars {
            let (ea, eb) = (a.exp(v), b.exp(v));
            if ea != eb {
                return ea.cmp(&eb);
            }
        }
        std::cmp::Ordering::Equal
    })
}

/// Does `d` divide `p` exactly? (Multivariate division by leading terms.)
fn divides(d: &Poly, p: &Poly) -> bool {
    if p.is_zero() {
        return true;
    }
    let Some((dl, dc)) = d
        .terms()
        .max_by(|x, y| grlex(x.0, y.0))
        .map(|(m, c)| (m.clone(), *c))
    else {
        return false;
    };
    let mut r = p.clone();
    for _ in 0..100_000 {
        let Some((lm, lc)) = r
            .terms()
            .max_by(|x, y| grlex(x.0, y.0))
            .map(|(m, c)| (m.clone(), *c))
        else {
            return true;
        };
        if dl.0.iter().any(|&(v, e)| lm.exp(v) < e) {
            return false;
        }
        let q = Poly::term(lm.div(&dl), lc.mul(dc.recip()));
        r = &r - &d.mul(&q);
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn builtin(name: &str) -> crate::Analysis {
        let path = format!("{}/../features/{name}.vs", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(&path).unwrap();
        crate::analyze_str(&src, Some(std::path::Path::new(&path))).unwrap()
    }

    /// (exact rank, rank with the relations on rotations) of the built-ins.
    #[test]
    fn ranks_of_the_builtins() {
        for (n, dim, exact, reduced, homogeneous) in [
            ("point", 3, 3, 3, false),
            ("line", 6, 6, 6, true),
            ("distance", 15, 15, 15, false),
            ("angle", 9, 9, 9, true),
            ("angle_persp", 36, 36, 35, true),
            ("centroid", 63, 19, 19, false),
            ("area_paper", 159, 49, 49, false),
            ("area_det", 63, 23, 23, false),
            ("points3", 9, 9, 9, false),
        ] {
            let a = builtin(n);
            let s = analyze(&a.model, &a.derived).unwrap();
            assert_eq!((s.dim, s.rank_exact, s.rank), (dim, exact, reduced), "{n}");
            assert_eq!(s.homogeneous, homogeneous, "{n}");
            assert_eq!(s.relations().len(), dim - reduced, "{n}");
            // G has the identity on the base columns
            for (j, &b) in s.base.iter().enumerate() {
                for (l, &b2) in s.base.iter().enumerate() {
                    assert_eq!(s.g[j][b2], if j == l { Rat::ONE } else { Rat::ZERO }, "{n}");
                }
                assert!(b < dim);
            }
        }
    }

    /// The one relation of angle_persp that needs RᵀR = I: the reciprocal product
    /// `u1·m2 + m1·u2` of the two lines is invisible in the image.
    #[test]
    fn angle_persp_relation_is_the_reciprocal_product() {
        let a = builtin("angle_persp");
        let s = analyze(&a.model, &a.derived).unwrap();
        let rel = s.relations();
        assert_eq!(rel.len(), 1);
        assert!(rel[0].on_rotations);
        let raw = a.derived.raw_theta();
        let name = |k: usize| crate::derive::monomial_name(&a.model, &raw[k]);
        assert_eq!(name(rel[0].dependent), "l1.mz*l2.uz");
        let mut names: Vec<(String, Rat)> = rel[0]
            .combination
            .iter()
            .map(|&(k, c)| (name(k), c))
            .collect();
        names.sort();
        let want: Vec<(String, Rat)> = [
            "l1.mx*l2.ux",
            "l1.my*l2.uy",
            "l1.ux*l2.mx",
            "l1.uy*l2.my",
            "l1.uz*l2.mz",
        ]
        .iter()
        .map(|n| (n.to_string(), Rat::int(-1)))
        .collect();
        assert_eq!(names, want);
    }

    /// A relation that needs a rotation is found; one that does not hold is not
    /// (the same columns with one coefficient function perturbed).
    #[test]
    fn on_rotations_accepts_only_verified_relations() {
        let path = format!("{}/../features/angle_persp.vs", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(&path).unwrap();
        let a = crate::analyze_str_with(&src, None, crate::Parameterization::Raw).unwrap();
        let d = &a.derived;
        assert_eq!(d.theta.len(), 36);
        let r = on_rotations(&a.model, &d.xi, &d.eta);
        assert_eq!(r.base.len(), 35);
        assert!(r.max_residual <= 1e-9);
        // perturb the dependent column: the relation no longer holds
        let k = (0..36).find(|k| !r.base.contains(k)).unwrap();
        let mut xi = d.xi.clone();
        let extra = Poly::var(a.model.syms.var(crate::symbols::Sym::C(0)));
        xi[0][k] = &xi[0][k] + &extra.scale(Rat::new(1, 1000));
        let r2 = on_rotations(&a.model, &xi, &d.eta);
        assert_eq!(r2.base.len(), 36);
    }

    #[test]
    fn shared_factor_of_area_paper_is_found() {
        let found = |n: &str| shared_depth_factors(&builtin(n).model);
        assert_eq!(
            found("area_paper"),
            vec![SharedFactor {
                row: 0,
                param: "x1".into()
            }]
        );
        for n in ["point", "distance", "centroid", "area_det", "points3"] {
            assert!(found(n).is_empty(), "{n}");
        }
    }

    #[test]
    fn rationalize_finds_small_fractions_only() {
        assert_eq!(rationalize(-1.0, 1000, 1e-9), Some(Rat::int(-1)));
        assert_eq!(rationalize(1.0 / 3.0, 1000, 1e-9), Some(Rat::new(1, 3)));
        assert_eq!(rationalize(0.123456789, 1000, 1e-9), None);
        assert_eq!(rationalize(std::f64::consts::PI, 1000, 1e-9), None);
    }
}

/// Relations between the coefficient columns that hold on valid inputs only (R a
/// rotation, measured signals computed from some geometry), found numerically and
/// proved nowhere but verified: see [`on_rotations`].
#[derive(Clone, Debug, PartialEq)]
pub struct OnRotations {
    /// Indices (into the columns analysed) of the columns kept.
    pub base: Vec<usize>,
    /// `G₂` (base.len() × columns): column d of a dependent column holds its
    /// rational combination of the kept ones; identity on the kept ones.
    pub g: Vec<Vec<Rat>>,
    /// Number of random valid samples the rank decision used.
    pub samples: usize,
    /// Largest relative residual of an accepted relation at fresh samples.
    pub max_residual: f64,
}

/// Deterministic uniform numbers in [0, 1) (SplitMix64; the generator cannot use
/// the runtime's `NoiseRng`, and must not depend on a platform's `sin`/`cos`).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.next() - 1.0)
    }
}

/// Random valid inputs of a feature, deterministic from a seed: geometries,
/// intrinsics, camera poses, and what such a camera measures (through the
/// feature's own `observe`). Used by [`on_rotations`] and by `vs inspect
/// --identifiability`.
///
/// A *view* is the value of every generator variable below θ, indexed by
/// [`crate::poly::Var`]: λ, R (a rotation), c = Rᵀt, t, K, K⁻¹, the measured
/// signals and y; Δy and b are 0.
pub struct Sampler(Uniform);

impl Sampler {
    /// A sampler with its seed.
    pub fn new(seed: u64) -> Sampler {
        Sampler(Uniform(seed))
    }

    fn unit(&mut self) -> [f64; 3] {
        loop {
            let u = [self.0.sym(1.0), self.0.sym(1.0), self.0.sym(1.0)];
            let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            if n >= 0.1 {
                return u.map(|x| x / n);
            }
        }
    }

    /// A geometry λ: points within ±0.3 m of the origin, unit directions, Plücker
    /// lines `[u; p × u]` through such points.
    pub fn geometry(&mut self, model: &crate::model::Model) -> Vec<f64> {
        let mut lambda = vec![0.0; model.syms.nl];
        for q in &model.params {
            let p = [self.0.sym(0.3), self.0.sym(0.3), self.0.sym(0.3)];
            let u = self.unit();
            let vals: Vec<f64> = match q.kind {
                crate::dsl::ParamKind::Point => p.to_vec(),
                crate::dsl::ParamKind::Direction => u.to_vec(),
                crate::dsl::ParamKind::Line => u.iter().chain(&cross(&p, &u)).copied().collect(),
            };
            lambda[q.offset..q.offset + vals.len()].copy_from_slice(&vals);
        }
        lambda
    }

    /// Intrinsics with focal lengths in [600, 1000] px, skew within ±2 and the
    /// principal point within ±20 px of (320, 240).
    pub fn intrinsics(&mut self) -> [[f64; 3]; 3] {
        let (fu, fv, skew) = (
            600.0 + 400.0 * self.0.next(),
            600.0 + 400.0 * self.0.next(),
            self.0.sym(2.0),
        );
        let (u0, v0) = (320.0 + self.0.sym(20.0), 240.0 + self.0.sym(20.0));
        [[fu, skew, u0], [0.0, fv, v0], [0.0, 0.0, 1.0]]
    }

    /// A view of `lambda` through intrinsics `k` (upper triangular, `k[2] = [0, 0,
    /// 1]`) from a camera 1.5–3 m from a point within 0.5 m of the origin, looking
    /// at that point (not at the origin: a camera always aimed at the origin has
    /// c = (0, 0, −d), a degenerate family that hides directions), rolled at random.
    /// `None` if a depth, value or signal is degenerate there.
    pub fn view(
        &mut self,
        model: &crate::model::Model,
        lambda: &[f64],
        k: &[[f64; 3]; 3],
    ) -> Option<Vec<f64>> {
        use crate::symbols::Sym;
        let syms = model.syms;
        let target = [self.0.sym(0.5), self.0.sym(0.5), self.0.sym(0.5)];
        let dist = 1.5 + 1.5 * self.0.next();
        let back = self.unit();
        let t = [0, 1, 2].map(|i| target[i] + dist * back[i]);
        // camera axes: z towards the target, x ⟂ z at a random roll, y = z × x
        let z = back.map(|x| -x);
        let x = cross(&z, &self.unit());
        let xn = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        if xn < 0.1 {
            return None;
        }
        let x = x.map(|v| v / xn);
        let y = cross(&z, &x);
        // R's columns are the camera axes
        let r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
        let c = [0, 1, 2].map(|i| r[0][i] * t[0] + r[1][i] * t[1] + r[2][i] * t[2]);
        let (ia, id) = (1.0 / k[0][0], 1.0 / k[1][1]);
        let ib = -k[0][1] * ia * id;
        let ki = [
            [ia, ib, -(k[0][2] * ia + k[1][2] * ib)],
            [0.0, id, -k[1][2] * id],
            [0.0, 0.0, 1.0],
        ];
        let base_val = |s: Sym| -> f64 {
            match s {
                Sym::Lambda(i) => lambda[i],
                Sym::R(i, j) => r[i][j],
                Sym::C(i) => c[i],
                Sym::T(i) => t[i],
                Sym::K(i, j) => k[i][j],
                Sym::Kinv(i, j) => ki[i][j],
                _ => f64::NAN,
            }
        };
        let obs =
            |roots: &[crate::expr::NodeId]| model.observe.eval(roots, &|v| base_val(syms.sym(v)));
        let (yv, sv, zv) = (
            obs(&model.observe_y),
            obs(&model.observe_s),
            obs(&model.observe_z),
        );
        if yv.iter().chain(&sv).any(|x| !x.is_finite())
            || zv.iter().any(|z| z.is_nan() || z.abs() <= 1e-6)
        {
            return None;
        }
        let nvars = syms.var(Sym::Theta(0)) as usize;
        let val = (0..nvars)
            .map(|v| match syms.sym(v as crate::poly::Var) {
                Sym::S(i) => sv[i],
                Sym::Y(i) => yv[i],
                Sym::Dy(_) | Sym::B(_) => 0.0,
                s => base_val(s),
            })
            .collect();
        Some(val)
    }

    /// A view of a fresh random geometry through fresh random intrinsics.
    pub fn any_view(&mut self, model: &crate::model::Model) -> Option<Vec<f64>> {
        let lambda = self.geometry(model);
        let k = self.intrinsics();
        self.view(model, &lambda, &k)
    }
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Values of the coefficient columns at one sample: for each column, the 2m
/// numbers `ξ_ik`, `η_ik`.
fn column_values(xi: &[Vec<Poly>], eta: &[Vec<Poly>], val: &[f64]) -> Vec<Vec<f64>> {
    let dim = xi.first().map_or(0, Vec::len);
    (0..dim)
        .map(|k| {
            xi.iter()
                .chain(eta)
                .map(|row| row[k].eval(&|v| val[v as usize]))
                .collect()
        })
        .collect()
}

/// The best rational `p/q` with `q ≤ max_den` for `x`, if it is within `tol`.
fn rationalize(x: f64, max_den: i128, tol: f64) -> Option<Rat> {
    // continued fraction convergents
    let (mut h0, mut h1, mut k0, mut k1) = (0i128, 1i128, 1i128, 0i128);
    let mut r = x;
    for _ in 0..40 {
        let a = r.floor();
        if !a.is_finite() || a.abs() > 1e15 {
            break;
        }
        let ai = a as i128;
        let (h2, k2) = (ai * h1 + h0, ai * k1 + k0);
        if k2 > max_den {
            break;
        }
        (h0, h1, k0, k1) = (h1, h2, k1, k2);
        if (x - h1 as f64 / k1 as f64).abs() <= tol {
            return Some(Rat::new(h1, k1));
        }
        let f = r - a;
        if f.abs() < 1e-300 {
            break;
        }
        r = 1.0 / f;
    }
    None
}

/// Numerical relations between the (exactly independent) coefficient columns
/// that hold on valid inputs (see [`OnRotations`]): columns are taken in θ's
/// order; one that the kept ones span to 1e-10 (relative residual of the column
/// scaled to unit norm, over random valid samples) is expressed in them by least
/// squares, its coefficients rationalized (denominators ≤ 1000) and the relation
/// verified at 20 fresh samples to 1e-9 relative; a column failing any step is
/// kept, so the result is never wrong, at worst not reduced.
pub fn on_rotations(
    model: &crate::model::Model,
    xi: &[Vec<Poly>],
    eta: &[Vec<Poly>],
) -> OnRotations {
    let dim = xi.first().map_or(0, Vec::len);
    let m2 = 2 * xi.len().max(1);
    let samples = 3 * dim / m2 + 20;
    let mut rng = Sampler::new(0x005e_ed0f_1dea);
    let draw = |rng: &mut Sampler, n: usize| -> Vec<Vec<f64>> {
        // cols[k] = values of column k over all rows of n samples
        let mut cols = vec![Vec::new(); dim];
        let (mut got, mut tries) = (0, 0);
        while got < n && tries < 50 * n + 50 {
            tries += 1;
            let Some(val) = rng.any_view(model) else {
                continue;
            };
            let cv = column_values(xi, eta, &val);
            if cv.iter().flatten().any(|x| !x.is_finite()) {
                continue;
            }
            // scale this sample's rows so that no sample dominates
            let nrows = cv.first().map_or(0, Vec::len);
            for i in 0..nrows {
                let s = cv.iter().map(|c| c[i].abs()).fold(0.0, f64::max);
                let s = if s > 0.0 { 1.0 / s } else { 1.0 };
                for (col, c) in cols.iter_mut().zip(&cv) {
                    col.push(c[i] * s);
                }
            }
            got += 1;
        }
        cols
    };
    let cols = draw(&mut rng, samples);
    let fresh = draw(&mut rng, 20);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut kept: Vec<usize> = Vec::new();
    let mut q: Vec<Vec<f64>> = Vec::new(); // orthonormal basis of the kept (scaled) columns
    let mut dependent: Vec<(usize, Vec<Rat>)> = Vec::new();
    let mut max_residual: f64 = 0.0;
    for k in 0..dim {
        let nk = norm(&cols[k]);
        if nk == 0.0 {
            kept.push(k);
            continue;
        }
        let mut x: Vec<f64> = cols[k].iter().map(|v| v / nk).collect();
        for _ in 0..2 {
            for qj in &q {
                let c: f64 = qj.iter().zip(&x).map(|(a, b)| a * b).sum();
                x.iter_mut().zip(qj).for_each(|(a, b)| *a -= c * b);
            }
        }
        let res = norm(&x);
        if res < 1e-10 && !kept.is_empty() {
            if let Some((comb, r)) = relation(&cols, &fresh, &kept, k) {
                max_residual = max_residual.max(r);
                dependent.push((k, comb));
                continue;
            }
        }
        if res >= 1e-10 {
            x.iter_mut().for_each(|v| *v /= res);
            q.push(x);
        }
        kept.push(k);
    }
    let mut g = vec![vec![Rat::ZERO; dim]; kept.len()];
    for (j, &b) in kept.iter().enumerate() {
        g[j][b] = Rat::ONE;
    }
    for (k, comb) in &dependent {
        for (j, c) in comb.iter().enumerate() {
            g[j][*k] = *c;
        }
    }
    OnRotations {
        base: kept,
        g,
        samples,
        max_residual,
    }
}

/// Least-squares coefficients of column `k` over the `kept` columns, rationalized
/// and verified at the `fresh` samples; with the relative residual there.
fn relation(
    cols: &[Vec<f64>],
    fresh: &[Vec<f64>],
    kept: &[usize],
    k: usize,
) -> Option<(Vec<Rat>, f64)> {
    let n = kept.len();
    let nrm = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
    let nk = nrm(&cols[k]);
    let ns: Vec<f64> = kept.iter().map(|&c| nrm(&cols[c])).collect();
    // normal equations on the kept columns scaled to unit norm, solved by Cholesky
    let mut a = vec![vec![0.0; n]; n];
    let mut b = vec![0.0; n];
    for (i, &ci) in kept.iter().enumerate() {
        for (j, &cj) in kept.iter().enumerate() {
            a[i][j] = cols[ci]
                .iter()
                .zip(&cols[cj])
                .map(|(x, y)| x * y)
                .sum::<f64>()
                / (ns[i] * ns[j]);
        }
        b[i] = cols[ci]
            .iter()
            .zip(&cols[k])
            .map(|(x, y)| x * y)
            .sum::<f64>()
            / (ns[i] * nk);
    }
    let beta: Vec<f64> = cholesky_solve(a, b)?
        .iter()
        .zip(&ns)
        .map(|(x, n)| x * nk / n)
        .collect();
    let comb: Option<Vec<Rat>> = beta
        .iter()
        .map(|&x| {
            if x.abs() < 1e-9 {
                Some(Rat::ZERO)
            } else {
                rationalize(x, 1000, 1e-7 * x.abs().max(1.0))
            }
        })
        .collect();
    let comb = comb?;
    // verify at fresh samples: |C_k − Σ c_j C_j| ≤ 1e-9 (|C_k| + Σ |c_j C_j|) per row
    let mut worst: f64 = 0.0;
    for row in 0..fresh.first().map_or(0, Vec::len) {
        let mut r = fresh[k][row];
        let mut scale = fresh[k][row].abs();
        for (j, &cj) in kept.iter().enumerate() {
            let t = comb[j].to_f64() * fresh[cj][row];
            r -= t;
            scale += t.abs();
        }
        if scale > 0.0 {
            worst = worst.max(r.abs() / scale);
        }
    }
    (worst <= 1e-9).then_some((comb, worst))
}

fn cholesky_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * b[k];
        }
        b[i] = s / a[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k][i] * b[k];
        }
        b[i] = s / a[i][i];
    }
    Some(b)
}
