//! Time each generator stage on feature files (fastest of 10 runs each):
//! `cargo run --release -p vs-derive --example stages -- features/*.vs`
//! (`VS_DERIVE_THREADS=1` for the single-threaded times).
use std::time::{Duration, Instant};

fn main() {
    let mut paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        paths.push("features/angle_persp.vs".into());
    }
    let mut total = [Duration::ZERO; 6];
    for path in &paths {
        let src = std::fs::read_to_string(path).expect("readable feature file");
        let mut best = [Duration::MAX; 6];
        let mut bytes = 0;
        for _ in 0..10 {
            let mut t = [Duration::ZERO; 6];
            let mut lap = |i: usize, start: Instant| t[i] = start.elapsed();
            let s = Instant::now();
            let def = vs_derive::dsl::parse_str(&src).expect("valid feature");
            lap(0, s);
            let s = Instant::now();
            let model = vs_derive::model::build(&def).expect("valid feature");
            lap(1, s);
            let s = Instant::now();
            let derived = vs_derive::derive::derive(&model).expect("a small feature");
            lap(2, s);
            let s = Instant::now();
            let c = vs_derive::compile::compile(vs_derive::Analysis { model, derived })
                .expect("valid feature");
            lap(3, s);
            let s = Instant::now();
            let rt = vs_derive::codegen::module::RuntimePath::vs_runtime();
            let code = vs_derive::codegen::module::module_source(&c, Some(&rt));
            lap(4, s);
            bytes = code.len();
            for (b, x) in best.iter_mut().zip(t) {
                *b = (*b).min(x);
            }
        }
        for (a, b) in total.iter_mut().zip(best) {
            *a += b;
        }
        println!("{path}: {} ({bytes} bytes)", show(&best));
    }
    println!("all: {}", show(&total));
}

fn show(t: &[Duration; 6]) -> String {
    let names = ["parse", "evaluate", "derive", "simplify", "emit", "-"];
    let sum: Duration = t.iter().sum();
    let parts: Vec<String> = names
        .iter()
        .zip(t)
        .map(|(n, d)| format!("{n} {:.1}", d.as_secs_f64() * 1e3))
        .collect();
    format!(
        "{} ms = {:.1} ms",
        parts.join(", "),
        sum.as_secs_f64() * 1e3
    )
}
