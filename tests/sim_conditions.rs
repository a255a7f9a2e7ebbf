//! Conditions are reported, not hidden: non-finite inputs, ẑ ≤ 0, a feature leaving the
//! view; a tick never returns NaN on finite input; scenario errors name the file and field.

use std::path::PathBuf;

use crate::sim_support::{build, every_step, model, scenario, scenario_path};
use nalgebra::SVector;
use vs_runtime::camera::{Frame, NoiseRng};
use vs_runtime::controller::{camera_rt, Condition};
use vs_runtime::feature::c_of;
use vs_sim::scenario::Scenario;

/// `uniform(a, b)` on the runtime's seeded generator.
fn range(rng: &mut NoiseRng, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.uniform()
}

/// Random finite (and extreme) inputs: the tick returns a finite command or a typed
/// error, never NaN; NaN inputs are `NonFiniteInput`.
fn fuzz<const N: usize>(name: &str) {
    let scn = scenario(name);
    let sim = build::<N>(&scn);
    let info = sim.feature().info().clone();
    let base = sim.controller().clone();
    let mut rng = NoiseRng::new(7);
    let (mut ok, mut overflow) = (0, 0);
    for case in 0..400 {
        let mut ctrl = base.clone();
        let mag = [1.0, 1e3, 1e8, 1e150][case % 4];
        let q = SVector::<f64, N>::from_fn(|_, _| range(&mut rng, -3.2, 3.2));
        let qd = SVector::<f64, N>::from_fn(|_, _| range(&mut rng, -mag, mag));
        let theta: Vec<f64> = (0..info.p).map(|_| range(&mut rng, -mag, mag)).collect();
        ctrl.set_theta_hat(&theta);
        let (r, t) = camera_rt(ctrl.robot(), &q);
        let frame = Frame {
            t: 0.0,
            y: (0..info.m).map(|_| range(&mut rng, -mag, mag)).collect(),
            s: (0..info.s).map(|_| range(&mut rng, -1.0, 1.0)).collect(),
            r,
            c: c_of(&r, &t),
        };
        match ctrl.tick(&q, &qd, &frame) {
            Ok(cmd) => {
                ok += 1;
                assert!(
                    cmd.tau.iter().all(|v| v.is_finite()),
                    "{name}: non-finite τ on finite input"
                );
                assert!(
                    ctrl.theta_hat().iter().all(|v| v.is_finite()),
                    "{name}: non-finite θ̂"
                );
                if let Some(w) = cmd.warning {
                    assert!(matches!(w, Condition::NonPositiveDepthEstimate { .. }));
                }
            }
            Err(Condition::NonFiniteOutput) => {
                overflow += 1;
                assert_eq!(
                    ctrl.theta_hat(),
                    &theta[..],
                    "{name}: θ̂ changed by a failed tick"
                );
            }
            Err(other) => panic!("{name}: unexpected {other:?} on finite input"),
        }
        // The same with a NaN in q, in qd, in y.
        let mut qn = q;
        qn[case % N] = f64::NAN;
        assert_eq!(ctrl.tick(&qn, &qd, &frame), Err(Condition::NonFiniteInput));
        let mut qdn = qd;
        qdn[0] = f64::INFINITY;
        assert_eq!(ctrl.tick(&q, &qdn, &frame), Err(Condition::NonFiniteInput));
        let mut fr = frame.clone();
        fr.y[0] = f64::NAN;
        assert_eq!(ctrl.tick(&q, &qd, &fr), Err(Condition::NonFiniteInput));
    }
    assert!(
        ok >= 200,
        "{name}: only {ok} of 400 finite cases gave a command"
    );
    assert!(
        overflow > 0,
        "{name}: the 1e150 cases should overflow into NonFiniteOutput"
    );
}

#[test]
fn tick_never_returns_nan_on_finite_input() {
    fuzz::<3>("paper_angle");
    fuzz::<3>("point_arm3");
    fuzz::<3>("area_paper_arm3");
    fuzz::<6>("points3_ur5");
}

