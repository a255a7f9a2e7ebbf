//! Time each generator stage on one feature file:
//! `cargo run --release -p vs-derive --example stages -- features/angle_persp.vs`.
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "features/angle_persp.vs".into());
    let src = std::fs::read_to_string(&path).expect("readable feature file");
    let t = Instant::now();
    let def = vs_derive::dsl::parse_str(&src).expect("valid feature");
    let t_parse = t.elapsed();
    let t = Instant::now();
    let model = vs_derive::model::build(&def).expect("valid feature");
    let t_model = t.elapsed();
    let t = Instant::now();
    let derived = vs_derive::derive::derive(&model).expect("a small feature");
    let t_derive = t.elapsed();
    let t = Instant::now();
    let c =
        vs_derive::compile::compile(vs_derive::Analysis { model, derived }).expect("valid feature");
    let t_simplify = t.elapsed();
    let t = Instant::now();
    let rt = Some(vs_derive::codegen::module::RuntimePath::vs_runtime());
    let tokens = vs_derive::codegen::module::module_tokens(&c, rt.as_ref());
    let t_emit = t.elapsed();
    let t = Instant::now();
    let code = vs_derive::codegen::module::format_file(tokens);
    let t_format = t.elapsed();
    println!(
        "{path}: parse {t_parse:?}, evaluate {t_model:?}, derive {t_derive:?}, simplify {t_simplify:?}, emit {t_emit:?}, format {t_format:?} ({} bytes)",
        code.len()
    );
}
