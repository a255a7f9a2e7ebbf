//! The robot-specific generated dynamics (`vs_generated::robots`, from `vs robot-gen`)
//! against the generic algorithm of `vs_runtime::robot` at random states, against the
//! Pinocchio golden data, allocation-freedom, the checks of `Robot::attach_generated`,
//! and the scenario path (which dynamics a simulation uses, and that the closed loop is
//! the same with either).

use std::hint::black_box;

use nalgebra::{SMatrix, SVector, Vector3};
use serde_json::Value;
use vs_generated::robots::{arm3, panda, ur5};
use vs_runtime::robot::{GeneratedModel, Robot, RobotError, RowsPose, UrdfOptions};
use vs_sim::log::Dynamics;
use vs_sim::scenario::Scenario;
use vs_tests::{allocations, Rng};

// ----- helpers ---------------------------------------------------------------------------

fn root(p: &str) -> String {
    format!("{}/../{p}", env!("CARGO_MANIFEST_DIR"))
}

/// The loader's options of a reference robot: the Panda's fingers locked at 0.02 m
/// (`reference/make_panda_reference.py`, `vs_robot_gen::reference::ROBOTS`).
fn options(name: &str) -> UrdfOptions {
    if name == "panda" {
        UrdfOptions::new()
            .lock("panda_finger_joint1", 0.02)
            .lock("panda_finger_joint2", 0.02)
    } else {
        UrdfOptions::new()
    }
}

fn robot<const N: usize>(name: &str) -> Robot<N> {
    let urdf = root(&format!("reference/robots/{name}.urdf"));
    Robot::from_urdf_file_with_options(urdf, "camera", &options(name)).unwrap()
}

/// Largest `|a − b|` relative to the largest `|b|` of the quantity; a NaN difference is
/// infinite (`f64::max` would skip it).
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1e-300_f64, |m, x| m.max(x.abs()));
    let e = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(
            0.0_f64,
            |m, e| if e.is_nan() { f64::INFINITY } else { m.max(e) },
        );
    e / scale
}

fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<f64> {
    (0..R)
        .flat_map(|i| (0..C).map(move |j| m[(i, j)]))
        .collect()
}

fn pose_rows(iso: &nalgebra::Isometry3<f64>) -> Vec<f64> {
    let h = iso.to_homogeneous();
    (0..3)
        .flat_map(|i| (0..4).map(move |j| h[(i, j)]))
        .collect()
}

fn gen_pose(p: &RowsPose) -> Vec<f64> {
    let (r, t) = (&p.rotation, &p.translation);
    (0..3)
        .flat_map(|i| [r[i][0], r[i][1], r[i][2], t[i]])
        .collect()
}

// ----- generated vs generic ------------------------------------------------------------

/// Generated functions against the generic algorithm at 50 random states (every other
/// one with a random armature, the rest without); returns the worst relative error per
/// quantity.
fn against_generic<const N: usize>(name: &str, m: &GeneratedModel<N>, seed: u64) -> [f64; 8] {
    let mut r = robot::<N>(name);
    let mut rng = Rng::new(seed);
    let mut worst = [0.0_f64; 8];
    for k in 0..50 {
        let q: [f64; N] = std::array::from_fn(|_| rng.uniform(-4.0, 4.0));
        let qd: [f64; N] = std::array::from_fn(|_| rng.uniform(-3.0, 3.0));
        let tau: [f64; N] = std::array::from_fn(|_| rng.uniform(-30.0, 30.0));
        let a: [f64; N] = std::array::from_fn(|_| {
            let x = rng.uniform(0.0, 0.5);
            if k % 2 == 0 {
                0.0
            } else {
                x
            }
        });
        r.set_armature(a).unwrap();
        let (qv, qdv, tv) = (SVector::from(q), SVector::from(qd), SVector::from(tau));
        let (t, j) = r.camera_pose_jacobian(&qv);
        let gen = (m.camera_pose_jacobian)(&q);
        let kin = (m.kinematics_and_gravity)(&q);
        let pose = (m.camera_pose)(&q);
        let g = r.gravity_torque(&qv);
        let errs = [
            rel_err(
                &(m.forward_dynamics)(&q, &qd, &tau, &a),
                r.forward_dynamics(&qv, &qdv, &tv).as_slice(),
            ),
            rel_err(
                &(m.mass_matrix)(&q, &a).concat(),
                &rows(&r.mass_matrix(&qv)),
            ),
            rel_err(
                &(m.nonlinear_effects)(&q, &qd),
                r.nonlinear_effects(&qv, &qdv).as_slice(),
            ),
            rel_err(&(m.gravity_torque)(&q), g.as_slice())
                .max(rel_err(&kin.gravity_torque, g.as_slice())),
            rel_err(&gen_pose(&gen.pose), &pose_rows(&t))
                .max(rel_err(&gen_pose(&kin.pose), &pose_rows(&t)))
                .max(rel_err(&gen_pose(&pose), &pose_rows(&t))),
            rel_err(&gen.jacobian.concat(), &rows(&j))
                .max(rel_err(&kin.jacobian.concat(), &rows(&j))),
            rel_err(
                &[(m.kinetic_energy)(&q, &qd, &a)],
                &[r.kinetic_energy(&qv, &qdv)],
            ),
            // Consistency: (H + A) q̈ + nle = τ with the generated q̈.
            rel_err(
                (r.mass_matrix(&qv) * SVector::from((m.forward_dynamics)(&q, &qd, &tau, &a))
                    + r.nonlinear_effects(&qv, &qdv))
                .as_slice(),
                &tau,
            ),
        ];
        for (w, e) in worst.iter_mut().zip(errs) {
            *w = w.max(e);
        }
    }
    worst
}