#[test]
fn non_positive_depth_estimate_is_reported() {
    use vs_generated::point as f;
    let scn = scenario("point_arm3");
    let mut sim = build::<3>(&scn);
    assert!(sim.advance());
    let mut ctrl = sim.controller().clone();
    let (q, qd) = sim.state();
    let (q, qd) = (*q, *qd);
    let (r, t) = camera_rt(ctrl.robot(), &q);
    // An estimate of the point 1 m behind the camera: ẑ = its depth < 0.
    let behind = [t[0] - r[0][2], t[1] - r[1][2], t[2] - r[2][2]];
    ctrl.set_theta_hat(&f::theta_of(&behind));
    let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
    let o = f::observe(&r, &t, &k, &[1.35, 0.08, -0.15]);
    let frame = Frame {
        t: 0.0,
        y: o.y.to_vec(),
        s: o.s.to_vec(),
        r,
        c: c_of(&r, &t),
    };
    let cmd = ctrl.tick(&q, &qd, &frame).unwrap();
    match cmd.warning {
        Some(Condition::NonPositiveDepthEstimate { row, z_hat }) => {
            assert_eq!(row, 0);
            assert!((z_hat + 1.0).abs() < 1e-9, "ẑ = {z_hat}");
        }
        other => panic!("expected a NonPositiveDepthEstimate warning, got {other:?}"),
    }
    assert!(cmd.tau.iter().all(|v| v.is_finite()));

    // In a simulation, the ticks with ẑ ≤ 0 are counted in the summary.
    let mut scn = scenario("point_arm3");
    every_step(&mut scn, 1e-3, 0.2, 10);
    scn.file.feature.initial.insert(
        "x".into(),
        vs_sim::scenario::ParamValue::Components(vec![0.2, 0.0, 0.6]),
    );
    let (s, _) = run_builtin!(point, 3, &scn);
    assert!(s.depth_warnings > 0, "{s}");
    assert_eq!(s.first_depth_warning, Some(0.0));
}

// Leaving the view: tests/sim_faults.rs (the supervisor holds the robot).

fn scenario_error(name: &str, edit: impl Fn(&str) -> String) -> String {
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let fake = path.with_file_name(format!("{name}_edited.toml"));
    let scn = match Scenario::from_str(&edit(&text), fake.clone()) {
        Err(e) => return e.to_string(),
        Ok(s) => s,
    };
    let res = match scn.robot_dof() {
        Ok(3) => run_err::<3>(&scn),
        Ok(d) => panic!("unexpected DOF {d}"),
        Err(e) => Err(e.to_string()),
    };
    let e = res.expect_err("the edited scenario should be rejected");
    assert!(
        e.starts_with(&fake.display().to_string()),
        "error does not name the file: {e}"
    );
    e
}

fn run_err<const N: usize>(scn: &Scenario) -> Result<(), String> {
    scn.build::<N>(model(scn))
        .map(|_| ())
        .map_err(|e| e.to_string())
}

