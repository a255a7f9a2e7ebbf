//! Golden tests of `vs_runtime::robot` against Pinocchio 4.1 reference data
//! (`reference/*_dynamics.json`, see `reference/README.md`), consistency checks
//! (Ḣ − 2C skew, forward ∘ inverse dynamics, Jacobian vs pose differences),
//! allocation-freedom of the hot functions, and every construction error.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;
use vs_runtime::robot::{InertiaProblem, Robot, RobotError, UrdfOptions};

// ----- allocation counter ------------------------------------------------------------

/// Counts the allocations made by the current thread (tests run on several threads).
struct CountingAlloc;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call unchanged to the system allocator; the counter is a
// const-initialized thread-local `Cell` without destructor, so touching it never
// allocates or re-enters the allocator.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

// ----- reference data ------------------------------------------------------------------

const ARM3_URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/arm3.urdf");
const UR5_URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/ur5.urdf");
const ARM3_JSON: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../reference/arm3_dynamics.json"
);
const UR5_JSON: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../reference/ur5_dynamics.json"
);
const PANDA_URDF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../reference/robots/panda.urdf"
);
const PANDA_JSON: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../reference/panda_dynamics.json"
);

/// The fingers locked as in `reference/make_panda_reference.py`.
fn panda_fingers() -> UrdfOptions {
    UrdfOptions::new()
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02)
}

fn panda() -> Robot<7> {
    Robot::<7>::from_urdf_file_with_options(PANDA_URDF, "camera", &panda_fingers())
        .expect("the Panda loads with its fingers locked")
}

fn load_json(path: &str) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parse {path}: {e}"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn vec_of<const N: usize>(v: &Value) -> SVector<f64, N> {
    let a = v.as_array().expect("array");
    assert_eq!(a.len(), N, "vector length");
    SVector::from_fn(|i, _| num(&a[i]))
}

fn mat_of<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let rows = v.as_array().expect("array of rows");
    assert_eq!(rows.len(), R, "row count");
    for r in rows {
        assert_eq!(r.as_array().expect("row").len(), C, "column count");
    }
    SMatrix::from_fn(|i, j| num(&rows[i][j]))
}

/// Largest `|a − b| / max(1, |b|)` (absolute for O(1) values, relative for large ones).
fn max_err<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    a.iter()
        .zip(b.iter())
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

fn homogeneous(t: &Isometry3<f64>) -> SMatrix<f64, 4, 4> {
    t.to_homogeneous()
}

const TOL: f64 = 1e-9;