const WHAT: [&str; 8] = [
    "q̈",
    "H",
    "nle",
    "g",
    "pose",
    "J",
    "kinetic energy",
    "H q̈ + nle − τ",
];

fn check_generic<const N: usize>(name: &str, m: &GeneratedModel<N>) {
    let worst = against_generic(name, m, 7);
    eprintln!(
        "{name}: generated vs generic, worst relative errors {:?}",
        WHAT.iter()
            .zip(worst)
            .map(|(w, e)| format!("{w} {e:.1e}"))
            .collect::<Vec<_>>()
    );
    for (w, e) in WHAT.iter().zip(worst) {
        assert!(e < 1e-12, "{name}: {w} differs by {e:e} (relative)");
    }
}

#[test]
fn arm3_matches_the_generic_algorithm() {
    check_generic::<3>("arm3", &arm3::MODEL);
}

#[test]
fn ur5_matches_the_generic_algorithm() {
    check_generic::<6>("ur5", &ur5::MODEL);
}

#[test]
fn panda_matches_the_generic_algorithm() {
    check_generic::<7>("panda", &panda::MODEL);
}

/// The forward dynamics' two forms: the fused one (`forward_dynamics_fused`, each sum
/// of a product one `f64::mul_add`) within 1e-12 relative of the plain one
/// (`forward_dynamics_plain`) at random states, armature and torques included (compiled
/// and checked in every build: where the code is not built with FMA, `mul_add` is a
/// libm call, which rounds as the instruction does); and `forward_dynamics` bit for bit
/// the form it chooses: the fused one where the CPU has FMA (on x86-64 a run-time check
/// unless the build has the target feature), the plain one otherwise.
#[test]
fn the_fused_forward_dynamics_equals_the_plain_one() {
    type Fd<const N: usize> = fn(&[f64; N], &[f64; N], &[f64; N], &[f64; N]) -> [f64; N];
    #[cfg(target_arch = "x86_64")]
    let has_fma = std::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    let has_fma = cfg!(target_arch = "aarch64");
    fn check<const N: usize>(name: &str, has_fma: bool, [chosen, plain, fused]: [Fd<N>; 3]) {
        let mut rng = Rng::new(7);
        let mut arr = |a: f64, b: f64| -> [f64; N] { std::array::from_fn(|_| rng.uniform(a, b)) };
        for _ in 0..20 {
            let (q, qd, tau, arm) = (
                arr(-2.5, 2.5),
                arr(-2.0, 2.0),
                arr(-5.0, 5.0),
                arr(0.0, 0.2),
            );
            let (a, b) = (plain(&q, &qd, &tau, &arm), fused(&q, &qd, &tau, &arm));
            let e = rel_err(&b, &a);
            assert!(e < 1e-12, "{name}: {e:e}");
            let c = chosen(&q, &qd, &tau, &arm);
            assert_eq!(c, if has_fma { b } else { a }, "{name}: has FMA {has_fma}");
        }
    }
    check::<3>(
        "arm3",
        has_fma,
        [
            arm3::forward_dynamics,
            arm3::forward_dynamics_plain,
            arm3::forward_dynamics_fused,
        ],
    );
    check::<6>(
        "ur5",
        has_fma,
        [
            ur5::forward_dynamics,
            ur5::forward_dynamics_plain,
            ur5::forward_dynamics_fused,
        ],
    );
    check::<7>(
        "panda",
        has_fma,
        [
            panda::forward_dynamics,
            panda::forward_dynamics_plain,
            panda::forward_dynamics_fused,
        ],
    );
}

