//! The measurement supervisor's rules (`vs_runtime::supervisor`), one by one, on the
//! controller of `point_arm3` with frames made by hand: what is accepted, refused, held,
//! and how the torque fades.
use crate::sim_support::{build, scenario};
use vs_runtime::camera::Frame;
use vs_runtime::controller::Condition;
use vs_runtime::supervisor::{Supervisor, SupervisorConfig, Verdict};

#[test]
fn the_supervisor_refuses_holds_and_fades_as_documented() {
    let scn = scenario("point_arm3");
    let mut sim = build::<3>(&scn);
    assert!(sim.advance());
    let frame0 = sim.latest_frame().unwrap().clone();
    let (q, qd) = (*sim.state().0, *sim.state().1);
    let mut ctrl = sim.controller().clone();
    let info = sim.feature().info().clone();
    let config = SupervisorConfig {
        max_age: 0.02,
        ramp: 0.1,
        gate: vec![5.0; info.m],
    };
    let mut sup = Supervisor::<3>::new(&info, config);
    let at = |t: f64, dy: f64| {
        let mut f: Frame = frame0.clone();
        f.t = t;
        f.y.iter_mut().for_each(|y| *y += dy);
        f
    };

    // nothing yet: held, β starts at 0, the torque is the hold torque
    let cmd = sup.tick(&mut ctrl, 0.0, &q, &qd).unwrap();
    assert_eq!(cmd.held, Some(Condition::NoMeasurementYet));
    assert_eq!(cmd.beta, 0.0);
    assert_eq!(cmd.tau, ctrl.hold_torque(&q, &qd));

    // frames at 0 and 10 ms moving 1 px per frame: accepted
    assert!(matches!(
        sup.receive(&mut ctrl, &at(0.0, 0.0)),
        Verdict::Accepted { .. }
    ));
    assert!(matches!(
        sup.receive(&mut ctrl, &at(0.01, 1.0)),
        Verdict::Accepted { .. }
    ));
    // an older frame arriving late is discarded, not used
    assert!(matches!(
        sup.receive(&mut ctrl, &at(0.005, 0.5)),
        Verdict::Refused(Condition::FrameOutOfOrder { behind }) if (behind - 0.005).abs() < 1e-12
    ));
    assert_eq!(sup.frame().unwrap().t, 0.01);

    // the gate predicts 2 px at 20 ms from the last two frames: 2.5 px passes, 9 px not
    assert!(matches!(
        sup.receive(&mut ctrl, &at(0.02, 2.5)),
        Verdict::Accepted { .. }
    ));
    match sup.receive(&mut ctrl, &at(0.03, 12.0)) {
        Verdict::Refused(Condition::MeasurementRejected { residual, .. }) => {
            // prediction 2.5 + 1.5 = 4 px; 12 − 4 = 8 px off
            assert!((residual - 8.0).abs() < 1e-9, "{residual}");
        }
        v => panic!("{v:?}"),
    }
    // the rejected exposure counts as missing: the law does not act on the older frame
    let theta = ctrl.theta_hat().to_vec();
    let cmd = sup.tick(&mut ctrl, 0.031, &q, &qd).unwrap();
    assert!(matches!(
        cmd.held,
        Some(Condition::MeasurementRejected { .. })
    ));
    assert_eq!(ctrl.theta_hat(), &theta[..], "adapted while held");

    // a consistent later frame: the law acts again, on it
    assert!(matches!(
        sup.receive(&mut ctrl, &at(0.04, 4.5)),
        Verdict::Accepted { .. }
    ));
    let cmd = sup.tick(&mut ctrl, 0.045, &q, &qd).unwrap();
    assert_eq!(cmd.held, None);
    assert!((cmd.frame_age.unwrap() - 0.005).abs() < 1e-12);

    // too old: 25 ms after the last frame, beyond max_age = 20 ms
    let cmd = sup.tick(&mut ctrl, 0.065, &q, &qd).unwrap();
    match cmd.held {
        Some(Condition::MeasurementStale { age }) => assert!((age - 0.025).abs() < 1e-12),
        c => panic!("{c:?}"),
    }

    // a missing exposure newer than the frame holds until a newer frame arrives
    let mut sup2 = Supervisor::<3>::new(&info, SupervisorConfig::for_camera(0.01, 0.0));
    let mut c2 = sim.controller().clone();
    sup2.receive(&mut c2, &at(0.0, 0.0));
    let lost = Condition::MeasurementLost {
        param: 0,
        why: vs_runtime::controller::LossReason::NotFound,
    };
    sup2.report_missing(0.01, lost);
    assert_eq!(sup2.tick(&mut c2, 0.011, &q, &qd).unwrap().held, Some(lost));
    // a frame exposed before the loss does not clear it
    sup2.receive(&mut c2, &at(0.005, 0.0));
    assert_eq!(sup2.tick(&mut c2, 0.012, &q, &qd).unwrap().held, Some(lost));
    sup2.receive(&mut c2, &at(0.02, 0.0));
    assert_eq!(sup2.tick(&mut c2, 0.021, &q, &qd).unwrap().held, None);

    // the fade: holding from full servo, β falls by Δt / ramp per tick, τ moves from the
    // servo torque to the hold torque in as many steps
    let mut sup3 = Supervisor::<3>::new(
        &info,
        SupervisorConfig {
            max_age: 0.02,
            ramp: 0.1,
            gate: Vec::new(),
        },
    );
    let mut c3 = sim.controller().clone();
    sup3.receive(&mut c3, &at(0.0, 0.0));
    let servo = sup3.tick(&mut c3, 0.0, &q, &qd).unwrap();
    assert_eq!((servo.held, servo.beta), (None, 1.0));
    let hold = c3.hold_torque(&q, &qd);
    let image = servo.tau - hold;
    assert!(image.norm() > 0.0);
    sup3.report_missing(0.001, lost);
    for k in 1..=12 {
        let t = 0.01 * k as f64;
        let cmd = sup3.tick(&mut c3, t, &q, &qd).unwrap();
        let beta = (1.0 - 0.1 * k as f64).max(0.0);
        assert!((cmd.beta - beta).abs() < 1e-9, "tick {k}: β {}", cmd.beta);
        assert!((cmd.tau - (hold + image * beta)).norm() <= 1e-12 * (1.0 + image.norm()));
    }
    assert_eq!(sup3.stats().holds, 1);
}
