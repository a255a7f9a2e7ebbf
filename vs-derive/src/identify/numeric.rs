//! Relations that hold on valid inputs only (R a rotation, consistent measured
//! signals): numerical rank over random views, least squares, rationalization and
//! verification at fresh views.
// index loops mirror the linear algebra
#![allow(clippy::needless_range_loop)]

use super::sampler::Sampler;
use crate::poly::{Poly, Rat};
use nalgebra::DVector;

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
pub(super) fn rationalize(x: f64, max_den: i128, tol: f64) -> Option<Rat> {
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
    // orthonormal basis of the kept (scaled) columns: Gram–Schmidt, twice, one
    // column at a time (the decision to keep a column needs the residual of
    // each column against the kept ones before it, in θ's order)
    let mut q: Vec<DVector<f64>> = Vec::new();
    let mut dependent: Vec<(usize, Vec<Rat>)> = Vec::new();
    let mut max_residual: f64 = 0.0;
    for k in 0..dim {
        let nk = norm(&cols[k]);
        if nk == 0.0 {
            kept.push(k);
            continue;
        }
        let mut x = DVector::from_column_slice(&cols[k]) / nk;
        for _ in 0..2 {
            for qj in &q {
                let c = qj.dot(&x);
                x.axpy(-c, qj, 1.0);
            }
        }
        let res = x.norm();
        if res < 1e-10 && !kept.is_empty() {
            if let Some((comb, r)) = relation(&cols, &fresh, &kept, k) {
                max_residual = max_residual.max(r);
                dependent.push((k, comb));
                continue;
            }
        }
        if res >= 1e-10 {
            q.push(x / res);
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
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut b = nalgebra::DVector::<f64>::zeros(n);
    for (i, &ci) in kept.iter().enumerate() {
        for (j, &cj) in kept.iter().enumerate() {
            a[(i, j)] = cols[ci]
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
    let beta: Vec<f64> = nalgebra::Cholesky::new(a)?
        .solve(&b)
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