/// The comparison can fail: a generated model of an edited URDF (one mass 1e-6
/// relative heavier) is seen.
#[test]
fn the_comparison_sees_a_small_model_change() {
    let xml = std::fs::read_to_string(root("reference/robots/ur5.urdf"))
        .unwrap()
        .replace("<mass value=\"2.275\"/>", "<mass value=\"2.2750023\"/>");
    let edited = Robot::<6>::from_urdf_str(&xml, "camera").unwrap();
    let r = robot::<6>("ur5");
    let q = SVector::<f64, 6>::from([0.3, -0.7, 1.1, 0.2, -0.4, 0.9]);
    let e = rel_err(
        edited.gravity_torque(&q).as_slice(),
        r.gravity_torque(&q).as_slice(),
    );
    assert!(e > 1e-9, "{e:e}");
}

// ----- Pinocchio golden data ----------------------------------------------------------

fn load(path: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(root(path)).unwrap()).unwrap()
}

fn nums(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(nums).collect(),
        other => vec![other.as_f64().unwrap()],
    }
}

/// Largest `|a − b| / max(1, |b|)`, as the runtime's golden test.
fn golden_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let e = (x - y).abs() / y.abs().max(1.0);
            if e.is_nan() {
                f64::INFINITY
            } else {
                e
            }
        })
        .fold(0.0, f64::max)
}

