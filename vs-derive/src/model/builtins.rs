//! The DSL's built-in functions (the table in [`super`]'s docs): camera
//! coordinates, projections, vector and matrix products, image measurements.
use super::algebra::Algebra;
use super::env::{s_of, Env, Frame, Mode, Val};
use crate::dsl::ParamKind;
use crate::error::{Error, Result};
use crate::poly::Rat;
use crate::symbols::Sym;
use proc_macro2::Span;
use syn::BinOp;

impl<A: Algebra> Env<'_, A> {
    pub(super) fn k_matrix(&mut self, inv: bool) -> Vec<Vec<A::S>> {
        (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| {
                        if i > j {
                            self.alg.constant(Rat::ZERO)
                        } else if i == 2 {
                            self.alg.constant(Rat::ONE)
                        } else if inv {
                            self.alg.sym(Sym::Kinv(i, j))
                        } else {
                            self.alg.sym(Sym::K(i, j))
                        }
                    })
                    .collect()
            })
            .collect()
    }

    pub(super) fn rot_t_times(&mut self, v: &[A::S]) -> Vec<A::S> {
        // Rᵀ v: component i = Σ_j R[j][i] v_j
        (0..3)
            .map(|i| {
                let mut acc = self.zero();
                for (j, vj) in v.iter().enumerate() {
                    let r = self.alg.sym(Sym::R(j, i));
                    let t = self.alg.mul(&r, vj);
                    acc = self.alg.add(&acc, &t);
                }
                acc
            })
            .collect()
    }

    pub(super) fn cross(&mut self, a: &[A::S], b: &[A::S]) -> Vec<A::S> {
        let c = |s: &mut Self, i: usize, j: usize| {
            let x = s.alg.mul(&a[i], &b[j]);
            let y = s.alg.mul(&a[j], &b[i]);
            s.alg.sub(&x, &y)
        };
        vec![c(self, 1, 2), c(self, 2, 0), c(self, 0, 1)]
    }

    pub(super) fn dot(&mut self, a: &[A::S], b: &[A::S]) -> A::S {
        let mut acc = self.zero();
        for (x, y) in a.iter().zip(b) {
            let t = self.alg.mul(x, y);
            acc = self.alg.add(&acc, &t);
        }
        acc
    }

    pub(super) fn matvec(&mut self, m: &[Vec<A::S>], v: &[A::S]) -> Vec<A::S> {
        m.iter().map(|row| self.dot(row, v)).collect()
    }

    /// Camera coordinates of a parameter.
    pub(super) fn cam(&mut self, i: usize) -> Vec<A::S> {
        let kind = self.params[i].kind;
        let lam = self.param_vec(i);
        let syms_t: Vec<A::S> = (0..3).map(|k| self.alg.sym(Sym::T(k))).collect();
        match kind {
            ParamKind::Point => match self.frame {
                Frame::Symbolic => {
                    let rx = self.rot_t_times(&lam);
                    (0..3)
                        .map(|k| {
                            let c = self.alg.sym(Sym::C(k));
                            self.alg.sub(&rx[k], &c)
                        })
                        .collect()
                }
                Frame::Numeric => {
                    let d: Vec<A::S> = (0..3).map(|k| self.alg.sub(&lam[k], &syms_t[k])).collect();
                    self.rot_t_times(&d)
                }
            },
            ParamKind::Direction => self.rot_t_times(&lam),
            ParamKind::Line => {
                let uc = self.rot_t_times(&lam[..3]);
                let mc = match self.frame {
                    Frame::Symbolic => {
                        let rm = self.rot_t_times(&lam[3..]);
                        let c: Vec<A::S> = (0..3).map(|k| self.alg.sym(Sym::C(k))).collect();
                        let cxu = self.cross(&c, &uc);
                        (0..3)
                            .map(|k| self.alg.sub(&rm[k], &cxu[k]))
                            .collect::<Vec<_>>()
                    }
                    Frame::Numeric => {
                        let txu = self.cross(&syms_t, &lam[..3]);
                        let d: Vec<A::S> =
                            (0..3).map(|k| self.alg.sub(&lam[3 + k], &txu[k])).collect();
                        self.rot_t_times(&d)
                    }
                };
                uc.into_iter().chain(mc).collect()
            }
        }
    }

    pub(super) fn param_arg(
        &self,
        v: &Val<A::S>,
        span: Span,
        f: &str,
        kinds: &[ParamKind],
    ) -> Result<usize> {
        match v {
            Val::Param(i) if kinds.contains(&self.params[*i].kind) => Ok(*i),
            Val::Param(i) => Err(Error::at(
                span,
                format!(
                    "`{f}` needs a parameter of kind {}, but `{}` is a {}",
                    kinds
                        .iter()
                        .map(|k| format!("`{}`", k.name()))
                        .collect::<Vec<_>>()
                        .join(" or "),
                    self.params[*i].name,
                    self.params[*i].kind.name()
                ),
            )),
            other => Err(Error::at(
                span,
                format!(
                    "`{f}` needs a geometric parameter (declared with `param`), found {}",
                    other.describe()
                ),
            )),
        }
    }

    pub(super) fn measured_only(&self, f: &str, span: Span) -> Result<()> {
        if self.mode == Mode::Measured {
            Ok(())
        } else if matches!(f, "norm" | "normalize" | "sqrt") {
            // polynomial algebra reports the real reason; numeric observe must agree
            Err(Error::at(
                span,
                format!("`{f}` of the geometry is not polynomial"),
            )
            .help(
                "use a measured unit vector instead, e.g. `measured d = normalize(image(x1) - image(x2));` \
                 and `dot(d, v)` for the length of v (paper eq. 35)",
            ))
        } else {
            Err(Error::at(
                span,
                format!(
                    "`{f}` is an image measurement and can only be used in a `measured` signal"
                ),
            )
            .help(format!(
                "declare `measured NAME = ...{f}(...)...;` and use NAME here"
            )))
        }
    }

    pub(super) fn call(
        &mut self,
        f: &str,
        args: Vec<(Val<A::S>, Span)>,
        span: Span,
    ) -> Result<Val<A::S>> {
        let arity = |n: usize| -> Result<()> {
            if args.len() == n {
                Ok(())
            } else {
                Err(Error::at(
                    span,
                    format!("`{f}` takes {n} argument(s), found {}", args.len()),
                ))
            }
        };
        match f {
            "cam" => {
                arity(1)?;
                if self.mode == Mode::Measured {
                    return Err(Error::at(
                        span,
                        "a measured signal cannot use `cam(...)`: camera coordinates need the depth, which the image does not show",
                    )
                    .help("use `image(x)` (pixels), `image_line(l)` or `image_dir(u)`"));
                }
                let i = self.param_arg(&args[0].0, args[0].1, f, &[ParamKind::Point, ParamKind::Direction, ParamKind::Line])?;
                Ok(Val::Vector(self.cam(i)))
            }
            "image" | "image_line" | "image_dir" => {
                arity(1)?;
                self.measured_only(f, span)?;
                let kind = match f {
                    "image" => ParamKind::Point,
                    "image_line" => ParamKind::Line,
                    _ => ParamKind::Direction,
                };
                let i = self.param_arg(&args[0].0, args[0].1, f, &[kind])?;
                let c = self.cam(i);
                Ok(Val::Vector(match kind {
                    ParamKind::Point => {
                        let p = self.proj(&c);
                        let mut out = Vec::new();
                        for x in &p {
                            out.push(self.alg.div(x, &c[2], span)?);
                        }
                        out
                    }
                    ParamKind::Line => {
                        let ki = self.k_matrix(true);
                        let kit: Vec<Vec<A::S>> =
                            (0..3).map(|i| (0..3).map(|j| ki[j][i].clone()).collect()).collect();
                        self.matvec(&kit, &c[3..])
                    }
                    ParamKind::Direction => c[..2].to_vec(),
                }))
            }
            "proj" => {
                arity(1)?;
                let v = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`proj`")?;
                Ok(Val::Vector(self.proj(&v)))
            }
            "xy" => {
                arity(1)?;
                let v = self.vec_of(args[0].0.clone(), args[0].1, None, "`xy`")?;
                if v.len() < 2 {
                    return Err(Error::at(args[0].1, "dimension mismatch: `xy` needs at least 2 components"));
                }
                Ok(Val::Vector(v[..2].to_vec()))
            }
            "dir" | "moment" => {
                arity(1)?;
                let v = self.vec_of(args[0].0.clone(), args[0].1, Some(6), &format!("`{f}`"))?;
                Ok(Val::Vector(if f == "dir" { v[..3].to_vec() } else { v[3..].to_vec() }))
            }
            "dot" => {
                arity(2)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, None, "`dot`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(a.len()), "`dot` (same length as the first)")?;
                Ok(Val::Scalar(self.dot(&a, &b)))
            }
            "cross" => {
                arity(2)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`cross`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(3), "`cross`")?;
                Ok(Val::Vector(self.cross(&a, &b)))
            }
            "cross2" => {
                arity(2)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(2), "`cross2`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(2), "`cross2`")?;
                let x = self.alg.mul(&a[0], &b[1]);
                let y = self.alg.mul(&a[1], &b[0]);
                Ok(Val::Scalar(self.alg.sub(&x, &y)))
            }
            "det3" => {
                arity(3)?;
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`det3`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(3), "`det3`")?;
                let c = self.vec_of(args[2].0.clone(), args[2].1, Some(3), "`det3`")?;
                let bxc = self.cross(&b, &c);
                Ok(Val::Scalar(self.dot(&a, &bxc)))
            }
            "det" | "transpose" => {
                arity(1)?;
                let m = match &args[0].0 {
                    Val::Matrix(m) if m.len() == 3 && m.iter().all(|r| r.len() == 3) => m.clone(),
                    other => {
                        return Err(Error::at(
                            args[0].1,
                            format!("dimension mismatch: `{f}` needs a 3×3 matrix, found {}", other.describe()),
                        ))
                    }
                };
                if f == "transpose" {
                    return Ok(Val::Matrix(
                        (0..3).map(|i| (0..3).map(|j| m[j][i].clone()).collect()).collect(),
                    ));
                }
                let cols: Vec<Vec<A::S>> = (0..3).map(|j| (0..3).map(|i| m[i][j].clone()).collect()).collect();
                let bxc = self.cross(&cols[1], &cols[2]);
                Ok(Val::Scalar(self.dot(&cols[0], &bxc)))
            }
            "sum" | "prod" => {
                if args.is_empty() {
                    return Err(Error::at(span, format!("`{f}` needs at least one argument")));
                }
                let mut it = args.into_iter();
                let (first, _) = it.next().expect("non-empty");
                let mut acc = self.deparam(first);
                for (v, sp) in it {
                    let op: BinOp = if f == "sum" {
                        BinOp::Add(Default::default())
                    } else {
                        BinOp::Mul(Default::default())
                    };
                    acc = self.binary(&op, acc, v, sp)?;
                }
                Ok(acc)
            }
            "vec" => {
                let mut out = Vec::new();
                for (v, sp) in &args {
                    out.push(s_of(v, *sp, "`vec`")?);
                }
                Ok(Val::Vector(out))
            }
            "norm" | "normalize" | "sqrt" => {
                arity(1)?;
                self.measured_only(f, span)?;
                if f == "sqrt" {
                    let s = s_of(&args[0].0, args[0].1, "`sqrt`")?;
                    return Ok(Val::Scalar(self.alg.sqrt(&s, span)?));
                }
                let v = self.vec_of(args[0].0.clone(), args[0].1, None, &format!("`{f}`"))?;
                let n2 = self.dot(&v, &v);
                let n = self.alg.sqrt(&n2, span)?;
                if f == "norm" {
                    return Ok(Val::Scalar(n));
                }
                let mut out = Vec::new();
                for x in &v {
                    out.push(self.alg.div(x, &n, span)?);
                }
                Ok(Val::Vector(out))
            }
            other => Err(Error::at(span, format!("unknown function `{other}`")).help(
                "built-ins: cam, proj, xy, dir, moment, dot, cross, cross2, det3, det, transpose, \
                 sum, prod, vec; in measured signals also image, image_line, image_dir, norm, normalize, sqrt",
            )),
        }
    }

    pub(super) fn proj(&mut self, v: &[A::S]) -> Vec<A::S> {
        let k = self.k_matrix(false);
        self.matvec(&k[..2], v)
    }
}
