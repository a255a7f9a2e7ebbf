//! Spatial algebra on fixed-size nalgebra types (crate-private).
//!
//! Conventions (Pinocchio's): spatial motion vectors are `[v; ω]` (linear part
//! first), spatial force vectors `[f; n]`. A motion vector "at" a frame is the
//! velocity of the point at that frame's origin plus the angular velocity, both
//! in that frame's axes; all algorithms of [`super::Robot`] work in the base
//! frame (origin and axes of the URDF root link).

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

/// `a · bᵀ` for 3×3 matrices, unrolled.
#[inline(always)]
pub(crate) fn mul3_t(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(j, 0)] + a[(i, 1)] * b[(j, 1)] + a[(i, 2)] * b[(j, 2)])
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

/// Rotation matrix of angle `angle` (rad) about the unit axis `a` (Rodrigues).
#[inline]
pub(crate) fn axis_angle(a: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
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
#[inline]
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
    pub fn zero() -> Self {
        Inertia {
            m: 0.0,
            h: Vector3::zeros(),
            i: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass `c` and rotational inertia `ic` about `c` (parallel axes).
    pub fn from_com(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Self {
        Inertia {
            m,
            h: c * m,
            i: ic + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m,
        }
    }

    /// The same inertia expressed in the parent frame, `pose` being the child frame in the parent.
    #[inline]
    pub fn transformed(&self, pose: &Pose) -> Inertia {
        let hr = mulv3(&pose.r, &self.h);
        let ir = mul3_t(&mul3(&pose.r, &self.i), &pose.r);
        let p = &pose.p;
        let m = self.m;
        // Ī' = R Ī Rᵀ + 2(p·h')I − (h' pᵀ + p h'ᵀ) + m(|p|² I − p pᵀ), h' = R h.
        let d = 2.0 * p.dot(&hr) + m * p.norm_squared();
        let i = Matrix3::from_fn(|a, b| {
            let diag = if a == b { d } else { 0.0 };
            ir[(a, b)] + diag - (hr[a] * p[b] + p[a] * hr[b]) - m * p[a] * p[b]
        });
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

    /// True when any of mass, first moment or rotational inertia is non-zero.
    pub fn is_nonzero(&self) -> bool {
        self.m != 0.0 || self.h.iter().any(|x| *x != 0.0) || self.i.iter().any(|x| *x != 0.0)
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