fn check_golden<const N: usize>(json: &str, m: &GeneratedModel<N>) {
    let data = load(json);
    let names: Vec<&str> = data["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, m.joint_names);
    assert_eq!(nums(&data["gravity"]), m.gravity);
    let samples = data["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 20);
    let mut worst = 0.0_f64;
    for (k, s) in samples.iter().enumerate() {
        let arr = |key: &str| -> [f64; N] {
            let v = nums(&s[key]);
            std::array::from_fn(|i| v[i])
        };
        let (q, qd, qdd) = (arr("q"), arr("qd"), arr("qdd"));
        let tau = arr("tau");
        let h = (m.mass_matrix)(&q, &[0.0; N]);
        let nle = (m.nonlinear_effects)(&q, &qd);
        // Pinocchio's τ = rnea(q, q̇, q̈): H q̈ + nle from the generated H and nle, and
        // the generated forward dynamics gives back q̈.
        let tau_gen: Vec<f64> = (0..N)
            .map(|i| (0..N).map(|j| h[i][j] * qdd[j]).sum::<f64>() + nle[i])
            .collect();
        let pj = (m.camera_pose_jacobian)(&q);
        let t_ref = nums(&s["T_base_camera"]);
        let errs = [
            ("H", golden_err(&h.concat(), &nums(&s["H"]))),
            ("g", golden_err(&(m.gravity_torque)(&q), &nums(&s["g"]))),
            ("nle", golden_err(&nle, &nums(&s["nle"]))),
            ("tau", golden_err(&tau_gen, &tau)),
            (
                "qdd",
                golden_err(&(m.forward_dynamics)(&q, &qd, &tau, &[0.0; N]), &qdd),
            ),
            (
                "T_base_camera",
                golden_err(&gen_pose(&pj.pose), &t_ref[..12]),
            ),
            (
                "J_camera_local",
                golden_err(&pj.jacobian.concat(), &nums(&s["J_camera_local"])),
            ),
        ];
        for (what, e) in errs {
            assert!(e < 1e-12, "{json} sample {k}: {what} differs by {e:e}");
            worst = worst.max(e);
        }
    }
    eprintln!("{json}: generated vs Pinocchio, worst error {worst:.1e}");
}

#[test]
fn arm3_matches_pinocchio() {
    check_golden::<3>("reference/arm3_dynamics.json", &arm3::MODEL);
}

#[test]
fn ur5_matches_pinocchio() {
    check_golden::<6>("reference/ur5_dynamics.json", &ur5::MODEL);
}

#[test]
fn panda_matches_pinocchio() {
    check_golden::<7>("reference/panda_dynamics.json", &panda::MODEL);
}

/// The Panda's module is the model with the fingers locked at 0.02 m: `models::<7>()`
/// lists it, a robot with those locks accepts it, one with the fingers elsewhere (other
/// dynamics of the hand's body) refuses it.
#[test]
fn the_panda_module_is_the_locked_model() {
    let models = vs_generated::robots::models::<7>();
    assert_eq!(models.len(), 1);
    assert_eq!(models[0].name, "panda");
    let mut r = robot::<7>("panda");
    assert_eq!(r.attach_matching(&models).unwrap(), Some("panda"));
    assert_eq!(r.dynamics_label(), "generated panda");
    let open = UrdfOptions::new()
        .lock("panda_finger_joint1", 0.04)
        .lock("panda_finger_joint2", 0.04);
    let mut other = Robot::<7>::from_urdf_file_with_options(
        root("reference/robots/panda.urdf"),
        "camera",
        &open,
    )
    .unwrap();
    let e = other.attach_generated(panda::MODEL).unwrap_err();
    assert!(matches!(e, RobotError::GeneratedMismatch { .. }), "{e:?}");
}

/// The UR5 with joint armature against Pinocchio (`model.armature`;
/// `reference/make_armature_reference.py`): the generated and the generic mass matrix,
/// inverse dynamics and forward dynamics (both ways) of a robot with the armature set.
#[test]
fn ur5_with_armature_matches_pinocchio() {
    let text = std::fs::read_to_string(root("reference/ur5_armature_dynamics.json")).unwrap();
    let data: Value = serde_json::from_str(&text).unwrap();
    let a: [f64; 6] = std::array::from_fn(|i| nums(&data["armature"])[i]);
    assert!(a.iter().all(|x| *x > 0.0));
    let mut generic = robot::<6>("ur5");
    generic.set_armature(a).unwrap();
    let mut attached = generic.clone();
    attached.attach_generated(ur5::MODEL).unwrap();
    let mut worst = 0.0_f64;
    for (k, s) in data["samples"].as_array().unwrap().iter().enumerate() {
        let v = |key: &str| SVector::<f64, 6>::from_iterator(nums(&s[key]));
        let (q, qd, qdd, tau) = (v("q"), v("qd"), v("qdd"), v("tau"));
        let h_ref = nums(&s["H"]);
        for (who, r) in [("generic", &generic), ("generated", &attached)] {
            let errs = [
                ("H", golden_err(&rows(&r.mass_matrix(&q)), &h_ref)),
                (
                    "tau",
                    golden_err(r.inverse_dynamics(&q, &qd, &qdd).as_slice(), tau.as_slice()),
                ),
                (
                    "qdd",
                    golden_err(r.forward_dynamics(&q, &qd, &tau).as_slice(), qdd.as_slice()),
                ),
                (
                    "qdd_aba",
                    golden_err(
                        r.forward_dynamics(&q, &qd, &tau).as_slice(),
                        &nums(&s["qdd_aba"]),
                    ),
                ),
            ];
            for (what, e) in errs {
                assert!(e < 1e-12, "{who}, sample {k}: {what} differs by {e:e}");
                worst = worst.max(e);
            }
        }
        // and the bare model is another robot
        let bare = robot::<6>("ur5");
        assert!(
            golden_err(
                bare.forward_dynamics(&q, &qd, &tau).as_slice(),
                qdd.as_slice()
            ) > 1e-3
        );
    }
    eprintln!("ur5 with armature vs Pinocchio: worst error {worst:.1e}");
}

// ----- allocation ---------------------------------------------------------------------

fn call_all<const N: usize>(m: &GeneratedModel<N>, r: &Robot<N>) -> f64 {
    let q: [f64; N] = std::array::from_fn(|i| 0.3 * i as f64 - 0.5);
    let qd = [0.2; N];
    let (qv, qdv) = (SVector::from(q), SVector::from(qd));
    let mut acc = 0.0;
    acc += (m.forward_dynamics)(black_box(&q), &qd, &qd, &qd)[0];
    acc += (m.mass_matrix)(black_box(&q), &qd)[0][0];
    acc += (m.nonlinear_effects)(black_box(&q), &qd)[0];
    acc += (m.gravity_torque)(black_box(&q))[0];
    acc += (m.camera_pose)(black_box(&q)).translation[0];
    acc += (m.camera_pose_jacobian)(black_box(&q)).jacobian[0][0];
    acc += (m.kinematics_and_gravity)(black_box(&q)).gravity_torque[0];
    acc += (m.kinetic_energy)(black_box(&q), &qd, &qd);
    // Through the robot (generated model attached).
    acc += r.forward_dynamics(&qv, &qdv, &qdv)[0];
    acc += r.mass_matrix(&qv)[(0, 0)];
    acc += r.nonlinear_effects(&qv, &qdv)[0];
    acc += r.gravity_torque(&qv)[0];
    acc += r.camera_pose(&qv).translation.x;
    acc += r.camera_jacobian(&qv)[(0, 0)];
    acc += r.kinematics_and_gravity(&qv).2[0];
    acc += r.kinetic_energy(&qv, &qdv);
    acc
}

#[test]
fn generated_functions_do_not_allocate() {
    let mut a = robot::<3>("arm3");
    a.attach_generated(arm3::MODEL).unwrap();
    let mut u = robot::<6>("ur5");
    u.attach_generated(ur5::MODEL).unwrap();
    // With a camera offset too (the robot composes it).
    let mut u2 = u.clone();
    u2.set_camera_offset(nalgebra::Isometry3::new(
        Vector3::new(0.01, 0.02, 0.03),
        Vector3::new(0.1, -0.2, 0.3),
    ));
    let mut p = robot::<7>("panda");
    p.attach_generated(panda::MODEL).unwrap();
    let before = allocations();
    let acc = call_all(&arm3::MODEL, &a)
        + call_all(&ur5::MODEL, &u)
        + call_all(&ur5::MODEL, &u2)
        + call_all(&panda::MODEL, &p);
    let n = allocations() - before;
    assert!(acc.is_finite());
    assert_eq!(n, 0, "the generated functions allocated {n} times");
}

// ----- attach checks -----------------------------------------------------------------

#[test]
fn attaching_to_another_robot_is_refused() {
    let arm3_xml = std::fs::read_to_string(root("reference/robots/arm3.urdf")).unwrap();
    // Another mass: same names, other dynamics.
    let heavier = arm3_xml.replace("<mass value=\"2.0\"/>", "<mass value=\"2.5\"/>");
    let mut r = Robot::<3>::from_urdf_str(&heavier, "camera").unwrap();
    let e = r.attach_generated(arm3::MODEL).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, RobotError::GeneratedMismatch { .. }), "{e:?}");
    assert!(
        msg.contains("`arm3`")
            && msg.contains("differs from the generic algorithm")
            && msg.contains("vs robot-gen"),
        "{msg}"
    );
    assert!(r.generated().is_none());
    assert_eq!(r.dynamics_label(), "generic");
    // Another joint name.
    let renamed = arm3_xml.replace("joint3", "elbow");
    let mut r = Robot::<3>::from_urdf_str(&renamed, "camera").unwrap();
    let msg = r.attach_generated(arm3::MODEL).unwrap_err().to_string();
    assert!(msg.contains("joints") && msg.contains("elbow"), "{msg}");
    // Another camera frame.
    let mut r = Robot::<3>::from_urdf_str(&arm3_xml, "tool").unwrap();
    let msg = r.attach_generated(arm3::MODEL).unwrap_err().to_string();
    assert!(
        msg.contains("camera frame 'camera'") && msg.contains("'tool'"),
        "{msg}"
    );
    // Another gravity.
    let mut r = robot::<3>("arm3");
    r.set_gravity(Vector3::new(0.0, 0.0, -9.80665));
    let msg = r.attach_generated(arm3::MODEL).unwrap_err().to_string();
    assert!(
        msg.contains("gravity") && msg.contains("regenerate"),
        "{msg}"
    );
    // The right robot: attached; a later gravity change detaches it.
    let mut r = robot::<3>("arm3");
    r.attach_generated(arm3::MODEL).unwrap();
    assert_eq!(r.dynamics_label(), "generated arm3");
    r.set_gravity(Vector3::new(0.0, 0.0, -1.62));
    assert!(r.generated().is_none());
    // Matching by robot name: ur5's list has nothing for arm3's name, and the edited
    // arm3 gets an error (the caller keeps the generic algorithm).
    let mut r = robot::<3>("arm3");
    assert_eq!(r.attach_matching(&[]).unwrap(), None);
    assert_eq!(r.attach_matching(&[arm3::MODEL]).unwrap(), Some("arm3"));
    let mut r = Robot::<3>::from_urdf_str(&heavier, "camera").unwrap();
    assert!(r.attach_matching(&[arm3::MODEL]).is_err());
}