fn check_golden<const N: usize>(robot: &Robot<N>, json: &str) {
    let data = load_json(json);
    let names: Vec<String> = data["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(robot.joint_names(), names.as_slice());
    assert_eq!(robot.base_frame(), data["base_frame"].as_str().unwrap());
    assert_eq!(robot.gravity(), vec_of::<3>(&data["gravity"]));
    let samples = data["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 20);
    let mut worst = [0.0_f64; 8];
    for (n, s) in samples.iter().enumerate() {
        let q = vec_of::<N>(&s["q"]);
        let qd = vec_of::<N>(&s["qd"]);
        let qdd = vec_of::<N>(&s["qdd"]);
        let (t, j) = robot.camera_pose_jacobian(&q);
        let errs = [
            max_err(&robot.mass_matrix(&q), &mat_of::<N, N>(&s["H"])),
            max_err(&robot.gravity_torque(&q), &vec_of::<N>(&s["g"])),
            max_err(&robot.coriolis_matrix(&q, &qd), &mat_of::<N, N>(&s["C"])),
            max_err(&robot.nonlinear_effects(&q, &qd), &vec_of::<N>(&s["nle"])),
            max_err(
                &robot.inverse_dynamics(&q, &qd, &qdd),
                &vec_of::<N>(&s["tau"]),
            ),
            max_err(&homogeneous(&t), &mat_of::<4, 4>(&s["T_base_camera"])),
            max_err(&j, &mat_of::<6, N>(&s["J_camera_local"])),
            // The separate calls agree with the combined one.
            max_err(&homogeneous(&robot.camera_pose(&q)), &homogeneous(&t))
                .max(max_err(&robot.camera_jacobian(&q), &j)),
        ];
        let what = [
            "H",
            "g",
            "C",
            "nle",
            "tau",
            "T_base_camera",
            "J_camera_local",
            "pose/jac",
        ];
        for (k, e) in errs.iter().enumerate() {
            assert!(*e <= TOL, "{json} sample {n}: {} differs by {e:e}", what[k]);
            worst[k] = worst[k].max(*e);
        }
    }
    eprintln!(
        "{json}: worst errors H g C nle tau T J = {:?}",
        worst.map(|e| format!("{e:.1e}"))
    );
}

fn reference<const N: usize>(urdf: &str) -> Robot<N> {
    Robot::<N>::from_urdf_file(urdf, "camera").expect("reference URDF loads")
}

#[test]
fn golden_arm3() {
    check_golden::<3>(&reference(ARM3_URDF), ARM3_JSON);
}

#[test]
fn golden_ur5() {
    check_golden::<6>(&reference(UR5_URDF), UR5_JSON);
}

/// The Panda with its fingers locked, against Pinocchio's `buildReducedModel`.
#[test]
fn golden_panda() {
    let data = load_json(PANDA_JSON);
    let locked = data["locked_joints"].as_object().unwrap();
    let mut options = UrdfOptions::new();
    for (name, v) in locked {
        options = options.lock(name.clone(), num(v));
    }
    assert_eq!(options, panda_fingers());
    check_golden::<7>(&panda(), PANDA_JSON);
    // Forward dynamics inverts Pinocchio's inverse dynamics.
    let robot = panda();
    for s in data["samples"].as_array().unwrap() {
        let (q, qd, qdd) = (
            vec_of::<7>(&s["q"]),
            vec_of::<7>(&s["qd"]),
            vec_of(&s["qdd"]),
        );
        let fd = robot.forward_dynamics(&q, &qd, &vec_of::<7>(&s["tau"]));
        assert!(max_err(&fd, &qdd) < 1e-9, "{fd} vs {qdd}");
    }
    // The joint limits are the URDF's.
    assert_eq!(robot.joint_limits()[3], (-3.0718, -0.0698));
}

/// The comparison can fail: a perturbed model is caught.
#[test]
fn golden_detects_a_wrong_model() {
    let xml = std::fs::read_to_string(UR5_URDF)
        .unwrap()
        .replace("<mass value=\"2.275\"/>", "<mass value=\"2.2750001\"/>");
    let robot = Robot::<6>::from_urdf_str(&xml, "camera").unwrap();
    let data = load_json(UR5_JSON);
    let s = &data["samples"][0];
    let q = vec_of::<6>(&s["q"]);
    let e = max_err(&robot.gravity_torque(&q), &vec_of::<6>(&s["g"]));
    assert!(e > TOL, "a 1e-7 kg change must be visible, got {e:e}");
}

// ----- consistency checks ---------------------------------------------------------------

fn samples<const N: usize>(json: &str) -> Vec<[SVector<f64, N>; 3]> {
    load_json(json)["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| [vec_of(&s["q"]), vec_of(&s["qd"]), vec_of(&s["qdd"])])
        .collect()
}

fn check_consistency<const N: usize>(robot: &Robot<N>, json: &str) {
    check_identities(robot, &samples::<N>(json));
}

/// Dynamics identities at the states `samples` (`[q, q̇, q̈]`).
fn check_identities<const N: usize>(robot: &Robot<N>, samples: &[[SVector<f64, N>; 3]]) {
    for (n, &[q, qd, qdd]) in samples.iter().enumerate() {
        // Ḣ − 2C skew-symmetric (Ḣ by central difference along q̇).
        let eps = 1e-6;
        let hdot =
            (robot.mass_matrix(&(q + qd * eps)) - robot.mass_matrix(&(q - qd * eps))) / (2.0 * eps);
        let c = robot.coriolis_matrix(&q, &qd);
        let m = hdot - c * 2.0;
        let skew_res = (m + m.transpose()).amax();
        assert!(
            skew_res < 1e-7,
            "sample {n}: Hdot - 2C not skew ({skew_res:e})"
        );
        // H symmetric positive definite, rnea(q, 0, 0) = g.
        let h = robot.mass_matrix(&q);
        assert_eq!(h, h.transpose(), "sample {n}: H not symmetric");
        assert!(
            h.cholesky().is_some(),
            "sample {n}: H not positive definite: {h}"
        );
        let z = SVector::<f64, N>::zeros();
        let g = robot.gravity_torque(&q);
        assert!((robot.inverse_dynamics(&q, &z, &z) - g).amax() < 1e-12 * g.amax().max(1.0));
        // C q̇ + g = nle.
        let nle = robot.nonlinear_effects(&q, &qd);
        assert!((c * qd + robot.gravity_torque(&q) - nle).amax() < 1e-11);
        // τ = H q̈ + nle.
        let tau = robot.inverse_dynamics(&q, &qd, &qdd);
        assert!((h * qdd + nle - tau).amax() < 1e-11);
        // Forward dynamics inverts inverse dynamics.
        let back = robot.forward_dynamics(&q, &qd, &tau);
        let fd_err = (back - qdd).amax();
        assert!(fd_err < 1e-9, "sample {n}: FD(ID(qdd)) - qdd = {fd_err:e}");
        // Kinetic energy.
        let ke = robot.kinetic_energy(&q, &qd);
        assert!((ke - 0.5 * qd.dot(&(h * qd))).abs() < 1e-12 * ke.max(1.0));
        // J_c q̇ = camera twist from central differences of the pose.
        let tp = robot.camera_pose(&(q + qd * eps)).to_homogeneous();
        let tm = robot.camera_pose(&(q - qd * eps)).to_homogeneous();
        let t = robot.camera_pose(&q);
        let rt = t.rotation.to_rotation_matrix().into_inner().transpose();
        let dp: Vector3<f64> =
            (tp.fixed_view::<3, 1>(0, 3) - tm.fixed_view::<3, 1>(0, 3)) / (2.0 * eps);
        let dr: Matrix3<f64> =
            (tp.fixed_view::<3, 3>(0, 0) - tm.fixed_view::<3, 3>(0, 0)) / (2.0 * eps);
        let w = rt * dr; // ≈ [ω]× in camera axes
        let twist = SVector::<f64, 6>::from_column_slice(&[
            (rt * dp).x,
            (rt * dp).y,
            (rt * dp).z,
            0.5 * (w[(2, 1)] - w[(1, 2)]),
            0.5 * (w[(0, 2)] - w[(2, 0)]),
            0.5 * (w[(1, 0)] - w[(0, 1)]),
        ]);
        let jqd = robot.camera_jacobian(&q) * qd;
        let tw_err = (jqd - twist).amax();
        assert!(tw_err < 1e-8, "sample {n}: J qd vs FD twist {tw_err:e}");
    }
}

#[test]
fn consistency_arm3() {
    check_consistency(
        &Robot::<3>::from_urdf_file(ARM3_URDF, "camera").unwrap(),
        ARM3_JSON,
    );
}

#[test]
fn consistency_ur5() {
    check_consistency(
        &Robot::<6>::from_urdf_file(UR5_URDF, "camera").unwrap(),
        UR5_JSON,
    );
}

#[test]
fn consistency_panda() {
    check_consistency(&panda(), PANDA_JSON);
}

#[test]
fn consistency_with_camera_offset_and_gravity() {
    let mut robot = Robot::<6>::from_urdf_file(UR5_URDF, "tool0").unwrap();
    let reference = Robot::<6>::from_urdf_file(UR5_URDF, "camera").unwrap();
    // tool0 + Trans(0, -0.06, 0.04) is the reference camera.
    robot.set_camera_offset(Isometry3::translation(0.0, -0.06, 0.04));
    let [q, qd, _] = samples::<6>(UR5_JSON)[3];
    let (a, ja) = robot.camera_pose_jacobian(&q);
    let (b, jb) = reference.camera_pose_jacobian(&q);
    assert!(max_err(&a.to_homogeneous(), &b.to_homogeneous()) < 1e-14);
    assert!(max_err(&ja, &jb) < 1e-14);
    // A rotated offset: pose composes, the FD twist check still holds.
    let off = Isometry3::from_parts(
        Translation3::new(0.01, 0.02, 0.03),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
    );
    robot.set_camera_offset(off);
    assert!(
        max_err(
            &robot.camera_offset().to_homogeneous(),
            &off.to_homogeneous()
        ) < 1e-15
    );
    let expected = Robot::<6>::from_urdf_file(UR5_URDF, "tool0")
        .unwrap()
        .camera_pose(&q)
        * off;
    assert!(
        max_err(
            &robot.camera_pose(&q).to_homogeneous(),
            &expected.to_homogeneous()
        ) < 1e-14
    );
    check_consistency(&robot, UR5_JSON);
    // Gravity scales g(q) and leaves H, C alone.
    let g0 = robot.gravity_torque(&q);
    robot.set_gravity(Vector3::new(0.0, 0.0, -2.0 * 9.81));
    assert!((robot.gravity_torque(&q) - g0 * 2.0).amax() < 1e-12);
    robot.set_gravity(Vector3::zeros());
    assert_eq!(robot.gravity_torque(&q), SVector::<f64, 6>::zeros());
    assert!(
        (robot.nonlinear_effects(&q, &qd) - robot.coriolis_matrix(&q, &qd) * qd).amax() < 1e-12
    );
}

// ----- allocation freedom ---------------------------------------------------------------

#[test]
fn hot_functions_do_not_allocate() {
    let arm3 = Robot::<3>::from_urdf_file(ARM3_URDF, "camera").unwrap();
    let mut ur5 = Robot::<6>::from_urdf_file(UR5_URDF, "camera").unwrap();
    let q = SVector::<f64, 6>::from_column_slice(&[0.1, -0.4, 0.9, -1.2, 0.5, 0.3]);
    let qd = SVector::<f64, 6>::from_column_slice(&[0.3, 0.2, -0.1, 0.4, -0.5, 0.6]);
    let q3 = SVector::<f64, 3>::new(0.2, -0.3, 0.4);
    let mut sink = 0.0;
    let before = allocations();
    for _ in 0..3 {
        let q = black_box(q);
        let qd = black_box(qd);
        ur5.set_camera_offset(black_box(Isometry3::translation(0.0, 0.0, 0.1)));
        ur5.set_gravity(black_box(Vector3::new(0.0, 0.0, -9.81)));
        sink += ur5.camera_pose(&q).translation.x;
        sink += ur5.camera_jacobian(&q)[(0, 0)];
        let (t, j) = ur5.camera_pose_jacobian(&q);
        sink += t.translation.y + j[(1, 1)];
        sink += ur5.mass_matrix(&q)[(0, 0)];
        sink += ur5.gravity_torque(&q)[1];
        sink += ur5.coriolis_matrix(&q, &qd)[(1, 2)];
        sink += ur5.nonlinear_effects(&q, &qd)[2];
        let tau = ur5.inverse_dynamics(&q, &qd, &qd);
        sink += ur5.forward_dynamics(&q, &qd, &tau)[3];
        sink += ur5.kinetic_energy(&q, &qd);
        sink += ur5.joint_limits()[0].0 + ur5.joint_names().len() as f64;
        sink += arm3.inverse_dynamics(&q3, &q3, &q3)[0] + arm3.forward_dynamics(&q3, &q3, &q3)[1];
        sink += arm3.coriolis_matrix(&q3, &q3)[(0, 1)];
    }
    let after = allocations();
    black_box(sink);
    assert_eq!(
        after - before,
        0,
        "hot functions allocated {} times",
        after - before
    );
    // The counter works: constructing a robot allocates.
    let c0 = allocations();
    black_box(Robot::<3>::from_urdf_file(ARM3_URDF, "camera").unwrap());
    assert!(allocations() > c0);
}

// ----- small models with analytic dynamics --------------------------------------------

fn mk_link(name: &str, mass: f64, com: [f64; 3]) -> String {
    if mass == 0.0 {
        return format!("<link name=\"{name}\"/>");
    }
    format!(
        "<link name=\"{name}\"><inertial><origin xyz=\"{} {} {}\"/><mass value=\"{mass}\"/>\
         <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/></inertial></link>",
        com[0], com[1], com[2]
    )
}

fn mk_joint(name: &str, kind: &str, parent: &str, child: &str, xyz: &str, axis: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>\
         <origin xyz=\"{xyz}\"/><axis xyz=\"{axis}\"/></joint>"
    )
}

fn urdf(parts: &[String]) -> String {
    format!("<robot name=\"t\">{}</robot>", parts.concat())
}

/// A pendulum whose only mass is a point mass on a fixed branch off the moving link:
/// the branch is merged into the body (H = m L², g(q) = −m g₀ L cos q).
#[test]
fn fixed_branch_mass_is_merged() {
    let (m, l) = (2.0, 0.7);
    let xml = urdf(&[
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("arm", 0.0, [0.0; 3]),
        mk_link("weight", m, [0.0; 3]),
        mk_link("cam", 0.0, [0.0; 3]),
        mk_joint("j", "continuous", "base", "arm", "0 0 0", "0 1 0"),
        mk_joint("wj", "fixed", "arm", "weight", &format!("{l} 0 0"), "1 0 0"),
        mk_joint("cj", "fixed", "arm", "cam", "0 0 0.1", "1 0 0"),
    ]);
    let robot = Robot::<1>::from_urdf_str(&xml, "cam").unwrap();
    for qv in [-2.0, -0.3, 0.0, 0.8, 2.5] {
        let q = SVector::<f64, 1>::new(qv);
        assert!((robot.mass_matrix(&q)[0] - m * l * l).abs() < 1e-14);
        let g = -9.81 * m * l * qv.cos();
        assert!((robot.gravity_torque(&q)[0] - g).abs() < 1e-13, "q = {qv}");
        let qd = SVector::<f64, 1>::new(1.3);
        assert!(robot.coriolis_matrix(&q, &qd)[0].abs() < 1e-14);
    }
    assert_eq!(robot.joint_limits(), [(f64::NEG_INFINITY, f64::INFINITY)]);
}

/// A vertical prismatic joint: H = m, g = m g₀, pose and Jacobian are a translation.
#[test]
fn prismatic_joint() {
    let xml = urdf(&[
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("slider", 3.0, [0.1, 0.0, 0.0]),
        mk_joint("z", "prismatic", "base", "slider", "0 0 0.5", "0 0 2").replace(
            "</joint>",
            "<limit lower=\"-0.2\" upper=\"0.3\" effort=\"1\" velocity=\"1\"/></joint>",
        ),
    ]);
    let robot = Robot::<1>::from_urdf_str(&xml, "slider").unwrap();
    let q = SVector::<f64, 1>::new(0.25);
    assert!((robot.mass_matrix(&q)[0] - 3.0).abs() < 1e-15);
    assert!((robot.gravity_torque(&q)[0] - 3.0 * 9.81).abs() < 1e-13);
    let t = robot.camera_pose(&q);
    assert!((t.translation.vector - Vector3::new(0.0, 0.0, 0.75)).norm() < 1e-15);
    let j = robot.camera_jacobian(&q);
    assert!(
        (j - SMatrix::<f64, 6, 1>::from_column_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0])).amax()
            < 1e-15
    );
    assert_eq!(robot.joint_limits(), [(-0.2, 0.3)]);
    let qdd = robot.forward_dynamics(
        &q,
        &SVector::zeros(),
        &SVector::<f64, 1>::new(3.0 * 9.81 + 6.0),
    );
    assert!((qdd[0] - 2.0).abs() < 1e-13);
}

