//! Errors of robot-model construction.

use std::fmt;
use std::path::PathBuf;

/// Why a [`Robot`](super::Robot) could not be built from a URDF.
///
/// Every message says what is wrong and what to do about it. Errors from
/// [`Robot::from_urdf_file`](super::Robot::from_urdf_file) are wrapped in
/// [`RobotError::InFile`] (or are [`RobotError::Io`]) so that they name the file;
/// [`RobotError::cause`] gives the inner error.
#[derive(Debug)]
#[non_exhaustive]
pub enum RobotError {
    /// The URDF file could not be read.
    Io {
        /// The file that was asked for.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// An error (any other variant) in the URDF read from `path`.
    InFile {
        /// The URDF file.
        path: PathBuf,
        /// What is wrong with its content.
        source: Box<RobotError>,
    },
    /// The text is not a URDF that can be read (malformed XML, missing required element
    /// or attribute, bad number, unknown joint type, ...).
    Parse {
        /// The parser's message, starting with `line L, column C:`.
        message: String,
    },
    /// The URDF is well-formed but is not a valid kinematic tree, or holds a
    /// value the model cannot use (duplicate names, a joint naming a missing
    /// link, several roots, a cycle, a zero joint axis, a negative mass,
    /// non-finite numbers).
    InvalidModel {
        /// What is wrong.
        message: String,
    },
    /// A joint armature given to [`Robot::set_armature`](super::Robot::set_armature)
    /// is negative or not finite.
    InvalidArmature {
        /// The joint.
        joint: String,
        /// The value given (kg·m² or kg).
        value: f64,
    },
    /// No link of the URDF has the requested camera frame name.
    CameraFrameNotFound {
        /// The requested name.
        frame: String,
        /// All link names of the URDF, in file order.
        available: Vec<String>,
    },
    /// A moving joint that is not on the base-to-camera chain hangs off a link
    /// that moves with the chain and carries mass: the model is a tree, which a
    /// serial-chain `Robot` cannot represent unless the joint is locked
    /// ([`UrdfOptions::locked_joints`](super::UrdfOptions::locked_joints)).
    BranchingTree {
        /// The chain link the branch hangs off.
        link: String,
        /// The moving joint that starts the branch.
        joint: String,
        /// The moving joint of the chain that continues from `link` (`None`
        /// when `link` is past the last moving joint of the chain).
        chain_joint: Option<String>,
        /// A position to lock `joint` at that the message suggests (the middle of its
        /// limits, rad or m); `None` for a joint that cannot be locked (floating,
        /// planar, spherical).
        suggested_position: Option<f64>,
    },
    /// A link's rotational inertia is not physically consistent: not positive
    /// semi-definite, or its principal moments break the triangle inequality
    /// `I1 + I2 ≥ I3` (both up to a relative tolerance of 1e-6 of their sum).
    InvalidInertia {
        /// The link.
        link: String,
        /// The URDF values `[ixx, ixy, ixz, iyy, iyz, izz]` (kg·m², `<inertial>` frame).
        inertia: [f64; 6],
        /// The principal moments, ascending (kg·m²).
        principal_moments: [f64; 3],
        /// Which check failed.
        problem: InertiaProblem,
    },
    /// A joint to lock ([`UrdfOptions::locked_joints`](super::UrdfOptions::locked_joints))
    /// is not a joint of the URDF.
    LockedJointNotFound {
        /// The name given.
        joint: String,
        /// The URDF's moving joints (revolute, continuous, prismatic, ...), in file order.
        available: Vec<String>,
    },
    /// A joint to lock is not a one-coordinate moving joint: a `fixed` joint (already
    /// fixed; refused rather than ignored, since the position given for it would have no
    /// effect and the entry is most likely a mistake), or a `floating`, `planar` or
    /// `spherical` one (one position cannot lock it).
    LockedJointNotLockable {
        /// The joint.
        joint: String,
        /// Its URDF type.
        joint_type: String,
    },
    /// A joint is to be locked at a non-finite position or one outside its limits.
    LockedJointValue {
        /// The joint.
        joint: String,
        /// The position given (rad, or m for a prismatic joint).
        value: f64,
        /// The joint's limits `(lower, upper)` (±∞ when absent).
        limits: (f64, f64),
        /// The joint is prismatic (positions in m, else rad).
        prismatic: bool,
    },
    /// A joint on the chain has a type (or feature) this model does not support.
    UnsupportedJoint {
        /// The joint's name.
        joint: String,
        /// Its URDF type (`floating`, `planar`, `spherical`, or `mimic` for a
        /// mimic joint).
        joint_type: String,
    },
    /// The chain from the root to the camera frame has `found` moving joints,
    /// but `Robot<N>` was asked for with `N = expected`.
    DofMismatch {
        /// `N` of the requested `Robot<N>`.
        expected: usize,
        /// Number of moving (revolute, continuous, prismatic) joints on the chain.
        found: usize,
        /// Their names, from the base.
        joints: Vec<String>,
        /// The camera frame that ends the chain.
        camera_frame: String,
    },
    /// A generated model ([`Robot::attach_generated`](super::Robot::attach_generated))
    /// does not describe this robot.
    GeneratedMismatch {
        /// The generated module's name.
        model: String,
        /// What differs.
        reason: String,
    },
}

/// Which physical-consistency check a link inertia failed ([`RobotError::InvalidInertia`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InertiaProblem {
    /// A principal moment is negative: the matrix is not positive semi-definite.
    NotPositive,
    /// Two principal moments sum to less than the third.
    Triangle,
}