#[test]
fn the_camera_offset_is_applied_on_top_of_the_generated_kinematics() {
    let mut generic = robot::<6>("ur5");
    generic.set_camera_offset(nalgebra::Isometry3::new(
        Vector3::new(0.01, -0.02, 0.05),
        Vector3::new(0.3, 0.1, -0.2),
    ));
    let mut gen = generic.clone();
    gen.attach_generated(ur5::MODEL).unwrap();
    let mut rng = Rng::new(3);
    for _ in 0..20 {
        let q = SVector::<f64, 6>::from_fn(|_, _| rng.uniform(-3.0, 3.0));
        let (t0, j0, g0) = generic.kinematics_and_gravity(&q);
        let (t1, j1, g1) = gen.kinematics_and_gravity(&q);
        assert!(rel_err(&pose_rows(&t1), &pose_rows(&t0)) < 1e-12);
        assert!(rel_err(&rows(&j1), &rows(&j0)) < 1e-12);
        assert!(rel_err(g1.as_slice(), g0.as_slice()) < 1e-12);
        let (t2, j2) = gen.camera_pose_jacobian(&q);
        assert!(rel_err(&pose_rows(&t2), &pose_rows(&t0)) < 1e-12);
        assert!(rel_err(&rows(&j2), &rows(&j0)) < 1e-12);
        assert!(rel_err(&pose_rows(&gen.camera_pose(&q)), &pose_rows(&t0)) < 1e-12);
    }
}

