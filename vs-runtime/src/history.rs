//! The history of stored images used by the adaptive law (paper §IV.C, DESIGN §3).
//!
//! Each stored image j contributes its error function `e_j = W_j θ̂ + ζ_j` (eq. 20–21),
//! with `W_j` (m × dim θ) and `ζ_j` (m) fixed once the image is stored. The adaptive law
//! needs `Σ_j W_jᵀ K3 e_j = P θ̂ + r` with
//!
//! ```text
//! P = Σ_j W_jᵀ K3 W_j      (dim θ × dim θ, symmetric positive semi-definite)
//! r = Σ_j W_jᵀ K3 ζ_j
//! ```
//!
//! accumulated once per stored image ([`History::offer`]), so the per-tick cost
//! ([`History::accumulated`], one symmetric matrix–vector product) does not grow with the
//! number of stored images. `P` (up to 159 × 159 for `area_paper`) and all other buffers
//! are allocated once, in [`History::new`]; offering and storing images never allocates.
//! `K3` is diagonal (one gain per image row).
//!
//! # Selection policies ([`SelectionPolicy`])
//!
//! The paper takes "l images randomly selected from the images captured during motion".
//! Any selection that makes the stacked `W` well conditioned is fair. Two policies are
//! offered (plus `None`, no stored images, for a non-adaptive-by-images run):
//!
//! * [`SelectionPolicy::FirstDistinct`]: store the first `capacity` images, each one
//!   sufficiently distinct from the previously stored one: the camera moved at least
//!   `min_translation` (m) or turned at least `min_rotation` (rad), or some feature row
//!   changed by at least `min_dy` (feature units). O(1) per offered image.
//! * [`SelectionPolicy::Novelty`]: greedy D-optimal design. Store an image when it adds
//!   information, i.e. when `log det(Pε + W_jᵀ K3 W_j) − log det(Pε) ≥ min_gain`, where
//!   `Pε = P + ε I` (ε = `regularization` × the mean diagonal of the first image's
//!   `Wᵀ K3 W`). This equals `log det(I + K3^½ W_j Pε⁻¹ W_jᵀ K3^½)` (an m × m
//!   determinant), computed with `Pε⁻¹` kept up to date by the Woodbury identity, so an
//!   offer costs O(m dim θ²). Repeating a known image gains at most `log 2` per row (it
//!   doubles the information along directions already seen), an image that excites new
//!   directions of θ gains `log(1 + |new part|²/ε)`: with `min_gain > m log 2` only
//!   images that widen the span of the stacked `W` are taken, which keeps it well
//!   conditioned and skips directions that no image can excite (the structural null
//!   space of DESIGN §4).
//!
//! Both stop storing at `capacity` images.

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

use crate::feature::{Mat3, Vec3};

/// How images are selected for the history. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SelectionPolicy {
    /// Store nothing (the adaptive law then uses only the regressor term `Yᵀ q̇`).
    None,
    /// The first images that are sufficiently distinct from the previously stored one.
    FirstDistinct {
        /// Camera translation since the last stored image (m).
        min_translation: f64,
        /// Camera rotation since the last stored image (rad).
        min_rotation: f64,
        /// Change of some feature row since the last stored image (feature units).
        min_dy: f64,
    },
    /// Images that increase `log det(P + ε I)` by at least `min_gain` (greedy D-optimal).
    Novelty {
        /// Smallest accepted information gain (nats); must exceed `m·ln 2` to reject repeats.
        min_gain: f64,
        /// ε relative to the mean diagonal of the first image's `Wᵀ K3 W`.
        regularization: f64,
    },
}

/// One stored image: time and its error-function coefficients.
#[derive(Clone, Copy, Debug)]
pub struct StoredImage<const M: usize, const P: usize> {
    /// Capture time (s).
    pub t: f64,
    /// `W_j` (m × dim θ).
    pub w: [[f64; P]; M],
    /// `ζ_j` (m).
    pub zeta: [f64; M],
}

/// What the policy needs to know about an offered image besides `W`, `ζ`.
#[derive(Clone, Copy, Debug)]
pub struct ImageMeta<const M: usize> {
    /// Capture time (s).
    pub t: f64,
    /// Camera rotation in the base frame.
    pub r: Mat3,
    /// Camera origin in the base frame (m).
    pub position: Vec3,
    /// Feature value y.
    pub y: [f64; M],
}

