//! Controller tick and simulation speed (`cargo bench -p vs-tests --bench tick`; divan,
//! like the workspace's other benches). Numbers are in docs/controller.md.
//!
//! * `tick::*`: one `Controller::tick` (camera pose and J_c, g(q), Â_c, ∂ẑ/∂ξ, ẑ, Y_c and
//!   the adaptation step with a non-empty image history), on the state and the latest
//!   frame after a stretch of the closed-loop run of the named scenario;
//! * `parts::*`: the robot-model calls inside a tick and the simulator, for the breakdown
//!   (`*_generic`: the same call with the generic algorithm);
//! * `sim::*`: one simulated second at 1 ms RK4 integration, camera at 100 fps (1 kHz for
//!   ur5), controller
//!   period as named, from the scenario's start (time per iteration = wall seconds per
//!   simulated second);
//! * `sim_generic::*`: the same with the generic rigid-body algorithm instead of the
//!   generated robot-specific code.
//!
//! Everything is built as `vs sim` builds it: with the generated dynamics of
//! `vs_generated::robots` attached (`Scenario::build_with_models`), except where named
//! generic.

use std::path::PathBuf;
use std::sync::Arc;

use divan::{black_box, Bencher};
use nalgebra::SVector;
use vs_runtime::camera::Frame;
use vs_runtime::controller::Controller;
use vs_runtime::feature::FeatureModel;
use vs_runtime::robot::Robot;
use vs_sim::scenario::{Scalars, Scenario};
use vs_sim::sim::Simulation;

fn main() {
    divan::main();
}

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap()
}

/// The built-in feature `name` (compiled).
fn feature(name: &str) -> Arc<dyn FeatureModel> {
    vs_generated::model(name).unwrap_or_else(|| panic!("no built-in `{name}`"))
}

type TickInput<const N: usize> = (Controller<N>, SVector<f64, N>, SVector<f64, N>, Frame);

/// Controller, state and frame after `warm` seconds of the scenario.
fn tick_input<const N: usize>(
    name: &str,
    feature: Arc<dyn FeatureModel>,
    warm: f64,
) -> TickInput<N> {
    let scn = scenario(name);
    let mut sim = build::<N>(&scn, feature, true);
    while sim.time() < warm && sim.advance() {}
    assert!(sim.failure().is_none(), "{name}: warm-up failed");
    assert!(sim.controller().history().len() > 1);
    let (q, qd) = sim.state();
    (
        sim.controller().clone(),
        *q,
        *qd,
        sim.latest_frame().unwrap().clone(),
    )
}

/// A scenario at 1 ms integration for 1 s, camera at 100 fps, controller every
/// `controller_period` s.
fn at_1ms(name: &str, controller_period: f64) -> Scenario {
    let mut scn = scenario(name);
    let t = &mut scn.file.timing;
    t.dt = 0.001;
    t.controller_period = controller_period;
    t.duration = 1.0;
    t.log_period = Some(0.01);
    scn.file.camera.rate = 100.0;
    scn
}

/// `points3_ur5` on the bare URDF model (no armature): its wrist needs a 1 kHz loop
/// (and a smaller B), camera and controller at every 1 ms step (docs/controller.md).
fn ur5_bare_at_1ms() -> Scenario {
    let mut scn = at_1ms("points3_ur5", 0.001);
    scn.file.robot.armature = None;
    scn.file.gains.k1 = Scalars(vec![1.5, 3.5, 1.2, 0.8, 0.16, 0.006]);
    scn.file.gains.b = Scalars(vec![5e-6]);
    scn.file.camera.rate = 1000.0;
    scn
}

/// The simulation as `vs sim` builds it (`generated`: with the generated dynamics of
/// `vs_generated::robots`, checked to be attached), or with the generic algorithm.
fn build<const N: usize>(
    scn: &Scenario,
    feature: Arc<dyn FeatureModel>,
    generated: bool,
) -> Simulation<N> {
    let models = if generated {
        vs_generated::robots::models::<N>()
    } else {
        Vec::new()
    };
    let sim = scn.build_with_models::<N>(feature, &models).unwrap();
    assert_eq!(
        sim.plant().generated().is_some(),
        generated,
        "{}",
        sim.dynamics()
    );
    sim
}

