//! Test inputs shaped like the generator's real ones: the paper's features
//! expanded with the motion rules of DESIGN §1, θ collected from the λ
//! monomials, then `A_c`, `Y_c`, `W` and `∂z/∂ξ` as polynomials that are
//! linear in a block of θ variables.
use crate::poly::{Mono, Poly, Rat, Var};
use std::collections::BTreeMap;

/// Variable layout: knowns first, λ and θ far up.
struct Vars {
    r: [[Var; 3]; 3],
    c: [Var; 3],
    fu: Var,
    fv: Var,
    u0: Var,
    v0: Var,
    s: Var,
    /// twist `(v, w)`: only used to read off the coefficients
    xi: [Var; 6],
    next_known: Var,
    next_lambda: Var,
}

const LAMBDA0: Var = 1000;
const THETA0: Var = 2000;

impl Vars {
    fn new() -> Vars {
        let mut n = 0;
        let mut f = || {
            n += 1;
            n - 1
        };
        let r = [[f(), f(), f()], [f(), f(), f()], [f(), f(), f()]];
        let c = [f(), f(), f()];
        let (fu, fv, u0, v0, s) = (f(), f(), f(), f(), f());
        let xi = [f(), f(), f(), f(), f(), f()];
        Vars {
            r,
            c,
            fu,
            fv,
            u0,
            v0,
            s,
            xi,
            next_known: n,
            next_lambda: LAMBDA0,
        }
    }
    fn known(&mut self) -> Var {
        self.next_known += 1;
        self.next_known - 1
    }
    fn point(&mut self) -> [Poly; 3] {
        let v = self.next_lambda;
        self.next_lambda += 3;
        [Poly::var(v), Poly::var(v + 1), Poly::var(v + 2)]
    }
    /// `x_c = Rᵀ x − c`
    fn cam(&self, x: &[Poly; 3]) -> [Poly; 3] {
        std::array::from_fn(|i| {
            let mut p = Poly::var(self.c[i]).neg();
            for (j, xj) in x.iter().enumerate() {
                p.add_assign(&Poly::var(self.r[j][i]).mul(xj));
            }
            p
        })
    }
    /// `K̄ x`
    fn kbar(&self, x: &[Poly; 3]) -> [Poly; 2] {
        let v = |k| Poly::var(k);
        [
            &(&v(self.fu).mul(&x[0]) + &v(self.s).mul(&x[1])) + &v(self.u0).mul(&x[2]),
            &v(self.fv).mul(&x[1]) + &v(self.v0).mul(&x[2]),
        ]
    }
    /// Time derivative along the twist: `Ṙ = R [w]×`, `ċ = v + c × w`.
    fn dt(&self, p: &Poly) -> Poly {
        let v = |k| Poly::var(k);
        let w = [v(self.xi[3]), v(self.xi[4]), v(self.xi[5])];
        // [w]x
        let z = Poly::zero();
        let wx = [
            [z.clone(), w[2].neg(), w[1].clone()],
            [w[2].clone(), z.clone(), w[0].neg()],
            [w[1].neg(), w[0].clone(), z.clone()],
        ];
        let mut out = Poly::zero();
        for i in 0..3 {
            for j in 0..3 {
                let d = p.diff(self.r[i][j]);
                if d.is_zero() {
                    continue;
                }
                let mut rdot = Poly::zero();
                for (k, row) in wx.iter().enumerate() {
                    rdot.add_assign(&v(self.r[i][k]).mul(&row[j]));
                }
                out.add_assign(&d.mul(&rdot));
            }
        }
        let c = [v(self.c[0]), v(self.c[1]), v(self.c[2])];
        for i in 0..3 {
            let d = p.diff(self.c[i]);
            if d.is_zero() {
                continue;
            }
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            let cdot = &(&v(self.xi[i]) + &c[a].mul(&w[b])) - &c[b].mul(&w[a]);
            out.add_assign(&d.mul(&cdot));
        }
        out
    }
    /// Coefficients of the six twist components.
    fn d_xi(&self, p: &Poly) -> [Poly; 6] {
        let d = self.dt(p);
        std::array::from_fn(|k| d.linear_coeff(self.xi[k]).expect("linear in the twist"))
    }
}

