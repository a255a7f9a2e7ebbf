//! Robot-specific generated dynamics ([`GeneratedModel`]) and the plain-data chain
//! export ([`ChainData`]) they are generated from.
//!
//! `vs robot-gen URDF --camera FRAME --name NAME` converts [`Robot::chain_data`] into
//! the generator's input (`vs_robot_gen::ChainSpec`, crate `vs-robot-gen`) and prints a module of
//! straight-line functions with a `MODEL` constant; `vs_generated::robots` holds the
//! modules of the reference robots. [`Robot::attach_generated`] checks a model against
//! the generic algorithm before the robot uses it.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::chain::JointKind;
use super::error::RobotError;
use super::Robot;
use crate::camera::NoiseRng;

/// A frame's pose in the base frame B, `T_B_F = (R, t)`: `x_B = R x_F + t`, so the
/// columns of `R` are F's axes in B (DESIGN §1). Generated functions return the
/// camera **link**'s pose ([`GeneratedModel::camera_pose`]); [`Robot::camera_rt`]
/// returns the camera frame's (the robot's camera offset applied).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowsPose {
    /// Rotation `R` (base ← frame) by rows: `rotation[i][j] = R[(i, j)]`.
    pub rotation: [[f64; 3]; 3],
    /// Origin of the frame in the base frame (m).
    pub translation: [f64; 3],
}

/// Generated forward dynamics: `(q, q̇, τ, armature) ↦ q̈`.
pub type ForwardDynamicsFn<const N: usize> =
    fn(&[f64; N], &[f64; N], &[f64; N], &[f64; N]) -> [f64; N];

/// The camera link's pose and body Jacobian, as
/// [`GeneratedModel::camera_pose_jacobian`] returns them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseJacobian<const N: usize> {
    /// Camera link pose in the base frame.
    pub pose: RowsPose,
    /// Camera link body Jacobian (Pinocchio's LOCAL frame), by rows: `J q̇ = [v; ω]`,
    /// linear rows first (`vx, vy, vz` in m/s, then `ωx, ωy, ωz` in rad/s, all in the
    /// camera link's axes), one column per joint in joint order.
    pub jacobian: [[f64; N]; 6],
}

/// The camera link's pose and body Jacobian and the gravity torque from one pass, as
/// [`GeneratedModel::kinematics_and_gravity`] returns them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicsAndGravity<const N: usize> {
    /// Camera link pose in the base frame ([`PoseJacobian::pose`]).
    pub pose: RowsPose,
    /// Camera link body Jacobian, linear rows first ([`PoseJacobian::jacobian`]).
    pub jacobian: [[f64; N]; 6],
    /// Gravity torque `g(q)` (N·m / N, joint order): the torque that holds the robot
    /// still ([`GeneratedModel::gravity_torque`]).
    pub gravity_torque: [f64; N],
}

