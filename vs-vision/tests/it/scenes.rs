//! Every scenario renders: its feature's default scene, seen from the robot's initial
//! pose, gives one detection per parameter, where the parameter projects.

use std::sync::Arc;

use vs_runtime::feature::{FeatureModel, ParamKind};
use vs_sim::scenario::{FeatureSource, Scenario};
use vs_vision::detect::{detect_dots, DotParams};
use vs_vision::lines::{detect_lines, LineParams};
use vs_vision::render::{render, Primitive, RenderSettings, View};
use vs_vision::scene::{default_scene, SceneDefaults};

fn model(scn: &Scenario) -> Arc<dyn FeatureModel> {
    match scn.feature_source().unwrap() {
        FeatureSource::Builtin(name) => vs_generated::model(&name).unwrap(),
        FeatureSource::File(path) => Arc::new(vs_load::LoadedFeature::from_file(&path).unwrap()),
    }
}

/// The initial view, the true geometry λ and the feature of a scenario.
fn initial<const N: usize>(scn: &Scenario) -> (View, Vec<f64>, Arc<dyn FeatureModel>) {
    let feature = model(scn);
    let sim = scn.build::<N>(feature.clone()).unwrap();
    let view = sim.camera_view(sim.state().0);
    (view, sim.lambda().to_vec(), feature)
}

#[test]
fn every_scenario_renders_and_is_detected() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios");
    let mut checked = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let scn = Scenario::load(&path).unwrap();
        let (view, lambda, feature) = match scn.robot_dof().unwrap() {
            3 => initial::<3>(&scn),
            6 => initial::<6>(&scn),
            7 => initial::<7>(&scn),
            n => panic!("{}: {n} joints", path.display()),
        };
        let info = feature.info();
        let scene = default_scene(
            info,
            &lambda,
            std::slice::from_ref(&view),
            &SceneDefaults::default(),
        );
        assert_eq!(scene.len(), info.params.len());
        let img = render(&view, &scene, &RenderSettings::default());
        let dots = detect_dots(&img, &DotParams::default());
        let lines = detect_lines(&img, &LineParams::default());
        let n_dots = info
            .params
            .iter()
            .filter(|p| p.kind == ParamKind::Point)
            .count();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(dots.len(), n_dots, "{name}: {dots:?}");
        if n_dots == 0 {
            assert_eq!(lines.len(), scene.len(), "{name}: {lines:?}");
        }
        for prim in &scene {
            match prim {
                Primitive::Occluder { .. } => unreachable!("no occluders here"),
                Primitive::Dot { center, .. } => {
                    let p = view.project(center).unwrap();
                    let e = dots
                        .iter()
                        .map(|d| ((d.u - p[0]).powi(2) + (d.v - p[1]).powi(2)).sqrt())
                        .fold(f64::INFINITY, f64::min);
                    assert!(e < 0.05, "{name}: dot at {p:?}, nearest detection {e} px");
                }
                Primitive::Segment { a, b, .. } => {
                    // two points of its middle (the ends may be behind the camera)
                    let at =
                        |t: f64| -> [f64; 3] { std::array::from_fn(|i| a[i] + t * (b[i] - a[i])) };
                    let (pa, pb) = (
                        view.project(&at(0.45)).unwrap(),
                        view.project(&at(0.55)).unwrap(),
                    );
                    let e = lines
                        .iter()
                        .map(|l| l.distance(pa).max(l.distance(pb)))
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        e < 0.2,
                        "{name}: segment {pa:?}-{pb:?}, nearest line {e} px"
                    );
                }
            }
        }
        checked += 1;
    }
    assert!(checked >= 10, "{checked} scenarios");
}

/// `scenarios/point_arm3.toml` with `extra` appended (a `[scene]` table).
fn point_scenario_with(extra: &str) -> Result<Scenario, String> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios");
    let path = std::path::Path::new(dir).join("point_arm3.toml");
    let text = std::fs::read_to_string(&path).unwrap() + extra;
    Scenario::from_str(&text, path).map_err(|e| e.to_string())
}

