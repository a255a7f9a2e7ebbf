//! Generated features in a `#![no_std]` crate: what a user puts on a microcontroller.
//!
//! `build.rs` runs `vs_derive::Builder` over two built-in feature files,
//! `features/distance.vs` (its measured direction is normalized: a square root) and
//! `features/points3.vs`, with
//!
//! ```text
//! Builder::new().math(Math::Libm).feature_file(..).compile_or_exit("features.rs")
//! ```
//!
//! and this crate `include!`s the output. `Math::Libm` makes the generated code call
//! `::libm::sqrt` instead of `f64::sqrt` (which needs `std`); no runtime crate is
//! given, so no `vs_runtime::feature::Feature` impl is emitted (the runtime uses
//! `std`). Everything else in a generated module is `core`: fixed-size arrays,
//! `+ - * /`, `f64::is_finite`, no heap, no formatting. The crate depends on `libm`
//! only (default features off).
//!
//! The modules are the same as `vs_generated::{distance, points3}` but for the
//! square root: `tests/same_as_std.rs` checks that every function returns the same
//! bits at random inputs (both square roots are correctly rounded).
//!
//! Building: `cargo build -p no-std-feature-example` (and clippy's non-test build)
//! compiles the library as `#![no_std]` on the host, where using `std` would be a
//! compile error. For a microcontroller: `rustup target add thumbv7em-none-eabihf`,
//! then `cargo build -p no-std-feature-example --target thumbv7em-none-eabihf`
//! (Cortex-M4F/M7; builds, checked by hand, not in CI since the target is not part
//! of the CI toolchain). No firmware binary is linked or run here: that needs the
//! board's runtime crate, memory layout and a panic handler.
//!
//! ```
//! use no_std_feature_example::distance;
//! let r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
//! // two points 2 m in front of the camera, 0.1 m apart along x
//! let o = distance::observe(&r, &[0.0; 3], &k, &[0.0, 0.0, 2.0, 0.1, 0.0, 2.0]);
//! assert!((o.y[0] - 40.0).abs() < 1e-12); // 800 px · 0.1 m / 2 m
//! assert_eq!(o.s, [-1.0, 0.0]); // the unit direction image(x1) − image(x2)
//! ```
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

include!(concat!(env!("OUT_DIR"), "/features.rs"));

/// The generated source, as included above (for tests and inspection).
pub const GENERATED_SOURCE: &str = include_str!(concat!(env!("OUT_DIR"), "/features.rs"));
