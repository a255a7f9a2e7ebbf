//! The textbook algorithms, written once on the tracing scalar [`X`] over a
//! [`ChainSpec`]: local-frame (body-frame) Featherstone recursions, spatial motion
//! vectors `[v; ω]`, forces `[f; n]`, linear part first.
//!
//! * forward kinematics: the pose `(R_i, p_i)` of body i in body i−1 (`x_parent = R_i
//!   x_i + p_i`), the joint placement times the joint motion; one `sin`/`cos` pair per
//!   revolute joint;
//! * RNEA (velocities, accelerations with gravity as a base acceleration `[−g; 0]`,
//!   forces, then joint torques tip to base): `nle = rnea(q, q̇, 0)`, `g = rnea(q, 0, 0)`;
//! * CRBA (composite inertias tip to base, `H_ji = S_jᵀ ᵢXⱼ* (I^c_i S_i)`);
//! * `q̈ = H⁻¹ (τ − nle)` by an unrolled `Lᵀ D L` factorization (one reciprocal per
//!   joint) and two triangular solves;
//! * the camera pose in the base frame and the LOCAL camera Jacobian, accumulated from
//!   the camera back to the base;
//! * the kinetic energy `½ Σ vᵢᵀ Iᵢ vᵢ`.
//!
//! In body frames the joint axes, the body inertias and (for revolute joints) the
//! placements are constants, so the tracer's folding removes most of the arithmetic.

// Index loops mirror the math.
#![allow(clippy::needless_range_loop)]

use super::trace::{Leaf, X};
use super::{ChainSpec, JointKind};

pub(crate) type V3 = [X; 3];
pub(crate) type M3 = [[X; 3]; 3];

/// Spatial vector `[linear; angular]`.
#[derive(Clone, Copy)]
pub(crate) struct Sv {
    pub l: V3,
    pub a: V3,
}

/// Spatial inertia about a frame's origin: mass, first moment `h = m c`, rotational
/// inertia `i` about the origin.
#[derive(Clone, Copy)]
struct Inertia {
    m: X,
    h: V3,
    i: M3,
}

/// An entry of a unit vector or rotation matrix within `1e-15` of 0 or ±1 is taken
/// as exact (`cos(π/2)` of a URDF `rpy` is `6.1e-17`, not 0): a change far below the
/// rounding of the generic algorithm, which lets the zeros fold.
pub(crate) fn snap(x: f64) -> f64 {
    const EPS: f64 = 1e-15;
    if x.abs() < EPS {
        0.0
    } else if (x - 1.0).abs() < EPS {
        1.0
    } else if (x + 1.0).abs() < EPS {
        -1.0
    } else {
        x
    }
}

fn z3() -> V3 {
    [X::zero(); 3]
}
fn cv(v: &[f64; 3]) -> V3 {
    v.map(X::c)
}
fn cunit(v: &[f64; 3]) -> V3 {
    v.map(|x| X::c(snap(x)))
}
fn crot(m: &[[f64; 3]; 3]) -> M3 {
    m.map(|r| r.map(|x| X::c(snap(x))))
}
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V3, s: X) -> V3 {
    a.map(|x| x * s)
}
fn dot(a: V3, b: V3) -> X {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn mv(m: &M3, v: V3) -> V3 {
    std::array::from_fn(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}
fn mtv(m: &M3, v: V3) -> V3 {
    std::array::from_fn(|i| m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2])
}
fn mm(a: &M3, b: &M3) -> M3 {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j])
    })
}
fn sv_add(a: Sv, b: Sv) -> Sv {
    Sv {
        l: add(a.l, b.l),
        a: add(a.a, b.a),
    }
}

/// A rotation by the angle with sine `s`, cosine `c` about the unit axis `a`: direct
/// for ±x, ±y, ±z, Rodrigues otherwise.
fn rotation(a: &[f64; 3], s: X, c: X) -> M3 {
    let a = a.map(snap);
    let o = X::c(1.0);
    let z = X::zero();
    for k in 0..3 {
        let others_zero = (0..3).all(|i| i == k || a[i] == 0.0);
        if others_zero && a[k].abs() == 1.0 {
            let s = if a[k] < 0.0 { -s } else { s };
            return match k {
                0 => [[o, z, z], [z, c, -s], [z, s, c]],
                1 => [[c, z, s], [z, o, z], [-s, z, c]],
                _ => [[c, -s, z], [s, c, z], [z, z, o]],
            };
        }
    }
    let t = o - c;
    let [x, y, w] = a.map(X::c);
    [
        [t * x * x + c, t * x * y - s * w, t * x * w + s * y],
        [t * x * y + s * w, t * y * y + c, t * y * w - s * x],
        [t * x * w - s * y, t * y * w + s * x, t * w * w + c],
    ]
}