/// A feature as `(p_i, z_i)` in λ.
struct Feature {
    name: &'static str,
    p: Vec<Poly>,
    z: Vec<Poly>,
}

fn features(v: &mut Vars) -> Vec<Feature> {
    let mut out = Vec::new();
    // point
    {
        let x = v.point();
        let xc = v.cam(&x);
        let k = v.kbar(&xc);
        out.push(Feature {
            name: "point",
            p: k.to_vec(),
            z: vec![xc[2].clone(), xc[2].clone()],
        });
    }
    // distance
    {
        let (x1, x2) = (v.point(), v.point());
        let (a, b) = (v.cam(&x1), v.cam(&x2));
        let d = [Poly::var(v.known()), Poly::var(v.known())];
        let q: [Poly; 3] = std::array::from_fn(|i| &b[2].mul(&a[i]) - &a[2].mul(&b[i]));
        let k = v.kbar(&q);
        out.push(Feature {
            name: "distance",
            p: vec![&d[0].mul(&k[0]) + &d[1].mul(&k[1])],
            z: vec![a[2].mul(&b[2])],
        });
    }
    // centroid
    {
        let xs = [v.point(), v.point(), v.point()];
        let cs: Vec<[Poly; 3]> = xs.iter().map(|x| v.cam(x)).collect();
        let ks: Vec<[Poly; 2]> = cs.iter().map(|c| v.kbar(c)).collect();
        let third = Rat::new(1, 3);
        let p: Vec<Poly> = (0..2)
            .map(|r| {
                let mut s = ks[0][r].mul(&cs[1][2]).mul(&cs[2][2]);
                s.add_assign(&ks[1][r].mul(&cs[0][2]).mul(&cs[2][2]));
                s.add_assign(&ks[2][r].mul(&cs[0][2]).mul(&cs[1][2]));
                s.scale(third)
            })
            .collect();
        let z = cs[0][2].mul(&cs[1][2]).mul(&cs[2][2]);
        out.push(Feature {
            name: "centroid",
            p,
            z: vec![z.clone(), z],
        });
    }
    // area_det
    {
        let xs = [v.point(), v.point(), v.point()];
        let c: Vec<[Poly; 3]> = xs.iter().map(|x| v.cam(x)).collect();
        let det = {
            let m = |i: usize, j: usize| &c[j][i];
            let t1 = m(0, 0).mul(&(&m(1, 1).mul(m(2, 2)) - &m(1, 2).mul(m(2, 1))));
            let t2 = m(0, 1).mul(&(&m(1, 0).mul(m(2, 2)) - &m(1, 2).mul(m(2, 0))));
            let t3 = m(0, 2).mul(&(&m(1, 0).mul(m(2, 1)) - &m(1, 1).mul(m(2, 0))));
            &(&t1 - &t2) + &t3
        };
        let detk = Poly::var(v.fu).mul(&Poly::var(v.fv));
        let z = c[0][2].mul(&c[1][2]).mul(&c[2][2]).scale(Rat::int(2));
        out.push(Feature {
            name: "area_det",
            p: vec![detk.mul(&det)],
            z: vec![z],
        });
    }
    // area_paper: cross2(β, α), β = cz1 K̄x_c2 − cz2 K̄x_c1, α = cz1 K̄x_c3 − cz3 K̄x_c1
    {
        let xs = [v.point(), v.point(), v.point()];
        let c: Vec<[Poly; 3]> = xs.iter().map(|x| v.cam(x)).collect();
        let k: Vec<[Poly; 2]> = c.iter().map(|x| v.kbar(x)).collect();
        let beta: Vec<Poly> = (0..2)
            .map(|r| &c[0][2].mul(&k[1][r]) - &c[1][2].mul(&k[0][r]))
            .collect();
        let alpha: Vec<Poly> = (0..2)
            .map(|r| &c[0][2].mul(&k[2][r]) - &c[2][2].mul(&k[0][r]))
            .collect();
        let p = &beta[0].mul(&alpha[1]) - &beta[1].mul(&alpha[0]);
        let z = c[0][2]
            .pow(2)
            .mul(&c[1][2])
            .mul(&c[2][2])
            .scale(Rat::int(2));
        out.push(Feature {
            name: "area_paper",
            p: vec![p],
            z: vec![z],
        });
    }
    out
}