#[test]
fn scenario_errors_name_the_file_and_the_field() {
    let e = scenario_error("point_arm3", |t| t.replace("rate = 100.0", "fps = 100.0"));
    assert!(
        e.contains("unknown field `fps`") && e.contains("line 19"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace("q0 = [0.0, 0.4, 0.0]", "q0 = [0.0, 0.4]")
    });
    assert!(
        e.contains("robot.q0") && e.contains("expected 3 values"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace("x = [1.35, 0.08, -0.15]", "x = [1.35, 0.08]")
    });
    assert!(
        e.contains("feature.truth.x") && e.contains("expected 3 numbers"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace("truth = { x =", "truth = { p =")
    });
    assert!(
        e.contains("feature.truth.p") && e.contains("no parameter `p`"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace("controller_period = 0.001", "controller_period = 0.0015")
    });
    assert!(
        e.contains("timing.controller_period") && e.contains("multiple of dt"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace("b = 1e-5", "b = [1e-5, 2e-5, 3e-5]")
    });
    assert!(
        e.contains("gains.b") && e.contains("expected one number or 2 numbers"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| t.replace("gamma = 0.1", "gamma = -0.1"));
    assert!(e.contains("gains.gamma[0]") && e.contains("> 0"), "{e}");
    let e = scenario_error("point_arm3", |t| {
        t.replace("[desired]\nq =", "[desired]\ny = [1.0, 2.0]\nq =")
    });
    assert!(e.contains("desired") && e.contains("not both"), "{e}");
    let e = scenario_error("point_arm3", |t| {
        t.replace("q = [0.06, 0.36, 0.1]", "q = [1.5, 0.36, 0.1]")
    });
    assert!(
        e.contains("desired.q") && e.contains("behind the camera"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace("q = [0.06, 0.36, 0.1]", "q = [0.4, 0.36, 0.1]")
    });
    assert!(
        e.contains("desired.q") && e.contains("field of view"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace(
            "\"../reference/robots/arm3.urdf\"",
            "\"../reference/robots/nope.urdf\"",
        )
    });
    assert!(e.contains("robot.urdf") && e.contains("nope.urdf"), "{e}");
    let e = scenario_error("point_arm3", |t| {
        t.replace(
            "q0 = [0.0, 0.4, 0.0]",
            "q0 = [0.0, 0.4, 0.0]\narmature = [0.1, 0.1]",
        )
    });
    assert!(
        e.contains("robot.armature") && e.contains("expected one number or 3 numbers"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| {
        t.replace(
            "q0 = [0.0, 0.4, 0.0]",
            "q0 = [0.0, 0.4, 0.0]\narmature = [0.1, -0.1, 0.1]",
        )
    });
    assert!(
        e.contains("robot.armature") && e.contains("'joint2'") && e.contains("≥ 0"),
        "{e}"
    );
    let e = scenario_error("point_arm3", |t| t.replace("k1 = 2.0", "k1 = \"fast\""));
    assert!(
        e.contains("a number or a list of numbers") && e.contains("line 31,"),
        "{e}"
    );
    // points3 (m = 6) on the 3-DOF arm.
    let e = scenario_error("point_arm3", |t| {
        t.replace("name = \"point\"", "name = \"points3\"").replace(
            "truth = { x = [1.35, 0.08, -0.15] }",
            "truth = { x1 = [1.35, 0.08, -0.15], x2 = [1.4, -0.1, -0.25], x3 = [1.3, 0.02, -0.3] }",
        )
    });
    assert!(e.contains("m = 6") && e.contains("m ≤ n"), "{e}");
    // A line oriented so that its generalized depth is negative violates Assumption 2.
    let e = scenario_error("line_arm3", |t| {
        t.replace(
            "direction = [-0.2, -0.3, -1.0]",
            "direction = [0.2, 0.3, 1.0]",
        )
    });
    assert!(
        e.contains("Assumption 2") && e.contains("feature.truth"),
        "{e}"
    );
}

#[test]
fn scenario_paths_are_relative_to_the_scenario_file() {
    let s = scenario("paper_angle");
    let urdf = s.urdf_path();
    assert!(urdf.starts_with(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios")));
    assert!(urdf.exists(), "{}", urdf.display());
    assert_eq!(s.robot_dof().unwrap(), 3);
    assert_eq!(scenario("points3_ur5").robot_dof().unwrap(), 6);
}

#[test]
fn camera_noise_is_seeded_and_reproducible() {
    let run = |seed: u64, std: f64| {
        let mut scn = scenario("point_arm3");
        every_step(&mut scn, 1e-3, 5.0, 10);
        scn.file.camera.noise_std = std;
        scn.file.camera.seed = seed;
        let (s, log) = run_builtin!(point, 3, &scn);
        assert_eq!(s.failure, None);
        (s.final_abs_error, log.theta(log.len() - 1).to_vec())
    };
    let a = run(1, 0.5);
    let b = run(1, 0.5);
    let c = run(2, 0.5);
    let clean = run(1, 0.0);
    assert_eq!(a, b, "same seed, same run");
    assert_ne!(a.1, c.1, "another seed, another run");
    // With 0.5 px noise (filtered by the arm's dynamics) the servo still converges, to
    // an error well above the noise-free run's.
    eprintln!(
        "final max|Δy|: noisy {:.3e} px, clean {:.3e} px",
        a.0, clean.0
    );
    assert!(
        a.0 < 2.0 && a.0 > 10.0 * clean.0,
        "noisy final error {} vs clean {}",
        a.0,
        clean.0
    );
    assert!(clean.0 < 1e-3, "noise-free final error {}", clean.0);
}

/// A run of any length logs in bounded memory (`duration = 1e9` s used to abort with a
/// 19 TB allocation): the log reserves at most its budget before the run, and a duration
/// whose step count cannot be represented is a clear error naming the field.
#[test]
fn huge_durations_are_bounded_or_refused() {
    let mut scn = scenario("point_arm3");
    scn.file.timing.duration = 1e9;
    let sim = build::<3>(&scn);
    let reserved = sim.log().reserved_bytes();
    assert!(
        reserved <= vs_sim::log::DEFAULT_LOG_BYTES + 4096,
        "{reserved} bytes reserved"
    );
    assert!(sim.log().max_rows() > 100_000, "{}", sim.log().max_rows());

    let e = scenario_error("point_arm3", |t| {
        t.replace("duration = ", "duration = 1e30 # ")
    });
    assert!(e.contains("duration") && e.contains("2^53"), "{e}");
}
