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

use nalgebra::{Cholesky, DMatrix};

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

/// One stored image: time and its error-function coefficients (views into the history's
/// buffers).
#[derive(Clone, Copy, Debug)]
pub struct StoredImage<'a> {
    /// Capture time (s).
    pub t: f64,
    /// `W_j` (m × dim θ, row-major).
    pub w: &'a [f64],
    /// `ζ_j` (m).
    pub zeta: &'a [f64],
}

impl StoredImage<'_> {
    /// Row `i` of `W_j` (dim θ).
    pub fn w_row(&self, i: usize) -> &[f64] {
        let p = self.w.len() / self.zeta.len().max(1);
        &self.w[i * p..(i + 1) * p]
    }
}

/// What the policy needs to know about an offered image besides `W`, `ζ`.
#[derive(Clone, Copy, Debug)]
pub struct ImageMeta<'a> {
    /// Capture time (s).
    pub t: f64,
    /// Camera rotation in the base frame.
    pub r: Mat3,
    /// Camera origin in the base frame (m).
    pub position: Vec3,
    /// Feature value y (m).
    pub y: &'a [f64],
}

/// The last stored image's pose and y (owned copy, for the FirstDistinct policy).
#[derive(Clone, Debug)]
struct LastImage {
    r: Mat3,
    position: Vec3,
    y: Box<[f64]>,
}

/// The image history with the accumulated `P`, `r`. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct History {
    policy: SelectionPolicy,
    capacity: usize,
    m: usize,
    dim: usize,
    k3: Box<[f64]>,
    sqrt_k3: Box<[f64]>,
    /// Stored images: times, `W_j` (m × dim each, row-major, back to back) and `ζ_j`.
    times: Vec<f64>,
    w_store: Box<[f64]>,
    zeta_store: Box<[f64]>,
    /// `P` by rows (dim θ × dim θ).
    p: Box<[f64]>,
    r: Box<[f64]>,
    /// `(P + ε I)⁻¹` for the novelty policy (empty otherwise), by rows.
    pinv: Box<[f64]>,
    eps: f64,
    /// The last stored image (its buffer allocated at construction), once one is.
    last: LastImage,
    have_last: bool,
    offered: usize,
    /// Scratch: the offered image's `W` (m × dim) and `ζ`, `D W`, `U` (dim × m), and the
    /// m × m matrix of the novelty test (nalgebra, factored in place).
    w_new: Box<[f64]>,
    zeta_new: Box<[f64]>,
    dw: Box<[f64]>,
    u: Box<[f64]>,
    g: Option<DMatrix<f64>>,
}

