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
//! * **Equation of motion**: `τ = H(q) q̈ + C(q, q̇) q̇ + g(q)`, no friction or external
//!   forces; rotor inertia only as the optional joint armature added to H's diagonal
//!   ([`Robot::set_armature`], default 0); `g(q)` is the torque that holds the robot still
//!   (same side as `H q̈`). `C` is Pinocchio's Christoffel-consistent Coriolis
//!   matrix: `Ḣ = C + Cᵀ`, so `Ḣ − 2C` is skew-symmetric (DESIGN §3).
//! * **Twists** are `[v; ω]` (linear first, as Pinocchio's LOCAL frame Jacobian).
//!
//! The model is checked against Pinocchio 4.1 golden data (`reference/`: arm3, UR5, and
//! the 7-joint Panda with its gripper fingers locked) for H, g, C, nle, τ, forward
//! dynamics, `T_base_camera` and the LOCAL camera Jacobian (`tests/robot_golden.rs`);
//! any serial chain of 1 to 7 joints (and more) is supported.
//!
//! # URDF handling
//!
//! Parsed by our own reader over the `roxmltree` XML parser (errors give line and
//! column; why not `urdf-rs`: its build cost, see `urdf_xml.rs`). The path from the root link to the camera link is the
//! chain; fixed joints are merged into the transforms and the masses of links
//! rigidly attached to a moving body (on the chain or hanging off it through fixed
//! joints) are merged into that body, as Pinocchio does. `continuous` joints are
//! revolute. A moving joint off the chain is an error ([`RobotError::BranchingTree`])
//! when it hangs off a moving body and its branch carries mass; a massless branch,
//! or any branch hanging off the fixed ground (root link and links fixed to it),
//! cannot affect the chain and is ignored. Real URDFs are trees (the Panda's two
//! gripper fingers): such a branch is handled by locking its joint
//! ([`UrdfOptions::locked_joints`], [`Robot::from_urdf_str_with_options`]), which makes
//! it a fixed joint at the given position and merges its subtree into the parent's
//! body, as Pinocchio's `buildReducedModel` does; a locked joint on the chain itself
//! removes one joint from it. Link inertias must be physically consistent (positive
//! semi-definite, principal moments satisfying the triangle inequality, as MuJoCo
//! checks; [`RobotError::InvalidInertia`]). Joint limits are ±∞ when absent
//! (an absent `<limit>`, read as `lower = upper = 0`, is "no limits"; from URDF 1.2 on
//! an absent bound is ±∞).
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
//! Pinocchio to rounding (≤ 1e-14 on the golden data) and are fast; the price is
//! that trees (other than through locked joints) and floating bases are not modelled.
//!
//! # Performance
//!
//! One kinematics pass per call (one `sin_cos` per revolute joint; a joint about
//! ±x/±y/±z of its frame rotates by mixing two matrix columns, chosen at
//! construction, and its world axis is a column; Rodrigues otherwise). Body
//! inertias are kept in centre-of-mass form (mass, centre of mass, rotational
//! inertia about it; a diagonal one rotates with fewer products) and moved to the
//! base frame once per call; spatial vectors are pairs of `Vector3`, no 6×6
//! matrices except in the Coriolis matrix. Forward dynamics is CRBA + RNEA + an
//! unrolled `L D Lᵀ` solve, which measured faster than the articulated-body
//! algorithm for these N ([`Robot::forward_dynamics`]).
//! [`Robot::kinematics_and_gravity`] gives pose, Jacobian and `g(q)` from one pass.
//!
//! Release build, shared 2-core machine (`cargo bench -p vs-runtime --bench robot`;
//! medians, ±30 % from run to run there), arm3 / UR5: forward dynamics ≈ 0.23 /
//! 0.55 µs, mass matrix ≈ 0.16 / 0.38 µs, RNEA ≈ 0.16 / 0.35 µs, `g(q)` ≈ 0.08 /
//! 0.23 µs, pose + Jacobian ≈ 0.11 / 0.23 µs, pose + Jacobian + `g(q)` in one pass
//! ≈ 0.13 / 0.30 µs, Coriolis matrix ≈ 0.55 / 1.15 µs.
//!
//! Everything that does not depend on the state (joint placements and axes, body
//! inertias, camera mount) is precomputed at construction; the hot functions work
//! on the stack only and never allocate.
//!
//! # Generated robot-specific dynamics
//!
//! For a known robot the generic recursions above are replaced by straight-line code
//! generated from its URDF chain, as Pinocchio + CasADi code generation does:
//! [`Robot::chain_data`] exports the extracted chain as plain data, `vs robot-gen
//! URDF --camera FRAME --name NAME` (crate `vs-robot-gen`) traces body-frame RNEA,
//! CRBA, an unrolled `Lᵀ D L` solve, the camera kinematics and the kinetic energy with
//! constant folding and shared subexpressions and prints a module of fixed-size,
//! allocation-free functions (`vs_generated::robots::{arm3, ur5, panda}` are the
//! checked-in ones, `panda` from the chain with the fingers locked; gravity is built into
//! the code). [`Robot::attach_generated`] attaches such a
//! module's [`GeneratedModel`] after checking its frames, joint names and gravity and
//! comparing every function with the generic algorithm at [`ATTACH_STATES`]
//! pseudo-random states ([`ATTACH_TOLERANCE`]): a model of another or an edited URDF
//! is refused ([`RobotError::GeneratedMismatch`]), so wrong dynamics cannot be
//! attached silently. Attached, [`Robot::forward_dynamics`], [`Robot::mass_matrix`],
//! [`Robot::nonlinear_effects`], [`Robot::gravity_torque`], the camera pose and
//! Jacobian functions (with the camera offset applied on top) and
//! [`Robot::kinetic_energy`] run the generated code; inverse dynamics and the
//! Coriolis matrix stay generic, and so does every robot without a generated model.
//! Scenarios attach the model of their URDF automatically
//! (`Scenario::build_with_models`; `vs sim` prints which dynamics ran).
//!
//! Same machine (`cargo bench -p vs-tests --bench tick -- robot`, medians of the
//! quietest runs; up to 1.5× slower while other builds run), generated vs generic,
//! arm3 / UR5: forward dynamics ≈ 40–45 / 170–220 ns vs 0.20–0.24 / 0.49–0.52 µs
//! (156 / 944 operations and 2 / 5 `sin_cos`), mass matrix ≈ 30 / 97 ns, nonlinear
//! effects ≈ 40 / 115 ns, `g(q)` ≈ 20 / 60 ns, pose + Jacobian + `g(q)` ≈ 48 / 110 ns.
//! Agreement with the generic algorithm and with Pinocchio: ≤ 4e-13 relative for q̈
//! (the conditioning of the UR5's H), ≤ 1e-15 for the rest (`tests/robot_generated.rs`).

