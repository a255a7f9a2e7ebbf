//! Bounds that keep generation finite and on the stack, whatever the input.
//!
//! * **Stack.** `syn` parses and drops expressions recursively and the
//!   interpreter walks them recursively, so a deeply nested expression could
//!   overflow the stack of a user's `build.rs` (a crash, not an error). Two
//!   defences: (1) before `syn` sees the tokens, [`check_tokens`] rejects more
//!   than [`MAX_NESTING`] nested brackets or a run of more than
//!   [`MAX_PREFIX_RUN`] operator characters (`- - - x`), and after parsing
//!   [`check_depth`] rejects expressions nested more than [`MAX_NESTING`] deep
//!   (a chain `a + b + c + …` is *not* nesting: the interpreter folds it in a
//!   loop, so a sum of any number of terms is fine); each with its location and
//!   what to do. (2) Every entry point ([`crate::analyze_str`],
//!   [`crate::compile_str`], [`crate::generate_str`], [`crate::Builder`]) runs
//!   on a stack of at least [`STACK_SIZE`] ([`with_stack`], `stacker`), for
//!   what stays recursive: `syn`'s parser and the drop of a long chain's
//!   left-deep tree.
//! * **Size.** A polynomial product that could exceed
//!   [`crate::poly::MAX_TERMS`] terms, and a simplified function of more than
//!   [`crate::compile::MAX_DAG_NODES`] nodes, stop generation with an error
//!   naming the DSL item (or the feature and function) and the size reached.
//! * **Exact arithmetic.** Coefficients are exact `i128` rationals, checked:
//!   an overflow is an error at the DSL item (or stage) where it happened,
//!   never a wrong coefficient ([`crate::poly::Trouble`]).
use crate::dsl::span_of;
use crate::error::{Error, Result};
use proc_macro2::{TokenStream, TokenTree};
use syn::Expr;

/// Deepest bracket or expression nesting accepted (the built-in features nest
/// at most 6 deep).
pub const MAX_NESTING: usize = 256;

/// Longest run of consecutive operator characters accepted (`- - - x`); the
/// built-ins have at most 1.
pub const MAX_PREFIX_RUN: usize = 64;

/// Stack the generator runs on (bytes; reserved, used as needed).
pub const STACK_SIZE: usize = 256 << 20;

/// Run `f` with at least [`STACK_SIZE`] / 2 of stack left (on a fresh
/// [`STACK_SIZE`] segment if the current stack has less).
pub fn with_stack<T>(f: impl FnOnce() -> T) -> T {
    stacker::maybe_grow(STACK_SIZE / 2, STACK_SIZE, f)
}

