//! `vs robot-gen`, the command's surface: it prints (or writes with `--out`) the
//! library's module, `--ops` and `--check` report on stderr, and bad input is a clear
//! error naming the flag. (That the checked-in `generated/src/robots/*.rs` are up to
//! date is tested by the generator crate, `vs-robot-gen/tests/reference.rs`.)
use crate::{vs_at_root as vs, ROOT};

/// The command prints what the library generates (`vs_robot_gen::generate_module`,
/// the checked-in modules' generator, whose own tests compare them with
/// `generated/src/robots/*.rs`), and `--out` writes the same bytes.
/// Every reference robot, the Panda with its fingers locked by `--lock`: `vs robot-gen`
/// prints what the library generates (the checked-in module).
#[test]
fn prints_every_reference_module_with_locks() {
    for r in vs_robot_gen::reference::ROBOTS {
        let mut args: Vec<String> = [
            "robot-gen",
            r.urdf,
            "--camera",
            r.camera_frame,
            "--name",
            r.name,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for (j, v) in r.locked_joints {
            args.push("--lock".into());
            args.push(format!("{j}={v}"));
        }
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, code, err) = vs(&a);
        assert!(ok, "{}: {err}", r.name);
        assert!(
            code == r.generate(std::path::Path::new(ROOT)).unwrap(),
            "{}: vs robot-gen differs from the library",
            r.name
        );
    }
    let (ok, _, err) = vs(&[
        "robot-gen",
        "reference/robots/panda.urdf",
        "--name",
        "p",
        "--lock",
        "panda_finger_joint1",
    ]);
    assert!(!ok && err.contains("JOINT=POSITION"), "{err}");
}

#[test]
fn prints_the_library_module() {
    let r = &vs_robot_gen::reference::ROBOTS[0];
    let args = [
        "robot-gen",
        r.urdf,
        "--camera",
        r.camera_frame,
        "--name",
        r.name,
    ];
    let (ok, code, err) = vs(&args);
    assert!(ok, "{err}");
    let root = std::path::Path::new(ROOT);
    assert!(
        code == r.generate(root).unwrap(),
        "vs robot-gen differs from the library"
    );
    let out = std::env::temp_dir().join(format!("vs_robot_gen_out_{}.rs", std::process::id()));
    let o = out.to_str().unwrap();
    let (ok, printed, err) = vs(&[&args[..], &["--out", o]].concat());
    assert!(ok && printed.is_empty(), "{err}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), code);
    let _ = std::fs::remove_file(&out);
}

#[test]
fn ops_and_errors() {
    let (ok, _, err) = vs(&[
        "robot-gen",
        "reference/robots/arm3.urdf",
        "--name",
        "arm3",
        "--ops",
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("forward_dynamics") && err.contains("sin_cos"),
        "{err}"
    );
    let (ok, _, err) = vs(&["robot-gen", "reference/robots/arm3.urdf", "--name", "3x"]);
    assert!(!ok && err.contains("--name"), "{err}");
    let (ok, _, err) = vs(&[
        "robot-gen",
        "reference/robots/arm3.urdf",
        "--name",
        "a",
        "--camera",
        "nope",
    ]);
    assert!(!ok && err.contains("camera frame 'nope'"), "{err}");
    let (ok, _, err) = vs(&[
        "robot-gen",
        "reference/robots/arm3.urdf",
        "--name",
        "a",
        "--gravity",
        "1,2",
    ]);
    assert!(!ok && err.contains("--gravity"), "{err}");
    // Another gravity is built in and recorded in the header's command.
    let (ok, code, err) = vs(&[
        "robot-gen",
        "reference/robots/arm3.urdf",
        "--name",
        "moon",
        "--gravity",
        "0,0,-1.62",
    ]);
    assert!(ok, "{err}");
    assert!(code.contains("pub const GRAVITY: [f64; 3] = [0.0, 0.0, -1.62];"));
    assert!(code.contains("--gravity 0.0,0.0,-1.62"));
}

/// A chain with what the reference robots lack: a general joint axis, a prismatic
/// joint, a negative axis, rotated placements and inertial frames, off-diagonal
/// inertias, masses merged through fixed joints; `--check` compares the traced
/// functions with the runtime's generic algorithm.
const TRICKY: &str = include_str!("../../../vs-robot-gen/tests/data/tricky.urdf");

#[test]
fn check_passes_on_a_general_chain() {
    let dir = std::env::temp_dir().join(format!("vs_robot_gen_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = dir.join("tricky.urdf");
    std::fs::write(&urdf, TRICKY).unwrap();
    let u = urdf.to_str().unwrap();
    let args = [
        "robot-gen",
        u,
        "--camera",
        "cam",
        "--name",
        "tricky",
        "--check",
        "--ops",
    ];
    let (ok, code, err) = vs(&args);
    assert!(ok, "{err}");
    assert_eq!(err.matches("check: ").count(), 8, "{err}");
    assert!(code.contains("pub const JOINT_NAMES: [&str; 3] = [\"j1\", \"j2\", \"j3\"];"));
    // j2 is prismatic: no trigonometry of q[1].
    assert!(!code.contains("sin_cos(q[1])"), "{code}");
    let (_, again, _) = vs(&args);
    assert_eq!(code, again);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--no-unsafe`: the library's module without the run-time FMA dispatch (no `unsafe`),
/// the flag recorded in the header's regeneration command.
#[test]
fn no_unsafe_prints_the_module_without_unsafe() {
    let (ok, code, err) = vs(&[
        "robot-gen",
        "reference/robots/arm3.urdf",
        "--name",
        "arm3",
        "--no-unsafe",
    ]);
    assert!(ok, "{err}");
    let lib = vs_robot_gen::generate_module_with(
        &std::path::Path::new(ROOT).join("reference/robots/arm3.urdf"),
        "camera",
        "arm3",
        None,
        &vs_robot_gen::UrdfOptions::default(),
        &vs_robot_gen::EmitOptions {
            runtime_dispatch: false,
        },
    )
    .unwrap();
    assert!(
        !code.contains("unsafe {") && !code.contains("unsafe_code"),
        "{code}"
    );
    assert!(code.contains("--name arm3 --no-unsafe`"), "{code}");
    // the same module as the library's, but for the URDF path in the header
    let body = |c: &str| c[c.find("#![allow").unwrap()..].to_string();
    assert_eq!(body(&code), body(&lib.code));
}