impl History {
    /// An empty history for a feature with `k3.len()` rows and `dim` = dim θ, storing at
    /// most `capacity` images, with image-error gains `k3` (diagonal of K3). Allocates all
    /// buffers now.
    pub fn new(policy: SelectionPolicy, capacity: usize, k3: &[f64], dim: usize) -> Self {
        let capacity = if matches!(policy, SelectionPolicy::None) {
            0
        } else {
            capacity
        };
        let m = k3.len();
        let novelty = matches!(policy, SelectionPolicy::Novelty { .. });
        let zeros = |n: usize| vec![0.0; n].into_boxed_slice();
        Self {
            policy,
            capacity,
            m,
            dim,
            k3: k3.into(),
            sqrt_k3: k3.iter().map(|k| k.max(0.0).sqrt()).collect(),
            times: Vec::with_capacity(capacity),
            w_store: zeros(capacity * m * dim),
            zeta_store: zeros(capacity * m),
            p: zeros(dim * dim),
            r: zeros(dim),
            pinv: zeros(if novelty { dim * dim } else { 0 }),
            eps: 0.0,
            last: LastImage {
                r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                position: [0.0; 3],
                y: zeros(m),
            },
            have_last: false,
            offered: 0,
            w_new: zeros(m * dim),
            zeta_new: zeros(m),
            dw: zeros(if novelty { m * dim } else { 0 }),
            u: zeros(if novelty { dim * m } else { 0 }),
            g: novelty.then(|| DMatrix::zeros(m, m)),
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
    pub fn k3(&self) -> &[f64] {
        &self.k3
    }

    /// dim θ.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Stored image `j` (oldest first), if any.
    pub fn image(&self, j: usize) -> Option<StoredImage<'_>> {
        let t = *self.times.get(j)?;
        let (m, d) = (self.m, self.dim);
        Some(StoredImage {
            t,
            w: &self.w_store[j * m * d..(j + 1) * m * d],
            zeta: &self.zeta_store[j * m..(j + 1) * m],
        })
    }

    /// The stored images, oldest first.
    pub fn images(&self) -> impl ExactSizeIterator<Item = StoredImage<'_>> + '_ {
        let (m, d) = (self.m, self.dim);
        self.times
            .iter()
            .enumerate()
            .map(move |(j, &t)| StoredImage {
                t,
                w: &self.w_store[j * m * d..(j + 1) * m * d],
                zeta: &self.zeta_store[j * m..(j + 1) * m],
            })
    }

    /// Number of stored images.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when no image is stored.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Number of images offered so far.
    pub fn offered(&self) -> usize {
        self.offered
    }

    /// Row `a` of `P = Σ W_jᵀ K3 W_j` (dim θ).
    pub fn p_row(&self, a: usize) -> &[f64] {
        &self.p[a * self.dim..(a + 1) * self.dim]
    }

    /// `P = Σ W_jᵀ K3 W_j`, by rows (dim θ × dim θ, row-major).
    pub fn p_matrix(&self) -> &[f64] {
        &self.p
    }

    /// `r = Σ W_jᵀ K3 ζ_j`.
    pub fn r_vector(&self) -> &[f64] {
        &self.r
    }

    /// Offers an image; `w_zeta(w, zeta)` writes its `W` (m × dim θ, row-major) and `ζ`
    /// (called only when the policy needs them). Returns whether the image was stored.
    /// Non-finite `W`, `ζ` are never stored. Never allocates.
    pub fn offer(
        &mut self,
        meta: &ImageMeta<'_>,
        w_zeta: impl FnOnce(&mut [f64], &mut [f64]),
    ) -> bool {
        self.offered += 1;
        if self.times.len() >= self.capacity {
            return false;
        }
        let (m, d) = (self.m, self.dim);
        match self.policy {
            SelectionPolicy::None => false,
            SelectionPolicy::FirstDistinct {
                min_translation,
                min_rotation,
                min_dy,
            } => {
                if self.have_last {
                    let last = &self.last;
                    let dt = dist3(&meta.position, &last.position);
                    let dr = rotation_angle(&meta.r, &last.r);
                    let dy = meta
                        .y
                        .iter()
                        .zip(last.y.iter())
                        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
                    if !(dt >= min_translation || dr >= min_rotation || dy >= min_dy) {
                        return false;
                    }
                }
                w_zeta(&mut self.w_new, &mut self.zeta_new);
                if !finite(&self.w_new, &self.zeta_new) {
                    return false;
                }
                self.store(meta);
                true
            }
            SelectionPolicy::Novelty {
                min_gain,
                regularization,
            } => {
                w_zeta(&mut self.w_new, &mut self.zeta_new);
                if !finite(&self.w_new, &self.zeta_new) {
                    return false;
                }
                if self.eps == 0.0 {
                    let mut tr = 0.0;
                    for (i, k) in self.k3.iter().enumerate() {
                        tr += k * self.w_new[i * d..(i + 1) * d]
                            .iter()
                            .map(|x| x * x)
                            .sum::<f64>();
                    }
                    let eps = regularization * tr / d.max(1) as f64;
                    if !(eps > 0.0 && eps.is_finite()) {
                        return false;
                    }
                    self.eps = eps;
                    self.pinv.fill(0.0);
                    for i in 0..d {
                        self.pinv[i * d + i] = 1.0 / eps;
                    }
                }
                // D W with D = K3^½ (m × dim), U = Pε⁻¹ (D W)ᵀ (dim × m), G = I + (D W) U.
                for i in 0..m {
                    let s = self.sqrt_k3[i];
                    for a in 0..d {
                        self.dw[i * d + a] = self.w_new[i * d + a] * s;
                    }
                }
                for a in 0..d {
                    let prow = &self.pinv[a * d..(a + 1) * d];
                    for i in 0..m {
                        self.u[a * m + i] = dot(prow, &self.dw[i * d..(i + 1) * d]);
                    }
                }
                let Some(mut g) = self.g.take() else {
                    return false;
                };
                for i in 0..m {
                    for j in 0..m {
                        let mut acc = if i == j { 1.0 } else { 0.0 };
                        for a in 0..d {
                            acc += self.dw[i * d + a] * self.u[a * m + j];
                        }
                        g[(i, j)] = acc;
                    }
                }
                // In place (the buffer is kept); a factor with a non-positive or
                // non-finite diagonal means G is not positive definite.
                let ch = Cholesky::new_unchecked(g);
                let l = ch.l_dirty();
                let pd = (0..m).all(|i| l[(i, i)] > 0.0 && l[(i, i)].is_finite());
                let gain: f64 = (0..m).map(|i| 2.0 * l[(i, i)].ln()).sum();
                if !(pd && gain >= min_gain) {
                    self.g = Some(ch.unpack_dirty());
                    return false;
                }
                // Pε⁻¹ ← Pε⁻¹ − U G⁻¹ Uᵀ; V = U L⁻ᵀ so that U G⁻¹ Uᵀ = V Vᵀ (V in U's buffer).
                for a in 0..d {
                    let vrow = &mut self.u[a * m..(a + 1) * m];
                    // Solve L x = vrow (forward substitution): x = L⁻¹ vrowᵀ.
                    for i in 0..m {
                        let mut s = vrow[i];
                        for k in 0..i {
                            s -= l[(i, k)] * vrow[k];
                        }
                        vrow[i] = s / l[(i, i)];
                    }
                }
                self.g = Some(ch.unpack_dirty());
                for a in 0..d {
                    for b in 0..d {
                        let mut s = 0.0;
                        for i in 0..m {
                            s += self.u[a * m + i] * self.u[b * m + i];
                        }
                        self.pinv[a * d + b] -= s;
                    }
                }
                self.store(meta);
                true
            }
        }
    }

    /// Stores the image in `w_new`, `zeta_new` (within capacity: no allocation).
    fn store(&mut self, meta: &ImageMeta<'_>) {
        let (m, d) = (self.m, self.dim);
        for i in 0..m {
            let k = self.k3[i];
            let wi = &self.w_new[i * d..(i + 1) * d];
            for a in 0..d {
                let kwa = k * wi[a];
                if kwa == 0.0 {
                    continue;
                }
                let row = &mut self.p[a * d..(a + 1) * d];
                for (pb, wb) in row.iter_mut().zip(wi) {
                    *pb += kwa * wb;
                }
                self.r[a] += kwa * self.zeta_new[i];
            }
        }
        let j = self.times.len();
        self.w_store[j * m * d..(j + 1) * m * d].copy_from_slice(&self.w_new);
        self.zeta_store[j * m..(j + 1) * m].copy_from_slice(&self.zeta_new);
        self.times.push(meta.t);
        self.last.r = meta.r;
        self.last.position = meta.position;
        self.last.y.copy_from_slice(meta.y);
        self.have_last = true;
    }

    /// `out = P θ + r` (the accumulated `Σ_j W_jᵀ K3 e_j`). Cost O(dim θ²), independent
    /// of the number of stored images.
    #[inline]
    pub fn accumulated(&self, theta: &[f64], out: &mut [f64]) {
        if self.times.is_empty() {
            out.fill(0.0);
            return;
        }
        let d = self.dim;
        for (a, (o, r)) in out.iter_mut().zip(self.r.iter()).enumerate() {
            *o = dot(&self.p[a * d..(a + 1) * d], theta) + r;
        }
    }

    /// `Σ_j W_jᵀ K3 (W_j θ + ζ_j)` summed over the stored images (the plain form, cost
    /// O(l m dim θ)); equals [`History::accumulated`] up to rounding. Allocates its result.
    pub fn plain_sum(&self, theta: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim];
        for img in self.images() {
            for i in 0..self.m {
                let wi = img.w_row(i);
                let e = dot(wi, theta) + img.zeta[i];
                for (o, w) in out.iter_mut().zip(wi) {
                    *o += w * self.k3[i] * e;
                }
            }
        }
        out
    }

