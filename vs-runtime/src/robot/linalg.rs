//! Allocation-free solves with the joint-space mass matrix.

use nalgebra::{Cholesky, SMatrix, SVector, SymmetricEigen};

/// Solves `h x = b` for a symmetric `h`: Cholesky when `h` is positive definite,
/// otherwise the pseudo-inverse solution from nalgebra's symmetric eigendecomposition
/// (eigenvalues below `1e-12 · max |λ|` are treated as zero). Never panics.
pub(crate) fn solve_symmetric<const N: usize>(
    h: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> SVector<f64, N> {
    if let Some(ch) = Cholesky::new(*h) {
        let x = ch.solve(b);
        if x.iter().all(|v| v.is_finite()) {
            return x;
        }
    }
    pseudo_inverse_solve(h, b)
}

/// Solves `h x = b` for a symmetric positive definite `h` by nalgebra's Cholesky
/// factorization (stack only). `None` when a pivot is not above `1e-12` times its
/// diagonal entry (`h` not clearly positive definite) or the solution is not finite:
/// use [`solve_symmetric`] then.
#[inline(always)]
pub(crate) fn solve_cholesky<const N: usize>(
    h: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    if h.iter().any(|v| v.is_nan()) {
        return None;
    }
    let ch = Cholesky::new(*h)?;
    // nalgebra accepts any positive pivot; refuse the nearly singular ones (a massless
    // direction rounding to a tiny positive pivot) as the pseudo-inverse handles them.
    let l = ch.l_dirty();
    if (0..N).any(|j| l[(j, j)] * l[(j, j)] <= 1e-12 * h[(j, j)] || l[(j, j)].is_nan()) {
        return None;
    }
    let x = ch.solve(b);
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Largest number of joints for which [`pseudo_inverse_solve`] is available.
pub(crate) const PSEUDO_INVERSE_MAX_DOF: usize = 16;

/// Minimum-norm least-squares solution of `h x = b` for symmetric `h`, from nalgebra's
/// symmetric eigendecomposition. nalgebra's `SymmetricEigen` needs a type-level size,
/// so `h` is embedded in a zero-padded 16 × 16 matrix (the padding adds zero
/// eigenvalues whose directions `b` does not reach; they fall below the cut-off like the
/// null space of `h`). All NaN for `N > 16` ([`PSEUDO_INVERSE_MAX_DOF`]) or a
/// non-finite input. On the stack; the cold path of the forward dynamics.
pub(crate) fn pseudo_inverse_solve<const N: usize>(
    h: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> SVector<f64, N> {
    const D: usize = PSEUDO_INVERSE_MAX_DOF;
    if N > D || h.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return SVector::from_element(f64::NAN);
    }
    let padded = SMatrix::<f64, D, D>::from_fn(|i, j| {
        if i < N && j < N {
            0.5 * (h[(i, j)] + h[(j, i)])
        } else {
            0.0
        }
    });
    let bp = SVector::<f64, D>::from_fn(|i, _| if i < N { b[i] } else { 0.0 });
    let eig = SymmetricEigen::new(padded);
    let lmax = eig.eigenvalues.iter().fold(0.0_f64, |m, l| m.max(l.abs()));
    let tol = 1e-12 * lmax;
    let mut x = SVector::<f64, D>::zeros();
    for i in 0..D {
        let l = eig.eigenvalues[i];
        if l.abs() > tol {
            let col = eig.eigenvectors.column(i);
            x += col * (col.dot(&bp) / l);
        }
    }
    SVector::from_fn(|i, _| x[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn positive_definite_uses_cholesky() {
        let h = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let x = solve_symmetric(&h, &b);
        assert!((h * x - b).norm() < 1e-14);
    }

    #[test]
    fn cholesky_solves_and_refuses_non_definite() {
        let h = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let x = solve_cholesky(&h, &b).unwrap();
        assert!((h * x - b).norm() < 1e-14);
        assert!((x - solve_symmetric(&h, &b)).norm() < 1e-15);
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, -3.0);
        assert!(solve_cholesky(&indefinite, &b).is_none());
        let singular = Matrix3::new(2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        assert!(solve_cholesky(&singular, &b).is_none());
        assert!(solve_cholesky(&(h * f64::NAN), &b).is_none());
        assert!(solve_cholesky(&h, &(b * f64::INFINITY)).is_none());
    }

    #[test]
    fn indefinite_is_solved_exactly() {
        let h = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, -3.0);
        let b = Vector3::new(1.0, 1.0, 1.0);
        let x = solve_symmetric(&h, &b);
        assert!((h * x - b).norm() < 1e-12, "{x}");
    }

    #[test]
    fn singular_gives_minimum_norm_least_squares() {
        // Third direction massless: the solution leaves it at zero.
        let h = Matrix3::new(2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        let b = Vector3::new(2.0, 3.0, 5.0);
        let x = solve_symmetric(&h, &b);
        assert!((x - Vector3::new(1.0, 3.0, 0.0)).norm() < 1e-12, "{x}");
        let zero = solve_symmetric(&Matrix3::zeros(), &b);
        assert_eq!(zero, Vector3::zeros());
        let nan = solve_symmetric(&(h * f64::NAN), &b);
        assert!(nan.iter().all(|v| v.is_nan()));
    }
}
