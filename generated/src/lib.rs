//! The built-in features, generated at build time by `vs-derive` from
//! `features/*.vs` (one module per file: `point`, `line`, `distance`,
//! `angle`, `angle_persp`, `centroid`, `area_paper`, `area_det`).
//!
//! ```
//! use vs_generated::point;
//! let r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
//! let o = point::observe(&r, &[0.0, 0.0, 0.0], &k, &[0.1, 0.0, 2.0]);
//! assert_eq!(o.y, [360.0, 240.0]);
//! ```
#![forbid(unsafe_code)]

include!(concat!(env!("OUT_DIR"), "/features.rs"));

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
