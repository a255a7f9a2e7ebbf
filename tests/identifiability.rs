//! The reduced (base) parameterization θ_b = G θ_raw (vs_derive::identify) against
//! the raw monomials, and parameter convergence under persistent excitation.
//!
//! * `raw_and_reduced_agree`: at random states, the two forms give the same ẑ, Â_c,
//!   ∂ẑ/∂ξ and τ (θ̂_b = G θ̂_raw); the raw regressors are the reduced ones times G
//!   (`Y_raw = Y_b G`, `W_raw = W_b G`, same ζ), so the adaptive law maps through G:
//!   `G dθ̂_raw = dθ̂_b` when `Γ_b⁻¹ = G Γ_raw⁻¹ Gᵀ`.
//! * `*_converges_under_persistent_excitation`: the history is filled with images from
//!   random camera poses around the start (persistent excitation: 6-DOF exploration
//!   views; the 3-DOF arm alone reaches only a 3-parameter family of poses, which does
//!   not excite every direction of θ), K3 is set so that the slowest
//!   identifiable direction settles within the run, and the closed loop drives Δy → 0
//!   and θ̂_b → θ_b (up to scale for homogeneous features: the angle between θ̂ and θ)
//!   for every built-in, in both forms where they differ. Where the generic rank is
//!   below dim θ_b (area_paper: its p and z share a factor, see `vs inspect
//!   --identifiability`; the raw forms) the error is measured in the identifiable
//!   subspace and the null dimension is checked.

#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use crate::sim_support::scenario;
use nalgebra::{DMatrix, SVector};
use vs_runtime::camera::{Frame, NoiseRng};
use vs_runtime::controller::camera_rt;
use vs_runtime::feature::{c_of, FeatureModel, ObservationBuf};
use vs_sim::scenario::{PolicyName, Scenario};
use vs_sim::sim::Simulation;

/// The compiled feature of a generated module (`vs_generated::x` or
/// `vs_generated::raw::x`) as a run-time model.
macro_rules! compiled {
    ($f:path) => {{
        let m: Arc<dyn FeatureModel> = Arc::new(vs_runtime::compiled!($f));
        m
    }};
}

fn rel(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-9 * scale.max(1e-300)
}

/// A noise-free frame of the scenario's true geometry seen from camera pose (r, t),
/// if the feature is in view.
fn frame_from<const N: usize>(
    sim: &Simulation<N>,
    r: &[[f64; 3]; 3],
    t: &[f64; 3],
) -> Option<Frame> {
    let f = sim.feature();
    let mut o = ObservationBuf::new(f.info());
    let mut scratch = vec![0.0; f.scratch_len()];
    f.observe(r, t, sim.camera().k(), sim.lambda(), &mut o, &mut scratch);
    let ok = o.min_depth > 0.05
        && o.y.iter().chain(o.s.iter()).all(|v| v.is_finite())
        && o.bbox[0] >= 0.0
        && o.bbox[1] >= 0.0
        && o.bbox[2] <= 640.0
        && o.bbox[3] <= 480.0;
    ok.then(|| Frame {
        t: 0.0,
        y: o.y,
        s: o.s,
        r: *r,
        c: c_of(r, t),
    })
}

/// A noise-free frame at robot configuration `q`.
fn frame_at<const N: usize>(sim: &Simulation<N>, q: &SVector<f64, N>) -> Option<Frame> {
    let (r, t) = camera_rt(sim.plant(), q);
    frame_from(sim, &r, &t)
}

