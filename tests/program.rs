//! The register-machine evaluator (`vs_derive::codegen::program::Program`) computes the
//! same bits as the compiled functions of `vs_generated`, for every function of every
//! built-in feature, in both dispatch designs, alone and as one fused tick program, at
//! random inputs (finite, and with NaN / ±∞ / ±0 / huge entries); it never allocates.
#![allow(clippy::type_complexity)] // test tables of closures and buffer tuples
use vs_derive::codegen::program::{Design, Program, ProgramError};
use vs_derive::compile::{Compiled, FunctionKind, Input};
use vs_tests::{allocations, Rng};

/// One random input set, flat (matrices row-major), with every input of any function.
struct Inputs {
    r: [[f64; 3]; 3],
    t: [f64; 3],
    c: [f64; 3],
    k: [[f64; 3]; 3],
    lambda: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
    dy: Vec<f64>,
    b: Vec<f64>,
    theta: Vec<f64>,
    image: Vec<f64>,
}

impl Inputs {
    fn flat(&self, i: Input) -> Vec<f64> {
        match i {
            Input::R => self.r.concat(),
            Input::T => self.t.to_vec(),
            Input::C => self.c.to_vec(),
            Input::K => self.k.concat(),
            Input::Lambda => self.lambda.clone(),
            Input::S => self.s.clone(),
            Input::Y => self.y.clone(),
            Input::Dy => self.dy.clone(),
            Input::B => self.b.clone(),
            Input::Theta => self.theta.clone(),
            Input::Image => self.image.clone(),
        }
    }
}

/// An entry: mostly uniform in [-2, 2), sometimes (with `wild`) a special value.
fn entry(rng: &mut Rng, wild: bool) -> f64 {
    if wild && rng.uniform(0.0, 1.0) < 0.08 {
        let specials = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            1e300,
            -1e300,
            1e-310,
        ];
        return specials[(rng.uniform(0.0, 8.0) as usize).min(7)];
    }
    rng.uniform(-2.0, 2.0)
}

/// The measured signals of a pose and geometry: `(r, t, k, lambda) -> s`.
type SOf = dyn Fn(&[[f64; 3]; 3], &[f64; 3], &[[f64; 3]; 3], &[f64]) -> Vec<f64>;

fn random_inputs(
    rng: &mut Rng,
    dims: (usize, usize, usize, usize, usize),
    wild: bool,
    s_of: &SOf,
) -> Inputs {
    let (m, p, l, ns, np) = dims;
    let mut v = |n: usize| (0..n).map(|_| entry(rng, wild)).collect::<Vec<f64>>();
    let rr = v(9);
    let r = [
        [rr[0], rr[1], rr[2]],
        [rr[3], rr[4], rr[5]],
        [rr[6], rr[7], rr[8]],
    ];
    let t = [v(1)[0], v(1)[0], v(1)[0] + 3.0];
    let c = [v(1)[0], v(1)[0], v(1)[0]];
    let kk = v(5);
    let k = [
        [800.0 + 100.0 * kk[0], kk[1], 320.0 + kk[2]],
        [0.0, 800.0 + 100.0 * kk[3], 240.0 + kk[4]],
        [0.0, 0.0, 1.0],
    ];
    let lambda = v(l);
    // measured signals: half the time as observed (realistic: unit vectors, pixels), else random
    let s = if rng.uniform(0.0, 1.0) < 0.5 {
        s_of(&r, &t, &k, &lambda)
    } else {
        (0..ns).map(|_| entry(rng, wild)).collect()
    };
    let mut v = |n: usize| (0..n).map(|_| entry(rng, wild)).collect::<Vec<f64>>();
    Inputs {
        r,
        t,
        c,
        k,
        lambda,
        s,
        y: v(m),
        dy: v(m),
        b: v(m),
        theta: v(p),
        image: v(3 * np),
    }
}

/// Same bits, or both NaN (the sign and payload of a NaN are not specified).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn check(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: output count");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            same(*g, *w),
            "{what}: output {i}: program {g:e} vs compiled {w:e}"
        );
    }
}

fn run(p: &Program, x: &Inputs, regs: &mut [f64]) -> Vec<f64> {
    let flat: Vec<Vec<f64>> = p.inputs().iter().map(|&i| x.flat(i)).collect();
    let slices: Vec<&[f64]> = flat.iter().map(|v| v.as_slice()).collect();
    let mut out = vec![f64::NAN; p.outputs()];
    p.eval(&slices, &mut out, regs).unwrap();
    out
}

