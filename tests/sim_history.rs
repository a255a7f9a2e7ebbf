//! The image history of the adaptive law: the accumulated form `P θ̂ + r` equals the plain
//! sum `Σ_j W_jᵀ K3 (W_j θ̂ + ζ_j)` over the images a closed-loop run stored, for small and
//! large θ (points, centroid with 19 base parameters, area_paper with 49 and, in the
//! raw form, 159); the stored
//! errors vanish at the true θ; and the two selection policies behave as documented.

#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use crate::sim_support::{every_step, model, scenario};
use vs_runtime::feature::FeatureModel;
use vs_runtime::history::{History, ImageMeta, SelectionPolicy};
use vs_sim::scenario::PolicyName;

/// Runs a scenario for 1.5 s with `feature` (its built-in, or another parameterization of
/// it) and checks the history identities on the stored images.
fn check<const N: usize>(
    name: &str,
    policy: PolicyName,
    feature: Option<Arc<dyn FeatureModel>>,
) -> usize {
    let mut scn = scenario(name);
    let dt = scn.file.timing.dt;
    every_step(&mut scn, dt, 1.5, 10);
    scn.file.adaptation.policy = policy;
    scn.file.adaptation.capacity = 12;
    let feature = feature.unwrap_or_else(|| model(&scn));
    let info = feature.info().clone();
    let (m, p) = (info.m, info.p);
    let mut sim = scn.build::<N>(feature).unwrap();
    let summary = sim.run(name, |_, _| {});
    assert_eq!(summary.failure, None);
    let h = sim.controller().history();
    let l = h.len();
    assert!(l >= 3, "{name}: only {l} images stored");
    assert!(l <= 12);

    // Accumulated vs plain, at the final estimate, at the truth and at a far-off θ.
    let theta_hat = sim.controller().theta_hat().to_vec();
    let truth = sim.theta_true().to_vec();
    let mut far = truth.clone();
    for (k, v) in far.iter_mut().enumerate() {
        *v = 3.0 * *v - 0.7 + 0.01 * k as f64;
    }
    for theta in [&theta_hat, &truth, &far] {
        let mut acc = vec![0.0; p];
        h.accumulated(theta, &mut acc);
        let plain = h.plain_sum(theta);
        // Rounding scale of component k: Σ_j Σ_i K3_i |W_ik| (Σ_a |W_ia θ_a| + |ζ_i|).
        let mut scale = vec![0.0_f64; p];
        for img in h.images() {
            for i in 0..m {
                let mag: f64 = img
                    .w_row(i)
                    .iter()
                    .zip(theta)
                    .map(|(w, t)| (w * t).abs())
                    .sum::<f64>()
                    + img.zeta[i].abs();
                for k in 0..p {
                    scale[k] += h.k3()[i] * img.w_row(i)[k].abs() * mag;
                }
            }
        }
        for k in 0..p {
            assert!(
                (acc[k] - plain[k]).abs() <= 1e-12 * scale[k].max(1e-300),
                "{name}: component {k}: accumulated {} vs plain {}",
                acc[k],
                plain[k]
            );
        }
    }
    // One tick advances θ̂ by the implicit step (Γ + T P) θ̂⁺ = Γ θ̂ − T (Y_cᵀ ξ + r).
    let mut ctrl = sim.controller().clone();
    let (q, qd) = sim.state();
    let (q, qd) = (*q, *qd);
    let frame = sim.latest_frame().unwrap().clone();
    ctrl.evaluate(&q, &qd, &frame).unwrap();
    let yxi = ctrl.last_regressor_term().to_vec();
    let th0 = ctrl.theta_hat().to_vec();
    ctrl.tick(&q, &qd, &frame).unwrap();
    let th1 = ctrl.theta_hat().to_vec();
    let t = ctrl.period();
    let g = ctrl.gamma().to_vec();
    let r = h.r_vector();
    // (Γ + T P) θ̂⁺ = Γ θ̂ − T (Y_cᵀξ + r) − μ c: μ = 0 unless the feature is
    // homogeneous, where the step keeps cᵀθ̂⁺ = κ (controller docs, "Scale")
    let mut res = vec![0.0; p];
    let mut mags = vec![0.0; p];
    for a in 0..p {
        let mut lhs = g[a] * th1[a];
        let mut mag = (g[a] * th1[a]).abs();
        for b in 0..p {
            lhs += t * h.p_row(a)[b] * th1[b];
            mag += (t * h.p_row(a)[b] * th1[b]).abs();
        }
        let rhs = g[a] * th0[a] - t * (yxi[a] + r[a]);
        mags[a] = mag + rhs.abs();
        res[a] = lhs - rhs;
    }
    let mu = match ctrl.scale_constraint() {
        None => {
            assert!(!info.homogeneous);
            vec![0.0; p]
        }
        Some((c, kappa)) => {
            assert!(info.homogeneous);
            let ct: f64 = c.iter().zip(&th1).map(|(a, b)| a * b).sum();
            assert!(
                (ct - kappa).abs() <= 1e-9 * kappa,
                "{name}: cᵀθ̂ = {ct} ≠ κ = {kappa}"
            );
            let cc: f64 = c.iter().map(|x| x * x).sum();
            let m = -res.iter().zip(c).map(|(a, b)| a * b).sum::<f64>() / cc;
            c.iter().map(|x| -m * x).collect()
        }
    };
    for a in 0..p {
        assert!(
            (res[a] - mu[a]).abs() <= 1e-9 * mags[a].max(1e-300),
            "{name}: implicit step residual {} (scale {})",
            res[a] - mu[a],
            mags[a]
        );
    }
    // The continuous law at θ̂ is the accumulated form: −Γ⁻¹ (Y_cᵀ ξ + P θ̂ + r),
    // projected Γ-orthogonally onto cᵀ dθ̂ = 0 for a homogeneous feature.
    let mut rate = vec![0.0; p];
    ctrl.theta_rate(&yxi, &mut rate);
    let mut acc = vec![0.0; p];
    h.accumulated(ctrl.theta_hat(), &mut acc);
    let mut want = vec![0.0; p];
    for a in 0..p {
        want[a] = -(yxi[a] + acc[a]) / g[a];
    }
    if let Some((c, _)) = ctrl.scale_constraint() {
        let cw: f64 = (0..p).map(|a| c[a] * want[a]).sum();
        let cgc: f64 = (0..p).map(|a| c[a] * c[a] / g[a]).sum();
        for a in 0..p {
            want[a] -= cw / cgc * c[a] / g[a];
        }
        let crate_: f64 = (0..p).map(|a| c[a] * rate[a]).sum();
        let scale: f64 = (0..p).map(|a| (c[a] * rate[a]).abs()).sum();
        assert!(
            crate_.abs() <= 1e-12 * scale.max(1e-300),
            "{name}: cᵀ dθ̂ = {crate_}"
        );
    }
    for a in 0..p {
        let tol = 1e-12 * (want[a].abs() + (yxi[a] + acc[a]).abs() / g[a]);
        assert!(
            (rate[a] - want[a]).abs() <= tol.max(1e-300),
            "{name}: rate[{a}]"
        );
    }

    // e_j(θ) = W_j θ + ζ_j = 0 at the true θ (noise-free images).
    let mut e_true = 0.0;
    let mut e_far = 0.0;
    for img in h.images() {
        for i in 0..m {
            let wt: f64 = img.w_row(i).iter().zip(&truth).map(|(w, t)| w * t).sum();
            let wf: f64 = img.w_row(i).iter().zip(&far).map(|(w, t)| w * t).sum();
            let mag: f64 = img
                .w_row(i)
                .iter()
                .zip(&truth)
                .map(|(w, t)| (w * t).abs())
                .sum::<f64>()
                + img.zeta[i].abs();
            e_true = f64::max(e_true, (wt + img.zeta[i]).abs() / mag);
            e_far = f64::max(e_far, (wf + img.zeta[i]).abs() / mag);
        }
    }
    assert!(
        e_true < 1e-9,
        "{name}: relative e_j at the true θ = {e_true:e}"
    );
    assert!(
        e_far > 1e-3,
        "{name}: e_j does not see a wrong θ ({e_far:e})"
    );
    // P is symmetric positive semi-definite: xᵀ P x ≥ 0 on a few vectors.
    let pm = |a: usize, b: usize| h.p_row(a)[b];
    for a in 0..p {
        for b in 0..p {
            assert!(
                (pm(a, b) - pm(b, a)).abs()
                    <= 1e-12 * (pm(a, a).abs() + pm(b, b).abs()).max(1e-300)
            );
        }
    }
    for x in [&truth, &far, &theta_hat] {
        let mut acc = 0.0;
        for a in 0..p {
            for b in 0..p {
                acc += x[a] * pm(a, b) * x[b];
            }
        }
        let norm: f64 = (0..p).map(|a| pm(a, a) * x[a] * x[a]).sum::<f64>().abs();
        assert!(acc >= -1e-9 * norm.max(1e-300), "{name}: xᵀPx = {acc}");
    }
    l
}

