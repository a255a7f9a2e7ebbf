//! θ dimensions of the built-in features (DESIGN §4 counts).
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
    for (name, m, dim) in [
        ("point", 2, 3),
        ("line", 2, 6),
        ("distance", 1, 15),
        ("angle", 1, 9),
        ("angle_persp", 1, 36),
        ("centroid", 2, 63),
        ("area_paper", 1, 159),
        ("area_det", 1, 63),
    ] {
        let t = std::time::Instant::now();
        let a = load(name);
        eprintln!("{name}: {:?}", t.elapsed());
        assert_eq!(a.model.rows.len(), m, "{name} m");
        assert_eq!(a.derived.theta.len(), dim, "{name} dim theta");
    }
}