/// Functions `(name, outputs)` of the test workload.
pub(crate) fn workload() -> Vec<(String, Vec<Poly>)> {
    let mut v = Vars::new();
    let feats = features(&mut v);
    let mut out = Vec::new();
    let mut next_theta = THETA0;
    for f in feats {
        let m = f.p.len();
        // θ: the λ monomials of degree ≥ 1 in all p_i, z_i
        let is_lambda = |x: Var| (LAMBDA0..THETA0).contains(&x);
        let mut keys: BTreeMap<Mono, Var> = BTreeMap::new();
        for q in f.p.iter().chain(&f.z) {
            for k in q.collect_by(is_lambda).into_keys() {
                if !k.0.is_empty() {
                    keys.entry(k).or_insert(0);
                }
            }
        }
        for t in keys.values_mut() {
            *t = next_theta;
            next_theta += 1;
        }
        let dim = keys.len();
        let to_theta = |q: &Poly| -> Poly {
            let mut r = Poly::zero();
            for (k, c) in q.collect_by(is_lambda) {
                if k.0.is_empty() {
                    r.add_assign(&c);
                } else {
                    r.add_assign(&c.mul(&Poly::var(keys[&k])));
                }
            }
            r
        };
        let ys: Vec<Poly> = (0..m).map(|_| Poly::var(v.known())).collect();
        let bdy: Vec<Poly> = (0..m).map(|_| Poly::var(v.known())).collect();
        let dy: Vec<Poly> = (0..m).map(|_| Poly::var(v.known())).collect();
        let dp: Vec<[Poly; 6]> = f.p.iter().map(|p| v.d_xi(p)).collect();
        let dz: Vec<[Poly; 6]> = f.z.iter().map(|z| v.d_xi(z)).collect();
        // A_c[i][j] = dp_i/dxi_j − y_i dz_i/dxi_j, in θ
        let ac: Vec<Vec<Poly>> = (0..m)
            .map(|i| {
                (0..6)
                    .map(|j| to_theta(&(&dp[i][j] - &ys[i].mul(&dz[i][j]))))
                    .collect()
            })
            .collect();
        out.push((
            format!("{}_a_c", f.name),
            ac.iter().flatten().cloned().collect(),
        ));
        let dzt: Vec<Vec<Poly>> = dz
            .iter()
            .map(|r| r.iter().map(&to_theta).collect())
            .collect();
        out.push((
            format!("{}_dz_dxi", f.name),
            dzt.iter().flatten().cloned().collect(),
        ));
        // Y_c[j][k] = −Σ_i A_c^(k)[i][j] bdy_i − ½ Σ_i dy_i bdy_i dη_ik/dxi_j
        let half = Rat::new(-1, 2);
        let mut yc = Vec::new();
        for j in 0..6 {
            for t in keys.values() {
                let mut s = Poly::zero();
                for i in 0..m {
                    let a = ac[i][j].linear_coeff(*t).expect("linear in θ");
                    s.add_assign(&a.mul(&bdy[i]).neg());
                    let e = dzt[i][j].linear_coeff(*t).expect("linear in θ");
                    s.add_assign(&e.mul(&dy[i]).mul(&bdy[i]).scale(half));
                }
                yc.push(s);
            }
        }
        out.push((format!("{}_y_c", f.name), yc));
        // W[i][k] = y_i η_ik − ξ_ik, ζ_i = y_i γ_i − ς_i
        let mut w = Vec::new();
        for ((p, z), y) in f.p.iter().zip(&f.z).zip(&ys) {
            let p = to_theta(p);
            let z = to_theta(z);
            let e = &y.mul(&z) - &p;
            for t in keys.values() {
                w.push(e.linear_coeff(*t).expect("linear in θ"));
            }
            w.push(
                e.collect_by(|x| x >= THETA0)
                    .remove(&Mono::one())
                    .unwrap_or_default(),
            );
        }
        out.push((format!("{}_w", f.name), w));
        let _ = dim;
    }
    out
}
