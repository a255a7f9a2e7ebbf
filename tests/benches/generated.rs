//! Speed of the generated functions (`cargo bench -p vs-tests --bench generated`):
//! one call of each function of each built-in feature, in release.
use vs_runtime::feature::Feature;

fn main() {
    divan::main();
}

const R: [[f64; 3]; 3] = [[0.0, -0.6, 0.8], [-1.0, 0.0, 0.0], [0.0, -0.8, -0.6]];
const T: [f64; 3] = [0.2, 0.1, 0.9];
const K: [[f64; 3]; 3] = [[820.0, 0.3, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]];

/// λ, c, θ, s and y of one fixed configuration.
type Inputs<const M: usize, const P: usize, const L: usize, const S: usize> =
    ([f64; L], [f64; 3], [f64; P], [f64; S], [f64; M]);

fn inputs<F, const M: usize, const P: usize, const L: usize, const S: usize>() -> Inputs<M, P, L, S>
where
    F: Feature<M, P, L, S>,
{
    let mut lambda = [0.0; L];
    for (i, l) in lambda.iter_mut().enumerate() {
        *l = 0.3 + 0.17 * i as f64;
    }
    let c = vs_runtime::feature::c_of(&R, &T);
    let o = F::observe(&R, &T, &K, &lambda);
    (lambda, c, F::theta_of(&lambda), o.s, o.y)
}

macro_rules! benches {
    ($($f:ident),*) => { $(
        mod $f {
            use super::*;
            use vs_generated::$f as f;
            type Ft = f::Feature;
            const M: usize = f::M;
            const P: usize = f::THETA_DIM;
            const L: usize = f::LAMBDA_DIM;
            const S: usize = f::MEAS_DIM;

            #[divan::bench]
            fn observe(b: divan::Bencher) {
                let (lam, ..) = inputs::<Ft, M, P, L, S>();
                b.bench(|| f::observe(divan::black_box(&R), &T, &K, divan::black_box(&lam)));
            }
            #[divan::bench]
            fn a_c(b: divan::Bencher) {
                let (_, c, th, s, y) = inputs::<Ft, M, P, L, S>();
                b.bench(|| f::a_c(divan::black_box(&R), &c, &K, &s, &y, divan::black_box(&th)));
            }
            #[divan::bench]
            fn dz_dxi(b: divan::Bencher) {
                let (_, c, th, s, _) = inputs::<Ft, M, P, L, S>();
                b.bench(|| f::dz_dxi(divan::black_box(&R), &c, &K, &s, divan::black_box(&th)));
            }
            #[divan::bench]
            fn y_c(b: divan::Bencher) {
                let (_, c, _, s, y) = inputs::<Ft, M, P, L, S>();
                let dy = y;
                b.bench(|| f::y_c(divan::black_box(&R), &c, &K, &s, &y, divan::black_box(&dy), &[1.0; M]));
            }
            #[divan::bench]
            fn w_zeta(b: divan::Bencher) {
                let (_, c, _, s, y) = inputs::<Ft, M, P, L, S>();
                b.bench(|| f::w_zeta(divan::black_box(&R), &c, &K, &s, divan::black_box(&y)));
            }
        }
    )* };
}

vs_generated::for_each_feature!(benches);
