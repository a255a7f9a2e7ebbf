//! Tape → formatted Rust.
//!
//! The live part of a [`Tape`] is converted to the feature pipeline's hash-consed
//! [`Dag`] and written by its emitter ([`vs_derive::codegen::body::emit`]: `let`
//! temporaries for shared nodes, single-use nodes inlined). The forward dynamics (the
//! simulator's plant) is also written in a fused form
//! ([`vs_derive::codegen::body::emit_fused`]: sums as chains, every sum or difference
//! of a product a `madd(a, b, c)`, `msub` or `nmadd`, i.e. `f64::mul_add`), and
//! `forward_dynamics` runs that form where the CPU has FMA: on aarch64 and in x86-64
//! builds with the `fma` target feature by `cfg`, in other x86-64 builds by a run-time
//! check (`is_x86_feature_detected!`) that calls a `#[target_feature(enable = "fma")]`
//! copy, the only `unsafe` of the module. The DAG's constants are exact rationals, which a URDF's
//! `f64` numbers (and the products folded from them) are not, so every `f64`
//! constant becomes an input of the DAG whose "name" is its literal, printed with
//! `{:?}` (shortest form that round-trips exactly); a negative constant is the
//! negation of its magnitude. `sin(q_i)` and `cos(q_i)` are inputs too, bound by one
//! `sin_cos` per joint at the top of the function.

use std::collections::HashMap;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use super::trace::{Leaf, Op, Tape, X};
use vs_derive::codegen::body;
use vs_derive::expr::{Dag, Node, NodeId, Ops};
use vs_derive::poly::{Rat, Var};

/// One output component of a generated function.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Part {
    Scalar,
    Vector(usize),
    Matrix(usize, usize),
}

impl Part {
    fn len(self) -> usize {
        match self {
            Part::Scalar => 1,
            Part::Vector(n) => n,
            Part::Matrix(r, c) => r * c,
        }
    }
}

/// Which arguments a function takes, in order (`q`, `qd`, `tau`, `armature`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Args {
    pub qd: bool,
    pub tau: bool,
    pub armature: bool,
}

/// Which forms of a function are emitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Form {
    /// The plain form only (products and sums).
    Plain,
    /// The plain form (`NAME_plain`), the fused one (`NAME_fused`, multiply-adds) and
    /// `NAME`, which runs the fused form where the CPU has FMA: for the simulator's
    /// plant, four calls per RK4 step.
    AlsoFused,
}

/// How a function with several parts returns them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Ret {
    /// One part as itself, several as a tuple.
    Plain,
    /// `RowsPose { rotation, translation }` of the runtime crate (parts: `R`, `t`).
    Pose,
    /// `PoseJacobian { pose, jacobian }` (parts: `R`, `t`, `J`).
    PoseJacobian,
    /// `KinematicsAndGravity { pose, jacobian, gravity_torque }` (parts: `R`, `t`,
    /// `J`, `g`).
    KinematicsAndGravity,
}

/// A traced function ready to emit.
pub(crate) struct Traced {
    pub name: &'static str,
    pub doc: String,
    pub args: Args,
    pub parts: Vec<Part>,
    /// The named struct of the runtime crate the parts are returned in (a tuple
    /// without a runtime crate path).
    pub ret: Ret,
    pub form: Form,
    pub tape: Tape,
    pub roots: Vec<X>,
}