/// `n` camera poses around the start pose: rotated by up to `rot` rad about a random
/// axis, moved by up to `dist` m along each axis (6-DOF exploration images).
fn poses_around<const N: usize>(sim: &Simulation<N>, rot: f64, dist: f64, n: usize) -> Vec<Frame> {
    let (r0, t0) = camera_rt(sim.plant(), sim.state().0);
    let r0 = nalgebra::Matrix3::from_fn(|i, j| r0[i][j]);
    let mut rng = NoiseRng::new(42);
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < n && tries < 50 * n {
        tries += 1;
        let mut u = || 2.0 * rng.uniform() - 1.0;
        let w = nalgebra::Vector3::new(u(), u(), u()) * rot;
        let rr = r0 * nalgebra::Rotation3::new(w).into_inner();
        let r = [
            [rr[(0, 0)], rr[(0, 1)], rr[(0, 2)]],
            [rr[(1, 0)], rr[(1, 1)], rr[(1, 2)]],
            [rr[(2, 0)], rr[(2, 1)], rr[(2, 2)]],
        ];
        let t = [t0[0] + dist * u(), t0[1] + dist * u(), t0[2] + dist * u()];
        if let Some(f) = frame_from(sim, &r, &t) {
            out.push(f);
        }
    }
    out
}

/// Random configurations within ±`spread` rad of `q0`.
fn configurations<const N: usize>(
    q0: &SVector<f64, N>,
    spread: f64,
    n: usize,
) -> Vec<SVector<f64, N>> {
    let mut rng = NoiseRng::new(42);
    (0..n)
        .map(|_| SVector::from_fn(|i, _| q0[i] + spread * (2.0 * rng.uniform() - 1.0)))
        .collect()
}

/// Same images, same state: the raw and the reduced controllers (see the module docs).
fn check_pair<const N: usize>(
    name: &str,
    reduced: Arc<dyn FeatureModel>,
    raw: Arc<dyn FeatureModel>,
    g: &[(usize, usize, f64)],
) {
    let (ib, ir) = (reduced.info().clone(), raw.info().clone());
    assert_eq!((ib.m, ib.l, ib.s), (ir.m, ir.l, ir.s), "{name}: sizes");
    let (m, pb, pr) = (ib.m, ib.p, ir.p);
    let raw_homogeneous = ir.homogeneous;
    let mut scn = scenario(name);
    scn.file.adaptation.policy = PolicyName::FirstDistinct;
    let mut sb = scn.build::<N>(reduced).unwrap();
    let mut sr = scn.build::<N>(raw).unwrap();
    let gm = {
        let mut m = DMatrix::<f64>::zeros(pb, pr);
        for &(j, k, v) in g {
            m[(j, k)] = v;
        }
        m
    };
    // θ̂_b = G θ̂_raw at the start, and the true θ too
    let tb = DMatrix::from_column_slice(pb, 1, sb.controller().theta_hat());
    let tr = DMatrix::from_column_slice(pr, 1, sr.controller().theta_hat());
    assert!(
        (&tb - &gm * &tr).amax() <= 1e-12 * tb.amax(),
        "{name}: θ̂_b ≠ G θ̂_raw"
    );
    let q0 = *sb.state().0;
    let qs = configurations(&q0, 0.15, 40);
    for q in &qs {
        if let Some(f) = frame_at(&sb, q) {
            sb.controller_mut().offer_frame(&f);
            sr.controller_mut().offer_frame(&f);
        }
    }
    assert_eq!(
        sb.controller().history().len(),
        sr.controller().history().len()
    );
    assert!(
        sb.controller().history().len() > 3,
        "{name}: too few images"
    );
    let mut rng = NoiseRng::new(3);
    let mut checked = 0;
    for q in &qs {
        let Some(frame) = frame_at(&sb, q) else {
            continue;
        };
        let qd: SVector<f64, N> = SVector::from_fn(|_, _| 0.3 * (2.0 * rng.uniform() - 1.0));
        let cb = sb.controller_mut().evaluate(q, &qd, &frame).unwrap();
        let cr = sr.controller_mut().evaluate(q, &qd, &frame).unwrap();
        let (yb, yr) = (
            sb.controller().last_regressor_term().to_vec(),
            sr.controller().last_regressor_term().to_vec(),
        );
        let (zb, zr) = (sb.controller().last_z_hat(), sr.controller().last_z_hat());
        let tscale = cb.tau.amax();
        for i in 0..N {
            assert!(
                rel(cb.tau[i], cr.tau[i], tscale),
                "{name}: τ differs: {} vs {}",
                cb.tau,
                cr.tau
            );
        }
        for i in 0..m {
            assert!(rel(zb[i], zr[i], zb[i].abs()), "{name}: ẑ differs");
        }
        // Y_rawᵀξ = Gᵀ (Y_bᵀξ), and the history terms likewise: u_raw = Gᵀ u_b
        let (mut ab, mut ar) = (vec![0.0; pb], vec![0.0; pr]);
        sb.controller()
            .history()
            .accumulated(sb.controller().theta_hat(), &mut ab);
        sr.controller()
            .history()
            .accumulated(sr.controller().theta_hat(), &mut ar);
        let ub = DMatrix::from_fn(pb, 1, |j, _| yb[j] + ab[j]);
        let ur = DMatrix::from_fn(pr, 1, |k, _| yr[k] + ar[k]);
        let gtub = gm.transpose() * &ub;
        let us = ur.amax().max(gtub.amax());
        assert!((&ur - &gtub).amax() <= 1e-9 * us, "{name}: u_raw ≠ Gᵀ u_b");
        // dθ̂ through G: G dθ̂_raw = −G Γ⁻¹ Gᵀ u_b, the reduced law with Γ_b⁻¹ = G Γ⁻¹ Gᵀ
        // (unprojected: a homogeneous feature's scale normalization is per form)
        let ginv = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(
            sr.controller().gamma_inv(),
        ));
        let rate_r: Vec<f64> = (-(&ginv * &ur)).iter().copied().collect();
        if !raw_homogeneous {
            let mut law = vec![0.0; pr];
            sr.controller().theta_rate(&yr, &mut law);
            for k in 0..pr {
                assert!(
                    rel(law[k], rate_r[k], rate_r[k].abs()),
                    "{name}: theta_rate"
                );
            }
        }
        let gamma_b_inv = &gm * &ginv * gm.transpose();
        let want = -(&gamma_b_inv * &ub);
        let got = &gm * DMatrix::from_column_slice(pr, 1, &rate_r);
        assert!(
            (&want - &got).amax() <= 1e-9 * want.amax().max(1e-300),
            "{name}: G dθ̂_raw ≠ dθ̂_b"
        );
        checked += 1;
    }
    assert!(checked > 10, "{name}: only {checked} states");
    // and W, ζ directly: W_raw = W_b G, same ζ
    for (wb, wr) in sb
        .controller()
        .history()
        .images()
        .zip(sr.controller().history().images())
    {
        for i in 0..m {
            let wbm = DMatrix::from_row_slice(1, pb, wb.w_row(i));
            let prod = &wbm * &gm;
            for k in 0..pr {
                assert!(
                    rel(wr.w_row(i)[k], prod[(0, k)], prod.amax()),
                    "{name}: W_raw ≠ W_b G"
                );
            }
            assert!(
                rel(wr.zeta[i], wb.zeta[i], wb.zeta[i].abs()),
                "{name}: ζ differs"
            );
        }
    }
}

