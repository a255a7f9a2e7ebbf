//! Camera faults in the closed loop (`[faults]`, `vs_runtime::supervisor`): each fault
//! class on `point_arm3` (1 ms controller, 100 fps camera), checked against what the
//! supervisor promises: no NaN, no stale frame acted on, θ̂ frozen while held, no jump in
//! τ, every event typed in the summary, recovery after reacquisition.
use crate::sim_support::{model, scenario_with};
use vs_runtime::controller::{Condition, LossReason};
use vs_sim::log::{EventKind, SimLog, Summary};
use vs_sim::scenario::Scenario;

/// `point_arm3` for `duration` s, logged at every 1 ms tick, with `extra` tables.
fn point(extra: &str, duration: f64) -> Scenario {
    let mut scn = scenario_with("point_arm3", extra).unwrap_or_else(|e| panic!("{e}"));
    scn.file.timing.duration = duration;
    scn.file.timing.log_period = Some(1e-3);
    scn
}

fn run(scn: &Scenario) -> (Summary, SimLog) {
    scn.run::<3>(model(scn), |_, _| {})
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Largest tick-to-tick change of any joint torque after the first tick (N·m).
fn max_torque_step(log: &SimLog) -> f64 {
    let mut worst = 0.0_f64;
    for i in 2..log.len() {
        for (a, b) in log.tau(i).iter().zip(log.tau(i - 1)) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

/// What the supervisor promises, on a run logged at every tick.
fn check_supervised(s: &Summary, log: &SimLog) {
    assert_eq!(s.failure, None, "{s}");
    let mut held_rows = 0;
    for i in 0..log.len() {
        let row = log.row(i);
        assert!(
            row.iter()
                .enumerate()
                .all(|(k, v)| v.is_finite() || (k == row.len() - 1 && v.is_nan())),
            "row {i} is not finite: {row:?}"
        );
        let age = log.frame_age(i);
        if age.is_nan() {
            // held at this tick: θ̂ is not updated
            held_rows += 1;
            if i + 1 < log.len() {
                assert_eq!(
                    log.theta(i + 1),
                    log.theta(i),
                    "θ̂ adapted while held at row {i}"
                );
            }
        } else {
            // never a stale frame
            assert!(
                age <= s.supervision.max_age + 1e-12,
                "row {i}: frame {age} s old"
            );
        }
    }
    assert_eq!(held_rows, s.supervision.held_ticks, "{s}");
    let holds = s
        .supervision
        .events
        .iter()
        .filter(|e| e.event == EventKind::Hold);
    assert_eq!(holds.count(), s.supervision.holds);
}

#[test]
fn dropped_frames_hold_and_resume_without_a_torque_jump() {
    let (_, clean_log) = run(&point("", 3.0));
    let scn = point("\n[faults]\ndrop_probability = 0.03\ndrop_burst = 4\n", 3.0);
    let (s, log) = run(&scn);
    eprintln!("{s}");
    check_supervised(&s, &log);
    let sv = &s.supervision;
    assert!(sv.dropped_frames > 20, "{s}");
    // a burst of 4 frames (40 ms) outlasts max_age = 20 ms: every burst holds
    assert!(sv.holds >= 5, "{s}");
    assert!(sv
        .events
        .iter()
        .filter(|e| e.event == EventKind::Hold)
        .all(|e| matches!(e.condition, Some(Condition::MeasurementStale { .. }))));
    assert_eq!(
        sv.events
            .iter()
            .filter(|e| e.event == EventKind::Dropped)
            .count(),
        sv.dropped_frames
    );
    assert!(s.converged, "{s}");
    // the fade keeps τ as smooth as the clean run's; switching at once (ramp = 0) jumps
    let (smooth, jumpy) = (max_torque_step(&log), max_torque_step(&clean_log));
    eprintln!("largest torque step: {smooth:.3e} with faults, {jumpy:.3e} clean");
    assert!(smooth <= 1.5 * jumpy, "{smooth} vs {jumpy}");
    let (_, hard_log) = run(&point(
        "\n[faults]\ndrop_probability = 0.03\ndrop_burst = 4\nramp = 0.0\n",
        3.0,
    ));
    let hard = max_torque_step(&hard_log);
    eprintln!("with ramp = 0: {hard:.3e}");
    assert!(hard > 3.0 * smooth, "{hard} vs {smooth}");
}

#[test]
fn latency_jitter_never_replaces_a_newer_frame() {
    let scn = point(
        "\n[vision]\nlatency = 0.01\n\n[faults]\nlatency_jitter = 0.025\n",
        3.0,
    );
    let (s, log) = run(&scn);
    eprintln!("{s}");
    check_supervised(&s, &log);
    assert!(s.supervision.out_of_order_frames > 20, "{s}");
    // the exposure of the frame acted on never goes back in time
    let mut last = f64::NEG_INFINITY;
    for i in 0..log.len() {
        let age = log.frame_age(i);
        if age.is_finite() {
            let exposure = log.t(i) - age;
            assert!(exposure >= last - 1e-12, "row {i}: went back to {exposure}");
            last = exposure;
        }
    }
    assert!(s.converged, "{s}");
}

#[test]
fn an_occluded_point_freezes_adaptation_and_is_reacquired() {
    for pipeline in ["analytic", "image"] {
        let scn = point(
            &format!(
                "\n[vision]\npipeline = \"{pipeline}\"\n\n[faults]\nocclusions = [{{ param = \"x\", from = 0.5, to = 0.8 }}]\n"
            ),
            3.0,
        );
        let (s, log) = run(&scn);
        eprintln!("{pipeline}: {s}");
        check_supervised(&s, &log);
        let sv = &s.supervision;
        assert_eq!(sv.holds, 1, "{pipeline}: {s}");
        let hold = sv.first(EventKind::Hold).unwrap();
        // the analytic pipeline knows the point is occluded; the tracker does not find it
        let why = if pipeline == "image" {
            LossReason::NotFound
        } else {
            LossReason::Occluded
        };
        assert_eq!(
            hold.condition,
            Some(Condition::MeasurementLost { param: 0, why })
        );
        assert!((0.5..0.52).contains(&hold.time), "{pipeline}: {hold:?}");
        let resume = sv.first(EventKind::Resume).unwrap();
        assert!((0.8..0.82).contains(&resume.time), "{pipeline}: {resume:?}");
        assert!((sv.held_seconds - 0.3).abs() < 0.015, "{pipeline}: {s}");
        assert_eq!(sv.held_at_end, None);
        assert!(s.converged, "{pipeline}: {s}");
    }
}

#[test]
fn outliers_are_rejected_by_the_gate() {
    let faults = "\n[faults]\noutlier_probability = 0.05\noutlier_size = 30.0\n";
    let (s, log) = run(&point(&format!("{faults}gate = 5.0\n"), 3.0));
    eprintln!("{s}");
    check_supervised(&s, &log);
    let sv = &s.supervision;
    assert!(sv.outliers_injected > 5, "{s}");
    // every outlier is caught, nothing else
    assert_eq!(sv.rejected_frames, sv.outliers_injected, "{s}");
    assert!(sv
        .events
        .iter()
        .filter(|e| e.event == EventKind::Refused)
        .all(|e| matches!(e.condition, Some(Condition::MeasurementRejected { .. }))));
    assert!(s.converged, "{s}");
    // without the gate, the outliers reach the law: τ jumps with each one
    let (open, open_log) = run(&point(faults, 3.0));
    assert_eq!(open.supervision.rejected_frames, 0);
    let (gated, raw) = (max_torque_step(&log), max_torque_step(&open_log));
    eprintln!("largest torque step: {gated:.3e} gated, {raw:.3e} without the gate");
    assert!(raw > 3.0 * gated, "{raw} vs {gated}");
}

#[test]
fn a_spurious_dot_next_to_the_point_is_not_taken_for_it() {
    let scn = point(
        "\n[vision]\npipeline = \"image\"\n\n[faults]\noutlier_probability = 0.05\n",
        3.0,
    );
    let (s, log) = run(&scn);
    eprintln!("{s}");
    check_supervised(&s, &log);
    let sv = &s.supervision;
    assert!(sv.outliers_injected > 5, "{s}");
    // each spurious dot makes the track ambiguous for that frame: reported lost
    assert_eq!(sv.missing_frames, sv.outliers_injected, "{s}");
    assert!(sv
        .events
        .iter()
        .filter(|e| e.event == EventKind::Missing)
        .all(|e| matches!(
            e.condition,
            Some(Condition::MeasurementLost {
                why: LossReason::Ambiguous,
                ..
            })
        )));
    // and no y computed from the wrong dot (16 px away) reached the measurement
    assert!(s.measurement_noise_rms[0] < 0.01, "{s}");
    assert!(s.converged, "{s}");
}

#[test]
fn leaving_the_view_holds_the_robot_until_the_end() {
    // a goal outside the image (u = 700 px in a 640 px wide image): the law drives the
    // point out of the view, and the robot must be held there, not stopped or thrown
    let mut scn = point("", 3.0);
    scn.file.desired.q = None;
    scn.file.desired.y = Some(vec![700.0, 240.0]);
    let (s, log) = run(&scn);
    eprintln!("{s}");
    check_supervised(&s, &log);
    let sv = &s.supervision;
    let hold = sv.first(EventKind::Hold).unwrap();
    assert_eq!(hold.condition.map(|c| c.kind()), Some("out_of_view"));
    assert!(hold.time > 0.0 && hold.time < 2.0, "{hold:?}");
    assert!(!s.converged);
    // the run goes on to its end with the robot held (gravity compensation and damping):
    // at rest at the end, the image term faded out
    assert!((s.sim_seconds - 3.0).abs() < 1e-9, "{s}");
    assert_eq!(sv.held_at_end.as_deref(), Some("out_of_view"), "{s}");
    let last = log.len() - 1;
    assert_eq!(log.beta(last), 0.0);
    assert!(
        log.qd(last).iter().all(|v| v.abs() < 1e-3),
        "{:?}",
        log.qd(last)
    );
    assert!(
        s.to_string().contains("held at the end: out_of_view"),
        "{s}"
    );
}

#[test]
fn bad_fault_tables_name_the_field() {
    for (extra, want) in [
        ("drop_probability = 1.5", "faults.drop_probability: must be a probability"),
        ("drop_burst = 0", "faults.drop_burst: must be at least 1"),
        ("latency_jitter = -0.01", "faults.latency_jitter: must be ≥ 0"),
        ("outlier_probability = -1", "faults.outlier_probability"),
        ("gate = 0.0", "faults.gate[0]: must be a positive number"),
        ("gate = [1.0, 2.0, 3.0]", "faults.gate: expected one number or 2 numbers"),
        ("max_age = -1.0", "faults.max_age: must be ≥ 0"),
        (
            "occlusions = [{ param = \"x9\", from = 0.1, to = 0.2 }]",
            "faults.occlusions[0].param: the feature `point` has no parameter `x9`; its parameters are x",
        ),
        (
            "occlusions = [{ param = \"x\", from = 0.3, to = 0.2 }]",
            "faults.occlusions[0]: needs 0 ≤ from < to",
        ),
        ("drop_rate = 0.1", "unknown field `drop_rate`"),
    ] {
        // refused when the file is read (TOML, unknown fields) or when it is built
        let err = match scenario_with("point_arm3", &format!("\n[faults]\n{extra}\n")) {
            Err(e) => e,
            Ok(scn) => match scn.build::<3>(model(&scn)) {
                Ok(_) => panic!("`{extra}` was accepted"),
                Err(e) => e.to_string(),
            },
        };
        assert!(err.contains(want), "`{extra}`: {err}");
        assert!(err.contains("point_arm3.toml"), "{err}");
    }
}

/// A spurious segment 16 px beside `line_arm3`'s line on images. The tracker's update
/// at 100 fps is the fit alone over ±6 px of the prediction, which the spurious segment
/// does not reach: the line is measured as if it were not there (y the same as without
/// it to 1e-9). When the fit alone fails, the Hough window sees both lines and reports
/// the track ambiguous (`vs-vision` tests, `a_second_line_in_the_window_...`).
#[test]
fn a_spurious_segment_next_to_a_line_is_not_taken_for_it() {
    let mut scn = scenario_with(
        "line_arm3",
        "\n[vision]\npipeline = \"image\"\n\n[faults]\noutlier_probability = 0.05\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    scn.file.timing.duration = 3.0;
    scn.file.timing.log_period = Some(scn.file.timing.controller_period);
    let (s, log) = run(&scn);
    eprintln!("{s}");
    let sv = &s.supervision;
    assert!(sv.outliers_injected > 5, "{s}");
    assert_eq!(sv.missing_frames, 0, "{s}");
    // without the spurious segments: no frame lost either, and the same trajectory
    let mut clean = scn.clone();
    clean.file.faults = None;
    let (c, clean_log) = run(&clean);
    assert_eq!(c.supervision.missing_frames, 0, "{c}");
    assert!(c.converged && s.converged, "{c}");
    // the same run: the spurious segments changed no measured value
    assert_eq!(log.len(), clean_log.len());
    for i in 0..log.len() {
        for (a, b) in log.q(i).iter().zip(clean_log.q(i)) {
            assert!((a - b).abs() <= 1e-9, "row {i}: q {a} vs {b}");
        }
    }
}
