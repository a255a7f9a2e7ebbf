//! Relations that hold on valid inputs only (R a rotation, consistent measured
//! signals): numerical rank over random views, least squares, rationalization and
//! verification at fresh views.
// index loops mirror the linear algebra
#![allow(clippy::needless_range_loop)]

use super::sampler::Sampler;
use crate::poly::{Poly, Rat};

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
