//! URDF → serial-chain model (construction time only; allocates freely).
//!
//! The URDF is a tree of links and joints. The chain is the path from the root link to
//! the camera link; every other branch must be fixed, massless, hang off the fixed
//! ground, or be locked ([`UrdfOptions::locked_joints`]): a locked joint is turned into
//! a fixed joint at the given position, so that its subtree becomes part of its parent's
//! rigid body (Pinocchio's `buildReducedModel`).

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::chain::{Chain, ChainJoint, JointKind};
use super::error::{InertiaProblem, RobotError};
use super::spatial::{axis_angle_sc, ComInertia, Pose};
use super::urdf_xml::{Joint, JointType, Link, Origin, Urdf};

/// Options of the URDF loader ([`Robot::from_urdf_str_with_options`],
/// [`Robot::from_urdf_file_with_options`]); the default is the plain URDF, nothing locked.
///
/// [`Robot::from_urdf_str_with_options`]: super::Robot::from_urdf_str_with_options
/// [`Robot::from_urdf_file_with_options`]: super::Robot::from_urdf_file_with_options
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UrdfOptions {
    /// Joints locked at a fixed position, by URDF joint name: the angle in rad for a
    /// `revolute` or `continuous` joint, the displacement along its axis in m for a
    /// `prismatic` one (the URDF joint coordinate `q`). A locked joint becomes a fixed
    /// joint whose transform is its `<origin>` followed by its motion at that position;
    /// the links beyond it are merged into its parent's rigid body (masses, centres of
    /// mass and rotational inertias composed with the parallel-axis theorem), as
    /// Pinocchio's `buildReducedModel` does. Use it for the moving branches of a tree
    /// (gripper fingers) and to freeze a joint of the chain itself (the robot then has
    /// one joint less). The position must be finite and within the joint's limits.
    /// Mimic relations are not applied to locked values: give each locked joint its
    /// own position.
    pub locked_joints: BTreeMap<String, f64>,
}

impl UrdfOptions {
    /// No joint locked (the same as [`UrdfOptions::default`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// These options with the joint `joint` locked at `position` (rad or m, see
    /// [`UrdfOptions::locked_joints`]); a second call for the same joint replaces
    /// the position.
    #[must_use]
    pub fn lock(mut self, joint: impl Into<String>, position: f64) -> Self {
        self.locked_joints.insert(joint.into(), position);
        self
    }
}

/// Relative tolerance of the inertia checks ([`link_inertia`]): a principal moment may be
/// negative, and the triangle inequality `I1 + I2 ≥ I3` may fail, by at most this times
/// the sum of the principal moments (rounding of printed values, e.g. a thin rod with
/// `I1 ≈ 0`, `I2 = I3`).
pub(crate) const INERTIA_TOLERANCE: f64 = 1e-6;

