//! Print the generated module of a feature file (no runtime trait):
//! `cargo run -p vs-derive --example gen -- features/point.vs`.
fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: gen FEATURE.vs");
        std::process::exit(2);
    };
    let src = match std::fs::read_to_string(&path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot read {path}: {e}");
            std::process::exit(1);
        }
    };
    match vs_derive::generate_str(&src, Some(std::path::Path::new(&path)), None) {
        Ok(code) => print!("{code}"),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