/// Every dispatch design, with `u16` indices into the fixed frame and with `u32`
/// (`wide`) bounds-checked ones.
const DESIGNS: [(Design, bool); 5] = [
    (Design::Match, false),
    (Design::Runs, false),
    (Design::Levels, false),
    (Design::Match, true),
    (Design::Runs, true),
];

const TICK: [FunctionKind; 4] = [
    FunctionKind::ZHat,
    FunctionKind::AC,
    FunctionKind::DzDxi,
    FunctionKind::YC,
];

macro_rules! exact_tests {
    ($($f:ident),*) => {
        /// Per feature: (name, number of compared outputs).
        fn compare_all(samples: usize, wild: bool) -> Vec<(&'static str, usize)> {
            let mut counts = Vec::new();
            $( {
                use vs_generated::$f as f;
                const M: usize = f::M;
                const P: usize = f::THETA_DIM;
                const L: usize = f::LAMBDA_DIM;
                const NS: usize = f::MEAS_DIM;
                const NP: usize = f::N_PARAMS;
                let info = vs_generated::feature_info(f::NAME).unwrap();
                let c: Compiled = vs_derive::compile_str(info.source, None).unwrap();
                let compiled = |kind: FunctionKind, x: &Inputs| -> Vec<f64> {
                    let lam: [f64; L] = x.lambda.clone().try_into().unwrap();
                    let s: [f64; NS] = x.s.clone().try_into().unwrap();
                    let y: [f64; M] = x.y.clone().try_into().unwrap();
                    let dy: [f64; M] = x.dy.clone().try_into().unwrap();
                    let b: [f64; M] = x.b.clone().try_into().unwrap();
                    let th: [f64; P] = x.theta.clone().try_into().unwrap();
                    let (r, t, cc, k) = (&x.r, &x.t, &x.c, &x.k);
                    match kind {
                        FunctionKind::Observe => {
                            let o = f::observe(r, t, k, &lam);
                            let mut v = o.y.to_vec();
                            v.extend(o.s);
                            v.extend(o.z);
                            v.extend(o.points.iter().flatten());
                            v
                        }
                        FunctionKind::ThetaOf => f::theta_of(&lam).to_vec(),
                        FunctionKind::ZHat => f::z_hat(r, cc, k, &s, &th).to_vec(),
                        FunctionKind::AC => f::a_c(r, cc, k, &s, &y, &th).concat(),
                        FunctionKind::DzDxi => f::dz_dxi(r, cc, k, &s, &th).concat(),
                        FunctionKind::YC => f::y_c(r, cc, k, &s, &y, &dy, &b).concat(),
                        FunctionKind::WZeta => {
                            let (w, z) = f::w_zeta(r, cc, k, &s, &y);
                            let mut v = w.concat();
                            v.extend(z);
                            v
                        }
                        // every built-in is an image quantity (tests/image.rs)
                        FunctionKind::FromImage => {
                            let g: [[f64; 3]; NP] = std::array::from_fn(|i| std::array::from_fn(|j| x.image[3 * i + j]));
                            let (y, s) = f::from_image(k, &g);
                            let mut v = y.to_vec();
                            v.extend(s);
                            v
                        }
                    }
                };
                let s_of = |r: &[[f64; 3]; 3], t: &[f64; 3], k: &[[f64; 3]; 3], lam: &[f64]| {
                    let lam: [f64; L] = lam.to_vec().try_into().unwrap();
                    f::observe(r, t, k, &lam).s.to_vec()
                };
                let mut rng = Rng::new(0x5eed ^ (M * 1000 + P) as u64);
                let mut n = 0;
                for (design, wide) in DESIGNS {
                    let kinds: Vec<FunctionKind> = FunctionKind::ALL.into_iter().chain([FunctionKind::FromImage]).collect();
                    let single: Vec<Program> = kinds
                        .iter()
                        .map(|&k| Program::with_options(&c, &[k], design, wide).unwrap())
                        .collect();
                    let tick = Program::with_options(&c, &TICK, design, wide).unwrap();
                    let all = Program::with_options(&c, &FunctionKind::ALL, design, wide).unwrap();
                    let mut regs = vec![0.0; all.regs_len().max(tick.regs_len()) + single.iter().map(|p| p.regs_len()).max().unwrap()];
                    for _ in 0..samples {
                        let x = random_inputs(&mut rng, (M, P, L, NS, NP), wild, &s_of);
                        for (p, &kind) in single.iter().zip(&kinds) {
                            let want = compiled(kind, &x);
                            let got = run(p, &x, &mut regs);
                            check(&format!("{}::{kind} ({design:?}, wide {wide})", f::NAME), &got, &want);
                            n += got.len();
                        }
                        for prog in [&tick, &all] {
                            let got = run(prog, &x, &mut regs);
                            for &kind in prog.kinds() {
                                let want = compiled(kind, &x);
                                let range = prog.output_range(kind).unwrap();
                                check(&format!("{}::{kind} in {:?} ({design:?}, wide {wide})", f::NAME, prog.kinds()), &got[range], &want);
                            }
                        }
                    }
                }
                counts.push((f::NAME, n));
            } )*
            counts
        }
    };
}

