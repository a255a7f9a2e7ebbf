//! A feature loaded from its definition at run time against the same feature compiled
//! into `vs_generated` (`cargo bench -p vs-tests --bench loaded`; divan; numbers in
//! docs/program.md):
//!
//! * `tick::<scenario>(compiled | loaded)`: one `Controller::tick` (pose, J_c, g(q), the
//!   feature's Â_c, ∂ẑ/∂ξ, ẑ, Y_c and the adaptation step), on the state and frame
//!   after 0.5 s of the scenario's closed loop (same state for both: the runs are
//!   bit-identical);
//! * `load::<feature>`: generating a built-in from its `.vs` source and building its
//!   programs (`vs_load::LoadedFeature::from_source`), what `vs sim` does for a
//!   `[feature] file`.

use std::path::PathBuf;
use std::sync::Arc;

use divan::{black_box, Bencher};
use nalgebra::SVector;
use vs_runtime::camera::Frame;
use vs_runtime::controller::Controller;
use vs_runtime::feature::FeatureModel;
use vs_sim::scenario::Scenario;

fn main() {
    divan::main();
}

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap()
}

fn model(scn: &Scenario, loaded: bool) -> Arc<dyn FeatureModel> {
    let name = scn.file.feature.name.clone().unwrap();
    if loaded {
        let info = vs_generated::feature_info(&name).unwrap();
        Arc::new(vs_load::LoadedFeature::from_source(info.source, None).unwrap())
    } else {
        vs_generated::model(&name).unwrap()
    }
}

type TickInput<const N: usize> = (Controller<N>, SVector<f64, N>, SVector<f64, N>, Frame);

fn tick_input<const N: usize>(name: &str, loaded: bool) -> TickInput<N> {
    let scn = scenario(name);
    let mut sim = scn
        .build_with_models::<N>(model(&scn, loaded), &vs_generated::robots::models::<N>())
        .unwrap();
    while sim.time() < 0.5 && sim.advance() {}
    assert!(sim.failure().is_none(), "{name}: warm-up failed");
    let (q, qd) = sim.state();
    (
        sim.controller().clone(),
        *q,
        *qd,
        sim.latest_frame().unwrap().clone(),
    )
}

fn bench_tick<const N: usize>(b: Bencher, name: &str, which: &str) {
    let (mut ctrl, q, qd, frame) = tick_input::<N>(name, which == "loaded");
    // θ̂ moves a little every tick (as in the loop); the cost does not depend on it
    b.bench_local(|| ctrl.tick(black_box(&q), black_box(&qd), black_box(&frame)));
}

const WHICH: [&str; 2] = ["compiled", "loaded"];

mod tick {
    use super::*;

    #[divan::bench(args = WHICH)]
    fn paper_angle(b: Bencher, which: &str) {
        bench_tick::<3>(b, "paper_angle", which);
    }
    #[divan::bench(args = WHICH)]
    fn point_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "point_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn line_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "line_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn distance_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "distance_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn angle_persp_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "angle_persp_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn centroid_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "centroid_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn area_det_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "area_det_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn area_paper_arm3(b: Bencher, which: &str) {
        bench_tick::<3>(b, "area_paper_arm3", which);
    }
    #[divan::bench(args = WHICH)]
    fn points3_ur5(b: Bencher, which: &str) {
        bench_tick::<6>(b, "points3_ur5", which);
    }
}

mod load {
    use super::*;

    fn names() -> Vec<&'static str> {
        vs_generated::FEATURES.iter().map(|f| f.name).collect()
    }

    #[divan::bench(args = names(), sample_count = 5, sample_size = 1)]
    fn from_source(name: &str) -> usize {
        let info = vs_generated::feature_info(name).unwrap();
        let f = vs_load::LoadedFeature::from_source(black_box(info.source), None).unwrap();
        f.scratch_len()
    }
}
