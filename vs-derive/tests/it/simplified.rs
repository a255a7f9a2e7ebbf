//! The simplified code computes what the unsimplified polynomials do, for
//! every generated function of every built-in feature, at random points.
use std::path::PathBuf;

#[test]
fn simplified_equals_unsimplified_for_all_builtins() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../features");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    // the generator's one seeded RNG (SplitMix64), uniform in [-1, 1)
    let mut rng = <rand_xoshiro::SplitMix64 as rand_core::SeedableRng>::seed_from_u64(0x1234_5678);
    let mut rnd =
        move || (rand_core::Rng::next_u64(&mut rng) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    let mut checked = 0;
    for f in files {
        let src = std::fs::read_to_string(&f).unwrap();
        let c = vs_derive::compile_str(&src, Some(&f)).unwrap();
        for func in &c.functions {
            let Some(polys) = &func.polys else { continue };
            for _ in 0..5 {
                let vals: Vec<f64> = (0..2000).map(|_| rnd()).collect();
                let at = |v: u32| vals[v as usize % vals.len()];
                let got = func.eval(&at);
                for (k, p) in polys.iter().enumerate() {
                    let want = p.eval(&at);
                    let scale: f64 = p
                        .terms()
                        .map(|(m, c)| {
                            m.0.iter().fold(c.to_f64().abs(), |a, &(v, e)| {
                                a * at(v).abs().powi(e as i32)
                            })
                        })
                        .sum();
                    assert!(
                        (got[k] - want).abs() <= 1e-12 * scale.max(1e-300) + 1e-300,
                        "{}::{} output {k}: {} vs {}",
                        c.analysis.model.name,
                        func.name(),
                        got[k],
                        want
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}
