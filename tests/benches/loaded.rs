//! A feature loaded from its definition at run time against the same feature compiled
//! into `vs_generated` (`cargo bench -p vs-tests --bench loaded`; divan; numbers in
//! docs/program.md):
//!
//! * `tick::<scenario>(compiled | loaded)`: one `Controller::tick` (pose, J_c, g(q), the
//!   feature's Â_c, ∂ẑ/∂ξ, ẑ, Y_c and the adaptation step), on the state and frame
//!   after 0.5 s of the scenario's closed loop (same state for both: the runs are
//!   bit-identical);
//! * `terms::<feature>(compiled | loaded)`: the feature's share of that tick alone,
//!   one `FeatureModel::tick_terms` call (Â_c, ∂ẑ/∂ξ, ẑ, Y_c) at fixed finite inputs;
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

mod terms {
    use super::*;
    use vs_runtime::feature::TickTerms;

    fn names() -> Vec<&'static str> {
        vs_generated::FEATURES.iter().map(|f| f.name).collect()
    }

    #[divan::bench(args = names(), consts = [false, true])]
    fn tick_terms<const LOADED: bool>(b: Bencher, name: &str) {
        let f: Arc<dyn FeatureModel> = if LOADED {
            let info = vs_generated::feature_info(name).unwrap();
            Arc::new(vs_load::LoadedFeature::from_source(info.source, None).unwrap())
        } else {
            vs_generated::model(name).unwrap()
        };
        let i = f.info().clone();
        let (cz, sz) = (0.6f64.cos(), 0.6f64.sin());
        let r = [[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]];
        let k = [[800.0, 0.5, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]];
        let c = [0.1, -0.2, -1.5];
        let v = |n: usize, a: f64| (0..n).map(|j| a + 0.1 * j as f64).collect::<Vec<_>>();
        let (s, y, dy, bb, th) = (
            v(i.s, 0.3),
            v(i.m, 0.2),
            v(i.m, 0.01),
            v(i.m, 1.0),
            v(i.p, 0.5),
        );
        let (mut a_c, mut dz) = (vec![[0.0; 6]; i.m], vec![[0.0; 6]; i.m]);
        let (mut zh, mut yc) = (vec![0.0; i.m], vec![0.0; 6 * i.p]);
        let mut scratch = vec![0.0; f.scratch_len()];
        b.bench_local(|| {
            let out = TickTerms {
                a_c: &mut a_c,
                dz_dxi: &mut dz,
                z_hat: &mut zh,
                y_c: &mut yc,
            };
            f.tick_terms(
                black_box(&r),
                black_box(&c),
                black_box(&k),
                black_box(&s),
                black_box(&y),
                black_box(&dy),
                black_box(&bb),
                black_box(&th),
                out,
                &mut scratch,
            );
        });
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