/// The functions of one generated robot module (`vs_robot_gen`), with what they
/// were generated for. Frames, units and joint order are those of [`Robot`]; the
/// pose and Jacobian are those of the camera **link** (a camera offset set on the
/// robot is applied by the robot); gravity is built in ([`GeneratedModel::gravity`]).
///
/// Build it from a generated module's `MODEL` constant and attach it with
/// [`Robot::attach_generated`], which verifies it.
#[derive(Clone, Copy, Debug)]
pub struct GeneratedModel<const N: usize> {
    /// Module name.
    pub name: &'static str,
    /// URDF `<robot name>` it was generated from.
    pub robot: &'static str,
    /// Base frame (URDF root link).
    pub base_frame: &'static str,
    /// Camera link.
    pub camera_frame: &'static str,
    /// Joint names from the base.
    pub joint_names: [&'static str; N],
    /// Gravity built into the code (m/s², base frame).
    pub gravity: [f64; 3],
    /// `q̈ = (H + diag(a))⁻¹ (τ − C q̇ − g)`, from `(q, q̇, τ, a)` with `a` the armature.
    pub forward_dynamics: ForwardDynamicsFn<N>,
    /// `H(q) + diag(a)`, rows, from `(q, a)`.
    pub mass_matrix: fn(&[f64; N], &[f64; N]) -> [[f64; N]; N],
    /// `C(q, q̇) q̇ + g(q)`.
    pub nonlinear_effects: fn(&[f64; N], &[f64; N]) -> [f64; N],
    /// `g(q)`.
    pub gravity_torque: fn(&[f64; N]) -> [f64; N],
    /// Camera link pose in the base frame.
    pub camera_pose: fn(&[f64; N]) -> RowsPose,
    /// Camera link pose and LOCAL (body) Jacobian.
    pub camera_pose_jacobian: fn(&[f64; N]) -> PoseJacobian<N>,
    /// Camera link pose, LOCAL Jacobian and `g(q)` from one pass.
    pub kinematics_and_gravity: fn(&[f64; N]) -> KinematicsAndGravity<N>,
    /// `½ q̇ᵀ (H(q) + diag(a)) q̇` (J), from `(q, q̇, a)`.
    pub kinetic_energy: fn(&[f64; N], &[f64; N], &[f64; N]) -> f64,
}

/// One moving joint of [`ChainData`].
#[derive(Clone, Debug, PartialEq)]
pub struct ChainJointData {
    /// Joint name.
    pub name: String,
    /// `true` for revolute / continuous (q in rad), `false` for prismatic (q in m).
    pub revolute: bool,
    /// Rotation of the joint frame at `q = 0` in the previous body's frame, rows.
    pub rotation: [[f64; 3]; 3],
    /// Origin of the joint frame in the previous body's frame (m).
    pub translation: [f64; 3],
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
    /// Joint limits (lower, upper), rad or m; ±∞ when the URDF gives none.
    pub limits: (f64, f64),
}

/// The body moved by one joint of [`ChainData`] (links fixed to it merged).
#[derive(Clone, Debug, PartialEq)]
pub struct ChainBodyData {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the joint frame (m).
    pub com: [f64; 3],
    /// Rotational inertia about the centre of mass in joint-frame axes (kg·m²), rows.
    pub inertia: [[f64; 3]; 3],
}

/// The serial chain a [`Robot`] models, as plain data (after the URDF extraction:
/// fixed joints merged into placements, masses merged into bodies).
#[derive(Clone, Debug, PartialEq)]
pub struct ChainData {
    /// URDF `<robot name>`.
    pub robot: String,
    /// Base frame (URDF root link).
    pub base_frame: String,
    /// Camera link name.
    pub camera_frame: String,
    /// Moving joints from the base.
    pub joints: Vec<ChainJointData>,
    /// Body i moved by joint i.
    pub bodies: Vec<ChainBodyData>,
    /// Camera link frame in the last body's frame: rotation rows, translation (m).
    /// The robot's camera offset is not included.
    pub tip: ([[f64; 3]; 3], [f64; 3]),
    /// The robot's gravity (m/s², base frame).
    pub gravity: [f64; 3],
}

/// A matrix by rows.
pub(super) fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Largest `|a − b|` over the entries, relative to the largest `|b|` (floor 1e-12); a
/// NaN difference counts as infinite. The measure of [`Robot::attach_generated`]'s
/// comparison (and of `vs robot-gen --check`).
pub fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, x| m.max(x.abs())).max(1e-12);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(
            0.0_f64,
            |m, e| if e.is_nan() { f64::INFINITY } else { m.max(e) },
        )
        / scale
}

/// [`relative_error`] when above `tol`.
fn mismatch(a: &[f64], b: &[f64], tol: f64) -> Option<f64> {
    let err = relative_error(a, b);
    (err > tol).then_some(err)
}

/// Relative tolerance of [`Robot::attach_generated`]'s comparison.
pub const ATTACH_TOLERANCE: f64 = 1e-9;

/// Number of states [`Robot::attach_generated`] compares at.
pub const ATTACH_STATES: usize = 16;

