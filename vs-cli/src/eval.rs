//! `vs eval`: one JSON case on stdin, one JSON object on stdout.
//!
//! Input: `{"feature", "R" (3 rows), "t", "K" (3 rows), "params": {name: numbers},
//! "params_hat": {name: numbers}, "y_d", "twist" (6, linear first), "B" (m, the diagonal)}`.
//! The measured signals are computed from the true geometry. Besides the fields the
//! issue asks for, the output has `A_c_xi` (m, `A_c · twist` = `Z ẏ` along the twist).
use crate::features::{self, Values};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::io::Read;
use vs_derive::compile::FunctionKind;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    feature: String,
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    t: [f64; 3],
    #[serde(rename = "K")]
    k: [[f64; 3]; 3],
    params: BTreeMap<String, Vec<f64>>,
    params_hat: BTreeMap<String, Vec<f64>>,
    y_d: Vec<f64>,
    twist: [f64; 6],
    #[serde(rename = "B")]
    b: Vec<f64>,
}

fn lambda_of(
    c: &vs_derive::compile::Compiled,
    given: &BTreeMap<String, Vec<f64>>,
    field: &str,
) -> Result<Vec<f64>, String> {
    let model = &c.analysis.model;
    let mut lambda = vec![0.0; model.syms.nl];
    for name in given.keys() {
        if !model.params.iter().any(|p| &p.name == name) {
            let names: Vec<&str> = model.params.iter().map(|p| p.name.as_str()).collect();
            return Err(format!(
                "error: `{field}.{name}`: feature `{}` has no parameter `{name}`\n  = help: its parameters are: {}",
                model.name,
                names.join(", ")
            ));
        }
    }
    for p in &model.params {
        let v = given.get(&p.name).ok_or_else(|| {
            format!(
                "error: `{field}` lacks parameter `{}` ({}, {} numbers)\n  = help: add \"{}\": [...] to `{field}`",
                p.name,
                p.kind.name(),
                p.kind.len(),
                p.name
            )
        })?;
        if v.len() != p.kind.len() {
            return Err(format!(
                "error: `{field}.{}` has {} numbers, but a {} needs {}",
                p.name,
                v.len(),
                p.kind.name(),
                p.kind.len()
            ));
        }
        let kind = vs_runtime::feature::ParamKind::from_name(p.kind.name());
        if let Some(kind) = kind {
            vs_sim::scenario::check_param(kind, v).map_err(|e| {
                format!(
                    "error: `{field}.{}`: {e}\n  = help: give a valid {} ({} numbers)",
                    p.name,
                    p.kind.name(),
                    p.kind.len()
                )
            })?;
        }
        lambda[p.offset..p.offset + v.len()].copy_from_slice(v);
    }
    Ok(lambda)
}

fn check_len(field: &str, v: &[f64], m: usize) -> Result<(), String> {
    if v.len() == m {
        Ok(())
    } else {
        Err(format!(
            "error: `{field}` has {} numbers, but the feature has m = {m} rows",
            v.len()
        ))
    }
}

/// Evaluate one case (the whole command, minus I/O).
pub fn eval_json(input: &str) -> Result<serde_json::Value, String> {
    let case: Case = serde_json::from_str(input).map_err(|e| format!("error: bad eval case: {e}\n  = help: expected {{\"feature\", \"R\", \"t\", \"K\", \"params\", \"params_hat\", \"y_d\", \"twist\", \"B\"}}"))?;
    let all = [
        case.r.as_flattened(),
        &case.t,
        case.k.as_flattened(),
        &case.twist,
        &case.y_d,
        &case.b,
    ]
    .concat();
    if all.iter().any(|x| !x.is_finite()) {
        return Err("error: the case holds a non-finite number".into());
    }
    let c = features::load(&case.feature)?;
    let m = c.analysis.model.rows.len();
    let p = c.analysis.derived.theta.len();
    check_len("y_d", &case.y_d, m)?;
    check_len("B", &case.b, m)?;
    if case.k[1][0] != 0.0
        || case.k[2] != [0.0, 0.0, 1.0]
        || case.k[0][0] == 0.0
        || case.k[1][1] == 0.0
    {
        return Err(
            "error: `K` must be upper triangular with K[2] = [0, 0, 1] and nonzero focal lengths"
                .into(),
        );
    }
    let lambda = lambda_of(&c, &case.params, "params")?;
    let lambda_hat = lambda_of(&c, &case.params_hat, "params_hat")?;
    let mut v = Values {
        lambda,
        r: case.r,
        t: case.t,
        k: case.k,
        b: case.b.clone(),
        ..Values::default()
    };
    let obs = v.eval(&c, FunctionKind::Observe);
    let ns = c.analysis.model.syms.ns;
    let y = obs[..m].to_vec();
    v.s = obs[m..m + ns].to_vec();
    let z = obs[m + ns..2 * m + ns].to_vec();
    v.y = y.clone();
    v.dy = y.iter().zip(&case.y_d).map(|(a, b)| a - b).collect();
    v.theta = v.eval(&c, FunctionKind::ThetaOf);
    let theta = v.theta.clone();
    let a_c = v.eval(&c, FunctionKind::AC);
    let mut vh = v.clone();
    vh.lambda = lambda_hat;
    vh.theta = vh.eval(&c, FunctionKind::ThetaOf);
    let theta_hat = vh.theta.clone();
    let z_hat = vh.eval(&c, FunctionKind::ZHat);
    let a_c_hat = vh.eval(&c, FunctionKind::AC);
    let dz_hat = vh.eval(&c, FunctionKind::DzDxi);
    let y_c = v.eval(&c, FunctionKind::YC);
    let wz = v.eval(&c, FunctionKind::WZeta);
    let rows6 = |x: &[f64]| x.chunks(6).map(<[f64]>::to_vec).collect::<Vec<_>>();
    let dtheta: Vec<f64> = theta_hat.iter().zip(&theta).map(|(a, b)| a - b).collect();
    let yc_dtheta: Vec<f64> = (0..6)
        .map(|j| (0..p).map(|k| y_c[j * p + k] * dtheta[k]).sum())
        .collect();
    let e: Vec<f64> = (0..m)
        .map(|i| (0..p).map(|k| wz[i * p + k] * theta_hat[k]).sum::<f64>() + wz[m * p + i])
        .collect();
    let a_c_xi: Vec<f64> = (0..m)
        .map(|i| (0..6).map(|j| a_c[i * 6 + j] * case.twist[j]).sum())
        .collect();
    Ok(serde_json::json!({
        "feature": c.analysis.model.name,
        "theta_dim": c.analysis.derived.raw_dim(),
        "generated_dim": p,
        "y": y,
        "z": z,
        "z_hat": z_hat,
        "A_c": rows6(&a_c),
        "A_c_hat": rows6(&a_c_hat),
        "dz_hat": rows6(&dz_hat),
        "Yc_dtheta": yc_dtheta,
        "e": e,
        "A_c_xi": a_c_xi,
    }))
}

/// Read stdin, evaluate, print.
pub fn run() -> Result<(), String> {
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .map_err(|e| format!("error: cannot read stdin: {e}"))?;
    let out = eval_json(&input)?;
    println!(
        "{}",
        serde_json::to_string(&out).map_err(|e| e.to_string())?
    );
    Ok(())
}
