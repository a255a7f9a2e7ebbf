//! Camera model for simulation: intrinsics, image size, field-of-view check,
//! optional seeded measurement noise and the frame rate.
//!
//! # Conventions
//!
//! * Camera frame C: x right, y down, z along the optical axis (DESIGN §1).
//! * Intrinsics `K = [[fu, s, u0], [0, fv, v0], [0, 0, 1]]` in pixels; a camera-frame
//!   point `x_c` projects to `w = (K x_c)[0..2] / x_c.z` (pixels, origin at the top-left
//!   corner of the image, u to the right, v down).
//! * The image covers `0 ≤ u ≤ width`, `0 ≤ v ≤ height` (pixels).
//! * The frame rate is independent of the controller period and of the integration
//!   step: the simulator captures a [`Frame`] every [`Camera::period`] seconds and the
//!   controller uses the latest one (sample and hold, no latency).
//!
//! # Noise
//!
//! [`Camera::noise_std`] is the standard deviation of white Gaussian pixel noise, drawn
//! from a seeded SplitMix64 generator (Box–Muller transform), so a run is reproducible.
//! For a feature with point parameters, every point's image is displaced by
//! `(n_u, n_v) · noise_std` pixels, exactly: the point is moved parallel to the image
//! plane at its own depth, and y **and** the measured signals are computed from the
//! displaced points, as a tracker that mislocates the points would report them. A feature
//! without point parameters (lines, directions) has no pixels to displace; it gets
//! additive noise on y instead, with `noise_std` in the feature's units, and noise-free
//! measured signals. The noisy frame is what the controller and the image history see;
//! the Lyapunov function and the error statistics use the true y.

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::feature::{c_of, FeatureInfo, FeatureModel, Mat3, ObservationBuf, ParamKind, Vec3};

/// Pinhole intrinsics (pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along u (pixels).
    pub fu: f64,
    /// Focal length along v (pixels).
    pub fv: f64,
    /// Principal point u (pixels).
    pub u0: f64,
    /// Principal point v (pixels).
    pub v0: f64,
    /// Skew (pixels), usually 0.
    pub skew: f64,
}

impl Intrinsics {
    /// `K` by rows.
    pub fn matrix(&self) -> Mat3 {
        [
            [self.fu, self.skew, self.u0],
            [0.0, self.fv, self.v0],
            [0.0, 0.0, 1.0],
        ]
    }
}

/// Why a camera frame could not be used: the feature is not (fully) visible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ViewCondition {
    /// A point of the feature projects outside the image. `bbox` is the pixel bounding
    /// box `[u_min, v_min, u_max, v_max]` of the feature's points.
    OutOfView {
        /// Pixel bounding box of the feature's points.
        bbox: [f64; 4],
    },
    /// A point of the feature is closer to the camera plane than
    /// [`Camera::min_depth`] (or behind the camera). `min_depth` is its depth (m).
    TooClose {
        /// Smallest camera depth of the feature's points (m).
        min_depth: f64,
    },
    /// The observation is not finite (degenerate geometry, e.g. a line through the
    /// optical centre).
    NonFinite,
}

impl std::fmt::Display for ViewCondition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ViewCondition::OutOfView { bbox } => write!(
                f,
                "the feature left the field of view (pixel bounding box u ∈ [{:.1}, {:.1}], v ∈ [{:.1}, {:.1}])",
                bbox[0], bbox[2], bbox[1], bbox[3]
            ),
            ViewCondition::TooClose { min_depth } => {
                write!(f, "a feature point is too close to or behind the camera (depth {min_depth:.4} m)")
            }
            ViewCondition::NonFinite => write!(f, "the observation is not finite (degenerate view)"),
        }
    }
}

/// One camera image: the (possibly noisy) feature value, the measured signals and the
/// camera pose at capture time (known from the joint encoders). Its buffers are sized
/// once for a feature ([`Frame::new`]) and refilled by [`Camera::capture`].
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Capture time (s).
    pub t: f64,
    /// Measured feature value y (feature units, noise included; m values).
    pub y: Vec<f64>,
    /// Measured signals s (noise-free, see the module docs).
    pub s: Vec<f64>,
    /// Camera rotation in the base frame at capture (columns are the camera axes).
    pub r: Mat3,
    /// `c = rᵀ t` at capture (m), t the camera origin in the base frame.
    pub c: Vec3,
}

