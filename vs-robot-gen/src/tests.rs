//! Generator tests on hand-made chains with closed-form dynamics (the runtime's
//! generic algorithm and Pinocchio are compared in `tests/robot_generated.rs`).

use super::algorithms::{ltdl_solve, Inputs, Kin};
use super::trace::{record, Leaf, X};
use super::*;

const I3: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn at(t: [f64; 3]) -> Transform {
    Transform {
        rotation: I3,
        translation: t,
    }
}

/// Planar two-link arm about z with point masses m1, m2 at the link ends (l1, l2),
/// gravity along −y: H, g in closed form.
fn planar(g: f64) -> ChainSpec {
    let joint = |name: &str, t| JointSpec {
        name: name.into(),
        kind: JointKind::Revolute,
        placement: at(t),
        axis: [0.0, 0.0, 1.0],
    };
    let body = |m, l| BodySpec {
        mass: m,
        com: [l, 0.0, 0.0],
        inertia: [[0.0; 3]; 3],
    };
    ChainSpec {
        robot: "planar".into(),
        base_frame: "base".into(),
        camera_frame: "tip".into(),
        joints: vec![joint("j1", [0.0; 3]), joint("j2", [0.7, 0.0, 0.0])],
        bodies: vec![body(2.0, 0.7), body(1.5, 0.4)],
        tip: at([0.4, 0.0, 0.0]),
        gravity: [0.0, -g, 0.0],
    }
}

/// Evaluate a traced function at (q, qd, tau).
fn eval(
    spec: &ChainSpec,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f: impl Fn(&Inputs, &Kin) -> Vec<X>,
) -> Vec<f64> {
    let n = spec.joints.len();
    let (tape, roots) = record(|| {
        let i = Inputs::new(n);
        let k = Kin::new(spec, &i.q);
        f(&i, &k)
    });
    tape.eval(&roots, &|l| match l {
        Leaf::Q(i) => q[i],
        Leaf::Qd(i) => qd[i],
        Leaf::Tau(i) => tau[i],
        Leaf::Sin(i) => q[i].sin(),
        Leaf::Cos(i) => q[i].cos(),
        Leaf::Armature(_) => 0.0,
    })
}

#[test]
fn planar_arm_matches_the_closed_form() {
    let spec = planar(9.81);
    let (m1, m2, l1, l2, g) = (2.0, 1.5, 0.7, 0.4, 9.81);
    for k in 0..10 {
        let q = [0.3 * k as f64 - 1.0, 1.1 - 0.4 * k as f64];
        let qd = [0.5 - 0.2 * k as f64, 0.1 * k as f64];
        let c2 = q[1].cos();
        let s2 = q[1].sin();
        let h11 = m1 * l1 * l1 + m2 * (l1 * l1 + 2.0 * l1 * l2 * c2 + l2 * l2);
        let h12 = m2 * (l2 * l2 + l1 * l2 * c2);
        let h22 = m2 * l2 * l2;
        let h = eval(&spec, &q, &qd, &[0.0; 2], |_, k| k.crba().concat());
        let want = [h11, h12, h12, h22];
        for (a, b) in h.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "H {h:?} vs {want:?}");
        }
        // g(q) (gravity along −y) and the Coriolis terms of the textbook.
        let g1 = (m1 + m2) * g * l1 * q[0].cos() + m2 * g * l2 * (q[0] + q[1]).cos();
        let g2 = m2 * g * l2 * (q[0] + q[1]).cos();
        let hh = m2 * l1 * l2 * s2;
        let c1 = -hh * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]);
        let c2t = hh * qd[0] * qd[0];
        let nle = eval(&spec, &q, &qd, &[0.0; 2], |i, k| k.rnea(Some(&i.qd), None));
        assert!((nle[0] - (c1 + g1)).abs() < 1e-12, "{nle:?}");
        assert!((nle[1] - (c2t + g2)).abs() < 1e-12, "{nle:?}");
        // Forward dynamics inverts H q̈ + nle.
        let qdd = [0.7, -1.3];
        let tau = [
            h11 * qdd[0] + h12 * qdd[1] + nle[0],
            h12 * qdd[0] + h22 * qdd[1] + nle[1],
        ];
        let fd = eval(&spec, &q, &qd, &tau, |i, k| {
            let h = k.crba();
            let nle = k.rnea(Some(&i.qd), None);
            let rhs: Vec<X> = (0..2).map(|j| i.tau[j] - nle[j]).collect();
            ltdl_solve(&h, &rhs)
        });
        assert!(
            (fd[0] - qdd[0]).abs() < 1e-10 && (fd[1] - qdd[1]).abs() < 1e-10,
            "{fd:?}"
        );
        // Camera at the tip: position and the planar Jacobian.
        let cam = eval(&spec, &q, &qd, &tau, |_, k| {
            let (r, t, cols) = k.camera();
            let mut v: Vec<X> = r.concat();
            v.extend_from_slice(&t);
            v.extend(cols.concat());
            v
        });
        let (a, b) = (q[0], q[0] + q[1]);
        let x = l1 * a.cos() + l2 * b.cos();
        let y = l1 * a.sin() + l2 * b.sin();
        assert!((cam[9] - x).abs() < 1e-12 && (cam[10] - y).abs() < 1e-12);
        // Column 1 (joint 2), tip frame axes: v = (0, l2, 0), ω = (0, 0, 1).
        let col2 = &cam[18..24];
        let want2 = [0.0, l2, 0.0, 0.0, 0.0, 1.0];
        for (a, b) in col2.iter().zip(want2) {
            assert!((a - b).abs() < 1e-12, "{col2:?}");
        }
        // Kinetic energy ½ q̇ᵀ H q̇.
        let ke = eval(&spec, &q, &qd, &tau, |i, k| vec![k.kinetic_energy(&i.qd)])[0];
        let want = 0.5 * (h11 * qd[0] * qd[0] + 2.0 * h12 * qd[0] * qd[1] + h22 * qd[1] * qd[1]);
        assert!((ke - want).abs() < 1e-12);
    }
}

