//! From an [`Analysis`] to simplified functions: the DAG of every generated
//! function, its inputs and its operation count.
//!
//! This is the one place that decides what each generated function computes;
//! [`crate::codegen`] only renders it, and [`Function::eval`] interprets it
//! (for `vs eval` on a user's feature file and for the generator's tests).
use crate::expr::{Dag, NodeId, Ops};
use crate::poly::{Poly, Var};
use crate::symbols::Sym;
use crate::Analysis;

/// An input array of a generated function.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Hash)]
pub enum Input {
    /// `r: &[[f64; 3]; 3]`, camera rotation in the base frame.
    R,
    /// `t: &[f64; 3]`, camera origin in the base frame (m).
    T,
    /// `c: &[f64; 3]`, `c = Rᵀ t` (m).
    C,
    /// `k: &[[f64; 3]; 3]`, intrinsics (pixels).
    K,
    /// `lambda: &[f64; LAMBDA_DIM]`, geometry (base frame).
    Lambda,
    /// `s: &[f64; MEAS_DIM]`, measured signals.
    S,
    /// `y: &[f64; M]`, feature value.
    Y,
    /// `dy: &[f64; M]`, image error `y − y_d`.
    Dy,
    /// `b: &[f64; M]`, diagonal of B.
    B,
    /// `theta: &[f64; THETA_DIM]`, parameter estimate.
    Theta,
}

/// One generated function.
#[derive(Clone, Debug)]
pub struct Function {
    /// Its name in the generated module.
    pub name: &'static str,
    /// Its inputs, in signature order.
    pub inputs: Vec<Input>,
    /// The expressions of all outputs, shared.
    pub dag: Dag,
    /// One root per scalar output, in output order (row-major for matrices).
    pub roots: Vec<NodeId>,
    /// The unsimplified polynomials (None for `observe`, which is built numerically).
    pub polys: Option<Vec<Poly>>,
    /// Operation count of the simplified code.
    pub ops: Ops,
}

impl Function {
    /// Evaluate with `val` giving each generator variable's value.
    pub fn eval(&self, val: &dyn Fn(Var) -> f64) -> Vec<f64> {
        self.dag.eval(&self.roots, val)
    }
}

/// A feature ready for code generation.
#[derive(Clone, Debug)]
pub struct Compiled {
    /// The analysis it came from.
    pub analysis: Analysis,
    /// Generated functions, in emission order.
    pub functions: Vec<Function>,
}

impl Compiled {
    /// The function called `name`.
    pub fn function(&self, name: &str) -> Option<&Function> {
        self.functions.iter().find(|f| f.name == name)
    }
}

fn poly_function(name: &'static str, inputs: Vec<Input>, polys: Vec<Poly>) -> Function {
    let (dag, roots) = crate::simplify::simplify(&polys);
    let ops = dag.ops(&roots);
    Function {
        name,
        inputs,
        dag,
        roots,
        polys: Some(polys),
        ops,
    }
}

/// Simplify every function of a feature.
pub fn compile(analysis: Analysis) -> Compiled {
    use Input::*;
    let m = &analysis.model;
    let d = &analysis.derived;
    let mut functions = Vec::new();
    let mut obs_roots: Vec<NodeId> = Vec::new();
    obs_roots.extend(&m.observe_y);
    obs_roots.extend(&m.observe_s);
    obs_roots.extend(&m.observe_z);
    obs_roots.extend(m.observe_points.iter().flatten());
    functions.push(Function {
        name: "observe",
        inputs: vec![R, T, K, Lambda],
        ops: m.observe.ops(&obs_roots),
        dag: m.observe.clone(),
        roots: obs_roots,
        polys: None,
    });
    functions.push(poly_function("theta_of", vec![Lambda], d.theta_of.clone()));
    functions.push(poly_function(
        "z_hat",
        vec![R, C, K, S, Theta],
        d.z_hat.clone(),
    ));
    functions.push(poly_function(
        "a_c",
        vec![R, C, K, S, Y, Theta],
        d.a_c.concat(),
    ));
    functions.push(poly_function(
        "dz_dxi",
        vec![R, C, K, S, Theta],
        d.dz.concat(),
    ));
    functions.push(poly_function(
        "y_c",
        vec![R, C, K, S, Y, Dy, B],
        d.y_c.concat(),
    ));
    let mut wz = d.w.concat();
    wz.extend(d.zeta.iter().cloned());
    functions.push(poly_function("w_zeta", vec![R, C, K, S, Y], wz));
    // sanity: the layout assigns every variable of every function to one of its inputs
    for f in &functions {
        for &v in f.dag.nodes().iter().filter_map(|n| match n {
            crate::expr::Node::Input(v) => Some(v),
            _ => None,
        }) {
            debug_assert!(
                input_of(m.syms.sym(v)).is_some_and(|i| f.inputs.contains(&i)),
                "{}: variable {:?} is not an input",
                f.name,
                m.syms.sym(v)
            );
        }
    }
    Compiled {
        analysis,
        functions,
    }
}

/// Which input array a symbol lives in (`Kinv` is derived from `K`).
pub fn input_of(s: Sym) -> Option<Input> {
    Some(match s {
        Sym::Lambda(_) => Input::Lambda,
        Sym::R(..) => Input::R,
        Sym::C(_) => Input::C,
        Sym::T(_) => Input::T,
        Sym::K(..) | Sym::Kinv(..) => Input::K,
        Sym::S(_) => Input::S,
        Sym::Y(_) => Input::Y,
        Sym::Dy(_) => Input::Dy,
        Sym::B(_) => Input::B,
        Sym::Theta(_) => Input::Theta,
        Sym::Xi(_) => return None,
    })
}
