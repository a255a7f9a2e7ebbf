//! Runs the generator over `../features/*.vs` into `$OUT_DIR/features.rs` (the
//! default, reduced parameterization), and the features whose raw monomials are
//! not all identifiable once more in the raw form into `$OUT_DIR/features_raw.rs`.
fn main() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../features");
    vs_derive::Builder::new()
        .feature_dir(dir)
        .runtime_crate("::vs_runtime")
        .compile_or_exit("features.rs");
    let mut raw = vs_derive::Builder::new()
        .parameterization(vs_derive::Parameterization::Raw)
        .runtime_crate("::vs_runtime");
    for name in RAW {
        raw = raw.feature_file(format!("{dir}/{name}.vs"));
    }
    raw.compile_or_exit("features_raw.rs");
}

/// The built-ins with dependent monomials (`vs inspect NAME --identifiability`):
/// their raw form differs from the default.
const RAW: [&str; 4] = ["angle_persp", "centroid", "area_paper", "area_det"];