macro_rules! pair {
    ($m:ident, $n:literal, $scn:expr) => {{
        use vs_generated::raw::$m as r;
        use vs_generated::$m as b;
        assert_eq!(b::RAW_THETA_DIM, r::THETA_DIM);
        check_pair::<$n>(
            $scn,
            compiled!(vs_generated::$m),
            compiled!(vs_generated::raw::$m),
            &b::G_ENTRIES,
        )
    }};
}

#[test]
fn raw_and_reduced_agree() {
    pair!(angle_persp, 3, "angle_persp_arm3");
    pair!(centroid, 3, "centroid_arm3");
    pair!(area_det, 3, "area_det_arm3");
    pair!(area_paper, 3, "area_paper_arm3");
}

/// Result of one persistently excited run.
struct Pe {
    final_abs_error: f64,
    initial_abs_error: f64,
    /// ‖θ̂ − θ*‖ / ‖θ*‖ at the end, in the identifiable subspace (the whole space
    /// when P has full rank on the normalization hyperplane).
    rel_error: f64,
    /// Angle between θ̂ and θ (rad) at the end.
    angle: f64,
    /// dim θ minus the rank of the stacked W of the stored images.
    null_dim: usize,
    /// `(t, ‖θ̂ − θ‖ / ‖θ‖)` over the run.
    series: Vec<(f64, f64)>,
}

