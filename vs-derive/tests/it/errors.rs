//! Every class of bad feature input gets an error naming the line and
//! column, what is wrong and what to do, and never a panic.
use vs_derive::analyze_str;

fn err(src: &str) -> vs_derive::Error {
    match analyze_str(src, Some(std::path::Path::new("bad.vs"))) {
        Ok(_) => panic!("expected an error for:\n{src}"),
        Err(e) => e,
    }
}

fn assert_at(e: &vs_derive::Error, line: usize, col: usize, words: &[&str]) {
    let text = e.to_string();
    assert_eq!((e.line, e.col), (line, col), "{text}");
    assert!(
        text.starts_with(&format!("bad.vs:{line}:{col}: error: ")),
        "{text}"
    );
    for w in words {
        assert!(text.contains(w), "`{w}` missing in:\n{text}");
    }
}

#[test]
fn syntax_error() {
    let e = err("feature p {\n    param x: point\n    output y = cam(x).x / cam(x).z;\n}\n");
    assert_at(&e, 3, 5, &["expected `;`"]);
}

#[test]
fn unbalanced_brackets() {
    let e = err("feature p {\n    param x: point;\n    output y = (cam(x).x / cam(x).z;\n}\n");
    assert!(e.to_string().contains("bad.vs"), "{e}");
}

#[test]
fn unknown_name() {
    let e = err("feature p {\n    param x: point;\n    output y = cam(q).x / cam(x).z;\n}\n");
    assert_at(&e, 3, 20, &["unknown name `q`", "help:", "x"]);
}

#[test]
fn unknown_function() {
    let e = err("feature p {\n    param x: point;\n    output y = camera(x).x / cam(x).z;\n}\n");
    assert_at(&e, 3, 16, &["unknown function `camera`", "built-ins"]);
}

#[test]
fn square_root_is_not_polynomial() {
    let e = err(
        "feature p {\n    param x: point;\n    let c = cam(x);\n    output y = norm(c) / c.z;\n}\n",
    );
    assert_at(&e, 4, 16, &["not polynomial", "measured"]);
}

#[test]
fn division_by_an_unknown_is_not_polynomial() {
    let e = err("feature p {\n    param x: point;\n    let c = cam(x);\n    let w = c.x / c.z;\n    output y = w / 1;\n}\n");
    assert_at(&e, 4, 13, &["not a number", "output y = P / Z"]);
}

#[test]
fn measured_signal_that_needs_depth() {
    let e = err("feature p {\n    param x: point;\n    measured d = normalize(xy(cam(x)));\n    output y = dot(d, proj(cam(x))) / cam(x).z;\n}\n");
    assert_at(&e, 3, 31, &["cannot use `cam(...)`", "image(x)"]);
}

#[test]
fn measured_signal_that_uses_geometry_directly() {
    let e = err("feature p {\n    param x: point;\n    measured d = normalize(xy(x));\n    output y = dot(d, proj(cam(x))) / cam(x).z;\n}\n");
    assert_at(&e, 3, 31, &["camera cannot see", "image(x)"]);
}

#[test]
fn image_measurement_outside_measured() {
    let e = err("feature p {\n    param x: point;\n    output y = image(x) / 1;\n}\n");
    assert_at(&e, 3, 16, &["only be used in a `measured` signal"]);
}

#[test]
fn dimension_mismatch() {
    let e = err("feature p {\n    param x: point;\n    let c = cam(x);\n    output y = (proj(c) + c) / c.z;\n}\n");
    assert_at(&e, 4, 17, &["dimension mismatch", "2-vector", "3-vector"]);
}

#[test]
fn wrong_parameter_kind() {
    let e = err("feature p {\n    param u: direction;\n    measured w = image(u);\n    output y = xy(cam(u)) / 1;\n}\n");
    assert_at(&e, 3, 24, &["kind `point`", "direction"]);
}

#[test]
fn duplicate_and_reserved_names() {
    let e = err("feature p {\n    param x: point;\n    let x = 1;\n    output y = proj(cam(x)) / cam(x).z;\n}\n");
    assert_at(&e, 3, 9, &["defined twice"]);
    let e = err("feature p {\n    param K: point;\n    output y = proj(cam(K)) / cam(K).z;\n}\n");
    assert_at(&e, 2, 11, &["reserved"]);
}

#[test]
fn output_without_geometry() {
    let e = err("feature p {\n    param x: point;\n    output y = K[0..2] / 1;\n}\n");
    assert!(e.to_string().contains("error"), "{e}");
}

#[test]
fn the_display_shows_the_source_line_and_a_caret() {
    let e = err("feature p {\n    param x: point;\n    output y = cam(q).x / cam(x).z;\n}\n");
    let text = e.to_string();
    assert!(
        text.contains("3 |     output y = cam(q).x / cam(x).z;"),
        "{text}"
    );
    assert!(text.contains("|                    ^"), "{text}");
}

#[test]
fn builder_reports_the_file_line_and_column() {
    let dir = std::env::temp_dir().join(format!("vs-derive-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("good.vs"),
        include_str!("../../../features/point.vs"),
    )
    .unwrap();
    std::fs::write(
        dir.join("zbad.vs"),
        "feature bad {\n    param x: point;\n    output y = cam(x).x / nope;\n}\n",
    )
    .unwrap();
    let e = vs_derive::Builder::new()
        .quiet()
        .feature_dir(&dir)
        .generate()
        .unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("zbad.vs:3:27: error: unknown name `nope`"),
        "{text}"
    );
    // duplicate feature names across files are refused
    std::fs::write(
        dir.join("zbad.vs"),
        include_str!("../../../features/point.vs"),
    )
    .unwrap();
    let e = vs_derive::Builder::new()
        .quiet()
        .feature_dir(&dir)
        .generate()
        .unwrap_err();
    assert!(
        e.to_string().contains("two feature files define `point`"),
        "{e}"
    );
    let e = vs_derive::Builder::new()
        .quiet()
        .feature_dir(dir.join("missing"))
        .generate()
        .unwrap_err();
    assert!(
        e.to_string().contains("cannot read the feature directory"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_runtime_path_is_reported_not_panicked() {
    let e = vs_derive::Builder::new()
        .quiet()
        .runtime_crate("::vs runtime")
        .generate()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("runtime crate path `::vs runtime` is not a Rust path"),
        "{e}"
    );
    assert!(e.contains("help:"), "{e}");
    let e = vs_derive::generate_str(
        "feature p { param x: point; output y = cam(x).x / cam(x).z; }",
        None,
        Some("1x"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("runtime crate path `1x`"), "{e}");
    let ok = vs_derive::codegen::module::RuntimePath::parse("::vs_runtime").unwrap();
    assert_eq!(ok, vs_derive::codegen::module::RuntimePath::vs_runtime());
}

#[test]
fn wrong_number_of_arguments_names_the_arity() {
    let e = err("feature p {\n    param x: point;\n    output y = dot(cam(x)) / cam(x).z;\n}\n");
    assert_at(&e, 3, 16, &["`dot` takes 2 argument(s), found 1"]);
    let e =
        err("feature p {\n    param x: point;\n    output y = sum() + cam(x).x / cam(x).z;\n}\n");
    assert_at(&e, 3, 16, &["`sum` needs at least one argument"]);
}