/// An `f64` literal token (handles the sign).
pub(crate) fn lit(x: f64) -> TokenStream {
    let s = format!("{:?}", x.abs());
    let l: Literal = s
        .parse()
        .unwrap_or_else(|_| Literal::f64_unsuffixed(x.abs()));
    if x.is_sign_negative() && x != 0.0 {
        quote! { -#l }
    } else {
        quote! { #l }
    }
}

fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

/// The function's tokens and its operation counts (`Ops`, number of `sin_cos`). With
/// `runtime` (the runtime crate's path) a pose function returns the runtime's named
/// struct ([`Traced::ret`]); without it, a tuple of the same parts in the same order.
/// Either way the arithmetic is the same.
pub(crate) fn function(
    f: &Traced,
    n: usize,
    runtime: Option<&syn::Path>,
    dispatch: bool,
) -> (TokenStream, Ops, usize) {
    let ops = f.tape.ops();
    // Live nodes.
    let mut live = vec![false; ops.len()];
    for r in &f.roots {
        live[r.0 as usize] = true;
    }
    for id in (0..ops.len()).rev() {
        if !live[id] {
            continue;
        }
        match ops[id] {
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => {
                live[a as usize] = true;
                live[b as usize] = true;
            }
            Op::Neg(a) => live[a as usize] = true,
            Op::Input(_) | Op::Const(_) => {}
        }
    }
    // Convert to a Dag.
    let mut dag = Dag::new();
    let mut map: Vec<NodeId> = vec![usize::MAX; ops.len()];
    let mut consts: Vec<f64> = Vec::new();
    let mut const_var: HashMap<u64, Var> = HashMap::new();
    let mut trig = vec![(false, false); n];
    let base = 6 * n;
    for id in 0..ops.len() {
        if !live[id] {
            continue;
        }
        let m = |i: u32| map[i as usize];
        map[id] = match ops[id] {
            Op::Input(l) => {
                let v = match l {
                    Leaf::Q(i) => i,
                    Leaf::Qd(i) => n + i,
                    Leaf::Tau(i) => 2 * n + i,
                    Leaf::Sin(i) => {
                        trig[i].0 = true;
                        3 * n + i
                    }
                    Leaf::Cos(i) => {
                        trig[i].1 = true;
                        4 * n + i
                    }
                    Leaf::Armature(i) => 5 * n + i,
                };
                dag.input(v as Var)
            }
            Op::Const(bits) => {
                let c = f64::from_bits(bits);
                if c == 0.0 {
                    dag.constant(Rat::int(0))
                } else {
                    let mag = c.abs();
                    let v = *const_var.entry(mag.to_bits()).or_insert_with(|| {
                        consts.push(mag);
                        (base + consts.len() - 1) as Var
                    });
                    let x = dag.input(v);
                    if c < 0.0 {
                        dag.add(Node::Neg(x))
                    } else {
                        x
                    }
                }
            }
            Op::Add(a, b) => dag.add(Node::Add(vec![m(a), m(b)])),
            Op::Sub(a, b) => dag.add(Node::Sub(m(a), m(b))),
            Op::Mul(a, b) => dag.add(Node::Mul(vec![m(a), m(b)])),
            Op::Div(a, b) => dag.add(Node::Div(m(a), m(b))),
            Op::Neg(a) => dag.add(Node::Neg(m(a))),
        };
    }
    let roots: Vec<NodeId> = f.roots.iter().map(|r| map[r.0 as usize]).collect();
    let counts = dag.ops(&roots);
    let input = |v: Var| -> TokenStream {
        let v = v as usize;
        let (k, i) = (v / n.max(1), v % n.max(1));
        if v >= base {
            lit(consts[v - base])
        } else {
            let ii = idx(i);
            match k {
                0 => quote! { q[#ii] },
                1 => quote! { qd[#ii] },
                2 => quote! { tau[#ii] },
                3 => {
                    let s = format_ident!("s{}", i);
                    quote! { #s }
                }
                5 => quote! { armature[#ii] },
                _ => {
                    let c = format_ident!("c{}", i);
                    quote! { #c }
                }
            }
        }
    };
    let (lets, exprs) = body::emit(&dag, &roots, &input);
    // the forward dynamics (the simulator's plant, four calls per RK4 step) also in a
    // form for targets with FMA: sums as chains of multiply-adds (body::emit_fused);
    // the plain form stays the one for targets without (balanced sums, no helper)
    let fused = (f.form == Form::AlsoFused).then(|| body::emit_fused(&dag, &roots, &input));
    // one `sin_cos` per joint angle used; the fused form calls `sin_cos_fused`
    let trig_lets = |sc: TokenStream| -> Vec<TokenStream> {
        let mut lets = Vec::new();
        for (i, &(s, c)) in trig.iter().enumerate() {
            let (si, ci, ii) = (format_ident!("s{}", i), format_ident!("c{}", i), idx(i));
            lets.push(match (s, c) {
                (true, true) => quote! { let (#si, #ci) = #sc(q[#ii]); },
                (true, false) => quote! { let #si = #sc(q[#ii]).0; },
                (false, true) => quote! { let #ci = #sc(q[#ii]).1; },
                (false, false) => continue,
            });
        }
        lets
    };
    let sincos = trig.iter().filter(|&&(s, c)| s || c).count();
    // Outputs.
    let outputs = |exprs: Vec<TokenStream>| -> (TokenStream, TokenStream) {
        let mut it = exprs.into_iter();
        let mut parts_ts = Vec::new();
        let mut types = Vec::new();
        for p in &f.parts {
            let mut take = |k: usize| -> Vec<TokenStream> {
                (0..k)
                    .map(|_| it.next().expect("one expression per root"))
                    .collect()
            };
            match *p {
                Part::Scalar => {
                    let e = take(1).remove(0);
                    parts_ts.push(e);
                    types.push(quote! { f64 });
                }
                Part::Vector(k) => {
                    let es = take(k);
                    parts_ts.push(quote! { [#(#es),*] });
                    let kk = idx(k);
                    types.push(quote! { [f64; #kk] });
                }
                Part::Matrix(r, c) => {
                    let rows: Vec<TokenStream> = (0..r)
                        .map(|_| {
                            let es = take(c);
                            quote! { [#(#es),*] }
                        })
                        .collect();
                    parts_ts.push(quote! { [#(#rows),*] });
                    let (rr, cc) = (idx(r), idx(c));
                    types.push(quote! { [[f64; #cc]; #rr] });
                }
            }
        }
        debug_assert_eq!(
            f.parts.iter().map(|p| p.len()).sum::<usize>(),
            f.roots.len()
        );
        let nn = idx(n);
        let (ret_ty, ret) = match (runtime, f.ret, parts_ts.as_slice()) {
            (_, Ret::Plain, [p]) => (types.remove(0), p.clone()),
            (Some(rt), Ret::Pose, [r, t]) => (
                quote! { #rt::robot::RowsPose },
                quote! { #rt::robot::RowsPose { rotation: #r, translation: #t } },
            ),
            (Some(rt), Ret::PoseJacobian, [r, t, j]) => (
                quote! { #rt::robot::PoseJacobian<#nn> },
                quote! {
                    #rt::robot::PoseJacobian {
                        pose: #rt::robot::RowsPose { rotation: #r, translation: #t },
                        jacobian: #j,
                    }
                },
            ),
            (Some(rt), Ret::KinematicsAndGravity, [r, t, j, g]) => (
                quote! { #rt::robot::KinematicsAndGravity<#nn> },
                quote! {
                    #rt::robot::KinematicsAndGravity {
                        pose: #rt::robot::RowsPose { rotation: #r, translation: #t },
                        jacobian: #j,
                        gravity_torque: #g,
                    }
                },
            ),
            _ => (quote! { (#(#types),*) }, quote! { (#(#parts_ts),*) }),
        };
        (ret_ty, ret)
    };
    let (ret_ty, ret) = outputs(exprs);
    let nn = idx(n);
    let arg_names: Vec<proc_macro2::Ident> = [
        ("q", true),
        ("qd", f.args.qd),
        ("tau", f.args.tau),
        ("armature", f.args.armature),
    ]
    .into_iter()
    .filter(|&(_, on)| on)
    .map(|(a, _)| format_ident!("{a}"))
    .collect();
    let args: Vec<TokenStream> = arg_names
        .iter()
        .map(|a| quote! { #a: &[f64; #nn] })
        .collect();
    let name = format_ident!("{}", f.name);
    let doc = format!(
        "{}\n\nOperations: {} additions, {} multiplications, {} divisions, {} `sin_cos`.",
        f.doc, counts.add, counts.mul, counts.div, sincos
    );
    let ts = match fused {
        None => {
            let docs = doc_attrs(&doc, false);
            let trig_lets = trig_lets(quote! { sin_cos });
            quote! {
            #(#docs)*
            pub fn #name(#(#args),*) -> #ret_ty {
                #(#trig_lets)*
                #(#lets)*
                #ret
            }
            }
        }
        Some((flets, fexprs)) => {
            let (plets, ftrig) = (
                trig_lets(quote! { sin_cos }),
                trig_lets(quote! { sin_cos_fused }),
            );
            let (_, fret) = outputs(fexprs);
            let (pname, fname, xname) = (
                format_ident!("{}_plain", f.name),
                format_ident!("{}_fused", f.name),
                format_ident!("{}_fma", f.name),
            );
            let pdocs = doc_attrs(
                &format!(
                    "`{}` in the plain form: products and sums.\n\n{doc}",
                    f.name
                ),
                false,
            );
            let fdocs = doc_attrs(
                &format!(
                    "`{}` in the fused form: the same operations, each sum of a product \
                     one `madd`/\n`msub`/`nmadd` (`f64::mul_add`), sums as chains. One \
                     FMA instruction each only\nwhere it is compiled with the `fma` target \
                     feature (or on aarch64): elsewhere a\nlibm call each (correct, slow).\n\n{doc}",
                    f.name
                ),
                false,
            );
            // `forward_dynamics` runs the fused form where the build has FMA, else the
            // plain one, and with `dispatch`, on x86-64 the fused form compiled for FMA
            // where the CPU has it (chosen at run time: the one `unsafe` call)
            let when = if dispatch {
                format!(
                    "CPU has the instruction: always on aarch64 and in\nan x86-64 build \
                     with the `fma` target feature, chosen at run time otherwise\n\
                     (`is_x86_feature_detected!`, a cached flag); the plain form \
                     (`{n}_plain`)\nwhere it has not. The two agree within about 1e-13 \
                     relative, not bit for bit.",
                    n = f.name
                )
            } else {
                format!(
                    "build has the instruction (aarch64, x86-64 with the\n`fma` target \
                     feature), the plain form (`{n}_plain`) elsewhere: no run-time choice\n\
                     and no `unsafe` (generated with `--no-unsafe`). The two agree within \
                     about 1e-13\nrelative, not bit for bit.",
                    n = f.name
                )
            };
            let ddocs = doc_attrs(
                &format!(
                    "{doc}\n\nThe fused form (`{n}_fused`: the same operations, each sum of a \
                     product one\nfused multiply-add) where the {when}",
                    n = f.name
                ),
                false,
            );
            let (allow, run_time, fma_copy) = if dispatch {
                (
                    Some(quote! { #[allow(unsafe_code)] }),
                    Some(quote! {
                        #[cfg(all(target_arch = "x86_64", not(target_feature = "fma")))]
                        if ::std::is_x86_feature_detected!("fma") {
                            return unsafe { #xname(#(#arg_names),*) };
                        }
                    }),
                    Some(quote! {
                        /// The fused form compiled with the `fma` target feature, for x86-64
                        /// builds without it. Called only after `is_x86_feature_detected!("fma")`
                        /// returned true: that check is what makes the `unsafe` call sound.
                        #[cfg(all(target_arch = "x86_64", not(target_feature = "fma")))]
                        #[target_feature(enable = "fma")]
                        fn #xname(#(#args),*) -> #ret_ty {
                            #fname(#(#arg_names),*)
                        }
                    }),
                )
            } else {
                (None, None, None)
            };
            let dispatcher = quote! {
                #(#ddocs)*
                #allow
                pub fn #name(#(#args),*) -> #ret_ty {
                    #[cfg(any(target_feature = "fma", target_arch = "aarch64"))]
                    return #fname(#(#arg_names),*);
                    #run_time
                    #[cfg(not(any(target_feature = "fma", target_arch = "aarch64")))]
                    return #pname(#(#arg_names),*);
                }
            };
            quote! {
                #dispatcher
                #(#pdocs)*
                pub fn #pname(#(#args),*) -> #ret_ty {
                    #(#plets)*
                    #(#lets)*
                    #ret
                }
                #(#fdocs)*
                #[inline(always)]
                pub fn #fname(#(#args),*) -> #ret_ty {
                    #(#ftrig)*
                    #(#flets)*
                    #fret
                }
                #fma_copy
            }
        }
    };
    (ts, counts, sincos)
}

/// `#[doc = " line"]` (or `#![doc]`) per line of `text`.
pub(crate) fn doc_attrs(text: &str, inner: bool) -> Vec<TokenStream> {
    text.lines()
        .map(|l| {
            let l = if l.is_empty() {
                String::new()
            } else {
                format!(" {l}")
            };
            if inner {
                quote! { #![doc = #l] }
            } else {
                quote! { #[doc = #l] }
            }
        })
        .collect()
}

/// The module's `sin_cos` helper: fdlibm's kernels after a Cody–Waite reduction by
/// π/2 in three parts, rounding by the 1.5·2⁵² trick, no libm call (about twice as
/// fast as `f64::sin_cos` here); `f64::sin_cos` for |x| ≥ 1e6 and non-finite x. Its
/// products and sums are the module's `mad`/`nmad` (the same values as before without
/// FMA, in the same order as fdlibm's; in a build with FMA one rounding fewer each),
/// and in `sin_cos_fused` (for the fused forms) `madd`/`nmadd`.
pub(crate) fn sin_cos_helper() -> TokenStream {
    quote! {
        /// `(sin x, cos x)` within about 1 ulp (checked against `f64::sin_cos`): the
        /// kernels of fdlibm after a three-part Cody–Waite reduction by π/2 for
        /// |x| < 1e6, without a libm call; `f64::sin_cos` otherwise.
        #[inline(always)]
        pub fn sin_cos(x: f64) -> (f64, f64) {
            sin_cos_with::<false>(x)
        }
        /// `sin_cos` with its products and sums fused (`madd`, `nmadd`): for the fused
        /// forms, which run only where the code has the FMA instruction.
        #[inline(always)]
        pub fn sin_cos_fused(x: f64) -> (f64, f64) {
            sin_cos_with::<true>(x)
        }
        /// The kernels of `sin_cos` (`FUSED`: by `madd`/`nmadd`, else `mad`/`nmad`).
        #[inline(always)]
        fn sin_cos_with<const FUSED: bool>(x: f64) -> (f64, f64) {
            let ma = |a: f64, b: f64, c: f64| if FUSED { madd(a, b, c) } else { mad(a, b, c) };
            let nma = |a: f64, b: f64, c: f64| if FUSED { nmadd(a, b, c) } else { nmad(a, b, c) };
            const INV_PIO2: f64 = 0.6366197723675814;
            const PIO2_1: f64 = 1.5707963267341256;
            const PIO2_2: f64 = 6.077100506303966e-11;
            const PIO2_3: f64 = 2.0222662487111665e-21;
            const S1: f64 = -0.16666666666666632;
            const S2: f64 = 0.00833333333332249;
            const S3: f64 = -0.0001984126982985795;
            const S4: f64 = 2.7557313707070068e-6;
            const S5: f64 = -2.5050760253406863e-8;
            const S6: f64 = 1.58969099521155e-10;
            const C1: f64 = 0.0416666666666666;
            const C2: f64 = -0.001388888888887411;
            const C3: f64 = 2.480158728947673e-5;
            const C4: f64 = -2.7557314351390663e-7;
            const C5: f64 = 2.087572321298175e-9;
            const C6: f64 = -1.1359647557788195e-11;
            const ROUND: f64 = 6755399441055744.0;
            if !(x.abs() < 1.0e6) {
                return x.sin_cos();
            }
            if x == 0.0 {
                return (x, 1.0);
            }
            // n = round(x · 2/π); its low bits are in the mantissa of `big`.
            let big = ma(x, INV_PIO2, ROUND);
            let quadrant = big.to_bits() & 3;
            let n = big - ROUND;
            let r = nma(n, PIO2_3, nma(n, PIO2_2, nma(n, PIO2_1, x)));
            let z = r * r;
            let w = z * z;
            let sp = ma(z * w, ma(z, S6, S5), ma(z, ma(z, S4, S3), S2));
            let s = ma(r * z, ma(z, sp, S1), r);
            let cr = ma(
                z,
                ma(z, ma(z, C3, C2), C1),
                w * w * ma(z, ma(z, C6, C5), C4),
            );
            let hz = 0.5 * z;
            let one_hz = 1.0 - hz;
            let c = one_hz + ma(z, cr, (1.0 - one_hz) - hz);
            // Quadrant without branches (it changes from call to call): odd quadrants
            // swap sin and cos, then the signs of sin (quadrants 2, 3) and cos (1, 2).
            let swap = (quadrant & 1).wrapping_neg();
            let (sb, cb) = (s.to_bits(), c.to_bits());
            let a = (sb & !swap) | (cb & swap);
            let b = (cb & !swap) | (sb & swap);
            (
                f64::from_bits(a ^ ((quadrant >> 1) << 63)),
                f64::from_bits(b ^ ((((quadrant + 1) >> 1) & 1) << 63)),
            )
        }
    }
}
