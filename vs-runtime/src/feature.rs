//! The interface between generated feature code and the runtime.
//!
//! Every generated feature module implements [`Feature`] on its unit struct
//! `Feature` (e.g. `vs_generated::angle::Feature`). The const parameters are
//! the feature's sizes: `M` rows of y, `P = dim θ`, `L` unknown scalars λ and
//! `S` measured scalars. All arrays are fixed-size; nothing allocates.
//!
//! Conventions (DESIGN §1): `r` is the camera rotation in the base frame (its
//! columns are the camera axes), `t` the camera origin in the base frame (m),
//! `c = rᵀ t`, `k` the intrinsics (pixels), twists are `(v, ω)` in the camera
//! frame, linear part first.

/// 3 × 3 matrix by rows.
pub type Mat3 = [[f64; 3]; 3];
/// 3-vector.
pub type Vec3 = [f64; 3];

/// What the camera sees of a feature at one pose (simulation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation<const M: usize, const S: usize> {
    /// Feature value y.
    pub y: [f64; M],
    /// Measured signals s (e.g. unit directions in the image).
    pub s: [f64; S],
    /// True generalized depths z (for V of eq. 24 and the checks).
    pub z: [f64; M],
    /// Smallest camera depth of the feature's points (m), +∞ if it has none.
    pub min_depth: f64,
    /// Pixel bounding box of the feature's points `[u_min, v_min, u_max, v_max]`
    /// (the empty box `[+∞, +∞, −∞, −∞]` when the feature has no points).
    pub bbox: [f64; 4],
}

/// A generated image feature.
pub trait Feature<const M: usize, const P: usize, const L: usize, const S: usize> {
    /// Feature name (the file name of its definition).
    const NAME: &'static str;
    /// Names of θ's monomials, in θ's order.
    const THETA_NAMES: [&'static str; P];
    /// Names of the λ components, in λ's order.
    const LAMBDA_NAMES: [&'static str; L];
    /// The unknown parameters: (name, kind `point` / `direction` / `line`, offset in λ, length).
    const PARAMS: &'static [(&'static str, &'static str, usize, usize)];
    /// `p` and `z` have no θ-free part, so θ and sθ give the same image: θ is at most
    /// identifiable up to scale, and the controller fixes the scale
    /// ([`crate::controller`], "Scale").
    const HOMOGENEOUS: bool;

    /// True y, measured signals, depths and point pixels at camera pose (r, t).
    fn observe(r: &Mat3, t: &Vec3, k: &Mat3, lambda: &[f64; L]) -> Observation<M, S>;
    /// θ from a guess of λ (the monomial map).
    fn theta_of(lambda: &[f64; L]) -> [f64; P];
    /// Generalized depths `ẑ = η θ + γ`.
    fn z_hat(r: &Mat3, c: &Vec3, k: &Mat3, s: &[f64; S], theta: &[f64; P]) -> [f64; M];
    /// Depth-independent interaction matrix (camera form), `Z ẏ = A_c ξ`.
    fn a_c(
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64; S],
        y: &[f64; M],
        theta: &[f64; P],
    ) -> [[f64; 6]; M];
    /// `∂ẑ_i/∂ξ` (rows of 6).
    fn dz_dxi(r: &Mat3, c: &Vec3, k: &Mat3, s: &[f64; S], theta: &[f64; P]) -> [[f64; 6]; M];
    /// Regressor `Y_c` (6 × P) of eq. 16 in camera form, for error `dy` and gains `b`.
    fn y_c(
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64; S],
        y: &[f64; M],
        dy: &[f64; M],
        b: &[f64; M],
    ) -> [[f64; P]; 6];
    /// `W` (M × P) and `ζ` (M) of eq. 20–21: `e = W θ̂ + ζ`.
    fn w_zeta(
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64; S],
        y: &[f64; M],
    ) -> ([[f64; P]; M], [f64; M]);
}

/// `c = rᵀ t`.
pub fn c_of(r: &Mat3, t: &Vec3) -> Vec3 {
    let mut c = [0.0; 3];
    for (i, ci) in c.iter_mut().enumerate() {
        *ci = r[0][i] * t[0] + r[1][i] * t[1] + r[2][i] * t[2];
    }
    c
}

/// Pixel bounding box and smallest depth of `(u, v, depth)` points.
pub fn bbox_of(points: &[[f64; 3]]) -> (f64, [f64; 4]) {
    let mut min_depth = f64::INFINITY;
    let mut bb: [f64; 4] = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in points {
        min_depth = min_depth.min(p[2]);
        bb[0] = bb[0].min(p[0]);
        bb[1] = bb[1].min(p[1]);
        bb[2] = bb[2].max(p[0]);
        bb[3] = bb[3].max(p[1]);
    }
    (min_depth, bb)
}