impl<const N: usize> Robot<N> {
    /// The modelled chain as plain data (what `vs robot-gen` generates code from).
    pub fn chain_data(&self) -> ChainData {
        ChainData {
            robot: self.name.clone(),
            base_frame: self.base_frame.clone(),
            camera_frame: self.camera_frame.clone(),
            joints: (0..N)
                .map(|k| {
                    let j = &self.joints[k];
                    ChainJointData {
                        name: self.joint_names[k].clone(),
                        revolute: j.kind == JointKind::Revolute,
                        rotation: rows(&j.placement.r),
                        translation: arr(&j.placement.p),
                        axis: arr(&j.axis),
                        limits: j.limits,
                    }
                })
                .collect(),
            bodies: self
                .bodies
                .iter()
                .map(|b| ChainBodyData {
                    mass: b.m,
                    com: arr(&b.c),
                    inertia: rows(&b.ic),
                })
                .collect(),
            tip: (rows(&self.tip.r), arr(&self.tip.p)),
            gravity: arr(&self.gravity),
        }
    }

    /// Makes the robot use `model`'s generated functions for forward dynamics, the mass
    /// matrix, nonlinear effects, gravity, camera pose / Jacobian and kinetic energy
    /// (the camera offset is applied on top; inverse dynamics and the Coriolis matrix
    /// stay generic), after checking it: same base and camera frames, joint names and
    /// gravity, and agreement with the generic algorithm at [`ATTACH_STATES`]
    /// pseudo-random states to [`ATTACH_TOLERANCE`] (relative to each quantity's largest
    /// entry). A model generated from another URDF, or from an edited one, is refused.
    /// [`Robot::set_gravity`] with another gravity detaches the model.
    ///
    /// # Errors
    /// [`RobotError::GeneratedMismatch`] naming the model and the first difference.
    pub fn attach_generated(&mut self, model: GeneratedModel<N>) -> Result<(), RobotError> {
        let refuse = |reason: String| {
            Err(RobotError::GeneratedMismatch {
                model: model.name.to_string(),
                reason,
            })
        };
        if model.base_frame != self.base_frame || model.camera_frame != self.camera_frame {
            return refuse(format!(
                "it was generated for base '{}' and camera frame '{}', this robot has '{}' and '{}'",
                model.base_frame, model.camera_frame, self.base_frame, self.camera_frame
            ));
        }
        if model
            .joint_names
            .iter()
            .zip(&self.joint_names)
            .any(|(a, b)| a != b)
        {
            return refuse(format!(
                "it was generated for the joints {:?}, this robot has {:?}",
                model.joint_names, self.joint_names
            ));
        }
        if model.gravity != arr(&self.gravity) {
            return refuse(format!(
                "it was generated for gravity {:?} m/s², this robot has {:?}; regenerate it for this \
                 gravity",
                model.gravity,
                arr(&self.gravity)
            ));
        }
        let mut rng = NoiseRng::new(0x9e37_79b9_7f4a_7c15);
        let mut rnd = move || 2.0 * rng.uniform() - 1.0;
        for s in 0..ATTACH_STATES {
            let q: [f64; N] = std::array::from_fn(|_| 3.0 * rnd());
            let qd: [f64; N] = std::array::from_fn(|_| 2.0 * rnd());
            let tau: [f64; N] = std::array::from_fn(|_| 10.0 * rnd());
            // every other state with a test armature, so that its handling is checked too
            let a: [f64; N] = if s % 2 == 0 {
                [0.0; N]
            } else {
                std::array::from_fn(|_| 0.5 * (1.0 + rnd()))
            };
            let (qv, qdv, tv) = (SVector::from(q), SVector::from(qd), SVector::from(tau));
            let pj = (model.camera_pose_jacobian)(&q);
            let kg = (model.kinematics_and_gravity)(&q);
            let pose = (model.camera_pose)(&q);
            let fr = self.frames(&qv);
            let link = fr.link_pose(self.tip);
            let jl = Self::local_jacobian(&fr, &link);
            let flat_j = |j: &[[f64; N]; 6]| j.concat();
            let gen_h = (model.mass_matrix)(&q, &a).concat();
            let generic_h = self.mass_matrix_generic(&qv, &a);
            let checks: [(&str, Vec<f64>, Vec<f64>); 8] = [
                (
                    "forward dynamics",
                    (model.forward_dynamics)(&q, &qd, &tau, &a).to_vec(),
                    self.forward_dynamics_generic(&qv, &qdv, &tv, &a)
                        .as_slice()
                        .to_vec(),
                ),
                (
                    "mass matrix",
                    gen_h,
                    (0..N * N).map(|k| generic_h[(k / N, k % N)]).collect(),
                ),
                (
                    "nonlinear effects",
                    (model.nonlinear_effects)(&q, &qd).to_vec(),
                    self.nonlinear_effects_generic(&qv, &qdv)
                        .as_slice()
                        .to_vec(),
                ),
                (
                    "gravity torque",
                    (model.gravity_torque)(&q).to_vec(),
                    self.gravity_from(&fr).as_slice().to_vec(),
                ),
                (
                    "kinematics_and_gravity's gravity torque",
                    kg.gravity_torque.to_vec(),
                    self.gravity_from(&fr).as_slice().to_vec(),
                ),
                (
                    "camera link pose",
                    [pj.pose, kg.pose, pose]
                        .iter()
                        .flat_map(|p| [p.rotation.concat(), p.translation.to_vec()])
                        .collect::<Vec<_>>()
                        .concat(),
                    [rows(&link.r).concat(), arr(&link.p).to_vec()]
                        .concat()
                        .repeat(3),
                ),
                (
                    "camera Jacobian",
                    [flat_j(&pj.jacobian), flat_j(&kg.jacobian)].concat(),
                    (0..6 * N)
                        .map(|k| jl[(k / N, k % N)])
                        .collect::<Vec<_>>()
                        .repeat(2),
                ),
                (
                    "kinetic energy",
                    vec![(model.kinetic_energy)(&q, &qd, &a)],
                    vec![self.kinetic_energy_generic(&qv, &qdv, &a)],
                ),
            ];
            for (what, a, b) in checks {
                if let Some(e) = mismatch(&a, &b, ATTACH_TOLERANCE) {
                    return refuse(format!(
                        "its {what} differs from the generic algorithm's by {e:.1e} (relative) at \
                         test state {s} (q = {q:?}); it was generated from another or an edited URDF: \
                         regenerate it (vs robot-gen)"
                    ));
                }
            }
        }
        self.generated = Some(model);
        Ok(())
    }

