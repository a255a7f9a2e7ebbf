//! The register-machine evaluator against the compiled functions
//! (`cargo bench -p vs-tests --bench program`): per built-in feature, each of `z_hat`,
//! `a_c`, `dz_dxi`, `y_c`, `w_zeta` compiled (`vs_generated`) and as a
//! `vs_derive::codegen::program::Program` in both designs (`*_match`: one `match` per
//! instruction; `*_runs`: runs of one opcode), and the four tick functions in a row
//! (`tick_*`; `tick_*_fused`: one program for the four, shared subexpressions
//! computed once; `*_wide`: `u32` bounds-checked frame indices instead of the unchecked
//! `u16` frame). Every input goes through `black_box` in both, so the compiled code
//! cannot fold the constant intrinsics. Numbers are in docs/program.md.
use divan::{black_box, Bencher};
use vs_derive::codegen::program::{Design, Program};
use vs_derive::compile::{FunctionKind, Input};

fn main() {
    divan::main();
}

const R: [[f64; 3]; 3] = [[0.0, -0.6, 0.8], [-1.0, 0.0, 0.0], [0.0, -0.8, -0.6]];
const T: [f64; 3] = [0.2, 0.1, 0.9];
const K: [[f64; 3]; 3] = [[820.0, 0.3, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]];

const TICK: [FunctionKind; 4] = [
    FunctionKind::ZHat,
    FunctionKind::AC,
    FunctionKind::DzDxi,
    FunctionKind::YC,
];

/// A program of `kinds` of feature `name` with its input slices, output and registers.
struct Bound {
    p: Program,
    inputs: Vec<Vec<f64>>,
    out: Vec<f64>,
    regs: Vec<f64>,
}

fn bind(
    name: &str,
    kinds: &[FunctionKind],
    (design, wide): (Design, bool),
    x: &dyn Fn(Input) -> Vec<f64>,
) -> Bound {
    let info = vs_generated::feature_info(name).unwrap();
    let c = vs_derive::compile_str(info.source, None).unwrap();
    let p = Program::with_options(&c, kinds, design, wide).unwrap();
    let inputs = p.inputs().iter().map(|&i| x(i)).collect();
    let out = vec![0.0; p.outputs()];
    let regs = p.regs();
    Bound {
        p,
        inputs,
        out,
        regs,
    }
}

fn bench_programs(b: Bencher, progs: Vec<Bound>) {
    let mut ps = Vec::new();
    let mut inputs = Vec::new();
    let mut outs = Vec::new();
    let mut regs = Vec::new();
    for Bound {
        p,
        inputs: i,
        out,
        regs: r,
    } in progs
    {
        ps.push(p);
        inputs.push(i);
        outs.push(out);
        regs.push(r);
    }
    let slices: Vec<Vec<&[f64]>> = inputs
        .iter()
        .map(|v| v.iter().map(|s| s.as_slice()).collect())
        .collect();
    b.bench_local(|| {
        for (((p, x), out), r) in ps.iter().zip(&slices).zip(&mut outs).zip(&mut regs) {
            let _ = p.eval(black_box(x), out, r);
            black_box(&*out);
        }
    });
}