/// Fills the history with images of random configurations, sets K3 so the slowest
/// identifiable direction of the history term settles in ~50 ticks, runs.
fn persistently_excited<const N: usize>(
    name: &str,
    feature: Arc<dyn FeatureModel>,
    duration: f64,
) -> Pe {
    let (m, p) = (feature.info().m, feature.info().p);
    let build = |k3_factor: f64| -> Simulation<N> {
        let mut scn: Scenario = scenario(name);
        scn.file.adaptation.policy = PolicyName::FirstDistinct;
        scn.file.adaptation.capacity = (4 * p / m).max(40);
        scn.file.timing.duration = duration;
        for k in scn.file.gains.k3.0.iter_mut() {
            *k = if *k > 0.0 {
                *k * k3_factor
            } else {
                k3_factor * 1e-12
            };
        }
        let mut sim = scn.build::<N>(feature.clone()).unwrap();
        for f in poses_around(&sim, 0.3, 0.15, 4 * p / m + 40) {
            sim.controller_mut().offer_frame(&f);
        }
        sim
    };
    let sim = build(1.0);
    // eigenvalues of T Γ^{-½} P Γ^{-½}: scale K3 so that the smallest one of the
    // identifiable directions is 1 (the implicit step is stable for any value)
    let (_, null0) = stacked_rank(&sim);
    let small = smallest_identifiable_rate(&sim, &null0);
    assert!(small.is_finite() && small > 0.0, "{name}: empty history");
    let mut sim = build(1.0 / small);
    let (_, null) = stacked_rank(&sim);
    let s = sim.run(name, |_, _| {});
    assert_eq!(s.failure, None, "{name}: {s}");
    eprintln!("{name} (P = {p}): {s}");
    // the error after removing its best fit by null directions (least squares)
    let theta = sim.theta_true();
    let th = sim.controller().theta_hat();
    let d = DMatrix::from_fn(p, 1, |k, _| th[k] - theta[k]);
    let resid = if null.ncols() == 0 {
        d.clone()
    } else {
        let a = null.clone().svd(true, true).solve(&d, 1e-12).unwrap();
        &d - &null * a
    };
    let tnorm = theta.iter().map(|x| x * x).sum::<f64>().sqrt();
    let err = resid.norm() / tnorm;
    Pe {
        final_abs_error: s.final_abs_error,
        initial_abs_error: s.initial_abs_error,
        rel_error: err,
        angle: s.theta_angle_final.unwrap_or(f64::NAN),
        null_dim: null.ncols(),
        series: {
            let log = sim.log();
            (0..log.len())
                .map(|i| (log.t(i), log.theta_err(i) / tnorm))
                .collect()
        },
    }
}

/// Rank of the stacked W of the stored images (rows and columns scaled to unit norm,
/// singular values relative to the largest above 1e-9, as `vs inspect
/// --identifiability`), and a basis of its null space in θ coordinates.
fn stacked_rank<const N: usize>(sim: &Simulation<N>) -> (usize, DMatrix<f64>) {
    let (m, p) = (sim.feature().info().m, sim.feature().info().p);
    let imgs = sim.controller().history().images();
    let mut rows: Vec<f64> = Vec::new();
    for img in imgs {
        for i in 0..m {
            let n = img
                .w_row(i)
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
                .max(1e-300);
            rows.extend(img.w_row(i).iter().map(|x| x / n));
        }
    }
    let mut w = DMatrix::from_row_slice(rows.len() / p, p, &rows);
    let mut scale = vec![1.0; p];
    for (k, mut col) in w.column_iter_mut().enumerate() {
        let n = col.norm();
        if n > 0.0 {
            col /= n;
            scale[k] = n;
        }
    }
    assert!(w.nrows() >= p, "too few stored rows for the rank");
    let svd = w.svd(false, true);
    let vt = svd.v_t.unwrap();
    let top = svd.singular_values.max();
    let null: Vec<usize> = (0..p)
        .filter(|&i| svd.singular_values[i] <= 1e-9 * top)
        .collect();
    let basis = DMatrix::from_fn(p, null.len(), |k, c| vt[(null[c], k)] / scale[k]);
    (p - null.len(), basis)
}

