//! θ dimensions of the built-in features (DESIGN §4 counts) and of their
//! reduced (base) parameterizations.
use std::path::PathBuf;

fn load(name: &str) -> vs_derive::Analysis {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../features")
        .join(format!("{name}.vs"));
    let src = std::fs::read_to_string(&p).unwrap();
    vs_derive::analyze_str(&src, Some(&p)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn theta_dimensions_match_design() {
    for (name, m, dim, reduced) in [
        ("point", 2, 3, 3),
        ("line", 2, 6, 6),
        ("distance", 1, 15, 15),
        ("angle", 1, 9, 9),
        ("angle_persp", 1, 36, 35),
        ("centroid", 2, 63, 19),
        ("area_paper", 1, 159, 49),
        ("area_det", 1, 63, 23),
    ] {
        let t = std::time::Instant::now();
        let a = load(name);
        eprintln!("{name}: {:?}", t.elapsed());
        assert_eq!(a.model.rows.len(), m, "{name} m");
        assert_eq!(a.derived.raw_dim(), dim, "{name} dim theta");
        assert_eq!(a.derived.theta.len(), reduced, "{name} reduced dim theta");
        assert_eq!(a.derived.reduction.is_some(), reduced < dim, "{name}");
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../features/{name}.vs"));
        let src = std::fs::read_to_string(&p).unwrap();
        let raw =
            vs_derive::analyze_str_with(&src, Some(&p), vs_derive::Parameterization::Raw).unwrap();
        assert_eq!(raw.derived.theta.len(), dim, "{name} raw");
    }
}
