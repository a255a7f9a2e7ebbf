//! insta snapshots of every built-in feature's generated code and of its
//! readable algebra summary. A change in the generator shows up here as a
//! diff to review; CI (`CI=true`) fails on any unreviewed change. Features whose
//! default (reduced) parameterization differs from the raw monomials are
//! snapshotted in both forms (`*_raw_*`).
use std::path::PathBuf;

/// The generated module (and summary) of one built-in feature, snapshotted under the
/// names `snapshots__<name>_{code,summary}` (and `_raw_` for the raw form where the
/// default, reduced one differs).
fn check(name: &str) {
    let info = vs_generated::feature_info(name).expect("a registry name");
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(info.file);
    let src = std::fs::read_to_string(&path).unwrap();
    let c = vs_derive::compile_str(&src, Some(&path)).unwrap_or_else(|e| panic!("{e}"));
    let rt = Some(vs_derive::codegen::module::RuntimePath::vs_runtime());
    // the code as `prettyplease` prints its tokens: a change in the generated code shows
    // here, a change in its layout only (codegen::layout) does not (see `layout` below)
    let code = |c: &vs_derive::compile::Compiled| {
        let tokens = vs_derive::codegen::module::module_tokens(c, rt.as_ref());
        prettyplease::unparse(&syn::parse2(tokens).expect("the generated module parses"))
    };
    insta::with_settings!({ prepend_module_to_snapshot => false }, {
        insta::assert_snapshot!(format!("snapshots__{name}_code"), code(&c));
        insta::assert_snapshot!(format!("snapshots__{name}_summary"), vs_derive::report::summary(&c));
        // the raw form too where the default (reduced) one differs from it
        if c.analysis.derived.reduction.is_some() {
            let raw =
                vs_derive::compile_str_with(&src, Some(&path), vs_derive::Parameterization::Raw)
                    .unwrap_or_else(|e| panic!("{e}"));
            assert!(raw.analysis.derived.reduction.is_none());
            insta::assert_snapshot!(format!("snapshots__{name}_raw_code"), code(&raw));
            insta::assert_snapshot!(
                format!("snapshots__{name}_raw_summary"),
                vs_derive::report::summary(&raw)
            );
        }
    });
}

/// One test per built-in feature (a failure names its feature).
macro_rules! snapshot_tests {
    ($($name:ident),*) => {
        $(
            #[test]
            fn $name() {
                check(stringify!($name));
            }
        )*
    };
}
vs_generated::for_each_feature!(snapshot_tests);

/// Every snapshot file belongs to a built-in feature (none left behind by a rename).
#[test]
fn no_orphan_snapshots() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("snapshots");
    for e in std::fs::read_dir(dir).unwrap() {
        let f = e.unwrap().file_name().into_string().unwrap();
        let Some(stem) = f
            .strip_prefix("snapshots__")
            .and_then(|f| f.strip_suffix(".snap"))
        else {
            continue;
        };
        let base = stem
            .strip_suffix("_code")
            .or_else(|| stem.strip_suffix("_summary"))
            .or_else(|| stem.strip_suffix("_source"))
            .unwrap_or(stem);
        let base = base.strip_suffix("_raw").unwrap_or(base);
        assert!(
            vs_generated::feature_info(base).is_some(),
            "orphan snapshot {f}"
        );
    }
}

/// The text a user gets (`vs gen`, build scripts), as laid out by `codegen::layout`,
/// for one feature; the `_code` snapshots hold the code itself, for every feature.
#[test]
fn layout_of_the_generated_source() {
    let info = vs_generated::feature_info("angle").expect("a registry name");
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(info.file);
    let src = std::fs::read_to_string(&path).unwrap();
    let c = vs_derive::compile_str(&src, Some(&path)).unwrap_or_else(|e| panic!("{e}"));
    let rt = vs_derive::codegen::module::RuntimePath::vs_runtime();
    let source = vs_derive::codegen::module::module_source(&c, Some(&rt));
    // code lines stay within the margin unless a single token is longer
    for l in source
        .lines()
        .filter(|l| !l.trim_start().starts_with("///"))
    {
        assert!(
            l.chars().count() <= vs_derive::codegen::layout::MARGIN || !l.trim().contains(' '),
            "{l}"
        );
    }
    insta::with_settings!({ prepend_module_to_snapshot => false }, {
        insta::assert_snapshot!("snapshots__angle_source", source);
    });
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
