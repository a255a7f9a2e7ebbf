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
pub mod identify;
pub mod model;
pub mod poly;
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
    analyze_str_with(src, file, derive::Parameterization::default())
}

/// [`analyze_str`] in the given parameterization.
pub fn analyze_str_with(
    src: &str,
    file: Option<&Path>,
    param: derive::Parameterization,
) -> error::Result<Analysis> {
    let wrap = |e: error::Error| e.in_source(file.map(Path::to_path_buf), src);
    let def = dsl::parse_str(src).map_err(wrap)?;
    analyze_def_with(&def, param).map_err(wrap)
}

/// Derive a parsed feature in the default (reduced) parameterization.
pub fn analyze_def(def: &dsl::FeatureDef) -> error::Result<Analysis> {
    analyze_def_with(def, derive::Parameterization::default())
}

/// Derive a parsed feature in the given parameterization.
pub fn analyze_def_with(
    def: &dsl::FeatureDef,
    param: derive::Parameterization,
) -> error::Result<Analysis> {
    let model = model::build(def)?;
    let derived = derive::derive_with(&model, param).map_err(|e| {
        Error::plain(format!("feature `{}`: {e}", model.name))
            .help("generate it with Parameterization::Raw (vs … --raw)")
    })?;
    Ok(Analysis { model, derived })
}

pub mod builder;
pub mod compile;
pub mod report;
pub use builder::{Builder, Generated};
pub use codegen::body::Math;
pub use derive::Parameterization;
pub use error::Error;

/// Parse, derive and simplify a feature from source text.
pub fn compile_str(src: &str, file: Option<&Path>) -> error::Result<compile::Compiled> {
    compile_str_with(src, file, derive::Parameterization::default())
}

/// [`compile_str`] in the given parameterization.
pub fn compile_str_with(
    src: &str,
    file: Option<&Path>,
    param: derive::Parameterization,
) -> error::Result<compile::Compiled> {
    Ok(compile::compile(analyze_str_with(src, file, param)?))
}

/// Generate the formatted Rust module of one feature from source text.
pub fn generate_str(
    src: &str,
    file: Option<&Path>,
    runtime: Option<&str>,
) -> error::Result<String> {
    let c = compile_str(src, file)?;
    let rt = runtime
        .map(syn::parse_str::<syn::Path>)
        .transpose()
        .map_err(|e| Error::plain(format!("bad runtime path: {e}")))?;
    Ok(codegen::module::format_file(
        codegen::module::module_tokens(&c, rt.as_ref()),
    ))
}
