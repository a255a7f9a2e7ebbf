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

/// Where a built-in may be used.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Where {
    /// In `let`, `output` and `measured` items.
    Both,
    /// In `let` and `output` only (needs the depth the image does not show).
    Model,
    /// In `measured` signals only (image measurements, or not polynomial).
    Measured,
}

/// How many arguments a built-in takes.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Arity {
    /// Exactly this many.
    Exactly(usize),
    /// At least this many.
    AtLeast(usize),
}

impl Arity {
    /// `Ok` if `n` arguments fit, else the located error for the call of `f`.
    pub fn check(self, f: &str, n: usize, span: Span) -> Result<()> {
        match self {
            Arity::Exactly(k) if n != k => Err(Error::at(
                span,
                format!("`{f}` takes {k} argument(s), found {n}"),
            )),
            Arity::AtLeast(1) if n == 0 => Err(Error::at(
                span,
                format!("`{f}` needs at least one argument"),
            )),
            Arity::AtLeast(k) if n < k => Err(Error::at(
                span,
                format!("`{f}` needs at least {k} arguments, found {n}"),
            )),
            _ => Ok(()),
        }
    }
}

macro_rules! builtins {
    ($($(#[$doc:meta])* $v:ident = $name:literal, $arity:expr, $place:ident, $param:literal;)*) => {
        /// A built-in function of the DSL. [`Builtin::TABLE`] lists each one's
        /// name, arity, where it may be used and whether it takes a geometric
        /// parameter itself; the interpreter and its error messages use it.
        #[derive(Clone, Copy, PartialEq, Eq, Debug)]
        pub enum Builtin {
            $($(#[$doc])* $v,)*
        }

        impl Builtin {
            /// Every built-in: (function, name, arity, where, takes a `param` directly).
            pub const TABLE: &'static [(Builtin, &'static str, Arity, Where, bool)] = &[
                $((Builtin::$v, $name, $arity, Where::$place, $param),)*
            ];
        }
    };
}

builtins! {
    /// `cam(p)`: camera coordinates of a point, direction or line.
    Cam = "cam", Arity::Exactly(1), Model, true;
    /// `proj(v)`: `K̄ v`, the first two rows of K.
    Proj = "proj", Arity::Exactly(1), Both, false;
    /// `xy(v)`: the first two components.
    Xy = "xy", Arity::Exactly(1), Both, false;
    /// `dir(L)`: the first three components of a 6-vector.
    Dir = "dir", Arity::Exactly(1), Both, false;
    /// `moment(L)`: the last three components of a 6-vector.
    Moment = "moment", Arity::Exactly(1), Both, false;
    /// `dot(a, b)`.
    Dot = "dot", Arity::Exactly(2), Both, false;
    /// `cross(a, b)` of 3-vectors.
    Cross = "cross", Arity::Exactly(2), Both, false;
    /// `cross2(a, b) = a0 b1 − a1 b0`.
    Cross2 = "cross2", Arity::Exactly(2), Both, false;
    /// `det3(a, b, c)`: determinant of the columns.
    Det3 = "det3", Arity::Exactly(3), Both, false;
    /// `det(M)` of a 3 × 3 matrix.
    Det = "det", Arity::Exactly(1), Both, false;
    /// `transpose(M)` of a 3 × 3 matrix.
    Transpose = "transpose", Arity::Exactly(1), Both, false;
    /// `sum(a, b, ...)`.
    Sum = "sum", Arity::AtLeast(1), Both, false;
    /// `prod(a, b, ...)`.
    Prod = "prod", Arity::AtLeast(1), Both, false;
    /// `vec(a, b, ...)`: a vector of scalars.
    Vec = "vec", Arity::AtLeast(0), Both, false;
    /// `image(x)`: pixel coordinates of a point.
    Image = "image", Arity::Exactly(1), Measured, true;
    /// `image_line(l)`: the homogeneous image line `K⁻ᵀ m_c`.
    ImageLine = "image_line", Arity::Exactly(1), Measured, true;
    /// `image_dir(u)`: the orthographic image direction.
    ImageDir = "image_dir", Arity::Exactly(1), Measured, true;
    /// `norm(v)`.
    Norm = "norm", Arity::Exactly(1), Measured, false;
    /// `normalize(v)`.
    Normalize = "normalize", Arity::Exactly(1), Measured, false;
    /// `sqrt(s)`.
    Sqrt = "sqrt", Arity::Exactly(1), Measured, false;
}

impl Builtin {
    /// The built-in called `name`.
    pub fn named(name: &str) -> Option<Builtin> {
        Builtin::TABLE.iter().find(|e| e.1 == name).map(|e| e.0)
    }
    fn entry(self) -> &'static (Builtin, &'static str, Arity, Where, bool) {
        &Builtin::TABLE[self as usize]
    }
    /// Its name in the DSL.
    pub fn name(self) -> &'static str {
        self.entry().1
    }
    /// How many arguments it takes.
    pub fn arity(self) -> Arity {
        self.entry().2
    }
    /// Where it may be used.
    pub fn place(self) -> Where {
        self.entry().3
    }
    /// Whether it takes a geometric parameter directly (`cam(x)`, `image(x)`, ...).
    pub fn takes_param(self) -> bool {
        self.entry().4
    }
    /// The names of the built-ins whose place satisfies `pick`, comma-separated.
    pub fn list(pick: impl Fn(Where) -> bool) -> String {
        Builtin::TABLE
            .iter()
            .filter(|e| pick(e.3))
            .map(|e| e.1)
            .collect::<std::vec::Vec<_>>()
            .join(", ")
    }
}