macro_rules! benches {
    ($($f:ident),*) => { $(
        mod $f {
            use super::*;
            use vs_generated::$f as f;
            const M: usize = f::M;

            struct X {
                c: [f64; 3],
                s: [f64; f::MEAS_DIM],
                y: [f64; M],
                dy: [f64; M],
                b: [f64; M],
                th: [f64; f::THETA_DIM],
            }

            fn x() -> X {
                let mut lambda = [0.0; f::LAMBDA_DIM];
                for (i, l) in lambda.iter_mut().enumerate() {
                    *l = 0.3 + 0.17 * i as f64;
                }
                let c = vs_runtime::feature::c_of(&R, &T);
                let o = f::observe(&R, &T, &K, &lambda);
                let mut dy = o.y;
                dy.iter_mut().for_each(|v| *v *= 0.01);
                X { c, s: o.s, y: o.y, dy, b: [1.0; M], th: f::theta_of(&lambda) }
            }

            fn flat(i: Input) -> Vec<f64> {
                let x = x();
                match i {
                    Input::R => R.concat(),
                    Input::T => T.to_vec(),
                    Input::C => x.c.to_vec(),
                    Input::K => K.concat(),
                    Input::Lambda => (0..f::LAMBDA_DIM).map(|i| 0.3 + 0.17 * i as f64).collect(),
                    Input::S => x.s.to_vec(),
                    Input::Y => x.y.to_vec(),
                    Input::Dy => x.dy.to_vec(),
                    Input::B => x.b.to_vec(),
                    Input::Theta => x.th.to_vec(),
                    // homogeneous pixels of the parameters (not benchmarked: no tick uses them)
                    Input::Image => (0..3 * f::N_PARAMS).map(|i| 100.0 + i as f64).collect(),
                }
            }

            fn progs(kinds: &[FunctionKind], design: (Design, bool), fused: bool) -> Vec<Bound> {
                if fused {
                    vec![bind(f::NAME, kinds, design, &flat)]
                } else {
                    kinds.iter().map(|&k| bind(f::NAME, &[k], design, &flat)).collect()
                }
            }

            #[divan::bench]
            fn z_hat_compiled(b: Bencher) {
                let x = x();
                b.bench(|| f::z_hat(black_box(&R), black_box(&x.c), black_box(&K), black_box(&x.s), black_box(&x.th)));
            }
            #[divan::bench]
            fn a_c_compiled(b: Bencher) {
                let x = x();
                b.bench(|| f::a_c(black_box(&R), black_box(&x.c), black_box(&K), black_box(&x.s), black_box(&x.y), black_box(&x.th)));
            }
            #[divan::bench]
            fn dz_dxi_compiled(b: Bencher) {
                let x = x();
                b.bench(|| f::dz_dxi(black_box(&R), black_box(&x.c), black_box(&K), black_box(&x.s), black_box(&x.th)));
            }
            #[divan::bench]
            fn y_c_compiled(b: Bencher) {
                let x = x();
                b.bench(|| f::y_c(black_box(&R), black_box(&x.c), black_box(&K), black_box(&x.s), black_box(&x.y), black_box(&x.dy), black_box(&x.b)));
            }
            #[divan::bench]
            fn w_zeta_compiled(b: Bencher) {
                let x = x();
                b.bench(|| f::w_zeta(black_box(&R), black_box(&x.c), black_box(&K), black_box(&x.s), black_box(&x.y)));
            }
            #[divan::bench]
            fn tick_compiled(b: Bencher) {
                let x = x();
                b.bench(|| {
                    let (r, c, k, s) = (black_box(&R), black_box(&x.c), black_box(&K), black_box(&x.s));
                    let th = black_box(&x.th);
                    (
                        f::z_hat(r, c, k, s, th),
                        f::a_c(r, c, k, s, black_box(&x.y), th),
                        f::dz_dxi(r, c, k, s, th),
                        f::y_c(r, c, k, s, black_box(&x.y), black_box(&x.dy), black_box(&x.b)),
                    )
                });
            }

            #[divan::bench]
            fn z_hat_match(b: Bencher) { bench_programs(b, progs(&[FunctionKind::ZHat], (Design::Match, false), true)) }
            #[divan::bench]
            fn a_c_match(b: Bencher) { bench_programs(b, progs(&[FunctionKind::AC], (Design::Match, false), true)) }
            #[divan::bench]
            fn dz_dxi_match(b: Bencher) { bench_programs(b, progs(&[FunctionKind::DzDxi], (Design::Match, false), true)) }
            #[divan::bench]
            fn y_c_match(b: Bencher) { bench_programs(b, progs(&[FunctionKind::YC], (Design::Match, false), true)) }
            #[divan::bench]
            fn w_zeta_match(b: Bencher) { bench_programs(b, progs(&[FunctionKind::WZeta], (Design::Match, false), true)) }
            #[divan::bench]
            fn tick_match(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Match, false), false)) }
            #[divan::bench]
            fn tick_match_fused(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Match, false), true)) }

            #[divan::bench]
            fn z_hat_runs(b: Bencher) { bench_programs(b, progs(&[FunctionKind::ZHat], (Design::Runs, false), true)) }
            #[divan::bench]
            fn a_c_runs(b: Bencher) { bench_programs(b, progs(&[FunctionKind::AC], (Design::Runs, false), true)) }
            #[divan::bench]
            fn dz_dxi_runs(b: Bencher) { bench_programs(b, progs(&[FunctionKind::DzDxi], (Design::Runs, false), true)) }
            #[divan::bench]
            fn y_c_runs(b: Bencher) { bench_programs(b, progs(&[FunctionKind::YC], (Design::Runs, false), true)) }
            #[divan::bench]
            fn w_zeta_runs(b: Bencher) { bench_programs(b, progs(&[FunctionKind::WZeta], (Design::Runs, false), true)) }
            #[divan::bench]
            fn tick_runs(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Runs, false), false)) }
            #[divan::bench]
            fn tick_runs_fused(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Runs, false), true)) }
            #[divan::bench]
            fn z_hat_levels(b: Bencher) { bench_programs(b, progs(&[FunctionKind::ZHat], (Design::Levels, false), true)) }
            #[divan::bench]
            fn a_c_levels(b: Bencher) { bench_programs(b, progs(&[FunctionKind::AC], (Design::Levels, false), true)) }
            #[divan::bench]
            fn dz_dxi_levels(b: Bencher) { bench_programs(b, progs(&[FunctionKind::DzDxi], (Design::Levels, false), true)) }
            #[divan::bench]
            fn y_c_levels(b: Bencher) { bench_programs(b, progs(&[FunctionKind::YC], (Design::Levels, false), true)) }
            #[divan::bench]
            fn w_zeta_levels(b: Bencher) { bench_programs(b, progs(&[FunctionKind::WZeta], (Design::Levels, false), true)) }
            #[divan::bench]
            fn tick_levels_fused(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Levels, false), true)) }
            #[divan::bench]
            fn tick_runs_fused_wide(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Runs, true), true)) }
            #[divan::bench]
            fn tick_match_fused_wide(b: Bencher) { bench_programs(b, progs(&TICK, (Design::Match, true), true)) }
        }
    )* };
}

