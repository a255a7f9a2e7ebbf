//! Closed-loop simulations of every built-in feature on a robot with m ≤ n: the eight
//! single-robot features on `arm3`, `points3` on `ur5`. Each starts from a perturbed
//! configuration with a wrong initial geometry λ̂ (the scenarios `scenarios/<feature>_<robot>.toml`)
//! and runs with the camera and the controller at every integration step.
//!
//! * convergence: `max_i |Δy_i|` at the end below a tight fraction of its initial value,
//!   no failure, θ̂ bounded (`½ ΔθᵀΓΔθ ≤ V(0)` throughout, as V is non-increasing);
//! * Lyapunov: at a small step (controller and camera every step, log every step) V of
//!   eq. 24 never rises by more than a tiny fraction of V(0) between steps (integration
//!   error only).

use crate::sim_support::{every_step, lyapunov_stats, scenario};

/// Runs the convergence and Lyapunov checks for one feature.
macro_rules! feature_test {
    ($test:ident, $m:ident, $n:literal, $scn:literal,
     dt = $dt:expr, duration = $dur:expr, rel_tol = $tol:expr,
     lyap_dt = $ldt:expr, lyap_duration = $ldur:expr, lyap_tol = $ltol:expr) => {
        #[test]
        fn $test() {
            // Convergence.
            let mut scn = scenario($scn);
            every_step(&mut scn, $dt, $dur, 10);
            let (s, log) = run_builtin!($m, $n, &scn);
            eprintln!("{s}");
            assert_eq!(s.failure, None, "{}: run failed", $scn);
            assert!(s.initial_abs_error > 0.0);
            assert!(
                s.final_abs_error <= $tol * s.initial_abs_error,
                "{}: final max|Δy| = {:.3e} > {:.1e} × initial {:.3e}",
                $scn,
                s.final_abs_error,
                $tol,
                s.initial_abs_error
            );
            assert!(s.converged && s.time_to_1pct.is_some());
            let (rise, vpar) = lyapunov_stats(&log);
            assert!(rise <= 1e-3, "{}: V rose by {rise:.3e} V(0) at dt = {}", $scn, $dt);
            assert!(vpar <= 1.0 + 1e-3, "{}: ½ΔθᵀΓΔθ reached {vpar:.4} V(0): θ̂ not bounded by V", $scn);
            assert!(s.theta_hat_max_abs.is_finite() && s.theta_hat_max_abs < 1e3, "{}: |θ̂| = {}", $scn, s.theta_hat_max_abs);
            assert!(s.images_stored > 0, "{}: no image stored", $scn);

            // Lyapunov function at a small step, and at twice that step: the rises are
            // integration error, so they must shrink with the step.
            let lyap = |dt: f64| {
                let mut scn = scenario($scn);
                every_step(&mut scn, dt, $ldur, 1);
                let (s, log) = run_builtin!($m, $n, &scn);
                assert_eq!(s.failure, None, "{}: run failed", $scn);
                assert!(s.v_final < s.v_initial, "{}: V did not decrease", $scn);
                let (rise, vpar) = lyapunov_stats(&log);
                assert!(vpar <= 1.0 + $ltol, "{}: ½ΔθᵀΓΔθ reached {vpar} V(0)", $scn);
                eprintln!(
                    "{}: dt = {:e}: largest rise of V between steps {rise:.3e} V(0), V: {:.4e} → {:.4e}",
                    $scn, dt, s.v_initial, s.v_final
                );
                rise
            };
            let fine = lyap($ldt);
            let coarse = lyap(2.0 * $ldt);
            assert!(fine <= $ltol, "{}: V rose by {fine:.3e} V(0) between steps at dt = {:e}", $scn, $ldt);
            assert!(
                fine <= 1e-12 || fine <= 0.6 * coarse,
                "{}: the rise of V does not shrink with the step ({coarse:.3e} → {fine:.3e} V(0))",
                $scn
            );
        }
    };
}

feature_test!(
    point_on_arm3,
    point,
    3,
    "point_arm3",
    dt = 1e-3,
    duration = 5.0,
    rel_tol = 1e-5,
    lyap_dt = 1e-4,
    lyap_duration = 0.4,
    lyap_tol = 1e-8
);
feature_test!(
    line_on_arm3,
    line,
    3,
    "line_arm3",
    dt = 1e-3,
    duration = 6.0,
    rel_tol = 2e-3,
    lyap_dt = 1e-4,
    lyap_duration = 0.4,
    lyap_tol = 1e-8
);
feature_test!(
    distance_on_arm3,
    distance,
    3,
    "distance_arm3",
    dt = 1e-3,
    duration = 5.0,
    rel_tol = 1e-5,
    lyap_dt = 1e-4,
    lyap_duration = 0.4,
    lyap_tol = 1e-8
);
feature_test!(
    angle_on_arm3,
    angle,
    3,
    "paper_angle",
    dt = 1e-3,
    duration = 8.0,
    rel_tol = 1e-5,
    lyap_dt = 1e-4,
    lyap_duration = 0.4,
    lyap_tol = 1e-8
);
feature_test!(
    angle_persp_on_arm3,
    angle_persp,
    3,
    "angle_persp_arm3",
    dt = 1e-3,
    duration = 5.0,
    rel_tol = 1e-5,
    lyap_dt = 1e-4,
    lyap_duration = 0.4,
    lyap_tol = 1e-8
);
feature_test!(
    centroid_on_arm3,
    centroid,
    3,
    "centroid_arm3",
    dt = 1e-3,
    duration = 5.0,
    rel_tol = 1e-5,
    lyap_dt = 1e-4,
    lyap_duration = 0.4,
    lyap_tol = 1e-8
);
feature_test!(
    area_paper_on_arm3,
    area_paper,
    3,
    "area_paper_arm3",
    dt = 1e-3,
    duration = 3.0,
    rel_tol = 1e-6,
    lyap_dt = 1e-4,
    lyap_duration = 0.3,
    lyap_tol = 1e-8
);
feature_test!(
    area_det_on_arm3,
    area_det,
    3,
    "area_det_arm3",
    dt = 1e-3,
    duration = 3.0,
    rel_tol = 1e-6,
    lyap_dt = 1e-4,
    lyap_duration = 0.3,
    lyap_tol = 1e-8
);
feature_test!(
    points3_on_ur5,
    points3,
    6,
    "points3_ur5",
    dt = 1e-3,
    duration = 8.0,
    rel_tol = 3e-4,
    lyap_dt = 1e-4,
    lyap_duration = 0.2,
    lyap_tol = 1e-8
);
