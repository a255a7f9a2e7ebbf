//! The serial chain from the root link to the camera link: the robot model's
//! construction-time input, from a URDF ([`super::urdf`], cargo feature `urdf`) or from
//! [`super::ChainData`] ([`super::Robot::from_chain_data`]).

use nalgebra::Vector3;

use super::spatial::{ComInertia, Pose};

/// Kind of a moving joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum JointKind {
    /// Rotation about the axis (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis (URDF `prismatic`).
    Prismatic,
}

/// One moving joint of the chain, in the frame of the previous moving body.
#[derive(Clone, Debug)]
pub(crate) struct ChainJoint {
    pub name: String,
    pub kind: JointKind,
    /// Joint frame (at q = 0) in the previous body's frame (root link frame for the
    /// first joint); fixed joints in between are merged in.
    pub placement: Pose,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// (lower, upper), rad or m; ±∞ when absent.
    pub limits: (f64, f64),
}

/// The serial chain from the root link to the camera link.
#[derive(Clone, Debug)]
pub(crate) struct Chain {
    pub root: String,
    pub joints: Vec<ChainJoint>,
    /// Inertia of body k (everything rigidly attached to the child of joint k), in
    /// joint k's frame.
    pub bodies: Vec<ComInertia>,
    /// Camera link frame in the frame of the last moving body (root link if none).
    pub tip: Pose,
}