/// Named constants of the DSL (not functions): the intrinsics and their inverse.
pub const CONSTANTS: [&str; 2] = ["K", "Kinv"];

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
        if self.frame == Frame::Image {
            return self.cam_from_image(i);
        }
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
                Frame::Numeric | Frame::Image => {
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
                    Frame::Numeric | Frame::Image => {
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

    /// Camera coordinates consistent with parameter `i`'s image `g` ([`Frame::Image`]),
    /// with what the image does not show as the hidden quantities of
    /// [`super::env::ImageLayout`]: a point `K⁻¹ g` (its depth is the scale of `g`); a
    /// direction `K⁻¹ g + w e_z` (`g = (du, dv, 0)`, the paper's orthographic image
    /// direction; `w` hidden); a line `[a × m; m]` with `m = Kᵀ g` (its moment is seen
    /// up to scale, its direction only as lying in the plane `m`; `a` hidden).
    fn cam_from_image(&mut self, i: usize) -> Vec<A::S> {
        let kind = self.params[i].kind;
        let n = kind.len();
        let g: Vec<A::S> = (0..3).map(|k| self.image_in(i, k)).collect();
        match kind {
            ParamKind::Point => {
                let ki = self.k_matrix(true);
                self.matvec(&ki, &g)
            }
            ParamKind::Direction => {
                let ki = self.k_matrix(true);
                let mut c = self.matvec(&ki, &g);
                let w = self.hidden(i, n);
                c[2] = self.alg.add(&c[2], &w);
                c
            }
            ParamKind::Line => {
                let k = self.k_matrix(false);
                let kt: Vec<Vec<A::S>> = (0..3)
                    .map(|r| (0..3).map(|c| k[c][r].clone()).collect())
                    .collect();
                let m = self.matvec(&kt, &g);
                let a: Vec<A::S> = (0..3).map(|k| self.hidden(i, n + k)).collect();
                let u = self.cross(&a, &m);
                u.into_iter().chain(m).collect()
            }
        }
    }

    /// What `image(x)`, `image_line(l)` and `image_dir(u)` measure of parameter `i` in
    /// the image frame: the pixel `(g0 / g2, g1 / g2)`, the image line `g`, the
    /// direction `(K⁻¹ g)[0..2]`.
    fn measure_from_image(&mut self, i: usize, span: Span) -> Result<Vec<A::S>> {
        let g: Vec<A::S> = (0..3).map(|k| self.image_in(i, k)).collect();
        Ok(match self.params[i].kind {
            ParamKind::Point => vec![
                self.alg.div(&g[0], &g[2], span)?,
                self.alg.div(&g[1], &g[2], span)?,
            ],
            ParamKind::Line => g,
            ParamKind::Direction => {
                let ki = self.k_matrix(true);
                self.matvec(&ki[..2], &g)
            }
        })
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
        let Some(b) = Builtin::named(f) else {
            return Err(
                Error::at(span, format!("unknown function `{f}`")).help(format!(
                    "built-ins: {}; in measured signals also {}",
                    Builtin::list(|w| w != Where::Measured),
                    Builtin::list(|w| w == Where::Measured)
                )),
            );
        };
        b.arity().check(f, args.len(), span)?;
        match b.place() {
            Where::Model if self.mode == Mode::Measured => {
                return Err(Error::at(
                    span,
                    format!("a measured signal cannot use `{f}(...)`: camera coordinates need the depth, which the image does not show"),
                )
                .help("use `image(x)` (pixels), `image_line(l)` or `image_dir(u)`"));
            }
            Where::Measured => self.measured_only(f, span)?,
            _ => {}
        }
        use Builtin as B;
        match b {
            B::Cam => {
                let i = self.param_arg(
                    &args[0].0,
                    args[0].1,
                    f,
                    &[ParamKind::Point, ParamKind::Direction, ParamKind::Line],
                )?;
                Ok(Val::Vector(self.cam(i)))
            }
            B::Image | B::ImageLine | B::ImageDir => {
                let kind = match b {
                    B::Image => ParamKind::Point,
                    B::ImageLine => ParamKind::Line,
                    _ => ParamKind::Direction,
                };
                let i = self.param_arg(&args[0].0, args[0].1, f, &[kind])?;
                if self.frame == Frame::Image {
                    return Ok(Val::Vector(self.measure_from_image(i, span)?));
                }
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
                        let kit: Vec<Vec<A::S>> = (0..3)
                            .map(|i| (0..3).map(|j| ki[j][i].clone()).collect())
                            .collect();
                        self.matvec(&kit, &c[3..])
                    }
                    ParamKind::Direction => c[..2].to_vec(),
                }))
            }
            B::Proj => {
                let v = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`proj`")?;
                Ok(Val::Vector(self.proj(&v)))
            }
            B::Xy => {
                let v = self.vec_of(args[0].0.clone(), args[0].1, None, "`xy`")?;
                if v.len() < 2 {
                    return Err(Error::at(
                        args[0].1,
                        "dimension mismatch: `xy` needs at least 2 components",
                    ));
                }
                Ok(Val::Vector(v[..2].to_vec()))
            }
            B::Dir | B::Moment => {
                let v = self.vec_of(args[0].0.clone(), args[0].1, Some(6), &format!("`{f}`"))?;
                Ok(Val::Vector(if b == B::Dir {
                    v[..3].to_vec()
                } else {
                    v[3..].to_vec()
                }))
            }
            B::Dot => {
                let a = self.vec_of(args[0].0.clone(), args[0].1, None, "`dot`")?;
                let b = self.vec_of(
                    args[1].0.clone(),
                    args[1].1,
                    Some(a.len()),
                    "`dot` (same length as the first)",
                )?;
                Ok(Val::Scalar(self.dot(&a, &b)))
            }
            B::Cross => {
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`cross`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(3), "`cross`")?;
                Ok(Val::Vector(self.cross(&a, &b)))
            }
            B::Cross2 => {
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(2), "`cross2`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(2), "`cross2`")?;
                let x = self.alg.mul(&a[0], &b[1]);
                let y = self.alg.mul(&a[1], &b[0]);
                Ok(Val::Scalar(self.alg.sub(&x, &y)))
            }
            B::Det3 => {
                let a = self.vec_of(args[0].0.clone(), args[0].1, Some(3), "`det3`")?;
                let b = self.vec_of(args[1].0.clone(), args[1].1, Some(3), "`det3`")?;
                let c = self.vec_of(args[2].0.clone(), args[2].1, Some(3), "`det3`")?;
                let bxc = self.cross(&b, &c);
                Ok(Val::Scalar(self.dot(&a, &bxc)))
            }
            B::Det | B::Transpose => {
                let m = match &args[0].0 {
                    Val::Matrix(m) if m.len() == 3 && m.iter().all(|r| r.len() == 3) => m.clone(),
                    other => {
                        return Err(Error::at(
                            args[0].1,
                            format!(
                                "dimension mismatch: `{f}` needs a 3×3 matrix, found {}",
                                other.describe()
                            ),
                        ))
                    }
                };
                if b == B::Transpose {
                    return Ok(Val::Matrix(
                        (0..3)
                            .map(|i| (0..3).map(|j| m[j][i].clone()).collect())
                            .collect(),
                    ));
                }
                let cols: Vec<Vec<A::S>> = (0..3)
                    .map(|j| (0..3).map(|i| m[i][j].clone()).collect())
                    .collect();
                let bxc = self.cross(&cols[1], &cols[2]);
                Ok(Val::Scalar(self.dot(&cols[0], &bxc)))
            }
            B::Sum | B::Prod => {
                let mut it = args.into_iter();
                let (first, _) = it.next().expect("non-empty");
                let mut acc = self.deparam(first);
                for (v, sp) in it {
                    let op: BinOp = if b == B::Sum {
                        BinOp::Add(Default::default())
                    } else {
                        BinOp::Mul(Default::default())
                    };
                    acc = self.binary(&op, acc, v, sp)?;
                }
                Ok(acc)
            }
            B::Vec => {
                let mut out = Vec::new();
                for (v, sp) in &args {
                    out.push(s_of(v, *sp, "`vec`")?);
                }
                Ok(Val::Vector(out))
            }
            B::Norm | B::Normalize | B::Sqrt => {
                if b == B::Sqrt {
                    let s = s_of(&args[0].0, args[0].1, "`sqrt`")?;
                    return Ok(Val::Scalar(self.alg.sqrt(&s, span)?));
                }
                let v = self.vec_of(args[0].0.clone(), args[0].1, None, &format!("`{f}`"))?;
                let n2 = self.dot(&v, &v);
                let n = self.alg.sqrt(&n2, span)?;
                if b == B::Norm {
                    return Ok(Val::Scalar(n));
                }
                let mut out = Vec::new();
                for x in &v {
                    out.push(self.alg.div(x, &n, span)?);
                }
                Ok(Val::Vector(out))
            }
        }
    }

    pub(super) fn proj(&mut self, v: &[A::S]) -> Vec<A::S> {
        let k = self.k_matrix(false);
        self.matvec(&k[..2], v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names in backticks of a README passage (`cam(p)` → `cam`; formulas
    /// such as `Rᵀx − c` are skipped).
    fn names_in(text: &str) -> std::vec::Vec<String> {
        text.split('`')
            .skip(1)
            .step_by(2)
            .filter_map(|s| {
                let name = &s[..s.find('(').unwrap_or(s.len())];
                let ident =
                    !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                (ident && (name.len() == s.len() || s.ends_with(')'))).then(|| name.to_string())
            })
            .collect()
    }

    /// README's "Built-ins:" paragraph lists exactly the table: the general ones
    /// (and the constants) first, then those for measured signals only.
    #[test]
    fn readme_lists_exactly_the_table() {
        let readme = include_str!("../../../README.md");
        let start = readme
            .find("Built-ins: ")
            .expect("README lists the built-ins");
        let para = &readme[start..];
        let para = &para[..para.find("\n\n").unwrap_or(para.len())];
        let split = para
            .find("In `measured` signals")
            .expect("measured-only list");
        let general = names_in(&para[..split]);
        let measured = names_in(&para[split + "In `measured` signals".len()..]);
        assert!(
            general.len() > 15 && measured.len() > 5,
            "{general:?} {measured:?}"
        );
        for n in &general {
            let b = Builtin::named(n);
            assert!(
                b.is_some_and(|b| b.place() != Where::Measured) || CONSTANTS.contains(&n.as_str()),
                "README lists `{n}` as a general built-in, which the table does not"
            );
        }
        for n in &measured {
            assert_eq!(
                Builtin::named(n).map(Builtin::place),
                Some(Where::Measured),
                "README lists `{n}` as measured-only"
            );
        }
        for &(b, name, ..) in Builtin::TABLE {
            assert!(
                general.iter().chain(&measured).any(|n| n == name),
                "`{name}` is missing in README's list"
            );
            assert_eq!(Builtin::named(name), Some(b));
            assert_eq!(b.name(), name);
        }
    }

    #[test]
    fn arity_messages() {
        let sp = Span::call_site();
        assert!(Arity::Exactly(2).check("dot", 2, sp).is_ok());
        let e = Arity::Exactly(2)
            .check("dot", 1, sp)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`dot` takes 2 argument(s), found 1"), "{e}");
        let e = Arity::AtLeast(1)
            .check("sum", 0, sp)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`sum` needs at least one argument"), "{e}");
        assert!(Arity::AtLeast(0).check("vec", 0, sp).is_ok());
    }
}
