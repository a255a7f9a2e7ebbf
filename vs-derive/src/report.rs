//! Human-readable summary of a feature's algebra (θ, ξ, η, ς, γ, A_c, Y_c,
//! W) in pretty symbolic form: what the snapshot tests pin down and what a
//! user reads to trust the math without re-deriving it.
use crate::compile::Compiled;
use crate::model::Model;
use crate::poly::{Poly, Var};
use crate::symbols::Sym;
use std::fmt::Write as _;

/// Polynomials with more terms than this are summarized by their size only.
pub const MAX_TERMS: usize = 24;

/// Readable name of a generator variable.
pub fn var_name(model: &Model, v: Var) -> String {
    let names = crate::derive::lambda_names(model);
    match model.syms.sym(v) {
        Sym::Lambda(i) => names[i].clone(),
        Sym::R(i, j) => format!("R{i}{j}"),
        Sym::C(i) => format!("c{i}"),
        Sym::T(i) => format!("t{i}"),
        Sym::K(i, j) => format!("K{i}{j}"),
        Sym::Kinv(i, j) => format!("Ki{i}{j}"),
        Sym::S(i) => {
            let m = model
                .measured
                .iter()
                .find(|m| i >= m.offset && i < m.offset + m.len);
            match m {
                Some(m) if m.scalar => m.name.clone(),
                Some(m) => format!("{}[{}]", m.name, i - m.offset),
                None => format!("s{i}"),
            }
        }
        Sym::Y(i) => format!("y{i}"),
        Sym::Dy(i) => format!("dy{i}"),
        Sym::B(i) => format!("b{i}"),
        Sym::Xi(i) => format!("xi{i}"),
        Sym::Theta(k) => format!("th{k}"),
    }
}

/// A polynomial as text, e.g. `K00*R00 - c0 + 1/2*y0*th3`.
pub fn poly_text(model: &Model, p: &Poly) -> String {
    if p.is_zero() {
        return "0".into();
    }
    let mut out = String::new();
    for (n, (m, c)) in p.terms().enumerate() {
        let neg = c.num() < 0;
        let a = c.abs();
        if n == 0 {
            if neg {
                out.push('-');
            }
        } else {
            out.push_str(if neg { " - " } else { " + " });
        }
        let factors: Vec<String> =
            m.0.iter()
                .map(|&(v, e)| {
                    let s = var_name(model, v);
                    if e == 1 {
                        s
                    } else {
                        format!("{s}^{e}")
                    }
                })
                .collect();
        if factors.is_empty() {
            let _ = write!(out, "{a}");
        } else if a.is_one() {
            out.push_str(&factors.join("*"));
        } else {
            let _ = write!(out, "{a}*{}", factors.join("*"));
        }
    }
    out
}

fn short(model: &Model, p: &Poly) -> String {
    if p.len() > MAX_TERMS {
        format!("<{} terms>", p.len())
    } else {
        poly_text(model, p)
    }
}

/// `C[x1.y*x2.x] = C[x1.x*x2.y]`: a dependent raw monomial's coefficient column
/// as a combination of the base columns.
pub fn relation_text(
    model: &crate::model::Model,
    raw: &[crate::poly::Mono],
    rel: &crate::identify::Relation,
) -> String {
    let name = |k: usize| crate::derive::monomial_name(model, &raw[k]);
    let rhs = crate::derive::combination_text(
        rel.combination
            .iter()
            .map(|&(b, c)| (format!("C[{}]", name(b)), c)),
    );
    let note = if rel.on_rotations {
        "   (on rotations, verified numerically)"
    } else {
        ""
    };
    format!("C[{}] = {rhs}{note}", name(rel.dependent))
}

/// The summary text of a compiled feature.
pub fn summary(c: &Compiled) -> String {
    let model = &c.analysis.model;
    let d = &c.analysis.derived;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "feature {} (m = {}, dim θ = {}, dim λ = {})",
        model.name,
        model.rows.len(),
        d.theta.len(),
        model.syms.nl
    );
    let _ = writeln!(s, "variables: R = camera rotation (base frame), c = Rᵀt, K = intrinsics, Ki = K⁻¹, th = θ, y/dy/b = y, Δy, diag B");
    let _ = writeln!(s, "\nθ:");
    for (k, name) in crate::derive::theta_names(model, d).iter().enumerate() {
        let _ = writeln!(s, "  th{k} = {name}");
    }
    if let Some(r) = &d.reduction {
        let _ = writeln!(
            s,
            "\nreduced: {} base parameters of {} raw monomials; dependent monomials (coefficient columns):",
            r.structural.rank,
            r.raw_theta.len()
        );
        for rel in r.structural.relations() {
            let _ = writeln!(s, "  {}", relation_text(model, &r.raw_theta, &rel));
        }
    }
    for (i, row) in model.rows.iter().enumerate() {
        let _ = writeln!(s, "\nrow {i} ({}): p = ξ θ + ς, z = η θ + γ", row.name);
        let _ = writeln!(s, "  ς = {}", short(model, &d.varsigma[i]));
        let _ = writeln!(s, "  γ = {}", short(model, &d.gamma[i]));
        for k in 0..d.theta.len() {
            if !d.xi[i][k].is_zero() {
                let _ = writeln!(s, "  ξ[th{k}] = {}", short(model, &d.xi[i][k]));
            }
        }
        for k in 0..d.theta.len() {
            if !d.eta[i][k].is_zero() {
                let _ = writeln!(s, "  η[th{k}] = {}", short(model, &d.eta[i][k]));
            }
        }
        for j in 0..6 {
            let _ = writeln!(s, "  A_c[{i}][{j}] = {}", short(model, &d.a_c[i][j]));
        }
        for k in 0..d.theta.len() {
            let _ = writeln!(s, "  W[{i}][th{k}] = {}", short(model, &d.w[i][k]));
        }
        let _ = writeln!(s, "  ζ[{i}] = {}", short(model, &d.zeta[i]));
    }
    let _ = writeln!(s, "\nY_c (6 × dim θ):");
    for j in 0..6 {
        for k in 0..d.theta.len() {
            let _ = writeln!(s, "  Y_c[{j}][th{k}] = {}", short(model, &d.y_c[j][k]));
        }
    }
    let _ = writeln!(
        s,
        "\noperation counts of the generated functions (add, mul, div, sqrt):"
    );
    for f in &c.functions {
        let naive = f
            .polys
            .as_ref()
            .map(|p| crate::simplify::naive_ops(p).total());
        let _ = writeln!(
            s,
            "  {:<9} {:>6} {:>6} {:>4} {:>4}{}",
            f.name(),
            f.ops.add,
            f.ops.mul,
            f.ops.div,
            f.ops.sqrt,
            naive
                .map(|n| format!("   (expanded: {n})"))
                .unwrap_or_default()
        );
    }
    s
}
