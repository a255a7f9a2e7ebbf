//! Spatial algebra on fixed-size nalgebra types (crate-private).
//!
//! Conventions (Pinocchio's): spatial motion vectors are `[v; ω]` (linear part
//! first), spatial force vectors `[f; n]`. A motion vector "at" a frame is the
//! velocity of the point at that frame's origin plus the angular velocity, both
//! in that frame's axes; all algorithms of [`super::Robot`] work in the base
//! frame (origin and axes of the URDF root link).
//!
//! The hot paths use [`Sv`] (a spatial vector as two `Vector3`) and [`ComInertia`]
//! (mass, centre of mass, 3×3 rotational inertia about it) instead of 6×6
//! matrices; [`Inertia`] (about a frame's origin) serves the composite inertias of
//! the CRBA, and the `Vector6` / `Matrix6` forms remain for the Coriolis-matrix
//! construction and the tests. `ArtInertia` (articulated-body inertia, three 3×3
//! blocks) exists for the test-only articulated-body algorithm.

use std::ops::{Add, AddAssign, Mul, Sub};

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// Rigid transform `x_parent = r · x_child + p` (rotation matrix, translation in m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pose {
    pub r: Matrix3<f64>,
    pub p: Vector3<f64>,
}

impl Pose {
    pub fn identity() -> Self {
        Pose {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) · Ry(pitch) · Rx(roll)` (fixed axes).
    #[cfg_attr(not(feature = "urdf"), allow(dead_code))]
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        #[rustfmt::skip]
        let r = Matrix3::new(
            cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp,     cp * sr,                cp * cr,
        );
        Pose {
            r,
            p: Vector3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// `self ∘ other` (apply `other` first, then `self`).
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            r: mul3(&self.r, &other.r),
            p: mulv3(&self.r, &other.p) + self.p,
        }
    }

    pub fn from_isometry(iso: &Isometry3<f64>) -> Pose {
        Pose {
            r: iso.rotation.to_rotation_matrix().into_inner(),
            p: iso.translation.vector,
        }
    }

    #[inline]
    pub fn to_isometry(self) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.r));
        Isometry3::from_parts(Translation3::from(self.p), rot)
    }
}

/// `a · b` for 3×3 matrices, unrolled (nalgebra's generic product is not inlined).
#[inline(always)]
pub(crate) fn mul3(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)])
}

/// `a · v`, unrolled.
#[inline(always)]
pub(crate) fn mulv3(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        a[(0, 0)] * v.x + a[(0, 1)] * v.y + a[(0, 2)] * v.z,
        a[(1, 0)] * v.x + a[(1, 1)] * v.y + a[(1, 2)] * v.z,
        a[(2, 0)] * v.x + a[(2, 1)] * v.y + a[(2, 2)] * v.z,
    )
}

/// `aᵀ · v`, unrolled.
#[inline(always)]
pub(crate) fn mulv3_t(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        a[(0, 0)] * v.x + a[(1, 0)] * v.y + a[(2, 0)] * v.z,
        a[(0, 1)] * v.x + a[(1, 1)] * v.y + a[(2, 1)] * v.z,
        a[(0, 2)] * v.x + a[(1, 2)] * v.y + a[(2, 2)] * v.z,
    )
}

/// Rotation matrix of angle `angle` (rad) about the unit axis `a` (Rodrigues).
#[cfg(test)]
pub(crate) fn axis_angle(a: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    axis_angle_sc(a, s, c)
}

/// Rotation matrix about the unit axis `a` by the angle whose sine and cosine are
/// `s`, `c` (Rodrigues).
#[inline]
pub(crate) fn axis_angle_sc(a: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let t = 1.0 - c;
    let (x, y, z) = (a.x, a.y, a.z);
    #[rustfmt::skip]
    let m = Matrix3::new(
        t * x * x + c,     t * x * y - s * z, t * x * z + s * y,
        t * x * y + s * z, t * y * y + c,     t * y * z - s * x,
        t * x * z - s * y, t * y * z + s * x, t * z * z + c,
    );
    m
}

#[inline]
pub(crate) fn lin(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

#[inline]
pub(crate) fn ang(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

#[inline]
pub(crate) fn join(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Motion cross product `v ×ₘ m` (`[v; ω] × [u; η] = [ω×u + v×η; ω×η]`).
#[inline]
pub(crate) fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (vl, va) = (lin(v), ang(v));
    let (ml, ma) = (lin(m), ang(m));
    join(&(va.cross(&ml) + vl.cross(&ma)), &va.cross(&ma))
}

/// Force cross product `v ×* f` (`[v; ω] ×* [f; n] = [ω×f; ω×n + v×f]`).
#[cfg(test)]
pub(crate) fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (vl, va) = (lin(v), ang(v));
    let (fl, fa) = (lin(f), ang(f));
    join(&va.cross(&fl), &(va.cross(&fa) + vl.cross(&fl)))
}

#[inline]
fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    a.cross_matrix()
}

/// Matrix of `m ↦ v ×ₘ m`.
pub(crate) fn crm(v: &Vector6<f64>) -> Matrix6<f64> {
    let (sv, sw) = (skew(&lin(v)), skew(&ang(v)));
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&sw);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&sv);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&sw);
    out
}

/// Matrix of `f ↦ v ×* f` (= `−crm(v)ᵀ`).
pub(crate) fn crf(v: &Vector6<f64>) -> Matrix6<f64> {
    let (sv, sw) = (skew(&lin(v)), skew(&ang(v)));
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&sw);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&sv);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&sw);
    out
}

/// Matrix of `m ↦ m ×* h` for a fixed force `h` (skew-symmetric).
pub(crate) fn crf_bar(h: &Vector6<f64>) -> Matrix6<f64> {
    let (sl, sa) = (skew(&lin(h)), skew(&ang(h)));
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sl));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-sl));
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-sa));
    out
}

/// Spatial inertia about a frame's origin, in that frame's axes:
/// mass `m` (kg), first moment `h = m c` (kg·m, `c` the centre of mass) and
/// rotational inertia `i` about the origin (kg·m²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Inertia {
    pub m: f64,
    pub h: Vector3<f64>,
    pub i: Matrix3<f64>,
}

impl Inertia {
    #[inline(always)]
    pub fn zero() -> Self {
        Inertia {
            m: 0.0,
            h: Vector3::zeros(),
            i: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass `c` and rotational inertia `ic` about `c` (parallel axes).
    #[cfg(test)]
    pub fn from_com(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Self {
        Inertia {
            m,
            h: c * m,
            i: ic + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m,
        }
    }

    /// The same inertia expressed in the parent frame, `pose` being the child frame in the parent.
    #[cfg(test)]
    pub fn transformed(&self, pose: &Pose) -> Inertia {
        let r = &pose.r;
        let p = &pose.p;
        let m = self.m;
        let hr = mulv3(r, &self.h);
        // Ī' = R Ī Rᵀ + 2(p·w) I − (w pᵀ + p wᵀ), w = h' + (m/2) p, h' = R h (parallel
        // axes: the first-moment and mass terms of the shift from the child origin to the
        // parent origin). Symmetric: the six upper entries are computed and mirrored.
        let t = mul3(r, &self.i);
        let w = hr + p * (0.5 * m);
        let d = 2.0 * p.dot(&w);
        let e = |a: usize, b: usize| {
            let rot = t[(a, 0)] * r[(b, 0)] + t[(a, 1)] * r[(b, 1)] + t[(a, 2)] * r[(b, 2)];
            rot - (w[a] * p[b] + p[a] * w[b])
        };
        let (i01, i02, i12) = (e(0, 1), e(0, 2), e(1, 2));
        #[rustfmt::skip]
        let i = Matrix3::new(
            e(0, 0) + d, i01,         i02,
            i01,         e(1, 1) + d, i12,
            i02,         i12,         e(2, 2) + d,
        );
        Inertia {
            m,
            h: hr + p * m,
            i,
        }
    }

    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            h: self.h + o.h,
            i: self.i + o.i,
        }
    }

    /// `I · [v; ω] = [m v − h×ω; h×v + Ī ω]` (momentum of the motion).
    #[inline]
    pub fn mul(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let (vl, va) = (lin(v), ang(v));
        join(
            &(vl * self.m - self.h.cross(&va)),
            &(self.h.cross(&vl) + mulv3(&self.i, &va)),
        )
    }

    /// `I · v` for a spatial vector: `[m v − h×ω; h×v + Ī ω]`.
    #[inline(always)]
    pub fn mul_sv(&self, v: &Sv) -> Sv {
        Sv {
            l: v.l * self.m - self.h.cross(&v.a),
            a: self.h.cross(&v.l) + mulv3(&self.i, &v.a),
        }
    }

    /// The 6×6 matrix (rows/columns `[linear; angular]`).
    pub fn matrix(&self) -> Matrix6<f64> {
        let sh = skew(&self.h);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.m));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sh));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&sh);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.i);
        out
    }
}

/// Spatial vector `[l; a]` as two 3-vectors: a motion `[v; ω]` (linear velocity of
/// the point at the frame origin, angular velocity) or a force `[f; n]` (force,
/// moment about the frame origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Sv {
    /// Linear part (m/s, m/s², N, ...).
    pub l: Vector3<f64>,
    /// Angular part (rad/s, rad/s², N·m, ...).
    pub a: Vector3<f64>,
}

impl Sv {
    #[inline(always)]
    pub fn zero() -> Self {
        Sv {
            l: Vector3::zeros(),
            a: Vector3::zeros(),
        }
    }

    #[inline(always)]
    pub fn to_vector6(self) -> Vector6<f64> {
        join(&self.l, &self.a)
    }

    /// Pairing `self · o` (power of a force on a motion, or plain dot product).
    #[inline(always)]
    pub fn dot(&self, o: &Sv) -> f64 {
        self.l.dot(&o.l) + self.a.dot(&o.a)
    }

    /// Motion cross product `self ×ₘ m` (`[v; ω] × [u; η] = [ω×u + v×η; ω×η]`).
    #[inline(always)]
    pub fn cross_motion(&self, m: &Sv) -> Sv {
        Sv {
            l: self.a.cross(&m.l) + self.l.cross(&m.a),
            a: self.a.cross(&m.a),
        }
    }
}

impl Add for Sv {
    type Output = Sv;
    #[inline(always)]
    fn add(self, o: Sv) -> Sv {
        Sv {
            l: self.l + o.l,
            a: self.a + o.a,
        }
    }
}

impl Sub for Sv {
    type Output = Sv;
    #[inline(always)]
    fn sub(self, o: Sv) -> Sv {
        Sv {
            l: self.l - o.l,
            a: self.a - o.a,
        }
    }
}

impl AddAssign for Sv {
    #[inline(always)]
    fn add_assign(&mut self, o: Sv) {
        self.l += o.l;
        self.a += o.a;
    }
}

impl Mul<f64> for Sv {
    type Output = Sv;
    #[inline(always)]
    fn mul(self, k: f64) -> Sv {
        Sv {
            l: self.l * k,
            a: self.a * k,
        }
    }
}

/// Articulated-body inertia: a symmetric 6×6 `[[m, hᵀ], [h, j]]` (rows/columns
/// `[linear; angular]`, about a frame's origin, in its axes) as three 3×3 blocks.
/// `m` and `j` are symmetric; a rigid [`Inertia`] is `m = mass·1`, `h = [first moment]×`,
/// `j = Ī`. Used by the articulated-body algorithm, where rank-one updates make the
/// inertia general.
#[cfg(test)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ArtInertia {
    /// Linear–linear block (kg).
    pub m: Matrix3<f64>,
    /// Angular–linear block: moment from linear motion (kg·m).
    pub h: Matrix3<f64>,
    /// Angular–angular block (kg·m²).
    pub j: Matrix3<f64>,
}

#[cfg(test)]
impl ArtInertia {
    #[inline(always)]
    pub fn zero() -> Self {
        ArtInertia {
            m: Matrix3::zeros(),
            h: Matrix3::zeros(),
            j: Matrix3::zeros(),
        }
    }

    /// `self += b` for a rigid body (its spatial inertia about the origin,
    /// [`ComInertia::about_origin`], added block by block).
    #[inline(always)]
    pub fn add_body(&mut self, b: &ComInertia) {
        let h = b.c * b.m;
        let hc = h.dot(&b.c);
        for k in 0..3 {
            self.m[(k, k)] += b.m;
        }
        self.h[(1, 0)] += h.z;
        self.h[(2, 0)] -= h.y;
        self.h[(0, 1)] -= h.z;
        self.h[(2, 1)] += h.x;
        self.h[(0, 2)] += h.y;
        self.h[(1, 2)] -= h.x;
        for c in 0..3 {
            for r in 0..=c {
                let diag = if r == c { hc } else { 0.0 };
                self.j[(r, c)] += b.ic[(r, c)] + diag - h[r] * b.c[c];
            }
        }
        for c in 0..3 {
            for r in c + 1..3 {
                self.j[(r, c)] = self.j[(c, r)];
            }
        }
    }

    /// `self += i` for a rigid inertia.
    pub fn add_rigid(&mut self, i: &Inertia) {
        for k in 0..3 {
            self.m[(k, k)] += i.m;
        }
        let h = &i.h;
        self.h[(1, 0)] += h.z;
        self.h[(2, 0)] -= h.y;
        self.h[(0, 1)] -= h.z;
        self.h[(2, 1)] += h.x;
        self.h[(0, 2)] += h.y;
        self.h[(1, 2)] -= h.x;
        self.j += i.i;
    }

    /// `self · v = [m v_l + hᵀ v_a; h v_l + j v_a]`.
    #[inline(always)]
    pub fn mul(&self, v: &Sv) -> Sv {
        Sv {
            l: mulv3(&self.m, &v.l) + mulv3_t(&self.h, &v.a),
            a: mulv3(&self.h, &v.l) + mulv3(&self.j, &v.a),
        }
    }

    /// `self −= x uᵀ` for `x = k u` (a symmetric rank-one update; only the upper halves
    /// of the symmetric blocks are computed, then mirrored).
    #[inline(always)]
    pub fn sub_outer(&mut self, x: &Sv, u: &Sv) {
        for c in 0..3 {
            for r in 0..3 {
                self.h[(r, c)] -= x.a[r] * u.l[c];
            }
            for r in 0..=c {
                self.m[(r, c)] -= x.l[r] * u.l[c];
                self.j[(r, c)] -= x.a[r] * u.a[c];
            }
        }
        for c in 0..3 {
            for r in c + 1..3 {
                self.m[(r, c)] = self.m[(c, r)];
                self.j[(r, c)] = self.j[(c, r)];
            }
        }
    }
}

/// Rigid-body inertia in centre-of-mass form, in some frame's axes: mass `m` (kg),
/// centre of mass `c` (m, from that frame's origin) and rotational inertia `ic` about
/// the centre of mass (kg·m², symmetric). The form the URDF gives and the cheapest
/// to move between frames (a rotation of `ic` and an affine map of `c`); the
/// Newton–Euler equations in this form ([`ComInertia::force`]) need fewer products
/// than the spatial inertia about the origin ([`Inertia`], [`ComInertia::about_origin`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ComInertia {
    pub m: f64,
    pub c: Vector3<f64>,
    pub ic: Matrix3<f64>,
    /// `ic` is diagonal (off-diagonal entries exactly zero): cheaper rotation.
    pub diag: bool,
}

impl ComInertia {
    #[inline(always)]
    pub fn zero() -> Self {
        ComInertia {
            m: 0.0,
            c: Vector3::zeros(),
            ic: Matrix3::zeros(),
            diag: true,
        }
    }

    pub fn new(m: f64, c: Vector3<f64>, ic: Matrix3<f64>) -> Self {
        let diag = (0..3).all(|a| (0..3).all(|b| a == b || ic[(a, b)] == 0.0));
        ComInertia { m, c, ic, diag }
    }

    /// True when the mass or the rotational inertia is non-zero.
    #[cfg_attr(not(feature = "urdf"), allow(dead_code))]
    pub fn is_nonzero(&self) -> bool {
        self.m != 0.0 || self.ic.iter().any(|x| *x != 0.0)
    }

    /// The same inertia expressed in the parent frame, `pose` being the child frame in
    /// the parent: `c' = R c + p`, `ic' = R ic Rᵀ` (symmetric: the six upper entries are
    /// computed and mirrored).
    #[inline(always)]
    pub fn transformed(&self, pose: &Pose) -> ComInertia {
        let r = &pose.r;
        // t = R · ic (only its rows are needed).
        let t = if self.diag {
            let d = Vector3::new(self.ic[(0, 0)], self.ic[(1, 1)], self.ic[(2, 2)]);
            Matrix3::from_fn(|a, b| r[(a, b)] * d[b])
        } else {
            mul3(r, &self.ic)
        };
        let e = |a: usize, b: usize| {
            t[(a, 0)] * r[(b, 0)] + t[(a, 1)] * r[(b, 1)] + t[(a, 2)] * r[(b, 2)]
        };
        let (i01, i02, i12) = (e(0, 1), e(0, 2), e(1, 2));
        #[rustfmt::skip]
        let ic = Matrix3::new(
            e(0, 0), i01,     i02,
            i01,     e(1, 1), i12,
            i02,     i12,     e(2, 2),
        );
        ComInertia {
            m: self.m,
            c: mulv3(r, &self.c) + pose.p,
            ic,
            diag: false,
        }
    }

    /// The combined inertia of two bodies rigidly joined (same frame).
    #[cfg_attr(not(feature = "urdf"), allow(dead_code))]
    pub fn merge(&self, o: &ComInertia) -> ComInertia {
        if !o.is_nonzero() {
            return *self;
        }
        if !self.is_nonzero() {
            return *o;
        }
        let m = self.m + o.m;
        let c = if m > 0.0 {
            (self.c * self.m + o.c * o.m) / m
        } else {
            Vector3::zeros()
        };
        let shift = |b: &ComInertia| {
            let d = b.c - c;
            (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.m
        };
        ComInertia::new(m, c, self.ic + o.ic + shift(self) + shift(o))
    }

    /// The spatial inertia about the frame's origin: `h = m c`,
    /// `Ī = ic + m (|c|² 1 − c cᵀ)` (parallel axes).
    #[inline(always)]
    pub fn about_origin(&self) -> Inertia {
        let h = self.c * self.m;
        let hc = h.dot(&self.c);
        let e = |a: usize, b: usize| {
            let diag = if a == b { hc } else { 0.0 };
            self.ic[(a, b)] + diag - h[a] * self.c[b]
        };
        let (i01, i02, i12) = (e(0, 1), e(0, 2), e(1, 2));
        #[rustfmt::skip]
        let i = Matrix3::new(
            e(0, 0), i01,     i02,
            i01,     e(1, 1), i12,
            i02,     i12,     e(2, 2),
        );
        Inertia { m: self.m, h, i }
    }

    /// Newton–Euler: the spatial force `[F; n]` (about the frame origin) that gives the
    /// body the spatial acceleration `a` at the spatial velocity `v` (`I a + v ×* I v`):
    /// `F = m a_c`, `a_c = a_O + ω̇ × c + ω × (v_O + ω × c)` (the classical acceleration of
    /// the centre of mass), `n = c × F + ic ω̇ + ω × ic ω`.
    #[inline(always)]
    pub fn force(&self, v: &Sv, a: &Sv) -> Sv {
        let w = &v.a;
        let vc = v.l + w.cross(&self.c);
        let ac = a.l + a.a.cross(&self.c) + w.cross(&vc);
        let f = ac * self.m;
        let n = self.c.cross(&f) + mulv3(&self.ic, &a.a) + w.cross(&mulv3(&self.ic, w));
        Sv { l: f, a: n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rand6(seed: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| (seed * (i as f64 + 1.3)).sin())
    }

    #[test]
    fn cross_matrices_match_vector_forms() {
        let (v, m) = (rand6(0.7), rand6(1.9));
        assert!((crm(&v) * m - cross_motion(&v, &m)).norm() < 1e-14);
        assert!((crf(&v) * m - cross_force(&v, &m)).norm() < 1e-14);
        assert!((crf(&v) + crm(&v).transpose()).norm() < 1e-15);
        assert!((crf_bar(&m) * v - cross_force(&v, &m)).norm() < 1e-14);
        let b = crf_bar(&m);
        assert!((b + b.transpose()).norm() < 1e-15);
    }

    #[test]
    fn inertia_transform_matches_matrix_congruence() {
        let ic = Matrix3::new(0.3, 0.01, 0.02, 0.01, 0.2, 0.03, 0.02, 0.03, 0.1);
        let body = Inertia::from_com(2.5, &Vector3::new(0.1, -0.2, 0.3), &ic);
        let pose = Pose::from_xyz_rpy([0.4, 0.5, -0.6], [0.3, -0.7, 1.1]);
        let world = body.transformed(&pose);
        // X* I X⁻¹ with the motion transform X (child → parent) = [[R, [p]×R], [0, R]].
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&pose.r);
        x.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(pose.p.cross_matrix() * pose.r));
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&pose.r);
        let xinv = x.try_inverse().unwrap();
        let expected = xinv.transpose() * body.matrix() * xinv;
        assert!((world.matrix() - expected).norm() < 1e-13);
        let v = rand6(2.1);
        assert!((world.mul(&v) - world.matrix() * v).norm() < 1e-13);
    }

    #[test]
    fn com_form_matches_origin_form() {
        let ic = Matrix3::new(0.3, 0.01, 0.02, 0.01, 0.2, 0.03, 0.02, 0.03, 0.1);
        let c = Vector3::new(0.1, -0.2, 0.3);
        let pose = Pose::from_xyz_rpy([0.4, 0.5, -0.6], [0.3, -0.7, 1.1]);
        for ic in [ic, Matrix3::from_diagonal(&Vector3::new(0.3, 0.2, 0.1))] {
            let com = ComInertia::new(2.5, c, ic);
            let origin = Inertia::from_com(2.5, &c, &ic);
            assert!((com.about_origin().matrix() - origin.matrix()).norm() < 1e-15);
            let world = com.transformed(&pose).about_origin();
            assert!((world.matrix() - origin.transformed(&pose).matrix()).norm() < 1e-14);
            // Newton–Euler in both forms.
            let (v, a) = (rand6(0.4), rand6(1.7));
            let expected = world.mul(&a) + cross_force(&v, &world.mul(&v));
            let sv = |x: &Vector6<f64>| Sv {
                l: lin(x),
                a: ang(x),
            };
            let f = com.transformed(&pose).force(&sv(&v), &sv(&a)).to_vector6();
            assert!((f - expected).norm() < 1e-13, "{f} {expected}");
        }
        // Merging: the spatial inertias add.
        let a = ComInertia::new(1.5, c, ic);
        let b = ComInertia::new(0.7, Vector3::new(-0.3, 0.1, 0.05), ic * 0.5);
        let sum = a.about_origin().add(&b.about_origin()).matrix();
        assert!((a.merge(&b).about_origin().matrix() - sum).norm() < 1e-15);
        assert_eq!(a.merge(&ComInertia::zero()), a);
    }

    #[test]
    fn articulated_inertia_blocks() {
        let ic = Matrix3::new(0.3, 0.01, 0.02, 0.01, 0.2, 0.03, 0.02, 0.03, 0.1);
        let b = ComInertia::new(2.5, Vector3::new(0.1, -0.2, 0.3), ic);
        let mut ia = ArtInertia::zero();
        ia.add_body(&b);
        let mut ib = ArtInertia::zero();
        ib.add_rigid(&b.about_origin());
        assert!((ia.m - ib.m).norm() + (ia.h - ib.h).norm() + (ia.j - ib.j).norm() < 1e-15);
        let full = |a: &ArtInertia| {
            let mut out = Matrix6::zeros();
            out.fixed_view_mut::<3, 3>(0, 0).copy_from(&a.m);
            out.fixed_view_mut::<3, 3>(0, 3).copy_from(&a.h.transpose());
            out.fixed_view_mut::<3, 3>(3, 0).copy_from(&a.h);
            out.fixed_view_mut::<3, 3>(3, 3).copy_from(&a.j);
            out
        };
        assert!((full(&ia) - b.about_origin().matrix()).norm() < 1e-15);
        let sv = |x: &Vector6<f64>| Sv {
            l: lin(x),
            a: ang(x),
        };
        let u = rand6(0.9);
        let before = full(&ia);
        ia.sub_outer(&(sv(&u) * 0.5), &sv(&u));
        let expected = before - u * u.transpose() * 0.5;
        assert!((full(&ia) - expected).norm() < 1e-15);
        let v = rand6(2.3);
        assert!((ia.mul(&sv(&v)).to_vector6() - expected * v).norm() < 1e-14);
    }

    #[test]
    fn rpy_and_axis_angle() {
        let p = Pose::from_xyz_rpy([0.0; 3], [0.3, -0.7, 1.1]);
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 1.1)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -0.7)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), 0.3);
        assert!((p.r - r.into_inner()).norm() < 1e-15);
        let a = Vector3::new(1.0, -2.0, 0.5).normalize();
        let expected = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), 0.9);
        assert!((axis_angle(&a, 0.9) - expected.into_inner()).norm() < 1e-15);
    }
}