impl RobotError {
    /// The error without its file wrapper ([`RobotError::InFile`] → its source).
    pub fn cause(&self) -> &RobotError {
        match self {
            RobotError::InFile { source, .. } => source.cause(),
            other => other,
        }
    }
}

impl fmt::Display for RobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobotError::Io { path, source } => write!(
                f,
                "cannot read URDF file '{}': {source}; check the path (relative paths are resolved \
                 against the current directory)",
                path.display()
            ),
            RobotError::InFile { path, source } => {
                write!(f, "in URDF file '{}': {source}", path.display())
            }
            RobotError::Parse { message } => write!(
                f,
                "cannot parse the URDF: {message}; fix the XML (xacro files must be expanded to \
                 plain URDF first)"
            ),
            RobotError::InvalidModel { message } => write!(f, "invalid URDF model: {message}"),
            RobotError::InvalidArmature { joint, value } => write!(
                f,
                "armature of joint '{joint}' is {value}; it must be a finite number ≥ 0 (the \
                 reflected rotor inertia, kg·m² or kg; 0 for none)"
            ),
            RobotError::CameraFrameNotFound { frame, available } => write!(
                f,
                "camera frame '{frame}' is not a link of the URDF; available links: [{}]; pass one \
                 of these names (add a fixed joint and a link for the camera if it has none)",
                available.join(", ")
            ),
            RobotError::BranchingTree {
                link,
                joint,
                chain_joint,
                suggested_position,
            } => {
                write!(
                    f,
                    "the URDF is a tree, not a serial chain: link '{link}', which moves with the \
                     chain to the camera frame, has the moving child joint '{joint}'"
                )?;
                if let Some(c) = chain_joint {
                    write!(f, " besides the chain joint '{c}'")?;
                } else {
                    write!(f, " past the last moving joint of the chain")?;
                }
                write!(
                    f,
                    ", and the branch carries mass; a serial-chain Robot cannot model it: "
                )?;
                match suggested_position {
                    Some(p) => write!(
                        f,
                        "lock the joint at a position, e.g. with [robot] locked_joints = {{ {joint} = \
                         {p} }} in a scenario (UrdfOptions::lock(\"{joint}\", {p}) in Rust; rad, or \
                         m for a prismatic joint), make it fixed in the URDF, remove the branch (or \
                         its mass), or pick a camera frame on that branch"
                    ),
                    None => write!(
                        f,
                        "make '{joint}' fixed, remove the branch (or its mass), or pick a camera \
                         frame on that branch"
                    ),
                }
            }
            RobotError::InvalidInertia {
                link,
                inertia: [ixx, ixy, ixz, iyy, iyz, izz],
                principal_moments: [i1, i2, i3],
                problem,
            } => {
                write!(
                    f,
                    "link '{link}' has a physically impossible rotational inertia (ixx={ixx}, \
                     ixy={ixy}, ixz={ixz}, iyy={iyy}, iyz={iyz}, izz={izz} kg·m²; principal \
                     moments {i1:e}, {i2:e}, {i3:e}): "
                )?;
                match problem {
                    InertiaProblem::NotPositive => write!(
                        f,
                        "a principal moment is negative (the matrix is not positive \
                         semi-definite)"
                    )?,
                    InertiaProblem::Triangle => write!(
                        f,
                        "the principal moments break the triangle inequality ({i1:e} + {i2:e} < \
                         {i3:e}; every two must sum to at least the third)"
                    )?,
                }
                write!(
                    f,
                    "; fix the <inertia> of that link (check signs and units, kg·m² about the \
                     centre of mass)"
                )
            }
            RobotError::LockedJointNotFound { joint, available } => write!(
                f,
                "cannot lock joint '{joint}': the URDF has no joint of that name; its moving \
                 joints are [{}]",
                available.join(", ")
            ),
            RobotError::LockedJointNotLockable { joint, joint_type } => {
                if joint_type == "fixed" {
                    write!(
                        f,
                        "cannot lock joint '{joint}': it is a fixed joint already; remove it \
                         from locked_joints"
                    )
                } else {
                    write!(
                        f,
                        "cannot lock joint '{joint}': it is a {joint_type} joint, which one \
                         position cannot lock; only revolute, continuous and prismatic joints \
                         can be locked (make it fixed in the URDF instead)"
                    )
                }
            }
            RobotError::LockedJointValue {
                joint,
                value,
                limits: (lo, hi),
                prismatic,
            } => {
                let unit = if *prismatic { "m" } else { "rad" };
                if value.is_finite() {
                    write!(
                        f,
                        "cannot lock joint '{joint}' at {value} {unit}: outside its limits \
                         [{lo}, {hi}] {unit}; give a position within them"
                    )
                } else {
                    write!(
                        f,
                        "cannot lock joint '{joint}' at {value}: the position must be a finite \
                         number (within its limits [{lo}, {hi}] {unit})"
                    )
                }
            }
            RobotError::UnsupportedJoint { joint, joint_type } => {
                if joint_type == "mimic" {
                    write!(
                        f,
                        "joint '{joint}' on the chain to the camera frame is a mimic joint, which is \
                         not supported; remove the <mimic> element (the joint becomes independent) \
                         or make it fixed"
                    )
                } else {
                    write!(
                        f,
                        "joint '{joint}' on the chain to the camera frame has type '{joint_type}', \
                         which is not supported; only revolute, continuous, prismatic and fixed \
                         joints are (model a {joint_type} joint as a series of revolute/prismatic \
                         joints with massless links)"
                    )
                }
            }
            RobotError::DofMismatch {
                expected,
                found,
                joints,
                camera_frame,
            } => write!(
                f,
                "the chain from the root to camera frame '{camera_frame}' has {found} moving \
                 joint(s) [{}] but Robot<{expected}> was requested; use Robot<{found}> or another \
                 camera frame",
                joints.join(", ")
            ),
            RobotError::GeneratedMismatch { model, reason } => write!(
                f,
                "the generated robot model `{model}` does not match this robot: {reason}"
            ),
        }
    }
}

impl std::error::Error for RobotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            RobotError::Io { source, .. } => Some(source),
            RobotError::InFile { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}
