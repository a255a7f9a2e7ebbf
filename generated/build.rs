//! Runs the generator over `../features/*.vs` into `$OUT_DIR/features.rs` (the
//! default, reduced parameterization), and the features whose reduced form differs
//! from their raw monomials once more in the raw form into `$OUT_DIR/features_raw.rs`.
use vs_derive::builder::or_exit;
use vs_derive::{Builder, Parameterization};

fn main() {
    let g = or_exit(
        Builder::new()
            .feature_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../features"))
            .runtime_crate("::vs_runtime")
            .generate(),
    );
    or_exit(g.write_to_out_dir("features.rs"));
    let mut raw = Builder::new()
        .parameterization(Parameterization::Raw)
        .runtime_crate("::vs_runtime");
    for (c, file) in g.features.iter().zip(&g.files) {
        if c.analysis.derived.reduction.is_some() {
            raw = raw.feature_file(file);
        }
    }
    raw.compile_or_exit("features_raw.rs");
}