impl Frame {
    /// A zeroed frame for feature `info` (allocates; once, outside any loop).
    pub fn new(info: &FeatureInfo) -> Self {
        Self {
            t: 0.0,
            y: vec![0.0; info.m],
            s: vec![0.0; info.s],
            r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            c: [0.0; 3],
        }
    }
}

/// The buffers [`Camera::capture`] works in, sized once for a feature.
#[derive(Clone, Debug)]
pub struct CaptureBuffers {
    obs: ObservationBuf,
    noisy: ObservationBuf,
    lambda: Vec<f64>,
    scratch: Vec<f64>,
}

impl CaptureBuffers {
    /// Buffers for `feature` (allocates; once, outside any loop).
    pub fn new(feature: &dyn FeatureModel) -> Self {
        Self {
            obs: ObservationBuf::new(feature.info()),
            noisy: ObservationBuf::new(feature.info()),
            lambda: vec![0.0; feature.info().l],
            scratch: vec![0.0; feature.scratch_len()],
        }
    }

    /// The noise-free observation of the last [`Camera::capture`] (or
    /// [`Camera::observe_into`]).
    pub fn observation(&self) -> &ObservationBuf {
        &self.obs
    }

    /// The observation buffer and the feature's evaluation scratch, to call
    /// [`FeatureModel::observe`] directly (without the field-of-view check).
    pub fn parts_mut(&mut self) -> (&mut ObservationBuf, &mut [f64]) {
        (&mut self.obs, &mut self.scratch)
    }
}

/// The project's one seeded generator: SplitMix64 from `rand_xoshiro` (the rand
/// project's implementation of Vigna's reference), with a Box–Muller normal sampler
/// (allocation-free, reproducible across platforms). Every seeded random choice of the
/// workspace (camera noise, test states, the generator's samplers) draws from it.
#[derive(Clone, Debug)]
pub struct NoiseRng {
    rng: rand_xoshiro::SplitMix64,
    spare: Option<f64>,
}

impl NoiseRng {
    /// A generator from a seed (the SplitMix64 state starts at `seed ^ 0x9E3779B97F4A7C15`,
    /// so seed 0 is not the all-zero state).
    pub fn new(seed: u64) -> Self {
        use rand_core::SeedableRng;
        Self {
            rng: rand_xoshiro::SplitMix64::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15),
            spare: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        rand_core::Rng::next_u64(&mut self.rng)
    }

    /// Uniform in (0, 1].
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal sample.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let rad = (-2.0 * u1.ln()).sqrt();
        let (sn, cs) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(rad * sn);
        rad * cs
    }
}

/// A calibrated pinhole camera with a finite image, a frame rate and optional noise.
#[derive(Clone, Debug)]
pub struct Camera {
    /// Intrinsics (pixels).
    pub intrinsics: Intrinsics,
    /// Image width (pixels).
    pub width: f64,
    /// Image height (pixels).
    pub height: f64,
    /// Time between frames (s), e.g. 0.01 for 100 fps.
    pub period: f64,
    /// Smallest admissible depth of a feature point (m).
    pub min_depth: f64,
    /// Standard deviation of the pixel noise (pixels; see the module docs for features
    /// without points, where it is in the feature's units). 0: none.
    pub noise_std: f64,
    rng: NoiseRng,
    k: Mat3,
}

impl Camera {
    /// A camera; `rate` in frames per second, `seed` for the noise.
    pub fn new(
        intrinsics: Intrinsics,
        width: f64,
        height: f64,
        rate: f64,
        min_depth: f64,
        noise_std: f64,
        seed: u64,
    ) -> Self {
        Self {
            intrinsics,
            width,
            height,
            period: 1.0 / rate,
            min_depth,
            noise_std,
            rng: NoiseRng::new(seed),
            k: intrinsics.matrix(),
        }
    }

