//! The `vs` binary end to end: inspect, eval (interpreter against the
//! compiled generated code), and clear errors with a non-zero exit.
use std::io::Write;
use std::process::{Command, Stdio};

fn vs(args: &[&str], stdin: &str) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_vs"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn inspect_json_has_the_documented_fields() {
    let (ok, out, err) = vs(&["inspect", "angle", "--json"], "");
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["name"], "angle");
    assert_eq!(v["m"], 1);
    assert_eq!(v["theta_dim"], 9);
    assert_eq!(v["theta"].as_array().unwrap().len(), 9);
    assert_eq!(v["measured"].as_array().unwrap().len(), 2);
    for f in [
        "observe",
        "theta_of",
        "z_hat",
        "a_c",
        "dz_dxi",
        "y_c",
        "w_zeta",
        "from_image",
    ] {
        assert!(v["ops"][f]["mul"].is_u64(), "{f} missing in {out}");
    }
    assert!(v["not_image"].is_null(), "{out}");
    let (ok, out, _) = vs(&["inspect", "area_paper"], "");
    assert!(ok);
    assert!(out.contains("dim θ = 159 monomials"), "{out}");
    assert!(out.contains("measurable in images: yes"), "{out}");
    // a depth ratio is not measurable in images, and inspect says why
    let path = std::env::temp_dir().join(format!("vs-cli-ratio-{}.vs", std::process::id()));
    std::fs::write(
        &path,
        "feature ratio { param x1: point; param x2: point; output y = cam(x1).z / cam(x2).z; }\n",
    )
    .unwrap();
    let (ok, out, err) = vs(&["inspect", path.to_str().unwrap()], "");
    std::fs::remove_file(&path).unwrap();
    assert!(ok, "{err}");
    assert!(
        out.contains("measurable in images: no: `y` is not an image quantity: it changes with the depth of `x1`"),
        "{out}"
    );
}

const R: [[f64; 3]; 3] = [[0.0, -0.6, 0.8], [-1.0, 0.0, 0.0], [0.0, -0.8, -0.6]];
const T: [f64; 3] = [0.2, 0.1, 0.9];
const K: [[f64; 3]; 3] = [[820.0, 0.3, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]];

