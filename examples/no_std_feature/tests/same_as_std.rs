//! The `Math::Libm` modules of this (`#![no_std]`) crate against the default,
//! `std` modules of `vs-generated`, generated from the same feature files: every
//! function returns the same bits at random inputs. (An integration test links the
//! library as built without `cfg(test)`, i.e. as `#![no_std]`.)
use no_std_feature_example as nostd;

/// xorshift64*: deterministic pseudo-random numbers without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    fn in_range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn array<const N: usize>(&mut self, lo: f64, hi: f64) -> [f64; N] {
        core::array::from_fn(|_| self.in_range(lo, hi))
    }
    /// A random rotation (from a random unit quaternion).
    fn rotation(&mut self) -> [[f64; 3]; 3] {
        let q: [f64; 4] = self.array(-1.0, 1.0);
        let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
        let [w, x, y, z] = q.map(|v| v / n);
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }
    fn intrinsics(&mut self) -> [[f64; 3]; 3] {
        let f = self.in_range(300.0, 1200.0);
        [
            [f, self.in_range(-1.0, 1.0), self.in_range(200.0, 400.0)],
            [
                0.0,
                f * self.in_range(0.9, 1.1),
                self.in_range(150.0, 300.0),
            ],
            [0.0, 0.0, 1.0],
        ]
    }
}

/// Bit patterns of an `f64` or a nested array of them, flattened.
trait Bits {
    fn push_bits(&self, out: &mut Vec<u64>);
}

impl Bits for f64 {
    fn push_bits(&self, out: &mut Vec<u64>) {
        out.push(self.to_bits());
    }
}

impl<T: Bits, const N: usize> Bits for [T; N] {
    fn push_bits(&self, out: &mut Vec<u64>) {
        self.iter().for_each(|v| v.push_bits(out));
    }
}

fn bits(v: &impl Bits) -> Vec<u64> {
    let mut out = Vec::new();
    v.push_bits(&mut out);
    out
}

macro_rules! same_module {
    ($test:ident, $f:ident) => {
        #[test]
        fn $test() {
            use nostd::$f as a;
            use vs_generated::$f as b;
            assert_eq!(
                (a::M, a::THETA_DIM, a::LAMBDA_DIM, a::MEAS_DIM, a::N_POINTS),
                (b::M, b::THETA_DIM, b::LAMBDA_DIM, b::MEAS_DIM, b::N_POINTS)
            );
            assert_eq!(a::THETA_NAMES, b::THETA_NAMES);
            assert_eq!(a::PARAMS, b::PARAMS);
            assert_eq!(a::MEASURED, b::MEASURED);
            let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ a::NAME.len() as u64);
            let mut sqrt_checked = 0;
            for trial in 0..200 {
                let r = rng.rotation();
                let k = rng.intrinsics();
                // points 0.5–3 m in front of the base frame's origin, camera at pose (r, t)
                let mut lambda: [f64; a::LAMBDA_DIM] = rng.array(-1.0, 1.0);
                for p in lambda.chunks_mut(3) {
                    p[2] = 0.5 + 1.25 * (p[2] + 1.0);
                }
                let t: [f64; 3] = rng.array(-0.2, 0.2);
                let (oa, ob) = (
                    a::observe(&r, &t, &k, &lambda),
                    b::observe(&r, &t, &k, &lambda),
                );
                assert_eq!(bits(&oa.y), bits(&ob.y), "observe y, trial {trial}");
                assert_eq!(bits(&oa.s), bits(&ob.s), "observe s, trial {trial}");
                assert_eq!(bits(&oa.z), bits(&ob.z), "observe z, trial {trial}");
                assert_eq!(
                    bits(&oa.points),
                    bits(&ob.points),
                    "observe points, trial {trial}"
                );
                if a::MEAS_DIM > 0 && oa.s.iter().all(|v| v.is_finite()) {
                    sqrt_checked += 1;
                }
                assert_eq!(a::check_depth(&oa.z), b::check_depth(&ob.z));

                let theta = a::theta_of(&lambda);
                assert_eq!(bits(&theta), bits(&b::theta_of(&lambda)), "theta_of");
                let raw: [f64; a::RAW_THETA_DIM] = rng.array(-2.0, 2.0);
                assert_eq!(
                    bits(&a::theta_from_raw(&raw)),
                    bits(&b::theta_from_raw(&raw))
                );

                // the remaining functions at arbitrary (not necessarily consistent) inputs
                let c: [f64; 3] = rng.array(-1.0, 1.0);
                let s: [f64; a::MEAS_DIM] = rng.array(-1.0, 1.0);
                let y: [f64; a::M] = rng.array(-500.0, 500.0);
                let dy: [f64; a::M] = rng.array(-50.0, 50.0);
                let bw: [f64; a::M] = rng.array(0.1, 2.0);
                let th: [f64; a::THETA_DIM] = rng.array(-3.0, 3.0);
                assert_eq!(
                    bits(&a::z_hat(&r, &c, &k, &s, &th)),
                    bits(&b::z_hat(&r, &c, &k, &s, &th))
                );
                assert_eq!(
                    bits(&a::a_c(&r, &c, &k, &s, &y, &th)),
                    bits(&b::a_c(&r, &c, &k, &s, &y, &th))
                );
                assert_eq!(
                    bits(&a::dz_dxi(&r, &c, &k, &s, &th)),
                    bits(&b::dz_dxi(&r, &c, &k, &s, &th))
                );
                assert_eq!(
                    bits(&a::y_c(&r, &c, &k, &s, &y, &dy, &bw)),
                    bits(&b::y_c(&r, &c, &k, &s, &y, &dy, &bw))
                );
                let (wa, za) = a::w_zeta(&r, &c, &k, &s, &y);
                let (wb, zb) = b::w_zeta(&r, &c, &k, &s, &y);
                assert_eq!((bits(&wa), bits(&za)), (bits(&wb), bits(&zb)), "w_zeta");
            }
            if a::MEAS_DIM > 0 {
                assert_eq!(
                    sqrt_checked, 200,
                    "every observe computed a finite square root"
                );
            }
        }
    };
}

same_module!(distance_is_the_same_as_std, distance);
same_module!(points3_is_the_same_as_std, points3);

#[test]
fn libm_sqrt_is_correctly_rounded_like_std() {
    let mut rng = Rng(42);
    for _ in 0..100_000 {
        let x = rng.in_range(0.0, 1.0) * 10f64.powi((rng.next() * 40.0) as i32 - 20);
        assert_eq!(libm::sqrt(x).to_bits(), x.sqrt().to_bits(), "sqrt({x:e})");
    }
}

#[test]
fn the_generated_source_is_core_only() {
    let src = nostd::GENERATED_SOURCE;
    assert!(
        src.contains("::libm::sqrt("),
        "distance normalizes with libm"
    );
    for std_only in [
        "f64::sqrt",
        "std::",
        ".sqrt(",
        ".abs(",
        ".sin(",
        ".cos(",
        "Vec",
        "format!",
        "vec!",
        "String",
        "Box",
    ] {
        assert!(
            !src.contains(std_only),
            "{std_only} in the generated source"
        );
    }
    assert!(
        !src.contains("impl ::vs_runtime"),
        "no runtime trait impl without runtime_crate"
    );
}