/// The armature (reflected rotor inertia) adds `diag(a)` to the closed-form `H` of the
/// planar arm in the generated mass matrix, forward dynamics and kinetic energy; `C`
/// and `g` do not change.
#[test]
fn armature_adds_to_the_diagonal_of_the_closed_form_inertia() {
    let spec = planar(9.81);
    let (m1, m2, l1, l2) = (2.0, 1.5, 0.7, 0.4);
    let a = [0.3, 0.05];
    let (q, qd): ([f64; 2], [f64; 2]) = ([0.4, -0.9], [0.7, -0.2]);
    let c2 = q[1].cos();
    let h11 = m1 * l1 * l1 + m2 * (l1 * l1 + 2.0 * l1 * l2 * c2 + l2 * l2) + a[0];
    let h12 = m2 * (l2 * l2 + l1 * l2 * c2);
    let h22 = m2 * l2 * l2 + a[1];
    let qdd = [0.7, -1.3];
    let zero = evaluate(&spec, &q, &qd, &[0.0; 2], &[0.0; 2]).unwrap();
    let nle = &zero.iter().find(|f| f.0 == "nonlinear_effects").unwrap().1;
    let tau = [
        h11 * qdd[0] + h12 * qdd[1] + nle[0],
        h12 * qdd[0] + h22 * qdd[1] + nle[1],
    ];
    let got = evaluate(&spec, &q, &qd, &tau, &a).unwrap();
    let f = |name: &str| &got.iter().find(|f| f.0 == name).unwrap().1;
    let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-10);
    assert!(close(f("mass_matrix"), &[h11, h12, h12, h22]), "{got:?}");
    assert!(close(f("forward_dynamics"), &qdd), "{got:?}");
    assert!(close(f("nonlinear_effects"), nle), "{got:?}");
    let ke = 0.5 * (h11 * qd[0] * qd[0] + 2.0 * h12 * qd[0] * qd[1] + h22 * qd[1] * qd[1]);
    assert!(close(f("kinetic_energy"), &[ke]), "{got:?}");
    // and without it the forward dynamics is another one
    let bare = evaluate(&spec, &q, &qd, &tau, &[0.0; 2]).unwrap();
    assert!(!close(&bare[0].1, &qdd), "{bare:?}");
}

#[test]
fn generation_is_deterministic_and_parses() {
    let spec = planar(9.81);
    let a = generate(&spec, "planar", Some("::vs_runtime"), "test").unwrap();
    let b = generate(&spec, "planar", Some("::vs_runtime"), "test").unwrap();
    assert_eq!(a.code, b.code);
    syn::parse_file(&a.code).unwrap();
    assert!(
        a.code.contains("let (s1, c1) = sin_cos(q[1]);"),
        "{}",
        a.code
    );
    assert!(a
        .code
        .contains("pub const MODEL: ::vs_runtime::robot::GeneratedModel<2>"));
    // With a runtime path the pose functions return its named structs, without one
    // tuples of the same parts.
    for sig in [
        "pub fn camera_pose(q: &[f64; 2]) -> ::vs_runtime::robot::RowsPose {",
        "pub fn camera_pose_jacobian(q: &[f64; 2]) -> ::vs_runtime::robot::PoseJacobian<2> {",
        "-> ::vs_runtime::robot::KinematicsAndGravity<2> {",
    ] {
        assert!(a.code.contains(sig), "{sig}\n{}", a.code);
    }
    let plain = generate(&spec, "planar", None, "test").unwrap();
    assert!(
        plain
            .code
            .contains("pub fn camera_pose(q: &[f64; 2]) -> ([[f64; 3]; 3], [f64; 3]) {")
            && !plain.code.contains("vs_runtime::robot::"),
        "{}",
        plain.code
    );
    assert_eq!(a.ops.len(), FUNCTIONS.len());
    // The gravity torque of a z-axis planar arm has no trigonometry of... q1 only
    // through c0 and the sum angle; and no divisions anywhere but forward dynamics.
    for o in &a.ops {
        assert_eq!(o.ops.div > 0, o.name == "forward_dynamics", "{o:?}");
    }
}

