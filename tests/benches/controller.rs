//! Controller tick for every built-in feature, and the tick against the number of stored
//! images with the two forms of the history term
//! (`cargo bench -p vs-tests --bench controller`; divan; summarized by `bench/peers/run.py`).
//!
//! * `tick_per_feature::*`: one `Controller::tick` for each built-in feature on its
//!   `scenarios/*_arm3.toml` (the angle on `paper_angle.toml`) and the three points on
//!   `points3_ur5.toml`, after one simulated second of the closed-loop run, the robot's
//!   generated dynamics attached as `vs sim` does (kinematics, Jacobian and g(q) of the
//!   tick from `vs_generated::robots`);
//! * `stored_images::{accumulated, plain_sum}::*(l)`: a tick with `l` stored images
//!   (1, 10, 100, 1000; policy `first_distinct` with zero thresholds, so every offered
//!   image is stored; the same state 5 ms into the scenario for every size, the history
//!   topped up with views around it). `accumulated` is `Controller::tick` itself: `P θ̂ + r` accumulated
//!   when an image is stored and the implicit step with `(Γ + T P)⁻¹` (O(dim θ²) per
//!   tick). `plain_sum` is the same command (`Controller::evaluate`) with the history term
//!   summed over the stored images each tick, `Σ_j W_jᵀ K3 (W_j θ̂ + ζ_j)`
//!   (`History::plain_sum`, O(l m dim θ)), and an explicit step of the adaptive law
//!   (θ̂ is left unchanged between iterations).

use std::path::PathBuf;
use std::sync::Arc;

use divan::{black_box, Bencher};
use nalgebra::SVector;
use vs_runtime::camera::Frame;
use vs_runtime::controller::{camera_rt, Controller};
use vs_runtime::feature::{c_of, FeatureModel, ObservationBuf};
use vs_sim::scenario::{PolicyName, Scenario};

fn main() {
    divan::main();
}

fn load(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap()
}

/// The built-in feature `name` (compiled).
fn feature(name: &str) -> Arc<dyn FeatureModel> {
    vs_generated::model(name).unwrap_or_else(|| panic!("no built-in `{name}`"))
}

/// A controller, state and latest frame one simulated second into the scenario; or,
/// with `stored`, 5 ms into it with the history filled to `stored` images.
struct Setup<const N: usize> {
    ctrl: Controller<N>,
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    frame: Frame,
}

fn setup<const N: usize>(
    name: &str,
    feature: Arc<dyn FeatureModel>,
    stored: Option<usize>,
) -> Setup<N> {
    let mut scn = load(name);
    if let Some(n) = stored {
        let a = &mut scn.file.adaptation;
        a.policy = PolicyName::FirstDistinct;
        a.capacity = n;
        a.min_translation = 0.0;
        a.min_rotation = 0.0;
        a.min_dy = 0.0;
    }
    // as `vs sim` builds it: the generated dynamics of a reference robot attached
    let mut sim = scn
        .build_with_models::<N>(feature, &vs_generated::robots::models::<N>())
        .unwrap();
    assert!(
        sim.plant().generated().is_some(),
        "{name}: {}",
        sim.dynamics()
    );
    // With a history size to fill: stop before the second camera frame, so that every
    // size starts from the same state with one stored image (the rest is topped up below).
    let warm = if stored.is_some() { 0.005 } else { 1.0 };
    while sim.time() < warm && sim.advance() {}
    assert!(sim.failure().is_none(), "{name}: warm-up failed");
    let (q, qd) = sim.state();
    let (q, qd) = (*q, *qd);
    let frame = sim.latest_frame().unwrap().clone();
    let mut ctrl = sim.controller().clone();
    if let Some(n) = stored {
        // Top the history up with views near the current one.
        let k = *sim.camera().k();
        let lambda = sim.lambda().to_vec();
        let f = sim.feature().clone();
        let mut o = ObservationBuf::new(f.info());
        let mut scratch = vec![0.0; f.scratch_len()];
        let mut j = 0usize;
        while ctrl.history().len() < n {
            let mut qj = q;
            for (i, x) in qj.iter_mut().enumerate() {
                *x += 0.02 * (((j * 7 + i * 3) % 11) as f64 - 5.0) / 5.0;
            }
            let (r, t) = camera_rt(ctrl.robot(), &qj);
            f.observe(&r, &t, &k, &lambda, &mut o, &mut scratch);
            let fr = Frame {
                t: 1.0 + j as f64 * 1e-3,
                y: o.y.clone(),
                s: o.s.clone(),
                r,
                c: c_of(&r, &t),
            };
            ctrl.offer_frame(&fr);
            j += 1;
            assert!(j < 100 * n + 100, "{name}: cannot store {n} images");
        }
        assert_eq!(ctrl.history().len(), n);
    } else {
        assert!(ctrl.history().len() > 1);
    }
    Setup { ctrl, q, qd, frame }
}