mod chain;
mod error;
mod generated;
mod linalg;
mod spatial;
#[cfg(feature = "urdf")]
mod urdf;
#[cfg(feature = "urdf")]
mod urdf_xml;
#[cfg(feature = "urdf")]
pub use urdf::UrdfOptions;

#[cfg(feature = "urdf")]
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use chain::{Chain, ChainJoint, JointKind};
pub use error::{InertiaProblem, RobotError};
use generated::mat_of;
pub use generated::relative_error;
pub use generated::{
    ChainBodyData, ChainData, ChainJointData, ForwardDynamicsFn, GeneratedModel,
    KinematicsAndGravity, PoseJacobian, RowsPose, ATTACH_STATES, ATTACH_TOLERANCE,
};
#[cfg(test)]
use spatial::ArtInertia;
use spatial::{axis_angle_sc, crf, crf_bar, crm, cross_motion, mul3, mulv3, mulv3_t};
use spatial::{ComInertia, Inertia, Pose, Sv};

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

    /// `(sin, cos)` of the joint angle `q` (rad) about the axis as stored for
    /// [`Joint::rotate`] (`axis_sign · q` for a coordinate axis); `(0, 1)` for a
    /// prismatic joint.
    #[inline(always)]
    fn sin_cos(&self, q: f64) -> (f64, f64) {
        match self.kind {
            JointKind::Revolute => (self.axis_sign * q).sin_cos(),
            JointKind::Prismatic => (0.0, 1.0),
        }
    }

    /// `r0 · Rot(axis, angle)` from `(s, c) = self.sin_cos(angle)`.
    #[inline(always)]
    fn rotate(&self, r0: &Matrix3<f64>, s: f64, c: f64) -> Matrix3<f64> {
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
        match self.axis_index {
            0 => mix(r0, 1, 2, s, c),
            1 => mix(r0, 2, 0, s, c),
            2 => mix(r0, 0, 1, s, c),
            _ => mul3(r0, &axis_angle_sc(&self.axis, s, c)),
        }
    }

    /// The joint axis in the axes of the frame whose rotation is `r0` (`r0 · axis`).
    #[inline(always)]
    fn axis_in(&self, r0: &Matrix3<f64>) -> Vector3<f64> {
        match self.axis_index {
            i @ 0..=2 => r0.column(i as usize).into_owned() * self.axis_sign,
            _ => mulv3(r0, &self.axis),
        }
    }
}

/// Poses and motion subspaces of all bodies at one configuration, in the base frame.
struct Frames<const N: usize> {
    /// Orientation of body k's frame (= frame of joint k after its motion).
    r: [Matrix3<f64>; N],
    /// Origin of body k's frame (m).
    p: [Vector3<f64>; N],
    /// Motion subspace of joint k: unit twist `[v; ω]` at the base origin, base axes
    /// (`[p × a; a]` for a revolute joint of world axis `a` through `p`, `[a; 0]` for a
    /// prismatic one).
    s: [Sv; N],
}

impl<const N: usize> Frames<N> {
    /// The frame `tip` (given in the last body's frame) in the base frame.
    #[inline(always)]
    fn link_pose(&self, tip: Pose) -> Pose {
        match (self.r.last(), self.p.last()) {
            (Some(r), Some(p)) => Pose { r: *r, p: *p }.compose(&tip),
            _ => tip,
        }
    }

    #[inline(always)]
    fn pose(&self, k: usize) -> Pose {
        Pose {
            r: self.r[k],
            p: self.p[k],
        }
    }

    #[inline(always)]
    fn s6(&self, k: usize) -> Vector6<f64> {
        self.s[k].to_vector6()
    }
}

/// A fixed-base serial chain of `N` revolute / prismatic joints ending in a camera frame.
///
/// Built from a URDF by [`Robot::from_urdf_str`] / [`Robot::from_urdf_file`]. All
/// methods taking a state are allocation-free; see the [module docs](self) for
/// frames, units and conventions.
#[derive(Clone, Debug)]
pub struct Robot<const N: usize> {
    /// URDF `<robot name>`.
    name: String,
    joint_names: Vec<String>,
    joints: [Joint; N],
    /// Body inertias in their joint frames.
    bodies: [ComInertia; N],
    base_frame: String,
    camera_frame: String,
    /// Camera link frame in the last body's frame.
    tip: Pose,
    offset: Pose,
    /// `tip ∘ offset`.
    camera: Pose,
    /// `offset` is exactly the identity.
    offset_identity: bool,
    gravity: Vector3<f64>,
    /// Reflected rotor inertia per joint (kg·m² / kg), added to `H`'s diagonal.
    armature: [f64; N],
    /// Verified generated functions ([`Robot::attach_generated`]).
    generated: Option<GeneratedModel<N>>,
}