/// Worker threads [`parallel_map`] uses: the `VS_DERIVE_THREADS` environment variable
/// if it is a positive integer (1: everything on the calling thread), else the
/// machine's available parallelism.
pub fn threads() -> usize {
    std::env::var("VS_DERIVE_THREADS")
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// `jobs.map(f)`, in the jobs' order, computed on up to [`threads`] threads (each
/// with a [`STACK_SIZE`] stack) that take the next job as they finish one: put the
/// longest jobs first. Each result depends on its job only, so the output is the
/// same as the sequential map's. Falls back to the calling thread when one thread
/// is asked for or a thread cannot be started.
///
/// A `parallel_map` inside a job runs on its job's thread (the outer one already
/// keeps every thread busy).
pub fn parallel_map<T: Send, R: Send>(jobs: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
    use std::sync::Mutex;
    thread_local! {
        static IN_JOB: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }
    let n = threads().min(jobs.len());
    if n <= 1 || IN_JOB.with(|j| j.get()) {
        return jobs.into_iter().map(f).collect();
    }
    let count = jobs.len();
    let queue = Mutex::new(jobs.into_iter().enumerate());
    let results = Mutex::new(Vec::new());
    let work = || {
        let outer = IN_JOB.with(|j| j.replace(true));
        loop {
            let next = queue.lock().map(|mut q| q.next()).ok().flatten();
            let Some((i, job)) = next else { break };
            let r = f(job);
            if let Ok(mut out) = results.lock() {
                out.push((i, r));
            }
        }
        IN_JOB.with(|j| j.set(outer));
    };
    std::thread::scope(|s| {
        for _ in 1..n {
            // a worker that cannot start leaves its jobs to the others
            let _ = std::thread::Builder::new()
                .stack_size(STACK_SIZE)
                .spawn_scoped(s, work);
        }
        with_stack(work);
    });
    let mut out = results.into_inner().unwrap_or_else(|e| e.into_inner());
    // (a job that panics panics the scope above: every job has its result here)
    assert_eq!(out.len(), count, "one result per job");
    out.sort_by_key(|(i, _)| *i);
    out.into_iter().map(|(_, r)| r).collect()
}

/// Run one recursive step of the interpreter with at least 1 MiB of stack,
/// growing it by 64 MiB segments when needed.
pub fn recursion<T>(f: impl FnOnce() -> T) -> T {
    stacker::maybe_grow(1 << 20, 64 << 20, f)
}

/// Reject token streams `syn` would recurse too deeply on: more than
/// [`MAX_NESTING`] nested brackets, or a run of more than [`MAX_PREFIX_RUN`]
/// operator characters. Iterative (its own stack).
pub fn check_tokens(tokens: &TokenStream) -> Result<()> {
    let mut stack: Vec<proc_macro2::token_stream::IntoIter> = vec![tokens.clone().into_iter()];
    let mut run = 0usize;
    while let Some(top) = stack.last_mut() {
        let Some(tt) = top.next() else {
            stack.pop();
            continue;
        };
        match tt {
            TokenTree::Group(g) => {
                run = 0;
                if stack.len() > MAX_NESTING {
                    return Err(Error::at(
                        g.span_open(),
                        format!("brackets nested more than {MAX_NESTING} deep"),
                    )
                    .help("split the expression into `let` items, each a few levels deep"));
                }
                stack.push(g.stream().into_iter());
            }
            TokenTree::Punct(p) => {
                run += 1;
                if run > MAX_PREFIX_RUN {
                    return Err(Error::at(
                        p.span(),
                        format!("more than {MAX_PREFIX_RUN} operator characters in a row"),
                    )
                    .help("write the operators once (e.g. `-x` instead of `- - x`), or split the expression into `let` items"));
                }
            }
            _ => run = 0,
        }
    }
    Ok(())
}

/// Reject expressions nested more than [`MAX_NESTING`] deep (not counting the
/// left operand of a binary operator: chains are evaluated in a loop).
/// Iterative (its own stack).
pub fn check_depth(def: &crate::dsl::FeatureDef) -> Result<()> {
    use crate::dsl::Item;
    for item in &def.items {
        let e = match item {
            Item::Param { .. } => continue,
            Item::Measured { expr, .. } | Item::Let { expr, .. } | Item::Output { expr, .. } => {
                expr
            }
        };
        let mut stack: Vec<(&Expr, usize)> = vec![(e, 0)];
        while let Some((e, d)) = stack.pop() {
            if d > MAX_NESTING {
                return Err(Error::at(
                    span_of(e),
                    format!("expression nested more than {MAX_NESTING} deep"),
                )
                .help("split the expression into `let` items, each a few levels deep"));
            }
            match e {
                Expr::Binary(b) => {
                    stack.push((&b.left, d));
                    stack.push((&b.right, d + 1));
                }
                Expr::Paren(p) => stack.push((&p.expr, d + 1)),
                Expr::Group(g) => stack.push((&g.expr, d + 1)),
                Expr::Unary(u) => stack.push((&u.expr, d + 1)),
                Expr::Field(f) => stack.push((&f.base, d + 1)),
                Expr::Index(i) => {
                    stack.push((&i.expr, d + 1));
                    stack.push((&i.index, d + 1));
                }
                Expr::Array(a) => stack.extend(a.elems.iter().map(|x| (x, d + 1))),
                Expr::Call(c) => {
                    stack.push((&c.func, d + 1));
                    stack.extend(c.args.iter().map(|x| (x, d + 1)));
                }
                Expr::MethodCall(m) => {
                    stack.push((&m.receiver, d + 1));
                    stack.extend(m.args.iter().map(|x| (x, d + 1)));
                }
                Expr::Range(r) => {
                    stack.extend(r.start.iter().map(|x| (&**x, d + 1)));
                    stack.extend(r.end.iter().map(|x| (&**x, d + 1)));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_map_keeps_the_jobs_order_and_runs_nested_maps_in_place() {
        // uneven jobs, so that the workers finish out of order
        let jobs: Vec<u64> = (0..40).map(|i| (i * 7919) % 23).collect();
        let f = |n: u64| -> (u64, Vec<u64>) {
            let inner = parallel_map((0..n).collect(), |k| k * k);
            (
                (0..n * 2000).fold(n, |a, k| a.wrapping_mul(31).wrapping_add(k)),
                inner,
            )
        };
        let want: Vec<(u64, Vec<u64>)> = jobs.iter().map(|&n| f(n)).collect();
        assert_eq!(parallel_map(jobs, f), want);
        assert!(parallel_map(Vec::<u8>::new(), |x| x).is_empty());
    }
}
