//! Symbolic generator for adaptive visual-servoing features.
//!
//! Pipeline: DSL → [`poly`] → derivatives → [`simplify`] → [`codegen`].
#![forbid(unsafe_code)]
// Errors carry the location, message, help and source line: they are built on
// the cold path only, so their size does not matter.
#![allow(clippy::result_large_err)]

pub mod codegen;
pub mod derive;
pub mod dsl;
pub mod error;
pub mod expr;
mod factored;
pub mod identify;
pub mod limits;
pub mod model;
pub mod poly;
pub mod progress;
pub mod reduce;
pub mod simplify;
pub mod symbols;

use std::path::Path;

/// A feature parsed, evaluated and derived: everything before simplification.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The evaluated feature (rows, observe expressions, declarations).
    pub model: model::Model,
    /// θ and the derived regressors.
    pub derived: derive::Derived,
}

/// Parse and derive a feature from source text. `file` is used in error messages.
pub fn analyze_str(src: &str, file: Option<&Path>) -> error::Result<Analysis> {
    analyze_str_with(src, file, reduce::Parameterization::default())
}

/// [`analyze_str`] in the given parameterization.
pub fn analyze_str_with(
    src: &str,
    file: Option<&Path>,
    param: reduce::Parameterization,
) -> error::Result<Analysis> {
    limits::with_stack(|| {
        let wrap = |e: error::Error| e.in_source(file.map(Path::to_path_buf), src);
        progress::report(progress::Stage::Parse);
        let def = dsl::parse_str(src).map_err(wrap)?;
        analyze_def_with(&def, param).map_err(wrap)
    })
}

/// Derive a parsed feature in the default (reduced) parameterization.
pub fn analyze_def(def: &dsl::FeatureDef) -> error::Result<Analysis> {
    analyze_def_with(def, reduce::Parameterization::default())
}

/// Derive a parsed feature in the given parameterization.
///
/// # Errors
/// A located [`Error`] for a bad feature; an exact coefficient that overflows or
/// an expansion past [`poly::MAX_TERMS`] is an error too (at the DSL item while
/// evaluating, at the feature's name in the derivation), never a wrong result.
pub fn analyze_def_with(
    def: &dsl::FeatureDef,
    param: reduce::Parameterization,
) -> error::Result<Analysis> {
    limits::with_stack(|| {
        limits::check_depth(def)?;
        progress::report(progress::Stage::Model);
        let model = model::build(def)?;
        progress::report(progress::Stage::Derive);
        let derived = derive::derive_with(&model, param).map_err(|e| match e {
            derive::DeriveError::Overflow(_) => Error::plain(format!("feature `{}`: {e}", model.name))
                .help("generate it with Parameterization::Raw (vs … --raw)"),
            derive::DeriveError::TooManyMonomials(_) => Error::at(def.name.span(), format!("feature `{}`: {e}", model.name))
                .help("lower the degree of p and z in the unknowns (fewer factors per product), or split the feature into several features"),
        })?;
        if let Some(t) = poly::take_trouble() {
            return Err(Error::at(
                def.name.span(),
                format!(
                    "feature `{}`: while deriving θ, A_c, Y_c, W: {}",
                    model.name,
                    t.message()
                ),
            )
            .help(t.help()));
        }
        Ok(Analysis { model, derived })
    })
}

pub mod builder;
pub mod compile;
pub mod report;
pub use builder::{Builder, Generated};
pub use codegen::body::Math;
pub use error::Error;
pub use reduce::Parameterization;

/// Parse, derive and simplify a feature from source text.
pub fn compile_str(src: &str, file: Option<&Path>) -> error::Result<compile::Compiled> {
    compile_str_with(src, file, reduce::Parameterization::default())
}

/// [`compile_str`] in the given parameterization.
pub fn compile_str_with(
    src: &str,
    file: Option<&Path>,
    param: reduce::Parameterization,
) -> error::Result<compile::Compiled> {
    limits::with_stack(|| compile::compile(analyze_str_with(src, file, param)?))
}

/// Generate the formatted Rust module of one feature from source text.
pub fn generate_str(
    src: &str,
    file: Option<&Path>,
    runtime: Option<&str>,
) -> error::Result<String> {
    let rt = runtime
        .map(codegen::module::RuntimePath::parse)
        .transpose()?;
    limits::with_stack(|| {
        let c = compile_str(src, file)?;
        progress::report(progress::Stage::Codegen);
        Ok(codegen::module::module_source(&c, rt.as_ref()))
    })
}