/// Smallest Rayleigh quotient of `T Γ^{-½} P Γ^{-½}` on the complement of the null
/// directions: the slowest rate of the history term in an identifiable direction.
fn smallest_identifiable_rate<const N: usize>(sim: &Simulation<N>, null: &DMatrix<f64>) -> f64 {
    let p = sim.feature().info().p;
    let (lam, vecs) = spectrum(sim);
    let g = sim.controller().gamma();
    // null directions in the Γ^{½}-scaled coordinates, orthonormalized
    let nb = DMatrix::from_fn(p, null.ncols(), |k, c| null[(k, c)] * g[k].sqrt());
    let q = if nb.ncols() > 0 { nb.qr().q() } else { nb };
    let mut best = f64::INFINITY;
    for i in 0..p {
        let v = vecs.column(i).into_owned();
        let along = if q.ncols() > 0 {
            (q.transpose() * &v).norm()
        } else {
            0.0
        };
        if along < 0.5 {
            best = best.min(lam[i]);
        }
    }
    best
}

/// Eigen-decomposition of `T Γ^{-½} P Γ^{-½}` of the controller's history.
fn spectrum<const N: usize>(sim: &Simulation<N>) -> (Vec<f64>, DMatrix<f64>) {
    let c = sim.controller();
    let n = sim.feature().info().p;
    let p = c.history().p_matrix();
    let gi = c.gamma_inv();
    let t = c.period();
    let m = DMatrix::from_fn(n, n, |i, j| {
        t * 0.5 * (p[i * n + j] + p[j * n + i]) * (gi[i] * gi[j]).sqrt()
    });
    let e = m.symmetric_eigen();
    (e.eigenvalues.iter().copied().collect(), e.eigenvectors)
}

macro_rules! pe_test {
    ($test:ident, $path:path, $n:literal, $scn:expr, $dur:expr, $null:expr) => {
        pe_test!($test, $path, $n, $scn, $dur, $null, 1e-5);
    };
    ($test:ident, $path:path, $n:literal, $scn:expr, $dur:expr, $null:expr, $tol:expr) => {
        #[test]
        fn $test() {
            use $path as f;
            let r = persistently_excited::<$n>($scn, compiled!($path), $dur);
            eprintln!(
                "{}: |Δy| {:.3e} → {:.3e}, rel. θ error (identifiable part) {:.3e}, angle {:.3e} rad, null dim {}",
                $scn, r.initial_abs_error, r.final_abs_error, r.rel_error, r.angle, r.null_dim
            );
            assert!(r.final_abs_error <= 1e-3 * r.initial_abs_error, "{}: Δy did not converge", $scn);
            assert_eq!(r.null_dim, $null, "{}: null dimension of the excited history", $scn);
            assert!(r.rel_error <= $tol, "{}: θ̂ did not converge: {:.3e}", $scn, r.rel_error);
            if $null == 0 || f::HOMOGENEOUS && $null == 1 {
                // fully identified (up to scale): θ̂ itself converges
                assert!(r.angle <= 1e-5, "{}: angle {:.3e} rad", $scn, r.angle);
            }
        }
    };
}

