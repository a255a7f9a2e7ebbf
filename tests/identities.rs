//! Numeric identities of every generated feature at many random
//! configurations (DESIGN §2–3), against independent evidence:
//! - `Z ẏ = A_c ξ` with ẏ a central finite difference of `observe` along a
//!   random camera twist ξ (observe is built directly from the DSL, not from
//!   the expanded polynomials, so this checks expansion and derivation);
//! - `ż = ∂z/∂ξ · ξ` the same way, and `ẑ(θ) = z`;
//! - the Y_c identity `−(Â_c − A_c)ᵀ BΔy − ½ Σ Δy_i (BΔy)_i (∂ẑ_i − ∂z_i)/∂ξ = Y_c (θ̂ − θ)`;
//! - `e = W θ̂ + ζ = W (θ̂ − θ)`, and `e(θ) = 0`.
#![allow(clippy::needless_range_loop)] // index formulas read like the math

use vs_runtime::feature::Feature;
use vs_tests::{assert_close, intrinsics, random_config, random_twist, Rng};

const CONFIGS: usize = 60;

fn check<F, const M: usize, const P: usize, const L: usize, const S: usize>(
    params: &[(&str, &str, usize, usize)],
    seed: u64,
) where
    F: Feature<M, P, L, S>,
{
    let mut rng = Rng::new(seed);
    let mut checked = 0;
    let mut attempts = 0;
    while checked < CONFIGS {
        attempts += 1;
        assert!(
            attempts < 20 * CONFIGS,
            "{}: too few usable configurations",
            F::NAME
        );
        let k = intrinsics(&mut rng);
        let (pose, lam) = random_config(&mut rng, params, L);
        let lambda: [f64; L] = lam.try_into().unwrap();
        let (r, t, c) = (pose.r_arr(), pose.t_arr(), pose.c_arr());
        let obs = F::observe(&r, &t, &k, &lambda);
        // skip near-degenerate configurations (z ≈ 0, e.g. a line through the optical centre)
        let zscale = obs.z.iter().fold(0.0f64, |a, z| a.max(z.abs()));
        if obs.z.iter().any(|z| z.abs() < 1e-3 * zscale) || !obs.y.iter().all(|y| y.is_finite()) {
            continue;
        }
        checked += 1;
        let theta = F::theta_of(&lambda);
        let zh = F::z_hat(&r, &c, &k, &obs.s, &theta);
        for i in 0..M {
            assert_close(
                &format!("{} z_hat(θ)[{i}] = z", F::NAME),
                zh[i],
                obs.z[i],
                1e-10,
                0.0,
            );
        }
        // finite difference along a random twist
        let xi = random_twist(&mut rng);
        let h = 1e-6;
        let (p1, p0) = (pose.moved(&xi, h), pose.moved(&xi, -h));
        let o1 = F::observe(&p1.r_arr(), &p1.t_arr(), &k, &lambda);
        let o0 = F::observe(&p0.r_arr(), &p0.t_arr(), &k, &lambda);
        let ac = F::a_c(&r, &c, &k, &obs.s, &obs.y, &theta);
        let dz = F::dz_dxi(&r, &c, &k, &obs.s, &theta);
        for i in 0..M {
            let ydot = (o1.y[i] - o0.y[i]) / (2.0 * h);
            let zdot = (o1.z[i] - o0.z[i]) / (2.0 * h);
            let lhs = obs.z[i] * ydot;
            let rhs: f64 = (0..6).map(|j| ac[i][j] * xi[j]).sum();
            // scale: the size of the individual terms of A_c ξ
            let scale: f64 = (0..6).map(|j| (ac[i][j] * xi[j]).abs()).sum();
            assert_close(
                &format!("{} Z ẏ = A_c ξ, row {i}", F::NAME),
                lhs,
                rhs,
                2e-5,
                scale,
            );
            let rhs_z: f64 = (0..6).map(|j| dz[i][j] * xi[j]).sum();
            let scale_z: f64 = (0..6).map(|j| (dz[i][j] * xi[j]).abs()).sum();
            assert_close(
                &format!("{} ż = ∂z/∂ξ ξ, row {i}", F::NAME),
                zdot,
                rhs_z,
                2e-5,
                scale_z,
            );
        }
        // Y_c identity at a random θ̂ (any vector: the identity is linear in θ̂ − θ)
        let mut th_hat = [0.0; P];
        for (k, v) in th_hat.iter_mut().enumerate() {
            *v =
                theta[k] * rng.uniform(0.5, 1.5) + rng.uniform(-0.2, 0.2) * theta[k].abs().max(0.1);
        }
        let mut dy = [0.0; M];
        let mut b = [0.0; M];
        for i in 0..M {
            dy[i] = rng.uniform(-1.0, 1.0) * obs.y[i].abs().max(1.0) * 0.1;
            b[i] = rng.uniform(0.5, 2.0);
        }
        let ac_hat = F::a_c(&r, &c, &k, &obs.s, &obs.y, &th_hat);
        let dz_hat = F::dz_dxi(&r, &c, &k, &obs.s, &th_hat);
        let yc = F::y_c(&r, &c, &k, &obs.s, &obs.y, &dy, &b);
        for j in 0..6 {
            let mut lhs = 0.0;
            let mut scale = 0.0;
            for i in 0..M {
                let u = b[i] * dy[i];
                let a = -(ac_hat[i][j] - ac[i][j]) * u;
                let d = -0.5 * dy[i] * u * (dz_hat[i][j] - dz[i][j]);
                lhs += a + d;
                scale += (ac_hat[i][j] * u).abs() + (0.5 * dy[i] * u * dz_hat[i][j]).abs();
            }
            let rhs: f64 = (0..P).map(|k| yc[j][k] * (th_hat[k] - theta[k])).sum();
            assert_close(
                &format!("{} Y_c identity, twist {j}", F::NAME),
                lhs,
                rhs,
                1e-9,
                scale,
            );
        }
        // e = W θ̂ + ζ = W (θ̂ − θ), e(θ) = 0
        let (w, zeta) = F::w_zeta(&r, &c, &k, &obs.s, &obs.y);
        for i in 0..M {
            let e_hat: f64 = (0..P).map(|k| w[i][k] * th_hat[k]).sum::<f64>() + zeta[i];
            let e_true: f64 = (0..P).map(|k| w[i][k] * theta[k]).sum::<f64>() + zeta[i];
            let w_d: f64 = (0..P).map(|k| w[i][k] * (th_hat[k] - theta[k])).sum();
            let scale: f64 =
                (0..P).map(|k| (w[i][k] * theta[k]).abs()).sum::<f64>() + zeta[i].abs();
            assert_close(
                &format!("{} e(θ) = 0, row {i}", F::NAME),
                e_true,
                0.0,
                1e-9,
                scale,
            );
            assert_close(
                &format!("{} e = W(θ̂ − θ), row {i}", F::NAME),
                e_hat,
                w_d,
                1e-9,
                scale,
            );
        }
    }
}

