//! Generation is bounded and never silently wrong: inputs a new user might
//! write (deep nesting, very wide sums, coefficients past 128 bits, runaway
//! degree) give a located error or the right result, never a crash, a hang or
//! a wrong coefficient.
use std::time::{Duration, Instant};

fn generate(src: &str) -> Result<String, String> {
    vs_derive::generate_str(src, Some(std::path::Path::new("user.vs")), None)
        .map_err(|e| e.to_string())
}

fn doublings(n: usize) -> String {
    let mut s = String::from("feature doubling {\n    param x: point;\n    let c0 = cam(x).x;\n");
    for i in 1..=n {
        s.push_str(&format!("    let c{i} = c{} + c{};\n", i - 1, i - 1));
    }
    s.push_str(&format!("    output y = c{n} / cam(x).z;\n}}\n"));
    s
}

#[test]
fn five_thousand_parentheses_are_a_located_error() {
    let n = 5000;
    let src = format!(
        "feature deep {{\n    param x: point;\n    let c = cam(x);\n    output y = {}c.x{} / c.z;\n}}\n",
        "(".repeat(n),
        ")".repeat(n)
    );
    let e = generate(&src).unwrap_err();
    // the 257th bracket (`output y = ` ends at column 15)
    assert!(e.starts_with("user.vs:4:271: error: "), "{e}");
    assert!(e.contains("brackets nested more than 256 deep"), "{e}");
    assert!(
        e.contains("help: split the expression into `let` items"),
        "{e}"
    );
}

#[test]
fn a_long_run_of_operators_is_a_located_error() {
    let src = format!(
        "feature neg {{\n    param x: point;\n    output y = {}cam(x).x / cam(x).z;\n}}\n",
        "-".repeat(10_000)
    );
    let e = generate(&src).unwrap_err();
    // the 65th `-` (`output y = ` ends at column 15)
    assert!(e.starts_with("user.vs:3:79: error: "), "{e}");
    assert!(
        e.contains("more than 64 operator characters in a row"),
        "{e}"
    );
}

#[test]
fn a_sum_of_twenty_thousand_terms_is_generated() {
    let terms = vec!["c.x"; 20_000].join(" + ");
    let src = format!(
        "feature wide {{\n    param x: point;\n    let c = cam(x);\n    output y = ({terms}) / c.z;\n}}\n"
    );
    // on the test harness's small thread stack: the generator brings its own
    let code = generate(&src).unwrap();
    // p = 20000 cam(x).x: A_c holds the factor 20000 (and −20000)
    assert!(code.contains("20000.0"), "no 20000 in the generated code");
    let a = vs_derive::analyze_str_with(&src, None, vs_derive::Parameterization::Raw).unwrap();
    let p = &a.model.rows[0].p;
    assert_eq!(p.len(), 4); // Σ_a R[a][0] x_a − c_0, times 20000
    assert!(p
        .terms()
        .all(|(_, c)| c.abs() == vs_derive::poly::Rat::int(20_000)));
}

#[test]
fn a_deep_field_chain_is_a_located_error() {
    let src = format!(
        "feature chain {{\n    param x: point;\n    output y = cam(x){} / cam(x).z;\n}}\n",
        ".x".repeat(5000)
    );
    let e = generate(&src).unwrap_err();
    assert!(e.contains("expression nested more than 256 deep"), "{e}");
    assert!(e.starts_with("user.vs:3:16: error: "), "{e}");
}

#[test]
fn a_hundred_doublings_are_exact() {
    let code = generate(&doublings(100)).unwrap();
    // A_c = ∂p/∂ξ − y ∂z/∂ξ with p = 2^100 cam(x).x: ∂p/∂v_x = −2^100
    assert!(code.contains("-1.2676506002282294e30"), "2^100 missing");
}

#[test]
fn a_hundred_thirty_doublings_are_a_located_error_not_a_zero() {
    let e = generate(&doublings(130)).unwrap_err();
    // 2^127 does not fit: the first item that needs it is c127 (line 3 + 127)
    assert!(e.starts_with("user.vs:130:9: error: `c127`: "), "{e}");
    assert!(e.contains("does not fit in 128-bit rationals"), "{e}");
    assert!(e.contains("help: "), "{e}");
}

