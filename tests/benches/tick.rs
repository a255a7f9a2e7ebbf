//! Controller tick and simulation speed (`cargo bench -p vs-tests --bench tick`; divan,
//! like the workspace's other benches). Numbers are in docs/controller.md.
//!
//! * `tick::*`: one `Controller::tick` (camera pose and J_c, g(q), Â_c, ∂ẑ/∂ξ, ẑ, Y_c and
//!   the adaptation step with a non-empty image history), on the state and the latest
//!   frame after a stretch of the closed-loop run of the named scenario;
//! * `parts::*`: the robot-model calls inside a tick and the simulator, for the breakdown;
//! * `sim::*`: one simulated second at 1 ms RK4 integration, camera at 100 fps (1 kHz for
//!   ur5), controller
//!   period as named, from the scenario's start (time per iteration = wall seconds per
//!   simulated second).

use std::path::PathBuf;

use divan::{black_box, Bencher};
use nalgebra::SVector;
use vs_runtime::camera::Frame;
use vs_runtime::controller::Controller;
use vs_runtime::feature::Feature;
use vs_runtime::scenario::{Scalars, Scenario};

fn main() {
    divan::main();
}

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap()
}

type TickInput<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize> = (
    Controller<F, N, M, P, L, S>,
    SVector<f64, N>,
    SVector<f64, N>,
    Frame<M, S>,
);

/// Controller, state and frame after `warm` seconds of the scenario.
fn tick_input<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize>(
    name: &str,
    warm: f64,
) -> TickInput<F, N, M, P, L, S>
where
    F: Feature<M, P, L, S>,
{
    let scn = scenario(name);
    let mut sim = scn.build::<F, N, M, P, L, S>().unwrap();
    while sim.time() < warm && sim.advance() {}
    assert!(sim.failure().is_none(), "{name}: warm-up failed");
    assert!(sim.controller().history().len() > 1);
    let (q, qd) = sim.state();
    (
        sim.controller().clone(),
        *q,
        *qd,
        *sim.latest_frame().unwrap(),
    )
}

/// A scenario at 1 ms integration for 1 s, camera at 100 fps.
fn at_1ms(name: &str, controller_period: f64) -> Scenario {
    let mut scn = scenario(name);
    let t = &mut scn.file.timing;
    t.dt = 0.001;
    t.controller_period = controller_period;
    t.duration = 1.0;
    t.log_period = Some(0.01);
    scn.file.camera.rate = 100.0;
    if name == "points3_ur5" {
        // Its own gains need a 0.1 ms step (docs/controller.md); a smaller B is stable at
        // 1 ms with the camera at 1 kHz (same cost per step).
        scn.file.gains.b = Scalars(vec![5e-6]);
        scn.file.camera.rate = 1000.0;
    }
    scn
}

fn bench_sim<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize>(
    b: Bencher,
    scn: Scenario,
) where
    F: Feature<M, P, L, S>,
{
    let mut probe = scn.build::<F, N, M, P, L, S>().unwrap();
    while probe.advance() {}
    assert!(
        probe.failure().is_none(),
        "the benchmark run fails: {:?}",
        probe.failure()
    );
    b.with_inputs(|| scn.build::<F, N, M, P, L, S>().unwrap())
        .bench_local_values(|mut sim| {
            while sim.advance() {}
            sim.time()
        });
}

macro_rules! tick_bench {
    ($fn:ident, $m:ident, $n:literal, $scn:expr, $warm:expr) => {
        #[divan::bench]
        fn $fn(b: Bencher) {
            use vs_generated::$m as f;
            let (mut ctrl, q, qd, frame) = tick_input::<
                f::Feature,
                $n,
                { f::M },
                { f::THETA_DIM },
                { f::LAMBDA_DIM },
                { f::MEAS_DIM },
            >($scn, $warm);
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
            use vs_generated::$m as f;
            fn input() -> TickInput<
                f::Feature,
                $n,
                { f::M },
                { f::THETA_DIM },
                { f::LAMBDA_DIM },
                { f::MEAS_DIM },
            > {
                tick_input::<
                    f::Feature,
                    $n,
                    { f::M },
                    { f::THETA_DIM },
                    { f::LAMBDA_DIM },
                    { f::MEAS_DIM },
                >($scn, 1.0)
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
            #[divan::bench]
            fn evaluate_without_adaptation_step(b: Bencher) {
                let (c, q, qd, fr) = input();
                let mut out = [0.0; { f::THETA_DIM }];
                b.bench_local(|| {
                    c.evaluate(black_box(&q), black_box(&qd), black_box(&fr), &mut out)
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

mod sim {
    use super::*;
    #[divan::bench(sample_count = 20)]
    fn arm3_angle_ctrl27ms_1s(b: Bencher) {
        use vs_generated::angle as f;
        bench_sim::<f::Feature, 3, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(
            b,
            at_1ms("paper_angle", 0.027),
        );
    }
    #[divan::bench(sample_count = 20)]
    fn arm3_angle_ctrl1ms_1s(b: Bencher) {
        use vs_generated::angle as f;
        bench_sim::<f::Feature, 3, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(
            b,
            at_1ms("paper_angle", 0.001),
        );
    }
    #[divan::bench(sample_count = 20)]
    fn ur5_points3_ctrl1ms_1s(b: Bencher) {
        use vs_generated::points3 as f;
        bench_sim::<f::Feature, 6, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(
            b,
            at_1ms("points3_ur5", 0.001),
        );
    }
}
