use super::{Strategy as S, *};
use crate::expr::Node;
use crate::poly::{Mono, Rat, Var};
use proptest::prelude::{any, prop, prop_assert, proptest, ProptestConfig, Strategy};

/// A small deterministic RNG for inputs without proptest: SplitMix64 from the
/// state given (the generator's one seeded RNG, `rand_xoshiro`).
struct Rng(rand_xoshiro::SplitMix64);
impl Rng {
    fn new(seed: u64) -> Rng {
        use rand_core::SeedableRng;
        Rng(rand_xoshiro::SplitMix64::from_seed(seed.to_le_bytes()))
    }
    fn next(&mut self) -> u64 {
        rand_core::Rng::next_u64(&mut self.0)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn f64(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_poly(rng: &mut Rng, terms: usize, nvars: u32, maxdeg: u32) -> Poly {
    let mut p = Poly::zero();
    for _ in 0..terms {
        let deg = rng.below(maxdeg as u64 + 1) as u32;
        let mut m = Mono::one();
        for _ in 0..deg {
            m = m.mul(&Mono::var(rng.below(nvars as u64) as Var));
        }
        let num = rng.below(7) as i128 - 3;
        let den = [1, 1, 1, 2, 3][rng.below(5) as usize];
        p.add_term(m, Rat::new(if num == 0 { 1 } else { num }, den));
    }
    p
}

fn values(seed: u64) -> impl Fn(Var) -> f64 {
    move |v: Var| {
        let mut r = Rng::new(seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        r.next();
        0.5 + r.f64() // in [0.5, 1.5): no catastrophic cancellation by sign
    }
}

fn check_eval(polys: &[Poly], dag: &Dag, roots: &[NodeId], seed: u64) {
    let val = values(seed);
    let got = dag.eval(roots, &val);
    for (k, p) in polys.iter().enumerate() {
        let want = p.eval(&val);
        // scale: the sum of absolute term values bounds the rounding error
        let scale: f64 = p
            .terms()
            .map(|(m, c)| {
                m.0.iter().fold(c.to_f64().abs(), |a, &(v, e)| {
                    a * val(v).abs().powi(e as i32)
                })
            })
            .sum::<f64>()
            .max(1e-300);
        assert!(
            (got[k] - want).abs() <= 1e-12 * scale,
            "output {k}: {} vs {} (scale {scale})",
            got[k],
            want
        );
    }
}

fn arb_poly() -> impl Strategy<Value = Poly> {
    let term = (
        -4i128..=4,
        prop::sample::select(vec![1i128, 1, 2, 3, 4]),
        prop::collection::vec((0u32..12, 1u32..4), 0..5),
    );
    prop::collection::vec(term, 0..40).prop_map(|ts| {
        let mut p = Poly::zero();
        for (n, d, vs) in ts {
            let mut m = Mono::one();
            for (v, e) in vs {
                m = m.mul(&Mono(vec![(v, e)]));
            }
            p.add_term(m, Rat::new(n, d));
        }
        p
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn simplify_evaluates_like_the_polynomials(polys in prop::collection::vec(arb_poly(), 1..6), seed in any::<u64>()) {
        let (d, r) = simplify(&polys);
        check_eval(&polys, &d, &r, seed);
        for s in [S::Greedy, S::SumOfProducts, S::Best] {
            let (d, r) = lower_all_with(&polys, s);
            check_eval(&polys, &d, &r, seed);
        }
    }

    #[test]
    fn egg_never_makes_it_worse(polys in prop::collection::vec(arb_poly(), 1..6)) {
        let (d, r) = lower_all(&polys);
        let (d2, r2, _) = rewrite(&d, &r, &EggConfig::default());
        prop_assert!(d2.ops(&r2).total() <= d.ops(&r).total());
        check_eval(&polys, &d2, &r2, 7);
    }
}

#[test]
fn random_large_polynomials_evaluate_correctly() {
    let mut rng = Rng::new(42);
    let polys: Vec<Poly> = (0..8)
        .map(|k| random_poly(&mut rng, 50 + 100 * k, 30, 6))
        .collect();
    let (d, r) = simplify(&polys);
    for seed in 0..5 {
        check_eval(&polys, &d, &r, seed);
    }
}

#[test]
fn workload_evaluates_correctly_and_egg_does_not_hurt() {
    for (name, polys) in testdata::workload() {
        let (d, r, rep) = simplify_with(&polys, &Config::default());
        check_eval(&polys, &d, &r, 3);
        assert!(rep.rewritten.total() <= rep.lowered.total(), "{name}");
        assert_eq!(d.ops(&r), rep.final_, "{name}");
        assert!(
            rep.final_.total() <= rep.rewritten.total()
                && rep.rewritten.total() <= rep.folded.total()
        );
        assert!(
            rep.folded.total() <= rep.factored.total()
                && rep.factored.total() <= rep.lowered.total()
        );
    }
}

#[test]
fn deterministic() {
    let mut rng = Rng::new(7);
    let polys: Vec<Poly> = (0..6).map(|_| random_poly(&mut rng, 60, 10, 5)).collect();
    let work: Vec<Poly> = testdata::workload()
        .into_iter()
        .flat_map(|(_, p)| p)
        .take(200)
        .collect();
    for input in [&polys, &work] {
        let (d1, r1) = simplify(input);
        let (d2, r2) = simplify(input);
        // `Dag`'s own Debug prints its (randomly ordered) index map: compare the nodes.
        assert_eq!(format!("{:?}", d1.nodes()), format!("{:?}", d2.nodes()));
        assert_eq!(r1, r2);
    }
}

#[test]
fn horner_beats_sum_of_products() {
    let mut rng = Rng::new(11);
    let mut cases: Vec<Vec<Poly>> = (0..20)
        .map(|k| vec![random_poly(&mut rng, 5 + 10 * k, 8, 5)])
        .collect();
    cases.extend(testdata::workload().into_iter().map(|(_, p)| p));
    for polys in cases {
        let (dg, rg) = lower_all_with(&polys, S::Greedy);
        let (ds, rs) = lower_all_with(&polys, S::SumOfProducts);
        let (db, rb) = lower_all_with(&polys, S::Best);
        let (g, s, b) = (
            dg.ops(&rg).total(),
            ds.ops(&rs).total(),
            db.ops(&rb).total(),
        );
        assert!(g <= s, "greedy {g} > sum of products {s}");
        // `Best` chooses per output by marginal cost, which is myopic
        assert!(b <= s && 50 * b <= 51 * g, "best {b}, greedy {g}");
        assert!(s <= naive_ops(&polys).total());
    }
}

#[test]
fn horner_small_examples() {
    let v = Poly::var;
    // x² + 2xy + y² + x + y: x(x + 2y + 1) + y(y + 1): 7 ops, naive 8
    let p =
        &(&(&v(0).pow(2) + &v(0).mul(&v(1)).scale(Rat::int(2))) + &v(1).pow(2)) + &(&v(0) + &v(1));
    let (d, r) = lower_all_with(std::slice::from_ref(&p), S::Greedy);
    assert_eq!(naive_ops(std::slice::from_ref(&p)).total(), 8);
    assert!(d.ops(&r).total() <= 7, "{:?}", d.nodes());
    // a − b and b − a share one sum
    let q = [&v(0) - &v(1), &v(1) - &v(0)];
    let (d, r) = simplify(&q);
    assert_eq!(d.ops(&r).total(), 1);
    assert!(matches!(d.node(r[1]), Node::Neg(_)) || matches!(d.node(r[0]), Node::Neg(_)));
    // content and monomial gcd: 6x²y + 4xy² = 4xy(3/2 x + y)
    let s = &v(0).pow(2).mul(&v(1)).scale(Rat::int(6)) + &v(0).mul(&v(1).pow(2)).scale(Rat::int(4));
    let (d, r) = simplify(std::slice::from_ref(&s));
    assert_eq!(d.ops(&r).total(), 5, "{:?}", d.nodes());
    check_eval(std::slice::from_ref(&s), &d, &r, 1);
    // powers as products, x⁴ = x²·x²
    let (d, r) = simplify(&[v(0).pow(4)]);
    assert_eq!(d.ops(&r).total(), 2);
    // zero and constants
    let (d, r) = simplify(&[Poly::zero(), Poly::constant(Rat::new(-3, 2))]);
    assert_eq!(d.eval(&r, &|_| 0.0), vec![0.0, -1.5]);
}

#[test]
fn egg_factors_shared_cofactors() {
    // x·(a+b) + y·(a+b): Horner shares (a+b), egg turns it into (a+b)·(x+y)
    let v = Poly::var;
    let s = &v(2) + &v(3);
    let p = &v(0).mul(&s) + &v(1).mul(&s);
    let polys = [p, s];
    let (d, r) = lower_all_with(&polys, S::Greedy);
    let before = d.ops(&r).total();
    let (d2, r2, st) = rewrite(&d, &r, &EggConfig::default());
    assert!(
        d2.ops(&r2).total() < before,
        "{before} {:?} {st:?}",
        d2.nodes()
    );
    check_eval(&polys, &d2, &r2, 5);
}

#[test]
fn lower_into_an_existing_dag() {
    let v = Poly::var;
    let mut d = Dag::new();
    let x = d.input(0);
    let p = &v(0).mul(&v(1)) + &v(0).mul(&v(2));
    let a = lower(&mut d, &p);
    let b = lower(&mut d, &p.neg());
    assert!(x < a);
    assert_eq!(d.node(b), &Node::Neg(a));
    check_eval(&[p.clone(), p.neg()], &d, &[a, b], 2);
}

#[test]
fn json_format() {
    let p = &Poly::var(3).pow(2).scale(Rat::new(-1, 2)) + &Poly::constant(Rat::int(5));
    assert_eq!(
        to_json(&[p.clone(), Poly::zero()]),
        "[[[5,1,[]],[-1,2,[[3,2]]]],[]]"
    );
    let big = Poly::var(0).scale(Rat::int(-(1i128 << 100)));
    assert_eq!(
        to_json(&[big]),
        "[[[-1267650600228229401496703205376,1,[[0,1]]]]]"
    );
    let f = function_json("a\"b", &[p], None);
    assert_eq!(
        f,
        "{\"name\":\"a\\\"b\",\"outputs\":[[[5,1,[]],[-1,2,[[3,2]]]]]}"
    );
}

/// Prints op counts per pipeline stage and timings on the test workload.
/// `cargo test --release -p vs-derive measure -- --ignored --nocapture`
#[test]
#[ignore]
fn measure() {
    use std::time::Instant;
    let work = testdata::workload();
    let mut tot = [0usize; 9];
    println!(
        "{:<22} {:>5} {:>7} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "function",
        "outs",
        "terms",
        "naive",
        "sop+sh",
        "horner",
        "horn+sh",
        "best",
        "factor",
        "egg",
        "final"
    );
    let t_all = Instant::now();
    let mut t_lower = 0.0;
    let mut t_egg = 0.0;
    let mut t_factor = 0.0;
    let mut stats = EggStats::default();
    for (name, polys) in &work {
        let terms: usize = polys.iter().map(|p| p.len()).sum();
        let naive = naive_ops(polys).total();
        let (d, r) = lower_all_with(polys, S::SumOfProducts);
        let sop = d.ops(&r).total();
        // Horner without sharing across outputs
        let horner: usize = polys
            .iter()
            .map(|p| {
                let (d, r) = lower_all_with(std::slice::from_ref(p), S::Greedy);
                d.ops(&r).total()
            })
            .sum();
        let (d, r) = lower_all_with(polys, S::Greedy);
        let hs = d.ops(&r).total();
        let t = Instant::now();
        let (d, r) = lower_all_with(polys, S::Best);
        t_lower += t.elapsed().as_secs_f64();
        let best = d.ops(&r).total();
        let t = Instant::now();
        let (d, r) = factor(&d, &r);
        let (d, r) = fold_neg(&d, &r);
        t_factor += t.elapsed().as_secs_f64();
        let fac = d.ops(&r).total();
        let t = Instant::now();
        let (d, r, st) = rewrite(&d, &r, &EggConfig::default());
        t_egg += t.elapsed().as_secs_f64();
        let egg = d.ops(&r).total();
        let (d, r) = fold_neg(&d, &r);
        let fin = d.ops(&r).total();
        stats.regions += st.regions;
        stats.candidates += st.candidates;
        stats.runs += st.runs;
        stats.improved += st.improved;
        stats.saved += st.saved;
        for (k, x) in [polys.len(), terms, naive, sop, horner, hs, best, fac, egg]
            .into_iter()
            .enumerate()
        {
            tot[k] += x;
        }
        println!(
            "{:<22} {:>5} {:>7} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
            name,
            polys.len(),
            terms,
            naive,
            sop,
            horner,
            hs,
            best,
            fac,
            egg,
            fin
        );
    }
    println!(
        "{:<22} {:>5} {:>7} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "TOTAL", tot[0], tot[1], tot[2], tot[3], tot[4], tot[5], tot[6], tot[7], tot[8]
    );
    println!("egg: {stats:?}");
    println!(
        "lower (Best) {t_lower:.3}s, factor+fold {t_factor:.3}s, egg {t_egg:.3}s, whole measurement {:.3}s",
        t_all.elapsed().as_secs_f64()
    );
    // a big random input for timing: 300 polynomials, up to 10^4 terms
    let mut rng = Rng::new(5);
    let polys: Vec<Poly> = (0..300)
        .map(|k| random_poly(&mut rng, if k % 30 == 0 { 10_000 } else { 300 }, 150, 8))
        .collect();
    let terms: usize = polys.iter().map(|p| p.len()).sum();
    let t = Instant::now();
    let (d, r) = lower_all(&polys);
    let tl = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (d1, r1) = factor(&d, &r);
    let tf = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (d2, r2, st) = rewrite(&d1, &r1, &EggConfig::default());
    let te = t.elapsed().as_secs_f64();
    println!(
        "random: {} polys, {terms} terms: naive {}, lowered {} in {tl:.3}s, factor {} in {tf:.3}s, egg {} in {te:.3}s ({st:?})",
        polys.len(),
        naive_ops(&polys).total(),
        d.ops(&r).total(),
        d1.ops(&r1).total(),
        d2.ops(&r2).total()
    );
    let t = Instant::now();
    let (_, _, rep) = simplify_with(&polys, &Config::default());
    println!(
        "random, whole pipeline: {:.3}s, {rep:?}",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let (_, _, rep) = simplify_with(
        &polys,
        &Config {
            strategy: S::Greedy,
            ..Config::default()
        },
    );
    println!(
        "random, whole pipeline with greedy only: {:.3}s, final {}",
        t.elapsed().as_secs_f64(),
        rep.final_.total()
    );
}

/// Egg's limits against the savings, after lowering and [`factor`].
/// `cargo test --release -p vs-derive tune_egg -- --ignored --nocapture`
#[test]
#[ignore]
fn tune_egg() {
    use std::time::Instant;
    let work = testdata::workload();
    let lowered: Vec<(Dag, Vec<NodeId>)> = work
        .iter()
        .map(|(_, p)| {
            let (d, r) = lower_all(p);
            let (d, r) = factor(&d, &r);
            fold_neg(&d, &r)
        })
        .collect();
    let base: usize = lowered.iter().map(|(d, r)| d.ops(r).total()).sum();
    println!("base {base}");
    for (mr, nl, il, ex) in [
        (12, 4000, 8, false),
        (6, 2000, 6, true),
        (8, 2000, 6, true),
        (8, 4000, 8, true),
        (12, 4000, 8, true),
        (12, 10000, 10, true),
        (16, 10000, 10, true),
    ] {
        let cfg = EggConfig {
            max_region: mr,
            node_limit: nl,
            iter_limit: il,
            expand: ex,
        };
        let t = Instant::now();
        let mut tot = 0;
        let mut st = EggStats::default();
        for (d, r) in &lowered {
            let (d2, r2, s) = rewrite(d, r, &cfg);
            tot += d2.ops(&r2).total();
            st.runs += s.runs;
            st.candidates += s.candidates;
            st.improved += s.improved;
        }
        println!(
            "{cfg:?}: {tot} ({} saved) in {:.3}s, {st:?}",
            base - tot,
            t.elapsed().as_secs_f64()
        );
    }
}

/// Op counts per stage on the built-in feature files (`features/*.vs`).
/// `cargo test --release -p vs-derive measure_builtins -- --ignored --nocapture`
/// Set `VS_DUMP_JSON=path` to also write the input of `bench/sympy_compare.py`.
#[test]
#[ignore]
fn measure_builtins() {
    use std::time::Instant;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../features");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("features/")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    let mut json = Vec::new();
    let mut tot = [0usize; 8];
    let mut time = [0f64; 2];
    let mut egg_only = [0usize; 2];
    println!(
        "{:<24} {:>5} {:>6} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "function",
        "outs",
        "terms",
        "naive",
        "sop+sh",
        "horner",
        "horn+sh",
        "best",
        "factor",
        "egg"
    );
    for f in files {
        let src = std::fs::read_to_string(&f).expect("read");
        let Ok(c) = crate::compile_str(&src, Some(&f)) else {
            continue;
        };
        for func in &c.functions {
            let Some(polys) = &func.polys else { continue };
            let name = format!("{}::{}", c.analysis.model.name, func.name());
            let terms: usize = polys.iter().map(|p| p.len()).sum();
            let naive = naive_ops(polys).total();
            let (d, r) = lower_all_with(polys, S::SumOfProducts);
            let sop = d.ops(&r).total();
            let horner: usize = polys
                .iter()
                .map(|p| {
                    let (d, r) = lower_all_with(std::slice::from_ref(p), S::Greedy);
                    d.ops(&r).total()
                })
                .sum();
            let (d, r) = lower_all_with(polys, S::Greedy);
            let hs = d.ops(&r).total();
            let t = Instant::now();
            let (_, _, rep) = simplify_with(
                polys,
                &Config {
                    egg: None,
                    ..Config::default()
                },
            );
            time[0] += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (_, _, full) = simplify_with(polys, &Config::default());
            time[1] += t.elapsed().as_secs_f64();
            let (_, _, no_factor) = simplify_with(
                polys,
                &Config {
                    factor: false,
                    ..Config::default()
                },
            );
            egg_only[0] += no_factor.folded.total();
            egg_only[1] += no_factor.final_.total();
            let row = [
                polys.len(),
                terms,
                naive,
                sop,
                horner,
                hs,
                rep.lowered.total(),
                rep.final_.total(),
            ];
            for (k, x) in row.into_iter().enumerate() {
                tot[k] += x;
            }
            println!(
                "{:<24} {:>5} {:>6} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
                name,
                row[0],
                row[1],
                row[2],
                row[3],
                row[4],
                row[5],
                row[6],
                row[7],
                full.final_.total()
            );
            json.push(function_json(&name, polys, Some(full.final_)));
        }
    }
    println!(
        "{:<24} {:>5} {:>6} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "TOTAL", tot[0], tot[1], tot[2], tot[3], tot[4], tot[5], tot[6], tot[7]
    );
    println!(
        "simplify without egg {:.3}s, with egg {:.3}s (all functions)",
        time[0], time[1]
    );
    println!(
        "without `factor`: {} before egg, {} after",
        egg_only[0], egg_only[1]
    );
    if let Ok(path) = std::env::var("VS_DUMP_JSON") {
        std::fs::write(&path, format!("[{}]\n", json.join(",\n"))).expect("write json");
        println!("wrote {path}");
    }
}
