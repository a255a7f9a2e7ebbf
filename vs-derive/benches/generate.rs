//! Generation speed: parse + expand + derive + simplify + emit, per built-in
//! feature, for all of them one after the other (`all_builtins`) and as the build
//! script generates them (`builder_all`) (`cargo bench -p vs-derive`).
use std::path::PathBuf;

fn sources() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../features");
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "vs"))
        .map(|p| {
            (
                p.file_stem().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 10)]
fn all_builtins(b: divan::Bencher) {
    let srcs = sources();
    b.bench(|| {
        for (_, s) in &srcs {
            divan::black_box(vs_derive::generate_str(s, None, Some("::vs_runtime")).unwrap());
        }
    });
}

/// What vs-generated's build script does: one `Builder` over `features/`, the files on
/// worker threads (`VS_DERIVE_THREADS=1`: one thread, for the CPU time).
#[divan::bench(sample_count = 10)]
fn builder_all(b: divan::Bencher) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../features");
    b.bench(|| {
        let builder = vs_derive::Builder::new()
            .feature_dir(&dir)
            .runtime_crate("::vs_runtime")
            .quiet();
        divan::black_box(builder.generate().unwrap().source.len())
    });
}

/// Every `features/*.vs` (the same list the registry of vs-generated is built from).
fn names() -> Vec<String> {
    sources().into_iter().map(|(n, _)| n).collect()
}

#[divan::bench(args = names(), sample_count = 10)]
#[allow(clippy::ptr_arg)] // divan passes a reference to each argument
fn feature(b: divan::Bencher, name: &String) {
    let src = sources().into_iter().find(|(n, _)| n == name).unwrap().1;
    b.bench(|| {
        divan::black_box(vs_derive::generate_str(&src, None, Some("::vs_runtime")).unwrap())
    });
}
