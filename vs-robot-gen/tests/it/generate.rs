//! The URDF entry points: `generate_module` (what `vs robot-gen` prints), `check`
//! (the traced functions against the runtime's generic algorithm) and their errors.

use std::path::{Path, PathBuf};

use vs_robot_gen::{
    chain_data, check, generate_module, spec_of, Error, CHECK_TOLERANCE, DEFAULT_GRAVITY, FUNCTIONS,
};

fn arm3() -> PathBuf {
    vs_robot_gen::reference::repo_root().join("reference/robots/arm3.urdf")
}

/// A chain with what the reference robots lack: a general joint axis, a prismatic
/// joint, a negative axis, rotated placements and inertial frames, off-diagonal
/// inertias, masses merged through fixed joints (shared with vs-cli's CLI tests).
const TRICKY: &str = include_str!("../data/tricky.urdf");

/// `text` written to a fresh file `name` in a scratch directory (removed on drop).
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str, name: &str, text: &str) -> (Self, PathBuf) {
        let dir = std::env::temp_dir().join(format!("vs_robot_gen_{tag}_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        (Scratch(dir), file)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn check_passes_on_a_general_chain() {
    let (_dir, urdf) = Scratch::new("tricky", "tricky.urdf", TRICKY);
    let report = check(&urdf, "cam", None).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = report.worst.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, FUNCTIONS);
    for (n, e) in &report.worst {
        assert!(*e <= CHECK_TOLERANCE, "{n}: {e:e}");
    }
    assert!(report.failures().is_empty());
    report.require().unwrap();
    let g = generate_module(&urdf, "cam", "tricky", None).unwrap_or_else(|e| panic!("{e}"));
    assert!(g
        .code
        .contains("pub const JOINT_NAMES: [&str; 3] = [\"j1\", \"j2\", \"j3\"];"));
    // j2 is prismatic: no trigonometry of q[1].
    assert!(!g.code.contains("sin_cos(q[1])"), "{}", g.code);
    assert_eq!(g.ops.len(), FUNCTIONS.len());
    let again = generate_module(&urdf, "cam", "tricky", None).unwrap();
    assert_eq!(g.code, again.code);
}

#[test]
fn a_failing_check_names_the_functions() {
    let report = vs_robot_gen::CheckReport {
        urdf: PathBuf::from("x.urdf"),
        worst: vec![
            ("mass_matrix", 1e-15),
            ("forward_dynamics", 1e-3),
            ("camera_pose", f64::NAN),
        ],
    };
    let failures: Vec<&str> = report.failures().iter().map(|(n, _)| *n).collect();
    assert_eq!(failures, ["forward_dynamics", "camera_pose"]);
    let e = report.require().unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, Error::Mismatch { .. }), "{msg}");
    assert!(
        msg.starts_with("x.urdf: the traced functions differ")
            && msg.contains("forward_dynamics 1.0e-3")
            && !msg.contains("mass_matrix"),
        "{msg}"
    );
}

#[test]
fn gravity_is_built_in_and_recorded() {
    let g = generate_module(&arm3(), "camera", "moon", Some([0.0, 0.0, -1.62])).unwrap();
    assert!(g
        .code
        .contains("pub const GRAVITY: [f64; 3] = [0.0, 0.0, -1.62];"));
    assert!(g.code.contains("--gravity 0.0,0.0,-1.62"));
    let d = generate_module(&arm3(), "camera", "arm3", None).unwrap();
    assert!(d
        .code
        .contains("pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];"));
    assert!(!d.code.contains("--gravity"));
    assert_eq!(
        chain_data(&arm3(), "camera", DEFAULT_GRAVITY)
            .unwrap()
            .gravity,
        DEFAULT_GRAVITY
    );
}