#[test]
fn a_scene_table_adds_distractors_that_the_tracker_ignores() {
    let scn = point_scenario_with(
        "\n[scene]\ndot_radius = 0.006\nbackground = 30.0\nforeground = 200.0\n\
         distractors = [ { dot = [0.0, 0.0, 0.0] }, { segment = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]] } ]\n",
    );
    // a zero-length segment is refused, naming it
    let err = scn
        .as_ref()
        .map(|s| {
            let (view, lambda, f) = initial::<3>(s);
            s.file
                .scene
                .clone()
                .unwrap()
                .build(f.info(), &lambda, &[view])
                .unwrap_err()
        })
        .unwrap();
    assert!(err.contains("scene.distractors[1].segment"), "{err}");

    // two distractor dots 60 px from the point (at its depth), and a segment across
    let base = point_scenario_with("").unwrap();
    let (view, lambda, feature) = initial::<3>(&base);
    let c = view.to_camera(&[lambda[0], lambda[1], lambda[2]]);
    let off = |du: f64, dv: f64| -> String {
        // the base-frame point seen du, dv px from the point, at its depth
        let xc = [c[0] + du * c[2] / 800.0, c[1] + dv * c[2] / 800.0, c[2]];
        let r = &view.r;
        let x: Vec<f64> = (0..3)
            .map(|i| view.t[i] + r[i][0] * xc[0] + r[i][1] * xc[1] + r[i][2] * xc[2])
            .collect();
        format!("[{}, {}, {}]", x[0], x[1], x[2])
    };
    let extra = format!(
        "\n[scene]\nbackground = 30.0\nforeground = 200.0\n\
         distractors = [ {{ dot = {} }}, {{ dot = {}, radius = 0.003 }}, {{ segment = [{}, {}], width = 2.0 }} ]\n",
        off(100.0, 0.0),
        off(0.0, -100.0),
        off(-200.0, 150.0),
        off(200.0, 150.0)
    );
    let scn = point_scenario_with(&extra).unwrap();
    let spec = scn.file.scene.clone().unwrap();
    let scene = spec
        .build(feature.info(), &lambda, std::slice::from_ref(&view))
        .unwrap();
    assert_eq!(scene.feature.len(), 1);
    assert_eq!(scene.distractors.len(), 3);
    let settings = scene.settings(&RenderSettings::default());
    assert_eq!((settings.background, settings.foreground), (30.0, 200.0));
    let img = render(&view, &scene.primitives(), &settings);
    assert_eq!(detect_dots(&img, &DotParams::default()).len(), 3);
    let mut cam = tracks(&*feature, &scene, &view);
    let obs = cam.measure(&img);
    let g = obs[0].image.unwrap();
    let p = view.project(&[lambda[0], lambda[1], lambda[2]]).unwrap();
    assert!(
        (g[0] - p[0]).abs() < 0.05 && (g[1] - p[1]).abs() < 0.05,
        "{g:?} vs {p:?}"
    );
}

#[test]
fn a_bad_scene_table_is_an_error_naming_the_field() {
    let build = |extra: &str| -> String {
        match point_scenario_with(extra) {
            Err(e) => e,
            Ok(s) => {
                let (view, lambda, f) = initial::<3>(&s);
                s.file
                    .scene
                    .clone()
                    .unwrap()
                    .build(f.info(), &lambda, &[view])
                    .err()
                    .unwrap_or_default()
            }
        }
    };
    for (extra, want) in [
        (
            "\n[scene]\ndot_radius = -1.0\n",
            "scene.dot_radius: must be a positive number",
        ),
        ("\n[scene]\nwidth = 0.0\n", "scene.width"),
        (
            "\n[scene]\nbackground = 300.0\n",
            "scene.background: a grey level is 0 to 255",
        ),
        (
            "\n[scene]\nbackground = 100.0\nforeground = 105.0\n",
            "scene.foreground",
        ),
        (
            "\n[scene]\nanchors = { u1 = [0.0, 0.0, 1.0] }\n",
            "scene.anchors.u1: `point` has no direction parameter `u1`; it has no directions",
        ),
        (
            "\n[scene]\ndistractors = [ { dot = [0.0, 0.0, nan] } ]\n",
            "scene.distractors[0].dot",
        ),
        (
            "\n[scene]\ndistractors = [ { dot = [0.0, 0.0, 1.0], radius = -0.1 } ]\n",
            "scene.distractors[0].radius",
        ),
        ("\n[scene]\noccluders = [ { center = [0.0, 0.0, 1.0], radius = -1.0 } ]\n", "scene.occluders[0].radius"),
        ("\n[scene]\noccluders = [ { center = [0.0, 0.0, 1.0], radius = 0.1, level = 256.0 } ]\n", "scene.occluders[0].level"),
        // unknown keys: the TOML parser's located error
        ("\n[scene]\ndot_size = 3.0\n", "dot_size"),
        (
            "\n[scene]\ndistractors = [ { ball = [0.0, 0.0, 1.0] } ]\n",
            "distractors",
        ),
    ] {
        let e = build(extra);
        assert!(e.contains(want), "{extra}: {e}");
    }
}

