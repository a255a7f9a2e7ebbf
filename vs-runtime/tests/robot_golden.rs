//! Golden tests of `vs_runtime::robot` against Pinocchio 4.1 reference data
//! (`reference/*_dynamics.json`, see `reference/README.md`), consistency checks
//! (Ḣ − 2C skew, forward ∘ inverse dynamics, Jacobian vs pose differences),
//! allocation-freedom of the hot functions, and every construction error.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;
use vs_runtime::robot::{Robot, RobotError};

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

fn check_golden<const N: usize>(urdf: &str, json: &str) {
    let data = load_json(json);
    let robot = Robot::<N>::from_urdf_file(urdf, "camera").expect("reference URDF loads");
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

#[test]
fn golden_arm3() {
    check_golden::<3>(ARM3_URDF, ARM3_JSON);
}

#[test]
fn golden_ur5() {
    check_golden::<6>(UR5_URDF, UR5_JSON);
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
    for (n, [q, qd, qdd]) in samples::<N>(json).into_iter().enumerate() {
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
        // C q̇ + g = nle.
        let nle = robot.nonlinear_effects(&q, &qd);
        assert!((c * qd + robot.gravity_torque(&q) - nle).amax() < 1e-11);
        // τ = H q̈ + nle.
        let h = robot.mass_matrix(&q);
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
