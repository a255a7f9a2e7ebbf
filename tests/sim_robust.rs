//! The robust adaptive law (`vs_runtime::controller::Robust`): the depth projection keeps
//! every ẑ above its bound where the paper's law lets it go non-positive, and the dead
//! zone keeps θ̂ from following measurement noise.
use crate::sim_support::{model, scenario_path};
use vs_sim::log::Summary;
use vs_sim::scenario::Scenario;

/// `scenarios/points3_ur5.toml` with lines replaced (`(prefix, new line)`) and extra text
/// appended to its `[adaptation]` table.
fn ur5(lines: &[(&str, &str)], adaptation: &str) -> Scenario {
    let path = scenario_path("points3_ur5");
    let text: String = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .map(|l| {
            let l = lines
                .iter()
                .find(|(p, _)| l.starts_with(p))
                .map_or(l.to_string(), |(_, n)| n.to_string());
            if l == "[adaptation]" {
                format!("[adaptation]\n{adaptation}")
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    Scenario::from_str(&text, path).unwrap_or_else(|e| panic!("{e}"))
}

fn run(scn: &Scenario) -> Summary {
    scn.run::<6>(model(scn), |_, _| {})
        .unwrap_or_else(|e| panic!("{e}"))
        .0
}

/// The far start of issue 13 (137 px away): the paper's law has ẑ ≤ 0 at 326 ticks;
/// with `z_min = 0.05` (m: the points are 0.3–0.4 m deep) never, and θ̂ stays bounded.
#[test]
fn the_depth_projection_keeps_z_hat_positive_on_the_far_ur5_start() {
    let far = [("q0 =", "q0 = [0.06, -1.52, 1.48, -1.62, -1.52, 0.25]")];
    let plain = run(&ur5(&far, ""));
    assert!(plain.depth_warnings > 100, "{plain}");
    assert_eq!(plain.depth_projections, 0);
    let robust = run(&ur5(&far, "z_min = 0.05"));
    assert_eq!(robust.depth_warnings, 0, "{robust}");
    assert!(robust.depth_projections > 0, "{robust}");
    assert_eq!(robust.depth_projections_infeasible, 0, "{robust}");
    assert!(robust.failure.is_none(), "{robust}");
    assert!(robust.theta_hat_max_abs < 1.0, "{robust}");
}

/// At the desired pose under 0.5 px of pixel noise the image error is noise only: the
/// paper's law moves θ̂ with it, a 3 px dead zone (6 σ) freezes it at every tick.
#[test]
fn the_dead_zone_keeps_theta_hat_from_following_noise() {
    let at_goal = [
        ("q0 =", "q0 = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]"),
        ("min_depth", "min_depth = 0.05\nnoise_std = 0.5"),
        ("duration", "duration = 2.0"),
    ];
    let plain = run(&ur5(&at_goal, ""));
    assert!(
        (plain.theta_error_final - plain.theta_error_initial).abs() > 1e-6,
        "{plain}"
    );
    assert_eq!(plain.dead_zone_ticks, 0);
    let frozen = run(&ur5(&at_goal, "dead_zone = 3.0"));
    assert_eq!(
        frozen.theta_error_final, frozen.theta_error_initial,
        "{frozen}"
    );
    // every tick: 2 s at 5 ms
    assert!(frozen.dead_zone_ticks >= 400, "{frozen}");
    assert!(frozen.failure.is_none());
}

/// The far start under 0.5 px of pixel noise: the paper's law lets θ̂ drift from 8° to
/// about 29° off θ with ẑ ≤ 0 at hundreds of ticks and does not settle in 10 s; with the
/// three modifications (depth bound, σ-modification, a dead zone of 3 noise σ) ẑ stays
/// positive, θ̂ stays within 10° of θ and the error settles.
#[test]
fn the_robust_law_keeps_theta_hat_bounded_on_a_noisy_far_start() {
    let far_noisy = [
        ("q0 =", "q0 = [0.06, -1.52, 1.48, -1.62, -1.52, 0.25]"),
        ("min_depth", "min_depth = 0.05\nnoise_std = 0.5"),
    ];
    let plain = run(&ur5(&far_noisy, ""));
    eprintln!("{plain}");
    let deg = |a: Option<f64>| a.unwrap().to_degrees();
    assert!(!plain.converged, "{plain}");
    assert!(plain.depth_warnings > 100, "{plain}");
    assert!(deg(plain.theta_angle_final) > 20.0, "{plain}");
    let robust = run(&ur5(
        &far_noisy,
        "z_min = 0.05\nsigma = 0.5\ndead_zone = 1.5",
    ));
    eprintln!("{robust}");
    assert!(robust.converged, "{robust}");
    assert_eq!(robust.depth_warnings, 0, "{robust}");
    assert!(deg(robust.theta_angle_final) < 10.0, "{robust}");
    assert!(robust.theta_hat_max_abs <= plain.theta_hat_max_abs + 1e-12);
    // σ alone already stops most of the drift (ẑ ≤ 0 at a few ticks only)
    let sigma = run(&ur5(&far_noisy, "sigma = 0.5"));
    assert!(deg(sigma.theta_angle_final) < 10.0, "{sigma}");
    assert!(sigma.depth_warnings < plain.depth_warnings / 5, "{sigma}");
}

/// Bad robust settings are scenario errors naming the field.
#[test]
fn bad_robust_settings_name_the_field() {
    for (extra, want) in [
        ("z_min = [0.1, 0.1]", "adaptation.z_min"),
        ("dead_zone = -1.0", "adaptation.dead_zone: must be ≥ 0"),
        ("sigma = -0.1", "adaptation.sigma: must be ≥ 0"),
    ] {
        let scn = ur5(&[], extra);
        let e = scn.build::<6>(model(&scn)).err().unwrap().to_string();
        assert!(e.contains(want), "{extra}: {e}");
    }
}

/// One tick from an estimate whose depths are below the bound: after the projection
/// every ẑ at that pose is at least `z_min`, and θ̂ is no farther from the true θ in the
/// Γ-norm than the paper's update would have left it (the projection onto a convex set
/// that holds θ is non-expansive towards θ: the Lyapunov argument is kept).
#[test]
fn the_projection_meets_the_bounds_and_does_not_move_away_from_theta() {
    use vs_runtime::camera::Frame;
    use vs_runtime::controller::{camera_rt, Robust};
    use vs_runtime::feature::c_of;
    let scn = ur5(&[], "");
    let sim = scn.build::<6>(model(&scn)).unwrap();
    let (q, qd) = (*sim.state().0, *sim.state().1);
    let info = sim.feature().info().clone();
    let theta = sim.theta_true().to_vec();
    let gamma = sim.controller().gamma().to_vec();
    let (r, t) = camera_rt(sim.plant(), &q);
    let mut obs = vs_runtime::feature::ObservationBuf::new(&info);
    let k = *sim.camera().k();
    let mut scratch = vec![0.0; sim.feature().scratch_len()];
    sim.feature()
        .observe(&r, &t, &k, sim.lambda(), &mut obs, &mut scratch);
    let frame = Frame {
        t: 0.0,
        y: obs.y.clone(),
        s: obs.s.clone(),
        r,
        c: c_of(&r, &t),
    };
    let z_min = vec![0.2; info.m];
    let mut checked = 0;
    // ∂ẑ_row/∂θ (ẑ is affine in θ) at this pose
    let cc0 = c_of(&r, &t);
    let zhat = |th: &[f64], scratch: &mut Vec<f64>| {
        let mut z = vec![0.0; info.m];
        sim.feature()
            .z_hat(&r, &cc0, &k, &obs.s, th, &mut z, scratch);
        z
    };
    let z_true = zhat(&theta, &mut scratch);
    for (row, drop) in [(0, 0.3), (1, 0.5), (2, 1.0)] {
        // an estimate whose depth of `row` is `drop` m shallower than the truth's
        let eta: Vec<f64> = (0..info.p)
            .map(|kk| {
                let mut e = theta.clone();
                e[kk] += 1.0;
                zhat(&e, &mut scratch)[row] - z_true[row]
            })
            .collect();
        let n2: f64 = eta.iter().map(|e| e * e).sum();
        let bad: Vec<f64> = theta
            .iter()
            .zip(&eta)
            .map(|(v, e)| v - drop * e / n2)
            .collect();
        let mut plain = sim.controller().clone();
        plain.set_theta_hat(&bad);
        let mut robust = plain.clone();
        robust.set_robust(Robust {
            z_min: z_min.clone(),
            dead_zone: 0.0,
            sigma: 0.0,
        });
        plain.tick(&q, &qd, &frame).unwrap();
        robust.tick(&q, &qd, &frame).unwrap();
        let mut z = vec![0.0; info.m];
        let cc = c_of(&r, &t);
        sim.feature().z_hat(
            &r,
            &cc,
            &k,
            &obs.s,
            robust.theta_hat(),
            &mut z,
            &mut scratch,
        );
        let mut z_plain = vec![0.0; info.m];
        sim.feature().z_hat(
            &r,
            &cc,
            &k,
            &obs.s,
            plain.theta_hat(),
            &mut z_plain,
            &mut scratch,
        );
        if z_plain.iter().all(|z| *z >= 0.2) {
            continue;
        }
        checked += 1;
        assert_eq!(robust.robust_stats().projected, 1);
        assert!(z.iter().all(|z| *z >= 0.2 - 1e-9), "row {row}: ẑ {z:?}");
        let dist = |th: &[f64]| -> f64 {
            th.iter()
                .zip(&theta)
                .zip(&gamma)
                .map(|((a, b), g)| g * (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        };
        assert!(
            dist(robust.theta_hat()) <= dist(plain.theta_hat()) + 1e-12,
            "row {row}: {} > {}",
            dist(robust.theta_hat()),
            dist(plain.theta_hat())
        );
    }
    assert!(checked >= 2, "{checked} cases violated the bound");
}

/// The σ-modified implicit step solves its equation:
/// `Γ(θ̂⁺ − θ̂)/T + Pθ̂⁺ + r + Y_cᵀξ + σΓ(θ̂⁺ − θ₀) = 0`, with θ₀ the estimate when σ was set.
#[test]
fn the_sigma_step_solves_its_equation() {
    use vs_runtime::controller::Robust;
    let scn = ur5(&[], "");
    let mut sim = scn.build::<6>(model(&scn)).unwrap();
    for _ in 0..300 {
        assert!(sim.advance());
    }
    let frame = sim.latest_frame().unwrap().clone();
    let (q, qd) = (*sim.state().0, *sim.state().1);
    let mut ctrl = sim.controller().clone();
    assert!(ctrl.history().len() > 1);
    let theta0 = ctrl.theta_hat().to_vec();
    let sigma = 2.0;
    ctrl.set_robust(Robust {
        sigma,
        ..Default::default()
    });
    // move θ̂ away from θ₀ first, so that the leakage term is not zero
    let moved: Vec<f64> = theta0.iter().map(|x| x * 1.1 + 0.01).collect();
    ctrl.set_theta_hat(&moved);
    ctrl.tick(&q, &qd, &frame).unwrap();
    let (t, p) = (ctrl.period(), moved.len());
    let (pm, r, g) = (
        ctrl.history().p_matrix(),
        ctrl.history().r_vector(),
        ctrl.gamma(),
    );
    let yxi = ctrl.last_regressor_term();
    let th1 = ctrl.theta_hat();
    for a in 0..p {
        let pth: f64 = (0..p).map(|b| pm[a * p + b] * th1[b]).sum();
        let terms = [
            g[a] * (th1[a] - moved[a]) / t,
            pth,
            r[a],
            yxi[a],
            sigma * g[a] * (th1[a] - theta0[a]),
        ];
        let res: f64 = terms.iter().sum();
        let mag: f64 = terms.iter().map(|x| x.abs()).sum();
        assert!(res.abs() <= 1e-9 * mag, "row {a}: residual {res} of {mag}");
        assert!(
            terms[4].abs() > 1e-6 * mag,
            "the leakage term is not exercised"
        );
    }
}
