//! Robot-specific rigid-body dynamics generated as straight-line Rust, the way
//! Pinocchio + CasADi code generation does it.
//!
//! The input is a plain-data serial chain, [`ChainSpec`] (what
//! `vs_runtime::robot::Robot::chain_data` exports after its URDF extraction; this
//! crate does not read URDF). A tracing scalar ([`trace`]) records the operations of
//! textbook algorithms ([`algorithms`]: body-frame RNEA, CRBA, an unrolled `L D Lᵀ`
//! solve, the camera pose and LOCAL Jacobian, the kinetic energy) run on the chain,
//! folding constants (joint axes along coordinate axes, zero offsets and diagonal
//! inertias make most terms vanish) and sharing common subexpressions; the emitter
//! ([`emit`]) writes one allocation-free function per quantity with fixed-size
//! arrays, one `sin_cos` per revolute joint (the module's own `sin_cos`, about
//! twice as fast as `f64::sin_cos`, within about 1 ulp of it), constants printed so that they
//! round-trip exactly, formatted by `prettyplease`. The output depends only on the
//! spec: two generations are byte-identical.
//!
//! Conventions are those of `vs_runtime::robot` (DESIGN §1): base frame = URDF root
//! link, joint order from the base, `q` in rad / m, twists and Jacobian rows `[v; ω]`,
//! `τ = H(q) q̈ + C(q, q̇) q̇ + g(q)` with `g` the torque that holds the robot still.
//! **Gravity is a constant of the generated code** ([`ChainSpec::gravity`], the
//! robot's gravity at generation); a robot with another gravity needs another
//! generation (the runtime refuses to attach a model whose gravity differs).
//!
//! Rotation entries and axis components within `1e-15` of 0 or ±1 are taken as exact
//! ([`algorithms`]), so the `6e-17` of `cos(π/2)` in a URDF `rpy` folds away; the
//! generated functions agree with the generic algorithm to rounding (tested to
//! 1e-12 relative), and the runtime checks that numerically when a model is attached.
//!
//! Generated module (`vs robot-gen URDF --camera FRAME --name NAME`): constants
//! `NAME`, `ROBOT`, `BASE_FRAME`, `CAMERA_FRAME`, `DOF`, `JOINT_NAMES`, `GRAVITY`,
//! `OPS` (per function: additions, multiplications, divisions, `sin_cos`), the
//! functions of [`FUNCTIONS`], and, with a runtime crate path, `MODEL`, a
//! `vs_runtime::robot::GeneratedModel` to attach to a `Robot`.

pub mod algorithms;
pub mod emit;
pub mod trace;

use std::fmt;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use crate::expr::Ops;
use algorithms::{ldlt, Inputs, Kin};
use emit::{lit, Args, Part, Traced};
use trace::X;

/// A rigid transform `x_parent = rotation · x_child + translation` (row-major
/// rotation matrix; translation in m).
#[derive(Clone, Debug, PartialEq)]
pub struct Transform {
    /// Rotation matrix, rows.
    pub rotation: [[f64; 3]; 3],
    /// Translation (m).
    pub translation: [f64; 3],
}

/// Kind of a moving joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute`, `continuous`); `q` in rad.
    Revolute,
    /// Translation along the axis (URDF `prismatic`); `q` in m.
    Prismatic,
}

/// One moving joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    /// Joint name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Joint frame at `q = 0` in the previous body's frame (the base frame for the
    /// first joint); fixed joints in between merged in.
    pub placement: Transform,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
}

/// The rigid body moved by one joint (everything fixed to its child link, merged).
#[derive(Clone, Debug, PartialEq)]
pub struct BodySpec {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the joint frame (m).
    pub com: [f64; 3],
    /// Rotational inertia about the centre of mass, joint-frame axes (kg·m²), rows.
    pub inertia: [[f64; 3]; 3],
}

