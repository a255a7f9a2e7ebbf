//! From a URDF file to the generator's input and to the module text: the glue
//! between the runtime's URDF extraction (`vs_runtime::robot::Robot::chain_data`)
//! and [`generate`](crate::generate).

use std::path::Path;

use nalgebra::Vector3;
use vs_runtime::robot::{ChainData, Robot, RobotError, UrdfOptions};

use crate::{
    generate_with, BodySpec, ChainSpec, EmitOptions, Error, Generated, JointKind, JointSpec,
    Transform,
};

/// Gravity built into a module when none is given: `(0, 0, −9.81)` m/s² in the base
/// frame (the runtime's default).
pub const DEFAULT_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Largest number of moving joints the URDF entry points ([`chain_data`],
/// [`generate_module`], [`check`](crate::check())) are instantiated for.
pub const MAX_DOF: usize = 12;

/// The runtime crate path the generated `MODEL` constant refers to.
const RUNTIME: &str = "::vs_runtime";

/// The generator's input from the runtime's chain export: same frames (base frame =
/// URDF root link), joint order, units (m, kg, kg·m²) and gravity (m/s², base frame).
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

/// Work on a `Robot<N>` whose `N` is only known once the URDF is read.
pub(crate) trait OnRobot {
    /// The result.
    type Output;
    /// Runs on the robot of the URDF (gravity already set).
    fn on<const N: usize>(self, robot: Robot<N>) -> Result<Self::Output, Error>;
}

/// Reads the chain of `urdf` to the link `camera` with the joints of `options` locked,
/// sets `gravity` (m/s², base frame) and runs `f` on the robot, any DOF from 1 to
/// [`MAX_DOF`].
pub(crate) fn with_robot<F: OnRobot>(
    urdf: &Path,
    camera: &str,
    gravity: [f64; 3],
    options: &UrdfOptions,
    f: F,
) -> Result<F::Output, Error> {
    let dof = match Robot::<0>::from_urdf_file_with_options(urdf, camera, options) {
        Ok(_) => 0,
        Err(e) => match e.cause() {
            RobotError::DofMismatch { found, .. } => *found,
            _ => return Err(e.into()),
        },
    };
    fn load<const N: usize>(
        urdf: &Path,
        camera: &str,
        gravity: [f64; 3],
        options: &UrdfOptions,
    ) -> Result<Robot<N>, Error> {
        let mut r = Robot::<N>::from_urdf_file_with_options(urdf, camera, options)?;
        r.set_gravity(Vector3::from(gravity));
        Ok(r)
    }
    macro_rules! go {
        ($($n:literal)*) => {
            match dof {
                $($n => f.on(load::<$n>(urdf, camera, gravity, options)?),)*
                n => Err(Error::Dof {
                    urdf: urdf.to_path_buf(),
                    camera: camera.to_string(),
                    dof: n,
                }),
            }
        };
    }
    go!(1 2 3 4 5 6 7 8 9 10 11 12)
}

/// The chain of `urdf` to the link `camera` as the runtime extracts it (fixed joints
/// and masses merged), with `gravity` (m/s², base frame).
///
/// # Errors
/// The URDF errors of `Robot::from_urdf_file` ([`Error::Robot`]), or a DOF outside
/// `1..=MAX_DOF` ([`Error::Dof`]).
pub fn chain_data(urdf: &Path, camera: &str, gravity: [f64; 3]) -> Result<ChainData, Error> {
    chain_data_with_options(urdf, camera, gravity, &UrdfOptions::default())
}

/// As [`chain_data`], with the joints of `options` locked
/// (`vs_runtime::robot::UrdfOptions::locked_joints`): the chain of the reduced model.
///
/// # Errors
/// As [`chain_data`] (the lock errors are [`Error::Robot`]).
pub fn chain_data_with_options(
    urdf: &Path,
    camera: &str,
    gravity: [f64; 3],
    options: &UrdfOptions,
) -> Result<ChainData, Error> {
    struct Data;
    impl OnRobot for Data {
        type Output = ChainData;
        fn on<const N: usize>(self, robot: Robot<N>) -> Result<ChainData, Error> {
            Ok(robot.chain_data())
        }
    }
    with_robot(urdf, camera, gravity, options, Data)
}

/// Whether `name` can name a module (and its `NAME` constant): letters, digits and
/// `_`, not starting with a digit.
fn name_ok(name: &str) -> bool {
    !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !name.starts_with(|c: char| c.is_ascii_digit())
}

/// The module of the chain of `urdf` to the link `camera_frame`, named `name`, with
/// `gravity` (m/s², base frame; `None` is [`DEFAULT_GRAVITY`]) built in, and a `MODEL`
/// constant of `::vs_runtime`: what `vs robot-gen URDF --camera FRAME --name NAME
/// [--gravity X,Y,Z]` prints. The header records that command, with `urdf` as given.
///
/// # Errors
/// [`Error::Name`], the URDF errors ([`Error::Robot`], [`Error::Dof`]) and generator
/// errors ([`Error::Spec`]).
pub fn generate_module(
    urdf: &Path,
    camera_frame: &str,
    name: &str,
    gravity: Option<[f64; 3]>,
) -> Result<Generated, Error> {
    generate_module_with_options(urdf, camera_frame, name, gravity, &UrdfOptions::default())
}

/// As [`generate_module`], generated from the reduced model with the joints of
/// `options` locked (`vs_runtime::robot::UrdfOptions::locked_joints`; e.g. the Panda's
/// gripper fingers): the module's chain is the chain after locking, and its header
/// records each lock as `--lock JOINT=POSITION`. A `Robot` built with the same options
/// accepts the module's `MODEL`.
///
/// # Errors
/// As [`generate_module`] (the lock errors are [`Error::Robot`]).
pub fn generate_module_with_options(
    urdf: &Path,
    camera_frame: &str,
    name: &str,
    gravity: Option<[f64; 3]>,
    options: &UrdfOptions,
) -> Result<Generated, Error> {
    generate_module_with(
        urdf,
        camera_frame,
        name,
        gravity,
        options,
        &EmitOptions::default(),
    )
}

/// As [`generate_module_with_options`], written with `emit` ([`EmitOptions`]: without
/// `unsafe` for `vs robot-gen --no-unsafe`, recorded in the header's command).
///
/// # Errors
/// As [`generate_module`].
pub fn generate_module_with(
    urdf: &Path,
    camera_frame: &str,
    name: &str,
    gravity: Option<[f64; 3]>,
    options: &UrdfOptions,
    emit: &EmitOptions,
) -> Result<Generated, Error> {
    generate_recorded(urdf, urdf, camera_frame, name, gravity, options, emit)
}

/// [`generate_module_with_options`] reading `urdf` but recording `shown` in the
/// header's command (a path relative to the repository root for the checked-in
/// modules).
pub(crate) fn generate_recorded(
    urdf: &Path,
    shown: &Path,
    camera: &str,
    name: &str,
    gravity: Option<[f64; 3]>,
    options: &UrdfOptions,
    emit: &EmitOptions,
) -> Result<Generated, Error> {
    if !name_ok(name) {
        return Err(Error::Name(name.to_string()));
    }
    let data = chain_data_with_options(urdf, camera, gravity.unwrap_or(DEFAULT_GRAVITY), options)?;
    let mut command = format!(
        "vs robot-gen {} --camera {camera} --name {name}",
        shown.display()
    );
    if let Some([x, y, z]) = gravity {
        command.push_str(&format!(" --gravity {x:?},{y:?},{z:?}"));
    }
    for (joint, position) in &options.locked_joints {
        command.push_str(&format!(" --lock {joint}={position:?}"));
    }
    if !emit.runtime_dispatch {
        command.push_str(" --no-unsafe");
    }
    generate_with(&spec_of(&data), name, Some(RUNTIME), &command, emit).map_err(|error| {
        Error::Spec {
            urdf: urdf.to_path_buf(),
            error,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::name_ok;

    #[test]
    fn module_names() {
        assert!(name_ok("arm3") && name_ok("_x") && name_ok("Ur_5"));
        assert!(!name_ok("") && !name_ok("3x") && !name_ok("a-b") && !name_ok("a b"));
    }
}