macro_rules! check_builtin {
    ($m:ident, $n:literal, $name:expr, $pol:expr) => {{
        check::<$n>($name, $pol, None)
    }};
}

/// The same for the raw form (`vs_generated::raw`, dim θ = 159 for area_paper).
macro_rules! check_raw {
    ($m:ident, $n:literal, $name:expr, $pol:expr) => {{
        let raw: Arc<dyn FeatureModel> = Arc::new(vs_runtime::compiled!(vs_generated::raw::$m));
        check::<$n>($name, $pol, Some(raw))
    }};
}

#[test]
fn accumulated_equals_plain_sum_point_and_points3() {
    check_builtin!(point, 3, "point_arm3", PolicyName::Novelty);
    check_builtin!(point, 3, "point_arm3", PolicyName::FirstDistinct);
    check_builtin!(points3, 6, "points3_ur5", PolicyName::Novelty);
}

#[test]
fn accumulated_equals_plain_sum_large_theta() {
    check_builtin!(centroid, 3, "centroid_arm3", PolicyName::FirstDistinct);
    check_builtin!(area_paper, 3, "area_paper_arm3", PolicyName::Novelty);
    check_raw!(area_paper, 3, "area_paper_arm3", PolicyName::Novelty);
    check_builtin!(angle, 3, "paper_angle", PolicyName::Novelty);
}

