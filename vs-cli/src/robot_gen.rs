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
//! operation counts of the generated functions (to stderr); `--check` evaluates the
//! traced functions (`vs_derive::robot::evaluate`) at 20 pseudo-random states against
//! the runtime's generic algorithm and fails if any differs by more than 1e-9
//! (relative to the quantity's largest entry), printing the worst differences.

use std::path::Path;

use nalgebra::{SVector, Vector3};
use vs_derive::robot::{BodySpec, ChainSpec, JointKind, JointSpec, Transform};
use vs_runtime::camera::NoiseRng;
use vs_runtime::robot::{relative_error, ChainData, Robot, RobotError};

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

/// Tolerance of `--check` (relative to each quantity's largest entry).
pub const CHECK_TOLERANCE: f64 = 1e-9;

/// Largest DOF `vs robot-gen` is instantiated for.
pub const MAX_DOF: usize = 12;

/// The chain data, and with `check` the worst relative difference per function
/// between the traced functions and the generic algorithm.
type Chain = (ChainData, Option<Vec<(&'static str, f64)>>);

fn chain<const N: usize>(
    urdf: &Path,
    camera: &str,
    gravity: [f64; 3],
    check: bool,
) -> Result<Chain, String> {
    let mut r = Robot::<N>::from_urdf_file(urdf, camera).map_err(|e| e.to_string())?;
    r.set_gravity(Vector3::from(gravity));
    let data = r.chain_data();
    if !check {
        return Ok((data, None));
    }
    let spec = spec_of(&data);
    let mut rng = NoiseRng::new(0x2545_f491_4f6c_dd1d);
    let mut rnd = move || 2.0 * rng.uniform() - 1.0;
    let mut worst: Vec<(&'static str, f64)> = Vec::new();
    for _ in 0..20 {
        let q = SVector::<f64, N>::from_fn(|_, _| 3.0 * rnd());
        let qd = SVector::<f64, N>::from_fn(|_, _| 2.0 * rnd());
        let tau = SVector::<f64, N>::from_fn(|_, _| 10.0 * rnd());
        // a test armature, so that its handling is checked with the rest
        let armature: [f64; N] = std::array::from_fn(|_| 0.5 * (1.0 + rnd()));
        r.set_armature(armature).map_err(|e| e.to_string())?;
        let got = vs_derive::robot::evaluate(
            &spec,
            q.as_slice(),
            qd.as_slice(),
            tau.as_slice(),
            &armature,
        )
        .map_err(|e| e.to_string())?;
        let (t, j, g) = r.kinematics_and_gravity(&q);
        let h = t.to_homogeneous();
        let pose: Vec<f64> = (0..3)
            .flat_map(|i| (0..3).map(move |k| h[(i, k)]))
            .chain((0..3).map(|i| h[(i, 3)]))
            .collect();
        let jac: Vec<f64> = (0..6)
            .flat_map(|i| (0..N).map(move |k| j[(i, k)]))
            .collect();
        let m = r.mass_matrix(&q);
        let want = |name: &str| -> Result<Vec<f64>, String> {
            Ok(match name {
                "forward_dynamics" => r.forward_dynamics(&q, &qd, &tau).as_slice().to_vec(),
                "mass_matrix" => (0..N * N).map(|k| m[(k / N, k % N)]).collect(),
                "nonlinear_effects" => r.nonlinear_effects(&q, &qd).as_slice().to_vec(),
                "gravity_torque" => g.as_slice().to_vec(),
                "camera_pose" => pose.clone(),
                "camera_pose_jacobian" => [pose.clone(), jac.clone()].concat(),
                "kinematics_and_gravity" => {
                    [pose.clone(), jac.clone(), g.as_slice().to_vec()].concat()
                }
                "kinetic_energy" => vec![r.kinetic_energy(&q, &qd)],
                other => {
                    return Err(format!(
                        "--check has no reference for the generated function `{other}`; add it \
                         to vs-cli/src/robot_gen.rs"
                    ))
                }
            })
        };
        for (name, v) in got {
            let e = relative_error(&v, &want(name)?);
            match worst.iter_mut().find(|(n, _)| *n == name) {
                Some(slot) => slot.1 = slot.1.max(e),
                None => worst.push((name, e)),
            }
        }
    }
    Ok((data, Some(worst)))
}

/// The chain of `urdf` to the link `camera`, any DOF up to [`MAX_DOF`].
///
/// # Errors
/// The URDF errors of `Robot::from_urdf_file`, or a DOF above [`MAX_DOF`].
pub fn chain_data(
    urdf: &Path,
    camera: &str,
    gravity: [f64; 3],
    check: bool,
) -> Result<Chain, String> {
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
                $($n => chain::<$n>(urdf, camera, gravity, check),)*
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
    check: bool,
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
    let (data, checked) = chain_data(urdf, camera, g, check)?;
    if let Some(worst) = checked {
        for (n, e) in &worst {
            eprintln!("check: {n:24} worst relative difference {e:.1e}");
        }
        let bad: Vec<String> = worst
            .iter()
            .filter(|(_, e)| *e > CHECK_TOLERANCE)
            .map(|(n, e)| format!("{n} {e:.1e}"))
            .collect();
        if !bad.is_empty() {
            return Err(format!(
                "{}: the traced functions differ from the generic algorithm ({}); this is a \
                 generator bug, please report it with the URDF",
                urdf.display(),
                bad.join(", ")
            ));
        }
    }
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
