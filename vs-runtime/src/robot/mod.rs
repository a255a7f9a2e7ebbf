//! Robot model: a serial chain of revolute / prismatic joints from the URDF root
//! link to a named camera frame, with kinematics, the camera body Jacobian and
//! rigid-body dynamics.
//!
//! # Frames, units, conventions
//!
//! * **Base frame** B: the URDF root link (`base_link` for the reference robots).
//!   Gravity, poses and all world quantities are in B.
//! * **Camera frame** C: the named link, followed by an optional extra fixed
//!   transform ([`Robot::set_camera_offset`]). For the visual-servoing code it is
//!   the optical frame (x right, y down, z along the optical axis), DESIGN §1.
//! * **Joint order**: chain order from the base ([`Robot::joint_names`]). `q` in
//!   rad (revolute, continuous) or m (prismatic), `qd` in rad/s or m/s, `qdd` in
//!   rad/s² or m/s², generalized forces in N·m or N.
//! * **Equation of motion**: `τ = H(q) q̈ + C(q, q̇) q̇ + g(q)`, no friction, rotor
//!   inertia or external forces; `g(q)` is the torque that holds the robot still
//!   (same side as `H q̈`). `C` is Pinocchio's Christoffel-consistent Coriolis
//!   matrix: `Ḣ = C + Cᵀ`, so `Ḣ − 2C` is skew-symmetric (DESIGN §3).
//! * **Twists** are `[v; ω]` (linear first, as Pinocchio's LOCAL frame Jacobian).
//!
//! The model is checked against Pinocchio 4.1 golden data (`reference/`) for H, g,
//! C, nle, τ, `T_base_camera` and the LOCAL camera Jacobian (`tests/robot_golden.rs`).
//!
//! # URDF handling
//!
//! Parsed with `urdf-rs`. The path from the root link to the camera link is the
//! chain; fixed joints are merged into the transforms and the masses of links
//! rigidly attached to a moving body (on the chain or hanging off it through fixed
//! joints) are merged into that body, as Pinocchio does. `continuous` joints are
//! revolute. A moving joint off the chain is an error ([`RobotError::BranchingTree`])
//! when it hangs off a moving body and its branch carries mass; a massless branch,
//! or any branch hanging off the fixed ground (root link and links fixed to it),
//! cannot affect the chain and is ignored. Joint limits are ±∞ when absent
//! (urdf-rs reports an absent `<limit>` of URDF < 1.2 as `lower = upper = 0`,
//! which is therefore read as "no limits").
//!
//! # Implementation decision: own Featherstone code, no dynamics crate
//!
//! The algorithms (RNEA, CRBA, Pinocchio's `computeCoriolisMatrix` construction of
//! the Christoffel-consistent `C`, after Echeandia & Wensing 2021) are written here
//! with spatial algebra on fixed-size nalgebra types, in the base frame. The
//! candidate crate, `dynibo` (0.5, Pinocchio-checked, allocation-free after
//! construction), works on runtime-size buffers (every call would copy
//! `SVector` ↔ slices and the DOF would not be part of the type), exposes `C q̇`
//! but not the Coriolis *matrix* that the Lyapunov analysis uses (DESIGN §3), and
//! is young, with API changes between its 0.x releases (0.3's workspace argument
//! is gone in 0.5). For a
//! fixed-base serial chain the algorithms are a few hundred lines, agree with
//! Pinocchio to rounding (≤ 5e-15 on the golden data) and are fast; the price is
//! that trees and floating bases are not modelled. UR5, release build, shared
//! 2-core machine (`cargo bench -p vs-runtime --bench robot`): RNEA ≈ 0.5–0.6 µs,
//! CRBA ≈ 0.5 µs, `g(q)` ≈ 0.3 µs, pose + Jacobian ≈ 0.3 µs, forward dynamics
//! ≈ 1 µs, Coriolis matrix ≈ 1.5–2 µs.
//!
//! Everything that does not depend on the state (joint placements and axes, body
//! inertias, camera mount) is precomputed at construction; the hot functions work
//! on the stack only and never allocate.

mod error;
mod linalg;
mod spatial;
mod urdf;

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

pub use error::RobotError;
use spatial::{ang, axis_angle, crf, crf_bar, crm, cross_force, cross_motion, join, lin};
use spatial::{mul3, mulv3};
use spatial::{Inertia, Pose};
use urdf::JointKind;