vs_generated::for_each_feature!(benches);

/// Loading: `compile_str` of every built-in plus lowering of its five hot functions
/// and the fused tick, in both designs.
#[divan::bench(sample_count = 5)]
fn load_all_builtins(b: Bencher) {
    b.bench(|| {
        for info in vs_generated::FEATURES.iter() {
            let c = vs_derive::compile_str(info.source, None).unwrap();
            for design in [Design::Match, Design::Runs] {
                for k in FunctionKind::ALL {
                    black_box(Program::with_design(&c, &[k], design).unwrap());
                }
                black_box(Program::with_design(&c, &TICK, design).unwrap());
            }
        }
    });
}

/// Lowering alone (no `compile_str`), every built-in, both designs.
#[divan::bench(sample_count = 5)]
fn lower_all_builtins(b: Bencher) {
    let cs: Vec<_> = vs_generated::FEATURES
        .iter()
        .map(|info| vs_derive::compile_str(info.source, None).unwrap())
        .collect();
    b.bench_local(|| {
        for c in &cs {
            for design in [Design::Match, Design::Runs] {
                for k in FunctionKind::ALL {
                    black_box(Program::with_design(c, &[k], design).unwrap());
                }
                black_box(Program::with_design(c, &TICK, design).unwrap());
            }
        }
    });
}
