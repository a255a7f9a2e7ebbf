//! Finding a feature by built-in name or file path, and evaluating its
//! generated functions through the generator's own interpreter (so that a
//! user's feature file works without compiling anything).
use vs_derive::compile::{Compiled, FunctionKind};
use vs_derive::symbols::Sym;

/// The names of the built-in features (the registry of `vs_generated`), in its order.
pub fn builtin_names() -> Vec<&'static str> {
    vs_generated::FEATURES.iter().map(|f| f.name).collect()
}

/// Load and compile a built-in (by name) or a feature file (by path), in the
/// default (reduced) parameterization.
pub fn load(name_or_path: &str) -> Result<Compiled, String> {
    load_with(name_or_path, vs_derive::Parameterization::default())
}

/// [`load`] in the given parameterization.
pub fn load_with(
    name_or_path: &str,
    param: vs_derive::Parameterization,
) -> Result<Compiled, String> {
    if let Some(info) = vs_generated::feature_info(name_or_path) {
        let file = std::path::PathBuf::from(info.file);
        return vs_derive::compile_str_with(info.source, Some(&file), param)
            .map_err(|e| e.to_string());
    }
    let path = std::path::Path::new(name_or_path);
    if !path.exists() {
        return Err(format!(
            "error: `{name_or_path}` is neither a built-in feature nor an existing file\n  = help: built-ins: {}; or pass the path of a .vs feature file",
            builtin_names().join(", ")
        ));
    }
    let src = std::fs::read_to_string(path)
        .map_err(|e| format!("error: cannot read {}: {e}", path.display()))?;
    vs_derive::compile_str_with(&src, Some(path), param).map_err(|e| e.to_string())
}

/// `vs list [--json]`: prints the registry of built-in features (`vs_generated::FEATURES`).
///
/// # Errors
/// Never in practice (JSON serialization of plain data).
pub fn list(json: bool) -> Result<(), String> {
    if json {
        let rows: Vec<serde_json::Value> = vs_generated::FEATURES
            .iter()
            .map(|f| {
                serde_json::json!({
                    "name": f.name,
                    "file": f.file,
                    "m": f.m,
                    "theta_dim": f.theta_dim,
                    "raw_theta_dim": f.raw_theta_dim,
                    "lambda_dim": f.lambda_dim,
                    "meas_dim": f.meas_dim,
                    "has_raw_module": f.has_raw_module,
                })
            })
            .collect();
        let text = serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?;
        println!("{text}");
        return Ok(());
    }
    println!(
        "{:<14} {:<24} {:>3} {:>7} {:>11} {:>7} {:>9}",
        "name", "file", "m", "dim θ", "raw dim θ", "dim λ", "measured"
    );
    for f in vs_generated::FEATURES.iter() {
        println!(
            "{:<14} {:<24} {:>3} {:>7} {:>11} {:>7} {:>9}",
            f.name, f.file, f.m, f.theta_dim, f.raw_theta_dim, f.lambda_dim, f.meas_dim
        );
    }
    Ok(())
}

/// Numeric values of every generator variable for one evaluation.
#[derive(Clone, Debug, Default)]
pub struct Values {
    /// Geometry λ.
    pub lambda: Vec<f64>,
    /// Camera rotation, rows.
    pub r: [[f64; 3]; 3],
    /// Camera origin (base frame).
    pub t: [f64; 3],
    /// Intrinsics.
    pub k: [[f64; 3]; 3],
    /// Measured signals.
    pub s: Vec<f64>,
    /// Feature value.
    pub y: Vec<f64>,
    /// Image error.
    pub dy: Vec<f64>,
    /// Gain diagonal.
    pub b: Vec<f64>,
    /// θ.
    pub theta: Vec<f64>,
}

impl Values {
    fn kinv(&self) -> [[f64; 3]; 3] {
        let k = &self.k;
        let a = 1.0 / k[0][0];
        let d = 1.0 / k[1][1];
        let b = -k[0][1] * a * d;
        [
            [a, b, -(k[0][2] * a + k[1][2] * b)],
            [0.0, d, -k[1][2] * d],
            [0.0, 0.0, 1.0],
        ]
    }
    /// Evaluate function `kind` of `c` at these values.
    pub fn eval(&self, c: &Compiled, kind: FunctionKind) -> Vec<f64> {
        let syms = c.analysis.model.syms;
        let cc = vs_runtime::feature::c_of(&self.r, &self.t);
        let ki = self.kinv();
        let f = c.function(kind);
        f.eval(&|v| match syms.sym(v) {
            Sym::Lambda(i) => self.lambda[i],
            Sym::R(i, j) => self.r[i][j],
            Sym::C(i) => cc[i],
            Sym::T(i) => self.t[i],
            Sym::K(i, j) => self.k[i][j],
            Sym::Kinv(i, j) => ki[i][j],
            Sym::S(i) => self.s[i],
            Sym::Y(i) => self.y[i],
            Sym::Dy(i) => self.dy[i],
            Sym::B(i) => self.b[i],
            Sym::Theta(i) => self.theta[i],
            Sym::Xi(_) => f64::NAN,
        })
    }
}

/// A feature file generated now, as a run-time model.
///
/// # Errors
/// The file cannot be read or does not generate (the generator's located error).
pub fn model_of_file(
    path: &std::path::Path,
) -> Result<std::sync::Arc<dyn vs_runtime::feature::FeatureModel>, String> {
    let src = std::fs::read_to_string(path)
        .map_err(|e| format!("error: cannot read {}: {e}", path.display()))?;
    let _progress = crate::progress::Progress::start(&path.to_string_lossy());
    let f = vs_load::LoadedFeature::from_source(&src, Some(path))?;
    Ok(std::sync::Arc::new(f))
}
