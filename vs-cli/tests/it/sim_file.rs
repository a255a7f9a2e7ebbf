//! `vs sim` and `vs sweep` on a feature file that is not a built-in (generated at load
//! time, run by the register-machine programs of `vs_load`), and the errors of the
//! `[feature]` table and of the geometry.
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn vs(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_vs"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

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