/// One moving joint, precomputed.
#[derive(Clone, Copy, Debug)]
struct Joint {
    kind: JointKind,
    /// Joint frame at q = 0 in the previous body's frame.
    placement: Pose,
    /// Unit axis in the joint frame.
    axis: Vector3<f64>,
    /// The axis is ±x (0), ±y (1), ±z (2) of the joint frame (sign in `axis_sign`),
    /// or general (3): fast path for the joint rotation.
    axis_index: u8,
    axis_sign: f64,
    /// `placement.r` is exactly the identity: skip that product.
    placement_rot_identity: bool,
    limits: (f64, f64),
}

impl Joint {
    fn new(kind: JointKind, placement: Pose, axis: Vector3<f64>, limits: (f64, f64)) -> Self {
        let mut axis_index = 3;
        let mut axis_sign = 1.0;
        for i in 0..3 {
            let others_zero = (0..3).all(|k| k == i || axis[k] == 0.0);
            if axis[i].abs() == 1.0 && others_zero {
                axis_index = i as u8;
                axis_sign = axis[i];
            }
        }
        Joint {
            kind,
            placement,
            axis,
            axis_index,
            axis_sign,
            placement_rot_identity: placement.r == Matrix3::identity(),
            limits,
        }
    }

    /// `r0 · Rot(axis, angle)`.
    #[inline(always)]
    fn rotate(&self, r0: &Matrix3<f64>, angle: f64) -> Matrix3<f64> {
        // Rotation about coordinate axis i mixes columns a = i+1, b = i+2 of r0:
        // col_a' = c col_a + s col_b, col_b' = c col_b − s col_a.
        #[inline(always)]
        fn mix(r0: &Matrix3<f64>, a: usize, b: usize, s: f64, c: f64) -> Matrix3<f64> {
            let mut r = *r0;
            for row in 0..3 {
                let (x, y) = (r0[(row, a)], r0[(row, b)]);
                r[(row, a)] = c * x + s * y;
                r[(row, b)] = c * y - s * x;
            }
            r
        }
        let (s, c) = (self.axis_sign * angle).sin_cos();
        match self.axis_index {
            0 => mix(r0, 1, 2, s, c),
            1 => mix(r0, 2, 0, s, c),
            2 => mix(r0, 0, 1, s, c),
            _ => mul3(r0, &axis_angle(&self.axis, angle)),
        }
    }
}

/// Poses and motion subspaces of all bodies at one configuration, in the base frame.
struct Frames<const N: usize> {
    /// Orientation of body k's frame (= frame of joint k after its motion).
    r: [Matrix3<f64>; N],
    /// Origin of body k's frame (m).
    p: [Vector3<f64>; N],
    /// Motion subspace of joint k: unit twist `[v; ω]` at the base origin, base axes.
    s: [Vector6<f64>; N],
}

/// A fixed-base serial chain of `N` revolute / prismatic joints ending in a camera frame.
///
/// Built from a URDF by [`Robot::from_urdf_str`] / [`Robot::from_urdf_file`]. All
/// methods taking a state are allocation-free; see the [module docs](self) for
/// frames, units and conventions.
#[derive(Clone, Debug)]
pub struct Robot<const N: usize> {
    joint_names: Vec<String>,
    joints: [Joint; N],
    /// Body inertias in their joint frames.
    bodies: [Inertia; N],
    base_frame: String,
    camera_frame: String,
    /// Camera link frame in the last body's frame.
    tip: Pose,
    offset: Pose,
    /// `tip ∘ offset`.
    camera: Pose,
    gravity: Vector3<f64>,
}

impl<const N: usize> Robot<N> {
    /// Builds the chain from the URDF root link to the link `camera_frame` from URDF
    /// text. The chain must have exactly `N` moving joints.
    ///
    /// # Errors
    /// [`RobotError::Parse`] (with the parser's message), [`RobotError::InvalidModel`],
    /// [`RobotError::CameraFrameNotFound`] (lists the links),
    /// [`RobotError::UnsupportedJoint`], [`RobotError::DofMismatch`],
    /// [`RobotError::BranchingTree`].
    pub fn from_urdf_str(xml: &str, camera_frame: &str) -> Result<Self, RobotError> {
        let model = urdf_rs::read_from_string(xml).map_err(|e| RobotError::Parse {
            message: e.to_string(),
        })?;
        let chain = urdf::build_chain(&model, camera_frame, N)?;
        let joints = std::array::from_fn(|k| {
            let j = &chain.joints[k];
            Joint::new(j.kind, j.placement, j.axis, j.limits)
        });
        let bodies = std::array::from_fn(|k| chain.bodies[k]);
        Ok(Robot {
            joint_names: chain.joints.iter().map(|j| j.name.clone()).collect(),
            joints,
            bodies,
            base_frame: chain.root,
            camera_frame: camera_frame.to_string(),
            tip: chain.tip,
            offset: Pose::identity(),
            camera: chain.tip,
            gravity: Vector3::new(0.0, 0.0, -9.81),
        })
    }

