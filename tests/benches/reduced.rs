//! Controller tick in the reduced (default) and the raw parameterization, for the
//! built-ins where they differ (`cargo bench -p vs-tests --bench reduced`; divan).
//! Each tick is taken one simulated second into the feature's `scenarios/*_arm3.toml`
//! run (built for that form), so the history holds the images that run stored.

use std::path::PathBuf;
use std::sync::Arc;

use divan::{black_box, Bencher};
use vs_runtime::feature::FeatureModel;
use vs_sim::scenario::Scenario;

fn main() {
    divan::main();
}

/// The compiled feature of a generated module (`vs_generated::x` or
/// `vs_generated::raw::x`) as a run-time model.
macro_rules! compiled {
    ($f:path) => {{
        let m: Arc<dyn FeatureModel> = Arc::new(vs_runtime::compiled!($f));
        m
    }};
}

/// Benches `Controller::tick` for `feature` one second into scenario `name`.
fn tick<const N: usize>(b: Bencher, name: &str, feature: Arc<dyn FeatureModel>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    let mut sim = Scenario::load(path).unwrap().build::<N>(feature).unwrap();
    while sim.time() < 1.0 && sim.advance() {}
    assert!(sim.failure().is_none(), "{name}: warm-up failed");
    let (q, qd) = sim.state();
    let (q, qd) = (*q, *qd);
    let frame = sim.latest_frame().unwrap().clone();
    let mut ctrl = sim.controller().clone();
    b.bench_local(|| {
        ctrl.tick(black_box(&q), black_box(&qd), black_box(&frame))
            .unwrap()
    });
}

macro_rules! forms {
    ($($m:ident, $scn:expr;)*) => {
        mod reduced { $(
            #[divan::bench]
            fn $m(b: super::Bencher) {
                use super::*;
                tick::<3>(b, $scn, compiled!(vs_generated::$m));
            }
        )* }
        mod raw { $(
            #[divan::bench]
            fn $m(b: super::Bencher) {
                use super::*;
                tick::<3>(b, $scn, compiled!(vs_generated::raw::$m));
            }
        )* }
    };
}

forms! {
    angle_persp, "angle_persp_arm3";
    centroid, "centroid_arm3";
    area_det, "area_det_arm3";
    area_paper, "area_paper_arm3";
}
