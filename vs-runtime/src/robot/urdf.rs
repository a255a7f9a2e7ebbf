//! URDF → serial-chain model (construction time only; allocates freely).

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};
use urdf_rs::JointType;

use super::chain::{Chain, ChainJoint, JointKind};
use super::error::RobotError;
use super::spatial::{ComInertia, Pose};

fn invalid(message: String) -> RobotError {
    RobotError::InvalidModel { message }
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn origin_pose(o: &urdf_rs::Pose, what: &str) -> Result<Pose, RobotError> {
    if !finite3(&o.xyz.0) || !finite3(&o.rpy.0) {
        return Err(invalid(format!(
            "{what} has a non-finite <origin> (xyz {:?}, rpy {:?}); use finite numbers",
            o.xyz.0, o.rpy.0
        )));
    }
    Ok(Pose::from_xyz_rpy(o.xyz.0, o.rpy.0))
}

/// Inertia of a link in the link frame.
fn link_inertia(link: &urdf_rs::Link) -> Result<ComInertia, RobotError> {
    let inr = &link.inertial;
    let m = inr.mass.value;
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
    let ic = frame.r * i_frame * frame.r.transpose();
    Ok(ComInertia::new(m, frame.p, ic))
}

fn is_moving(t: &JointType) -> bool {
    !matches!(t, JointType::Fixed)
}

fn type_name(t: &JointType) -> &'static str {
    match t {
        JointType::Revolute => "revolute",
        JointType::Continuous => "continuous",
        JointType::Prismatic => "prismatic",
        JointType::Fixed => "fixed",
        JointType::Floating => "floating",
        JointType::Planar => "planar",
        JointType::Spherical => "spherical",
    }
}

/// Extract the chain from the root link to `camera`, which must have `dof` moving joints.
pub(crate) fn build_chain(
    robot: &urdf_rs::Robot,
    camera: &str,
    dof: usize,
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
        let p = find(&jt.parent.link, "parent")?;
        let c = find(&jt.child.link, "child")?;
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

    for &j in &path {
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
            JointType::Fixed => {}
            ref t => {
                return Err(RobotError::UnsupportedJoint {
                    joint: jt.name.clone(),
                    joint_type: type_name(t).to_string(),
                })
            }
        }
    }

    let moving: Vec<usize> = path
        .iter()
        .copied()
        .filter(|&j| is_moving(&joints[j].joint_type))
        .collect();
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
    // the child link of moving joint b−1 and everything fixed to it.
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
                let what = format!("joint '{}'", jt.name);
                if Some(j) == next {
                    placement = Some(pose.compose(&origin_pose(&jt.origin, &what)?));
                } else if !is_moving(&jt.joint_type) {
                    stack.push((
                        joint_child[j],
                        pose.compose(&origin_pose(&jt.origin, &what)?),
                    ));
                } else if !ground && subtree_has_mass(joint_child[j]) {
                    // A moving branch off a moving body couples into the chain's dynamics.
                    return Err(RobotError::BranchingTree {
                        link: links[l].name.clone(),
                        joint: jt.name.clone(),
                        chain_joint: next.map(|n| joints[n].name.clone()),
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
            let a = Vector3::from(jt.axis.xyz.0);
            let norm = a.norm();
            if !(norm.is_finite() && norm > 1e-12) {
                return Err(invalid(format!(
                    "joint '{}' has the axis {:?}, which has no direction; give a non-zero <axis xyz>",
                    jt.name, jt.axis.xyz.0
                )));
            }
            let limits = match jt.joint_type {
                JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                // urdf-rs gives 0/0 for an absent <limit> (URDF < 1.2) and ±∞ for absent
                // bounds (URDF ≥ 1.2); a zero range is read as "no limits".
                _ if jt.limit.lower == 0.0 && jt.limit.upper == 0.0 => {
                    (f64::NEG_INFINITY, f64::INFINITY)
                }
                _ => (jt.limit.lower, jt.limit.upper),
            };
            chain_joints.push(ChainJoint {
                name: jt.name.clone(),
                kind: if jt.joint_type == JointType::Prismatic {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                placement,
                axis: a / norm,
                limits,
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
