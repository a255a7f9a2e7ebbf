//! Runs the generator over `../features/*.vs` into `$OUT_DIR/features.rs`.
fn main() {
    vs_derive::Builder::new()
        .feature_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../features"))
        .runtime_crate("::vs_runtime")
        .compile_or_exit("features.rs");
}
