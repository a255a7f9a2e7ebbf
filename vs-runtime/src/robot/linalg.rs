//! Allocation-free solves with the joint-space mass matrix.

use nalgebra::{Cholesky, SMatrix, SVector};

/// Solves `h x = b` for a symmetric `h`: Cholesky when `h` is positive definite,
/// otherwise the pseudo-inverse solution from a Jacobi eigendecomposition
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

/// Solves `h x = b` for a symmetric positive definite `h` by an `L D Lᵀ`
/// factorization (no square roots; loops over the const `N`, unrolled). `None` when a
/// pivot is not above `1e-12` times its diagonal entry (`h` not clearly positive
/// definite) or the solution is not finite: use [`solve_symmetric`] then.
#[inline(always)]
pub(crate) fn solve_ldlt<const N: usize>(
    h: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    // l[(i, j)] = L_ij (i > j), w[(i, j)] = L_ij d_j.
    let mut l = SMatrix::<f64, N, N>::zeros();
    let mut w = SMatrix::<f64, N, N>::zeros();
    let mut dinv = [0.0; N];
    for j in 0..N {
        let mut d = h[(j, j)];
        for k in 0..j {
            d -= w[(j, k)] * l[(j, k)];
        }
        if d.is_nan() || d <= 1e-12 * h[(j, j)] {
            return None;
        }
        let di = 1.0 / d;
        dinv[j] = di;
        for i in j + 1..N {
            let mut x = h[(i, j)];
            for k in 0..j {
                x -= w[(i, k)] * l[(j, k)];
            }
            w[(i, j)] = x;
            l[(i, j)] = x * di;
        }
    }
    let mut x = *b;
    for i in 0..N {
        for k in 0..i {
            x[i] -= l[(i, k)] * x[k];
        }
    }
    for i in 0..N {
        x[i] *= dinv[i];
    }
    for i in (0..N).rev() {
        for k in i + 1..N {
            x[i] -= l[(k, i)] * x[k];
        }
    }
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Minimum-norm least-squares solution of `h x = b` for symmetric `h`.
pub(crate) fn pseudo_inverse_solve<const N: usize>(
    h: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> SVector<f64, N> {
    if h.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return SVector::from_element(f64::NAN);
    }
    let (lambda, v) = jacobi_eigen(&((h + h.transpose()) * 0.5));
    let lmax = lambda.iter().fold(0.0_f64, |m, l| m.max(l.abs()));
    let tol = 1e-12 * lmax;
    let mut x = SVector::zeros();
    for i in 0..N {
        if lambda[i].abs() > tol {
            let col = v.column(i);
            x += col * (col.dot(b) / lambda[i]);
        }
    }
    x
}

/// Eigenvalues and eigenvectors (columns) of a symmetric matrix, cyclic Jacobi.
fn jacobi_eigen<const N: usize>(a: &SMatrix<f64, N, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let mut a = *a;
    let mut v = SMatrix::<f64, N, N>::identity();
    let scale = a.norm_squared();
    for _sweep in 0..100 {
        let mut off = 0.0;
        for p in 0..N {
            for q in p + 1..N {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off <= 1e-32 * scale || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                for k in 0..N {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
    (SVector::from_fn(|i, _| a[(i, i)]), v)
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
    fn ldlt_solves_and_refuses_non_definite() {
        let h = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let x = solve_ldlt(&h, &b).unwrap();
        assert!((h * x - b).norm() < 1e-14);
        assert!((x - solve_symmetric(&h, &b)).norm() < 1e-15);
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, -3.0);
        assert!(solve_ldlt(&indefinite, &b).is_none());
        let singular = Matrix3::new(2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        assert!(solve_ldlt(&singular, &b).is_none());
        assert!(solve_ldlt(&(h * f64::NAN), &b).is_none());
        assert!(solve_ldlt(&h, &(b * f64::INFINITY)).is_none());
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
