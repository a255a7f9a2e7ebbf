//! Generates two built-in features with `Math::Libm` and no runtime crate: the
//! output uses `core` and `::libm` only.
use vs_derive::{Builder, Math};

fn main() {
    let features = concat!(env!("CARGO_MANIFEST_DIR"), "/../../features");
    Builder::new()
        .math(Math::Libm)
        .feature_file(format!("{features}/distance.vs")) // measured signal: sqrt
        .feature_file(format!("{features}/points3.vs"))
        .compile_or_exit("features.rs");
}