fn bench_sim<const N: usize>(
    b: Bencher,
    scn: Scenario,
    feature: Arc<dyn FeatureModel>,
    generated: bool,
) {
    let mut probe = build::<N>(&scn, feature.clone(), generated);
    while probe.advance() {}
    assert!(
        probe.failure().is_none(),
        "the benchmark run fails: {:?}",
        probe.failure()
    );
    b.with_inputs(|| build::<N>(&scn, feature.clone(), generated))
        .bench_local_values(|mut sim| {
            while sim.advance() {}
            sim.time()
        });
}

macro_rules! tick_bench {
    ($fn:ident, $m:ident, $n:literal, $scn:expr, $warm:expr) => {
        #[divan::bench]
        fn $fn(b: Bencher) {
            let (mut ctrl, q, qd, frame) = tick_input::<$n>($scn, feature(stringify!($m)), $warm);
            b.bench_local(|| {
                ctrl.tick(black_box(&q), black_box(&qd), black_box(&frame))
                    .unwrap()
            });
        }
    };
}

mod tick {
    use super::*;
    tick_bench!(arm3_angle, angle, 3, "paper_angle", 2.0);
    tick_bench!(ur5_points3, points3, 6, "points3_ur5", 1.0);
    tick_bench!(arm3_point, point, 3, "point_arm3", 1.0);
    tick_bench!(arm3_area_paper, area_paper, 3, "area_paper_arm3", 1.0);
}

macro_rules! parts_bench {
    ($m:ident, $n:literal, $scn:expr) => {
        mod $m {
            use super::super::*;
            fn input() -> TickInput<$n> {
                tick_input::<$n>($scn, feature(stringify!($m)), 1.0)
            }
            #[divan::bench]
            fn camera_pose_jacobian(b: Bencher) {
                let (c, q, ..) = input();
                b.bench(|| c.robot().camera_pose_jacobian(black_box(&q)));
            }
            #[divan::bench]
            fn gravity_torque(b: Bencher) {
                let (c, q, ..) = input();
                b.bench(|| c.robot().gravity_torque(black_box(&q)));
            }
            #[divan::bench]
            fn forward_dynamics(b: Bencher) {
                let (c, q, qd, _) = input();
                b.bench(|| {
                    c.robot()
                        .forward_dynamics(black_box(&q), black_box(&qd), black_box(&qd))
                });
            }
            fn generic() -> Robot<$n> {
                let mut r = input().0.robot().clone();
                r.detach_generated();
                r
            }
            #[divan::bench]
            fn forward_dynamics_generic(b: Bencher) {
                let (_, q, qd, _) = input();
                let r = generic();
                b.bench(|| r.forward_dynamics(black_box(&q), black_box(&qd), black_box(&qd)));
            }
            #[divan::bench]
            fn camera_pose_jacobian_generic(b: Bencher) {
                let (_, q, ..) = input();
                let r = generic();
                b.bench(|| r.camera_pose_jacobian(black_box(&q)));
            }
            #[divan::bench]
            fn gravity_torque_generic(b: Bencher) {
                let (_, q, ..) = input();
                let r = generic();
                b.bench(|| r.gravity_torque(black_box(&q)));
            }
            #[divan::bench]
            fn evaluate_without_adaptation_step(b: Bencher) {
                let (mut c, q, qd, fr) = input();
                b.bench_local(|| {
                    c.evaluate(black_box(&q), black_box(&qd), black_box(&fr))
                        .unwrap()
                });
            }
        }
    };
}

mod parts {
    parts_bench!(angle, 3, "paper_angle");
    parts_bench!(points3, 6, "points3_ur5");
}

/// One simulation bench: `$feature` on an `$n`-joint robot, scenario `$scn`.
macro_rules! sim_bench {
    ($name:ident, $feature:ident, $n:literal, $scn:expr, $generated:expr) => {
        #[divan::bench(sample_count = 20)]
        fn $name(b: Bencher) {
            bench_sim::<$n>(b, $scn, feature(stringify!($feature)), $generated);
        }
    };
}

