//! A user's build script: generate features/*.vs of this crate into OUT_DIR.
fn main() {
    vs_derive::Builder::new()
        .feature_dir("features")
        .runtime_crate("::vs_runtime")
        .compile_or_exit("user_features.rs");
}
