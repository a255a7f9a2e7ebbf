//! The image pipeline in the loop (`[vision] pipeline = "image"`): every camera frame
//! rendered, its primitives detected and tracked in their search windows, y from them by
//! the generated `from_image`; a lost primitive stops the run with a typed condition.
use crate::sim_support::{model, scenario_with};
use vs_runtime::controller::Condition;
use vs_sim::log::{EventKind, Summary};
use vs_sim::scenario::Scenario;

fn point(extra: &str) -> Result<Scenario, String> {
    scenario_with("point_arm3", extra)
}

fn run(scn: &Scenario) -> Summary {
    scn.run::<3>(model(scn), |_, _| {})
        .unwrap_or_else(|e| panic!("{e}"))
        .0
}

#[test]
fn point_arm3_converges_on_measured_images() {
    let analytic = run(&point("").unwrap());
    assert_eq!(analytic.pipeline, "analytic");
    assert_eq!(analytic.vision_frames, 0);
    let image = run(&point("\n[vision]\npipeline = \"image\"\n").unwrap());
    assert_eq!(image.pipeline, "image");
    assert!(image.converged, "{image}");
    // every camera frame of the 8 s run at 100 fps
    assert_eq!(image.vision_frames, 801, "{image}");
    // y from the detections against the true y: sub-pixel
    assert!(
        image
            .measurement_noise_rms
            .iter()
            .all(|e| *e > 0.0 && *e < 0.01),
        "{:?}",
        image.measurement_noise_rms
    );
    // the measurement error barely changes the run
    let (ta, ti) = (analytic.time_to_band.unwrap(), image.time_to_band.unwrap());
    assert!(
        (ta - ti).abs() <= 0.1,
        "settling {ta} s analytic, {ti} s on images"
    );
    assert!(image.final_abs_error < 0.05, "{image}");
    // with sensor noise (σ = 10 grey levels) the loop still converges into its band
    let mut scn = point("\n[vision]\npipeline = \"image\"\nnoise = 10.0\n").unwrap();
    scn.file.timing.duration = 3.0;
    let noisy = run(&scn);
    assert!(noisy.converged, "{noisy}");
    assert!(
        noisy.measurement_noise_rms.iter().all(|e| *e < 0.1),
        "{noisy}"
    );
}

#[test]
fn a_primitive_never_found_holds_the_robot_with_a_typed_condition() {
    // an occluder between the camera and the point from the start: the dot is never found
    let base = point("").unwrap();
    let sim = base.build::<3>(model(&base)).unwrap();
    let (_, t) = vs_runtime::controller::camera_rt(sim.plant(), sim.state().0);
    let mid: Vec<f64> = (0..3).map(|i| 0.5 * (t[i] + sim.lambda()[i])).collect();
    let mut scn = point(&format!(
        "\n[vision]\npipeline = \"image\"\n\n[scene]\noccluders = [ {{ center = [{}, {}, {}], radius = 0.03 }} ]\n",
        mid[0], mid[1], mid[2]
    ))
    .unwrap();
    scn.file.timing.duration = 1.0;
    let (s, log) = scn.run::<3>(model(&scn), |_, _| {}).unwrap();
    // not a failure: the robot is held (gravity compensation and damping) all along
    assert_eq!(s.failure, None, "{s}");
    assert!(!s.converged);
    let sv = &s.supervision;
    assert_eq!(sv.held_at_end.as_deref(), Some("measurement_lost"), "{s}");
    assert_eq!(sv.missing_frames, 101, "{s}");
    let hold = sv.first(EventKind::Hold).unwrap();
    assert_eq!(
        hold.condition,
        Some(Condition::MeasurementLost {
            param: 0,
            why: vs_runtime::controller::LossReason::NotFound
        })
    );
    assert!(
        s.to_string().contains("held at the end: measurement_lost"),
        "{s}"
    );
    // held at rest: the model is the plant, so g(q) holds it exactly; θ̂ never moves
    let (q0, th0) = (log.q(0).to_vec(), log.theta(0).to_vec());
    for i in 0..log.len() {
        let dq = log
            .q(i)
            .iter()
            .zip(&q0)
            .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(dq < 1e-9, "row {i}: moved {dq} rad");
        assert_eq!(log.theta(i), &th0[..]);
        assert_eq!(log.beta(i), 0.0);
    }
}

#[test]
fn bad_vision_tables_name_the_field() {
    for (extra, want) in [
        (
            "\n[vision]\npipeline = \"image\"\nlatency = -0.01\n",
            "vision.latency: must be ≥ 0",
        ),
        (
            "\n[vision]\npipeline = \"image\"\ngate = 0.0\n",
            "vision.gate",
        ),
        (
            "\n[vision]\npipeline = \"image\"\nnoise = -1.0\n",
            "vision.noise",
        ),
        ("\n[vision]\npipeline = \"camera\"\n", "pipeline"),
        ("\n[vision]\npipelin = \"image\"\n", "pipelin"),
    ] {
        let e = match point(extra) {
            Err(e) => e,
            Ok(scn) => scn.build::<3>(model(&scn)).err().unwrap().to_string(),
        };
        assert!(e.contains(want), "{extra}: {e}");
    }
}

/// Latency: each frame reaches the controller `latency` after its exposure, keeping its
/// exposure time; before the first one the robot is held (no tick, no adaptation). The
/// run still converges with 30 ms, settling no earlier than without.
#[test]
fn frames_arrive_late_with_their_exposure_time() {
    let scn = point("\n[vision]\nlatency = 0.03\n").unwrap();
    let mut sim = scn.build::<3>(model(&scn)).unwrap();
    assert_eq!(sim.latency(), 0.03);
    let theta0 = sim.controller().theta_hat().to_vec();
    // until t = 0.03 no frame has arrived: θ̂ unchanged, the robot held
    while sim.time() < 0.029 {
        assert!(sim.advance());
        assert!(
            sim.latest_frame().is_none(),
            "a frame before its time at t = {}",
            sim.time()
        );
    }
    assert_eq!(sim.controller().theta_hat(), &theta0[..]);
    // from then on the frame the controller sees is 30 to 40 ms old (a 10 ms camera)
    for _ in 0..500 {
        assert!(sim.advance());
        if let Some(f) = sim.latest_frame() {
            let age = sim.time() - f.t;
            assert!(
                (0.03 - 1e-9..0.04 + 1e-9).contains(&age),
                "frame age {age} at t = {}",
                sim.time()
            );
        }
    }
    assert!(sim.latest_frame().is_some());
    let late = run(&scn);
    assert!(late.converged, "{late}");
    assert_eq!(late.latency, 0.03);
    let prompt = run(&point("").unwrap());
    assert!(
        late.time_to_band.unwrap() >= prompt.time_to_band.unwrap(),
        "{late}"
    );
}