macro_rules! sim_benches {
    ($generated:expr) => {
        use super::*;
        sim_bench!(
            arm3_angle_ctrl27ms_1s,
            angle,
            3,
            at_1ms("paper_angle", 0.027),
            $generated
        );
        sim_bench!(
            arm3_angle_ctrl1ms_1s,
            angle,
            3,
            at_1ms("paper_angle", 0.001),
            $generated
        );
        sim_bench!(
            ur5_points3_ctrl5ms_1s,
            points3,
            6,
            at_1ms("points3_ur5", 0.005),
            $generated
        );
        sim_bench!(
            ur5_bare_points3_ctrl1ms_1s,
            points3,
            6,
            ur5_bare_at_1ms(),
            $generated
        );
        sim_bench!(
            panda_points3_ctrl5ms_1s,
            points3,
            7,
            at_1ms("points3_panda", 0.005),
            $generated
        );
    };
}

mod sim {
    sim_benches!(true);

    /// Two lines like the paper's experiment, measured in rendered 640 × 480 images at
    /// 100 fps (`[vision] pipeline = "image"`: render the search windows, Hough, track,
    /// `from_image`), 27 ms controller; `angle_persp` (the perspective model, exact in the
    /// image: `angle`'s orthographic model does not servo on images, README) with the
    /// gains that converge at 27 ms. The peer is the same run on the analytic pipeline.
    fn two_lines_27ms(image: bool) -> Scenario {
        let mut scn = at_1ms("angle_persp_arm3", 0.027);
        scn.file.gains.k1 = Scalars(vec![0.5]);
        scn.file.gains.b = Scalars(vec![3e8]);
        if image {
            scn.file.vision.pipeline = vs_sim::scenario::Pipeline::Image;
        }
        scn
    }
    sim_bench!(
        arm3_two_lines_image_ctrl27ms_1s,
        angle_persp,
        3,
        two_lines_27ms(true),
        true
    );
    sim_bench!(
        arm3_two_lines_analytic_ctrl27ms_1s,
        angle_persp,
        3,
        two_lines_27ms(false),
        true
    );
}

mod sim_generic {
    sim_benches!(false);
}

/// The robot-model functions alone, generated (`vs_generated::robots`, called directly)
/// and generic (`Robot`, nothing attached), on 16 states cycled through.
mod robot {
    use super::*;

    const STATES: usize = 16;

    struct Input<const N: usize> {
        robot: Robot<N>,
        q: [[f64; N]; STATES],
        qd: [[f64; N]; STATES],
    }

    fn input<const N: usize>(name: &str) -> Input<N> {
        let urdf = format!(
            "{}/../reference/robots/{name}.urdf",
            env!("CARGO_MANIFEST_DIR")
        );
        // The Panda's fingers locked as in its reference data and generated module.
        let mut options = vs_runtime::robot::UrdfOptions::new();
        if name == "panda" {
            options = options
                .lock("panda_finger_joint1", 0.02)
                .lock("panda_finger_joint2", 0.02);
        }
        Input {
            robot: Robot::from_urdf_file_with_options(urdf, "camera", &options).unwrap(),
            q: std::array::from_fn(|s| {
                std::array::from_fn(|i| 0.3 * i as f64 - 0.7 + 0.37 * s as f64)
            }),
            qd: std::array::from_fn(|s| {
                std::array::from_fn(|i| 0.2 - 0.1 * i as f64 + 0.03 * s as f64)
            }),
        }
    }

