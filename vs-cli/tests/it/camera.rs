//! `vs camera`: the frame at time T, its detections and y measured from them, against
//! the truth; and its errors (nothing written).
use std::path::{Path, PathBuf};

use crate::{vs_at_root as vs, ROOT};

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vs-cli-camera-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn detections(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("detections.json")).unwrap()).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Width and height from a PNG's IHDR chunk.
pub(crate) fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

fn run(args: &[&str], out: &Path) -> serde_json::Value {
    let mut a = vec!["camera"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let (ok, stdout, err) = vs(&a);
    assert!(ok, "{args:?}: {err}");
    assert!(stdout.contains("y_image"), "{stdout}");
    for f in ["frame.png", "overlay.png"] {
        assert_eq!(png_size(&out.join(f)), (640, 480), "{f}");
    }
    detections(out)
}

#[test]
fn camera_measures_y_from_the_image_at_t0_and_along_the_run() {
    // a point at t = 0: the pixel to 0.05 px
    let out = tmp("point");
    let d = run(&["scenarios/point_arm3.toml"], &out);
    assert_eq!(d["t"], 0.0);
    assert_eq!(d["frames_tracked"], 1);
    let (yi, yt) = (floats(&d["y_image"]), floats(&d["y_true"]));
    assert!(
        yi.iter().zip(&yt).all(|(a, b)| (a - b).abs() < 0.05),
        "{yi:?} {yt:?}"
    );
    assert_eq!(d["primitives"][0]["tracked"], true);
    assert!(d["primitives"][0]["quality"]["pixels"].as_u64().unwrap() > 20);
    std::fs::remove_dir_all(&out).unwrap();

    // with sensor noise (σ = 10 grey levels) and blur, tracked for 2 s: no noise blob
    // taken for the dot
    let out = tmp("noisy");
    let d = run(
        &[
            "scenarios/point_arm3.toml",
            "--t",
            "2",
            "--noise",
            "10",
            "--blur",
            "1",
        ],
        &out,
    );
    let (yi, yt) = (floats(&d["y_image"]), floats(&d["y_true"]));
    assert!(
        yi.iter().zip(&yt).all(|(a, b)| (a - b).abs() < 0.1),
        "{yi:?} {yt:?}"
    );
    std::fs::remove_dir_all(&out).unwrap();

    // three points on the UR5 after half a second of tracking (51 frames at 100 fps)
    let out = tmp("points3");
    let d = run(&["scenarios/points3_ur5.toml", "--t", "0.5"], &out);
    assert_eq!(d["frames_tracked"], 51);
    assert!((d["t"].as_f64().unwrap() - 0.5).abs() < 1e-9, "{}", d["t"]);
    let (yi, yt) = (floats(&d["y_image"]), floats(&d["y_true"]));
    assert_eq!(yi.len(), 6);
    assert!(
        yi.iter().zip(&yt).all(|(a, b)| (a - b).abs() < 0.05),
        "{yi:?} {yt:?}"
    );
    std::fs::remove_dir_all(&out).unwrap();

    // the paper's two lines: the cosine from the image is the one the camera sees; the
    // model's (orthographic) y differs
    let out = tmp("angle");
    let d = run(&["scenarios/paper_angle.toml", "--t", "0.3"], &out);
    let (yi, ys) = (floats(&d["y_image"]), floats(&d["y_seen"]));
    assert!((yi[0] - ys[0]).abs() < 1e-3, "{yi:?} {ys:?}");
    assert_eq!(d["primitives"][1]["kind"], "direction");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn camera_errors_name_the_problem_and_write_nothing() {
    let out = tmp("errors");
    let o = out.to_str().unwrap();
    for (args, want) in [
        (
            vec!["scenarios/point_arm3.toml", "--t", "-1"],
            "--t -1: must be a time within the run",
        ),
        (vec!["scenarios/point_arm3.toml", "--t", "1000"], "0 to 8 s"),
        (vec!["scenarios/point_arm3.toml", "--gate", "0"], "--gate 0"),
        (
            vec!["scenarios/point_arm3.toml", "--noise", "-2"],
            "--noise -2",
        ),
        (vec!["scenarios/nope.toml"], "nope.toml"),
    ] {
        let mut a = vec!["camera"];
        a.extend_from_slice(&args);
        a.extend_from_slice(&["--out", o]);
        let (ok, _, err) = vs(&a);
        assert!(!ok, "{args:?} succeeded");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {o}");
    }
    // a feature that is not an image quantity (a depth ratio), in a scenario of its own
    let dir = tmp("not-image-src");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("ratio.vs"),
        "feature ratio { param x1: point; param x2: point;\n  output y = cam(x1).z / cam(x2).z; }\n",
    )
    .unwrap();
    let scn = format!(
        "[robot]\nurdf = \"{root}/reference/robots/arm3.urdf\"\nq0 = [0.0, 0.4, 0.0]\n\n\
         [camera]\nfu = 800.0\nfv = 800.0\nu0 = 320.0\nv0 = 240.0\nwidth = 640\nheight = 480\nrate = 100.0\n\n\
         [feature]\nfile = \"ratio.vs\"\ntruth = {{ x1 = [1.5, 0.0, 0.3], x2 = [1.5, 0.1, 0.2] }}\n\
         initial = {{ x1 = [1.4, 0.0, 0.3], x2 = [1.4, 0.1, 0.2] }}\n\n\
         [desired]\ny = [1.0]\n\n[gains]\nk1 = 1.0\nb = 1.0\nk3 = 0.0\ngamma = 1.0\n\n\
         [timing]\ndt = 0.001\ncontroller_period = 0.001\nduration = 1.0\n",
        root = ROOT.replace('\\', "/")
    );
    std::fs::write(dir.join("ratio.toml"), scn).unwrap();
    let (ok, _, err) = vs(&[
        "camera",
        dir.join("ratio.toml").to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(!ok);
    assert!(
        err.contains("not an image quantity") && err.contains("`x1`") && err.contains("depth"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