#[test]
fn joint_limits_and_names() {
    let arm3 = Robot::<3>::from_urdf_file(ARM3_URDF, "camera").unwrap();
    let pi = std::f64::consts::PI;
    assert_eq!(arm3.joint_limits(), [(-pi, pi); 3]);
    assert_eq!(arm3.joint_names(), ["joint1", "joint2", "joint3"]);
    assert_eq!(arm3.camera_frame(), "camera");
    assert_eq!(arm3.dof(), 3);
    // Revolute without <limit> (URDF 1.0) and URDF 1.2 with only an upper bound.
    let base = [
        mk_link("b", 0.0, [0.0; 3]),
        mk_link("l", 1.0, [0.1, 0.0, 0.0]),
        mk_joint("j", "revolute", "b", "l", "0 0 0", "0 0 1"),
    ];
    let r = Robot::<1>::from_urdf_str(&urdf(&base), "l").unwrap();
    assert_eq!(r.joint_limits(), [(f64::NEG_INFINITY, f64::INFINITY)]);
    let v12 = urdf(&base)
        .replace("<robot name=\"t\">", "<robot name=\"t\" version=\"1.2\">")
        .replace("</joint>", "<limit upper=\"1.5\"/></joint>");
    let r = Robot::<1>::from_urdf_str(&v12, "l").unwrap();
    assert_eq!(r.joint_limits(), [(f64::NEG_INFINITY, 1.5)]);
}