/// Traced inputs of one function.
pub(crate) struct Inputs {
    pub q: Vec<X>,
    pub qd: Vec<X>,
    pub tau: Vec<X>,
    pub armature: Vec<X>,
}

impl Inputs {
    pub fn new(n: usize) -> Inputs {
        Inputs {
            q: (0..n).map(|i| X::leaf(Leaf::Q(i))).collect(),
            qd: (0..n).map(|i| X::leaf(Leaf::Qd(i))).collect(),
            tau: (0..n).map(|i| X::leaf(Leaf::Tau(i))).collect(),
            armature: (0..n).map(|i| X::leaf(Leaf::Armature(i))).collect(),
        }
    }
}

/// Poses of the bodies (each in its parent) at the traced `q`, and the motion
/// subspaces in body frames.
pub(crate) struct Kin<'a> {
    spec: &'a ChainSpec,
    pub r: Vec<M3>,
    pub p: Vec<V3>,
    pub s: Vec<Sv>,
}

impl<'a> Kin<'a> {
    pub fn new(spec: &'a ChainSpec, q: &[X]) -> Kin<'a> {
        let mut r = Vec::new();
        let mut p = Vec::new();
        let mut s = Vec::new();
        for (i, j) in spec.joints.iter().enumerate() {
            let pr = crot(&j.placement.rotation);
            let pp = cv(&j.placement.translation);
            let a = cunit(&j.axis);
            match j.kind {
                JointKind::Revolute => {
                    let rot = rotation(&j.axis, X::leaf(Leaf::Sin(i)), X::leaf(Leaf::Cos(i)));
                    r.push(mm(&pr, &rot));
                    p.push(pp);
                    s.push(Sv { l: z3(), a });
                }
                JointKind::Prismatic => {
                    p.push(add(pp, scale(mv(&pr, a), q[i])));
                    r.push(pr);
                    s.push(Sv { l: a, a: z3() });
                }
            }
        }
        Kin { spec, r, p, s }
    }

    /// A motion vector of body i−1 expressed at body i: `ω' = Rᵀ ω`, `v' = Rᵀ (v + ω × p)`.
    fn to_child(&self, i: usize, m: Sv) -> Sv {
        Sv {
            l: mtv(&self.r[i], add(m.l, cross(m.a, self.p[i]))),
            a: mtv(&self.r[i], m.a),
        }
    }

    /// A force at body i expressed at body i−1: `f' = R f`, `n' = R n + p × f'`.
    fn to_parent(&self, i: usize, f: Sv) -> Sv {
        let l = mv(&self.r[i], f.l);
        Sv {
            l,
            a: add(mv(&self.r[i], f.a), cross(self.p[i], l)),
        }
    }

    /// Body i's inertia about its origin (constants).
    fn body(&self, i: usize) -> Inertia {
        let b = &self.spec.bodies[i];
        let c = b.com;
        let m = b.mass;
        let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        // I_o = I_c + m (|c|² 1 − c cᵀ)
        let ic = self.com_inertia(i);
        let i = std::array::from_fn(|a| {
            std::array::from_fn(|k| {
                let (u, w) = (a.min(k), a.max(k));
                X::c(ic[u][w] + m * (if u == w { cc } else { 0.0 } - c[u] * c[w]))
            })
        });
        Inertia {
            m: X::c(m),
            h: cv(&[m * c[0], m * c[1], m * c[2]]),
            i,
        }
    }

    /// Body i's rotational inertia about its centre of mass, symmetrized (constants).
    fn com_inertia(&self, i: usize) -> [[f64; 3]; 3] {
        let b = &self.spec.bodies[i].inertia;
        std::array::from_fn(|r| {
            std::array::from_fn(|k| {
                let (u, w) = (r.min(k), r.max(k));
                0.5 * (b[u][w] + b[w][u])
            })
        })
    }

    /// The force `f = I a + v ×* (I v)` on body i (its frame, about its origin) at
    /// spatial acceleration `a` and velocity `v` (`None`: at rest), written about the
    /// centre of mass `c` with the rotational inertia `I_c` there:
    /// `F = m (a_l + α × c) + ω × k` with `k = m (v_l + ω × c)` (the momentum), and
    /// `n = I_c α + ω × (I_c ω) + c × F`. The same as the spatial form (Jacobi identity
    /// and `v_l × k = −(ω × c) × k`), 96 operations with velocity against its 120.
    fn body_force(&self, i: usize, v: Option<Sv>, a: Sv) -> Sv {
        let b = &self.spec.bodies[i];
        let (m, c) = (X::c(b.mass), cv(&b.com));
        let ic: M3 = self.com_inertia(i).map(|r| r.map(X::c));
        let mut fl = scale(add(a.l, cross(a.a, c)), m);
        let mut n = mv(&ic, a.a);
        if let Some(v) = v {
            let k = scale(add(v.l, cross(v.a, c)), m);
            fl = add(fl, cross(v.a, k));
            n = add(n, cross(v.a, mv(&ic, v.a)));
        }
        Sv {
            l: fl,
            a: add(n, cross(c, fl)),
        }
    }

    /// Motion subspace dot force.
    fn s_dot(&self, i: usize, f: Sv) -> X {
        dot(self.s[i].l, f.l) + dot(self.s[i].a, f.a)
    }

    /// Recursive Newton–Euler: `τ = H q̈ + C q̇ + g` (`qdd = None` is `q̈ = 0`,
    /// `qd = None` is `q̇ = 0`).
    pub fn rnea(&self, qd: Option<&[X]>, qdd: Option<&[X]>) -> Vec<X> {
        let n = self.r.len();
        let g = self.spec.gravity;
        let mut v = Sv { l: z3(), a: z3() };
        let mut acc = Sv {
            l: cv(&[-g[0], -g[1], -g[2]]),
            a: z3(),
        };
        let mut f = Vec::with_capacity(n);
        for i in 0..n {
            v = self.to_child(i, v);
            acc = self.to_child(i, acc);
            if let Some(qd) = qd {
                let vj = Sv {
                    l: scale(self.s[i].l, qd[i]),
                    a: scale(self.s[i].a, qd[i]),
                };
                v = sv_add(v, vj);
                acc = sv_add(acc, cross_motion(v, vj));
            }
            if let Some(qdd) = qdd {
                acc = sv_add(
                    acc,
                    Sv {
                        l: scale(self.s[i].l, qdd[i]),
                        a: scale(self.s[i].a, qdd[i]),
                    },
                );
            }
            f.push(self.body_force(i, qd.is_some().then_some(v), acc));
        }
        let mut tau = vec![X::zero(); n];
        for i in (0..n).rev() {
            tau[i] = self.s_dot(i, f[i]);
            if i > 0 {
                let fp = self.to_parent(i, f[i]);
                f[i - 1] = sv_add(f[i - 1], fp);
            }
        }
        tau
    }

    /// Composite-rigid-body algorithm: the joint-space mass matrix (full, symmetric).
    pub fn crba(&self) -> Vec<Vec<X>> {
        let n = self.r.len();
        let mut h = vec![vec![X::zero(); n]; n];
        let mut ic: Vec<Inertia> = (0..n).map(|i| self.body(i)).collect();
        for i in (0..n).rev() {
            let mut f = apply(&ic[i], self.s[i]);
            h[i][i] = self.s_dot(i, f);
            for j in (0..i).rev() {
                f = self.to_parent(j + 1, f);
                let hji = self.s_dot(j, f);
                h[j][i] = hji;
                h[i][j] = hji;
            }
            if i > 0 {
                let moved = self.inertia_to_parent(i, &ic[i]);
                let parent = &ic[i - 1];
                ic[i - 1] = Inertia {
                    m: parent.m + moved.m,
                    h: add(parent.h, moved.h),
                    i: std::array::from_fn(|a| {
                        std::array::from_fn(|b| parent.i[a][b] + moved.i[a][b])
                    }),
                };
            }
        }
        h
    }

    /// Inertia of body i (about its origin, its axes) about body i−1's origin, in its
    /// axes: `h' = R h + m p`, `I' = R I Rᵀ − h pᵀ − p hᵀ + 2 (p·h) 1 + m (|p|² 1 − p pᵀ)`
    /// with `h = R h` in the middle terms (upper triangle computed, mirrored).
    fn inertia_to_parent(&self, i: usize, b: &Inertia) -> Inertia {
        let r = &self.r[i];
        let p = self.p[i];
        let h = mv(r, b.h);
        let t = mm(r, &b.i);
        let ph = dot(p, h);
        let pp = dot(p, p);
        let mut out = [[X::zero(); 3]; 3];
        for a in 0..3 {
            for k in a..3 {
                let rir = t[a][0] * r[k][0] + t[a][1] * r[k][1] + t[a][2] * r[k][2];
                let mut e = rir - (h[a] * p[k] + p[a] * h[k]) - b.m * (p[a] * p[k]);
                if a == k {
                    e = e + X::c(2.0) * ph + b.m * pp;
                }
                out[a][k] = e;
                out[k][a] = e;
            }
        }
        Inertia {
            m: b.m,
            h: add(h, scale(p, b.m)),
            i: out,
        }
    }

    /// Camera pose in the base frame `(R, t)` and the LOCAL camera Jacobian (6 rows
    /// `[v; ω]` in camera axes, one column per joint), accumulated from the camera to
    /// the base.
    pub fn camera(&self) -> (M3, V3, Vec<[X; 6]>) {
        let n = self.r.len();
        let tip = &self.spec.tip;
        let mut rc = crot(&tip.rotation);
        let mut pc = cv(&tip.translation);
        let mut cols = vec![[X::zero(); 6]; n];
        for k in (0..n).rev() {
            // Camera pose (rc, pc) in body k; joint k's unit twist at body k's origin.
            let s = self.s[k];
            let v = add(s.l, cross(s.a, pc));
            let vc = mtv(&rc, v);
            let wc = mtv(&rc, s.a);
            cols[k] = [vc[0], vc[1], vc[2], wc[0], wc[1], wc[2]];
            pc = add(mv(&self.r[k], pc), self.p[k]);
            rc = mm(&self.r[k], &rc);
        }
        (rc, pc, cols)
    }

    /// Kinetic energy `½ Σ vᵢᵀ Iᵢ vᵢ` (J).
    pub fn kinetic_energy(&self, qd: &[X]) -> X {
        let mut v = Sv { l: z3(), a: z3() };
        let mut e = X::zero();
        for i in 0..self.r.len() {
            v = self.to_child(i, v);
            v = sv_add(
                v,
                Sv {
                    l: scale(self.s[i].l, qd[i]),
                    a: scale(self.s[i].a, qd[i]),
                },
            );
            let f = apply(&self.body(i), v);
            e = e + dot(v.l, f.l) + dot(v.a, f.a);
        }
        X::c(0.5) * e
    }
}

/// `I · [v; ω] = [m v + ω × h; I ω + h × v]`.
fn apply(b: &Inertia, m: Sv) -> Sv {
    Sv {
        l: add(scale(m.l, b.m), cross(m.a, b.h)),
        a: add(mv(&b.i, m.a), cross(b.h, m.l)),
    }
}

/// `[v; ω] × [v2; ω2] = [ω × v2 + v × ω2; ω × ω2]`.
fn cross_motion(m: Sv, o: Sv) -> Sv {
    Sv {
        l: add(cross(m.a, o.l), cross(m.l, o.a)),
        a: cross(m.a, o.a),
    }
}

/// `H = Lᵀ D L` of a symmetric positive definite `H` (unrolled, no pivoting: `H` of
/// a physical chain is positive definite; RBDA §6.5, "LTDL"): `L` unit lower triangular
/// (`l[k][i]` for `i < k`) and the reciprocals `1 / D_k`. The pivots are taken from the
/// last joint to the first, the order in which the CRBA computes `H` (the tip's
/// composite inertia first, the base's last), so the chain of dependent divisions
/// starts while the CRBA is still running, instead of after it as for `L D Lᵀ`, which
/// needs `H₀₀` (the last entry the CRBA computes) first.
pub(crate) struct Ltdl {
    l: Vec<Vec<X>>,
    inv: Vec<X>,
}

/// Factorizes `h` (one reciprocal per pivot), pivots from the last to the first.
pub(crate) fn ltdl(h: &[Vec<X>]) -> Ltdl {
    let n = h.len();
    let one = X::c(1.0);
    // a: the lower triangle of H, updated by the pivots after each row
    let mut a = h.to_vec();
    let mut l = vec![vec![X::zero(); n]; n];
    let mut inv = vec![X::zero(); n];
    for k in (0..n).rev() {
        inv[k] = one / a[k][k];
        for i in 0..k {
            l[k][i] = a[k][i] * inv[k];
        }
        for i in 0..k {
            for j in 0..=i {
                a[i][j] = a[i][j] - l[k][i] * a[k][j];
            }
        }
    }
    Ltdl { l, inv }
}

impl Ltdl {
    /// `x = H⁻¹ b`: `Lᵀ z = b` from the last joint (the order in which RNEA's
    /// backward pass gives `b = τ − nle`), `w = D⁻¹ z`, then `L x = w` from the first.
    pub fn solve(&self, b: &[X]) -> Vec<X> {
        let (l, inv) = (&self.l, &self.inv);
        let n = b.len();
        let mut z = b.to_vec();
        for k in (0..n).rev() {
            for i in 0..k {
                z[i] = z[i] - l[k][i] * z[k];
            }
        }
        let mut x: Vec<X> = (0..n).map(|i| z[i] * inv[i]).collect();
        for i in 0..n {
            for k in i + 1..n {
                x[k] = x[k] - l[k][i] * x[i];
            }
        }
        x
    }
}

/// `x = H⁻¹ b` by `H = Lᵀ D L` ([`ltdl`]).
#[cfg(test)]
pub(crate) fn ltdl_solve(h: &[Vec<X>], b: &[X]) -> Vec<X> {
    ltdl(h).solve(b)
}