/// A fixed-base serial chain from the base frame to a camera frame: the input of
/// [`generate`].
#[derive(Clone, Debug, PartialEq)]
pub struct ChainSpec {
    /// The URDF `<robot name>` (the runtime matches models by it).
    pub robot: String,
    /// Base frame (URDF root link) name.
    pub base_frame: String,
    /// Camera link name.
    pub camera_frame: String,
    /// Moving joints from the base.
    pub joints: Vec<JointSpec>,
    /// Body `i` moved by joint `i` (same length as `joints`).
    pub bodies: Vec<BodySpec>,
    /// The camera link frame in the last body's frame.
    pub tip: Transform,
    /// Gravity acceleration in the base frame (m/s²), a constant of the generated code.
    pub gravity: [f64; 3],
}

/// Why a [`ChainSpec`] cannot be generated.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpecError {
    /// What is wrong and what to do.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for SpecError {}

/// Operation counts of one generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FunctionOps {
    /// Function name.
    pub name: &'static str,
    /// Additions, multiplications, divisions (as `vs inspect` counts them).
    pub ops: Ops,
    /// `sin_cos` calls.
    pub sin_cos: usize,
}

/// A generated module.
#[derive(Clone, Debug)]
pub struct Generated {
    /// Formatted Rust source.
    pub code: String,
    /// Per-function operation counts, in [`FUNCTIONS`] order.
    pub ops: Vec<FunctionOps>,
}

/// The generated functions, in module order.
pub const FUNCTIONS: [&str; 8] = [
    "forward_dynamics",
    "mass_matrix",
    "nonlinear_effects",
    "gravity_torque",
    "camera_pose",
    "camera_pose_jacobian",
    "kinematics_and_gravity",
    "kinetic_energy",
];

