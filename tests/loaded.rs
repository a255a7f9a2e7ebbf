//! A feature loaded from its definition at run time (`vs_load::LoadedFeature`, the
//! register-machine programs behind `FeatureModel`) is the compiled feature
//! (`vs_runtime::feature::Compiled`, via `vs_generated::model`): every method gives the
//! same bits at random poses and inputs, for every built-in; and a closed-loop run with it
//! allocates nothing per step.
use std::sync::Arc;

use crate::sim_support::{every_step, scenario};
use vs_load::LoadedFeature;
use vs_runtime::feature::{FeatureModel, ObservationBuf};
use vs_tests::{allocations, Rng};

fn loaded(name: &str) -> LoadedFeature {
    let info = vs_generated::feature_info(name).unwrap();
    LoadedFeature::from_source(info.source, Some(std::path::Path::new(info.file)))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Bit equality of two slices (NaN equal to NaN).
fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

fn check(name: &str) {
    let c = vs_generated::model(name).unwrap();
    let l = loaded(name);
    let (ci, li) = (c.info(), l.info());
    assert_eq!(ci, li, "{name}: info");
    let (m, p, nl, ns) = (ci.m, ci.p, ci.l, ci.s);
    let mut rng = Rng::new(11);
    let mut sc = vec![0.0; c.scratch_len()];
    let mut sl = vec![0.0; l.scratch_len()];
    for case in 0..50 {
        let rot = rng.rotation();
        let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| rot[(i, j)]));
        let t = [
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        ];
        let cc = vs_runtime::feature::c_of(&r, &t);
        let k = [[800.0, 0.5, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]];
        let mut v = |n: usize| (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect::<Vec<f64>>();
        let (lambda, s, y, dy, b, theta) = (v(nl), v(ns), v(m), v(m), v(m), v(p));

        let (mut oc, mut ol) = (ObservationBuf::new(ci), ObservationBuf::new(ci));
        c.observe(&r, &t, &k, &lambda, &mut oc, &mut sc);
        l.observe(&r, &t, &k, &lambda, &mut ol, &mut sl);
        assert!(
            same(&oc.y, &ol.y) && same(&oc.s, &ol.s) && same(&oc.z, &ol.z),
            "{name} case {case}: observe"
        );
        assert!(
            same(&[oc.min_depth], &[ol.min_depth]) && same(&oc.bbox, &ol.bbox),
            "{name} case {case}: observe's depth and box"
        );
        let (mut a, mut b2) = (vec![0.0; p], vec![0.0; p]);
        c.theta_of(&lambda, &mut a, &mut sc);
        l.theta_of(&lambda, &mut b2, &mut sl);
        assert!(same(&a, &b2), "{name}: theta_of");
        let (mut a, mut b2) = (vec![0.0; m], vec![0.0; m]);
        c.z_hat(&r, &cc, &k, &s, &theta, &mut a, &mut sc);
        l.z_hat(&r, &cc, &k, &s, &theta, &mut b2, &mut sl);
        assert!(same(&a, &b2), "{name}: z_hat");
        let (mut a, mut b2) = (vec![[0.0; 6]; m], vec![[0.0; 6]; m]);
        c.a_c(&r, &cc, &k, &s, &y, &theta, &mut a, &mut sc);
        l.a_c(&r, &cc, &k, &s, &y, &theta, &mut b2, &mut sl);
        assert!(same(a.as_flattened(), b2.as_flattened()), "{name}: a_c");
        c.dz_dxi(&r, &cc, &k, &s, &theta, &mut a, &mut sc);
        l.dz_dxi(&r, &cc, &k, &s, &theta, &mut b2, &mut sl);
        assert!(same(a.as_flattened(), b2.as_flattened()), "{name}: dz_dxi");
        let (mut a, mut b2) = (vec![0.0; 6 * p], vec![0.0; 6 * p]);
        c.y_c(&r, &cc, &k, &s, &y, &dy, &b, &mut a, &mut sc);
        l.y_c(&r, &cc, &k, &s, &y, &dy, &b, &mut b2, &mut sl);
        assert!(same(&a, &b2), "{name}: y_c");
        // the fused tick program gives the four functions' bits
        let (mut a1, mut d1, mut z1, mut y1) = (
            vec![[0.0; 6]; m],
            vec![[0.0; 6]; m],
            vec![0.0; m],
            vec![0.0; 6 * p],
        );
        let (mut a2, mut d2, mut z2, mut y2) = (a1.clone(), d1.clone(), z1.clone(), y1.clone());
        for (f, (a, d, z, yc), sc) in [
            (
                &*c as &dyn FeatureModel,
                (&mut a1, &mut d1, &mut z1, &mut y1),
                &mut sc,
            ),
            (
                &l as &dyn FeatureModel,
                (&mut a2, &mut d2, &mut z2, &mut y2),
                &mut sl,
            ),
        ] {
            f.tick_terms(
                &r,
                &cc,
                &k,
                &s,
                &y,
                &dy,
                &b,
                &theta,
                vs_runtime::feature::TickTerms {
                    a_c: a,
                    dz_dxi: d,
                    z_hat: z,
                    y_c: yc,
                },
                sc,
            );
        }
        assert!(
            same(a1.as_flattened(), a2.as_flattened())
                && same(d1.as_flattened(), d2.as_flattened())
                && same(&z1, &z2)
                && same(&y1, &y2),
            "{name}: tick_terms"
        );
        let (mut wa, mut wb, mut za, mut zb) = (
            vec![0.0; m * p],
            vec![0.0; m * p],
            vec![0.0; m],
            vec![0.0; m],
        );
        c.w_zeta(&r, &cc, &k, &s, &y, &mut wa, &mut za, &mut sc);
        l.w_zeta(&r, &cc, &k, &s, &y, &mut wb, &mut zb, &mut sl);
        assert!(same(&wa, &wb) && same(&za, &zb), "{name}: w_zeta");
    }
    // A scratch buffer that is too short gives NaN, not a panic.
    let mut out = vec![0.0; m];
    l.z_hat(
        &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        &[0.0; 3],
        &[[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]],
        &vec![0.0; ns],
        &vec![1.0; p],
        &mut out,
        &mut [],
    );
    assert!(out.iter().all(|x| x.is_nan()), "{name}: {out:?}");
    // A tick or W buffer of the wrong length gives NaN in every buffer of the call.
    let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let kk = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
    let (ss, yy, th) = (vec![0.1; ns], vec![0.1; m], vec![1.0; p]);
    let (mut a, mut d, mut z, mut yc) = (
        vec![[0.0; 6]; m],
        vec![[0.0; 6]; m],
        vec![0.0; m + 1],
        vec![0.0; 6 * p],
    );
    l.tick_terms(
        &eye,
        &[0.0, 0.0, -1.0],
        &kk,
        &ss,
        &yy,
        &yy,
        &yy,
        &th,
        vs_runtime::feature::TickTerms {
            a_c: &mut a,
            dz_dxi: &mut d,
            z_hat: &mut z,
            y_c: &mut yc,
        },
        &mut sl,
    );
    assert!(
        a.as_flattened()
            .iter()
            .chain(d.as_flattened())
            .chain(&z)
            .chain(&yc)
            .all(|x| x.is_nan()),
        "{name}: tick_terms with a wrong z_hat length"
    );
    let (mut w, mut zeta) = (vec![0.0; m * p], vec![0.0; m + 1]);
    l.w_zeta(
        &eye,
        &[0.0, 0.0, -1.0],
        &kk,
        &ss,
        &yy,
        &mut w,
        &mut zeta,
        &mut sl,
    );
    assert!(
        w.iter().chain(&zeta).all(|x| x.is_nan()),
        "{name}: w_zeta with a wrong zeta length"
    );
}