fn meta(t: f64, x: f64) -> ImageMeta<'static> {
    ImageMeta {
        t,
        r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        position: [x, 0.0, 0.0],
        y: &[0.0],
    }
}

#[test]
fn novelty_policy_keeps_stacked_w_well_conditioned() {
    // Offers 200 images whose W rows are noisy copies of only two directions, then one of
    // a third: the novelty policy stores few images, spanning exactly the excited
    // directions; first-distinct fills its capacity with redundant images.
    let dirs = [
        [1.0, 0.2, 0.0, 0.0],
        [0.1, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.3],
    ];
    let mut nov = History::new(
        SelectionPolicy::Novelty {
            min_gain: 1.5,
            regularization: 1e-3,
        },
        50,
        &[1.0],
        4,
    );
    let mut fd = History::new(
        SelectionPolicy::FirstDistinct {
            min_translation: 0.01,
            min_rotation: 1.0,
            min_dy: f64::INFINITY,
        },
        50,
        &[1.0],
        4,
    );
    let mut rng = vs_tests::Rng::new(1);
    let mut noise = || rng.uniform(-0.5, 0.5) * 1e-4;
    for j in 0..201 {
        let d = if j == 200 { dirs[2] } else { dirs[j % 2] };
        let w = [
            d[0] + noise(),
            d[1] + noise(),
            d[2] + noise(),
            d[3] + noise(),
        ];
        let m = meta(j as f64, j as f64 * 0.02);
        let wz = |wo: &mut [f64], z: &mut [f64]| {
            wo.copy_from_slice(&w);
            z[0] = 0.0;
        };
        nov.offer(&m, wz);
        fd.offer(&m, wz);
    }
    assert_eq!(fd.len(), 50, "first-distinct fills its capacity");
    assert!(
        nov.len() >= 3 && nov.len() <= 6,
        "novelty stored {} images",
        nov.len()
    );
    // The novelty history took the third direction (the last image).
    assert_eq!(nov.images().last().map(|i| i.t), Some(200.0));
    assert!(
        fd.images().all(|i| i.t < 200.0),
        "first-distinct was full before the new direction came"
    );
}