fn check(spec: &ChainSpec) -> Result<(), SpecError> {
    let err = |m: String| Err(SpecError { message: m });
    let n = spec.joints.len();
    if n == 0 {
        return err("the chain has no moving joint; nothing to generate".into());
    }
    if spec.bodies.len() != n {
        return err(format!(
            "{} joints but {} bodies; give one body per joint",
            n,
            spec.bodies.len()
        ));
    }
    let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
    let rot_ok = |r: &[[f64; 3]; 3]| {
        (0..3).all(|i| {
            (0..3).all(|j| {
                let d: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                (d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-9
            })
        })
    };
    let tf_ok = |t: &Transform| {
        finite(t.rotation.as_flattened()) && finite(&t.translation) && rot_ok(&t.rotation)
    };
    for j in &spec.joints {
        let norm = j.axis.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !finite(&j.axis) || (norm - 1.0).abs() > 1e-9 {
            return err(format!(
                "joint '{}': the axis {:?} is not a unit vector",
                j.name, j.axis
            ));
        }
        if !tf_ok(&j.placement) {
            return err(format!(
                "joint '{}': the placement is not a finite rigid transform",
                j.name
            ));
        }
    }
    for (i, b) in spec.bodies.iter().enumerate() {
        if !(finite(&[b.mass]) && finite(&b.com) && finite(b.inertia.as_flattened()))
            || b.mass < 0.0
        {
            return err(format!(
                "body {i} (moved by joint '{}'): mass, centre of mass and inertia must be finite, \
                 the mass ≥ 0",
                spec.joints[i].name
            ));
        }
    }
    if !tf_ok(&spec.tip) || !finite(&spec.gravity) {
        return err("the camera transform and the gravity must be finite".into());
    }
    Ok(())
}

/// `h + diag(armature)`: the joint-space inertia with each joint's reflected rotor
/// inertia (a constant, so `C` and `g` do not change).
fn with_armature(mut h: Vec<Vec<X>>, armature: &[X]) -> Vec<Vec<X>> {
    for (j, row) in h.iter_mut().enumerate() {
        row[j] = row[j] + armature[j];
    }
    h
}

/// Traces every function of [`FUNCTIONS`] on `spec`.
fn trace_all(spec: &ChainSpec) -> Vec<Traced> {
    let n = spec.joints.len();
    let qonly = Args {
        qd: false,
        tau: false,
        armature: false,
    };
    let mut out = Vec::new();
    let mut add = |name, doc: &str, args, parts, f: &dyn Fn(&Inputs, &Kin) -> Vec<X>| {
        let (tape, roots) = trace::record(|| {
            let inp = Inputs::new(n);
            let kin = Kin::new(spec, &inp.q);
            f(&inp, &kin)
        });
        out.push(Traced {
            name,
            doc: doc.to_string(),
            args,
            parts,
            tape,
            roots,
        });
    };
    add(
        "forward_dynamics",
        "Forward dynamics `q̈ = (H(q) + diag(armature))⁻¹ (τ − C(q, q̇) q̇ − g(q))` (rad/s² or\n\
         m/s²): CRBA, RNEA and an unrolled `L D Lᵀ` solve (no pivoting; `H` of a physical\n\
         chain is positive definite). `armature` (kg·m² or kg, ≥ 0) is each joint's reflected\n\
         rotor inertia; zeros give the bare URDF model.",
        Args {
            qd: true,
            tau: true,
            armature: true,
        },
        vec![Part::Vector(n)],
        &|i, k| {
            // Recorded (and emitted) in this order: the factorization's chain of
            // dependent divisions comes before the independent RNEA work, which the
            // processor then overlaps with it.
            let h = with_armature(k.crba(), &i.armature);
            let nle = k.rnea(Some(&i.qd), None);
            let fact = ldlt(&h);
            let rhs: Vec<X> = (0..n).map(|j| i.tau[j] - nle[j]).collect();
            fact.solve(&rhs)
        },
    );
    add(
        "mass_matrix",
        "Joint-space mass matrix `H(q) + diag(armature)` (kg·m², kg), rows (CRBA).",
        Args {
            qd: false,
            tau: false,
            armature: true,
        },
        vec![Part::Matrix(n, n)],
        &|i, k| with_armature(k.crba(), &i.armature).concat(),
    );
    add(
        "nonlinear_effects",
        "Nonlinear effects `C(q, q̇) q̇ + g(q)` (N·m or N), RNEA with `q̈ = 0`.",
        Args {
            qd: true,
            tau: false,
            armature: false,
        },
        vec![Part::Vector(n)],
        &|i, k| k.rnea(Some(&i.qd), None),
    );
    add(
        "gravity_torque",
        "Gravity torque `g(q)` (N·m or N): the torque that holds the robot still.",
        qonly,
        vec![Part::Vector(n)],
        &|_, k| k.rnea(None, None),
    );
    let pose_parts = [Part::Matrix(3, 3), Part::Vector(3)];
    let pose_roots = |r: &algorithms::M3, t: &algorithms::V3| {
        let mut v: Vec<X> = r.concat();
        v.extend_from_slice(t);
        v
    };
    let jac_roots = |cols: &[[X; 6]]| -> Vec<X> {
        (0..6)
            .flat_map(|row| cols.iter().map(move |c| c[row]))
            .collect()
    };
    add(
        "camera_pose",
        "Camera link pose in the base frame `(R, t)`: `x_base = R x_camera + t` (t in m).",
        qonly,
        pose_parts.to_vec(),
        &|_, k| {
            let (r, t, _) = k.camera();
            pose_roots(&r, &t)
        },
    );
    add(
        "camera_pose_jacobian",
        "Camera link pose `(R, t)` and its LOCAL body Jacobian `J` (rows `[vx, vy, vz, ωx,\n\
         ωy, ωz]` in camera axes, one column per joint: `J q̇` is the camera twist).",
        qonly,
        vec![Part::Matrix(3, 3), Part::Vector(3), Part::Matrix(6, n)],
        &|_, k| {
            let (r, t, cols) = k.camera();
            let mut v = pose_roots(&r, &t);
            v.extend(jac_roots(&cols));
            v
        },
    );
    add(
        "kinematics_and_gravity",
        "`camera_pose_jacobian` and `gravity_torque` from one pass: `(R, t, J, g)`.",
        qonly,
        vec![
            Part::Matrix(3, 3),
            Part::Vector(3),
            Part::Matrix(6, n),
            Part::Vector(n),
        ],
        &|_, k| {
            let (r, t, cols) = k.camera();
            let mut v = pose_roots(&r, &t);
            v.extend(jac_roots(&cols));
            v.extend(k.rnea(None, None));
            v
        },
    );
    add(
        "kinetic_energy",
        "Kinetic energy `½ q̇ᵀ (H(q) + diag(armature)) q̇` (J): the bodies' energies and the\n\
         rotors'.",
        Args {
            qd: true,
            tau: false,
            armature: true,
        },
        vec![Part::Scalar],
        &|i, k| {
            let rotors = (0..n).fold(X::zero(), |e, j| e + i.armature[j] * i.qd[j] * i.qd[j]);
            vec![k.kinetic_energy(&i.qd) + X::c(0.5) * rotors]
        },
    );
    out
}

/// Generates the module of `spec` named `name` (used in the docs and the `NAME`
/// constant); with `runtime = Some("::vs_runtime")` it also emits `MODEL`, a
/// `GeneratedModel` of that runtime crate. `command` is recorded in the header (how
/// to regenerate the file).
///
/// # Errors
/// An inconsistent spec (lengths, non-unit axes, non-finite numbers, negative mass)
/// or a bad runtime path.
pub fn generate(
    spec: &ChainSpec,
    name: &str,
    runtime: Option<&str>,
    command: &str,
) -> Result<Generated, SpecError> {
    check(spec)?;
    let n = spec.joints.len();
    let traced = trace_all(spec);
    let mut fns = Vec::new();
    let mut ops = Vec::new();
    for t in &traced {
        let (ts, o, sc) = emit::function(t, n);
        fns.push(ts);
        ops.push(FunctionOps {
            name: t.name,
            ops: o,
            sin_cos: sc,
        });
    }
    let header = format!(
        "Robot-specific dynamics of `{}` (URDF robot `{}`, base `{}`, camera frame `{}`,\n\
         {n} joints), generated by `vs_derive::robot`. Do not edit: regenerate with\n\
         `{command}`.\n\n\
         Gravity is a constant of this code: {:?} m/s² in the base frame.\n\
         Arguments: `q` (rad / m), `qd` (rad/s / m/s), `tau` (N·m / N), `armature`\n\
         (reflected rotor inertia, kg·m² / kg), joint order `JOINT_NAMES`; frames and\n\
         units as `vs_runtime::robot`; `H` everywhere includes `diag(armature)`.",
        name, spec.robot, spec.base_frame, spec.camera_frame, spec.gravity
    );
    let head = emit::doc_attrs(&header, true);
    let nn = proc_macro2::Literal::usize_unsuffixed(n);
    let names: Vec<&str> = spec.joints.iter().map(|j| j.name.as_str()).collect();
    let g = spec.gravity.map(lit);
    let op_rows: Vec<TokenStream> = ops
        .iter()
        .map(|o| {
            let u = proc_macro2::Literal::usize_unsuffixed;
            let nm = o.name;
            let (a, m, d, s) = (u(o.ops.add), u(o.ops.mul), u(o.ops.div), u(o.sin_cos));
            quote! { (#nm, #a, #m, #d, #s) }
        })
        .collect();
    let k = proc_macro2::Literal::usize_unsuffixed(ops.len());
    let (module_name, robot, base, camera) = (
        name,
        spec.robot.as_str(),
        spec.base_frame.as_str(),
        spec.camera_frame.as_str(),
    );
    let model = match runtime {
        None => quote! {},
        Some(rt) => {
            let rt: syn::Path = syn::parse_str(rt).map_err(|e| SpecError {
                message: format!("bad runtime crate path `{rt}`: {e}"),
            })?;
            let fields: Vec<TokenStream> = FUNCTIONS
                .iter()
                .map(|f| {
                    let f = format_ident!("{}", f);
                    quote! { #f }
                })
                .collect();
            quote! {
                /// This module as a model to attach to a `Robot` of the same URDF
                /// (`Robot::attach_generated`, which checks it numerically).
                pub const MODEL: #rt::robot::GeneratedModel<#nn> = #rt::robot::GeneratedModel {
                    name: NAME,
                    robot: ROBOT,
                    base_frame: BASE_FRAME,
                    camera_frame: CAMERA_FRAME,
                    joint_names: JOINT_NAMES,
                    gravity: GRAVITY,
                    #(#fields),*
                };
            }
        }
    };
    let sin_cos = emit::sin_cos_helper();
    let file = quote! {
        #(#head)*
        #![allow(clippy::all, clippy::pedantic, unused_parens, unused_variables)]

        /// Module name.
        pub const NAME: &str = #module_name;
        /// URDF `<robot name>`.
        pub const ROBOT: &str = #robot;
        /// Base frame (URDF root link).
        pub const BASE_FRAME: &str = #base;
        /// Camera link.
        pub const CAMERA_FRAME: &str = #camera;
        /// Number of joints.
        pub const DOF: usize = #nn;
        /// Joint names, from the base (index order of every argument and result).
        pub const JOINT_NAMES: [&str; #nn] = [#(#names),*];
        /// Gravity in the base frame (m/s²) built into this code.
        pub const GRAVITY: [f64; 3] = [#(#g),*];
        /// Operation counts per function: (name, additions, multiplications, divisions, `sin_cos`).
        pub const OPS: [(&str, usize, usize, usize, usize); #k] = [#(#op_rows),*];

        #(#fns)*

        #sin_cos

        #model
    };
    let code = match syn::parse2::<syn::File>(file) {
        Ok(f) => prettyplease::unparse(&f),
        Err(e) => {
            return Err(SpecError {
                message: format!("internal: the generated module does not parse: {e}"),
            })
        }
    };
    Ok(Generated { code, ops })
}

/// Evaluates every function of [`FUNCTIONS`] numerically from its trace (the
/// operations the generated code performs, before the emitter's reassociation of long
/// sums), at `(q, qd, tau, armature)` (rad / m, rad/s / m/s, N·m / N, kg·m² / kg): one
/// flat vector per
/// function, in [`FUNCTIONS`] order, entries as the generated function returns them
/// (matrices by rows, tuples concatenated). For checking a spec against another
/// implementation without compiling the generated module (`vs robot-gen --check`).
///
/// # Errors
/// As [`generate`], and arguments whose length is not the number of joints.
pub fn evaluate(
    spec: &ChainSpec,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    armature: &[f64],
) -> Result<Vec<(&'static str, Vec<f64>)>, SpecError> {
    check(spec)?;
    let n = spec.joints.len();
    if q.len() != n || qd.len() != n || tau.len() != n || armature.len() != n {
        return Err(SpecError {
            message: format!("evaluate: q, qd, tau and armature need {n} values each"),
        });
    }
    Ok(trace_all(spec)
        .into_iter()
        .map(|t| {
            let v = t.tape.eval(&t.roots, &|l| match l {
                trace::Leaf::Q(i) => q[i],
                trace::Leaf::Qd(i) => qd[i],
                trace::Leaf::Tau(i) => tau[i],
                trace::Leaf::Sin(i) => q[i].sin(),
                trace::Leaf::Cos(i) => q[i].cos(),
                trace::Leaf::Armature(i) => armature[i],
            });
            (t.name, v)
        })
        .collect())
}

#[cfg(test)]
mod tests;
