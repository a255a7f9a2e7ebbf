//! Compiles the SymForce C++ that bench/peers/run.py generated: `$VS_PEERS_CPP/kernels.cpp`
//! (extern "C" wrappers with the Rust signatures around SymForce's headers), with the
//! Eigen headers from `$VS_PEERS_EIGEN`. Same optimization level as the Rust side (-O3,
//! no -march=native, no fast-math).
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=VS_PEERS_CPP");
    println!("cargo:rerun-if-env-changed=VS_PEERS_EIGEN");
    let (Some(cpp), Some(eigen)) = (
        std::env::var_os("VS_PEERS_CPP"),
        std::env::var_os("VS_PEERS_EIGEN"),
    ) else {
        panic!("VS_PEERS_CPP / VS_PEERS_EIGEN not set: run `python3 bench/peers/run.py`");
    };
    let cpp = PathBuf::from(cpp);
    let src = cpp.join("kernels.cpp");
    println!("cargo:rerun-if-changed={}", cpp.display());
    println!("cargo:rerun-if-changed={}", src.display());
    cc::Build::new()
        .cpp(true)
        .std("c++17")
        .opt_level(3)
        .define("NDEBUG", None)
        .define("EIGEN_STACK_ALLOCATION_LIMIT", "0")
        .include(&cpp)
        .include(PathBuf::from(eigen))
        .flag_if_supported("-Wno-unused-parameter")
        .flag_if_supported("-Wno-unused-variable")
        .file(&src)
        .compile("sfkernels");
}
