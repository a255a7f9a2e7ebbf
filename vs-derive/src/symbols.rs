//! The generator's variables: which number stands for which quantity.
//!
//! Layout of the variable numbers (`Var`), fixed once the feature's sizes are
//! known, so numbering is deterministic:
//!
//! | block | count | meaning | generated-code name |
//! |---|---|---|---|
//! | λ | `nl` | unknown geometry, base frame, in parameter order | `lambda[i]` |
//! | R | 9 | camera rotation in the base frame, row-major | `r[i][j]` |
//! | c | 3 | `c = Rᵀ t` (camera origin seen from the camera) | `c[i]` |
//! | t | 3 | camera origin in the base frame (observe only) | `t[i]` |
//! | K | 9 | intrinsics, row-major (`K[1][0]`, `K[2][0]`, `K[2][1]` are 0, `K[2][2]` is 1) | `k[i][j]` |
//! | K⁻¹ | 9 | inverse intrinsics (same zero pattern) | `ki[i][j]` |
//! | s | `ns` | measured signals, flattened | `s[i]` |
//! | y | `m` | feature value | `y[i]` |
//! | Δy | `m` | image error | `dy[i]` |
//! | b | `m` | diagonal of the gain B | `b[i]` |
//! | ξ | 6 | camera twist `(v, ω)` (internal, never in outputs) | – |
//! | θ | open | monomials of λ | `theta[k]` |
use crate::poly::Var;

/// A quantity a variable stands for.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Hash)]
pub enum Sym {
    /// Unknown geometric parameter component (index into λ).
    Lambda(usize),
    /// Rotation entry `R[i][j]`.
    R(usize, usize),
    /// `c = Rᵀ t` component.
    C(usize),
    /// Camera origin `t` component.
    T(usize),
    /// Intrinsics entry.
    K(usize, usize),
    /// Inverse-intrinsics entry.
    Kinv(usize, usize),
    /// Measured scalar.
    S(usize),
    /// Feature value.
    Y(usize),
    /// Image error.
    Dy(usize),
    /// Gain diagonal.
    B(usize),
    /// Twist component (0..3 linear, 3..6 angular).
    Xi(usize),
    /// Parameter-vector entry.
    Theta(usize),
}

/// The variable layout of one feature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Symbols {
    /// Number of unknown scalars λ.
    pub nl: usize,
    /// Number of measured scalars.
    pub ns: usize,
    /// Number of feature rows m.
    pub m: usize,
}

impl Symbols {
    fn base_r(&self) -> usize {
        self.nl
    }
    fn base_s(&self) -> usize {
        self.nl + 9 + 3 + 3 + 9 + 9
    }
    fn base_y(&self) -> usize {
        self.base_s() + self.ns
    }
    fn base_theta(&self) -> usize {
        self.base_y() + 3 * self.m + 6
    }

    /// The variable number of a quantity.
    pub fn var(&self, s: Sym) -> Var {
        let b = self.base_r();
        let v = match s {
            Sym::Lambda(i) => i,
            Sym::R(i, j) => b + 3 * i + j,
            Sym::C(i) => b + 9 + i,
            Sym::T(i) => b + 12 + i,
            Sym::K(i, j) => b + 15 + 3 * i + j,
            Sym::Kinv(i, j) => b + 24 + 3 * i + j,
            Sym::S(i) => self.base_s() + i,
            Sym::Y(i) => self.base_y() + i,
            Sym::Dy(i) => self.base_y() + self.m + i,
            Sym::B(i) => self.base_y() + 2 * self.m + i,
            Sym::Xi(i) => self.base_y() + 3 * self.m + i,
            Sym::Theta(k) => self.base_theta() + k,
        };
        v as Var
    }

    /// The quantity behind a variable number.
    pub fn sym(&self, v: Var) -> Sym {
        let v = v as usize;
        let b = self.base_r();
        if v < b {
            return Sym::Lambda(v);
        }
        let r = v - b;
        if r < 9 {
            return Sym::R(r / 3, r % 3);
        }
        if r < 12 {
            return Sym::C(r - 9);
        }
        if r < 15 {
            return Sym::T(r - 12);
        }
        if r < 24 {
            return Sym::K((r - 15) / 3, (r - 15) % 3);
        }
        if r < 33 {
            return Sym::Kinv((r - 24) / 3, (r - 24) % 3);
        }
        if v < self.base_y() {
            return Sym::S(v - self.base_s());
        }
        let r = v - self.base_y();
        if r < self.m {
            return Sym::Y(r);
        }
        if r < 2 * self.m {
            return Sym::Dy(r - self.m);
        }
        if r < 3 * self.m {
            return Sym::B(r - 2 * self.m);
        }
        if r < 3 * self.m + 6 {
            return Sym::Xi(r - 3 * self.m);
        }
        Sym::Theta(v - self.base_theta())
    }

    /// Is `v` an unknown (λ) variable?
    pub fn is_lambda(&self, v: Var) -> bool {
        (v as usize) < self.nl
    }
    /// Is `v` a twist variable?
    pub fn is_xi(&self, v: Var) -> bool {
        matches!(self.sym(v), Sym::Xi(_))
    }
    /// Is `v` a θ variable?
    pub fn is_theta(&self, v: Var) -> bool {
        v as usize >= self.base_theta()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_round_trips() {
        let s = Symbols { nl: 6, ns: 4, m: 2 };
        let all = [
            Sym::Lambda(5),
            Sym::R(2, 1),
            Sym::C(2),
            Sym::T(0),
            Sym::K(1, 2),
            Sym::Kinv(0, 2),
            Sym::S(3),
            Sym::Y(1),
            Sym::Dy(0),
            Sym::B(1),
            Sym::Xi(5),
            Sym::Theta(40),
        ];
        let mut seen = std::collections::HashSet::new();
        for q in all {
            let v = s.var(q);
            assert!(seen.insert(v), "{q:?} collides");
            assert_eq!(s.sym(v), q);
        }
    }
}
