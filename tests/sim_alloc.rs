//! A controller tick and a whole simulation step (camera capture, image-history offer with
//! storing and refactoring, tick, logging, RK4) allocate nothing: a counting global
//! allocator (per thread, so the test harness's other threads do not interfere) sees zero
//! allocations, for arm3 + angle, arm3 + area_paper (dim θ = 159) and ur5 + points3.

use crate::sim_support::{every_step, scenario};
use nalgebra::SVector;
use vs_runtime::camera::Frame;
use vs_runtime::controller::camera_rt;
use vs_runtime::feature::{c_of, Feature};
use vs_tests::allocations;

fn check<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize>(
    name: &str,
) where
    F: Feature<M, P, L, S>,
{
    let mut scn = scenario(name);
    let dt = scn.file.timing.dt;
    every_step(&mut scn, dt, 0.5, 1);
    let mut sim = scn.build::<F, N, M, P, L, S>().unwrap();
    // Warm-up step (lazy one-time initialization, if any, is not the hot path).
    assert!(sim.advance());

    // Whole simulation steps.
    let before = allocations();
    let mut steps = 0;
    for _ in 0..300 {
        if !sim.advance() {
            break;
        }
        steps += 1;
    }
    let after = allocations();
    assert_eq!(
        steps,
        300,
        "{name}: the run stopped early: {:?}",
        sim.failure()
    );
    assert!(
        sim.controller().history().len() > 1,
        "{name}: no image stored during the counted steps"
    );
    assert_eq!(
        after - before,
        0,
        "{name}: {} allocations in {steps} simulation steps",
        after - before
    );

    // Bare controller ticks on a frame.
    let mut ctrl = sim.controller().clone();
    let (q, qd) = sim.state();
    let (q, qd): (SVector<f64, N>, SVector<f64, N>) = (*q, *qd);
    let (r, t) = camera_rt(ctrl.robot(), &q);
    let o = F::observe(&r, &t, &ctrl_k(&scn), &lambda_of::<F, M, P, L, S>(&scn));
    let frame = Frame {
        t: 0.0,
        y: o.y,
        s: o.s,
        r,
        c: c_of(&r, &t),
    };
    let before = allocations();
    let mut acc = 0.0;
    for _ in 0..100 {
        let cmd = ctrl.tick(&q, &qd, &frame).unwrap();
        acc += cmd.tau[0];
        ctrl.offer_frame(&frame);
    }
    let after = allocations();
    assert!(acc.is_finite());
    assert_eq!(
        after - before,
        0,
        "{name}: {} allocations in 100 ticks",
        after - before
    );

    // The counter does count.
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > after, "{}", v.capacity());
}

fn ctrl_k(scn: &vs_sim::scenario::Scenario) -> [[f64; 3]; 3] {
    let c = &scn.file.camera;
    [[c.fu, c.skew, c.u0], [0.0, c.fv, c.v0], [0.0, 0.0, 1.0]]
}

/// The true λ of a point-parameter scenario or an angle scenario (as the scenario file
/// lists it, parameters in λ order).
fn lambda_of<F, const M: usize, const P: usize, const L: usize, const S: usize>(
    scn: &vs_sim::scenario::Scenario,
) -> [f64; L]
where
    F: Feature<M, P, L, S>,
{
    let mut out = [0.0; L];
    let mut k = 0;
    let mut seen: Vec<&str> = Vec::new();
    for n in F::LAMBDA_NAMES {
        let p = n.split('.').next().unwrap_or(n);
        if seen.contains(&p) {
            continue;
        }
        seen.push(p);
        match &scn.file.feature.truth[p] {
            vs_sim::scenario::ParamValue::Components(c) => {
                out[k..k + c.len()].copy_from_slice(c);
                k += c.len();
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    out
}

#[test]
fn ticks_and_simulation_steps_do_not_allocate() {
    macro_rules! go {
        ($m:ident, $n:literal, $name:expr) => {{
            use vs_generated::$m as f;
            check::<f::Feature, $n, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(
                $name,
            )
        }};
    }
    go!(angle, 3, "paper_angle");
    go!(area_paper, 3, "area_paper_arm3");
    go!(points3, 6, "points3_ur5");
}