fn invalid(message: String) -> RobotError {
    RobotError::InvalidModel { message }
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn origin_pose(o: &Origin, what: &str) -> Result<Pose, RobotError> {
    if !finite3(&o.xyz) || !finite3(&o.rpy) {
        return Err(invalid(format!(
            "{what} has a non-finite <origin> (xyz {:?}, rpy {:?}); use finite numbers",
            o.xyz, o.rpy
        )));
    }
    Ok(Pose::from_xyz_rpy(o.xyz, o.rpy))
}

/// Inertia of a link in the link frame. The rotational inertia must be physically
/// consistent: positive semi-definite, and its principal moments must satisfy the
/// triangle inequality `I1 + I2 ≥ I3` for every permutation (MuJoCo's check), both up to
/// [`INERTIA_TOLERANCE`] relative to the sum of the moments.
fn link_inertia(link: &Link) -> Result<ComInertia, RobotError> {
    let inr = &link.inertial;
    let m = inr.mass;
    let t = &inr.inertia;
    let vals = [m, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if vals.iter().any(|x| !x.is_finite()) {
        return Err(invalid(format!(
            "link '{}' has a non-finite mass or inertia; use finite numbers",
            link.name
        )));
    }
    if m < 0.0 {
        return Err(invalid(format!(
            "link '{}' has a negative mass ({m} kg); masses must be >= 0",
            link.name
        )));
    }
    let frame = origin_pose(
        &inr.origin,
        &format!("the <inertial> of link '{}'", link.name),
    )?;
    #[rustfmt::skip]
    let i_frame = Matrix3::new(
        t.ixx, t.ixy, t.ixz,
        t.ixy, t.iyy, t.iyz,
        t.ixz, t.iyz, t.izz,
    );
    check_inertia(&link.name, &i_frame)?;
    let ic = frame.r * i_frame * frame.r.transpose();
    Ok(ComInertia::new(m, frame.p, ic))
}

/// The physical-consistency checks of [`link_inertia`] on the symmetric matrix `i`.
fn check_inertia(link: &str, i: &Matrix3<f64>) -> Result<(), RobotError> {
    if i.iter().all(|x| *x == 0.0) {
        return Ok(());
    }
    let mut p: [f64; 3] = SymmetricEigen::new(*i).eigenvalues.into();
    p.sort_by(f64::total_cmp);
    let tol = INERTIA_TOLERANCE * p.iter().map(|x| x.abs()).sum::<f64>();
    let problem = if p[0] < -tol {
        Some(InertiaProblem::NotPositive)
    } else if p[0] + p[1] < p[2] - tol {
        Some(InertiaProblem::Triangle)
    } else {
        None
    };
    match problem {
        None => Ok(()),
        Some(problem) => Err(RobotError::InvalidInertia {
            link: link.to_string(),
            inertia: [
                i[(0, 0)],
                i[(0, 1)],
                i[(0, 2)],
                i[(1, 1)],
                i[(1, 2)],
                i[(2, 2)],
            ],
            principal_moments: p,
            problem,
        }),
    }
}

fn is_moving(t: &JointType) -> bool {
    !matches!(t, JointType::Fixed)
}

/// Position limits `(lower, upper)` of a revolute, continuous or prismatic joint, rad or
/// m; ±∞ when absent.
fn joint_limits(jt: &Joint) -> (f64, f64) {
    match jt.joint_type {
        JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        // An absent <limit> reads as 0/0 (urdf_xml); a zero range is "no limits".
        _ if jt.limit.lower == 0.0 && jt.limit.upper == 0.0 => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (jt.limit.lower, jt.limit.upper),
    }
}

/// The unit axis of a joint (its `<axis xyz>` normalized).
fn unit_axis(jt: &Joint) -> Result<Vector3<f64>, RobotError> {
    let a = Vector3::from(jt.axis);
    let norm = a.norm();
    if !(norm.is_finite() && norm > 1e-12) {
        return Err(invalid(format!(
            "joint '{}' has the axis {:?}, which has no direction; give a non-zero <axis xyz>",
            jt.name, jt.axis
        )));
    }
    Ok(a / norm)
}

/// A position to suggest for locking `jt`: the middle of its limits, or 0 clamped into
/// them when a bound is infinite.
fn suggested_lock(jt: &Joint) -> f64 {
    let (lo, hi) = joint_limits(jt);
    if lo.is_finite() && hi.is_finite() {
        0.5 * (lo + hi)
    } else {
        0.0_f64.clamp(lo.min(hi), hi.max(lo))
    }
}

/// The transform of the locked joint `jt` at `value`: its origin, then its motion.
fn locked_transform(jt: &Joint, value: f64) -> Result<Pose, RobotError> {
    let origin = origin_pose(&jt.origin, &format!("joint '{}'", jt.name))?;
    let a = unit_axis(jt)?;
    let motion = if jt.joint_type == JointType::Prismatic {
        Pose {
            r: Matrix3::identity(),
            p: a * value,
        }
    } else {
        let (s, c) = value.sin_cos();
        Pose {
            r: axis_angle_sc(&a, s, c),
            p: Vector3::zeros(),
        }
    };
    Ok(origin.compose(&motion))
}

/// Extract the chain from the root link to `camera`, which must have `dof` moving
/// joints once the joints of `options` are locked.
pub(crate) fn build_chain(
    robot: &Urdf,
    camera: &str,
    dof: usize,
    options: &UrdfOptions,
) -> Result<Chain, RobotError> {
    let links = &robot.links;
    let joints = &robot.joints;

    let mut link_idx: HashMap<&str, usize> = HashMap::new();
    for (i, l) in links.iter().enumerate() {
        if link_idx.insert(l.name.as_str(), i).is_some() {
            return Err(invalid(format!(
                "link name '{}' is defined twice; link names must be unique",
                l.name
            )));
        }
    }
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    for (j, jt) in joints.iter().enumerate() {
        if joint_names.insert(jt.name.as_str(), j).is_some() {
            return Err(invalid(format!(
                "joint name '{}' is defined twice; joint names must be unique",
                jt.name
            )));
        }
    }

    // Locked joints: each must exist, move along one coordinate, and be locked at a
    // finite position within its limits. `locked[j]` is its fixed transform.
    let mut locked: Vec<Option<Pose>> = vec![None; joints.len()];
    for (name, &value) in &options.locked_joints {
        let j = *joint_names
            .get(name.as_str())
            .ok_or_else(|| RobotError::LockedJointNotFound {
                joint: name.clone(),
                available: joints
                    .iter()
                    .filter(|jt| is_moving(&jt.joint_type))
                    .map(|jt| jt.name.clone())
                    .collect(),
            })?;
        let jt = &joints[j];
        match jt.joint_type {
            JointType::Revolute | JointType::Continuous | JointType::Prismatic => {}
            ref t => {
                return Err(RobotError::LockedJointNotLockable {
                    joint: name.clone(),
                    joint_type: t.name().to_string(),
                })
            }
        }
        let limits = joint_limits(jt);
        if !(value.is_finite() && limits.0 <= value && value <= limits.1) {
            return Err(RobotError::LockedJointValue {
                joint: name.clone(),
                value,
                limits,
                prismatic: jt.joint_type == JointType::Prismatic,
            });
        }
        locked[j] = Some(locked_transform(jt, value)?);
    }
    // Moving joints of the reduced model, and the transform of a fixed or locked joint.
    let moves = |j: usize| is_moving(&joints[j].joint_type) && locked[j].is_none();
    let fixed_transform = |j: usize| -> Result<Pose, RobotError> {
        match locked[j] {
            Some(p) => Ok(p),
            None => origin_pose(&joints[j].origin, &format!("joint '{}'", joints[j].name)),
        }
    };

    // Tree structure: parent joint of each link, child joints of each link.
    let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    let mut joint_parent = Vec::with_capacity(joints.len());
    let mut joint_child = Vec::with_capacity(joints.len());
    for (j, jt) in joints.iter().enumerate() {
        let find = |name: &str, role: &str| {
            link_idx.get(name).copied().ok_or_else(|| {
                invalid(format!(
                    "joint '{}' names {role} link '{name}', which is not defined; add the <link> or \
                     fix the name",
                    jt.name
                ))
            })
        };
        let p = find(&jt.parent, "parent")?;
        let c = find(&jt.child, "child")?;
        if let Some(other) = parent_joint[c] {
            return Err(invalid(format!(
                "link '{}' is the child of two joints ('{}' and '{}'); a URDF must be a tree",
                links[c].name, joints[other].name, jt.name
            )));
        }
        parent_joint[c] = Some(j);
        children[p].push(j);
        joint_parent.push(p);
        joint_child.push(c);
    }

    let cam = *link_idx
        .get(camera)
        .ok_or_else(|| RobotError::CameraFrameNotFound {
            frame: camera.to_string(),
            available: links.iter().map(|l| l.name.clone()).collect(),
        })?;

    let roots: Vec<&str> = (0..links.len())
        .filter(|&l| parent_joint[l].is_none())
        .map(|l| links[l].name.as_str())
        .collect();
    if roots.len() != 1 {
        return Err(invalid(if roots.is_empty() {
            "no root link (every link is the child of a joint: the joints form a cycle)".to_string()
        } else {
            format!(
                "{} root links [{}] (links that are no joint's child); connect them into one tree",
                roots.len(),
                roots.join(", ")
            )
        }));
    }
    let root = link_idx[roots[0]];

    // Path of joints from the root down to the camera link.
    let mut path = Vec::new();
    let mut l = cam;
    while let Some(j) = parent_joint[l] {
        path.push(j);
        if path.len() > joints.len() {
            return Err(invalid(format!(
                "the joints above link '{camera}' form a cycle; a URDF must be a tree"
            )));
        }
        l = joint_parent[j];
    }
    if l != root {
        return Err(invalid(format!(
            "link '{camera}' is not connected to the root link '{}'",
            links[root].name
        )));
    }
    path.reverse();

    for &j in path.iter().filter(|&&j| moves(j)) {
        let jt = &joints[j];
        match jt.joint_type {
            JointType::Revolute | JointType::Continuous | JointType::Prismatic => {
                if jt.mimic.is_some() {
                    return Err(RobotError::UnsupportedJoint {
                        joint: jt.name.clone(),
                        joint_type: "mimic".to_string(),
                    });
                }
            }
            ref t => {
                return Err(RobotError::UnsupportedJoint {
                    joint: jt.name.clone(),
                    joint_type: t.name().to_string(),
                })
            }
        }
    }

    let moving: Vec<usize> = path.iter().copied().filter(|&j| moves(j)).collect();
    if moving.len() != dof {
        return Err(RobotError::DofMismatch {
            expected: dof,
            found: moving.len(),
            joints: moving.iter().map(|&j| joints[j].name.clone()).collect(),
            camera_frame: camera.to_string(),
        });
    }

    let inertias: Vec<ComInertia> = links.iter().map(link_inertia).collect::<Result<_, _>>()?;
    let subtree_has_mass = |start: usize| -> bool {
        let mut stack = vec![start];
        while let Some(l) = stack.pop() {
            if inertias[l].is_nonzero() {
                return true;
            }
            stack.extend(children[l].iter().map(|&j| joint_child[j]));
        }
        false
    };

    // Rigid bodies: body 0 is the ground (root and everything fixed to it), body b ≥ 1
    // the child link of moving joint b−1 and everything fixed or locked to it.
    let mut chain_joints = Vec::with_capacity(dof);
    let mut bodies = Vec::with_capacity(dof);
    let mut tip = None;
    for b in 0..=dof {
        let start = if b == 0 {
            root
        } else {
            joint_child[moving[b - 1]]
        };
        let next = moving.get(b).copied();
        let ground = b == 0;
        let mut inertia = ComInertia::zero();
        let mut placement = None;
        let mut stack = vec![(start, Pose::identity())];
        while let Some((l, pose)) = stack.pop() {
            if !ground {
                inertia = inertia.merge(&inertias[l].transformed(&pose));
            }
            if l == cam {
                tip = Some(pose);
            }
            for &j in &children[l] {
                let jt = &joints[j];
                if Some(j) == next {
                    let origin = origin_pose(&jt.origin, &format!("joint '{}'", jt.name))?;
                    placement = Some(pose.compose(&origin));
                } else if !moves(j) {
                    stack.push((joint_child[j], pose.compose(&fixed_transform(j)?)));
                } else if !ground && subtree_has_mass(joint_child[j]) {
                    // A moving branch off a moving body couples into the chain's dynamics.
                    return Err(RobotError::BranchingTree {
                        link: links[l].name.clone(),
                        joint: jt.name.clone(),
                        chain_joint: next.map(|n| joints[n].name.clone()),
                        suggested_position: match jt.joint_type {
                            JointType::Revolute | JointType::Continuous | JointType::Prismatic => {
                                Some(suggested_lock(jt))
                            }
                            _ => None,
                        },
                    });
                }
                // Otherwise: a branch off the fixed ground, or a massless one, has no
                // effect on the chain's kinematics or dynamics and is ignored.
            }
        }
        if b > 0 {
            bodies.push(inertia);
        }
        if let Some(n) = next {
            let jt = &joints[n];
            let placement = placement.ok_or_else(|| {
                invalid(format!(
                    "internal: joint '{}' not reached from its body",
                    jt.name
                ))
            })?;
            chain_joints.push(ChainJoint {
                name: jt.name.clone(),
                kind: if jt.joint_type == JointType::Prismatic {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                placement,
                axis: unit_axis(jt)?,
                limits: joint_limits(jt),
            });
        }
    }
    let tip =
        tip.ok_or_else(|| invalid(format!("internal: camera link '{camera}' not reached")))?;
    Ok(Chain {
        root: links[root].name.clone(),
        joints: chain_joints,
        bodies,
        tip,
    })
}