vs_generated::for_each_feature!(exact_tests);

#[test]
fn program_equals_compiled_bit_for_bit() {
    let counts = compare_all(60, false);
    assert_eq!(counts.len(), vs_generated::FEATURES.len());
    for (name, n) in counts {
        assert!(n > 60 * 5 * 20, "{name}: only {n} outputs compared");
    }
}

#[test]
fn program_equals_compiled_on_non_finite_and_extreme_inputs() {
    compare_all(40, true);
}

#[test]
fn program_rejects_wrong_slices_without_panicking() {
    let info = vs_generated::feature_info("point").unwrap();
    let c = vs_derive::compile_str(info.source, None).unwrap();
    let p = Program::new(&c, &[FunctionKind::ZHat]).unwrap();
    assert_eq!(
        p.inputs(),
        &[Input::R, Input::C, Input::K, Input::S, Input::Theta]
    );
    let lens: Vec<usize> = p.input_lens().collect();
    let bufs: Vec<Vec<f64>> = lens.iter().map(|&n| vec![1.0; n]).collect();
    let ok: Vec<&[f64]> = bufs.iter().map(|v| v.as_slice()).collect();
    let mut out = vec![7.0; p.outputs()];
    let mut regs = p.regs();
    assert_eq!(
        p.eval(&ok[..4], &mut out, &mut regs),
        Err(ProgramError::InputCount {
            expected: 5,
            got: 4
        })
    );
    let short = vec![1.0; lens[3] + 1];
    let mut bad = ok.clone();
    bad[3] = &short;
    assert!(matches!(
        p.eval(&bad, &mut out, &mut regs),
        Err(ProgramError::InputLen {
            input: Input::S,
            ..
        })
    ));
    assert!(matches!(
        p.eval(&ok, &mut out[1..], &mut regs),
        Err(ProgramError::OutputLen { .. })
    ));
    let n = regs.len();
    assert!(matches!(
        p.eval(&ok, &mut out, &mut regs[..n - 1]),
        Err(ProgramError::RegsLen { .. })
    ));
    assert!(out.iter().all(|&v| v == 7.0), "out untouched on error");
    // the outputs split over slices whose lengths do not add up: an error, nothing written
    let (mut o1, mut o2) = (vec![7.0; 1], vec![7.0; p.outputs()]);
    assert!(matches!(
        p.eval_into(&ok, &mut [&mut o1, &mut o2], &mut regs),
        Err(ProgramError::OutputLen { .. })
    ));
    assert!(
        o1.iter().chain(&o2).all(|&v| v == 7.0),
        "outs untouched on error"
    );
    assert!(matches!(
        p.eval_in(&ok[..4], &mut regs),
        Err(ProgramError::InputCount { .. })
    ));
    p.eval(&ok, &mut out, &mut regs).unwrap();
    assert!(out.iter().all(|v| v.is_finite()));
    // eval_in (the outputs in the frame) and eval_into (split) give eval's outputs
    assert_eq!(p.eval_in(&ok, &mut regs).unwrap(), &out[..]);
    let (mut o1, mut o2) = (vec![0.0; 1], vec![0.0; p.outputs() - 1]);
    p.eval_into(&ok, &mut [&mut o1, &mut o2], &mut regs)
        .unwrap();
    assert_eq!([o1, o2].concat(), out);
    assert_eq!(p.regs_len(), vs_derive::codegen::program::FRAME16);
    let w = Program::with_options(&c, &[FunctionKind::ZHat], Design::Runs, true).unwrap();
    assert!(w.regs_len() < 100, "{}", w.regs_len());
    let mut wregs = w.regs();
    let mut wout = vec![0.0; w.outputs()];
    let n = wregs.len();
    assert!(matches!(
        w.eval(&ok, &mut wout, &mut wregs[..n - 1]),
        Err(ProgramError::RegsLen { .. })
    ));
    w.eval(&ok, &mut wout, &mut wregs).unwrap();
    assert_eq!(wout, out);
}