    /// Attaches the model of `models` generated for this robot (same URDF robot name
    /// and camera frame), if there is one: `Ok(Some(name))` when attached, `Ok(None)`
    /// when none is for this robot (the generic algorithms stay).
    ///
    /// # Errors
    /// The model for this robot does not pass [`Robot::attach_generated`] (e.g. the
    /// URDF was edited since generation, or another gravity is set); the robot keeps
    /// the generic algorithms.
    pub fn attach_matching(
        &mut self,
        models: &[GeneratedModel<N>],
    ) -> Result<Option<&'static str>, RobotError> {
        match models
            .iter()
            .find(|m| m.robot == self.name && m.camera_frame == self.camera_frame)
        {
            Some(m) => self.attach_generated(*m).map(|()| Some(m.name)),
            None => Ok(None),
        }
    }

    /// The attached generated model, if any.
    pub fn generated(&self) -> Option<&GeneratedModel<N>> {
        self.generated.as_ref()
    }

    /// Removes the attached generated model: the generic algorithms are used again.
    pub fn detach_generated(&mut self) {
        self.generated = None;
    }

    /// The name of the attached generated model ([`Robot::attach_generated`]), if any.
    pub fn generated_model_name(&self) -> Option<&str> {
        self.generated.as_ref().map(|m| m.name)
    }

    /// Which dynamics the robot uses: `"generated <name>"` or `"generic"`.
    pub fn dynamics_label(&self) -> String {
        match &self.generated {
            Some(m) => format!("generated {}", m.name),
            None => "generic".to_string(),
        }
    }
}

/// `SMatrix` from generated rows.
pub(super) fn mat_of<const R: usize, const C: usize>(m: &[[f64; C]; R]) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| m[i][j])
}