// null dims (`vs inspect NAME --identifiability`): the scale (1) of homogeneous
// features (raw angle_persp 1 more: a relation between its coefficient functions
// that holds for rotations only, folded into the reduced form); area_paper 3 (from the factor cz1 that its p and z share:
// they depend on the geometry, no constant G removes them); the raw forms their
// structural dependencies on top
pe_test!(
    point_converges_under_persistent_excitation,
    vs_generated::point,
    3,
    "point_arm3",
    3.0,
    0
);
pe_test!(
    line_converges_under_persistent_excitation,
    vs_generated::line,
    3,
    "line_arm3",
    3.0,
    1
);
pe_test!(
    distance_converges_under_persistent_excitation,
    vs_generated::distance,
    3,
    "distance_arm3",
    3.0,
    0
);
pe_test!(
    angle_converges_under_persistent_excitation,
    vs_generated::angle,
    3,
    "paper_angle",
    4.0,
    1
);
pe_test!(
    angle_persp_converges_under_persistent_excitation,
    vs_generated::angle_persp,
    3,
    "angle_persp_arm3",
    3.0,
    1
);
pe_test!(
    angle_persp_raw_converges_in_the_image_only,
    vs_generated::raw::angle_persp,
    3,
    "angle_persp_arm3",
    3.0,
    2
);
pe_test!(
    centroid_converges_under_persistent_excitation,
    vs_generated::centroid,
    3,
    "centroid_arm3",
    3.0,
    0
);
pe_test!(
    centroid_raw_converges_in_the_image_only,
    vs_generated::raw::centroid,
    3,
    "centroid_arm3",
    3.0,
    44
);
pe_test!(
    area_det_converges_under_persistent_excitation,
    vs_generated::area_det,
    3,
    "area_det_arm3",
    3.0,
    0
);
pe_test!(
    area_paper_converges_under_persistent_excitation,
    vs_generated::area_paper,
    3,
    "area_paper_arm3",
    3.0,
    3
);
pe_test!(
    points3_converges_under_persistent_excitation,
    vs_generated::points3,
    6,
    "points3_ur5",
    12.0,
    0
);
pe_test!(
    area_det_raw_converges_in_the_image_only,
    vs_generated::raw::area_det,
    3,
    "area_det_arm3",
    3.0,
    40
);
// raw area_paper: 159 parameters, 113 of them null directions; with its slowest
// identifiable rate scaled to 1, T·λmax(Γ⁻¹P) is about 1.9e12, so the implicit step's
// solve alone leaves about 1.9e12 × 1.1e-16 ≈ 2e-4 of relative error in the worst
// case: the residual at the end is a rounding floor, not a rate (5.6e-6 before the
// generated sums and products were re-associated by `simplify::shared_pairs`, which
// changes no value beyond rounding; 3.5e-5 after). Its bound is that floor.
pe_test!(
    area_paper_raw_converges_in_the_image_only,
    vs_generated::raw::area_paper,
    3,
    "area_paper_arm3",
    3.0,
    113,
    2e-4
);

/// Parameter error against time for the centroid in both forms (the README's plot):
/// the reduced θ̂_b converges, the raw θ̂ cannot (44 null directions), while both
/// drive the image error to zero. Writes `centroid_theta_error.{png,svg}` into
/// `$VS_PLOT_DIR` (default: the target directory); `VS_PLOT_DIR=$PWD/docs/img cargo test
/// -p vs-tests --test identifiability centroid_parameter_error_plot` refreshes the docs.
#[test]
fn centroid_parameter_error_plot() {
    use vs_generated::centroid as b;
    use vs_generated::raw::centroid as r;
    let red = persistently_excited::<3>("centroid_arm3", compiled!(vs_generated::centroid), 3.0);
    let raw =
        persistently_excited::<3>("centroid_arm3", compiled!(vs_generated::raw::centroid), 3.0);
    let last = |p: &Pe| p.series.last().unwrap().1;
    assert!(last(&red) <= 1e-6, "reduced: {}", last(&red));
    assert!(last(&raw) >= 1e-2, "raw: {}", last(&raw));
    let dir = std::env::var_os("VS_PLOT_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join(format!("vs-plot-{}", std::process::id())));
    std::fs::create_dir_all(&dir).unwrap();
    let plot = vs_sim::plot::LinePlot {
        title: "centroid on arm3, persistently excited: parameter error",
        x_label: "t (s)",
        y_label: "||theta_hat - theta|| / ||theta||",
        log_y: true,
        series: vec![
            vs_sim::plot::Series {
                name: format!("reduced, dim theta_b = {}", b::THETA_DIM),
                points: red.series.clone(),
            },
            vs_sim::plot::Series {
                name: format!("raw monomials, dim theta = {}", r::THETA_DIM),
                points: raw.series.clone(),
            },
        ],
    };
    let stem = dir.join("centroid_theta_error");
    plot.write(&stem).unwrap();
    assert!(stem.with_extension("png").metadata().unwrap().len() > 1000);
}
