//! The exact structural analysis on rational coefficients (checked `i128`
//! arithmetic, [`Overflow`] instead of a wrong result), and the exact test for
//! depth factors shared by p and z.
// index loops mirror the linear algebra
#![allow(clippy::needless_range_loop)]

use super::{Overflow, Structural};
use crate::poly::{Mono, Poly, Rat};
use std::collections::BTreeMap;

pub(super) fn cmul(a: Rat, b: Rat) -> Result<Rat, Overflow> {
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

pub(super) fn cadd(a: Rat, b: Rat) -> Result<Rat, Overflow> {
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
