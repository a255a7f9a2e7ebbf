//! `vs robot-gen URDF --camera FRAME --name NAME`: prints the robot-specific dynamics
//! module of a URDF chain (`vs_derive::robot`), generated from the chain the runtime
//! extracts (`vs_runtime::robot::Robot::chain_data`: fixed joints and masses merged),
//! with the robot's default gravity `(0, 0, −9.81)` m/s² (or `--gravity X,Y,Z`) built
//! in. The reference robots' modules are `generated/src/robots/*.rs`:
//!
//! ```sh
//! cargo run -p vs-cli -- robot-gen reference/robots/arm3.urdf --camera camera --name arm3 --out generated/src/robots/arm3.rs
//! cargo run -p vs-cli -- robot-gen reference/robots/ur5.urdf --camera camera --name ur5 --out generated/src/robots/ur5.rs
//! ```
//!
//! (`--out` rather than `>`: the `vs` binary includes these modules, and a shell
//! redirection would empty the file before cargo rebuilds it.) `--ops` prints the
//! operation counts of the generated functions (to stderr).

use std::path::Path;

use nalgebra::Vector3;
use vs_derive::robot::{BodySpec, ChainSpec, JointKind, JointSpec, Transform};
use vs_runtime::robot::{ChainData, Robot, RobotError};

/// The generator's input from the runtime's chain export.
pub fn spec_of(d: &ChainData) -> ChainSpec {
    ChainSpec {
        robot: d.robot.clone(),
        base_frame: d.base_frame.clone(),
        camera_frame: d.camera_frame.clone(),
        joints: d
            .joints
            .iter()
            .map(|j| JointSpec {
                name: j.name.clone(),
                kind: if j.revolute {
                    JointKind::Revolute
                } else {
                    JointKind::Prismatic
                },
                placement: Transform {
                    rotation: j.rotation,
                    translation: j.translation,
                },
                axis: j.axis,
            })
            .collect(),
        bodies: d
            .bodies
            .iter()
            .map(|b| BodySpec {
                mass: b.mass,
                com: b.com,
                inertia: b.inertia,
            })
            .collect(),
        tip: Transform {
            rotation: d.tip.0,
            translation: d.tip.1,
        },
        gravity: d.gravity,
    }
}

/// Largest DOF `vs robot-gen` is instantiated for.
pub const MAX_DOF: usize = 12;

fn chain<const N: usize>(
    urdf: &Path,
    camera: &str,
    gravity: [f64; 3],
) -> Result<ChainData, String> {
    let mut r = Robot::<N>::from_urdf_file(urdf, camera).map_err(|e| e.to_string())?;
    r.set_gravity(Vector3::from(gravity));
    Ok(r.chain_data())
}

/// The chain of `urdf` to the link `camera`, any DOF up to [`MAX_DOF`].
///
/// # Errors
/// The URDF errors of `Robot::from_urdf_file`, or a DOF above [`MAX_DOF`].
pub fn chain_data(urdf: &Path, camera: &str, gravity: [f64; 3]) -> Result<ChainData, String> {
    let dof = match Robot::<0>::from_urdf_file(urdf, camera) {
        Ok(_) => 0,
        Err(e) => match e.cause() {
            RobotError::DofMismatch { found, .. } => *found,
            _ => return Err(e.to_string()),
        },
    };
    macro_rules! go {
        ($($n:literal)*) => {
            match dof {
                $($n => chain::<$n>(urdf, camera, gravity),)*
                n => Err(format!(
                    "{}: the chain to '{camera}' has {n} joints; vs robot-gen handles 1 to {MAX_DOF}",
                    urdf.display()
                )),
            }
        };
    }
    go!(1 2 3 4 5 6 7 8 9 10 11 12)
}

/// Runs `vs robot-gen`: the module text (printed by the caller) and the op counts.
///
/// # Errors
/// URDF errors, a bad module name, generator errors.
pub fn run(
    urdf: &Path,
    camera: &str,
    name: &str,
    gravity: Option<[f64; 3]>,
) -> Result<vs_derive::robot::Generated, String> {
    let ident_ok = !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !name.starts_with(|c: char| c.is_ascii_digit());
    if !ident_ok {
        return Err(format!(
            "--name: `{name}` is not a module name; use letters, digits and _ (not first)"
        ));
    }
    let g = gravity.unwrap_or([0.0, 0.0, -9.81]);
    let data = chain_data(urdf, camera, g)?;
    let mut command = format!(
        "vs robot-gen {} --camera {camera} --name {name}",
        urdf.display()
    );
    if let Some([x, y, z]) = gravity {
        command.push_str(&format!(" --gravity {x:?},{y:?},{z:?}"));
    }
    vs_derive::robot::generate(&spec_of(&data), name, Some("::vs_runtime"), &command)
        .map_err(|e| format!("{}: {e}", urdf.display()))
}

/// Parses `X,Y,Z` (m/s²).
pub fn parse_gravity(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--gravity: `{s}`: {e}; give three numbers X,Y,Z (m/s²)"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|a| a.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "--gravity: `{s}`: give three finite numbers X,Y,Z (m/s²)"
        )),
    }
}