    /// `K` by rows (pixels).
    pub fn k(&self) -> &Mat3 {
        &self.k
    }

    /// Field-of-view and depth check of an observation.
    ///
    /// # Errors
    /// The [`ViewCondition`] that makes the observation unusable.
    pub fn check(&self, o: &ObservationBuf) -> Result<(), ViewCondition> {
        if o.y
            .iter()
            .chain(o.s.iter())
            .chain(o.z.iter())
            .any(|v| !v.is_finite())
        {
            return Err(ViewCondition::NonFinite);
        }
        // A feature without points has min_depth = +∞ and an empty box: always visible.
        if o.min_depth.is_finite() || o.min_depth.is_nan() {
            if !(o.min_depth >= self.min_depth) {
                return Err(ViewCondition::TooClose {
                    min_depth: o.min_depth,
                });
            }
            let b = o.bbox;
            if !(b[0] >= 0.0 && b[1] >= 0.0 && b[2] <= self.width && b[3] <= self.height) {
                return Err(ViewCondition::OutOfView { bbox: b });
            }
        }
        Ok(())
    }

    /// What the camera at pose `(r, t)` (rotation in the base frame, origin in m) sees of
    /// the true geometry `lambda`, noise-free, with the field-of-view check, into
    /// `buf` ([`CaptureBuffers::observation`]). Allocation-free.
    ///
    /// # Errors
    /// The [`ViewCondition`] when the feature is not fully visible.
    pub fn observe_into(
        &self,
        feature: &dyn FeatureModel,
        r: &Mat3,
        t: &Vec3,
        lambda: &[f64],
        buf: &mut CaptureBuffers,
    ) -> Result<(), ViewCondition> {
        feature.observe(r, t, &self.k, lambda, &mut buf.obs, &mut buf.scratch);
        self.check(&buf.obs)
    }

    /// [`Camera::observe_into`] into fresh buffers (allocates: for set-up code).
    ///
    /// # Errors
    /// The [`ViewCondition`] when the feature is not fully visible.
    pub fn observe(
        &self,
        feature: &dyn FeatureModel,
        r: &Mat3,
        t: &Vec3,
        lambda: &[f64],
    ) -> Result<ObservationBuf, ViewCondition> {
        let mut buf = CaptureBuffers::new(feature);
        self.observe_into(feature, r, t, lambda, &mut buf)?;
        Ok(buf.obs)
    }

    /// `lambda` with every point parameter moved parallel to the image plane at its own
    /// depth so that its image moves by `noise_std · (n_u, n_v)` pixels (n standard
    /// normal), into `out`.
    fn displace_points(
        &mut self,
        info: &FeatureInfo,
        r: &Mat3,
        t: &Vec3,
        lambda: &[f64],
        out: &mut [f64],
    ) {
        out.copy_from_slice(lambda);
        let (fu, skew, fv) = (self.k[0][0], self.k[0][1], self.k[1][1]);
        for par in &info.params {
            if par.kind != ParamKind::Point {
                continue;
            }
            let off = par.offset;
            // camera coordinates x_c = Rᵀ (x − t)
            let d = [
                lambda[off] - t[0],
                lambda[off + 1] - t[1],
                lambda[off + 2] - t[2],
            ];
            let mut xc = [0.0; 3];
            for (i, x) in xc.iter_mut().enumerate() {
                *x = r[0][i] * d[0] + r[1][i] * d[1] + r[2][i] * d[2];
            }
            let du = self.noise_std * self.rng.normal();
            let dv = self.noise_std * self.rng.normal();
            // u = (fu x + s y)/z + u0, v = fv y/z + v0 at fixed z
            let dyc = xc[2] * dv / fv;
            let dxc = (xc[2] * du - skew * dyc) / fu;
            xc[0] += dxc;
            xc[1] += dyc;
            for i in 0..3 {
                out[off + i] = r[i][0] * xc[0] + r[i][1] * xc[1] + r[i][2] * xc[2] + t[i];
            }
        }
    }