fn case(feature: &str, params: &str, params_hat: &str, m: usize) -> String {
    let y_d = vec![0.1; m];
    let b = vec![2.0; m];
    format!(
        r#"{{"feature": "{feature}", "R": {R:?}, "t": {T:?}, "K": {K:?}, "params": {params}, "params_hat": {params_hat},
           "y_d": {y_d:?}, "twist": [0.1, -0.2, 0.05, 0.3, 0.1, -0.2], "B": {b:?}}}"#
    )
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn eval_matches_the_compiled_generated_code() {
    use vs_generated::angle as f;
    let u1 = [0.3, 0.9, 0.2];
    let u2 = [-0.7, 0.1, 0.6];
    let h1 = [0.6, 0.6, 0.6];
    let h2 = [0.8, 0.6, 0.1];
    let input = case(
        "angle",
        &format!(r#"{{"u1": {u1:?}, "u2": {u2:?}}}"#),
        &format!(r#"{{"u1": {h1:?}, "u2": {h2:?}}}"#),
        1,
    );
    let (ok, out, err) = vs(&["eval"], &input);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let lam = [u1[0], u1[1], u1[2], u2[0], u2[1], u2[2]];
    let lam_hat = [h1[0], h1[1], h1[2], h2[0], h2[1], h2[2]];
    let o = f::observe(&R, &T, &K, &lam);
    let c = vs_runtime::feature::c_of(&R, &T);
    let th = f::theta_of(&lam);
    let thh = f::theta_of(&lam_hat);
    assert!(close(v["y"][0].as_f64().unwrap(), o.y[0]));
    assert!(close(v["z"][0].as_f64().unwrap(), o.z[0]));
    assert!(close(
        v["z_hat"][0].as_f64().unwrap(),
        f::z_hat(&R, &c, &K, &o.s, &thh)[0]
    ));
    let ac = f::a_c(&R, &c, &K, &o.s, &o.y, &th);
    let ach = f::a_c(&R, &c, &K, &o.s, &o.y, &thh);
    let dzh = f::dz_dxi(&R, &c, &K, &o.s, &thh);
    for j in 0..6 {
        assert!(close(v["A_c"][0][j].as_f64().unwrap(), ac[0][j]), "A_c {j}");
        assert!(
            close(v["A_c_hat"][0][j].as_f64().unwrap(), ach[0][j]),
            "A_c_hat {j}"
        );
        assert!(
            close(v["dz_hat"][0][j].as_f64().unwrap(), dzh[0][j]),
            "dz_hat {j}"
        );
    }
    let dy = [o.y[0] - 0.1];
    let yc = f::y_c(&R, &c, &K, &o.s, &o.y, &dy, &[2.0]);
    for j in 0..6 {
        let want: f64 = (0..9).map(|k| yc[j][k] * (thh[k] - th[k])).sum();
        assert!(
            close(v["Yc_dtheta"][j].as_f64().unwrap(), want),
            "Yc_dtheta {j}"
        );
    }
    let (w, z) = f::w_zeta(&R, &c, &K, &o.s, &o.y);
    let e: f64 = (0..9).map(|k| w[0][k] * thh[k]).sum::<f64>() + z[0];
    assert!(close(v["e"][0].as_f64().unwrap(), e));
    assert_eq!(v["theta_dim"], 9);
}

#[test]
fn eval_works_for_a_user_feature_file() {
    let input = case(
        "examples/user_feature/features/midpoint.vs",
        r#"{"a": [0.5, 0.2, 0.3], "b": [0.1, 0.4, 0.2]}"#,
        r#"{"a": [0.5, 0.2, 0.3], "b": [0.1, 0.4, 0.2]}"#,
        2,
    );
    let (ok, out, err) = vs(&["eval"], &input);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["theta_dim"], 15);
    // θ̂ = θ: e = 0 and Y_c (θ̂ − θ) = 0
    for i in 0..2 {
        assert!(v["e"][i].as_f64().unwrap().abs() < 1e-9, "{out}");
    }
    assert!(v["Yc_dtheta"]
        .as_array()
        .unwrap()
        .iter()
        .all(|x| x.as_f64().unwrap().abs() < 1e-9));
}

#[test]
fn bad_input_gets_a_clear_error_and_nonzero_exit() {
    let (ok, _, err) = vs(&["eval"], "{not json");
    assert!(!ok);
    assert!(
        err.contains("bad eval case") && err.contains("line 1"),
        "{err}"
    );
    let (ok, _, err) = vs(
        &["eval"],
        &case(
            "angle",
            r#"{"u1": [1,0,0], "w": [0,1,0]}"#,
            r#"{"u1": [1,0,0], "u2": [0,1,0]}"#,
            1,
        ),
    );
    assert!(!ok);
    assert!(
        err.contains("no parameter `w`") && err.contains("u1, u2"),
        "{err}"
    );
    let (ok, _, err) = vs(
        &["eval"],
        &case(
            "angle",
            r#"{"u1": [1,0], "u2": [0,1,0]}"#,
            r#"{"u1": [1,0,0], "u2": [0,1,0]}"#,
            1,
        ),
    );
    assert!(!ok);
    assert!(err.contains("needs 3"), "{err}");
    let (ok, _, err) = vs(&["eval"], &case("nosuch", "{}", "{}", 1));
    assert!(!ok);
    assert!(err.contains("neither a built-in"), "{err}");
    let (ok, _, err) = vs(
        &["eval"],
        &case(
            "angle",
            r#"{"u1": [1,0,0], "u2": [0,1,0]}"#,
            r#"{"u1": [1,0,0], "u2": [0,1,0]}"#,
            2,
        ),
    );
    assert!(!ok);
    assert!(err.contains("m = 1"), "{err}");
    let (ok, _, err) = vs(&["inspect", "vs-derive/Cargo.toml"], "");
    assert!(!ok);
    assert!(err.contains("Cargo.toml:"), "{err}");
    // geometry that is not a value of its kind: a zero line, a non-Plücker line, a zero
    // direction (each names the parameter; no `null` in the output)
    for (feature, params, want) in [
        ("line", r#"{"l": [0,0,0,0,0,0]}"#, "params.l"),
        ("line", r#"{"l": [1,0,0,0.5,0.2,0]}"#, "Plücker"),
        ("angle", r#"{"u1": [0,0,0], "u2": [0,1,0]}"#, "params.u1"),
    ] {
        let m = if feature == "line" { 2 } else { 1 };
        let hat = if feature == "line" {
            r#"{"l": [1,0,0,0,0,1]}"#
        } else {
            r#"{"u1": [1,0,0], "u2": [0,1,0]}"#
        };
        let (ok, out, err) = vs(&["eval"], &case(feature, params, hat, m));
        assert!(!ok, "{feature} {params}: accepted: {out}");
        assert!(err.contains(want), "{feature} {params}: {err}");
    }
}

/// Condition iii) of §IV.C measured (DESIGN §4): exact structural rank, the generic
/// rank of the stacked W (full for point and distance, the scale ambiguity for line
/// and angle, structural null spaces for centroid and area_det), the reduced
/// dimension, and the relations printed for the user.
#[test]
fn identifiability_report() {
    // (feature, raw dim, structural rank (exact, then on rotations), generic rank, scale)
    for (f, dim, structural, generic, scale) in [
        ("point", 3, 3, 3, false),
        ("distance", 15, 15, 15, false),
        ("line", 6, 6, 5, true),
        ("angle", 9, 9, 8, true),
        ("angle_persp", 36, 35, 34, true),
        ("centroid", 63, 19, 19, false),
        ("area_det", 63, 23, 23, false),
    ] {
        let (ok, out, err) = vs(
            &[
                "inspect",
                f,
                "--json",
                "--identifiability",
                "--images",
                "120",
            ],
            "",
        );
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["theta_dim"], dim, "{f}");
        assert_eq!(v["structural_rank"], structural, "{f}: {out}");
        assert_eq!(v["generic_rank"], generic, "{f}: {out}");
        assert_eq!(v["scale_ambiguity"], scale, "{f}: {out}");
        assert_eq!(v["reduced_dim"], structural, "{f}: {out}");
        assert_eq!(
            v["generated_dim"], structural,
            "{f}: the default is the reduced form"
        );
        let needed = v["images_needed"].as_u64().unwrap();
        assert!((1..=120).contains(&needed), "{f}: {out}");
        // the rank after `images_needed` images is the final one, and not before
        let by = v["identifiability"]["rank_by_images"].as_array().unwrap();
        assert_eq!(by[needed as usize - 1], generic, "{f}");
        if needed > 1 {
            assert!(by[needed as usize - 2].as_u64().unwrap() < generic, "{f}");
        }
        assert_eq!(
            v["identifiability"]["dependent"].as_array().unwrap().len(),
            dim - structural,
            "{f}"
        );
    }
    let (ok, out, err) = vs(&["inspect", "centroid", "--identifiability"], "");
    assert!(ok, "{err}");
    assert!(
        out.contains("structural, exact (free R, c, K, s): rank 19 of 63"),
        "{out}"
    );
    assert!(
        out.contains("C[x2.x] = C[x1.x]") && out.contains("C[x1.y*x2.x*x3.x] = C[x1.x*x2.x*x3.y]"),
        "{out}"
    );
    let (ok, out, err) = vs(
        &[
            "inspect",
            "area_paper",
            "--identifiability",
            "--images",
            "60",
        ],
        "",
    );
    assert!(ok, "{err}");
    assert!(
        out.contains("p and z of row 0 share the factor cam(x1).z"),
        "{out}"
    );
    // a user file, and a user-given geometry of the wrong size
    let (ok, out, err) = vs(
        &[
            "inspect",
            "examples/user_feature/features/midpoint.vs",
            "--json",
            "--identifiability",
            "--images",
            "40",
        ],
        "",
    );
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (v["theta_dim"].as_u64(), v["reduced_dim"].as_u64()),
        (Some(15), Some(9))
    );
    assert_eq!(v["generic_rank"], 9);
    let (ok, _, err) = vs(
        &[
            "inspect",
            "point",
            "--identifiability",
            "--lambda",
            "0.1,0.2",
        ],
        "",
    );
    assert!(!ok);
    assert!(
        err.contains("--lambda has 2 numbers, the feature has 3"),
        "{err}"
    );
    let (ok, _, err) = vs(
        &[
            "inspect",
            "point",
            "--identifiability",
            "--lambda",
            "0.1,x,2",
        ],
        "",
    );
    assert!(!ok);
    assert!(err.contains("component 2 (`x`)"), "{err}");
    let (ok, out, err) = vs(
        &[
            "inspect",
            "point",
            "--json",
            "--identifiability",
            "--lambda",
            "0.1,-0.2,0.3",
        ],
        "",
    );
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["identifiability"]["lambda"],
        serde_json::json!([0.1, -0.2, 0.3])
    );
}

#[test]
fn sim_with_a_bad_scenario_names_the_field() {
    let dir = std::env::temp_dir().join(format!("vs-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper_angle.toml"
    ))
    .unwrap();
    // a misspelled gain
    let bad = good.replace("k1 = 0.5", "k_one = 0.5");
    let path = dir.join("bad.toml");
    std::fs::write(&path, bad).unwrap();
    let (ok, _, err) = vs(
        &[
            "sim",
            path.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ],
        "",
    );
    assert!(!ok);
    assert!(err.contains("bad.toml") && err.contains("k_one"), "{err}");
    // a scenario that does not exist
    let (ok, _, err) = vs(&["sim", "no/such/scenario.toml"], "");
    assert!(!ok);
    assert!(err.contains("no/such/scenario.toml"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