    macro_rules! robot_benches {
        ($m:ident, $n:literal) => {
            mod $m {
                use super::*;
                use vs_generated::robots::$m as g;
                fn run<R>(b: Bencher, f: impl Fn(&Input<$n>, usize) -> R + Sync) {
                    let inp = input::<$n>(stringify!($m));
                    let mut k = 0usize;
                    b.bench_local(|| {
                        k = (k + 1) % STATES;
                        f(&inp, black_box(k))
                    });
                }
                fn v(a: &[f64; $n]) -> SVector<f64, $n> {
                    SVector::from(*a)
                }
                #[divan::bench]
                fn forward_dynamics(b: Bencher) {
                    run(b, |i, s| {
                        g::forward_dynamics(&i.q[s], &i.qd[s], &i.qd[s], &[0.0; $n])
                    });
                }
                #[divan::bench]
                fn forward_dynamics_generic(b: Bencher) {
                    run(b, |i, s| {
                        i.robot
                            .forward_dynamics(&v(&i.q[s]), &v(&i.qd[s]), &v(&i.qd[s]))
                    });
                }
                #[divan::bench]
                fn mass_matrix(b: Bencher) {
                    run(b, |i, s| g::mass_matrix(&i.q[s], &[0.0; $n]));
                }
                #[divan::bench]
                fn mass_matrix_generic(b: Bencher) {
                    run(b, |i, s| i.robot.mass_matrix(&v(&i.q[s])));
                }
                #[divan::bench]
                fn nonlinear_effects(b: Bencher) {
                    run(b, |i, s| g::nonlinear_effects(&i.q[s], &i.qd[s]));
                }
                #[divan::bench]
                fn nonlinear_effects_generic(b: Bencher) {
                    run(b, |i, s| {
                        i.robot.nonlinear_effects(&v(&i.q[s]), &v(&i.qd[s]))
                    });
                }
                #[divan::bench]
                fn gravity_torque(b: Bencher) {
                    run(b, |i, s| g::gravity_torque(&i.q[s]));
                }
                #[divan::bench]
                fn gravity_torque_generic(b: Bencher) {
                    run(b, |i, s| i.robot.gravity_torque(&v(&i.q[s])));
                }
                #[divan::bench]
                fn kinematics_and_gravity(b: Bencher) {
                    run(b, |i, s| g::kinematics_and_gravity(&i.q[s]));
                }
                #[divan::bench]
                fn kinematics_and_gravity_generic(b: Bencher) {
                    run(b, |i, s| i.robot.kinematics_and_gravity(&v(&i.q[s])));
                }
                #[divan::bench]
                fn kinetic_energy(b: Bencher) {
                    run(b, |i, s| g::kinetic_energy(&i.q[s], &i.qd[s], &[0.0; $n]));
                }
                #[divan::bench]
                fn kinetic_energy_generic(b: Bencher) {
                    run(b, |i, s| i.robot.kinetic_energy(&v(&i.q[s]), &v(&i.qd[s])));
                }
                #[divan::bench]
                fn sin_cos_all_joints(b: Bencher) {
                    run(b, |i, s| i.q[s].map(g::sin_cos));
                }
                #[divan::bench]
                fn std_sin_cos_all_joints(b: Bencher) {
                    run(b, |i, s| i.q[s].map(f64::sin_cos));
                }
            }
        };
    }

    robot_benches!(arm3, 3);
    robot_benches!(ur5, 6);
    robot_benches!(panda, 7);
}

/// The plant alone, as `bench/peers/mujoco_bench.py` runs MuJoCo: 1000 RK4 steps of
/// 1 ms (`vs_sim::sim::rk4_step`, the simulator's plant step) of passive motion (zero
/// torque) from the scenario's q0 at rest, generated dynamics, the scenario's armature.
/// No controller, camera or log: the like-for-like number beside MuJoCo's step.
fn bench_plant<const N: usize>(b: Bencher, scn: &str, feature_name: &str) {
    let sim = build::<N>(&scenario(scn), feature(feature_name), true);
    let (plant, (q0, _)) = (sim.plant().clone(), sim.state());
    let q0 = *q0;
    b.bench_local(|| {
        let (mut q, mut qd, tau) = (q0, SVector::<f64, N>::zeros(), SVector::zeros());
        for _ in 0..1000 {
            (q, qd) = vs_sim::sim::rk4_step(&plant, &q, &qd, &tau, 0.001).unwrap();
        }
        black_box(q)
    });
}

mod plant {
    use super::*;

    #[divan::bench(sample_count = 50)]
    fn arm3_rk4_1ms_1000_steps(b: Bencher) {
        bench_plant::<3>(b, "paper_angle", "angle");
    }
    #[divan::bench(sample_count = 50)]
    fn ur5_rk4_1ms_1000_steps(b: Bencher) {
        bench_plant::<6>(b, "points3_ur5", "points3");
    }
    #[divan::bench(sample_count = 50)]
    fn panda_rk4_1ms_1000_steps(b: Bencher) {
        bench_plant::<7>(b, "points3_panda", "points3");
    }
}