#[test]
fn an_occluder_hides_a_point_which_is_then_lost_not_guessed() {
    let base = point_scenario_with("").unwrap();
    let (view, lambda, feature) = initial::<3>(&base);
    // a sphere of 3 cm halfway between the camera and the point
    let mid: Vec<f64> = (0..3).map(|i| 0.5 * (view.t[i] + lambda[i])).collect();
    let extra = format!(
        "\n[scene]\noccluders = [ {{ center = [{}, {}, {}], radius = 0.03 }} ]\n",
        mid[0], mid[1], mid[2]
    );
    let scn = point_scenario_with(&extra).unwrap();
    let scene = scn
        .file
        .scene
        .clone()
        .unwrap()
        .build(feature.info(), &lambda, std::slice::from_ref(&view))
        .unwrap();
    assert_eq!(scene.occluders.len(), 1);
    let settings = scene.settings(&RenderSettings::default());
    // without the occluder the dot is there; with it, nothing is detected
    let open = render(&view, &scene.feature, &settings);
    assert_eq!(detect_dots(&open, &DotParams::default()).len(), 1);
    let hidden = render(&view, &scene.primitives(), &settings);
    assert!(detect_dots(&hidden, &DotParams::default()).is_empty());
    let mut cam = tracks(&*feature, &scene, &view);
    let obs = cam.measure(&hidden);
    assert_eq!(obs[0].image, None);
    assert_eq!(obs[0].lost, Some(vs_vision::track::Lost::NotFound));
    let k = vs_vision::measure::intrinsics_matrix(&view);
    let (mut y, mut s) = (vec![7.0; 2], vec![]);
    let mut scratch = vec![0.0; feature.scratch_len()];
    let r = vs_vision::measure::y_from_image(&*feature, &k, &obs, &mut y, &mut s, &mut scratch);
    assert_eq!(
        r,
        Err(vs_vision::measure::FrameError::Lost {
            param: 0,
            why: vs_vision::track::Lost::NotFound
        })
    );
    assert_eq!(y, [7.0, 7.0], "y untouched");
    // and found again when the occluder is gone
    let obs = cam.measure(&open);
    assert!(obs[0].image.is_some());
}

/// Tracks of the feature's primitives of `scene`, started in `view`.
fn tracks(
    feature: &dyn FeatureModel,
    scene: &vs_vision::scene::Scene,
    view: &View,
) -> vs_vision::measure::FeatureCamera {
    vs_vision::measure::FeatureCamera::new(
        feature.info(),
        &scene.feature,
        view,
        vs_vision::track::Gates::default(),
    )
    .unwrap()
}

#[test]
fn tracks_refuse_primitives_out_of_the_image_and_an_empty_frame_loses_every_one() {
    let base = point_scenario_with("").unwrap();
    let (view, lambda, feature) = initial::<3>(&base);
    let info = feature.info();
    let scene = default_scene(
        info,
        &lambda,
        std::slice::from_ref(&view),
        &SceneDefaults::default(),
    );
    let cam = |scene: &[Primitive]| {
        vs_vision::measure::FeatureCamera::new(
            info,
            scene,
            &view,
            vs_vision::track::Gates::default(),
        )
    };
    // behind the camera, and outside the frame (3 m to the side at 1 m depth)
    let behind = [
        view.t[0] - view.r[0][2],
        view.t[1] - view.r[1][2],
        view.t[2] - view.r[2][2],
    ];
    let aside = [
        view.t[0] + view.r[0][2] + 3.0 * view.r[0][0],
        view.t[1] + view.r[1][2] + 3.0 * view.r[1][0],
        view.t[2] + view.r[2][2] + 3.0 * view.r[2][0],
    ];
    for center in [behind, aside] {
        let e = cam(&[Primitive::Dot {
            center,
            radius: 0.005,
        }])
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("not in the image at the first frame"),
            "{e}"
        );
    }
    // a segment where a dot should be: a scene that does not fit the feature
    let e = cam(&[Primitive::Segment {
        a: lambda[..3].try_into().unwrap(),
        b: [0.0; 3],
        width: 3.0,
    }])
    .unwrap_err();
    assert!(e.to_string().contains("a point needs a dot"), "{e}");
    assert!(cam(&[]).unwrap_err().to_string().contains("no primitive"));
    // an empty frame: every parameter lost, no y
    let mut c = cam(&scene).unwrap();
    let empty = render(&view, &[], &RenderSettings::default());
    let obs = c.measure(&empty);
    assert!(obs.iter().all(|o| o.image.is_none() && o.lost.is_some()));
    let k = vs_vision::measure::intrinsics_matrix(&view);
    let mut scratch = vec![0.0; feature.scratch_len()];
    let r =
        vs_vision::measure::y_from_image(&*feature, &k, &obs, &mut [0.0; 2], &mut [], &mut scratch);
    assert!(
        matches!(
            r,
            Err(vs_vision::measure::FrameError::Lost { param: 0, .. })
        ),
        "{r:?}"
    );
}
