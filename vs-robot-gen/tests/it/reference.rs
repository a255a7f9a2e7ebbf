//! The checked-in modules `generated/src/robots/*.rs` are byte for byte what the
//! library generates for `reference/robots/*.urdf` (the bindgen / prost "checked-in
//! output" pattern), generation is deterministic, and `reference::regenerate` rewrites
//! exactly the stale files.

use std::path::{Path, PathBuf};

use vs_robot_gen::reference::{self, ReferenceRobot, ROBOTS};

const REGENERATE: &str = "cargo run -p vs-robot-gen --example regenerate";

fn check_checked_in(r: &ReferenceRobot) {
    let root = reference::repo_root();
    let code = r.generate(&root).unwrap_or_else(|e| panic!("{e}"));
    let again = r.generate(&root).unwrap_or_else(|e| panic!("{e}"));
    assert!(code == again, "{}: two generations differ", r.name);
    let committed = std::fs::read_to_string(root.join(r.output)).unwrap_or_default();
    assert!(
        committed == code,
        "{} is out of date with {} or the generator; regenerate it with\n  {REGENERATE}",
        r.output,
        r.urdf
    );
    assert!(r.is_up_to_date(&root).unwrap());
}

#[test]
fn arm3_module_is_up_to_date() {
    check_checked_in(&ROBOTS[0]);
}

#[test]
fn ur5_module_is_up_to_date() {
    check_checked_in(&ROBOTS[1]);
}

#[test]
fn panda_module_is_up_to_date() {
    check_checked_in(&ROBOTS[2]);
}

#[test]
fn the_reference_list_matches_the_checked_in_modules() {
    let names: Vec<&str> = ROBOTS.iter().map(|r| r.name).collect();
    assert_eq!(names, ["arm3", "ur5", "panda"]);
    for r in ROBOTS {
        assert_eq!(r.urdf, format!("reference/robots/{}.urdf", r.name));
        assert_eq!(r.output, format!("generated/src/robots/{}.rs", r.name));
        assert_eq!(r.camera_frame, "camera");
    }
    // The header records the command with repository-relative paths.
    let code = ROBOTS[0].generate(&reference::repo_root()).unwrap();
    assert!(
        code.contains("`vs robot-gen reference/robots/arm3.urdf --camera camera --name arm3`"),
        "{}",
        &code[..400.min(code.len())]
    );
    // The Panda is generated from the reduced model: fingers locked, 7 joints.
    assert_eq!(
        ROBOTS[2].locked_joints,
        [("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)]
    );
    let code = ROBOTS[2].generate(&reference::repo_root()).unwrap();
    assert!(
        code.contains(
            "`vs robot-gen reference/robots/panda.urdf --camera camera --name panda \
             --lock panda_finger_joint1=0.02 --lock panda_finger_joint2=0.02`"
        ) && code.contains("pub const DOF: usize = 7;"),
        "{}",
        &code[..600.min(code.len())]
    );
}

/// A scratch repository with the reference URDFs and an empty `generated/src/robots`.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vs_robot_gen_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("reference/robots")).unwrap();
    std::fs::create_dir_all(dir.join("generated/src/robots")).unwrap();
    let root = reference::repo_root();
    for r in ROBOTS {
        std::fs::copy(root.join(r.urdf), dir.join(r.urdf)).unwrap();
    }
    dir
}

fn names(rs: &[ReferenceRobot]) -> Vec<&'static str> {
    rs.iter().map(|r| r.name).collect()
}

#[test]
fn regenerate_rewrites_exactly_the_stale_files() {
    let dir = scratch("regen");
    let root: &Path = &dir;
    // Nothing generated yet: everything is stale, and a check writes nothing.
    assert_eq!(
        names(&reference::stale(root).unwrap()),
        ["arm3", "ur5", "panda"]
    );
    assert!(!reference::is_up_to_date(root).unwrap());
    assert!(!root.join(ROBOTS[0].output).exists());
    assert_eq!(
        names(&reference::regenerate(root).unwrap()),
        ["arm3", "ur5", "panda"]
    );
    assert!(reference::is_up_to_date(root).unwrap());
    // The files are those of the repository (paths in the header are relative).
    let here = reference::repo_root();
    for r in ROBOTS {
        assert_eq!(
            std::fs::read(root.join(r.output)).unwrap(),
            r.generate(&here).unwrap().into_bytes()
        );
    }
    // Up to date: nothing written.
    assert!(reference::regenerate(root).unwrap().is_empty());
    // One file edited by hand: only it is stale and rewritten.
    let ur5 = root.join(ROBOTS[1].output);
    let mut text = std::fs::read_to_string(&ur5).unwrap();
    text.push_str("// edited\n");
    std::fs::write(&ur5, text).unwrap();
    assert_eq!(names(&reference::stale(root).unwrap()), ["ur5"]);
    assert_eq!(names(&reference::regenerate(root).unwrap()), ["ur5"]);
    assert!(reference::is_up_to_date(root).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn regenerate_without_urdf_is_an_error_and_writes_nothing() {
    let dir = scratch("nourdf");
    std::fs::remove_file(dir.join(ROBOTS[1].urdf)).unwrap();
    let e = reference::regenerate(&dir).unwrap_err();
    assert!(e.to_string().contains("ur5.urdf"), "{e}");
    // arm3 generated fine but is not written either: all or nothing.
    assert!(!dir.join(ROBOTS[0].output).exists());
    let _ = std::fs::remove_dir_all(&dir);
}
