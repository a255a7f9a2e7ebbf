//! Timing of the robot-model hot functions on the three reference models (arm3, N = 3;
//! UR5, N = 6; Panda, N = 7, fingers locked at 0.02 m), with divan like the workspace's
//! other benches (the generated robot-specific code is timed in `tests/benches/tick.rs`,
//! `robot::*`):
//!
//! `cargo bench -p vs-runtime --bench robot` (add `-- arm3` or `-- forward` to filter).
//!
//! Each call gets its configuration through `black_box`; the configurations cycle
//! through 16 fixed, non-special states so that the branch predictor and the
//! trigonometric functions see varying inputs, as in a simulation. On a shared machine
//! read the median (and repeat the run).

use divan::{black_box, Bencher};
use nalgebra::SVector;
use vs_runtime::robot::{Robot, UrdfOptions};

fn main() {
    divan::main();
}

const UR5: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/ur5.urdf");
const ARM3: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/arm3.urdf");
const PANDA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../reference/robots/panda.urdf"
);

/// The loader's options: the Panda's fingers locked as in its reference data.
fn options(urdf: &str) -> UrdfOptions {
    if urdf == PANDA {
        UrdfOptions::new()
            .lock("panda_finger_joint1", 0.02)
            .lock("panda_finger_joint2", 0.02)
    } else {
        UrdfOptions::new()
    }
}

/// Number of states cycled through.
const STATES: usize = 16;

/// Robot, configurations, velocities and a torque per state.
struct Input<const N: usize> {
    robot: Robot<N>,
    q: [SVector<f64, N>; STATES],
    qd: [SVector<f64, N>; STATES],
    tau: [SVector<f64, N>; STATES],
}

fn input<const N: usize>(urdf: &str) -> Input<N> {
    let robot = Robot::<N>::from_urdf_file_with_options(urdf, "camera", &options(urdf))
        .expect("reference URDF loads");
    let q: [SVector<f64, N>; STATES] = std::array::from_fn(|s| {
        SVector::from_fn(|i, _| 0.3 * i as f64 - 0.7 + 0.37 * s as f64 - 0.05 * (s * i) as f64)
    });
    let qd: [SVector<f64, N>; STATES] =
        std::array::from_fn(|s| SVector::from_fn(|i, _| 0.2 - 0.1 * i as f64 + 0.03 * s as f64));
    let tau = std::array::from_fn(|s| {
        let qdd = SVector::from_fn(|i, _| 0.5 - 0.05 * i as f64 - 0.02 * s as f64);
        robot.inverse_dynamics(&q[s], &qd[s], &qdd)
    });
    Input { robot, q, qd, tau }
}

/// Runs `f(robot, q, qd, tau)` on the states in turn.
fn run<const N: usize, R>(
    b: Bencher,
    urdf: &str,
    f: impl Fn(&Robot<N>, &SVector<f64, N>, &SVector<f64, N>, &SVector<f64, N>) -> R + Sync,
) {
    let inp = input::<N>(urdf);
    let mut k = 0usize;
    b.bench_local(|| {
        k = (k + 1) % STATES;
        let s = black_box(k);
        f(
            &inp.robot,
            black_box(&inp.q[s]),
            black_box(&inp.qd[s]),
            black_box(&inp.tau[s]),
        )
    });
}

macro_rules! robot_benches {
    ($m:ident, $n:literal, $urdf:expr) => {
        mod $m {
            use super::*;

            #[divan::bench]
            fn camera_pose(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, _, _| r.camera_pose(q));
            }
            #[divan::bench]
            fn camera_pose_jacobian(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, _, _| r.camera_pose_jacobian(q));
            }
            #[divan::bench]
            fn gravity_torque(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, _, _| r.gravity_torque(q));
            }
            /// `camera_pose_jacobian` and `gravity_torque` as two calls.
            #[divan::bench]
            fn pose_jacobian_then_gravity(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, _, _| {
                    (r.camera_pose_jacobian(q), r.gravity_torque(q))
                });
            }
            #[divan::bench]
            fn kinematics_and_gravity(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, _, _| r.kinematics_and_gravity(q));
            }
            #[divan::bench]
            fn mass_matrix(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, _, _| r.mass_matrix(q));
            }
            #[divan::bench]
            fn inverse_dynamics(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, qd, tau| r.inverse_dynamics(q, qd, tau));
            }
            #[divan::bench]
            fn nonlinear_effects(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, qd, _| r.nonlinear_effects(q, qd));
            }
            #[divan::bench]
            fn coriolis_matrix(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, qd, _| r.coriolis_matrix(q, qd));
            }
            #[divan::bench]
            fn forward_dynamics(b: Bencher) {
                run::<$n, _>(b, $urdf, |r, q, qd, tau| r.forward_dynamics(q, qd, tau));
            }
        }
    };
}

robot_benches!(arm3, 3, ARM3);
robot_benches!(ur5, 6, UR5);
robot_benches!(panda, 7, PANDA);