/// The image history with the accumulated `P`, `r`. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct History<const M: usize, const P: usize> {
    policy: SelectionPolicy,
    capacity: usize,
    k3: [f64; M],
    sqrt_k3: [f64; M],
    images: Vec<StoredImage<M, P>>,
    /// `P` by rows (dim θ × dim θ).
    p: Box<[[f64; P]]>,
    r: [f64; P],
    /// `(P + ε I)⁻¹` for the novelty policy (empty otherwise).
    pinv: Box<[[f64; P]]>,
    eps: f64,
    last: Option<ImageMeta<M>>,
    offered: usize,
}

impl<const M: usize, const P: usize> History<M, P> {
    /// An empty history storing at most `capacity` images, with image-error gains `k3`
    /// (diagonal of K3, one per feature row). Allocates all buffers now.
    pub fn new(policy: SelectionPolicy, capacity: usize, k3: [f64; M]) -> Self {
        let capacity = if matches!(policy, SelectionPolicy::None) {
            0
        } else {
            capacity
        };
        let pinv = if matches!(policy, SelectionPolicy::Novelty { .. }) {
            vec![[0.0; P]; P].into_boxed_slice()
        } else {
            Vec::new().into_boxed_slice()
        };
        Self {
            policy,
            capacity,
            k3,
            sqrt_k3: k3.map(|k| k.max(0.0).sqrt()),
            images: Vec::with_capacity(capacity),
            p: vec![[0.0; P]; P].into_boxed_slice(),
            r: [0.0; P],
            pinv,
            eps: 0.0,
            last: None,
            offered: 0,
        }
    }

    /// The selection policy.
    pub fn policy(&self) -> SelectionPolicy {
        self.policy
    }

    /// Largest number of stored images.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Diagonal of K3.
    pub fn k3(&self) -> &[f64; M] {
        &self.k3
    }

    /// The stored images, oldest first.
    pub fn images(&self) -> &[StoredImage<M, P>] {
        &self.images
    }

    /// Number of stored images.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// True when no image is stored.
    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// Number of images offered so far.
    pub fn offered(&self) -> usize {
        self.offered
    }

    /// `P = Σ W_jᵀ K3 W_j`, by rows.
    pub fn p_matrix(&self) -> &[[f64; P]] {
        &self.p
    }

    /// `r = Σ W_jᵀ K3 ζ_j`.
    pub fn r_vector(&self) -> &[f64; P] {
        &self.r
    }