impl<const N: usize> Robot<N> {
    /// Builds the chain from the URDF root link to the link `camera_frame` from URDF
    /// text. The chain must have exactly `N` moving joints. Nothing is locked: the
    /// same as [`Robot::from_urdf_str_with_options`] with [`UrdfOptions::default`].
    ///
    /// # Errors
    /// [`RobotError::Parse`] (with the parser's message), [`RobotError::InvalidModel`],
    /// [`RobotError::InvalidInertia`], [`RobotError::CameraFrameNotFound`] (lists the
    /// links), [`RobotError::UnsupportedJoint`], [`RobotError::DofMismatch`],
    /// [`RobotError::BranchingTree`].
    #[cfg(feature = "urdf")]
    pub fn from_urdf_str(xml: &str, camera_frame: &str) -> Result<Self, RobotError> {
        Self::from_urdf_str_with_options(xml, camera_frame, &UrdfOptions::default())
    }

    /// As [`Robot::from_urdf_str`], with the joints of `options.locked_joints` locked
    /// (made fixed at the given positions, their subtrees merged into their parents'
    /// bodies; see [`UrdfOptions::locked_joints`]). The chain must have exactly `N`
    /// moving joints after locking: a locked joint on the base-to-camera chain is not
    /// one of them. This is how a URDF tree such as the Panda with its two gripper
    /// fingers becomes a serial chain:
    ///
    /// ```no_run
    /// # use vs_runtime::robot::{Robot, UrdfOptions};
    /// let xml = std::fs::read_to_string("reference/robots/panda.urdf").unwrap();
    /// let fingers = UrdfOptions::new()
    ///     .lock("panda_finger_joint1", 0.02)
    ///     .lock("panda_finger_joint2", 0.02);
    /// let panda = Robot::<7>::from_urdf_str_with_options(&xml, "camera", &fingers).unwrap();
    /// # let _ = panda;
    /// ```
    ///
    /// # Errors
    /// Those of [`Robot::from_urdf_str`], and for a locked joint:
    /// [`RobotError::LockedJointNotFound`] (lists the moving joints),
    /// [`RobotError::LockedJointNotLockable`] (a fixed, floating, planar or spherical
    /// joint), [`RobotError::LockedJointValue`] (non-finite or outside the limits).
    #[cfg(feature = "urdf")]
    pub fn from_urdf_str_with_options(
        xml: &str,
        camera_frame: &str,
        options: &UrdfOptions,
    ) -> Result<Self, RobotError> {
        let model = urdf_xml::parse(xml).map_err(|message| RobotError::Parse { message })?;
        let chain = urdf::build_chain(&model, camera_frame, N, options)?;
        Ok(Self::from_chain(model.name.clone(), camera_frame, chain))
    }

