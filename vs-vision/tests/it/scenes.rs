//! Every scenario renders: its feature's default scene, seen from the robot's initial
//! pose, gives one detection per parameter, where the parameter projects.

use std::sync::Arc;

use vs_runtime::controller::camera_rt;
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
    let (r, t) = camera_rt(sim.plant(), sim.state().0);
    let cam = sim.camera();
    let i = &cam.intrinsics;
    let view = View::new(
        r,
        t,
        [i.fu, i.fv, i.u0, i.v0, 0.0],
        cam.width as usize,
        cam.height as usize,
    );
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