    /// Offers an image; `w_zeta` computes its `(W, ζ)` (called only when the policy needs
    /// it). Returns whether the image was stored. Non-finite `W`, `ζ` are never stored.
    /// Never allocates.
    pub fn offer(
        &mut self,
        meta: &ImageMeta<M>,
        w_zeta: impl FnOnce() -> ([[f64; P]; M], [f64; M]),
    ) -> bool {
        self.offered += 1;
        if self.images.len() >= self.capacity {
            return false;
        }
        match self.policy {
            SelectionPolicy::None => false,
            SelectionPolicy::FirstDistinct {
                min_translation,
                min_rotation,
                min_dy,
            } => {
                if let Some(last) = &self.last {
                    let dt = dist3(&meta.position, &last.position);
                    let dr = rotation_angle(&meta.r, &last.r);
                    let dy = meta
                        .y
                        .iter()
                        .zip(&last.y)
                        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
                    if !(dt >= min_translation || dr >= min_rotation || dy >= min_dy) {
                        return false;
                    }
                }
                let (w, zeta) = w_zeta();
                if !finite(&w, &zeta) {
                    return false;
                }
                self.store(meta, w, zeta);
                true
            }
            SelectionPolicy::Novelty {
                min_gain,
                regularization,
            } => {
                let (w, zeta) = w_zeta();
                if !finite(&w, &zeta) {
                    return false;
                }
                if self.eps == 0.0 {
                    let mut tr = 0.0;
                    for (row, k) in w.iter().zip(&self.k3) {
                        tr += k * row.iter().map(|x| x * x).sum::<f64>();
                    }
                    let eps = regularization * tr / P.max(1) as f64;
                    if !(eps > 0.0 && eps.is_finite()) {
                        return false;
                    }
                    self.eps = eps;
                    for (i, row) in self.pinv.iter_mut().enumerate() {
                        *row = [0.0; P];
                        row[i] = 1.0 / eps;
                    }
                }
                // D W with D = K3^½ (m × P), U = Pε⁻¹ (D W)ᵀ (P × m), G = I + (D W) U.
                let mut dw = w;
                for (row, s) in dw.iter_mut().zip(&self.sqrt_k3) {
                    for x in row.iter_mut() {
                        *x *= s;
                    }
                }
                let mut u = [[0.0; M]; P];
                for (a, urow) in u.iter_mut().enumerate() {
                    let prow = &self.pinv[a];
                    for (i, dwi) in dw.iter().enumerate() {
                        urow[i] = dot(prow, dwi);
                    }
                }
                let mut g = [[0.0; M]; M];
                for i in 0..M {
                    for j in 0..M {
                        let mut acc = if i == j { 1.0 } else { 0.0 };
                        for (a, urow) in u.iter().enumerate() {
                            acc += dw[i][a] * urow[j];
                        }
                        g[i][j] = acc;
                    }
                }
                let Some(l) = cholesky(&g) else { return false };
                let gain: f64 = (0..M).map(|i| 2.0 * l[i][i].ln()).sum();
                if !(gain >= min_gain) {
                    return false;
                }
                // Pε⁻¹ ← Pε⁻¹ − U G⁻¹ Uᵀ; V = U L⁻ᵀ so that U G⁻¹ Uᵀ = V Vᵀ.
                let mut v = u;
                for vrow in v.iter_mut() {
                    // Solve L x = vrow (forward substitution): x = L⁻¹ vrowᵀ.
                    for i in 0..M {
                        let mut s = vrow[i];
                        for k in 0..i {
                            s -= l[i][k] * vrow[k];
                        }
                        vrow[i] = s / l[i][i];
                    }
                }
                for a in 0..P {
                    for b in 0..P {
                        let mut s = 0.0;
                        for i in 0..M {
                            s += v[a][i] * v[b][i];
                        }
                        self.pinv[a][b] -= s;
                    }
                }
                self.store(meta, w, zeta);
                true
            }
        }
    }

    fn store(&mut self, meta: &ImageMeta<M>, w: [[f64; P]; M], zeta: [f64; M]) {
        for (i, wi) in w.iter().enumerate() {
            let k = self.k3[i];
            for a in 0..P {
                let kwa = k * wi[a];
                if kwa == 0.0 {
                    continue;
                }
                let row = &mut self.p[a];
                for (pb, wb) in row.iter_mut().zip(wi) {
                    *pb += kwa * wb;
                }
                self.r[a] += kwa * zeta[i];
            }
        }
        // Within capacity (reserved in `new`): no allocation.
        self.images.push(StoredImage { t: meta.t, w, zeta });
        self.last = Some(*meta);
    }

    /// `out = P θ + r` (the accumulated `Σ_j W_jᵀ K3 e_j`). Cost O(dim θ²), independent
    /// of the number of stored images.
    #[inline]
    pub fn accumulated(&self, theta: &[f64; P], out: &mut [f64; P]) {
        if self.images.is_empty() {
            *out = [0.0; P];
            return;
        }
        for (o, (row, r)) in out.iter_mut().zip(self.p.iter().zip(&self.r)) {
            *o = dot(row, theta) + r;
        }
    }

    /// `Σ_j W_jᵀ K3 (W_j θ + ζ_j)` summed over the stored images (the plain form, cost
    /// O(l m dim θ)); equals [`History::accumulated`] up to rounding.
    pub fn plain_sum(&self, theta: &[f64; P]) -> [f64; P] {
        let mut out = [0.0; P];
        for img in &self.images {
            for i in 0..M {
                let e = dot(&img.w[i], theta) + img.zeta[i];
                for (o, w) in out.iter_mut().zip(&img.w[i]) {
                    *o += w * self.k3[i] * e;
                }
            }
        }
        out
    }

    /// `Σ_j |e_j|²_K3 = θᵀ P θ + 2 rᵀ θ + Σ ζ_jᵀ K3 ζ_j` evaluated directly from the stored
    /// images (diagnostics; O(l m dim θ)).
    pub fn error_norm2(&self, theta: &[f64; P]) -> f64 {
        let mut s = 0.0;
        for img in &self.images {
            for i in 0..M {
                let e = dot(&img.w[i], theta) + img.zeta[i];
                s += self.k3[i] * e * e;
            }
        }
        s
    }

