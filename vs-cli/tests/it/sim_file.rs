//! `vs sim` and `vs sweep` on a feature file that is not a built-in (generated at load
//! time, run by the register-machine programs of `vs_load`), and the errors of the
//! `[feature]` table and of the geometry.
use std::path::{Path, PathBuf};

use crate::{vs_at_root as vs, ROOT};

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vs-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn sim_runs_a_feature_file_and_converges() {
    let out = tmp("midpoint");
    let (ok, stdout, err) = vs(&[
        "sim",
        "scenarios/midpoint_arm3.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("feature midpoint"), "{stdout}");
    let s = summary(&out);
    assert_eq!(s["feature"], "midpoint");
    assert_eq!(s["converged"], true, "{s}");
    assert!(s["final_abs_error"].as_f64().unwrap() < 1e-3, "{s}");
    assert!(out.join("image_error.png").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

/// The same feature compiled (the built-in `point` has the same definition as a file
/// copy of it): the loaded programs give the same run, bit for bit.
#[test]
fn a_file_copy_of_a_builtin_runs_exactly_like_the_builtin() {
    let dir = tmp("copy");
    std::fs::copy(
        Path::new(ROOT).join("features/point.vs"),
        dir.join("point.vs"),
    )
    .unwrap();
    let scn = std::fs::read_to_string(Path::new(ROOT).join("scenarios/point_arm3.toml"))
        .unwrap()
        .replace(
            "urdf = \"../reference/robots/arm3.urdf\"",
            &format!(
                "urdf = \"{}/reference/robots/arm3.urdf\"",
                ROOT.replace('\\', "/")
            ),
        )
        .replace("name = \"point\"", "file = \"point.vs\"")
        .replace("duration = 8.0", "duration = 1.0");
    std::fs::write(dir.join("file.toml"), &scn).unwrap();
    let builtin = scn.replace("file = \"point.vs\"", "name = \"point\"");
    std::fs::write(dir.join("builtin.toml"), builtin).unwrap();
    for which in ["file", "builtin"] {
        let (ok, _, err) = vs(&[
            "sim",
            dir.join(format!("{which}.toml")).to_str().unwrap(),
            "--out",
            dir.join(which).to_str().unwrap(),
        ]);
        assert!(ok, "{which}: {err}");
    }
    let a = std::fs::read_to_string(dir.join("file/log.csv")).unwrap();
    let b = std::fs::read_to_string(dir.join("builtin/log.csv")).unwrap();
    assert!(a.lines().count() > 50);
    assert_eq!(
        a, b,
        "the loaded feature's log differs from the compiled one's"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sweep_runs_a_feature_file() {
    let out = tmp("sweep");
    let (ok, _, err) = vs(&[
        "sweep",
        "scenarios/midpoint_arm3.toml",
        "--gamma",
        "0.05,0.1",
        "--duration",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(std::fs::read_dir(&out).unwrap().count() > 0);
    std::fs::remove_dir_all(&out).unwrap();
}

/// The suggested `[gains]` block is what ran: a per-joint K1 that was not swept is
/// printed as the scenario's list, not as its first entry.
#[test]
fn sweep_suggests_the_gains_that_ran() {
    let out = tmp("sweep-k1");
    let (ok, stdout, err) = vs(&[
        "sweep",
        "scenarios/points3_ur5.toml",
        "--gamma",
        "100,50",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("fastest: settles"), "{stdout}");
    assert!(
        stdout.contains("k1 = [5e0, 5e0, 5e0, 2e1, 2e1, 2e1]"),
        "{stdout}"
    );
    assert!(
        stdout.contains("gamma = 1e2") && stdout.contains("b = 2e-3"),
        "{stdout}"
    );
    assert!(stdout.contains("K1 is not swept"), "{stdout}");
    // and the block parses back as the scenario's gains
    let block: String = stdout
        .lines()
        .skip_while(|l| !l.contains("[gains]"))
        .take(5)
        .map(|l| l.trim().to_string() + "\n")
        .collect();
    let v: toml_like::Gains = toml_like::parse(&block);
    assert_eq!(v.k1, vec![5.0, 5.0, 5.0, 20.0, 20.0, 20.0]);
    std::fs::remove_dir_all(&out).unwrap();
}

/// Under 0.5 px of pixel noise no run stays within 1 % of a 2.3 px error, so before the
/// noise-aware band a noisy sweep reported nothing converged and could not rank gains:
/// now runs settle into the band (the measurement noise's RMS, stated) and ITAE ranks
/// them all.
#[test]
fn a_noisy_sweep_settles_into_the_noise_band_and_ranks_by_itae() {
    let base = Path::new(ROOT).join("scenarios");
    let text = std::fs::read_to_string(base.join("distance_arm3.toml"))
        .unwrap()
        .replacen("[camera]\n", "[camera]\nnoise_std = 0.5\n", 1);
    let path = base.join(format!("_test_noisy_{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let out = tmp("sweep-noisy");
    let (ok, stdout, err) = vs(&[
        "sweep",
        path.to_str().unwrap(),
        "--gamma",
        "0.1,1",
        "--b",
        "1e-3",
        "--out",
        out.to_str().unwrap(),
    ]);
    std::fs::remove_file(&path).unwrap();
    assert!(ok, "{err}");
    assert!(
        stdout.contains("fastest: settles into its band (7.1"),
        "{stdout}"
    );
    assert!(stdout.contains("smallest ITAE:"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert!(
        csv.starts_with("b,gamma,k1,k3,converged,time_to_band,settling_band,itae,"),
        "{csv}"
    );
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let runs = js.as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert!(runs.iter().any(|r| r["converged"] == true), "{js}");
    for r in runs {
        // the band is the noise on y (√2 × 0.5 px for a distance), not 1 % of 2.3 px
        let band = r["settling_band"].as_f64().unwrap();
        assert!((band - 0.707).abs() < 0.05, "{band}");
        assert!(r["itae"].as_f64().unwrap() > 0.0);
    }
    std::fs::remove_dir_all(&out).unwrap();
}

/// A tiny reader of the printed `[gains]` block (`key = number` or `key = [numbers]`).
mod toml_like {
    pub struct Gains {
        pub k1: Vec<f64>,
    }
    pub fn parse(block: &str) -> Gains {
        let line = block.lines().find(|l| l.starts_with("k1 =")).unwrap();
        let v = line
            .trim_start_matches("k1 =")
            .trim()
            .trim_matches(['[', ']']);
        Gains {
            k1: v.split(',').map(|x| x.trim().parse().unwrap()).collect(),
        }
    }
}

/// Writes `scenarios/point_arm3.toml` edited by `edit` next to the real scenarios (so that
/// relative paths resolve) under a unique name, runs `vs sim` on it, returns stderr and
/// checks that it failed, named the file and wrote nothing.
fn sim_error(tag: &str, edit: impl Fn(&str) -> String) -> String {
    let base = Path::new(ROOT).join("scenarios");
    let text = std::fs::read_to_string(base.join("point_arm3.toml")).unwrap();
    let name = format!("_test_{tag}_{}.toml", std::process::id());
    let path = base.join(&name);
    std::fs::write(&path, edit(&text)).unwrap();
    let out = std::env::temp_dir().join(format!("vs-cli-err-{tag}-{}", std::process::id()));
    let (ok, _, err) = vs(&[
        "sim",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    std::fs::remove_file(&path).unwrap();
    assert!(!ok, "{tag}: accepted");
    assert!(
        err.contains(&name),
        "{tag}: does not name the scenario: {err}"
    );
    assert!(!out.exists(), "{tag}: wrote {}", out.display());
    assert!(!err.contains("panicked"), "{tag}: {err}");
    err
}

#[test]
fn feature_table_errors() {
    let e = sim_error("both", |t| {
        t.replace("name = \"point\"", "name = \"point\"\nfile = \"x.vs\"")
    });
    assert!(e.contains("not both"), "{e}");
    let e = sim_error("neither", |t| t.replace("name = \"point\"\n", ""));
    assert!(e.contains("missing `name`") && e.contains("`file`"), "{e}");
    let e = sim_error("nofile", |t| {
        t.replace("name = \"point\"", "file = \"no_such_feature.vs\"")
    });
    assert!(
        e.contains("feature.file") && e.contains("no_such_feature.vs"),
        "{e}"
    );
    let e = sim_error("unknown", |t| {
        t.replace("name = \"point\"", "name = \"pointt\"")
    });
    assert!(
        e.contains("unknown feature `pointt`") && e.contains("points3"),
        "{e}"
    );
}

#[test]
fn a_feature_file_that_does_not_parse_gives_the_dsl_location() {
    let dir = Path::new(ROOT).join("scenarios");
    let vsname = format!("_test_bad_{}.vs", std::process::id());
    std::fs::write(
        dir.join(&vsname),
        "/// Broken.\nfeature broken {\n    param x: point;\n    output y = cam(x).z +;\n}\n",
    )
    .unwrap();
    let e = sim_error("badvs", |t| {
        t.replace("name = \"point\"", &format!("file = \"{vsname}\""))
    });
    std::fs::remove_file(dir.join(&vsname)).unwrap();
    assert!(e.contains("feature.file"), "{e}");
    assert!(e.contains(&format!("{vsname}:4:")), "no file:line:col: {e}");
}

#[test]
fn a_feature_with_more_rows_than_joints_is_refused() {
    // points3 has m = 6 rows; arm3 has 3 joints (Theorem 1 needs m ≤ n)
    let e = sim_error("rows", |t| {
        t.replace("name = \"point\"", "name = \"points3\"").replace(
            "truth = { x = [1.35, 0.08, -0.15] }",
            "truth = { x1 = [1.3, 0.0, 0.0], x2 = [1.3, 0.1, 0.0], x3 = [1.3, 0.0, 0.1] }",
        )
    });
    assert!(e.contains("m ≤ n") && e.contains("3 joints"), "{e}");
}

#[test]
fn geometry_that_is_not_a_value_of_its_kind_is_refused() {
    // a line scenario: u·m ≠ 0, u = 0
    let line = std::fs::read_to_string(Path::new(ROOT).join("scenarios/line_arm3.toml")).unwrap();
    let base = Path::new(ROOT).join("scenarios");
    let (k, _) = line
        .lines()
        .enumerate()
        .find(|(_, l)| l.starts_with("truth"))
        .expect("a truth line");
    for (tag, value, want) in [
        ("pl", "[1.0, 0.0, 0.0, 0.5, 0.2, 0.0]", "not a Plücker line"),
        ("u0", "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]", "non-zero direction"),
        (
            "nan",
            "[1.0, 0.0, 0.0, 0.0, nan, 0.0]",
            "not a finite number",
        ),
    ] {
        let mut lines: Vec<String> = line.lines().map(str::to_string).collect();
        let param = lines[k]
            .split('{')
            .nth(1)
            .and_then(|s| s.split('=').next())
            .unwrap()
            .trim()
            .to_string();
        lines[k] = format!("truth = {{ {param} = {value} }}");
        let name = format!("_test_geo_{tag}_{}.toml", std::process::id());
        std::fs::write(base.join(&name), lines.join("\n")).unwrap();
        let (ok, _, err) = vs(&[
            "sim",
            base.join(&name).to_str().unwrap(),
            "--out",
            "/nonexistent/x",
        ]);
        std::fs::remove_file(base.join(&name)).unwrap();
        assert!(!ok, "{tag}");
        assert!(
            err.contains(&format!("feature.truth.{param}")) && err.contains(want),
            "{tag}: {err}"
        );
    }
    // a zero direction (angle: two directions)
    let e = sim_error("dir0", |t| {
        t.replace("name = \"point\"", "name = \"angle\"").replace(
            "truth = { x = [1.35, 0.08, -0.15] }\ninitial = { x = [1.25, 0.0, -0.1] }",
            "truth = { u1 = [0.0, 0.0, 0.0], u2 = [0.0, 0.0, 1.0] }\ninitial = { u1 = [0.6, 0.6, 0.6], u2 = [0.8, 0.6, 0.1] }",
        )
    });
    assert!(
        e.contains("feature.truth.u1") && e.contains("non-zero"),
        "{e}"
    );
}

/// The Panda (7 joints, fingers locked by the scenario) with the built-in points3 and with
/// the midpoint feature file: both converge, with the generated Panda dynamics.
#[test]
fn panda_runs_a_builtin_and_a_feature_file() {
    let scn =
        std::fs::read_to_string(Path::new(ROOT).join("scenarios/points3_panda.toml")).unwrap();
    let file = scn
        .replace(
            "name = \"points3\"",
            "file = \"../examples/user_feature/features/midpoint.vs\"",
        )
        .replace(
            "truth = { x1 = [0.40, 0.03, 0.1], x2 = [0.33, -0.05, 0.1], x3 = [0.30, 0.06, 0.12] }",
            "truth = { a = [0.40, 0.03, 0.1], b = [0.33, -0.05, 0.12] }",
        )
        .replace(
            "initial = { x1 = [0.43, 0.05, 0.15], x2 = [0.30, -0.08, 0.05], x3 = [0.35, 0.1, 0.16] }",
            "initial = { a = [0.43, 0.05, 0.15], b = [0.30, -0.08, 0.05] }",
        );
    assert_ne!(file, scn);
    let base = Path::new(ROOT).join("scenarios");
    let tmp_scn = base.join(format!("_test_panda_mid_{}.toml", std::process::id()));
    std::fs::write(&tmp_scn, file).unwrap();
    for (tag, path, feature) in [
        ("builtin", base.join("points3_panda.toml"), "points3"),
        ("file", tmp_scn.clone(), "midpoint"),
    ] {
        let out = tmp(&format!("panda-{tag}"));
        let (ok, _, err) = vs(&[
            "sim",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{tag}: {err}");
        let s = summary(&out);
        assert_eq!(s["feature"], feature);
        assert_eq!(s["converged"], true, "{tag}: {s}");
        assert_eq!(s["dynamics"]["model"], "panda", "{tag}: {s}");
        std::fs::remove_dir_all(&out).unwrap();
    }
    std::fs::remove_file(&tmp_scn).unwrap();
    // without the locked fingers the tree is refused, naming a finger and the fix
    let e = sim_error("unlocked", |_| {
        scn.replace(
            "locked_joints = { panda_finger_joint1 = 0.02, panda_finger_joint2 = 0.02 }\n",
            "",
        )
    });
    assert!(
        e.contains("panda_finger_joint") && e.contains("locked_joints"),
        "{e}"
    );
    // a locked joint that does not exist, or outside its limits
    let e = sim_error("nosuchjoint", |_| {
        scn.replace("panda_finger_joint2 = 0.02", "panda_finger_joint3 = 0.02")
    });
    assert!(e.contains("panda_finger_joint3"), "{e}");
    let e = sim_error("limits", |_| {
        scn.replace("panda_finger_joint2 = 0.02", "panda_finger_joint2 = 0.5")
    });
    assert!(
        e.contains("panda_finger_joint2") && e.contains("limit"),
        "{e}"
    );
}

/// A 1-joint chain (a camera on a pan joint looking at a point 1 m ahead) with a 1-row
/// feature file (the point's u): `vs sim` runs it (generic dynamics) and converges; a
/// 2-row feature on it is refused (Theorem 1: m ≤ n).
#[test]
fn one_joint_chain_runs_and_checks_theorem_1() {
    let dir = tmp("one");
    let urdf = r#"<robot name="pan">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="head"><inertial><origin xyz="0.05 0 0"/><mass value="0.5"/><inertia ixx="0.001" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="camera"/>
  <joint name="pan" type="revolute"><parent link="base"/><child link="head"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="3"/></joint>
  <joint name="cam" type="fixed"><parent link="head"/><child link="camera"/><origin xyz="0.05 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/></joint>
</robot>"#;
    std::fs::write(dir.join("pan.urdf"), urdf).unwrap();
    // a 1-row feature of one point: its u coordinate
    std::fs::write(
        dir.join("u.vs"),
        "/// Horizontal image coordinate of a point (pixels).\nfeature u {\n    param x: point;\n    let c = cam(x);\n    output u = proj(c).x / c.z;\n}\n",
    )
    .unwrap();
    let scn = String::from(
        r#"[robot]
urdf = "pan.urdf"
q0 = [0.15]
armature = 0.01
[camera]
fu = 800.0
fv = 800.0
u0 = 320.0
v0 = 240.0
width = 640
height = 480
rate = 100.0
[feature]
file = "u.vs"
truth = { x = [1.0, 0.0, 0.0] }
initial = { x = [0.8, 0.1, 0.05] }
[desired]
q = [0.0]
[gains]
k1 = 0.05
b = 1e-5
k3 = 1e-4
gamma = 1.0
[timing]
dt = 0.001
controller_period = 0.001
duration = 6.0
"#,
    );
    std::fs::write(dir.join("one.toml"), &scn).unwrap();
    let out = dir.join("out");
    let (ok, _, err) = vs(&[
        "sim",
        dir.join("one.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let s = summary(&out);
    assert_eq!(s["converged"], true, "{s}");
    // a 2-row feature on 1 joint: m > n
    std::fs::write(
        dir.join("two.toml"),
        scn.replace("file = \"u.vs\"", "name = \"point\""),
    )
    .unwrap();
    let (ok, _, err) = vs(&[
        "sim",
        dir.join("two.toml").to_str().unwrap(),
        "--out",
        dir.join("o2").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("m ≤ n"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `vs sweep` on the image pipeline (the paper's experiment on camera images), with
/// dropped frames: the sweep's table and files say which pipeline ran, how many frames
/// had no measurement and how long the robot was held.
#[test]
fn a_sweep_runs_the_image_pipeline_under_faults() {
    let base = Path::new(ROOT).join("scenarios");
    let text = std::fs::read_to_string(base.join("paper_angle_camera.toml")).unwrap()
        + "\n[faults]\ndrop_probability = 0.05\ndrop_burst = 3\n";
    let path = base.join(format!("_test_faults_{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let out = tmp("sweep-image");
    let (ok, stdout, err) = vs(&[
        "sweep",
        path.to_str().unwrap(),
        "--k1",
        "0.7",
        "--b",
        "2e8,3e8",
        "--duration",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    std::fs::remove_file(&path).unwrap();
    assert!(ok, "{err}");
    assert!(stdout.contains("held "), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .contains(",pipeline,missing_frames,held_seconds,held_at_end,"),
        "{csv}"
    );
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let runs = js.as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for r in runs {
        assert_eq!(r["pipeline"], "image", "{r}");
        assert!(r["held_seconds"].as_f64().unwrap() > 0.0, "{r}");
    }
    assert!(runs.iter().any(|r| r["converged"] == true), "{js}");
    std::fs::remove_dir_all(&out).unwrap();
}
