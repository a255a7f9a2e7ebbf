//! Shared helpers for the cross-crate tests: a seeded RNG, random camera
//! poses and geometry that the camera sees, twist finite differences, and a counting
//! global allocator.
#![allow(clippy::needless_range_loop)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::{Matrix3, Rotation3, Vector3};
use vs_runtime::camera::NoiseRng;
use vs_runtime::feature::{Mat3, Vec3};

/// A seeded, reproducible generator: the runtime's SplitMix64 ([`NoiseRng`]).
pub struct Rng(NoiseRng);

impl Rng {
    /// A generator with a seed.
    pub fn new(seed: u64) -> Rng {
        Rng(NoiseRng::new(seed))
    }
    /// Uniform in [a, b).
    pub fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.0.uniform()
    }
    /// A vector with entries uniform in [a, b).
    pub fn vec3(&mut self, a: f64, b: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(a, b), self.uniform(a, b), self.uniform(a, b))
    }
    /// A random rotation (axis-angle with a random axis and angle).
    pub fn rotation(&mut self) -> Rotation3<f64> {
        let axis = self.vec3(-1.0, 1.0);
        Rotation3::new(axis * self.uniform(0.0, 3.0) / axis.norm().max(1e-9))
    }
}

/// A camera pose: rotation (columns = camera axes in the base frame) and origin (m).
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    /// Rotation, base ← camera.
    pub r: Matrix3<f64>,
    /// Camera origin in the base frame (m).
    pub t: Vector3<f64>,
}

impl Pose {
    /// Rows of R as arrays.
    pub fn r_arr(&self) -> Mat3 {
        let r = &self.r;
        [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ]
    }
    /// t as an array.
    pub fn t_arr(&self) -> Vec3 {
        [self.t.x, self.t.y, self.t.z]
    }
    /// c = Rᵀ t.
    pub fn c_arr(&self) -> Vec3 {
        let c = self.r.transpose() * self.t;
        [c.x, c.y, c.z]
    }
    /// Base-frame point from camera coordinates.
    pub fn to_base(&self, xc: Vector3<f64>) -> Vector3<f64> {
        self.r * xc + self.t
    }
    /// The pose after moving for time `h` with the body twist `xi = (v, ω)` (camera frame).
    pub fn moved(&self, xi: &[f64; 6], h: f64) -> Pose {
        let v = Vector3::new(xi[0], xi[1], xi[2]);
        let w = Vector3::new(xi[3], xi[4], xi[5]);
        // exact screw motion for a constant body twist: T(h) = T exp(h [xi])
        let rot = Rotation3::new(w * h);
        let th = (w * h).norm();
        let wx = (w * h).cross_matrix();
        let vmat = if th < 1e-12 {
            Matrix3::identity() + wx * 0.5
        } else {
            Matrix3::identity()
                + wx * ((1.0 - th.cos()) / (th * th))
                + wx * wx * ((th - th.sin()) / (th * th * th))
        };
        Pose {
            r: self.r * rot.matrix(),
            t: self.t + self.r * (vmat * (v * h)),
        }
    }
}

/// Typical intrinsics (pixels) with a small skew, so that skew terms are tested.
pub fn intrinsics(rng: &mut Rng) -> Mat3 {
    [
        [
            rng.uniform(600.0, 900.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(300.0, 340.0),
        ],
        [0.0, rng.uniform(600.0, 900.0), rng.uniform(220.0, 260.0)],
        [0.0, 0.0, 1.0],
    ]
}

/// A random camera pose and geometry `lambda` for a feature with the given
/// parameter kinds, placed in front of the camera (depths 1–3 m).
pub fn random_config(
    rng: &mut Rng,
    kinds: &[(&str, &str, usize, usize)],
    nl: usize,
) -> (Pose, Vec<f64>) {
    let pose = Pose {
        r: *rng.rotation().matrix(),
        t: rng.vec3(-1.0, 1.0),
    };
    let mut lambda = vec![0.0; nl];
    for &(_, kind, off, _) in kinds {
        let p = pose.to_base(Vector3::new(
            rng.uniform(-0.6, 0.6),
            rng.uniform(-0.5, 0.5),
            rng.uniform(1.0, 3.0),
        ));
        let u = rng.vec3(-1.0, 1.0).normalize();
        match kind {
            "point" => lambda[off..off + 3].copy_from_slice(p.as_slice()),
            "direction" => lambda[off..off + 3].copy_from_slice(u.as_slice()),
            "line" => {
                let m = p.cross(&u);
                lambda[off..off + 3].copy_from_slice(u.as_slice());
                lambda[off + 3..off + 6].copy_from_slice(m.as_slice());
            }
            other => panic!("unknown kind {other}"),
        }
    }
    (pose, lambda)
}

/// A random twist with linear part in m/s and angular part in rad/s.
pub fn random_twist(rng: &mut Rng) -> [f64; 6] {
    let mut xi = [0.0; 6];
    for (i, x) in xi.iter_mut().enumerate() {
        *x = if i < 3 {
            rng.uniform(-0.3, 0.3)
        } else {
            rng.uniform(-0.5, 0.5)
        };
    }
    xi
}

/// `|a − b| ≤ rel · scale`, with a readable failure message.
pub fn assert_close(what: &str, a: f64, b: f64, rel: f64, scale: f64) {
    let tol = rel * scale.max(a.abs()).max(b.abs()).max(1e-300);
    assert!(
        (a - b).abs() <= tol,
        "{what}: {a:e} vs {b:e} (difference {:e}, tolerance {tol:e})",
        (a - b).abs()
    );
}

// ----- allocation counter --------------------------------------------------------------

/// A global allocator that counts the allocations of each thread (tests run on several
/// threads; each counts its own). A test binary installs it with
/// `#[global_allocator] static GLOBAL: vs_tests::CountingAlloc = vs_tests::CountingAlloc;`
/// and reads [`allocations`] before and after the code under test.
pub struct CountingAlloc;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call unchanged to the system allocator; the counter is a
// const-initialized thread-local `Cell` without destructor, so touching it never
// allocates or re-enters the allocator.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations (and reallocations) counted on this thread so far by [`CountingAlloc`].
pub fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}