macro_rules! feature_test {
    ($name:ident, $seed:expr) => {
        #[test]
        fn $name() {
            use vs_generated::$name as f;
            check::<f::Feature, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(
                &f::PARAMS,
                $seed,
            );
        }
    };
}

/// One test per built-in feature (the registry's order gives each its own seed).
macro_rules! feature_tests {
    ($($name:ident),*) => {
        feature_tests!(@seed 1u64; $($name),*);
    };
    (@seed $seed:expr; $name:ident $(, $rest:ident)*) => {
        feature_test!($name, $seed);
        feature_tests!(@seed $seed + 1; $($rest),*);
    };
    (@seed $seed:expr;) => {};
}
vs_generated::for_each_feature!(feature_tests);

/// The identities must be able to fail: a wrong sign in A_c is caught.
#[test]
fn a_wrong_sign_is_caught() {
    use vs_generated::point as f;
    let mut rng = Rng::new(11);
    let k = intrinsics(&mut rng);
    let (pose, lam) = random_config(&mut rng, &f::PARAMS, f::LAMBDA_DIM);
    let lambda: [f64; 3] = lam.try_into().unwrap();
    let obs = f::observe(&pose.r_arr(), &pose.t_arr(), &k, &lambda);
    let ac = f::a_c(
        &pose.r_arr(),
        &pose.c_arr(),
        &k,
        &obs.s,
        &obs.y,
        &f::theta_of(&lambda),
    );
    let xi = [0.0, 0.0, 0.0, 0.2, -0.1, 0.3];
    let h = 1e-6;
    let (p1, p0) = (pose.moved(&xi, h), pose.moved(&xi, -h));
    let y1 = f::observe(&p1.r_arr(), &p1.t_arr(), &k, &lambda).y;
    let y0 = f::observe(&p0.r_arr(), &p0.t_arr(), &k, &lambda).y;
    let lhs = obs.z[0] * (y1[0] - y0[0]) / (2.0 * h);
    // flip the sign of the angular part: the identity must break
    let wrong: f64 = (0..6)
        .map(|j| {
            if j >= 3 {
                -ac[0][j] * xi[j]
            } else {
                ac[0][j] * xi[j]
            }
        })
        .sum();
    let right: f64 = (0..6).map(|j| ac[0][j] * xi[j]).sum();
    assert!((lhs - right).abs() < 1e-5 * right.abs().max(1.0));
    assert!((lhs - wrong).abs() > 1e-2 * right.abs().max(1.0));
}