// ----- the scenario path --------------------------------------------------------------

#[test]
fn scenarios_use_the_generated_dynamics_and_the_closed_loop_is_unchanged() {
    let mut scn = Scenario::load(root("scenarios/paper_angle.toml")).unwrap();
    scn.file.timing.duration = 2.0;
    let feature = vs_generated::model("angle").unwrap();
    type Sim = vs_sim::sim::Simulation<3>;
    let run = |mut s: Sim| {
        while s.advance() {}
        assert!(s.failure().is_none());
        let (q, qd) = s.state();
        (*q, *qd, s.dynamics(), s.controller().theta_hat().to_vec())
    };
    let models = vs_generated::robots::models::<3>();
    assert_eq!(models.len(), 1);
    let (qg, qdg, dg, thg) = run(scn.build_with_models(feature.clone(), &models).unwrap());
    let (q0, qd0, d0, th0) = run(scn.build(feature.clone()).unwrap());
    assert_eq!(
        dg,
        Dynamics::Generated {
            model: "arm3".into()
        }
    );
    assert_eq!(dg.to_string(), "generated arm3");
    assert_eq!(d0, Dynamics::Generic { note: None });
    // Same closed loop to rounding (2 s, 2000 RK4 steps, 74 controller ticks).
    let e = (qg - q0).amax().max((qdg - qd0).amax());
    let et = thg
        .iter()
        .zip(&th0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(e < 1e-9 && et < 1e-9, "state differs by {e:e}, θ̂ by {et:e}");
    // An edited URDF: the generated model is refused, the run is generic and says why.
    let dir = std::env::temp_dir().join(format!("vs_robot_generated_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let xml = std::fs::read_to_string(root("reference/robots/arm3.urdf"))
        .unwrap()
        .replace("<mass value=\"1.0\"/>", "<mass value=\"1.2\"/>");
    let urdf = dir.join("arm3.urdf");
    std::fs::write(&urdf, xml).unwrap();
    scn.file.robot.urdf = urdf.clone();
    let s: Sim = scn.build_with_models(feature, &models).unwrap();
    let d = s.dynamics();
    match &d {
        Dynamics::Generic { note: Some(n) } => assert!(n.contains("`arm3` does not match"), "{d}"),
        other => panic!("expected the generic dynamics with a note, got {other}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ----- the generated modules' sin_cos -------------------------------------------------

/// `sin_cos` and `sin_cos_fused` (the fused forms' kernels, `mul_add`) within about
/// 1 ulp of `f64::sin_cos`, the same in every module, exact at 0 and tiny angles, NaN
/// for non-finite angles.
#[test]
fn the_generated_sin_cos_agrees_with_std() {
    type SinCos = fn(f64) -> (f64, f64);
    let forms: [(&str, SinCos, SinCos, SinCos); 2] = [
        ("sin_cos", arm3::sin_cos, ur5::sin_cos, panda::sin_cos),
        (
            "sin_cos_fused",
            arm3::sin_cos_fused,
            ur5::sin_cos_fused,
            panda::sin_cos_fused,
        ),
    ];
    for (name, sc, ur5_sc, panda_sc) in forms {
        let mut rng = Rng::new(11);
        let mut worst = 0.0_f64;
        for k in 0..100_000 {
            let range = [4.0, 100.0, 2e5, 1e7][k % 4];
            let x = rng.uniform(-range, range);
            let (s, c) = sc(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            assert_eq!((s, c), ur5_sc(x), "{name}");
            assert_eq!((s, c), panda_sc(x), "{name}");
        }
        assert!(
            worst <= 2.3e-16,
            "{name}: worst absolute difference {worst:e}"
        );
        for x in [0.0, -0.0, 1e-300, -1e-300, f64::MIN_POSITIVE] {
            let (s, c) = sc(x);
            assert_eq!(s.to_bits(), x.sin().to_bits(), "{name}");
            assert_eq!(c, 1.0, "{name}");
        }
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sc(x);
            assert!(s.is_nan() && c.is_nan(), "{name}");
        }
    }
}

// ----- the same passive motion as MuJoCo ------------------------------------------------

/// MuJoCo 4.1.0 (`reference/mujoco_passive.json`, from `bench/peers/mujoco_bench.py
/// --reference`: the URDF import with fixed links fused, RK4 at 1 ms, the scenario's
/// armature, damping and friction zeroed) and our plant step (`vs_sim::sim::rk4_step` on
/// the robot a scenario builds, with its generated dynamics) follow the same passive
/// motion from each scenario's q0 at rest, 300 steps: MuJoCo's speed is compared with
/// ours on the same model (README, "Simulation step vs MuJoCo"). Independent evidence: a
/// different code base, its own URDF import and its own algorithms.
#[test]
fn mujoco_simulates_the_same_passive_motion() {
    let data: Value = serde_json::from_str(
        &std::fs::read_to_string(root("reference/mujoco_passive.json")).unwrap(),
    )
    .unwrap();
    fn follow<const N: usize>(r: &Value) -> f64 {
        let scn = Scenario::load(root(r["scenario"].as_str().unwrap())).unwrap();
        let feature = vs_generated::model(&scn.file.feature.name.clone().unwrap()).unwrap();
        let sim = scn
            .build_with_models::<N>(feature, &vs_generated::robots::models::<N>())
            .unwrap();
        assert!(sim.plant().generated().is_some(), "{}", sim.dynamics());
        let plant = sim.plant().clone();
        let vec = |v: &Value| -> SVector<f64, N> {
            SVector::from_iterator(v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        };
        let (mut q, mut qd, tau) = (vec(&r["q0"]), SVector::zeros(), SVector::zeros());
        assert_eq!(&q, sim.state().0, "{}: the scenario's q0", r["robot"]);
        let mut step = 0;
        let mut worst = 0.0_f64;
        for s in r["samples"].as_array().unwrap() {
            let k = s["step"].as_u64().unwrap() as usize;
            while step < k {
                (q, qd) = vs_sim::sim::rk4_step(&plant, &q, &qd, &tau, 0.001).unwrap();
                step += 1;
            }
            let (eq, ev) = ((q - vec(&s["qpos"])).amax(), (qd - vec(&s["qvel"])).amax());
            worst = worst.max(eq).max(ev);
        }
        worst
    }
    for r in data["robots"].as_array().unwrap() {
        let worst = match r["robot"].as_str().unwrap() {
            "arm3" => follow::<3>(r),
            "ur5" => follow::<6>(r),
            "panda" => follow::<7>(r),
            other => panic!("unexpected robot {other}"),
        };
        eprintln!("{}: worst |Δq|, |Δq̇| {worst:e}", r["robot"]);
        // measured 4e-15 (ur5, Panda) and 3e-14 (arm3); a model that differs (an
        // armature left out, an inertia about the wrong point) is off by far more
        assert!(worst < 1e-10, "{}: {worst:e}", r["robot"]);
    }
}