/// No moving joint: a fixed camera, empty joint space; general (non axis-aligned)
/// joint axes go through the Rodrigues path.
#[test]
fn zero_dof_and_general_axes() {
    let xml = urdf(&[
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("cam", 1.0, [0.0; 3]),
        mk_joint("cj", "fixed", "base", "cam", "0.1 0.2 0.3", "1 0 0"),
    ]);
    let robot = Robot::<0>::from_urdf_str(&xml, "cam").unwrap();
    let q = SVector::<f64, 0>::zeros();
    let t = robot.camera_pose(&q);
    assert!((t.translation.vector - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-15);
    assert_eq!(robot.camera_jacobian(&q).len(), 0);
    assert_eq!(robot.forward_dynamics(&q, &q, &q).len(), 0);
    assert_eq!(robot.kinetic_energy(&q, &q), 0.0);
    // Skewed axes on the reference arm: consistency still holds.
    let xml = std::fs::read_to_string(ARM3_URDF)
        .unwrap()
        .replacen("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0.3 1 -0.2\"/>", 1)
        .replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0.1 0 1\"/>", 1);
    let skewed = Robot::<3>::from_urdf_str(&xml, "camera").unwrap();
    check_consistency(&skewed, ARM3_JSON);
    let reference = Robot::<3>::from_urdf_file(ARM3_URDF, "camera").unwrap();
    let q = SVector::<f64, 3>::new(0.4, -0.3, 0.8);
    assert!((skewed.mass_matrix(&q) - reference.mass_matrix(&q)).amax() > 1e-3);
}

/// Branches that cannot affect the chain are ignored: a massless moving branch and a
/// moving branch off the fixed ground.
#[test]
fn harmless_branches_are_ignored() {
    let xml = urdf(&[
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("l1", 1.0, [0.2, 0.0, 0.0]),
        mk_link("cam", 0.0, [0.0; 3]),
        mk_link("ghost", 0.0, [0.0; 3]),
        mk_link("other_arm", 5.0, [0.3, 0.0, 0.0]),
        mk_joint("j1", "revolute", "base", "l1", "0 0 0", "0 1 0"),
        mk_joint("cj", "fixed", "l1", "cam", "0.4 0 0", "1 0 0"),
        mk_joint("ghost_j", "revolute", "l1", "ghost", "0 0 0", "0 0 1"),
        mk_joint("other_j", "revolute", "base", "other_arm", "1 0 0", "0 0 1"),
    ]);
    let robot = Robot::<1>::from_urdf_str(&xml, "cam").unwrap();
    let q = SVector::<f64, 1>::new(0.0);
    assert!((robot.mass_matrix(&q)[0] - 0.04).abs() < 1e-15);
}

/// A joint moving only massless links: H is singular, forward dynamics still answers.
#[test]
fn forward_dynamics_with_massless_joint_does_not_panic() {
    let xml = urdf(&[
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("l1", 1.0, [0.3, 0.0, 0.0]),
        mk_link("l2", 0.0, [0.0; 3]),
        mk_joint("j1", "revolute", "base", "l1", "0 0 0", "0 0 1"),
        mk_joint("j2", "revolute", "l1", "l2", "0.5 0 0", "1 0 0"),
    ]);
    let robot = Robot::<2>::from_urdf_str(&xml, "l2").unwrap();
    let q = SVector::<f64, 2>::new(0.3, 0.2);
    let qdd = robot.forward_dynamics(&q, &SVector::zeros(), &SVector::<f64, 2>::new(0.09, 1.0));
    assert!(qdd.iter().all(|x| x.is_finite()));
    assert!((qdd[0] - 1.0).abs() < 1e-9 && qdd[1].abs() < 1e-9, "{qdd}");
}

// ----- errors ------------------------------------------------------------------------------

fn chain3(extra: &[String]) -> String {
    let mut parts = vec![
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("l1", 1.0, [0.1, 0.0, 0.0]),
        mk_link("l2", 1.0, [0.1, 0.0, 0.0]),
        mk_link("cam", 0.0, [0.0; 3]),
        mk_joint("j1", "revolute", "base", "l1", "0 0 0", "0 0 1"),
        mk_joint("j2", "revolute", "l1", "l2", "0.3 0 0", "0 1 0"),
        mk_joint("cj", "fixed", "l2", "cam", "0.3 0 0", "1 0 0"),
    ];
    parts.extend_from_slice(extra);
    urdf(&parts)
}