    /// Captures a frame at time `t_now` (s) into `frame`: observes, checks the field of
    /// view and adds the noise to y. Allocation-free; `frame` is unchanged on error.
    ///
    /// # Errors
    /// The [`ViewCondition`] when the feature is not fully visible.
    #[allow(clippy::too_many_arguments)]
    pub fn capture(
        &mut self,
        feature: &dyn FeatureModel,
        t_now: f64,
        r: &Mat3,
        t: &Vec3,
        lambda: &[f64],
        buf: &mut CaptureBuffers,
        frame: &mut Frame,
    ) -> Result<(), ViewCondition> {
        self.observe_into(feature, r, t, lambda, buf)?;
        frame.y.copy_from_slice(&buf.obs.y);
        frame.s.copy_from_slice(&buf.obs.s);
        if self.noise_std > 0.0 {
            let info = feature.info();
            if info.has_points() {
                self.displace_points(info, r, t, lambda, &mut buf.lambda);
                feature.observe(r, t, &self.k, &buf.lambda, &mut buf.noisy, &mut buf.scratch);
                frame.y.copy_from_slice(&buf.noisy.y);
                frame.s.copy_from_slice(&buf.noisy.s);
            } else {
                for yi in &mut frame.y {
                    *yi += self.noise_std * self.rng.normal();
                }
            }
        }
        frame.t = t_now;
        frame.r = *r;
        frame.c = c_of(r, t);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stream is Vigna's reference SplitMix64 (splitmix64.c): state 1234567 gives
    /// 6457827717110365317, 3203168211198807973, 9817491932198370423, … (the values
    /// published with the reference implementation), and the seeds used before the
    /// switch to `rand_xoshiro` give the same numbers as the old hand-written generator.
    #[test]
    fn stream_is_the_reference_splitmix64() {
        let mut rng = NoiseRng::new(1_234_567 ^ 0x9E37_79B9_7F4A_7C15);
        assert_eq!(rng.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(rng.next_u64(), 3_203_168_211_198_807_973);
        assert_eq!(rng.next_u64(), 9_817_491_932_198_370_423);
        // the old generator, written out
        let mut state: u64 = 7 ^ 0x9E37_79B9_7F4A_7C15;
        let mut old = move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let mut rng = NoiseRng::new(7);
        for _ in 0..100 {
            assert_eq!(rng.next_u64(), old());
        }
    }

    #[test]
    fn normal_samples_have_unit_variance() {
        let mut rng = NoiseRng::new(7);
        let n = 20_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = rng.normal();
            s1 += x;
            s2 += x * x;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
    }

    #[test]
    fn fov_check() {
        let cam = Camera::new(
            Intrinsics {
                fu: 800.0,
                fv: 800.0,
                u0: 320.0,
                v0: 240.0,
                skew: 0.0,
            },
            640.0,
            480.0,
            100.0,
            0.05,
            0.0,
            1,
        );
        let mut o = ObservationBuf {
            y: vec![0.0],
            s: vec![],
            z: vec![1.0],
            min_depth: 1.0,
            bbox: [10.0, 10.0, 600.0, 400.0],
        };
        assert_eq!(cam.check(&o), Ok(()));
        o.bbox[2] = 641.0;
        assert!(matches!(
            cam.check(&o),
            Err(ViewCondition::OutOfView { .. })
        ));
        o.min_depth = -0.5;
        assert_eq!(
            cam.check(&o),
            Err(ViewCondition::TooClose { min_depth: -0.5 })
        );
        let o2 = ObservationBuf {
            y: vec![0.3],
            s: vec![],
            z: vec![1.0],
            min_depth: f64::INFINITY,
            bbox: [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
        };
        assert_eq!(cam.check(&o2), Ok(()));
        let o3 = ObservationBuf {
            y: vec![f64::NAN],
            ..o2.clone()
        };
        assert_eq!(cam.check(&o3), Err(ViewCondition::NonFinite));
        assert!((cam.period - 0.01).abs() < 1e-15);
    }
}
