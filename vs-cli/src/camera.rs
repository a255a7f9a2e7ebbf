//! `vs camera SCENARIO [--t T] --out DIR`: the camera image of a scenario at time T,
//! what the vision front end detects in it, and y measured from those detections.
//!
//! The scene is the scenario's `[scene]` table or the feature's default scene
//! (`vs_vision::scene`), placed for the views of a full run of the scenario (sampled
//! every 0.1 s) so that it stays in view. The
//! parameters' tracks start at the true projections at t = 0 (as one clicks on the first
//! image) and follow every camera frame (`camera.rate`) of the closed-loop run up to T;
//! the frame at T is written with (gates `--gate PX`: a dot may move PX pixels from its
//! predicted position between two frames, a line PX/2 and 0.2 rad; 80 px by default, as
//! the UR5 and Panda scenarios move their dots by 40 px in the first 10 ms):
//!
//! - `frame.png`: the rendered 8-bit grey image;
//! - `overlay.png`: the frame with the detections (green: tracked dots and lines; red: a
//!   lost parameter's last position) and the desired features (blue: the primitives seen
//!   from `desired.q`, when the scenario gives it);
//! - `detections.json`: time, the detected primitives per parameter (image, quality, lost
//!   or not), `y_image` (y from the detections, through the feature's generated
//!   `from_image`), `y_seen` (y from the true images of what the camera sees), `y_true`
//!   (the model's y of the true geometry; they differ only for an approximate model such
//!   as `angle`'s orthographic one) and `s_image`.
//!
//! Nothing is written when the scenario, its feature or T is wrong.

use std::path::Path;
use std::sync::Arc;

use serde_json::json;
use vs_runtime::feature::{FeatureModel, ObservationBuf};
use vs_sim::scenario::Scenario;
use vs_vision::draw::{detections, Mark, RgbImage};
use vs_vision::image::GrayImage;
use vs_vision::measure::{
    intrinsics_matrix, seen_images, y_from_image, FeatureCamera, ParamObservation, Quality,
};
use vs_vision::render::{render, Primitive, RenderSettings, View};
use vs_vision::track::Gates;

/// Settings of `vs camera`.
#[derive(Clone, Debug)]
pub struct CameraArgs {
    /// Time of the frame (s), 0 ≤ t ≤ the scenario's duration.
    pub t: f64,
    /// Rendering: blur and noise.
    pub render: RenderSettings,
    /// Tracking gates.
    pub gates: Gates,
}

/// What one frame gave.
struct Capture {
    t: f64,
    img: GrayImage,
    view: View,
    desired: Option<View>,
    scene: Vec<Primitive>,
    obs: Vec<ParamObservation>,
    /// The last tracked observation of each parameter (for a lost one, where it was
    /// last seen).
    last: Vec<Option<ParamObservation>>,
    lambda: Vec<f64>,
    frames: usize,
}

fn capture<const N: usize>(
    scn: &Scenario,
    feature: Arc<dyn FeatureModel>,
    args: &CameraArgs,
) -> Result<Capture, String> {
    let info = feature.info().clone();
    let err = |e: vs_sim::scenario::ScenarioError| e.to_string();
    // the views along a full run, for the scene
    let mut probe = scn.build::<N>(feature.clone()).map_err(err)?;
    let views = probe.views_along(0.1);
    let start = views[0].clone();
    let desired = scn.file.desired.q.as_ref().and_then(|q| {
        (q.len() == N)
            .then(|| probe.camera_view(&nalgebra::SVector::<f64, N>::from_fn(|i, _| q[i])))
    });
    let lambda = probe.lambda().to_vec();
    let spec = scn.file.scene.clone().unwrap_or_default();
    let built = spec
        .build(&info, &lambda, &views)
        .map_err(|e| format!("{}: {e}", scn.path.display()))?;
    let settings = built.settings(&args.render);
    let scene = built.feature.clone();
    let all = built.primitives();
    let mut sim = scn.build::<N>(feature.clone()).map_err(err)?;
    let mut cam = FeatureCamera::new(&info, &scene, &start, args.gates.clone())
        .map_err(|e| format!("{}: {e}", scn.path.display()))?;
    let every = 1.0 / scn.file.camera.rate;
    let mut next = 0.0;
    let mut frames = 0;
    let mut last: Vec<Option<ParamObservation>> = vec![None; info.params.len()];
    loop {
        if sim.time() + 1e-9 >= next {
            next += every;
            let view = sim.camera_view(sim.state().0);
            let img = render(&view, &all, &settings);
            let obs = cam.measure(&img);
            frames += 1;
            for (l, o) in last.iter_mut().zip(&obs) {
                if o.image.is_some() {
                    *l = Some(*o);
                }
            }
            // the frame at T: the last one not after it
            if next > args.t + 1e-9 {
                return Ok(Capture {
                    t: sim.time(),
                    img,
                    view,
                    desired,
                    scene,
                    obs,
                    last,
                    lambda,
                    frames,
                });
            }
        }
        if !sim.advance() {
            return Err(format!(
                "{}: the run stopped at t = {:.3} s before --t {} ({})",
                scn.path.display(),
                sim.time(),
                args.t,
                sim.failure()
                    .map(|(_, c)| format!("{c:?}"))
                    .unwrap_or_else(|| "end of the run".into())
            ));
        }
    }
}