fn err<const N: usize>(xml: &str, camera: &str) -> RobotError {
    match Robot::<N>::from_urdf_str(xml, camera) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn error_parse() {
    let e = err::<1>("<robot name=\"x\"><link name=\"a\"></robot>", "a");
    let RobotError::Parse { ref message } = e else {
        panic!("wrong error {e:?}")
    };
    assert!(!message.is_empty());
    let text = e.to_string();
    assert!(
        text.contains("cannot parse the URDF") && text.contains(message.as_str()),
        "{text}"
    );
    // A joint without its required <child>.
    let e = err::<1>(
        "<robot name=\"x\"><link name=\"a\"/><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/></joint></robot>",
        "a",
    );
    assert!(matches!(e, RobotError::Parse { .. }), "{e:?}");
}

#[test]
fn error_camera_frame_not_found() {
    let e = err::<3>(&std::fs::read_to_string(ARM3_URDF).unwrap(), "kamera");
    let RobotError::CameraFrameNotFound {
        ref frame,
        ref available,
    } = e
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!(frame, "kamera");
    assert_eq!(
        available,
        &["base_link", "link1", "link2", "link3", "tool", "camera"]
    );
    let text = e.to_string();
    assert!(
        text.contains("'kamera'") && text.contains("base_link, link1, link2, link3, tool, camera"),
        "{text}"
    );
}

#[test]
fn error_branching_tree() {
    // A massive moving branch off l1, besides the chain joint j2.
    let xml = chain3(&[
        mk_link("finger", 0.5, [0.05, 0.0, 0.0]),
        mk_joint("fj", "prismatic", "l1", "finger", "0 0 0", "1 0 0"),
    ]);
    let e = err::<2>(&xml, "cam");
    let RobotError::BranchingTree {
        ref link,
        ref joint,
        ref chain_joint,
        ..
    } = e
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!(
        (link.as_str(), joint.as_str(), chain_joint.as_deref()),
        ("l1", "fj", Some("j2"))
    );
    let text = e.to_string();
    assert!(
        text.contains("'l1'") && text.contains("'fj'") && text.contains("'j2'"),
        "{text}"
    );
    // A massive moving branch below the camera's body (past the last chain joint),
    // reached through a fixed, massless link.
    let xml = chain3(&[
        mk_link("flange", 0.0, [0.0; 3]),
        mk_link("gripper", 0.5, [0.05, 0.0, 0.0]),
        mk_joint("fl", "fixed", "l2", "flange", "0.35 0 0", "1 0 0"),
        mk_joint("gj", "revolute", "flange", "gripper", "0 0 0", "1 0 0"),
    ]);
    let e = err::<2>(&xml, "cam");
    let RobotError::BranchingTree {
        ref link,
        ref joint,
        ref chain_joint,
        ..
    } = e
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!(
        (link.as_str(), joint.as_str(), chain_joint.as_deref()),
        ("flange", "gj", None)
    );
    assert!(e.to_string().contains("past the last moving joint"));
}

#[test]
fn error_unsupported_joint() {
    for kind in ["floating", "planar", "spherical"] {
        let xml = chain3(&[]).replace(
            "<joint name=\"j2\" type=\"revolute\">",
            &format!("<joint name=\"j2\" type=\"{kind}\">"),
        );
        let e = err::<2>(&xml, "cam");
        let RobotError::UnsupportedJoint {
            ref joint,
            ref joint_type,
        } = e
        else {
            panic!("wrong error {e:?}")
        };
        assert_eq!((joint.as_str(), joint_type.as_str()), ("j2", kind));
        let text = e.to_string();
        assert!(text.contains("'j2'") && text.contains(kind), "{text}");
    }
    let xml = chain3(&[]).replace(
        "<axis xyz=\"0 1 0\"/></joint>",
        "<axis xyz=\"0 1 0\"/><mimic joint=\"j1\"/></joint>",
    );
    let e = err::<2>(&xml, "cam");
    assert!(
        matches!(e, RobotError::UnsupportedJoint { ref joint, ref joint_type } if joint == "j2" && joint_type == "mimic"),
        "{e:?}"
    );
    // Continuous is fine (revolute).
    let xml = chain3(&[]).replace("type=\"revolute\"", "type=\"continuous\"");
    assert!(Robot::<2>::from_urdf_str(&xml, "cam").is_ok());
}

#[test]
fn error_dof_mismatch() {
    let xml = std::fs::read_to_string(ARM3_URDF).unwrap();
    let e = err::<2>(&xml, "camera");
    let RobotError::DofMismatch {
        expected,
        found,
        ref joints,
        ..
    } = e
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!((expected, found), (2, 3));
    assert_eq!(joints, &["joint1", "joint2", "joint3"]);
    let text = e.to_string();
    assert!(
        text.contains("3 moving joint") && text.contains("Robot<2>") && text.contains("Robot<3>"),
        "{text}"
    );
    // A camera frame up the chain has fewer moving joints.
    let e = err::<3>(&xml, "link2");
    assert!(
        matches!(
            e,
            RobotError::DofMismatch {
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn error_invalid_model() {
    let cases: Vec<(String, &str)> = vec![
        (
            chain3(&[]).replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 0 0\"/>"),
            "axis",
        ),
        (chain3(&[mk_link("l1", 0.0, [0.0; 3])]), "defined twice"),
        (
            chain3(&[]).replace("<child link=\"cam\"/>", "<child link=\"nowhere\"/>"),
            "'nowhere'",
        ),
        (chain3(&[mk_link("stray", 0.0, [0.0; 3])]), "root links"),
        (
            chain3(&[]).replace("<mass value=\"1\"/>", "<mass value=\"-1\"/>"),
            "negative mass",
        ),
    ];
    for (xml, needle) in cases {
        let e = err::<2>(&xml, if needle == "'nowhere'" { "l2" } else { "cam" });
        assert!(
            matches!(e, RobotError::InvalidModel { .. }),
            "{needle}: {e:?}"
        );
        assert!(e.to_string().contains(needle), "{needle}: {e}");
    }
}

#[test]
fn error_file_names_the_path() {
    let missing = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/no_such_robot.urdf");
    let e = Robot::<3>::from_urdf_file(missing, "camera").unwrap_err();
    assert!(matches!(e, RobotError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains(missing), "{e}");
    assert!(std::error::Error::source(&e).is_some());

    let dir = std::env::temp_dir().join(format!("vs_runtime_robot_golden_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link name=\"a\"></robot>").unwrap();
    let e = Robot::<1>::from_urdf_file(&bad, "a").unwrap_err();
    assert!(matches!(e, RobotError::InFile { .. }), "{e:?}");
    assert!(matches!(e.cause(), RobotError::Parse { .. }), "{e:?}");
    assert!(e.to_string().contains(bad.to_str().unwrap()), "{e}");
    let wrong_dof = Robot::<2>::from_urdf_file(ARM3_URDF, "camera").unwrap_err();
    assert!(wrong_dof.to_string().contains("arm3.urdf"), "{wrong_dof}");
    assert!(matches!(wrong_dof.cause(), RobotError::DofMismatch { .. }));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_armature_is_refused_and_names_the_joint() {
    let mut r = Robot::<6>::from_urdf_file(
        concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/robots/ur5.urdf"),
        "camera",
    )
    .unwrap();
    r.set_armature([0.1; 6]).unwrap();
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let mut a = [0.1; 6];
        a[4] = bad;
        let e = r.set_armature(a).unwrap_err();
        assert!(
            matches!(&e, RobotError::InvalidArmature { joint, .. } if joint == "wrist_2_joint"),
            "{e:?}"
        );
        assert!(e.to_string().contains("≥ 0"), "{e}");
        // unchanged
        assert_eq!(r.armature(), &[0.1; 6]);
    }
}

// ----- locked joints ------------------------------------------------------------------------

/// The Panda URDF with the finger joints turned into fixed joints by hand at 0.02 m: the
/// locked model must be the same robot.
#[test]
fn locking_equals_fixing_by_hand() {
    let xml = std::fs::read_to_string(PANDA_URDF).unwrap();
    let mut fixed = xml.clone();
    for (joint, y) in [
        ("panda_finger_joint1", "0.02"),
        ("panda_finger_joint2", "-0.02"),
    ] {
        let start = fixed.find(&format!("<joint name=\"{joint}\"")).unwrap();
        let end = start + fixed[start..].find("</joint>").unwrap();
        let body = fixed[start..end]
            .replace("type=\"prismatic\"", "type=\"fixed\"")
            .replace("xyz=\"0 0 0.0584\"", &format!("xyz=\"0 {y} 0.0584\""));
        fixed.replace_range(start..end, &body);
    }
    let by_hand = Robot::<7>::from_urdf_str(&fixed, "camera").unwrap();
    let locked = Robot::<7>::from_urdf_str_with_options(&xml, "camera", &panda_fingers()).unwrap();
    for [q, qd, qdd] in samples::<7>(PANDA_JSON) {
        assert!(max_err(&locked.mass_matrix(&q), &by_hand.mass_matrix(&q)) < 1e-15);
        let (a, b) = (
            locked.inverse_dynamics(&q, &qd, &qdd),
            by_hand.inverse_dynamics(&q, &qd, &qdd),
        );
        assert!(max_err(&a, &b) < 1e-14, "{a} {b}");
        assert_eq!(locked.camera_pose(&q), by_hand.camera_pose(&q));
    }
    // The fingers' mass is in the model: it differs from one without them.
    let without = fixed
        .replace("<mass value=\"0.015\"/>", "<mass value=\"0\"/>")
        .replace("2.3749999999999997e-06", "0")
        .replace("7.5e-07", "0");
    let light = Robot::<7>::from_urdf_str(&without, "camera").unwrap();
    let q = samples::<7>(PANDA_JSON)[0][0];
    assert!(max_err(&light.gravity_torque(&q), &locked.gravity_torque(&q)) > 1e-4);
}

/// A locked prismatic branch carrying a body with a rotational inertia off a pendulum:
/// its mass moves by the locked displacement and its inertia adds about the pendulum
/// axis by the parallel-axis theorem: `H = m (L + d)² + I_yy`, `g = −g₀ m (L + d) cos q`.
/// A locked revolute joint rotates its subtree: a branch locked at angle `a` about z
/// equals a fixed joint with `rpy = (0, 0, a)`.
#[test]
fn locked_branches_compose_inertias() {
    let (m, l, d, iyy) = (1.5, 0.6, 0.15, 0.02);
    let xml = urdf(&[
        mk_link("base", 0.0, [0.0; 3]),
        mk_link("arm", 0.0, [0.0; 3]),
        format!(
            "<link name=\"slider\"><inertial><origin xyz=\"0 0 0\"/><mass value=\"{m}\"/>\
             <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"0.015\"/>\
             </inertial></link>"
        ),
        mk_link("cam", 0.0, [0.0; 3]),
        mk_joint("j", "continuous", "base", "arm", "0 0 0", "0 1 0"),
        mk_joint(
            "s",
            "prismatic",
            "arm",
            "slider",
            &format!("{l} 0 0"),
            "2 0 0",
        )
        .replace(
            "</joint>",
            "<limit lower=\"-0.2\" upper=\"0.2\" effort=\"1\" velocity=\"1\"/></joint>",
        ),
        mk_joint("cj", "fixed", "arm", "cam", "0 0 0.1", "1 0 0"),
    ]);
    let e = Robot::<1>::from_urdf_str(&xml, "cam").unwrap_err();
    assert!(matches!(e, RobotError::BranchingTree { .. }), "{e:?}");
    let robot =
        Robot::<1>::from_urdf_str_with_options(&xml, "cam", &UrdfOptions::new().lock("s", d))
            .unwrap();
    for qv in [-2.0, -0.3, 0.0, 0.8, 2.5] {
        let q = SVector::<f64, 1>::new(qv);
        let h = robot.mass_matrix(&q)[0];
        assert!((h - (m * (l + d) * (l + d) + iyy)).abs() < 1e-14, "{h}");
        let g = -9.81 * m * (l + d) * qv.cos();
        assert!((robot.gravity_torque(&q)[0] - g).abs() < 1e-13, "q = {qv}");
    }
    assert_eq!(robot.joint_names(), ["j"]);

    // Revolute: locked at a = 0.7 about z equals the fixed joint with rpy (0, 0, a).
    let branch = |kind: &str, rpy: &str| {
        urdf(&[
            mk_link("base", 0.0, [0.0; 3]),
            mk_link("arm", 1.0, [0.2, 0.0, 0.0]),
            mk_link("blade", 2.0, [0.3, 0.1, 0.0]),
            mk_link("cam", 0.0, [0.0; 3]),
            mk_joint("j", "revolute", "base", "arm", "0 0 0", "0 1 0"),
            mk_joint("b", kind, "arm", "blade", "0.4 0 0", "0 0 1").replace(
                "<origin xyz=\"0.4 0 0\"/>",
                &format!("<origin xyz=\"0.4 0 0\" rpy=\"{rpy}\"/>"),
            ),
            mk_joint("cj", "fixed", "blade", "cam", "0.1 0 0", "1 0 0"),
        ])
    };
    let locked = Robot::<1>::from_urdf_str_with_options(
        &branch("continuous", "0 0 0"),
        "arm",
        &UrdfOptions::new().lock("b", 0.7),
    )
    .unwrap();
    let fixed = Robot::<1>::from_urdf_str(&branch("fixed", "0 0 0.7"), "arm").unwrap();
    // The camera on the locked branch: the locked joint is on the chain.
    let locked_cam = Robot::<1>::from_urdf_str_with_options(
        &branch("continuous", "0 0 0"),
        "cam",
        &UrdfOptions::new().lock("b", 0.7),
    )
    .unwrap();
    let fixed_cam = Robot::<1>::from_urdf_str(&branch("fixed", "0 0 0.7"), "cam").unwrap();
    for qv in [-1.0, 0.2, 1.3] {
        let q = SVector::<f64, 1>::new(qv);
        assert!((locked.mass_matrix(&q) - fixed.mass_matrix(&q)).amax() < 1e-15);
        assert!((locked.gravity_torque(&q) - fixed.gravity_torque(&q)).amax() < 1e-14);
        let (a, b) = (locked_cam.camera_pose(&q), fixed_cam.camera_pose(&q));
        assert!(max_err(&a.to_homogeneous(), &b.to_homogeneous()) < 1e-15);
        assert!((locked_cam.camera_jacobian(&q) - fixed_cam.camera_jacobian(&q)).amax() < 1e-15);
    }
}

/// A joint of the chain itself locked: the robot has one joint less, and its dynamics
/// are the full robot's restricted to the other joints at the locked position.
#[test]
fn a_locked_chain_joint_removes_it_from_the_chain() {
    let full = reference::<3>(ARM3_URDF);
    let q2 = 0.3;
    let opts = UrdfOptions::new().lock("joint2", q2);
    let reduced = Robot::<2>::from_urdf_file_with_options(ARM3_URDF, "camera", &opts).unwrap();
    assert_eq!(reduced.joint_names(), ["joint1", "joint3"]);
    let e = Robot::<3>::from_urdf_file_with_options(ARM3_URDF, "camera", &opts).unwrap_err();
    assert!(
        matches!(
            e.cause(),
            RobotError::DofMismatch {
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{e:?}"
    );
    for [q, qd, _] in samples::<3>(ARM3_JSON).into_iter().take(8) {
        let qf = SVector::<f64, 3>::new(q[0], q2, q[2]);
        let qdf = SVector::<f64, 3>::new(qd[0], 0.0, qd[2]);
        let (qr, qdr) = (
            SVector::<f64, 2>::new(q[0], q[2]),
            SVector::<f64, 2>::new(qd[0], qd[2]),
        );
        let hf = full.mass_matrix(&qf);
        let hr = reduced.mass_matrix(&qr);
        let idx = [0, 2];
        for (a, &i) in idx.iter().enumerate() {
            for (b, &k) in idx.iter().enumerate() {
                assert!((hr[(a, b)] - hf[(i, k)]).abs() < 1e-14);
            }
            let nf = full.nonlinear_effects(&qf, &qdf);
            assert!((reduced.nonlinear_effects(&qr, &qdr)[a] - nf[i]).abs() < 1e-13);
        }
        let (tf, jf) = full.camera_pose_jacobian(&qf);
        let (tr, jr) = reduced.camera_pose_jacobian(&qr);
        assert!(max_err(&tf.to_homogeneous(), &tr.to_homogeneous()) < 1e-14);
        for r in 0..6 {
            assert!((jr[(r, 0)] - jf[(r, 0)]).abs() < 1e-14);
            assert!((jr[(r, 1)] - jf[(r, 2)]).abs() < 1e-14);
        }
    }
}

/// The camera on a locked finger: the finger joint is on the chain, locked.
#[test]
fn the_camera_frame_may_hang_off_a_locked_joint() {
    let on_finger =
        Robot::<7>::from_urdf_file_with_options(PANDA_URDF, "panda_leftfinger", &panda_fingers())
            .unwrap();
    let hand = Robot::<7>::from_urdf_file_with_options(PANDA_URDF, "panda_hand", &panda_fingers())
        .unwrap();
    let q = samples::<7>(PANDA_JSON)[5][0];
    let expected = hand.camera_pose(&q) * Isometry3::translation(0.0, 0.02, 0.0584);
    assert!(
        max_err(
            &on_finger.camera_pose(&q).to_homogeneous(),
            &expected.to_homogeneous()
        ) < 1e-15
    );
    assert_eq!(on_finger.mass_matrix(&q), hand.mass_matrix(&q));
}

#[test]
fn error_an_unlocked_finger_names_the_option() {
    let e = Robot::<7>::from_urdf_file(PANDA_URDF, "camera").unwrap_err();
    let RobotError::BranchingTree {
        ref link,
        ref joint,
        ref chain_joint,
        suggested_position,
    } = *e.cause()
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!(
        (link.as_str(), joint.as_str(), chain_joint.as_deref()),
        ("panda_hand", "panda_finger_joint1", None)
    );
    assert_eq!(suggested_position, Some(0.02));
    let text = e.to_string();
    assert!(
        text.contains("panda.urdf")
            && text.contains("[robot] locked_joints = { panda_finger_joint1 = 0.02 }")
            && text.contains("UrdfOptions::lock(\"panda_finger_joint1\", 0.02)"),
        "{text}"
    );
    // One finger locked: the other one is named.
    let one = UrdfOptions::new().lock("panda_finger_joint1", 0.02);
    let e = Robot::<7>::from_urdf_file_with_options(PANDA_URDF, "camera", &one).unwrap_err();
    assert!(
        matches!(e.cause(), RobotError::BranchingTree { joint, .. } if joint == "panda_finger_joint2"),
        "{e:?}"
    );
    // A floating branch cannot be locked: the message says to make it fixed.
    let xml = chain3(&[
        mk_link("float", 0.5, [0.05, 0.0, 0.0]),
        mk_joint("fl", "floating", "l1", "float", "0 0 0", "1 0 0"),
    ]);
    let e = err::<2>(&xml, "cam");
    assert!(
        matches!(
            e,
            RobotError::BranchingTree {
                suggested_position: None,
                ..
            }
        ),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("make 'fl' fixed") && !text.contains("locked_joints"),
        "{text}"
    );
}

fn lock_err(xml: &str, camera: &str, options: &UrdfOptions) -> RobotError {
    match Robot::<2>::from_urdf_str_with_options(xml, camera, options) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn error_locking_a_joint_that_does_not_exist() {
    let e = lock_err(&chain3(&[]), "cam", &UrdfOptions::new().lock("j7", 0.0));
    let RobotError::LockedJointNotFound {
        ref joint,
        ref available,
    } = e
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!(
        (joint.as_str(), available.as_slice()),
        ("j7", &["j1".to_string(), "j2".to_string()][..])
    );
    let text = e.to_string();
    assert!(text.contains("'j7'") && text.contains("[j1, j2]"), "{text}");
    // Through a file: wrapped, naming the file.
    let e = Robot::<7>::from_urdf_file_with_options(
        PANDA_URDF,
        "camera",
        &panda_fingers().lock("panda_finger_joint3", 0.01),
    )
    .unwrap_err();
    assert!(
        matches!(e.cause(), RobotError::LockedJointNotFound { .. }),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("panda.urdf")
            && text.contains("panda_finger_joint3")
            && text.contains("panda_joint7, panda_finger_joint1, panda_finger_joint2"),
        "{text}"
    );
}

#[test]
fn error_locking_a_fixed_or_multi_dof_joint() {
    let e = lock_err(&chain3(&[]), "cam", &UrdfOptions::new().lock("cj", 0.0));
    assert!(
        matches!(&e, RobotError::LockedJointNotLockable { joint, joint_type } if joint == "cj" && joint_type == "fixed"),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("'cj'") && text.contains("fixed joint already") && text.contains("remove it"),
        "{text}"
    );
    let xml = chain3(&[
        mk_link("float", 0.5, [0.05, 0.0, 0.0]),
        mk_joint("fl", "planar", "l1", "float", "0 0 0", "1 0 0"),
    ]);
    let e = lock_err(&xml, "cam", &UrdfOptions::new().lock("fl", 0.0));
    assert!(
        matches!(e, RobotError::LockedJointNotLockable { .. }),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("'fl'") && text.contains("planar") && text.contains("fixed in the URDF"),
        "{text}"
    );
}

#[test]
fn error_locking_outside_the_limits_or_at_a_non_finite_position() {
    let xml = chain3(&[
        mk_link("finger", 0.5, [0.05, 0.0, 0.0]),
        mk_joint("fj", "prismatic", "l1", "finger", "0 0 0", "1 0 0").replace(
            "</joint>",
            "<limit lower=\"0\" upper=\"0.04\" effort=\"1\" velocity=\"1\"/></joint>",
        ),
    ]);
    assert!(Robot::<2>::from_urdf_str_with_options(
        &xml,
        "cam",
        &UrdfOptions::new().lock("fj", 0.04)
    )
    .is_ok());
    assert!(Robot::<2>::from_urdf_str_with_options(
        &xml,
        "cam",
        &UrdfOptions::new().lock("fj", 0.0)
    )
    .is_ok());
    let e = lock_err(&xml, "cam", &UrdfOptions::new().lock("fj", 0.05));
    assert!(
        matches!(e, RobotError::LockedJointValue { ref joint, value, limits, prismatic: true } if joint == "fj" && value == 0.05 && limits == (0.0, 0.04)),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("'fj' at 0.05 m") && text.contains("[0, 0.04] m"),
        "{text}"
    );
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = lock_err(&xml, "cam", &UrdfOptions::new().lock("fj", bad));
        assert!(matches!(e, RobotError::LockedJointValue { .. }), "{e:?}");
        assert!(e.to_string().contains("finite number"), "{e}");
    }
    // A continuous joint has no limits, but the position must still be finite.
    let cont = chain3(&[]).replace("type=\"revolute\"", "type=\"continuous\"");
    let ok =
        Robot::<1>::from_urdf_str_with_options(&cont, "cam", &UrdfOptions::new().lock("j2", 12.0));
    assert!(ok.is_ok());
    let e = Robot::<1>::from_urdf_str_with_options(
        &cont,
        "cam",
        &UrdfOptions::new().lock("j2", f64::NAN),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("'j2'") && e.to_string().contains("rad"),
        "{e}"
    );
    // Revolute with limits: in rad.
    let arm3 = std::fs::read_to_string(ARM3_URDF).unwrap();
    let e = Robot::<2>::from_urdf_str_with_options(
        &arm3,
        "camera",
        &UrdfOptions::new().lock("joint2", 4.0),
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("'joint2' at 4 rad") && text.contains("[-3.14159"),
        "{text}"
    );
}

// ----- physically consistent inertias --------------------------------------------------------

#[test]
fn every_reference_urdf_loads() {
    let _ = reference::<3>(ARM3_URDF);
    let _ = reference::<6>(UR5_URDF);
    let _ = reference::<6>(UR5_URDF);
    let _ = panda();
}

#[test]
fn error_a_non_physical_inertia_names_the_link() {
    let arm3 = std::fs::read_to_string(ARM3_URDF).unwrap();
    let start = arm3.find("<link name=\"link2\"").unwrap();
    let at = start + arm3[start..].find("ixx=\"").unwrap();
    let end = at + 5 + arm3[at + 5..].find('"').unwrap();
    // Not positive semi-definite: ixx = −1.
    let mut bad = arm3.clone();
    bad.replace_range(at..=end, "ixx=\"-1.0\"");
    let e = err::<3>(&bad, "camera");
    let RobotError::InvalidInertia {
        ref link,
        inertia,
        principal_moments,
        problem,
    } = e
    else {
        panic!("wrong error {e:?}")
    };
    assert_eq!(
        (link.as_str(), problem),
        ("link2", InertiaProblem::NotPositive)
    );
    assert_eq!(inertia[0], -1.0);
    assert!(principal_moments[0] < 0.0);
    let text = e.to_string();
    assert!(
        text.contains("'link2'")
            && text.contains("ixx=-1")
            && text.contains("negative")
            && text.contains("<inertia>"),
        "{text}"
    );
    // Positive moments that break the triangle inequality: 0.1 + 0.1 < 0.5.
    let triangle = chain3(&[]).replacen(
        "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>",
        "<inertia ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.5\"/>",
        1,
    );
    let e = err::<2>(&triangle, "cam");
    assert!(
        matches!(&e, RobotError::InvalidInertia { link, problem: InertiaProblem::Triangle, .. } if link == "l1"),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("'l1'") && text.contains("triangle inequality") && text.contains("5e-1"),
        "{text}"
    );
    // Not PSD through an off-diagonal entry (all diagonal entries positive).
    let off = chain3(&[]).replacen(
        "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>",
        "<inertia ixx=\"0.1\" ixy=\"0.2\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.1\"/>",
        1,
    );
    let e = err::<2>(&off, "cam");
    assert!(
        matches!(
            e,
            RobotError::InvalidInertia {
                problem: InertiaProblem::NotPositive,
                ..
            }
        ),
        "{e:?}"
    );
    // A thin rod (I1 = 0, I2 = I3) and the equality case are fine, and so is rounding
    // below the tolerance.
    for ok in [
        "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.1\"/>",
        "<inertia ixx=\"0.2\" ixy=\"0\" ixz=\"0\" iyy=\"0.3\" iyz=\"0\" izz=\"0.5\"/>",
        "<inertia ixx=\"0.2\" ixy=\"0\" ixz=\"0\" iyy=\"0.3\" iyz=\"0\" izz=\"0.5000001\"/>",
    ] {
        let xml = chain3(&[]).replacen(
            "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>",
            ok,
            1,
        );
        assert!(Robot::<2>::from_urdf_str(&xml, "cam").is_ok(), "{ok}");
    }
}

// ----- any serial chain of 1 to 7 joints ----------------------------------------------------

/// A serial chain of `n` joints with varied axes (coordinate and general, revolute and
/// prismatic), rotated joint frames and full, physically consistent inertias.
fn chain_urdf(n: usize) -> String {
    let mut parts = vec![mk_link("base", 0.0, [0.0; 3])];
    for k in 0..n {
        let f = k as f64;
        // Principal moments satisfying the triangle inequality, rotated by the
        // inertial frame's rpy.
        let (a, b, c) = (0.01 + 0.002 * f, 0.012 + 0.001 * f, 0.015);
        parts.push(format!(
            "<link name=\"l{k}\"><inertial><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\
             <mass value=\"{}\"/><inertia ixx=\"{a}\" ixy=\"0\" ixz=\"0\" iyy=\"{b}\" \
             iyz=\"0\" izz=\"{c}\"/></inertial></link>",
            0.05 + 0.01 * f,
            -0.02 * f,
            0.1,
            0.3 * f,
            -0.2,
            0.1 * f,
            1.0 + 0.3 * f
        ));
        let parent = if k == 0 {
            "base".to_string()
        } else {
            format!("l{}", k - 1)
        };
        let kind = if k == 2 { "prismatic" } else { "revolute" };
        let axis = [
            "0 0 1",
            "0 1 0",
            "1 0 0",
            "0.3 -1 0.2",
            "0 0 -1",
            "1 1 0",
            "0 1 0",
        ][k % 7];
        parts.push(format!(
            "<joint name=\"j{k}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"l{k}\"/>\
             <origin xyz=\"{} 0.05 {}\" rpy=\"{} {} 0\"/><axis xyz=\"{axis}\"/>\
             <limit lower=\"-2\" upper=\"2\" effort=\"1\" velocity=\"1\"/></joint>",
            0.1 + 0.02 * f,
            0.2 - 0.01 * f,
            0.5 * (f - 3.0),
            0.2 * f
        ));
    }
    parts.push(mk_link("cam", 0.0, [0.0; 3]));
    parts.push(format!(
        "<joint name=\"cj\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"cam\"/>\
             <origin xyz=\"0.05 -0.03 0.1\" rpy=\"0.3 -1.2 2.0\"/></joint>",
        n - 1
    ));
    urdf(&parts)
}

fn chain_states<const N: usize>() -> Vec<[SVector<f64, N>; 3]> {
    (0..12)
        .map(|s| {
            let s = f64::from(s);
            [
                SVector::from_fn(|i, _| (1.7 * s + 0.9 * i as f64).sin() * 1.5),
                SVector::from_fn(|i, _| (0.3 * s - 1.1 * i as f64).cos()),
                SVector::from_fn(|i, _| (2.3 * s + 0.4 * i as f64).sin() * 2.0),
            ]
        })
        .collect()
}

fn check_chain<const N: usize>() {
    let xml = chain_urdf(N);
    let robot =
        Robot::<N>::from_urdf_str(&xml, "cam").unwrap_or_else(|e| panic!("{N} joints: {e}"));
    assert_eq!(robot.dof(), N);
    assert_eq!(robot.joint_names().len(), N);
    check_identities(&robot, &chain_states::<N>());
    // The chain data round trip keeps the robot (to rounding: the export writes the
    // inertias in joint-frame axes).
    let back = Robot::<N>::from_chain_data(&robot.chain_data()).unwrap();
    let [q, qd, tau] = chain_states::<N>()[3];
    let (a, b) = (
        back.forward_dynamics(&q, &qd, &tau),
        robot.forward_dynamics(&q, &qd, &tau),
    );
    assert!(max_err(&a, &b) < 1e-12, "{a} {b}");
}

#[test]
fn any_serial_chain_of_one_to_seven_joints_loads() {
    check_chain::<1>();
    check_chain::<2>();
    check_chain::<3>();
    check_chain::<4>();
    check_chain::<5>();
    check_chain::<6>();
    check_chain::<7>();
}