    /// As [`Robot::from_urdf_str`], reading the URDF file at `path` (plain URDF; expand
    /// xacro first).
    ///
    /// # Errors
    /// [`RobotError::Io`] if the file cannot be read, otherwise the errors of
    /// [`Robot::from_urdf_str`] wrapped in [`RobotError::InFile`]; both name the path.
    pub fn from_urdf_file(path: impl AsRef<Path>, camera_frame: &str) -> Result<Self, RobotError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&xml, camera_frame).map_err(|e| RobotError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// Number of moving joints (`N`).
    pub const fn dof(&self) -> usize {
        N
    }

    /// Names of the moving joints, in chain order from the base (index i of every
    /// joint-space vector and matrix).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Position limits `(lower, upper)` per joint, rad (revolute) or m (prismatic);
    /// `(-∞, +∞)` for continuous joints and when the URDF gives none.
    pub fn joint_limits(&self) -> [(f64, f64); N] {
        std::array::from_fn(|k| self.joints[k].limits)
    }

    /// Name of the base frame (the URDF root link).
    pub fn base_frame(&self) -> &str {
        &self.base_frame
    }

    /// Name of the URDF link the camera frame is attached to.
    pub fn camera_frame(&self) -> &str {
        &self.camera_frame
    }

    /// Sets an extra fixed transform `T_frame_camera` applied after the named camera
    /// link (translation in m): the camera frame becomes `T_base_link(q) · t`.
    /// Default identity. Use it for a calibrated mount that the URDF does not contain.
    pub fn set_camera_offset(&mut self, t: Isometry3<f64>) {
        self.offset = Pose::from_isometry(&t);
        self.camera = self.tip.compose(&self.offset);
    }

    /// The extra camera transform set by [`Robot::set_camera_offset`] (identity by default).
    pub fn camera_offset(&self) -> Isometry3<f64> {
        self.offset.to_isometry()
    }

    /// Sets the gravity acceleration, m/s², in the base frame. Default `(0, 0, −9.81)`.
    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
    }

    /// The gravity acceleration, m/s², in the base frame.
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Camera pose in the base frame, `T_base_camera` (`x_base = R x_cam + t`, t in m).
    pub fn camera_pose(&self, q: &SVector<f64, N>) -> Isometry3<f64> {
        let fr = self.frames(q);
        self.camera_world(&fr).to_isometry()
    }

    /// Camera body Jacobian `J_c` (Pinocchio's LOCAL frame Jacobian): `J_c q̇ = [v; ω]`,
    /// the linear velocity of the camera origin (m/s) and the angular velocity (rad/s),
    /// both in camera axes. Rows `[vx, vy, vz, ωx, ωy, ωz]`, columns in joint order.
    pub fn camera_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, 6, N> {
        let fr = self.frames(q);
        let cam = self.camera_world(&fr);
        self.local_jacobian(&fr, &cam)
    }

    /// [`Robot::camera_pose`] and [`Robot::camera_jacobian`] from one kinematics pass.
    pub fn camera_pose_jacobian(
        &self,
        q: &SVector<f64, N>,
    ) -> (Isometry3<f64>, SMatrix<f64, 6, N>) {
        let fr = self.frames(q);
        let cam = self.camera_world(&fr);
        (cam.to_isometry(), self.local_jacobian(&fr, &cam))
    }

    /// Joint-space mass matrix `H(q)` (kg·m², kg for prismatic rows/columns), symmetric
    /// positive definite for a physical model (composite-rigid-body algorithm).
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        let fr = self.frames(q);
        let inert = self.world_inertias(&fr);
        Self::crba(&fr, &inert)
    }

    /// Generalized gravity `g(q) = rnea(q, 0, 0)` (N·m / N): the torques that hold the
    /// robot still.
    pub fn gravity_torque(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        // The composite inertia applied to the base acceleration −g needs only the mass
        // and first moment: Ic · [−g; 0] = [−m g; −h × g].
        let fr = self.frames(q);
        let mut m = 0.0;
        let mut h = Vector3::zeros();
        let mut tau = SVector::zeros();
        for k in (0..N).rev() {
            let b = &self.bodies[k];
            m += b.m;
            h += mulv3(&fr.r[k], &b.h) + fr.p[k] * b.m;
            let f = join(&(self.gravity * -m), &(-h.cross(&self.gravity)));
            tau[k] = fr.s[k].dot(&f);
        }
        tau
    }

    /// Pinocchio's Coriolis matrix `C(q, q̇)` (`computeCoriolisMatrix`): `C q̇` are the
    /// Coriolis and centrifugal torques (N·m) and `Ḣ = C + Cᵀ` (Christoffel-consistent,
    /// `Ḣ − 2C` skew-symmetric). Computed analytically, not by differences.
    ///
    /// With base-frame body velocities `v_k`, inertias `I_k`, motion subspaces `S_j` and
    /// `Ṡ_j = v_j ×ₘ S_j`: `C[i][j] = S_iᵀ (Ic_m Ṡ_j + Bc_m S_j)`, `m = max(i, j)`, where
    /// `Ic_m`, `Bc_m` are the sums over bodies `k ≥ m` of `I_k` and
    /// `B_k = ½ (v_k×* I_k − I_k v_k×ₘ + (I_k v_k)×̄*)`.
    pub fn coriolis_matrix(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        let fr = self.frames(q);
        let inert = self.world_inertias(&fr);
        let mut v = [Vector6::zeros(); N];
        let mut sdot = [Vector6::zeros(); N];
        let mut vk = Vector6::zeros();
        for k in 0..N {
            vk += fr.s[k] * qd[k];
            v[k] = vk;
            sdot[k] = cross_motion(&vk, &fr.s[k]);
        }
        let mut c = SMatrix::<f64, N, N>::zeros();
        let mut ic = Inertia::zero();
        let mut bc = Matrix6::zeros();
        for k in (0..N).rev() {
            let i6 = inert[k].matrix();
            let h = inert[k].mul(&v[k]);
            bc += (crf(&v[k]) * i6 - i6 * crm(&v[k]) + crf_bar(&h)) * 0.5;
            ic = ic.add(&inert[k]);
            // Column k, rows i ≤ k.
            let f = ic.mul(&sdot[k]) + bc * fr.s[k];
            for i in 0..=k {
                c[(i, k)] = fr.s[i].dot(&f);
            }
            // Row k, columns j < k: S_kᵀ (Ic Ṡ_j + Bc S_j) = (Ic S_k)·Ṡ_j + (Bcᵀ S_k)·S_j.
            let u = ic.mul(&fr.s[k]);
            let w = bc.transpose() * fr.s[k];
            for j in 0..k {
                c[(k, j)] = u.dot(&sdot[j]) + w.dot(&fr.s[j]);
            }
        }
        c
    }

    /// Nonlinear effects `C(q, q̇) q̇ + g(q) = rnea(q, q̇, 0)` (N·m / N).
    pub fn nonlinear_effects(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        let fr = self.frames(q);
        let inert = self.world_inertias(&fr);
        self.rnea(&fr, &inert, qd, &SVector::zeros())
    }

    /// Inverse dynamics `τ = H q̈ + C q̇ + g` (N·m / N), recursive Newton–Euler.
    pub fn inverse_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let fr = self.frames(q);
        let inert = self.world_inertias(&fr);
        self.rnea(&fr, &inert, qd, qdd)
    }

    /// Forward dynamics `q̈ = H⁻¹ (τ − C q̇ − g)` (rad/s² / m/s²), by Cholesky
    /// factorization of `H`.
    ///
    /// `H` is positive definite for any model with positive masses and inertias, but a
    /// URDF can describe a degenerate one (e.g. a joint that moves only massless
    /// links): if the Cholesky factorization fails, the solution is the pseudo-inverse
    /// (minimum-norm least-squares) solution from a symmetric eigendecomposition of
    /// `H`, which is the exact inverse when `H` is merely indefinite and leaves the
    /// accelerations of massless directions at zero. Never panics; non-finite inputs
    /// give non-finite outputs.
    pub fn forward_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let fr = self.frames(q);
        let inert = self.world_inertias(&fr);
        let h = Self::crba(&fr, &inert);
        let nle = self.rnea(&fr, &inert, qd, &SVector::zeros());
        linalg::solve_symmetric(&h, &(tau - nle))
    }

    /// Kinetic energy `½ q̇ᵀ H(q) q̇` (J), computed as the sum of the bodies' energies.
    pub fn kinetic_energy(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> f64 {
        let fr = self.frames(q);
        let inert = self.world_inertias(&fr);
        let mut v = Vector6::zeros();
        let mut e = 0.0;
        for k in 0..N {
            v += fr.s[k] * qd[k];
            e += v.dot(&inert[k].mul(&v));
        }
        0.5 * e
    }

    // ----- internals -------------------------------------------------------------

    /// Forward kinematics of all bodies, base frame.
    #[inline]
    fn frames(&self, q: &SVector<f64, N>) -> Frames<N> {
        let mut fr = Frames {
            r: [Matrix3::zeros(); N],
            p: [Vector3::zeros(); N],
            s: [Vector6::zeros(); N],
        };
        let mut r_prev = Matrix3::identity();
        let mut p_prev = Vector3::zeros();
        for k in 0..N {
            let j = &self.joints[k];
            let r0 = if j.placement_rot_identity {
                r_prev
            } else {
                mul3(&r_prev, &j.placement.r)
            };
            let p0 = mulv3(&r_prev, &j.placement.p) + p_prev;
            let a = mulv3(&r0, &j.axis);
            let (r, p) = match j.kind {
                JointKind::Revolute => {
                    fr.s[k] = join(&p0.cross(&a), &a);
                    (j.rotate(&r0, q[k]), p0)
                }
                JointKind::Prismatic => {
                    fr.s[k] = join(&a, &Vector3::zeros());
                    (r0, p0 + a * q[k])
                }
            };
            fr.r[k] = r;
            fr.p[k] = p;
            r_prev = r;
            p_prev = p;
        }
        fr
    }

    /// Body inertias in the base frame (about its origin).
    #[inline]
    fn world_inertias(&self, fr: &Frames<N>) -> [Inertia; N] {
        std::array::from_fn(|k| {
            self.bodies[k].transformed(&Pose {
                r: fr.r[k],
                p: fr.p[k],
            })
        })
    }

    /// Camera frame in the base frame.
    #[inline]
    fn camera_world(&self, fr: &Frames<N>) -> Pose {
        match (fr.r.last(), fr.p.last()) {
            (Some(r), Some(p)) => Pose { r: *r, p: *p }.compose(&self.camera),
            _ => self.camera,
        }
    }

    fn local_jacobian(&self, fr: &Frames<N>, cam: &Pose) -> SMatrix<f64, 6, N> {
        let rt = cam.r.transpose();
        let mut jac = SMatrix::<f64, 6, N>::zeros();
        for k in 0..N {
            let w = ang(&fr.s[k]);
            let v = lin(&fr.s[k]) + w.cross(&cam.p);
            jac.set_column(k, &join(&(rt * v), &(rt * w)));
        }
        jac
    }

    /// Recursive Newton–Euler in the base frame (gravity as a base acceleration).
    #[inline]
    fn rnea(
        &self,
        fr: &Frames<N>,
        inert: &[Inertia; N],
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let mut v = Vector6::zeros();
        let mut a = join(&(-self.gravity), &Vector3::zeros());
        let mut f = [Vector6::zeros(); N];
        for k in 0..N {
            let vj = fr.s[k] * qd[k];
            a += cross_motion(&v, &vj) + fr.s[k] * qdd[k];
            v += vj;
            f[k] = inert[k].mul(&a) + cross_force(&v, &inert[k].mul(&v));
        }
        let mut tau = SVector::zeros();
        let mut acc = Vector6::zeros();
        for k in (0..N).rev() {
            acc += f[k];
            tau[k] = fr.s[k].dot(&acc);
        }
        tau
    }

    /// Composite-rigid-body algorithm in the base frame.
    #[inline]
    fn crba(fr: &Frames<N>, inert: &[Inertia; N]) -> SMatrix<f64, N, N> {
        let mut h = SMatrix::<f64, N, N>::zeros();
        let mut ic = Inertia::zero();
        for k in (0..N).rev() {
            ic = ic.add(&inert[k]);
            let f = ic.mul(&fr.s[k]);
            for i in 0..=k {
                let hik = fr.s[i].dot(&f);
                h[(i, k)] = hik;
                h[(k, i)] = hik;
            }
        }
        h
    }
}
