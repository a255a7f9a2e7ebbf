//! A controller tick and a whole simulation step (camera capture, image-history offer with
//! storing and refactoring, tick, logging, RK4) allocate nothing: a counting global
//! allocator (per thread, so the test harness's other threads do not interfere) sees zero
//! allocations, for arm3 + angle, arm3 + area_paper (dim θ = 159) and ur5 + points3.

use crate::sim_support::{build, every_step, scenario};
use nalgebra::SVector;
use vs_runtime::camera::{CaptureBuffers, Frame};
use vs_runtime::controller::camera_rt;
use vs_tests::allocations;

fn check<const N: usize>(name: &str) {
    let mut scn = scenario(name);
    let dt = scn.file.timing.dt;
    every_step(&mut scn, dt, 0.5, 1);
    let mut sim = build::<N>(&scn);
    // Warm-up step (lazy one-time initialization, if any, is not the hot path).
    assert!(sim.advance());

    // Whole simulation steps.
    let before = allocations();
    let mut steps = 0;
    for _ in 0..300 {
        if !sim.advance() {
            break;
        }
        steps += 1;
    }
    let after = allocations();
    assert_eq!(
        steps,
        300,
        "{name}: the run stopped early: {:?}",
        sim.failure()
    );
    assert!(
        sim.controller().history().len() > 1,
        "{name}: no image stored during the counted steps"
    );
    assert_eq!(
        after - before,
        0,
        "{name}: {} allocations in {steps} simulation steps",
        after - before
    );

    // Bare controller ticks on a frame captured outside the counted loop.
    let mut ctrl = sim.controller().clone();
    let (q, qd) = sim.state();
    let (q, qd): (SVector<f64, N>, SVector<f64, N>) = (*q, *qd);
    let (r, t) = camera_rt(ctrl.robot(), &q);
    let feature = sim.feature().clone();
    let mut cam = sim.camera().clone();
    let mut buf = CaptureBuffers::new(&*feature);
    let mut frame = Frame::new(feature.info());
    let lambda = sim.lambda().to_vec();
    let before = allocations();
    let mut acc = 0.0;
    for i in 0..100 {
        cam.capture(&*feature, i as f64, &r, &t, &lambda, &mut buf, &mut frame)
            .unwrap();
        let cmd = ctrl.tick(&q, &qd, &frame).unwrap();
        acc += cmd.tau[0];
        ctrl.offer_frame(&frame);
    }
    let after = allocations();
    assert!(acc.is_finite());
    assert_eq!(
        after - before,
        0,
        "{name}: {} allocations in 100 captures and ticks",
        after - before
    );

    // The counter does count.
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > after, "{}", v.capacity());
}

#[test]
fn ticks_and_simulation_steps_do_not_allocate() {
    check::<3>("paper_angle");
    check::<3>("area_paper_arm3");
    check::<6>("points3_ur5");
}

/// With the robust law on and its projection acting (a depth bound above the estimate's
/// depths at every tick), a tick still allocates nothing.
#[test]
fn a_tick_with_the_depth_projection_does_not_allocate() {
    use vs_runtime::controller::Robust;
    let scn = scenario("points3_ur5");
    let mut sim = build::<6>(&scn);
    assert!(sim.advance());
    let mut ctrl = sim.controller().clone();
    let m = sim.feature().info().m;
    ctrl.set_robust(Robust {
        z_min: vec![0.5; m],
        dead_zone: 0.0,
        sigma: 0.0,
    });
    let (q, qd) = (*sim.state().0, *sim.state().1);
    let (r, t) = camera_rt(ctrl.robot(), &q);
    let feature = sim.feature().clone();
    let mut cam = sim.camera().clone();
    let mut buf = CaptureBuffers::new(&*feature);
    let mut frame = Frame::new(feature.info());
    cam.capture(&*feature, 0.0, &r, &t, sim.lambda(), &mut buf, &mut frame)
        .unwrap();
    let before = allocations();
    for _ in 0..50 {
        ctrl.tick(&q, &qd, &frame).unwrap();
    }
    let after = allocations();
    assert!(
        ctrl.robust_stats().projected > 0,
        "{:?}",
        ctrl.robust_stats()
    );
    assert_eq!(
        after - before,
        0,
        "{} allocations in 50 projected ticks",
        after - before
    );
}

/// Simulation steps under every analytic fault (drops, jitter, an occlusion, outliers
/// and the gate: holds, refusals, events) allocate nothing either.
#[test]
fn simulation_steps_under_faults_do_not_allocate() {
    let mut scn = crate::sim_support::scenario_with(
        "point_arm3",
        "\n[vision]\nlatency = 0.01\n\n[faults]\ndrop_probability = 0.05\ndrop_burst = 3\n\
         latency_jitter = 0.02\noutlier_probability = 0.1\ngate = 5.0\n\
         occlusions = [{ param = \"x\", from = 0.1, to = 0.2 }]\n",
    )
    .unwrap();
    scn.file.timing.duration = 1.0;
    let mut sim = build::<3>(&scn);
    assert!(sim.advance());
    let before = allocations();
    let mut steps = 0;
    while sim.advance() {
        steps += 1;
    }
    let after = allocations();
    assert_eq!(steps, 999, "{:?}", sim.failure());
    let sv = sim.supervision_summary();
    assert!(
        sv.dropped_frames > 0 && sv.rejected_frames > 0 && sv.out_of_order_frames > 0,
        "{sv:?}"
    );
    assert!(
        sv.missing_frames > sv.rejected_frames && sv.holds > 1,
        "{sv:?}"
    );
    assert_eq!(
        after - before,
        0,
        "{} allocations in {steps} steps",
        after - before
    );
}
