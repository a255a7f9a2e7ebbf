//! θ dimensions of every built-in feature: the generated module's constants agree with
//! the generator (both parameterizations), and the counts that DESIGN §4 derives by hand
//! hold for the features it covers. Driven by the registry (`vs_generated::FEATURES`), so
//! a new `features/*.vs` file is checked without an edit here.
use std::path::PathBuf;

/// (feature, m, raw dim θ, reduced dim θ) counted by hand (DESIGN §4; `points3` is
/// three points, 3 · 3 monomials). Features not listed are checked by the registry
/// consistency test only.
const DESIGN_COUNTS: [(&str, usize, usize, usize); 9] = [
    ("point", 2, 3, 3),
    ("line", 2, 6, 6),
    ("distance", 1, 15, 15),
    ("angle", 1, 9, 9),
    ("angle_persp", 1, 36, 35),
    ("centroid", 2, 63, 19),
    ("area_paper", 1, 159, 49),
    ("area_det", 1, 63, 23),
    ("points3", 6, 9, 9),
];

fn source(info: &vs_generated::FeatureInfo) -> (String, PathBuf) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(info.file);
    (std::fs::read_to_string(&p).unwrap(), p)
}

#[test]
fn registry_agrees_with_the_generator() {
    assert!(!vs_generated::FEATURES.is_empty());
    for info in vs_generated::FEATURES.iter() {
        let (src, path) = source(info);
        assert_eq!(src, info.source, "{}: embedded source is stale", info.name);
        let a = vs_derive::analyze_str(&src, Some(&path)).unwrap_or_else(|e| panic!("{e}"));
        let raw = vs_derive::analyze_str_with(&src, Some(&path), vs_derive::Parameterization::Raw)
            .unwrap_or_else(|e| panic!("{e}"));
        let n = info.name;
        assert_eq!(a.model.name, n);
        assert_eq!(a.model.rows.len(), info.m, "{n} m");
        assert_eq!(a.derived.theta.len(), info.theta_dim, "{n} dim θ");
        assert_eq!(a.derived.raw_dim(), info.raw_theta_dim, "{n} raw dim θ");
        assert_eq!(raw.derived.theta.len(), info.raw_theta_dim, "{n} raw form");
        assert!(raw.derived.reduction.is_none(), "{n}");
        assert_eq!(
            a.derived.reduction.is_some(),
            info.theta_dim < info.raw_theta_dim,
            "{n}: a reduction exactly when it removes columns"
        );
        assert_eq!(info.has_raw_module, a.derived.reduction.is_some(), "{n}");
    }
}

#[test]
fn theta_dimensions_match_design() {
    for (name, m, raw, reduced) in DESIGN_COUNTS {
        let info = vs_generated::feature_info(name)
            .unwrap_or_else(|| panic!("DESIGN_COUNTS names `{name}`, not a built-in"));
        assert_eq!(
            (info.m, info.raw_theta_dim, info.theta_dim),
            (m, raw, reduced),
            "{name}: (m, raw dim θ, reduced dim θ)"
        );
    }
}
