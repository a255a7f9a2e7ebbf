//! The paper's experiment (§VI) as shipped in `scenarios/`: the angle feature on arm3 with
//! a 27 ms controller (zero-order hold), a 100 fps camera and the paper's initial
//! estimates converges with our gains; the paper's exact gains fail, and each of the two
//! reasons documented in docs/controller.md is shown separately.

use crate::sim_support::scenario;
use vs_sim::scenario::Scalars;

#[test]
fn paper_angle_converges_at_27_ms() {
    let scn = scenario("paper_angle");
    assert_eq!(scn.file.timing.controller_period, 0.027);
    assert_eq!(scn.file.camera.rate, 100.0);
    let (s, log) = run_builtin!(angle, 3, &scn);
    eprintln!("{s}");
    assert_eq!(s.failure, None);
    assert!(s.converged);
    let t1 = s.time_to_1pct.unwrap();
    assert!(t1 > 1.0 && t1 < 6.0, "time to 1 %: {t1} s");
    assert!(s.initial_abs_error > 0.3);
    assert!(
        s.final_abs_error < 1e-4 * s.initial_abs_error,
        "{}",
        s.final_abs_error
    );
    // The zero-order hold at 27 ms costs only a small rise of V between samples.
    assert!(s.max_v_increase_rel < 1e-3, "{}", s.max_v_increase_rel);
    // θ̂ stays bounded.
    assert!(s.theta_hat_max_abs < 2.0);
    // The cosine error ends at rest.
    let last = log.len() - 1;
    assert!(log.qd(last).iter().all(|v| v.abs() < 1e-4));
}

#[test]
fn paper_gains_fail_in_our_model() {
    // The paper's exact gains: the velocity feedback K1 = 20 held for 27 ms on arm3's
    // light forearm is unstable; the arm is thrown around until the view degenerates.
    let scn = scenario("paper_angle_paper_gains");
    assert_eq!(scn.file.gains.k1, Scalars(vec![20.0]));
    let (s, _) = run_builtin!(angle, 3, &scn);
    eprintln!("{s}");
    assert!(!s.converged);
    assert!(s.failure.is_some() || s.max_v_increase_rel > 1.0, "{s}");
    assert!(s.max_v_increase > 0.0);

    // K1 = 20 alone (our B, K3, Γ): the same instability.
    let mut k1_only = scenario("paper_angle");
    k1_only.file.gains.k1 = Scalars(vec![20.0]);
    let (s, _) = run_builtin!(angle, 3, &k1_only);
    assert!(
        !s.converged && (s.failure.is_some() || s.max_v_increase_rel > 1.0),
        "{s}"
    );

    // B = 1.5e-5 alone (stable K1): the image term is ~1e-5 N·m, the arm does not move.
    let mut b_only = scenario("paper_angle");
    b_only.file.gains.b = Scalars(vec![1.5e-5]);
    let (s, _) = run_builtin!(angle, 3, &b_only);
    assert_eq!(s.failure, None);
    assert!(s.final_abs_error > 0.99 * s.initial_abs_error, "{s}");
}

/// The paper's experiment on camera images (`scenarios/paper_angle_camera.toml`): two
/// lines rendered at 640 × 480 and 100 fps, found by the Hough transform and tracked, the
/// 27 ms controller acting on the measured cosine (perspective model, `angle_persp`). It
/// converges, as the same scenario does on the model's y.
#[test]
fn paper_experiment_converges_on_camera_images() {
    let scn = scenario("paper_angle_camera");
    assert_eq!(scn.file.timing.controller_period, 0.027);
    assert_eq!(scn.file.camera.rate, 100.0);
    assert_eq!(
        (scn.file.camera.width, scn.file.camera.height),
        (640.0, 480.0)
    );
    assert_eq!(scn.file.vision.pipeline, vs_sim::scenario::Pipeline::Image);
    let (image, _) = run_builtin!(angle_persp, 3, &scn);
    eprintln!("{image}");
    assert_eq!(image.pipeline, "image");
    assert_eq!(image.vision_frames, 1001);
    assert!(image.converged, "{image}");
    assert_eq!(image.supervision.missing_frames, 0, "{image}");
    // the detector's error on the cosine: well below the initial error
    let noise = image.measurement_noise_rms[0];
    assert!(noise > 0.0 && noise < 1e-3, "{noise}");
    let mut analytic_scn = scn.clone();
    analytic_scn.file.vision.pipeline = vs_sim::scenario::Pipeline::Analytic;
    let (analytic, _) = run_builtin!(angle_persp, 3, &analytic_scn);
    eprintln!("{analytic}");
    assert!(analytic.converged);
    let (ti, ta) = (image.time_to_band.unwrap(), analytic.time_to_band.unwrap());
    eprintln!("settled in {ti} s on images, {ta} s on the model");
    assert!(ti < 6.0 && ta < 6.0);
}

/// The paper's own model on images: `angle` (orthographic) servoing on the cosine the
/// camera measures (`paper_angle` with `[vision] pipeline = "image"`). The orthographic
/// interaction matrix does not describe the perspective cosine of these lines, and the law
/// drives the measured error up until a line leaves the view; the supervisor then holds
/// the robot.
#[test]
fn the_orthographic_model_does_not_servo_on_images() {
    let mut scn = scenario("paper_angle");
    scn.file.vision.pipeline = vs_sim::scenario::Pipeline::Image;
    scn.file.timing.duration = 2.0;
    let (s, log) = run_builtin!(angle, 3, &scn);
    eprintln!("{s}");
    assert!(!s.converged);
    assert_eq!(
        s.supervision.held_at_end.as_deref(),
        Some("measurement_lost")
    );
    // the measured error grows from its start while the lines are tracked
    let lost = s
        .supervision
        .first(vs_sim::log::EventKind::Hold)
        .map(|e| e.time)
        .unwrap();
    let before = (0..log.len()).rfind(|&i| log.t(i) < lost).unwrap();
    assert!(
        log.max_abs_dy(before) > 1.5 * log.max_abs_dy(0),
        "{} → {}",
        log.max_abs_dy(0),
        log.max_abs_dy(before)
    );
}