macro_rules! tick_per_feature {
    ($($fn:ident: $m:ident, $n:literal, $scn:expr;)*) => {
        mod tick_per_feature { $(
            #[divan::bench]
            fn $fn(b: super::Bencher) {
                use super::*;
                let mut s = setup::<$n>($scn, feature(stringify!($m)), None);
                b.bench_local(|| {
                    s.ctrl
                        .tick(black_box(&s.q), black_box(&s.qd), black_box(&s.frame))
                        .unwrap()
                });
            }
        )* }
    };
}

tick_per_feature! {
    arm3_point: point, 3, "point_arm3";
    arm3_line: line, 3, "line_arm3";
    arm3_distance: distance, 3, "distance_arm3";
    arm3_angle: angle, 3, "paper_angle";
    arm3_angle_persp: angle_persp, 3, "angle_persp_arm3";
    arm3_centroid: centroid, 3, "centroid_arm3";
    arm3_area_paper: area_paper, 3, "area_paper_arm3";
    arm3_area_det: area_det, 3, "area_det_arm3";
    ur5_points3: points3, 6, "points3_ur5";
}

const STORED: [usize; 4] = [1, 10, 100, 1000];

macro_rules! stored_images {
    ($($fn:ident: $m:ident, $n:literal, $scn:expr;)*) => {
        mod stored_images {
            mod accumulated { $(
                #[divan::bench(args = super::super::STORED, sample_count = 200)]
                fn $fn(b: super::super::Bencher, n: usize) {
                    use super::super::*;
                    let mut s = setup::<$n>($scn, feature(stringify!($m)), Some(n));
                    b.bench_local(|| {
                        s.ctrl
                            .tick(black_box(&s.q), black_box(&s.qd), black_box(&s.frame))
                            .unwrap()
                    });
                }
            )* }
            mod plain_sum { $(
                #[divan::bench(args = super::super::STORED, sample_count = 200)]
                fn $fn(b: super::super::Bencher, n: usize) {
                    use super::super::*;
                    let mut s = setup::<$n>($scn, feature(stringify!($m)), Some(n));
                    let t = s.ctrl.period();
                    let gamma_inv = s.ctrl.gamma_inv().to_vec();
                    let mut next = vec![0.0; gamma_inv.len()];
                    b.bench_local(|| {
                        let cmd = s
                            .ctrl
                            .evaluate(black_box(&s.q), black_box(&s.qd), black_box(&s.frame))
                            .unwrap();
                        let yxi = s.ctrl.last_regressor_term();
                        let theta = s.ctrl.theta_hat();
                        let hist = s.ctrl.history().plain_sum(theta);
                        next.copy_from_slice(theta);
                        for (k, x) in next.iter_mut().enumerate() {
                            *x -= t * gamma_inv[k] * (yxi[k] + hist[k]);
                        }
                        // not stored back: explicit Euler on the stiff history term diverges
                        black_box(&next);
                        cmd
                    });
                }
            )* }
        }
    };
}

stored_images! {
    arm3_angle: angle, 3, "paper_angle";
    ur5_points3: points3, 6, "points3_ur5";
}