#[test]
fn constant_folding_removes_the_zero_terms() {
    // With gravity along the joint axes' direction (z) the gravity torque is zero:
    // everything folds away.
    let mut spec = planar(0.0);
    spec.gravity = [0.0, 0.0, -9.81];
    let g = generate(&spec, "planar", None, "test").unwrap();
    let gt = g.ops.iter().find(|o| o.name == "gravity_torque").unwrap();
    assert_eq!(gt.ops.total(), 0, "{gt:?}");
    assert!(
        g.code
            .contains("pub fn gravity_torque(q: &[f64; 2]) -> [f64; 2] {\n    [0.0, 0.0]\n}"),
        "{}",
        g.code
    );
}

#[test]
fn bad_specs_are_clear_errors() {
    let mut s = planar(9.81);
    s.joints[1].axis = [0.0, 0.0, 2.0];
    let e = generate(&s, "x", None, "t").unwrap_err();
    assert!(
        e.message.contains("joint 'j2'") && e.message.contains("unit"),
        "{e}"
    );
    let mut s = planar(9.81);
    s.bodies.pop();
    assert!(generate(&s, "x", None, "t")
        .unwrap_err()
        .message
        .contains("2 joints but 1 bodies"));
    let mut s = planar(9.81);
    s.bodies[0].mass = f64::NAN;
    assert!(generate(&s, "x", None, "t")
        .unwrap_err()
        .message
        .contains("finite"));
    let s = planar(9.81);
    assert!(generate(&s, "x", Some("not a path"), "t").is_err());
}

/// Without the run-time dispatch (`EmitOptions::runtime_dispatch = false`, `vs robot-gen
/// --no-unsafe`) the module has no `unsafe` and no `target_feature` attribute, still
/// has both forms of the forward dynamics and chooses between them by `cfg`, and
/// parses; everything else is the same code as the default's.
#[test]
fn a_module_without_unsafe() {
    let spec = planar(9.81);
    let with = generate(&spec, "planar", Some("::vs_runtime"), "test").unwrap();
    let opts = EmitOptions {
        runtime_dispatch: false,
    };
    let without = generate_with(&spec, "planar", Some("::vs_runtime"), "test", &opts).unwrap();
    syn::parse_file(&without.code).unwrap();
    assert!(with.code.contains("unsafe {") && with.code.contains("target_feature(enable"));
    for absent in [
        "unsafe {",
        "unsafe fn",
        "unsafe_code",
        "target_feature(enable",
        "is_x86_feature_detected",
    ] {
        assert!(
            !without.code.contains(absent),
            "{absent}:\n{}",
            without.code
        );
    }
    for present in [
        "pub fn forward_dynamics_fused(",
        "pub fn forward_dynamics_plain(",
        "#[cfg(any(target_feature = \"fma\", target_arch = \"aarch64\"))]",
        "#[cfg(not(any(target_feature = \"fma\", target_arch = \"aarch64\")))]",
    ] {
        assert!(
            without.code.contains(present),
            "{present}:\n{}",
            without.code
        );
    }
    // the other functions are written the same way
    let tail = |c: &str| c[c.find("pub fn mass_matrix(").unwrap()..].to_string();
    assert_eq!(tail(&with.code), tail(&without.code));
    assert_eq!(with.ops, without.ops);
    // and compiles where unsafe code is forbidden (the default module does not)
    let dir = std::env::temp_dir().join(format!("vs_robot_gen_no_unsafe_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let compile = |code: &str, file: &str| {
        let path = dir.join(file);
        std::fs::write(&path, code).unwrap();
        let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
        std::process::Command::new(rustc)
            .args([
                "--crate-type",
                "lib",
                "--edition",
                "2021",
                "-F",
                "unsafe_code",
                "-o",
            ])
            .arg(dir.join(format!("{file}.rlib")))
            .arg(&path)
            .output()
            .unwrap()
    };
    let bare = generate_with(&spec, "planar", None, "test", &opts).unwrap();
    let ok = compile(&bare.code, "without.rs");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let bare = generate(&spec, "planar", None, "test").unwrap();
    let refused = compile(&bare.code, "with.rs");
    assert!(
        !refused.status.success()
            && String::from_utf8_lossy(&refused.stderr).contains("unsafe_code"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