#[test]
fn program_eval_does_not_allocate() {
    let mut progs = Vec::new();
    for info in vs_generated::FEATURES.iter() {
        let c = vs_derive::compile_str(info.source, None).unwrap();
        for (design, wide) in DESIGNS {
            for &k in &FunctionKind::ALL {
                progs.push(Program::with_options(&c, &[k], design, wide).unwrap());
            }
            progs.push(Program::with_options(&c, &TICK, design, wide).unwrap());
        }
    }
    let inputs: Vec<Vec<Vec<f64>>> = progs
        .iter()
        .map(|p| p.input_lens().map(|n| vec![0.5; n]).collect())
        .collect();
    let slices: Vec<Vec<&[f64]>> = inputs
        .iter()
        .map(|v| v.iter().map(|x| x.as_slice()).collect())
        .collect();
    let mut outs: Vec<Vec<f64>> = progs.iter().map(|p| vec![0.0; p.outputs()]).collect();
    let mut regs: Vec<Vec<f64>> = progs.iter().map(|p| p.regs()).collect();
    let before = allocations();
    for (((p, x), out), r) in progs
        .iter()
        .zip(&slices)
        .zip(outs.iter_mut())
        .zip(regs.iter_mut())
    {
        p.eval(x, out, r).unwrap();
        let half = out.len() / 2;
        let (a, b) = out.split_at_mut(half);
        p.eval_into(x, &mut [a, b], r).unwrap();
        std::hint::black_box(p.eval_in(x, r).unwrap());
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "Program::eval allocated {} times",
        after - before
    );
    std::hint::black_box(&outs);
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > after, "{}", v.capacity());
}

/// Instruction counts (printed with `--nocapture`, summarized in docs/program.md): fusion
/// and the shared tick program do their job, and every frame is small.
#[test]
fn program_stats_of_the_builtins() {
    println!(
        "feature function instructions fused flops dispatches(match) dispatches(runs) consts frame"
    );
    for info in vs_generated::FEATURES.iter() {
        let c = vs_derive::compile_str(info.source, None).unwrap();
        let mut kinds: Vec<(String, Vec<FunctionKind>)> = FunctionKind::ALL
            .iter()
            .map(|&k| (k.to_string(), vec![k]))
            .collect();
        kinds.push(("tick".into(), TICK.to_vec()));
        let mut tick_sum = 0;
        for (name, ks) in kinds {
            let m = Program::with_design(&c, &ks, Design::Match)
                .unwrap()
                .stats();
            let r = Program::with_design(&c, &ks, Design::Runs).unwrap().stats();
            assert_eq!(m.instructions, r.instructions);
            assert!(
                m.frame <= 1 << 16,
                "{}::{name}: frame {}",
                info.name,
                m.frame
            );
            println!(
                "{} {name} {} {} {} {} {} {} {}/{}",
                info.name,
                m.instructions,
                m.fused,
                m.flops,
                m.dispatches,
                r.dispatches,
                m.constants,
                m.frame,
                r.frame
            );
            if TICK.iter().any(|k| k.to_string() == name) {
                tick_sum += m.instructions;
            }
            if name == "tick" {
                // one program for the four never needs more instructions than four
                assert!(
                    m.instructions <= tick_sum,
                    "{}: {} > {tick_sum}",
                    info.name,
                    m.instructions
                );
            }
        }
    }
}

/// Loading a feature for the evaluator (`compile_str` and lowering its seven functions
/// and the tick program) is fast in the profile `cargo run` and `cargo test` use
/// (vs-derive at opt-level 2): the target is < 1 s for all nine built-ins (docs/program.md
/// has the measurements); the bound here is loose so that a loaded machine does not fail it.
#[test]
fn loading_every_builtin_is_fast() {
    let t = std::time::Instant::now();
    let mut lowering = std::time::Duration::ZERO;
    for info in vs_generated::FEATURES.iter() {
        let c = vs_derive::compile_str(info.source, None).unwrap();
        let t1 = std::time::Instant::now();
        for &k in &FunctionKind::ALL {
            std::hint::black_box(Program::new(&c, &[k]).unwrap());
        }
        std::hint::black_box(Program::new(&c, &TICK).unwrap());
        lowering += t1.elapsed();
    }
    let dt = t.elapsed();
    println!("compile_str + lowering, all built-ins: {dt:?}, of which lowering {lowering:?}");
    assert!(dt.as_secs_f64() < 5.0, "{dt:?}");
}