#[test]
fn spec_of_keeps_the_runtime_chain() {
    let d = chain_data(&arm3(), "camera", [0.0, -1.0, 0.0]).unwrap();
    let s = spec_of(&d);
    assert_eq!(
        (s.robot.as_str(), s.camera_frame.as_str()),
        (d.robot.as_str(), "camera")
    );
    assert_eq!(s.joints.len(), 3);
    assert_eq!(s.bodies.len(), 3);
    assert_eq!(s.gravity, [0.0, -1.0, 0.0]);
    for (j, jd) in s.joints.iter().zip(&d.joints) {
        assert_eq!((j.name.as_str(), j.axis), (jd.name.as_str(), jd.axis));
        assert_eq!(j.placement.translation, jd.translation);
    }
}

#[test]
fn errors_are_clear() {
    let e = generate_module(&arm3(), "camera", "3x", None).unwrap_err();
    assert!(
        matches!(e, Error::Name(_)) && e.to_string().contains("not a module name"),
        "{e}"
    );
    let e = generate_module(&arm3(), "nope", "a", None).unwrap_err();
    assert!(e.to_string().contains("camera frame 'nope'"), "{e}");
    let e = check(&arm3(), "nope", None).unwrap_err();
    assert!(matches!(e, Error::Robot(_)), "{e}");
    let e = generate_module(Path::new("/nonexistent/x.urdf"), "camera", "a", None).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/x.urdf"), "{e}");
    // A chain with no moving joint: a DOF error, not a panic.
    let (_dir, urdf) = Scratch::new(
        "fixed",
        "fixed.urdf",
        r#"<robot name="f"><link name="base"/><link name="camera"/>
           <joint name="j" type="fixed"><parent link="base"/><child link="camera"/></joint></robot>"#,
    );
    let e = generate_module(&urdf, "camera", "f", None).unwrap_err();
    assert!(
        matches!(e, Error::Dof { dof: 0, .. }) && e.to_string().contains("has 0 joints"),
        "{e}"
    );
}

/// A tree with locked joints: generated from the reduced model (the Panda with its
/// fingers locked, a 7-joint chain), checked against the generic algorithm; without the
/// locks the runtime's error (naming the finger and the option) comes through.
#[test]
fn locked_joints_reach_the_generator() {
    use vs_robot_gen::{
        chain_data_with_options, check_with_options, generate_module_with_options, UrdfOptions,
    };
    let panda = vs_robot_gen::reference::repo_root().join("reference/robots/panda.urdf");
    let fingers = UrdfOptions::new()
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02);
    let report =
        check_with_options(&panda, "camera", None, &fingers).unwrap_or_else(|e| panic!("{e}"));
    report.require().unwrap();
    let d = chain_data_with_options(&panda, "camera", DEFAULT_GRAVITY, &fingers).unwrap();
    assert_eq!(d.joints.len(), 7);
    // The fingers' 2 × 15 g are in the last body.
    let hand: f64 = d.bodies[6].mass;
    assert!((hand - (0.735522 + 0.73 + 0.03)).abs() < 1e-12, "{hand}");
    let g = generate_module_with_options(&panda, "camera", "panda7", None, &fingers).unwrap();
    assert!(g
        .code
        .contains("--lock panda_finger_joint1=0.02 --lock panda_finger_joint2=0.02"));
    for e in [
        generate_module(&panda, "camera", "panda7", None).unwrap_err(),
        check(&panda, "camera", None).unwrap_err(),
    ] {
        let text = e.to_string();
        assert!(
            matches!(&e, Error::Robot(r) if matches!(r.cause(), vs_runtime::robot::RobotError::BranchingTree { .. })),
            "{e:?}"
        );
        assert!(
            text.contains("locked_joints = { panda_finger_joint1 = 0.02 }"),
            "{text}"
        );
    }
    let bad = UrdfOptions::new().lock("panda_finger_joint9", 0.0);
    let e = generate_module_with_options(&panda, "camera", "p", None, &bad).unwrap_err();
    assert!(e.to_string().contains("panda_finger_joint9"), "{e}");
}
