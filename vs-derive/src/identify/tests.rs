use super::*;
use crate::poly::{Poly, Rat};
use numeric::rationalize;

fn builtin(name: &str) -> crate::Analysis {
    let path = format!("{}/../features/{name}.vs", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap();
    crate::analyze_str(&src, Some(std::path::Path::new(&path))).unwrap()
}

/// (exact rank, rank with the relations on rotations) of the built-ins.
#[test]
fn ranks_of_the_builtins() {
    for (n, dim, exact, reduced, homogeneous) in [
        ("point", 3, 3, 3, false),
        ("line", 6, 6, 6, true),
        ("distance", 15, 15, 15, false),
        ("angle", 9, 9, 9, true),
        ("angle_persp", 36, 36, 35, true),
        ("centroid", 63, 19, 19, false),
        ("area_paper", 159, 49, 49, false),
        ("area_det", 63, 23, 23, false),
        ("points3", 9, 9, 9, false),
    ] {
        let a = builtin(n);
        let s = a.derived.structural(&a.model).unwrap();
        assert_eq!((s.dim, s.rank_exact, s.rank), (dim, exact, reduced), "{n}");
        assert_eq!(s.homogeneous, homogeneous, "{n}");
        assert_eq!(s.relations().len(), dim - reduced, "{n}");
        // G has the identity on the base columns
        for (j, &b) in s.base.iter().enumerate() {
            for (l, &b2) in s.base.iter().enumerate() {
                assert_eq!(s.g[j][b2], if j == l { Rat::ONE } else { Rat::ZERO }, "{n}");
            }
            assert!(b < dim);
        }
    }
}

/// The one relation of angle_persp that needs RᵀR = I: the reciprocal product
/// `u1·m2 + m1·u2` of the two lines is invisible in the image.
#[test]
fn angle_persp_relation_is_the_reciprocal_product() {
    let a = builtin("angle_persp");
    let s = a.derived.structural(&a.model).unwrap();
    let rel = s.relations();
    assert_eq!(rel.len(), 1);
    assert!(rel[0].on_rotations);
    let raw = a.derived.raw_theta();
    let name = |k: usize| crate::derive::monomial_name(&a.model, &raw[k]);
    assert_eq!(name(rel[0].dependent), "l1.mz*l2.uz");
    let mut names: Vec<(String, Rat)> = rel[0]
        .combination
        .iter()
        .map(|&(k, c)| (name(k), c))
        .collect();
    names.sort();
    let want: Vec<(String, Rat)> = [
        "l1.mx*l2.ux",
        "l1.my*l2.uy",
        "l1.ux*l2.mx",
        "l1.uy*l2.my",
        "l1.uz*l2.mz",
    ]
    .iter()
    .map(|n| (n.to_string(), Rat::int(-1)))
    .collect();
    assert_eq!(names, want);
}

/// A relation that needs a rotation is found; one that does not hold is not
/// (the same columns with one coefficient function perturbed).
#[test]
fn on_rotations_accepts_only_verified_relations() {
    let path = format!("{}/../features/angle_persp.vs", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap();
    let a = crate::analyze_str_with(&src, None, crate::Parameterization::Raw).unwrap();
    let d = &a.derived;
    assert_eq!(d.theta.len(), 36);
    let r = on_rotations(&a.model, &d.xi, &d.eta);
    assert_eq!(r.base.len(), 35);
    assert!(r.max_residual <= 1e-9);
    // perturb the dependent column: the relation no longer holds
    let k = (0..36).find(|k| !r.base.contains(k)).unwrap();
    let mut xi = d.xi.clone();
    let extra = Poly::var(a.model.syms.var(crate::symbols::Sym::C(0)));
    xi[0][k] = &xi[0][k] + &extra.scale(Rat::new(1, 1000));
    let r2 = on_rotations(&a.model, &xi, &d.eta);
    assert_eq!(r2.base.len(), 36);
}

#[test]
fn shared_factor_of_area_paper_is_found() {
    let found = |n: &str| shared_depth_factors(&builtin(n).model);
    assert_eq!(
        found("area_paper"),
        vec![SharedFactor {
            row: 0,
            param: "x1".into()
        }]
    );
    for n in ["point", "distance", "centroid", "area_det", "points3"] {
        assert!(found(n).is_empty(), "{n}");
    }
}

#[test]
fn rationalize_finds_small_fractions_only() {
    assert_eq!(rationalize(-1.0, 1000, 1e-9), Some(Rat::int(-1)));
    assert_eq!(rationalize(1.0 / 3.0, 1000, 1e-9), Some(Rat::new(1, 3)));
    assert_eq!(rationalize(0.123456789, 1000, 1e-9), None);
    assert_eq!(rationalize(std::f64::consts::PI, 1000, 1e-9), None);
}