    /// `Σ_j |e_j|²_K3 = θᵀ P θ + 2 rᵀ θ + Σ ζ_jᵀ K3 ζ_j` evaluated directly from the stored
    /// images (diagnostics; O(l m dim θ)).
    pub fn error_norm2(&self, theta: &[f64]) -> f64 {
        let mut s = 0.0;
        for img in self.images() {
            for i in 0..self.m {
                let e = dot(img.w_row(i), theta) + img.zeta[i];
                s += self.k3[i] * e * e;
            }
        }
        s
    }

    /// Numerical rank of `P` (eigenvalues above `rel_tol` × the largest): how many
    /// directions of θ the stored images identify (diagnostics; allocates, O(dim θ³)).
    /// With dim θ − rank > 0, θ̂ cannot converge to θ, only `W_j (θ̂ − θ)` to 0 (DESIGN §4).
    pub fn rank(&self, rel_tol: f64) -> usize {
        let d = self.dim;
        if self.times.is_empty() || d == 0 {
            return 0;
        }
        let m = DMatrix::from_fn(d, d, |a, b| 0.5 * (self.p[a * d + b] + self.p[b * d + a]));
        let ev = m.symmetric_eigenvalues();
        let max = ev.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        ev.iter().filter(|v| **v > rel_tol * max).count()
    }

