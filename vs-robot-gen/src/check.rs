//! `vs robot-gen --check`: the traced functions ([`evaluate`](crate::evaluate))
//! against the runtime's generic algorithm (`vs_runtime::robot::Robot`) at
//! pseudo-random states.

use std::path::{Path, PathBuf};

use nalgebra::SVector;
use vs_runtime::robot::{relative_error, Robot, UrdfOptions};

use crate::chain::{spec_of, with_robot, OnRobot, DEFAULT_GRAVITY};
use crate::{evaluate, Error};

/// Largest accepted difference of [`check()`], relative to each quantity's largest
/// entry.
pub const CHECK_TOLERANCE: f64 = 1e-9;

/// Number of pseudo-random states [`check()`] compares at.
const STATES: usize = 20;

/// A seeded generator of numbers uniform in `[-1, 1)`: the one place that uses the
/// runtime's seeded RNG (`NoiseRng`), so the check's states are reproducible.
fn symmetric_uniform() -> impl FnMut() -> f64 {
    let mut rng = vs_runtime::camera::NoiseRng::new(0x2545_f491_4f6c_dd1d);
    move || 2.0 * rng.uniform() - 1.0
}

/// The outcome of [`check()`].
#[derive(Clone, Debug, PartialEq)]
pub struct CheckReport {
    /// The URDF file checked.
    pub urdf: PathBuf,
    /// Per generated function, in [`FUNCTIONS`](crate::FUNCTIONS) order, the worst
    /// difference between the traced function and the generic algorithm over the
    /// states, relative to the quantity's largest entry (`relative_error`).
    pub worst: Vec<(&'static str, f64)>,
}

impl CheckReport {
    /// The functions whose worst difference exceeds [`CHECK_TOLERANCE`] (or is NaN).
    pub fn failures(&self) -> Vec<(&'static str, f64)> {
        self.worst
            .iter()
            .filter(|(_, e)| e.is_nan() || *e > CHECK_TOLERANCE)
            .copied()
            .collect()
    }

    /// `Ok` when every function is within [`CHECK_TOLERANCE`].
    ///
    /// # Errors
    /// [`Error::Mismatch`] naming the functions above it.
    pub fn require(&self) -> Result<(), Error> {
        let failures = self.failures();
        if failures.is_empty() {
            Ok(())
        } else {
            Err(Error::Mismatch {
                urdf: self.urdf.clone(),
                failures,
            })
        }
    }
}

/// Evaluates the traced functions of the chain of `urdf` to the link `camera_frame`
/// (gravity in m/s², base frame; `None` is [`DEFAULT_GRAVITY`]) at 20 pseudo-random
/// states (`q` in ±3 rad, `q̇` in ±2 rad/s, `τ` in ±10 N·m, armature in (0, 1] kg·m²,
/// a fixed seed) and compares them with the runtime's generic algorithm. The report
/// holds the worst relative difference per function; [`CheckReport::require`] turns
/// one above [`CHECK_TOLERANCE`] into an error.
///
/// # Errors
/// The URDF errors ([`Error::Robot`], [`Error::Dof`]), generator errors
/// ([`Error::Spec`]), [`Error::NoReference`].
pub fn check(
    urdf: &Path,
    camera_frame: &str,
    gravity: Option<[f64; 3]>,
) -> Result<CheckReport, Error> {
    check_with_options(urdf, camera_frame, gravity, &UrdfOptions::default())
}

/// As [`check()`], on the reduced model with the joints of `options` locked
/// (`vs_runtime::robot::UrdfOptions::locked_joints`).
///
/// # Errors
/// As [`check()`] (the lock errors are [`Error::Robot`]).
pub fn check_with_options(
    urdf: &Path,
    camera_frame: &str,
    gravity: Option<[f64; 3]>,
    options: &UrdfOptions,
) -> Result<CheckReport, Error> {
    struct Check<'a>(&'a Path);
    impl OnRobot for Check<'_> {
        type Output = Vec<(&'static str, f64)>;
        fn on<const N: usize>(self, r: Robot<N>) -> Result<Self::Output, Error> {
            compare(self.0, r)
        }
    }
    let g = gravity.unwrap_or(DEFAULT_GRAVITY);
    let worst = with_robot(urdf, camera_frame, g, options, Check(urdf))?;
    Ok(CheckReport {
        urdf: urdf.to_path_buf(),
        worst,
    })
}

fn compare<const N: usize>(
    urdf: &Path,
    mut r: Robot<N>,
) -> Result<Vec<(&'static str, f64)>, Error> {
    let spec = spec_of(&r.chain_data());
    let mut rnd = symmetric_uniform();
    let mut worst: Vec<(&'static str, f64)> = Vec::new();
    for _ in 0..STATES {
        let q = SVector::<f64, N>::from_fn(|_, _| 3.0 * rnd());
        let qd = SVector::<f64, N>::from_fn(|_, _| 2.0 * rnd());
        let tau = SVector::<f64, N>::from_fn(|_, _| 10.0 * rnd());
        // a test armature, so that its handling is checked with the rest
        let armature: [f64; N] = std::array::from_fn(|_| 0.5 * (1.0 + rnd()));
        r.set_armature(armature)?;
        let got = evaluate(
            &spec,
            q.as_slice(),
            qd.as_slice(),
            tau.as_slice(),
            &armature,
        )
        .map_err(|error| Error::Spec {
            urdf: urdf.to_path_buf(),
            error,
        })?;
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
        let want = |name: &'static str| -> Result<Vec<f64>, Error> {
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
                other => return Err(Error::NoReference(other)),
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
    Ok(worst)
}
