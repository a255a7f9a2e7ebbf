//! Identifiability of θ (DESIGN §4, condition iii): the numerical rank of the
//! stacked `W_j` over many random camera poses of one fixed true geometry.
//!
//! If the rank r is below dim θ, no number of images makes θ̂ converge to θ:
//! only `W_j Δθ → 0`. The null space has a structural part (monomials whose
//! coefficient functions are linearly dependent) and, for homogeneous
//! features (line, angle), the scale ambiguity.
use crate::features::Values;
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};
use vs_derive::compile::Compiled;
use vs_runtime::camera::NoiseRng;

/// Uniform numbers on the runtime's seeded generator.
struct Rng(NoiseRng);
impl Rng {
    fn f(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.0.uniform()
    }
    fn v(&mut self, a: f64, b: f64) -> Vector3<f64> {
        Vector3::new(self.f(a, b), self.f(a, b), self.f(a, b))
    }
}

/// Result of the rank analysis.
pub struct Rank {
    /// Numerical rank of the stacked W.
    pub rank: usize,
    /// dim θ.
    pub dim: usize,
    /// Number of images stacked.
    pub images: usize,
    /// Singular values, largest first (normalized by the largest).
    pub singular: Vec<f64>,
}

/// Rank of the stacked W of `images` random views of one random geometry.
pub fn rank(c: &Compiled, images: usize, seed: u64) -> Rank {
    let model = &c.analysis.model;
    let m = model.rows.len();
    let p = c.analysis.derived.theta.len();
    let mut rng = Rng(NoiseRng::new(seed));
    // geometry near the origin, directions random
    let mut lambda = vec![0.0; model.syms.nl];
    for q in &model.params {
        let pt = rng.v(-0.3, 0.3);
        let u = rng.v(-1.0, 1.0).normalize();
        let vals: Vec<f64> = match q.kind {
            vs_derive::dsl::ParamKind::Point => pt.iter().copied().collect(),
            vs_derive::dsl::ParamKind::Direction => u.iter().copied().collect(),
            vs_derive::dsl::ParamKind::Line => {
                u.iter().chain(pt.cross(&u).iter()).copied().collect()
            }
        };
        lambda[q.offset..q.offset + vals.len()].copy_from_slice(&vals);
    }
    let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
    let mut rows: Vec<f64> = Vec::new();
    let mut n = 0;
    let mut tries = 0;
    while n < images && tries < 20 * images {
        tries += 1;
        // camera 1.5–3 m away looking at the origin from a random direction
        let dir = rng.v(-1.0, 1.0).normalize();
        let t = dir * rng.f(1.5, 3.0);
        let z = (-t).normalize();
        let x = z.cross(&rng.v(-1.0, 1.0)).normalize();
        let y = z.cross(&x);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        let r = rot.matrix();
        let mut v = Values {
            lambda: lambda.clone(),
            r: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            t: [t.x, t.y, t.z],
            k,
            ..Values::default()
        };
        let obs = v.eval(c, "observe");
        let ns = model.syms.ns;
        if obs.iter().any(|x| !x.is_finite())
            || obs[m + ns..2 * m + ns].iter().any(|z| z.abs() < 1e-6)
        {
            continue;
        }
        v.y = obs[..m].to_vec();
        v.s = obs[m..m + ns].to_vec();
        let wz = v.eval(c, "w_zeta");
        for i in 0..m {
            let row = &wz[i * p..(i + 1) * p];
            let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
            rows.extend(row.iter().map(|x| x / norm));
        }
        n += 1;
    }
    let w = DMatrix::from_row_slice(rows.len() / p.max(1), p, &rows);
    // column scaling removes the monomials' different units before the rank test
    let mut w = w;
    for mut col in w.column_iter_mut() {
        let nrm = col.norm();
        if nrm > 0.0 {
            col /= nrm;
        }
    }
    let sv = w.singular_values();
    let mut s: Vec<f64> = sv.iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    let top = s.first().copied().unwrap_or(0.0).max(1e-300);
    let singular: Vec<f64> = s.iter().map(|x| x / top).collect();
    let rank = singular.iter().filter(|&&x| x > 1e-9).count();
    Rank {
        rank,
        dim: p,
        images: n,
        singular,
    }
}