#[test]
fn loaded_features_compute_the_compiled_bits() {
    macro_rules! all {
        ($($n:ident),*) => { $( check(stringify!($n)); )* };
    }
    vs_generated::for_each_feature!(all);
}

/// The paper's scenario and points3 on ur5 with the loaded feature: the whole log is the
/// compiled run's, bit for bit, and 300 simulation steps allocate nothing.
#[test]
fn a_loaded_feature_runs_the_compiled_closed_loop_without_allocating() {
    for (name, dof) in [("paper_angle", 3), ("points3_ur5", 6)] {
        let mut scn = scenario(name);
        let dt = scn.file.timing.dt;
        every_step(&mut scn, dt, 0.5, 1);
        let fname = scn.file.feature.name.clone().unwrap();
        let models: [Arc<dyn FeatureModel>; 2] = [
            vs_generated::model(&fname).unwrap(),
            Arc::new(loaded(&fname)),
        ];
        let mut logs = Vec::new();
        for f in models {
            let (steps, allocs, log) = match dof {
                3 => run_counted::<3>(&scn, f),
                _ => run_counted::<6>(&scn, f),
            };
            assert_eq!(steps, 300, "{name}");
            assert_eq!(allocs, 0, "{name}: {allocs} allocations in 300 steps");
            logs.push(log);
        }
        assert_eq!(logs[0], logs[1], "{name}: loaded and compiled runs differ");
    }
}

fn run_counted<const N: usize>(
    scn: &vs_sim::scenario::Scenario,
    f: Arc<dyn FeatureModel>,
) -> (usize, usize, Vec<f64>) {
    let mut sim = scn.build::<N>(f).unwrap();
    assert!(sim.advance());
    let before = allocations();
    let mut steps = 0;
    for _ in 0..300 {
        if !sim.advance() {
            break;
        }
        steps += 1;
    }
    let allocs = allocations() - before;
    let log = sim.log();
    let mut flat = Vec::new();
    for i in 0..log.len() {
        flat.extend_from_slice(log.y(i));
        flat.extend_from_slice(log.theta(i));
        flat.extend_from_slice(&log.v(i));
    }
    (steps, allocs, flat)
}
