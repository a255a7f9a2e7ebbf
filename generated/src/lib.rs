//! The built-in features, generated at build time by `vs-derive` from
//! `features/*.vs` (one module per file), and their registry: [`FEATURES`] (name,
//! source, dimensions) and the macros [`for_each_feature!`] / [`for_each_raw_feature!`]
//! that every list of the built-ins (the CLI's dispatch, the tests, the benches) is
//! built from, so that adding a `.vs` file to `features/` needs no other edit.
//!
//! ```
//! use vs_generated::point;
//! let r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
//! let o = point::observe(&r, &[0.0, 0.0, 0.0], &k, &[0.1, 0.0, 2.0]);
//! assert_eq!(o.y, [360.0, 240.0]);
//! ```
// No unsafe code but one call: the robot modules' `forward_dynamics` calls its
// `#[target_feature(enable = "fma")]` copy after `is_x86_feature_detected!("fma")`
// (vs-robot-gen's emitter, `#[allow(unsafe_code)]` on that function only).
#![deny(unsafe_code)]

include!(concat!(env!("OUT_DIR"), "/features.rs"));

/// One built-in feature, as listed by the registry [`FEATURES`].
#[derive(Clone, Copy, Debug)]
pub struct FeatureInfo {
    /// Feature (and module) name, e.g. `"angle"`.
    pub name: &'static str,
    /// The feature file, relative to the workspace root (`features/<name>.vs`).
    pub file: &'static str,
    /// The feature file's text (the DSL source the module was generated from).
    pub source: &'static str,
    /// Number of rows of y.
    pub m: usize,
    /// Dimension of θ (the generated, default parameterization).
    pub theta_dim: usize,
    /// Number of unknown scalars λ.
    pub lambda_dim: usize,
    /// Number of measured scalars.
    pub meas_dim: usize,
    /// Number of raw monomials (= `theta_dim` unless reduced).
    pub raw_theta_dim: usize,
    /// A raw-θ module `raw::<name>` exists (the reduction is not the identity).
    pub has_raw_module: bool,
}

/// The registry entry of a built-in feature, by name.
///
/// ```
/// assert_eq!(vs_generated::feature_info("point").unwrap().theta_dim, 3);
/// assert!(vs_generated::feature_info("nope").is_none());
/// ```
pub fn feature_info(name: &str) -> Option<&'static FeatureInfo> {
    FEATURES.iter().find(|f| f.name == name)
}

include!(concat!(env!("OUT_DIR"), "/registry.rs"));

/// The features whose raw monomials are dependent (angle_persp, centroid,
/// area_paper, area_det) in the raw parameterization (θ = the monomials, the
/// paper's choice), for comparison with the default reduced form at the top level.
///
/// ```
/// use vs_generated::{centroid, raw};
/// assert_eq!(raw::centroid::THETA_DIM, centroid::RAW_THETA_DIM);
/// assert!(centroid::THETA_DIM < raw::centroid::THETA_DIM);
/// ```
pub mod raw {
    include!(concat!(env!("OUT_DIR"), "/features_raw.rs"));
}

/// Robot-specific dynamics of the reference robots (`vs robot-gen`).
pub mod robots;

/// The built-in feature `name` as a run-time [`vs_runtime::feature::FeatureModel`]: its
/// compiled functions behind [`vs_runtime::feature::Compiled`], for the controller and
/// the simulator. `None` for a name that is not a built-in.
///
/// ```
/// let f = vs_generated::model("points3").unwrap();
/// assert_eq!(f.info().m, 6);
/// assert!(vs_generated::model("nope").is_none());
/// ```
pub fn model(name: &str) -> Option<std::sync::Arc<dyn vs_runtime::feature::FeatureModel>> {
    macro_rules! pick {
        ($($n:ident),*) => {
            match name {
                $(stringify!($n) => Some(std::sync::Arc::new(vs_runtime::compiled!($n))),)*
                _ => None,
            }
        };
    }
    for_each_feature!(pick)
}
