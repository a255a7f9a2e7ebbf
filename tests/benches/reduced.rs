//! Controller tick in the reduced (default) and the raw parameterization, for the
//! built-ins where they differ (`cargo bench -p vs-tests --bench reduced`; divan).
//! Each tick is taken one simulated second into the feature's `scenarios/*_arm3.toml`
//! run (built for that form), so the history holds the images that run stored.

use std::path::PathBuf;

use divan::{black_box, Bencher};
use vs_runtime::feature::Feature;
use vs_sim::scenario::Scenario;

fn main() {
    divan::main();
}

/// Benches `Controller::tick` for feature `F` one second into scenario `name`.
fn tick<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize>(
    b: Bencher,
    name: &str,
) where
    F: Feature<M, P, L, S>,
{
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    let mut sim = Scenario::load(path)
        .unwrap()
        .build::<F, N, M, P, L, S>()
        .unwrap();
    while sim.time() < 1.0 && sim.advance() {}
    assert!(sim.failure().is_none(), "{name}: warm-up failed");
    let (q, qd) = sim.state();
    let (q, qd) = (*q, *qd);
    let frame = *sim.latest_frame().unwrap();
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
                use vs_generated::$m as f;
                super::tick::<f::Feature, 3, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(b, $scn);
            }
        )* }
        mod raw { $(
            #[divan::bench]
            fn $m(b: super::Bencher) {
                use vs_generated::raw::$m as f;
                super::tick::<f::Feature, 3, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(b, $scn);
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
