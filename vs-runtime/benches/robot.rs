//! Timing of the robot-model hot functions (UR5 and arm3 reference models).
//!
//! `cargo bench -p vs-runtime --bench robot` — plain `std::time` loop, no harness:
//! prints the minimum and the median over 15 batches of the time per call, in ns
//! (the minimum is the better estimate on a shared machine).

use std::hint::black_box;
use std::time::Instant;

use nalgebra::SVector;
use vs_runtime::robot::Robot;

const UR5: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/ur5.urdf");
const ARM3: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/arm3.urdf");

fn time<R>(name: &str, mut f: impl FnMut(f64) -> R) {
    let iters = 20_000;
    let mut batches: Vec<f64> = (0..15)
        .map(|b| {
            let t0 = Instant::now();
            for i in 0..iters {
                black_box(f(black_box((i + b) as f64 * 1e-4)));
            }
            t0.elapsed().as_secs_f64() * 1e9 / iters as f64
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    println!(
        "{name:<36} min {:>7.1} ns   median {:>7.1} ns",
        batches[0],
        batches[batches.len() / 2]
    );
}

fn bench<const N: usize>(label: &str, robot: &Robot<N>) {
    let q0 = SVector::<f64, N>::from_fn(|i, _| 0.3 * i as f64 - 0.7);
    let qd = SVector::<f64, N>::from_fn(|i, _| 0.2 - 0.1 * i as f64);
    let qdd = SVector::<f64, N>::from_fn(|i, _| 0.5 - 0.05 * i as f64);
    let tau = robot.inverse_dynamics(&q0, &qd, &qdd);
    let q = |s: f64| q0.add_scalar(s);
    time(&format!("{label} camera_pose"), |s| {
        robot.camera_pose(&q(s))
    });
    time(&format!("{label} camera_pose_jacobian"), |s| {
        robot.camera_pose_jacobian(&q(s))
    });
    time(&format!("{label} inverse_dynamics (RNEA)"), |s| {
        robot.inverse_dynamics(&q(s), &qd, &qdd)
    });
    time(&format!("{label} gravity_torque"), |s| {
        robot.gravity_torque(&q(s))
    });
    time(&format!("{label} mass_matrix (CRBA)"), |s| {
        robot.mass_matrix(&q(s))
    });
    time(&format!("{label} coriolis_matrix"), |s| {
        robot.coriolis_matrix(&q(s), &qd)
    });
    time(&format!("{label} forward_dynamics"), |s| {
        robot.forward_dynamics(&q(s), &qd, &tau)
    });
}

fn main() {
    bench(
        "ur5 ",
        &Robot::<6>::from_urdf_file(UR5, "camera").expect("ur5 loads"),
    );
    bench(
        "arm3",
        &Robot::<3>::from_urdf_file(ARM3, "camera").expect("arm3 loads"),
    );
}
