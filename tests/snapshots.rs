//! insta snapshots of every built-in feature's generated code and of its
//! readable algebra summary. A change in the generator shows up here as a
//! diff to review; CI (`CI=true`) fails on any unreviewed change. Features whose
//! default (reduced) parameterization differs from the raw monomials are
//! snapshotted in both forms (`*_raw_*`).
use std::path::PathBuf;

fn features() -> Vec<(String, PathBuf)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../features");
    let mut v: Vec<(String, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "vs"))
        .map(|p| (p.file_stem().unwrap().to_string_lossy().into_owned(), p))
        .collect();
    v.sort();
    v
}

#[test]
fn generated_code_and_summaries() {
    let fs = features();
    assert!(
        fs.len() >= 9,
        "expected the built-in features, found {}",
        fs.len()
    );
    for (name, path) in fs {
        let src = std::fs::read_to_string(&path).unwrap();
        let c = vs_derive::compile_str(&src, Some(&path)).unwrap_or_else(|e| panic!("{e}"));
        let rt = Some(vs_derive::codegen::module::RuntimePath::vs_runtime());
        let code = vs_derive::codegen::module::format_file(
            vs_derive::codegen::module::module_tokens(&c, rt.as_ref()),
        );
        insta::assert_snapshot!(format!("{name}_code"), code);
        insta::assert_snapshot!(format!("{name}_summary"), vs_derive::report::summary(&c));
        // the raw form too where the default (reduced) one differs from it
        if c.analysis.derived.reduction.is_some() {
            let raw =
                vs_derive::compile_str_with(&src, Some(&path), vs_derive::Parameterization::Raw)
                    .unwrap_or_else(|e| panic!("{e}"));
            assert!(raw.analysis.derived.reduction.is_none());
            let code = vs_derive::codegen::module::format_file(
                vs_derive::codegen::module::module_tokens(&raw, rt.as_ref()),
            );
            insta::assert_snapshot!(format!("{name}_raw_code"), code);
            insta::assert_snapshot!(
                format!("{name}_raw_summary"),
                vs_derive::report::summary(&raw)
            );
        }
    }
}

/// Generation is deterministic: two runs give byte-identical output.
#[test]
fn generation_is_deterministic() {
    let b = vs_derive::Builder::new()
        .feature_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../features"))
        .runtime_crate("::vs_runtime")
        .quiet();
    let a = b.generate().unwrap().source;
    let c = b.generate().unwrap().source;
    assert_eq!(a, c);
}