/// `vs camera`: see the module docs.
///
/// # Errors
/// The scenario's and the feature's errors (file and field), a feature that is not an
/// image quantity, a time outside the run, I/O errors.
pub fn run_camera(scenario: &Path, out: &Path, args: &CameraArgs) -> Result<(), String> {
    let scn = Scenario::load(scenario).map_err(|e| e.to_string())?;
    let feature = crate::sim::feature_model(&scn)?;
    let info = feature.info().clone();
    if let Some(why) = &info.not_image {
        return Err(format!(
            "{}: feature `{}`: {why}; `vs camera` measures y from images, so it needs a feature \
             whose outputs are image quantities",
            scn.path.display(),
            info.name
        ));
    }
    let duration = scn.file.timing.duration;
    if !(args.t >= 0.0 && args.t <= duration) {
        return Err(format!(
            "--t {}: must be a time within the run, 0 to {duration} s (timing.duration of {})",
            args.t,
            scn.path.display()
        ));
    }
    let dof = scn.robot_dof().map_err(|e| e.to_string())?;
    macro_rules! go {
        ($($n:literal),*) => {
            match dof {
                $($n => capture::<$n>(&scn, feature.clone(), args)?,)*
                n => return Err(format!(
                    "{}: robot.urdf: the chain to the camera frame has {n} joints; `vs camera` \
                     runs chains of 1 to {} joints",
                    scn.path.display(),
                    crate::sim::MAX_DOF
                )),
            }
        };
    }
    let cap = go!(1, 2, 3, 4, 5, 6, 7);

    // y from the detections, from what the camera sees, and of the model
    let k = intrinsics_matrix(&cap.view);
    let mut scratch = vec![0.0; feature.scratch_len()];
    let (mut y, mut s) = (vec![0.0; info.m], vec![0.0; info.s]);
    let measured = y_from_image(&*feature, &k, &cap.obs, &mut y, &mut s, &mut scratch);
    let seen = seen_images(&info, &cap.lambda, &cap.scene, &cap.view);
    let (mut y_seen, mut s_seen) = (vec![0.0; info.m], vec![0.0; info.s]);
    // `null` when a primitive has no image (e.g. a direction's line behind the camera)
    let seen_ok = seen.as_ref().is_some_and(|g| {
        feature
            .y_from_image(&k, g, &mut y_seen, &mut s_seen, &mut scratch)
            .is_ok()
    });
    let mut obs = ObservationBuf::new(&info);
    feature.observe(
        &cap.view.r,
        &cap.view.t,
        &k,
        &cap.lambda,
        &mut obs,
        &mut scratch,
    );

    let prims: Vec<serde_json::Value> = info
        .params
        .iter()
        .zip(&cap.obs)
        .enumerate()
        .map(|(i, (p, o))| {
            let g = seen.as_ref().map(|g| g[i]);
            let quality = match o.quality {
                Some(Quality::Dot { pixels, weight }) => {
                    json!({ "pixels": pixels, "weight": weight })
                }
                Some(Quality::Line {
                    votes,
                    pixels,
                    residual,
                }) => json!({ "votes": votes, "pixels": pixels, "residual_px": residual }),
                None => serde_json::Value::Null,
            };
            json!({
                "param": p.name,
                "kind": p.kind.name(),
                "tracked": o.image.is_some(),
                "lost": o.lost.map(|l| format!("{l:?}")),
                "image": o.image,
                "true_image": g,
                "quality": quality,
            })
        })
        .collect();
    let doc = json!({
        "scenario": scn.name,
        "feature": info.name,
        "t": cap.t,
        "frames_tracked": cap.frames,
        "width": cap.view.width,
        "height": cap.view.height,
        "image_forms": "point: (u, v, 1) px; line: image line (n_x, n_y, -rho), n.p = rho; direction: image direction (du, dv, 0)",
        "primitives": prims,
        "y_image": measured.is_ok().then_some(&y),
        "s_image": measured.is_ok().then_some(&s),
        "y_image_error": measured.err().map(|e| e.to_string()),
        "y_seen": seen_ok.then_some(&y_seen),
        "y_true": obs.y,
    });

    std::fs::create_dir_all(out).map_err(|e| format!("--out {}: {e}", out.display()))?;
    let (w, h) = (cap.img.width as u32, cap.img.height as u32);
    vs_sim::plot::write_png_sized(&out.join("frame.png"), w, h, false, &cap.img.data)?;
    let overlay = draw_overlay(&cap);
    vs_sim::plot::write_png_sized(&out.join("overlay.png"), w, h, true, &overlay)?;
    let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
    std::fs::write(out.join("detections.json"), text + "\n")
        .map_err(|e| format!("{}: {e}", out.display()))?;
    println!(
        "{} at t = {:.3} s ({} frames tracked): y_image = {}, y_true = {:?}",
        scn.name,
        cap.t,
        cap.frames,
        match measured {
            Ok(()) => format!("{y:?}"),
            Err(e) => format!("none ({e})"),
        },
        obs.y
    );
    println!(
        "  wrote {} (frame.png, overlay.png, detections.json)",
        out.display()
    );
    Ok(())
}

/// The frame in RGB with the detections and the desired features drawn on it
/// (`vs_vision::draw`).
fn draw_overlay(cap: &Capture) -> Vec<u8> {
    let mut pic = RgbImage::from_gray(&cap.img, 1);
    let desired: Vec<Mark> = cap
        .desired
        .as_ref()
        .map(|dv| {
            cap.scene
                .iter()
                .filter_map(|p| Mark::of_primitive(dv, p))
                .collect()
        })
        .unwrap_or_default();
    pic.overlay(&detections(&cap.obs, &cap.last), &desired);
    pic.data
}