    /// Builds the robot from exported chain data ([`Robot::chain_data`]), without a URDF:
    /// what a robot program that does not enable the cargo feature `urdf` uses. Fixed
    /// joints must already be merged (as `chain_data` exports them); gravity is taken
    /// from `data.gravity`, the armature is zero and no camera offset is applied.
    ///
    /// # Errors
    /// [`RobotError::DofMismatch`] if `data` does not have `N` joints (or not `N`
    /// bodies), [`RobotError::InvalidModel`] for a non-finite number, a negative mass, a
    /// zero axis or a limit pair with `lower > upper`.
    pub fn from_chain_data(data: &ChainData) -> Result<Self, RobotError> {
        if data.joints.len() != N || data.bodies.len() != N {
            return Err(RobotError::DofMismatch {
                expected: N,
                found: data.joints.len(),
                joints: data.joints.iter().map(|j| j.name.clone()).collect(),
                camera_frame: data.camera_frame.clone(),
            });
        }
        let invalid = |message: String| RobotError::InvalidModel { message };
        fn finite<'a>(v: impl IntoIterator<Item = &'a f64>) -> bool {
            v.into_iter().all(|x| x.is_finite())
        }
        let rows = |m: &[[f64; 3]; 3]| Matrix3::from_fn(|i, j| m[i][j]);
        let mut joints = Vec::with_capacity(N);
        for j in &data.joints {
            if !finite(j.rotation.iter().flatten()) || !finite(&j.translation) || !finite(&j.axis) {
                return Err(invalid(format!(
                    "joint '{}' has a non-finite placement or axis; use finite numbers",
                    j.name
                )));
            }
            let axis = Vector3::from(j.axis);
            if axis.norm() == 0.0 {
                return Err(invalid(format!("joint '{}' has a zero axis", j.name)));
            }
            let (lo, hi) = j.limits;
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(invalid(format!(
                    "joint '{}' has limits [{lo}, {hi}]; use lower <= upper (±inf when absent)",
                    j.name
                )));
            }
            joints.push(ChainJoint {
                name: j.name.clone(),
                kind: if j.revolute {
                    JointKind::Revolute
                } else {
                    JointKind::Prismatic
                },
                placement: spatial::Pose {
                    r: rows(&j.rotation),
                    p: Vector3::from(j.translation),
                },
                axis: axis.normalize(),
                limits: j.limits,
            });
        }
        let mut bodies = Vec::with_capacity(N);
        for (k, b) in data.bodies.iter().enumerate() {
            if !b.mass.is_finite()
                || !finite(&b.com)
                || !finite(b.inertia.iter().flatten())
                || b.mass < 0.0
            {
                return Err(invalid(format!(
                    "body {k} (moved by joint '{}') has a non-finite or negative mass or \
                     inertia; use finite numbers and mass >= 0",
                    data.joints[k].name
                )));
            }
            bodies.push(ComInertia::new(
                b.mass,
                Vector3::from(b.com),
                rows(&b.inertia),
            ));
        }
        if !finite(data.tip.0.iter().flatten()) || !finite(&data.tip.1) || !finite(&data.gravity) {
            return Err(invalid(
                "the camera tip or the gravity is not finite; use finite numbers".into(),
            ));
        }
        let chain = Chain {
            root: data.base_frame.clone(),
            joints,
            bodies,
            tip: spatial::Pose {
                r: rows(&data.tip.0),
                p: Vector3::from(data.tip.1),
            },
        };
        let mut robot = Self::from_chain(data.robot.clone(), &data.camera_frame, chain);
        robot.gravity = Vector3::from(data.gravity);
        Ok(robot)
    }

    /// The robot of an extracted chain with `N` joints (URDF or chain data).
    fn from_chain(name: String, camera_frame: &str, chain: Chain) -> Self {
        let joints = std::array::from_fn(|k| {
            let j = &chain.joints[k];
            Joint::new(j.kind, j.placement, j.axis, j.limits)
        });
        // Re-derive the diagonal flag: merging and moving to the joint frame may have
        // kept the rotational inertia diagonal.
        let bodies = std::array::from_fn(|k| {
            let b = &chain.bodies[k];
            ComInertia::new(b.m, b.c, b.ic)
        });
        Robot {
            name,
            joint_names: chain.joints.iter().map(|j| j.name.clone()).collect(),
            joints,
            bodies,
            base_frame: chain.root,
            camera_frame: camera_frame.to_string(),
            tip: chain.tip,
            offset: Pose::identity(),
            camera: chain.tip,
            offset_identity: true,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            armature: [0.0; N],
            generated: None,
        }
    }

    /// As [`Robot::from_urdf_str`], reading the URDF file at `path` (plain URDF; expand
    /// xacro first).
    ///
    /// # Errors
    /// [`RobotError::Io`] if the file cannot be read, otherwise the errors of
    /// [`Robot::from_urdf_str`] wrapped in [`RobotError::InFile`]; both name the path.
    #[cfg(feature = "urdf")]
    pub fn from_urdf_file(path: impl AsRef<Path>, camera_frame: &str) -> Result<Self, RobotError> {
        Self::from_urdf_file_with_options(path, camera_frame, &UrdfOptions::default())
    }

    /// As [`Robot::from_urdf_str_with_options`], reading the URDF file at `path`.
    ///
    /// # Errors
    /// [`RobotError::Io`] if the file cannot be read, otherwise the errors of
    /// [`Robot::from_urdf_str_with_options`] wrapped in [`RobotError::InFile`]; both
    /// name the path.
    #[cfg(feature = "urdf")]
    pub fn from_urdf_file_with_options(
        path: impl AsRef<Path>,
        camera_frame: &str,
        options: &UrdfOptions,
    ) -> Result<Self, RobotError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str_with_options(&xml, camera_frame, options).map_err(|e| {
            RobotError::InFile {
                path: path.to_path_buf(),
                source: Box::new(e),
            }
        })
    }

    /// Number of moving joints (`N`).
    pub const fn dof(&self) -> usize {
        N
    }

    /// The URDF `<robot name>`.
    pub fn name(&self) -> &str {
        &self.name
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
        self.offset_identity = self.offset == Pose::identity();
        self.camera = self.tip.compose(&self.offset);
    }

    /// The extra camera transform set by [`Robot::set_camera_offset`] (identity by default).
    pub fn camera_offset(&self) -> Isometry3<f64> {
        self.offset.to_isometry()
    }

    /// Sets the gravity acceleration, m/s², in the base frame. Default `(0, 0, −9.81)`.
    /// An attached generated model ([`Robot::attach_generated`]) built for another
    /// gravity is detached (its gravity is a constant of its code).
    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
        if self.generated.is_some_and(|m| m.gravity != [g.x, g.y, g.z]) {
            self.generated = None;
        }
    }

    /// The gravity acceleration, m/s², in the base frame.
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Sets each joint's armature: the reflected inertia of its motor rotor and gearing
    /// (kg·m² for a revolute joint, kg for a prismatic one; `I_rotor · ratio²`), which
    /// URDF cannot express. It adds `diag(armature)` to the joint-space inertia `H` in
    /// [`Robot::mass_matrix`], [`Robot::forward_dynamics`], [`Robot::inverse_dynamics`]
    /// and [`Robot::kinetic_energy`], as Pinocchio's `model.armature` and MuJoCo's joint
    /// `armature` do; `C` and `g` do not change (the rotor inertia is constant, and the
    /// gyroscopic effects of the rotors are neglected, as there). Default zeros: the bare
    /// URDF model. An attached generated model stays attached (it takes the armature as
    /// an argument).
    ///
    /// # Errors
    /// [`RobotError::InvalidArmature`] naming the first joint whose entry is negative or
    /// not finite (the armature is then unchanged).
    pub fn set_armature(&mut self, armature: [f64; N]) -> Result<(), RobotError> {
        if let Some((k, a)) = armature
            .iter()
            .enumerate()
            .find(|(_, a)| !(a.is_finite() && **a >= 0.0))
        {
            return Err(RobotError::InvalidArmature {
                joint: self.joint_names[k].clone(),
                value: *a,
            });
        }
        self.armature = armature;
        Ok(())
    }

    /// The armature per joint (kg·m² / kg), zeros unless set ([`Robot::set_armature`]).
    pub fn armature(&self) -> &[f64; N] {
        &self.armature
    }

    /// Camera pose in the base frame, `T_base_camera` (`x_base = R x_cam + t`, t in m).
    pub fn camera_pose(&self, q: &SVector<f64, N>) -> Isometry3<f64> {
        if let Some(m) = &self.generated {
            return self
                .camera_of_link(&(m.camera_pose)(&q.data.0[0]))
                .to_isometry();
        }
        let fr = self.frames(q);
        self.camera_world(&fr).to_isometry()
    }

    /// [`Robot::camera_pose`] as the feature interface takes it: the camera frame's
    /// rotation by rows and its origin in the base frame (m), without the unit
    /// quaternion of `Isometry3` in between (which costs a conversion each way and
    /// rounds R).
    pub fn camera_rt(&self, q: &SVector<f64, N>) -> RowsPose {
        let cam = match &self.generated {
            Some(m) => self.camera_of_link(&(m.camera_pose)(&q.data.0[0])),
            None => self.camera_world(&self.frames(q)),
        };
        RowsPose {
            rotation: generated::rows(&cam.r),
            translation: [cam.p.x, cam.p.y, cam.p.z],
        }
    }

    /// Camera body Jacobian `J_c` (Pinocchio's LOCAL frame Jacobian): `J_c q̇ = [v; ω]`,
    /// the linear velocity of the camera origin (m/s) and the angular velocity (rad/s),
    /// both in camera axes. Rows `[vx, vy, vz, ωx, ωy, ωz]`, columns in joint order.
    pub fn camera_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, 6, N> {
        if self.generated.is_some() {
            return self.camera_pose_jacobian(q).1;
        }
        let fr = self.frames(q);
        let cam = self.camera_world(&fr);
        Self::local_jacobian(&fr, &cam)
    }

    /// [`Robot::camera_pose`] and [`Robot::camera_jacobian`] from one kinematics pass.
    pub fn camera_pose_jacobian(
        &self,
        q: &SVector<f64, N>,
    ) -> (Isometry3<f64>, SMatrix<f64, 6, N>) {
        if let Some(m) = &self.generated {
            let pj = (m.camera_pose_jacobian)(&q.data.0[0]);
            let (cam, j) = self.camera_of_link_jacobian(&pj.pose, &pj.jacobian);
            return (cam.to_isometry(), j);
        }
        let fr = self.frames(q);
        let cam = self.camera_world(&fr);
        (cam.to_isometry(), Self::local_jacobian(&fr, &cam))
    }

    /// [`Robot::camera_pose`], [`Robot::camera_jacobian`] and [`Robot::gravity_torque`]
    /// from one kinematics pass: `(T_base_camera, J_c, g(q))`, with the frames and
    /// units of those functions (pose in the base frame, translation in m; LOCAL
    /// camera Jacobian, rows `[v; ω]` in camera axes; `g` in N·m / N, the torque that
    /// holds the robot still). Equal to the separate calls up to rounding; cheaper
    /// than calling them in turn (one `sin`/`cos` per joint instead of two), which is
    /// what a controller tick needs.
    pub fn kinematics_and_gravity(
        &self,
        q: &SVector<f64, N>,
    ) -> (Isometry3<f64>, SMatrix<f64, 6, N>, SVector<f64, N>) {
        if let Some(m) = &self.generated {
            let kg = (m.kinematics_and_gravity)(&q.data.0[0]);
            let (cam, j) = self.camera_of_link_jacobian(&kg.pose, &kg.jacobian);
            return (cam.to_isometry(), j, SVector::from(kg.gravity_torque));
        }
        let fr = self.frames(q);
        let cam = self.camera_world(&fr);
        (
            cam.to_isometry(),
            Self::local_jacobian(&fr, &cam),
            self.gravity_from(&fr),
        )
    }

    /// Joint-space mass matrix `H(q)` (kg·m², kg for prismatic rows/columns), symmetric
    /// positive definite for a physical model (composite-rigid-body algorithm), with the
    /// armature on its diagonal ([`Robot::set_armature`]).
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        match &self.generated {
            Some(m) => mat_of(&(m.mass_matrix)(&q.data.0[0], &self.armature)),
            None => self.mass_matrix_generic(q, &self.armature),
        }
    }

    fn mass_matrix_generic(&self, q: &SVector<f64, N>, armature: &[f64; N]) -> SMatrix<f64, N, N> {
        let fr = self.frames(q);
        let world = self.world_bodies(&fr);
        Self::crba(&fr, &world) + SMatrix::from_diagonal(&SVector::from(*armature))
    }

    /// Generalized gravity `g(q) = rnea(q, 0, 0)` (N·m / N): the torques that hold the
    /// robot still.
    pub fn gravity_torque(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        if let Some(m) = &self.generated {
            return SVector::from((m.gravity_torque)(&q.data.0[0]));
        }
        let fr = self.frames(q);
        self.gravity_from(&fr)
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
        let world = self.world_bodies(&fr);
        let mut inert = [Inertia::zero(); N];
        let mut s = [Vector6::zeros(); N];
        for k in 0..N {
            inert[k] = world[k].about_origin();
            s[k] = fr.s6(k);
        }
        let mut v = [Vector6::zeros(); N];
        let mut sdot = [Vector6::zeros(); N];
        let mut vk = Vector6::zeros();
        for k in 0..N {
            vk += s[k] * qd[k];
            v[k] = vk;
            sdot[k] = cross_motion(&vk, &s[k]);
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
            let f = ic.mul(&sdot[k]) + bc * s[k];
            for i in 0..=k {
                c[(i, k)] = s[i].dot(&f);
            }
            // Row k, columns j < k: S_kᵀ (Ic Ṡ_j + Bc S_j) = (Ic S_k)·Ṡ_j + (Bcᵀ S_k)·S_j.
            let u = ic.mul(&s[k]);
            let w = bc.transpose() * s[k];
            for j in 0..k {
                c[(k, j)] = u.dot(&sdot[j]) + w.dot(&s[j]);
            }
        }
        c
    }

    /// Nonlinear effects `C(q, q̇) q̇ + g(q) = rnea(q, q̇, 0)` (N·m / N).
    pub fn nonlinear_effects(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        match &self.generated {
            Some(m) => SVector::from((m.nonlinear_effects)(&q.data.0[0], &qd.data.0[0])),
            None => self.nonlinear_effects_generic(q, qd),
        }
    }

    fn nonlinear_effects_generic(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let fr = self.frames(q);
        let world = self.world_bodies(&fr);
        self.rnea(&fr, &world, qd, None)
    }

    /// Inverse dynamics `τ = H q̈ + C q̇ + g` (N·m / N), recursive Newton–Euler, plus
    /// `armature ∘ q̈`.
    pub fn inverse_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let fr = self.frames(q);
        let world = self.world_bodies(&fr);
        self.rnea(&fr, &world, qd, Some(qdd)) + SVector::from(self.armature).component_mul(qdd)
    }

    /// Forward dynamics `q̈ = H⁻¹ (τ − C q̇ − g)` (rad/s² / m/s²).
    ///
    /// `H` from the composite-rigid-body algorithm and `C q̇ + g` from RNEA, sharing
    /// one kinematics pass and the base-frame body inertias, then nalgebra's Cholesky
    /// solve on the stack. `H` is positive definite for any model with positive
    /// masses and inertias, but a URDF can describe a degenerate one (e.g. a joint
    /// that moves only massless links): when a pivot is not above `1e-12` times its
    /// diagonal entry, the solve is a plain Cholesky factorization of `H` or, if that
    /// fails, the pseudo-inverse (minimum-norm least-squares) solution from a
    /// symmetric eigendecomposition of `H`, which is the exact inverse when `H` is
    /// merely indefinite and leaves the accelerations of massless directions at zero.
    /// Never panics; non-finite inputs give non-finite outputs.
    ///
    /// (The articulated-body algorithm, O(N), was measured too: for N ≤ 6 it does
    /// about as many operations, but its tip-to-base recursion has a long chain of
    /// dependent operations, one division per joint on it, and it was about 15 % slower
    /// than this; it is kept as an independent check in the unit tests.)
    pub fn forward_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        match &self.generated {
            Some(m) => SVector::from((m.forward_dynamics)(
                &q.data.0[0],
                &qd.data.0[0],
                &tau.data.0[0],
                &self.armature,
            )),
            None => self.forward_dynamics_generic(q, qd, tau, &self.armature),
        }
    }

    fn forward_dynamics_generic(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
        armature: &[f64; N],
    ) -> SVector<f64, N> {
        let fr = self.frames(q);
        let world = self.world_bodies(&fr);
        let h = Self::crba(&fr, &world) + SMatrix::from_diagonal(&SVector::from(*armature));
        let rhs = tau - self.rnea(&fr, &world, qd, None);
        match linalg::solve_cholesky(&h, &rhs) {
            Some(qdd) => qdd,
            None => linalg::solve_symmetric(&h, &rhs),
        }
    }

    /// Kinetic energy `½ q̇ᵀ H(q) q̇` (J), computed as the sum of the bodies' energies
    /// and the rotors' `½ armature_i q̇_i²`.
    pub fn kinetic_energy(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> f64 {
        match &self.generated {
            Some(m) => (m.kinetic_energy)(&q.data.0[0], &qd.data.0[0], &self.armature),
            None => self.kinetic_energy_generic(q, qd, &self.armature),
        }
    }

    fn kinetic_energy_generic(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        armature: &[f64; N],
    ) -> f64 {
        let fr = self.frames(q);
        let world = self.world_bodies(&fr);
        let mut v = Sv::zero();
        let mut e = 0.0;
        for k in 0..N {
            v += fr.s[k] * qd[k];
            // m |v_c|² + ωᵀ ic ω.
            let b = &world[k];
            let vc = v.l + v.a.cross(&b.c);
            e += b.m * vc.norm_squared() + v.a.dot(&mulv3(&b.ic, &v.a));
            e += armature[k] * qd[k] * qd[k];
        }
        0.5 * e
    }

    // ----- internals -------------------------------------------------------------

    /// The camera frame from a generated camera-link pose: the offset applied when it
    /// is not the identity.
    #[inline(always)]
    fn camera_of_link(&self, link: &RowsPose) -> Pose {
        let link = Pose {
            r: mat_of(&link.rotation),
            p: Vector3::from(link.translation),
        };
        if self.offset_identity {
            link
        } else {
            link.compose(&self.offset)
        }
    }

    /// Camera pose and LOCAL Jacobian from the generated camera-link ones: with the
    /// offset `(R_o, p_o)`, `ω_c = R_oᵀ ω`, `v_c = R_oᵀ (v + ω × p_o)`.
    #[inline(always)]
    fn camera_of_link_jacobian(
        &self,
        link: &RowsPose,
        j: &[[f64; N]; 6],
    ) -> (Pose, SMatrix<f64, 6, N>) {
        let cam = self.camera_of_link(link);
        let mut jac = mat_of(j);
        if !self.offset_identity {
            let (ro, po) = (&self.offset.r, &self.offset.p);
            for k in 0..N {
                let v = Vector3::new(jac[(0, k)], jac[(1, k)], jac[(2, k)]);
                let w = Vector3::new(jac[(3, k)], jac[(4, k)], jac[(5, k)]);
                let (vc, wc) = (mulv3_t(ro, &(v + w.cross(po))), mulv3_t(ro, &w));
                for i in 0..3 {
                    jac[(i, k)] = vc[i];
                    jac[(i + 3, k)] = wc[i];
                }
            }
        }
        (cam, jac)
    }

    /// Forward kinematics of all bodies, base frame. One `sin_cos` per revolute joint;
    /// coordinate-axis joints rotate by mixing two columns.
    #[inline(always)]
    fn frames(&self, q: &SVector<f64, N>) -> Frames<N> {
        // All (sin, cos) first: independent of each other and of the matrix chain.
        let mut sc = [(0.0, 1.0); N];
        for k in 0..N {
            sc[k] = self.joints[k].sin_cos(q[k]);
        }
        let mut fr = Frames {
            r: [Matrix3::zeros(); N],
            p: [Vector3::zeros(); N],
            s: [Sv::zero(); N],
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
            let a = j.axis_in(&r0);
            let (r, p) = match j.kind {
                JointKind::Revolute => {
                    fr.s[k] = Sv { l: p0.cross(&a), a };
                    (j.rotate(&r0, sc[k].0, sc[k].1), p0)
                }
                JointKind::Prismatic => {
                    fr.s[k] = Sv {
                        l: a,
                        a: Vector3::zeros(),
                    };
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

    /// Body inertias in the base frame (centre-of-mass form).
    #[inline(always)]
    fn world_bodies(&self, fr: &Frames<N>) -> [ComInertia; N] {
        let mut w = [ComInertia::zero(); N];
        for (k, (wk, b)) in w.iter_mut().zip(&self.bodies).enumerate() {
            *wk = b.transformed(&fr.pose(k));
        }
        w
    }

    /// Camera frame in the base frame.
    #[inline(always)]
    fn camera_world(&self, fr: &Frames<N>) -> Pose {
        match (fr.r.last(), fr.p.last()) {
            (Some(r), Some(p)) => Pose { r: *r, p: *p }.compose(&self.camera),
            _ => self.camera,
        }
    }

    /// LOCAL camera Jacobian: column k is `S_k` moved to the camera origin
    /// (`v = v_S + ω × p_cam`) in camera axes.
    #[inline(always)]
    fn local_jacobian(fr: &Frames<N>, cam: &Pose) -> SMatrix<f64, 6, N> {
        let mut jac = SMatrix::<f64, 6, N>::zeros();
        for k in 0..N {
            let s = &fr.s[k];
            let v = s.l + s.a.cross(&cam.p);
            let (vc, wc) = (mulv3_t(&cam.r, &v), mulv3_t(&cam.r, &s.a));
            for i in 0..3 {
                jac[(i, k)] = vc[i];
                jac[(i + 3, k)] = wc[i];
            }
        }
        jac
    }

    /// `g(q)`: the composite inertia of bodies k.. applied to the base acceleration −g
    /// needs only its mass and first moment: `Ic · [−g; 0] = [−m g; −h × g]`.
    #[inline(always)]
    fn gravity_from(&self, fr: &Frames<N>) -> SVector<f64, N> {
        let g = &self.gravity;
        let mut m = 0.0;
        let mut h = Vector3::zeros();
        let mut tau = SVector::zeros();
        for k in (0..N).rev() {
            let b = &self.bodies[k];
            m += b.m;
            h += (mulv3(&fr.r[k], &b.c) + fr.p[k]) * b.m;
            let s = &fr.s[k];
            tau[k] = -(m * s.l.dot(g) + s.a.dot(&h.cross(g)));
        }
        tau
    }

    /// Recursive Newton–Euler in the base frame (gravity as a base acceleration);
    /// `qdd = None` is `q̈ = 0`.
    #[inline(always)]
    fn rnea(
        &self,
        fr: &Frames<N>,
        world: &[ComInertia; N],
        qd: &SVector<f64, N>,
        qdd: Option<&SVector<f64, N>>,
    ) -> SVector<f64, N> {
        let mut v = Sv::zero();
        let mut a = Sv {
            l: -self.gravity,
            a: Vector3::zeros(),
        };
        let mut f = [Sv::zero(); N];
        for k in 0..N {
            let s = fr.s[k];
            let vj = s * qd[k];
            a += v.cross_motion(&vj);
            if let Some(qdd) = qdd {
                a += s * qdd[k];
            }
            v += vj;
            f[k] = world[k].force(&v, &a);
        }
        let mut tau = SVector::zeros();
        let mut acc = Sv::zero();
        for k in (0..N).rev() {
            acc += f[k];
            tau[k] = fr.s[k].dot(&acc);
        }
        tau
    }

    /// Composite-rigid-body algorithm in the base frame.
    #[inline(always)]
    fn crba(fr: &Frames<N>, world: &[ComInertia; N]) -> SMatrix<f64, N, N> {
        let mut h = SMatrix::<f64, N, N>::zeros();
        let mut ic = Inertia::zero();
        for k in (0..N).rev() {
            ic = ic.add(&world[k].about_origin());
            let f = ic.mul_sv(&fr.s[k]);
            for i in 0..=k {
                let hik = fr.s[i].dot(&f);
                h[(i, k)] = hik;
                h[(k, i)] = hik;
            }
        }
        h
    }

    /// Articulated-body algorithm in the base frame (all spatial quantities about the
    /// base origin, base axes, so no transforms between bodies): `None` when a pivot
    /// `D_k` is not clearly positive or the result is not finite. Test-only: an
    /// independent check of [`Robot::forward_dynamics`] (see there).
    ///
    /// Written for the deviation `δa_k = a_k − ab_k` of the body accelerations from
    /// their values `ab_k` at `q̈ = 0` (gravity included): the bias forces are then the
    /// Newton–Euler forces at `ab_k`, and no articulated inertia multiplies the
    /// velocity-product accelerations.
    #[cfg(test)]
    fn aba(
        &self,
        fr: &Frames<N>,
        world: &[ComInertia; N],
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        // Pass 1 (base → tip): velocities, accelerations at q̈ = 0 and their forces.
        let mut v = Sv::zero();
        let mut ab = Sv {
            l: -self.gravity,
            a: Vector3::zeros(),
        };
        let mut bias = [Sv::zero(); N];
        for k in 0..N {
            let vj = fr.s[k] * qd[k];
            ab += v.cross_motion(&vj);
            v += vj;
            bias[k] = world[k].force(&v, &ab);
        }
        // Pass 2 (tip → base): articulated inertias IA and bias forces pA, accumulated
        // into the parent (same frame: a plain sum).
        let mut ia = ArtInertia::zero();
        let mut pa = Sv::zero();
        let mut u = [Sv::zero(); N];
        let mut dinv = [0.0; N];
        let mut uf = [0.0; N];
        let (mut dmin, mut dmax) = (f64::INFINITY, 0.0_f64);
        for k in (0..N).rev() {
            ia.add_body(&world[k]);
            pa += bias[k];
            let s = &fr.s[k];
            let uk = ia.mul(s);
            let d = s.dot(&uk);
            dmin = dmin.min(d);
            dmax = dmax.max(d);
            let di = 1.0 / d;
            let ufk = tau[k] - s.dot(&pa);
            u[k] = uk;
            dinv[k] = di;
            uf[k] = ufk;
            if k > 0 {
                // Ia = IA − U D⁻¹ Uᵀ, pa = pA + U D⁻¹ u.
                let ud = uk * di;
                ia.sub_outer(&ud, &uk);
                pa += ud * ufk;
            }
        }
        if dmin.is_nan() || dmin <= 1e-12 * dmax {
            return None;
        }
        // Pass 3 (base → tip): q̈ and the acceleration deviations.
        let mut da = Sv::zero();
        let mut qdd = SVector::<f64, N>::zeros();
        for k in 0..N {
            let x = (uf[k] - u[k].dot(&da)) * dinv[k];
            qdd[k] = x;
            da += fr.s[k] * x;
        }
        if qdd.iter().all(|x| x.is_finite()) {
            Some(qdd)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot<const N: usize>(name: &str) -> Robot<N> {
        let path = format!(
            "{}/../reference/robots/{name}.urdf",
            env!("CARGO_MANIFEST_DIR")
        );
        Robot::from_urdf_file(path, "camera").unwrap()
    }

    /// A spread of states (q over several turns, both signs of q̇ and τ).
    fn states<const N: usize>() -> impl Iterator<Item = [SVector<f64, N>; 3]> {
        (0..40).map(|s| {
            let s = f64::from(s);
            [
                SVector::from_fn(|i, _| (1.7 * s + 0.9 * i as f64).sin() * 7.0),
                SVector::from_fn(|i, _| (0.3 * s - 1.1 * i as f64).cos() * 2.0),
                SVector::from_fn(|i, _| (2.3 * s + 0.4 * i as f64).sin() * 20.0),
            ]
        })
    }

    fn check<const N: usize>(r: &Robot<N>) {
        for [q, qd, tau] in states::<N>() {
            let qdd = r.forward_dynamics(&q, &qd, &tau);
            // Independent algorithms: ABA, and CRBA + RNEA with the general solver.
            let fr = r.frames(&q);
            let world = r.world_bodies(&fr);
            let aba = r.aba(&fr, &world, &qd, &tau).unwrap();
            let h = r.mass_matrix(&q);
            let general = linalg::solve_symmetric(&h, &(tau - r.nonlinear_effects(&q, &qd)));
            let scale = qdd.amax().max(1.0);
            assert!((aba - qdd).amax() < 1e-11 * scale, "{aba} {qdd}");
            assert!((general - qdd).amax() < 1e-11 * scale, "{general} {qdd}");
            assert!((r.inverse_dynamics(&q, &qd, &qdd) - tau).amax() < 1e-10);
            // The combined kinematics pass equals the separate calls.
            let (t, j, g) = r.kinematics_and_gravity(&q);
            let (t1, j1) = r.camera_pose_jacobian(&q);
            assert_eq!(t, t1);
            assert_eq!(j, j1);
            assert_eq!(g, r.gravity_torque(&q));
            assert!((g - r.nonlinear_effects(&q, &SVector::zeros())).amax() < 1e-12);
        }
    }

    #[test]
    fn forward_dynamics_agrees_with_aba_and_the_general_solver() {
        check(&robot::<3>("arm3"));
        check(&robot::<6>("ur5"));
        let mut ur5 = robot::<6>("ur5");
        ur5.set_gravity(Vector3::new(1.0, -2.0, 3.0));
        check(&ur5);
    }

    /// Massless last joint: ABA and LDLᵀ refuse, the general solver answers.
    #[test]
    fn degenerate_models_use_the_general_solver() {
        let xml = r#"<robot name="t"><link name="base"/>
            <link name="l1"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
              <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
            <link name="l2"/>
            <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
              <origin xyz="0 0 0"/><axis xyz="0 0 1"/></joint>
            <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
              <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/></joint></robot>"#;
        let r = Robot::<2>::from_urdf_str(xml, "l2").unwrap();
        let q = SVector::<f64, 2>::new(0.3, 0.2);
        let (qd, tau) = (SVector::zeros(), SVector::<f64, 2>::new(0.09, 1.0));
        let fr = r.frames(&q);
        assert!(r.aba(&fr, &r.world_bodies(&fr), &qd, &tau).is_none());
        assert!(linalg::solve_cholesky(&r.mass_matrix(&q), &tau).is_none());
        let qdd = r.forward_dynamics(&q, &qd, &tau);
        assert!((qdd[0] - 1.0).abs() < 1e-9 && qdd[1].abs() < 1e-9, "{qdd}");
    }

    /// A robot rebuilt from its exported chain data (no URDF) is the same robot: same
    /// names, limits, kinematics and dynamics, bit for bit.
    #[test]
    fn chain_data_round_trip() {
        fn check<const N: usize>(name: &str) {
            let a: Robot<N> = robot(name);
            let b = Robot::<N>::from_chain_data(&a.chain_data()).unwrap();
            assert_eq!(a.joint_names(), b.joint_names());
            assert_eq!(a.joint_limits(), b.joint_limits());
            assert_eq!(a.base_frame(), b.base_frame());
            assert_eq!(a.gravity(), b.gravity());
            for [q, qd, tau] in states::<N>().take(10) {
                assert_eq!(a.mass_matrix(&q), b.mass_matrix(&q));
                assert_eq!(a.camera_rt(&q), b.camera_rt(&q));
                assert_eq!(
                    a.forward_dynamics(&q, &qd, &tau),
                    b.forward_dynamics(&q, &qd, &tau)
                );
            }
        }
        check::<3>("arm3");
        check::<6>("ur5");
    }

    /// Bad chain data is refused with an error naming what is wrong.
    #[test]
    fn chain_data_errors() {
        let a: Robot<3> = robot("arm3");
        let d = a.chain_data();
        let e = Robot::<2>::from_chain_data(&d).unwrap_err();
        assert!(matches!(e, RobotError::DofMismatch { found: 3, .. }), "{e}");
        let mut bad = d.clone();
        bad.joints[1].axis = [0.0; 3];
        let e = Robot::<3>::from_chain_data(&bad).unwrap_err().to_string();
        assert!(
            e.contains(&d.joints[1].name) && e.contains("zero axis"),
            "{e}"
        );
        let mut bad = d.clone();
        bad.bodies[2].mass = f64::NAN;
        let e = Robot::<3>::from_chain_data(&bad).unwrap_err().to_string();
        assert!(e.contains("body 2") && e.contains(&d.joints[2].name), "{e}");
        let mut bad = d.clone();
        bad.joints[0].limits = (1.0, -1.0);
        let e = Robot::<3>::from_chain_data(&bad).unwrap_err().to_string();
        assert!(e.contains("limits"), "{e}");
        let mut bad = d;
        bad.gravity[2] = f64::INFINITY;
        assert!(Robot::<3>::from_chain_data(&bad).is_err());
    }
}