    /// Largest eigenvalue of `diag(g) P diag(g)` with `g = √gamma_inv` (power iteration,
    /// diagnostics, O(dim θ²) per iteration; allocates): the stiffest rate (1/s) of the
    /// history term of the adaptive law `dθ̂/dt = −Γ⁻¹ (… + P θ̂ + r)`. Explicit Euler with
    /// step T is stable for it when `T · rate < 2`.
    pub fn max_rate(&self, gamma_inv: &[f64]) -> f64 {
        let d = self.dim;
        if self.times.is_empty() || d == 0 {
            return 0.0;
        }
        let g: Vec<f64> = gamma_inv.iter().map(|x| x.max(0.0).sqrt()).collect();
        let mut x = vec![1.0 / (d as f64).sqrt(); d];
        let mut y = vec![0.0; d];
        let mut lambda = 0.0;
        for _ in 0..200 {
            for a in 0..d {
                let mut s = 0.0;
                for b in 0..d {
                    s += self.p[a * d + b] * g[b] * x[b];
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

fn finite(w: &[f64], zeta: &[f64]) -> bool {
    w.iter().chain(zeta).all(|x| x.is_finite())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(t: f64, x: f64) -> ImageMeta<'static> {
        ImageMeta {
            t,
            r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            position: [x, 0.0, 0.0],
            y: &[0.0],
        }
    }

    /// A `w_zeta` callback writing fixed values.
    fn wz<const P: usize>(w: [f64; P], z: f64) -> impl FnOnce(&mut [f64], &mut [f64]) {
        move |wo, zo| {
            wo.copy_from_slice(&w);
            zo[0] = z;
        }
    }

    #[test]
    fn accumulated_equals_plain_sum() {
        let mut h = History::new(
            SelectionPolicy::FirstDistinct {
                min_translation: 0.0,
                min_rotation: 0.0,
                min_dy: 0.0,
            },
            10,
            &[0.5],
            3,
        );
        for j in 0..5 {
            let f = j as f64;
            h.offer(&meta(f, f), wz([1.0 + f, -f * f, 0.3], f - 2.0));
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
        let mut h = History::new(
            SelectionPolicy::FirstDistinct {
                min_translation: 0.1,
                min_rotation: 1.0,
                min_dy: 1.0,
            },
            3,
            &[1.0],
            2,
        );
        let mut stored = 0;
        for j in 0..100 {
            if h.offer(&meta(j as f64, j as f64 * 0.03), wz([1.0, j as f64], 0.0)) {
                stored += 1;
            }
        }
        assert_eq!(stored, 3);
        let ts: Vec<f64> = h.images().map(|i| i.t).collect();
        assert_eq!(ts, vec![0.0, 4.0, 8.0]);
    }

    #[test]
    fn novelty_rejects_repeats_and_takes_new_directions() {
        let mut h = History::new(
            SelectionPolicy::Novelty {
                min_gain: 1.0,
                regularization: 1e-3,
            },
            10,
            &[1.0],
            4,
        );
        assert!(h.offer(&meta(0.0, 0.0), wz([1.0, 0.0, 0.0, 0.0], 0.0)));
        assert!(
            !h.offer(&meta(1.0, 0.0), wz([1.0, 0.0, 0.0, 0.0], 0.0)),
            "repeat"
        );
        assert!(
            !h.offer(&meta(2.0, 0.0), wz([0.5, 0.0, 0.0, 0.0], 0.0)),
            "same direction, smaller"
        );
        assert!(h.offer(&meta(3.0, 0.0), wz([1.0, 1.0, 0.0, 0.0], 0.0)));
        assert!(h.offer(&meta(4.0, 0.0), wz([0.0, 0.0, 1.0, 0.0], 0.0)));
        assert!(
            !h.offer(&meta(5.0, 0.0), wz([0.1, -0.05, 0.1, 0.0], 0.0)),
            "in the span"
        );
        assert!(
            h.offer(&meta(6.0, 0.0), wz([0.0, 0.0, 0.0, 0.1], 0.0)),
            "new direction"
        );
        assert_eq!(h.len(), 4);
        // Pε⁻¹ from Woodbury matches the direct inverse of P + εI on a vector.
        let eps = h.eps;
        let x = [0.3, -0.7, 1.1, 0.2];
        let mut px = [0.0; 4];
        for a in 0..4 {
            px[a] = eps * x[a] + dot(h.p_row(a), &x);
        }
        for a in 0..4 {
            let back = dot(&h.pinv[a * 4..(a + 1) * 4], &px);
            assert!((back - x[a]).abs() < 1e-9, "{back} vs {}", x[a]);
        }
    }

    #[test]
    fn max_rate_is_largest_eigenvalue() {
        let mut h = History::new(
            SelectionPolicy::FirstDistinct {
                min_translation: 0.0,
                min_rotation: 0.0,
                min_dy: 0.0,
            },
            4,
            &[1.0],
            2,
        );
        h.offer(&meta(0.0, 0.0), wz([2.0, 0.0], 0.0));
        h.offer(&meta(1.0, 1.0), wz([0.0, 1.0], 0.0));
        // P = diag(4, 1), Γ⁻¹ = (0.5, 1) → rates 2 and 1.
        let l = h.max_rate(&[0.5, 1.0]);
        assert!((l - 2.0).abs() < 1e-6, "{l}");
    }
}