    /// Numerical rank of `P` (eigenvalues above `rel_tol` × the largest): how many
    /// directions of θ the stored images identify (diagnostics; allocates, O(dim θ³)).
    /// With dim θ − rank > 0, θ̂ cannot converge to θ, only `W_j (θ̂ − θ)` to 0 (DESIGN §4).
    pub fn rank(&self, rel_tol: f64) -> usize {
        if self.images.is_empty() || P == 0 {
            return 0;
        }
        let m = nalgebra::DMatrix::from_fn(P, P, |a, b| 0.5 * (self.p[a][b] + self.p[b][a]));
        let ev = m.symmetric_eigenvalues();
        let max = ev.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        ev.iter().filter(|v| **v > rel_tol * max).count()
    }

    /// Largest eigenvalue of `diag(g) P diag(g)` with `g = √gamma_inv` (power iteration,
    /// diagnostics, O(dim θ²) per iteration): the stiffest rate (1/s) of the history term
    /// of the adaptive law `dθ̂/dt = −Γ⁻¹ (… + P θ̂ + r)`. Explicit Euler with step T is
    /// stable for it when `T · rate < 2`.
    pub fn max_rate(&self, gamma_inv: &[f64; P]) -> f64 {
        if self.images.is_empty() || P == 0 {
            return 0.0;
        }
        let g: [f64; P] = gamma_inv.map(|x| x.max(0.0).sqrt());
        let mut x = [1.0 / (P as f64).sqrt(); P];
        let mut lambda = 0.0;
        for _ in 0..200 {
            let mut y = [0.0; P];
            for a in 0..P {
                let mut s = 0.0;
                for b in 0..P {
                    s += self.p[a][b] * g[b] * x[b];
                }
                y[a] = g[a] * s;
            }
            let n = dot(&y, &y).sqrt();
            if !(n > 0.0 && n.is_finite()) {
                return if n.is_finite() { 0.0 } else { f64::INFINITY };
            }
            let l_new = dot(&x, &y);
            for (xa, ya) in x.iter_mut().zip(&y) {
                *xa = ya / n;
            }
            if (l_new - lambda).abs() <= 1e-9 * l_new.abs() {
                return l_new;
            }
            lambda = l_new;
        }
        lambda
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four partial sums: shorter dependency chains than one left-to-right sum.
    let mut s = [0.0; 4];
    let n4 = a.len() / 4 * 4;
    let mut i = 0;
    while i < n4 {
        s[0] += a[i] * b[i];
        s[1] += a[i + 1] * b[i + 1];
        s[2] += a[i + 2] * b[i + 2];
        s[3] += a[i + 3] * b[i + 3];
        i += 4;
    }
    while i < a.len() {
        s[0] += a[i] * b[i];
        i += 1;
    }
    (s[0] + s[1]) + (s[2] + s[3])
}

fn finite<const M: usize, const P: usize>(w: &[[f64; P]; M], zeta: &[f64; M]) -> bool {
    w.iter().flatten().chain(zeta).all(|x| x.is_finite())
}

fn dist3(a: &Vec3, b: &Vec3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Angle (rad) of the relative rotation `aᵀ b`.
fn rotation_angle(a: &Mat3, b: &Mat3) -> f64 {
    let mut tr = 0.0;
    for i in 0..3 {
        for k in 0..3 {
            tr += a[k][i] * b[k][i];
        }
    }
    ((tr - 1.0) * 0.5).clamp(-1.0, 1.0).acos()
}

/// Lower Cholesky factor of a small SPD matrix (nalgebra), by rows; `None` if not
/// positive definite or not finite.
fn cholesky<const M: usize>(g: &[[f64; M]; M]) -> Option<[[f64; M]; M]> {
    if g.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    let ch = nalgebra::Cholesky::new(nalgebra::SMatrix::<f64, M, M>::from_fn(|i, j| g[i][j]))?;
    let l = ch.l();
    Some(std::array::from_fn(|i| std::array::from_fn(|j| l[(i, j)])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(t: f64, x: f64) -> ImageMeta<1> {
        ImageMeta {
            t,
            r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            position: [x, 0.0, 0.0],
            y: [0.0],
        }
    }

    #[test]
    fn accumulated_equals_plain_sum() {
        let mut h = History::<1, 3>::new(
            SelectionPolicy::FirstDistinct {
                min_translation: 0.0,
                min_rotation: 0.0,
                min_dy: 0.0,
            },
            10,
            [0.5],
        );
        for j in 0..5 {
            let f = j as f64;
            h.offer(&meta(f, f), || ([[1.0 + f, -f * f, 0.3]], [f - 2.0]));
        }
        assert_eq!(h.len(), 5);
        let theta = [0.2, -1.0, 3.0];
        let mut acc = [0.0; 3];
        h.accumulated(&theta, &mut acc);
        let plain = h.plain_sum(&theta);
        for k in 0..3 {
            assert!(
                (acc[k] - plain[k]).abs() <= 1e-12 * plain[k].abs().max(1.0),
                "{acc:?} vs {plain:?}"
            );
        }
    }

    #[test]
    fn first_distinct_skips_close_images_and_stops_at_capacity() {
        let mut h = History::<1, 2>::new(
            SelectionPolicy::FirstDistinct {
                min_translation: 0.1,
                min_rotation: 1.0,
                min_dy: 1.0,
            },
            3,
            [1.0],
        );
        let mut stored = 0;
        for j in 0..100 {
            if h.offer(&meta(j as f64, j as f64 * 0.03), || {
                ([[1.0, j as f64]], [0.0])
            }) {
                stored += 1;
            }
        }
        assert_eq!(stored, 3);
        let ts: Vec<f64> = h.images().iter().map(|i| i.t).collect();
        assert_eq!(ts, vec![0.0, 4.0, 8.0]);
    }

    #[test]
    fn novelty_rejects_repeats_and_takes_new_directions() {
        let mut h = History::<1, 4>::new(
            SelectionPolicy::Novelty {
                min_gain: 1.0,
                regularization: 1e-3,
            },
            10,
            [1.0],
        );
        assert!(h.offer(&meta(0.0, 0.0), || ([[1.0, 0.0, 0.0, 0.0]], [0.0])));
        assert!(
            !h.offer(&meta(1.0, 0.0), || ([[1.0, 0.0, 0.0, 0.0]], [0.0])),
            "repeat"
        );
        assert!(
            !h.offer(&meta(2.0, 0.0), || ([[0.5, 0.0, 0.0, 0.0]], [0.0])),
            "same direction, smaller"
        );
        assert!(h.offer(&meta(3.0, 0.0), || ([[1.0, 1.0, 0.0, 0.0]], [0.0])));
        assert!(h.offer(&meta(4.0, 0.0), || ([[0.0, 0.0, 1.0, 0.0]], [0.0])));
        assert!(
            !h.offer(&meta(5.0, 0.0), || ([[0.1, -0.05, 0.1, 0.0]], [0.0])),
            "in the span"
        );
        assert!(
            h.offer(&meta(6.0, 0.0), || ([[0.0, 0.0, 0.0, 0.1]], [0.0])),
            "new direction"
        );
        assert_eq!(h.len(), 4);
        // Pε⁻¹ from Woodbury matches the direct inverse of P + εI on a vector.
        let eps = h.eps;
        let x = [0.3, -0.7, 1.1, 0.2];
        let mut px = [0.0; 4];
        for a in 0..4 {
            px[a] = eps * x[a] + dot(&h.p[a], &x);
        }
        for a in 0..4 {
            let back = dot(&h.pinv[a], &px);
            assert!((back - x[a]).abs() < 1e-9, "{back} vs {}", x[a]);
        }
    }

    #[test]
    fn max_rate_is_largest_eigenvalue() {
        let mut h = History::<1, 2>::new(
            SelectionPolicy::FirstDistinct {
                min_translation: 0.0,
                min_rotation: 0.0,
                min_dy: 0.0,
            },
            4,
            [1.0],
        );
        h.offer(&meta(0.0, 0.0), || ([[2.0, 0.0]], [0.0]));
        h.offer(&meta(1.0, 1.0), || ([[0.0, 1.0]], [0.0]));
        // P = diag(4, 1), Γ⁻¹ = (0.5, 1) → rates 2 and 1.
        let l = h.max_rate(&[0.5, 1.0]);
        assert!((l - 2.0).abs() < 1e-6, "{l}");
    }
}
