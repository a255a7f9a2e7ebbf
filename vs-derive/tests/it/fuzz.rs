//! Arbitrary input never panics the parser or the generator.
use proptest::prelude::*;

const TOKENS: &[&str] = &[
    "feature",
    "f",
    "{",
    "}",
    "param",
    "x",
    "u",
    "l",
    ":",
    "point",
    "direction",
    "line",
    ";",
    "measured",
    "let",
    "output",
    "y",
    "=",
    "cam",
    "(",
    ")",
    "proj",
    "image",
    "image_line",
    "image_dir",
    "normalize",
    "norm",
    "dot",
    "cross",
    "cross2",
    "det3",
    "det",
    "K",
    "Kinv",
    "transpose",
    "moment",
    "dir",
    "xy",
    "sum",
    "prod",
    "vec",
    "[",
    "]",
    "..",
    ",",
    ".",
    "x",
    "z",
    "0",
    "1",
    "2",
    "0.5",
    "+",
    "-",
    "*",
    "/",
    "sqrt",
    "///",
    "\"",
    "#",
    "c",
];

fn assemble(ix: &[usize]) -> String {
    ix.iter()
        .map(|&i| TOKENS[i % TOKENS.len()])
        .collect::<Vec<_>>()
        .join(" ")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, .. ProptestConfig::default() })]

    #[test]
    fn random_token_soup_never_panics(ix in proptest::collection::vec(0usize..1000, 0..60)) {
        let src = assemble(&ix);
        let _ = vs_derive::analyze_str(&src, None);
    }

    #[test]
    fn random_bytes_never_panic(s in "\\PC{0,200}") {
        let _ = vs_derive::analyze_str(&s, None);
    }

    #[test]
    fn mutated_builtins_never_panic(pos in 0usize..400, len in 0usize..8, ins in 0usize..1000) {
        let src = include_str!("../../../features/distance.vs");
        let mut b: Vec<char> = src.chars().collect();
        let p = pos.min(b.len());
        let e = (p + len).min(b.len());
        b.splice(p..e, TOKENS[ins % TOKENS.len()].chars());
        let s: String = b.into_iter().collect();
        if let Ok(a) = vs_derive::analyze_str(&s, None) {
            // if it still parses, the whole pipeline must run too
            let _ = vs_derive::compile::compile(a);
        }
    }
}

/// A feature with prefix prod of prefix structure: the generator handles N vertices.
#[test]
fn centroid_of_four_vertices() {
    let src = "feature centroid4 {
        param x1: point; param x2: point; param x3: point; param x4: point;
        let c1 = cam(x1); let c2 = cam(x2); let c3 = cam(x3); let c4 = cam(x4);
        let p = sum(proj(c1) * c2.z * c3.z * c4.z, proj(c2) * c1.z * c3.z * c4.z,
                    proj(c3) * c1.z * c2.z * c4.z, proj(c4) * c1.z * c2.z * c3.z);
        output y = (p / 4) / prod(c1.z, c2.z, c3.z, c4.z);
    }";
    let a = vs_derive::analyze_str(src, None).unwrap();
    assert_eq!(a.model.rows.len(), 2);
    // z = Π c_i.z and every term of p multiply four affine forms, the i-th in point
    // i's coordinates only (`cam(x).k` = Σ_a R[a][k] x_a − c_k), with generic
    // coefficients in R, c, K: the monomials are the multilinear ones that take, from
    // each point, either nothing or one of its three coordinates, so
    // 4^4 − 1 = 255 of degree ≥ 1 (= Σ_k C(4,k) 3^k = 12 + 54 + 108 + 81).
    // Enumerated independently here and compared as sets.
    use vs_derive::poly::Mono;
    use vs_derive::symbols::Sym;
    let lam = |i: usize| Mono::var(a.model.syms.var(Sym::Lambda(i)));
    let mut want: Vec<Mono> = Vec::new();
    for choice in 1..4usize.pow(4) {
        let mut m = Mono::one();
        for point in 0..4 {
            let coord = choice / 4usize.pow(point as u32) % 4;
            if coord > 0 {
                m = m.mul(&lam(3 * point + coord - 1));
            }
        }
        want.push(m);
    }
    want.sort();
    want.dedup();
    assert_eq!(want.len(), 255);
    let mut got = a.derived.raw_theta().to_vec();
    got.sort();
    assert_eq!(a.derived.raw_dim(), 255);
    assert_eq!(got, want);
    // the vertices are interchangeable: the reduced form keeps symmetric combinations
    assert!(a.derived.theta.len() < a.derived.raw_dim());
}