#[test]
fn a_degree_ten_feature_stops_within_seconds() {
    let src = "feature degree10 {
    param x1: point;
    param x2: point;
    let c1 = cam(x1);
    let c2 = cam(x2);
    output y = prod(c1.x, c1.y, c1.x, c1.y, c1.x, c2.x, c2.y, c2.x, c2.y, c2.x)
             / prod(c1.z, c1.z, c1.z, c1.z, c1.z, c2.z, c2.z, c2.z, c2.z, c2.z);
}
";
    let t = Instant::now();
    let e = generate(src).unwrap_err();
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    // (monomials of degree ≤ 5 in 3 unknowns)² − 1 = 56² − 1
    assert!(
        e.starts_with("user.vs:1:9: error: feature `degree10`: "),
        "{e}"
    );
    assert!(e.contains("3135 distinct monomials"), "{e}");
    assert!(e.contains("the limit is 1000"), "{e}");
    assert!(e.contains("help: lower the degree"), "{e}");
}

#[test]
fn a_product_past_the_term_limit_is_a_located_error() {
    // a has ~4^6 terms (R, c, λ), so a · a could have ~16 million: stopped
    // before multiplying, at the item, with the size
    let src = "feature huge {\n    param x1: point;\n    param x2: point;\n    let c1 = cam(x1);\n    let c2 = cam(x2);\n    let a = prod(c1.x, c1.y, c1.z, c2.x, c2.y, c2.z);\n    let q = a * a * a;\n    output y = q / c1.z;\n}\n";
    let t = Instant::now();
    let e = generate(src).unwrap_err();
    assert!(t.elapsed() < Duration::from_secs(30), "{:?}", t.elapsed());
    assert!(
        e.starts_with("user.vs:7:9: error: `q`: the expansion grew too large: a polynomial of up to 14409616 terms (the limit is 200000)"),
        "{e}"
    );
    assert!(e.contains("help: "), "{e}");
}

#[test]
fn rational_overflow_is_flagged_not_wrapped() {
    use vs_derive::poly::{take_trouble, Rat, Trouble};
    let _ = take_trouble();
    let x = Rat::int(i128::MAX).add(Rat::ONE);
    assert_eq!(take_trouble(), Some(Trouble::Overflow));
    assert!(x.is_zero()); // meaningless, but flagged
    let ok = Rat::int(1 << 100).mul(Rat::new(1, 3));
    assert_eq!(take_trouble(), None);
    assert_eq!((ok.num(), ok.den()), (1 << 100, 3));
    let _ = Rat::new(i128::MIN, -1);
    assert_eq!(take_trouble(), Some(Trouble::Overflow));
    let _ = Rat::int(i128::MIN).neg();
    assert_eq!(take_trouble(), Some(Trouble::Overflow));
}

/// The limits leave a margin on every built-in feature (prints the maxima:
/// `cargo test -p vs-derive --test limits margin -- --nocapture`).
#[test]
fn limits_have_margin_on_the_builtins() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../features");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let (mut terms, mut theta, mut nodes) = (0, 0, 0);
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        let _ = vs_derive::poly::take_peak_terms();
        let c = vs_derive::compile_str(&src, Some(f)).unwrap();
        let t = vs_derive::poly::take_peak_terms();
        let d = c.analysis.derived.raw_dim();
        let n = c
            .functions
            .iter()
            .map(|f| f.dag.nodes().len())
            .max()
            .unwrap();
        println!(
            "{:>12}: product bound {t:>7}, raw dim θ {d:>4}, DAG nodes {n:>6}",
            c.analysis.model.name
        );
        (terms, theta, nodes) = (terms.max(t), theta.max(d), nodes.max(n));
    }
    println!("maxima: product bound {terms}, raw dim θ {theta}, DAG nodes {nodes}");
    assert!(terms * 100 < vs_derive::poly::MAX_TERMS, "{terms}");
    assert!(theta * 5 < vs_derive::derive::MAX_THETA, "{theta}");
    assert!(nodes * 100 < vs_derive::compile::MAX_DAG_NODES, "{nodes}");
}
