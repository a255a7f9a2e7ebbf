//! `vs sim`'s pictures of the camera view: the animation `camera.png` and the frames
//! `camera_t<T>.png`, for both pipelines; `--frames`, `--no-anim` and their errors
//! (nothing written).
use std::path::{Path, PathBuf};

use crate::{vs_at_root as vs, ROOT};

/// `scenarios/point_arm3.toml` shortened to 2 s, with `extra` appended, next to the real
/// scenarios (relative paths resolve) under a unique name; removed on drop.
struct Scn(PathBuf);

impl Scn {
    fn new(tag: &str, extra: &str) -> Self {
        let base = Path::new(ROOT).join("scenarios");
        let text = std::fs::read_to_string(base.join("point_arm3.toml"))
            .unwrap()
            .replace("duration = 8.0", "duration = 2.0");
        let path = base.join(format!("_test_anim_{tag}_{}.toml", std::process::id()));
        std::fs::write(&path, text + extra).unwrap();
        Scn(path)
    }

    fn path(&self) -> &str {
        self.0.to_str().unwrap()
    }
}

impl Drop for Scn {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vs-cli-anim-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The `camera*.png` files of `dir`, sorted.
fn pictures(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("camera"))
        .collect();
    v.sort();
    v
}

/// Runs `vs sim` on `scn` into `out` with `args`; its stdout.
fn sim(scn: &Scn, out: &Path, args: &[&str]) -> String {
    let mut a = vec!["sim", scn.path(), "--out", out.to_str().unwrap()];
    a.extend_from_slice(args);
    let (ok, stdout, err) = vs(&a);
    assert!(ok, "{args:?}: {err}");
    stdout
}

#[test]
fn sim_writes_the_camera_animation_and_frames_for_both_pipelines() {
    for (tag, extra) in [
        ("analytic", ""),
        ("image", "\n[vision]\npipeline = \"image\"\n"),
    ] {
        let scn = Scn::new(tag, extra);
        let out = out_dir(tag);
        let stdout = sim(&scn, &out, &[]);
        // the default frames: start, 25 %, 50 %, end of the 2 s run
        assert_eq!(
            pictures(&out),
            [
                "camera.png",
                "camera_t0.5.png",
                "camera_t0.png",
                "camera_t1.png",
                "camera_t2.png"
            ],
            "{tag}"
        );
        assert!(
            stdout.contains("camera.png (21 frames,") && stdout.contains("camera_t2.png"),
            "{tag}: {stdout}"
        );
        let a = vs_sim::anim::read_animation(&out.join("camera.png")).unwrap();
        // 10 fps, half the 640 × 480 camera, the error strip under it
        assert_eq!((a.width, a.height), (320, 296), "{tag}");
        assert_eq!((a.declared, a.frame_controls), (21, 21), "{tag}");
        assert_ne!(a.frames[0], a.frames[20], "{tag}: the view does not change");
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        assert!(
            summary.contains(&format!("\"pipeline\": \"{tag}\"")),
            "{summary}"
        );
        // an image run is compared with the same scenario on the model's y
        let compared = out.join("pipelines.png").exists();
        assert_eq!(compared, tag == "image", "{tag}");
        assert_eq!(
            stdout.contains("the same on the model's y (analytic pipeline): settled in"),
            tag == "image",
            "{tag}: {stdout}"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn frames_chooses_the_times_and_no_anim_writes_no_picture() {
    let scn = Scn::new("frames", "");
    let out = out_dir("frames");
    let stdout = sim(&scn, &out, &["--frames", "0.25, 1.5,2"]);
    assert_eq!(
        pictures(&out),
        [
            "camera.png",
            "camera_t0.25.png",
            "camera_t1.5.png",
            "camera_t2.png"
        ]
    );
    assert!(
        stdout.contains("camera_t0.25.png, camera_t1.5.png, camera_t2.png"),
        "{stdout}"
    );
    // a single frame of the composed size, not an animation
    let still = out.join("camera_t1.5.png");
    assert_eq!(crate::camera::png_size(&still), (320, 296));
    let e = vs_sim::anim::read_animation(&still).unwrap_err();
    assert!(e.contains("not animated"), "{e}");
    std::fs::remove_dir_all(&out).unwrap();

    let stdout = sim(&scn, &out, &["--no-anim"]);
    assert!(pictures(&out).is_empty(), "{:?}", pictures(&out));
    assert!(
        out.join("log.csv").exists() && !stdout.contains("camera"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_bad_frames_value_names_the_flag_and_writes_nothing() {
    let scn = Scn::new("badframes", "");
    let out = out_dir("badframes");
    for (value, want) in [
        ("-1", "-1 is not a time within the run, 0 to 2 s"),
        ("0,abc", "`abc` is not a time in seconds"),
        ("2.5", "2.5 is not a time within the run"),
        ("", "`` is not a time in seconds"),
        ("nan", "nan is not a time within the run"),
    ] {
        let (ok, _, err) = vs(&[
            "sim",
            scn.path(),
            "--out",
            out.to_str().unwrap(),
            "--frames",
            value,
        ]);
        assert!(!ok, "--frames {value:?} accepted");
        assert!(
            err.contains("--frames") && err.contains(want),
            "{value:?}: {err}"
        );
        assert!(!out.exists(), "--frames {value:?} wrote {}", out.display());
    }
    let (ok, _, err) = vs(&["sim", scn.path(), "--no-anim", "--frames", "1"]);
    assert!(
        !ok && err.contains("--no-anim") && err.contains("--frames"),
        "{err}"
    );
}
