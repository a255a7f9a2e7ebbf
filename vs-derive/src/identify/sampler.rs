//! Random valid inputs of a feature (views), deterministic from a seed.
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::SplitMix64;

/// Deterministic uniform numbers in [0, 1): SplitMix64 (`rand_xoshiro`) started
/// from the state `seed`, each draw the top 53 bits of the next word times 2⁻⁵³
/// (the generator cannot use the runtime's `NoiseRng`, and must not depend on a
/// platform's `sin`/`cos`).
struct Uniform(SplitMix64);

impl Uniform {
    fn new(seed: u64) -> Uniform {
        // from_seed takes the state itself (seed_from_u64 does the same today,
        // but that is the documented contract of from_seed)
        Uniform(SplitMix64::from_seed(seed.to_le_bytes()))
    }
    fn next(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.next() - 1.0)
    }
}

/// Random valid inputs of a feature, deterministic from a seed: geometries,
/// intrinsics, camera poses, and what such a camera measures (through the
/// feature's own `observe`). Used by `on_rotations` and by `vs inspect
/// --identifiability`.
///
/// A *view* is the value of every generator variable below θ, indexed by
/// [`crate::poly::Var`]: λ, R (a rotation), c = Rᵀt, t, K, K⁻¹, the measured
/// SplitMix64's output function: a well-mixed 64-bit hash of `z`, for pseudo-random
/// values that are a fixed function of a variable and a trial (the random points of
/// `compile`'s checks and of `simplify::numbering`), so every run sees the same ones.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// signals and y; Δy and b are 0.
pub struct Sampler(Uniform);

impl Sampler {
    /// A sampler with its seed.
    pub fn new(seed: u64) -> Sampler {
        Sampler(Uniform::new(seed))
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
        let ki = crate::model::inv_k(k);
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
        // y, s and z in one pass over the observe DAG
        let roots: Vec<crate::expr::NodeId> =
            [&model.observe_y, &model.observe_s, &model.observe_z]
                .into_iter()
                .flatten()
                .copied()
                .collect();
        let mut all = model.observe.eval(&roots, &|v| base_val(syms.sym(v)));
        let zv = all.split_off(model.observe_y.len() + model.observe_s.len());
        let sv = all.split_off(model.observe_y.len());
        let yv = all;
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

#[cfg(test)]
mod tests {
    /// The stream is SplitMix64 from the state `seed` (the reference values of
    /// the hand-written generator this replaced), so views do not change.
    #[test]
    fn uniform_is_splitmix64_from_the_seed() {
        fn reference(state: &mut u64) -> f64 {
            *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = *state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        for seed in [0u64, 1, 0x005e_ed0f_1dea, u64::MAX] {
            let mut u = super::Uniform::new(seed);
            let mut s = seed;
            for _ in 0..100 {
                assert_eq!(u.next().to_bits(), reference(&mut s).to_bits());
            }
        }
    }
}
