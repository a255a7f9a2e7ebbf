//! Rendering: what a calibrated pinhole camera at a pose sees of a scene of visible
//! primitives given in the base frame.
//!
//! Conventions of `docs/DESIGN.md`: the camera pose is `(R, t)` with the columns of `R`
//! the camera axes in the base frame and `t` the camera origin (m); a base-frame point
//! `x` is `x_c = Rᵀ (x − t)` in the camera frame; its image is
//! `(fu x_c/z_c + s y_c/z_c + u0, fv y_c/z_c + v0)` in pixels, pixel centres at integer
//! coordinates (§7).
//!
//! Each pixel's value is the area fraction of it that a primitive covers, estimated by
//! `supersample × supersample` samples on a regular grid, composed over the background
//! (`v ← v + (foreground − v) · coverage`, primitives in order); then an optional Gaussian
//! blur (σ in pixels, a lens's defocus) and sensor noise (Gaussian, σ in grey levels,
//! from the seeded [`NoiseRng`]), rounded and clamped to 0..=255. The same inputs and seed
//! give the same bytes.
//!
//! **Approximation (stated):** a [`Primitive::Dot`] (a sphere of radius `radius`) is drawn
//! as the disc of radius `fu · radius / z_c` around the image of its centre. A real
//! sphere images as an ellipse whose centroid is off the image of the centre by a
//! relative amount of order `(radius / z_c)²` away from the optical axis; with this disc
//! a detected centroid measures the projected centre itself. A segment of a 3-D line is
//! exact (a line images as a line), drawn with a constant width in pixels.

use vs_runtime::camera::NoiseRng;

use crate::image::GrayImage;

/// A calibrated camera at a pose, with its image size.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// `R` by rows: `r[i][j] = R(i, j)`, the columns of `R` are the camera axes in the base
    /// frame.
    pub r: [[f64; 3]; 3],
    /// Camera origin in the base frame (m).
    pub t: [f64; 3],
    /// Intrinsics `[fu, fv, u0, v0, s]` (pixels).
    pub intrinsics: [f64; 5],
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Smallest depth drawn (m): a point nearer than this (or behind the camera) is not
    /// visible; a segment is clipped to it.
    pub min_depth: f64,
}

impl View {
    /// A view with `min_depth` 0.01 m.
    pub fn new(
        r: [[f64; 3]; 3],
        t: [f64; 3],
        intrinsics: [f64; 5],
        width: usize,
        height: usize,
    ) -> Self {
        View {
            r,
            t,
            intrinsics,
            width,
            height,
            min_depth: 0.01,
        }
    }

    /// `x_c = Rᵀ (x − t)`: a base-frame point in the camera frame (m).
    pub fn to_camera(&self, x: &[f64; 3]) -> [f64; 3] {
        let d = [x[0] - self.t[0], x[1] - self.t[1], x[2] - self.t[2]];
        let r = &self.r;
        [
            r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2],
            r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2],
            r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2],
        ]
    }

    /// The image `(u, v)` (pixels) of a camera-frame point with `z > 0`.
    pub fn pixel_of_camera(&self, xc: &[f64; 3]) -> [f64; 2] {
        let [fu, fv, u0, v0, s] = self.intrinsics;
        let (x, y) = (xc[0] / xc[2], xc[1] / xc[2]);
        [fu * x + s * y + u0, fv * y + v0]
    }

    /// The image of a base-frame point, `None` when it is nearer than `min_depth`.
    pub fn project(&self, x: &[f64; 3]) -> Option<[f64; 2]> {
        let xc = self.to_camera(x);
        (xc[2] >= self.min_depth).then(|| self.pixel_of_camera(&xc))
    }
}

/// A visible primitive of the scene, in the base frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// A sphere (a dot on the image; see the module docs for the approximation).
    Dot {
        /// Centre (m, base frame).
        center: [f64; 3],
        /// Radius (m).
        radius: f64,
    },
    /// A segment of a 3-D line, drawn `width` pixels wide.
    Segment {
        /// One end (m, base frame).
        a: [f64; 3],
        /// The other end (m, base frame).
        b: [f64; 3],
        /// Width on the image (pixels).
        width: f64,
    },
}

/// How an image is formed.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Background grey level (0–255).
    pub background: f64,
    /// Grey level of the primitives (0–255).
    pub foreground: f64,
    /// Samples per pixel side for anti-aliasing (coverage in steps of 1/n²; at least 1).
    pub supersample: usize,
    /// Gaussian blur σ (pixels); 0 for none.
    pub blur_sigma: f64,
    /// Sensor noise σ (grey levels); 0 for none.
    pub noise_sigma: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for RenderSettings {
    /// A dark background (20), bright primitives (230), 8 × 8 samples per pixel, no blur,
    /// no noise, seed 0.
    fn default() -> Self {
        RenderSettings {
            background: 20.0,
            foreground: 230.0,
            supersample: 8,
            blur_sigma: 0.0,
            noise_sigma: 0.0,
            seed: 0,
        }
    }
}

/// Half the diagonal of a pixel (px): the farthest a point of a pixel is from its centre.
const HALF_DIAGONAL: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// A primitive on the image: a disc or a thick 2-D segment (pixels).
enum Shape {
    Disc { c: [f64; 2], rho: f64 },
    Bar { a: [f64; 2], b: [f64; 2], half: f64 },
}

impl Shape {
    /// Signed distance of the image point `p` from the shape's boundary (px; negative
    /// inside). It is 1-Lipschitz, so a pixel whose centre is more than √2/2 from the
    /// boundary is entirely inside or outside.
    fn signed_distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            Shape::Disc { c, rho } => ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt() - rho,
            Shape::Bar { a, b, half } => {
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let (px, py) = (p[0] - a[0], p[1] - a[1]);
                let len2 = ex * ex + ey * ey;
                let s = if len2 > 0.0 {
                    ((px * ex + py * ey) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                ((px - s * ex).powi(2) + (py - s * ey).powi(2)).sqrt() - half
            }
        }
    }

    /// Whether the image point `p` is inside.
    fn contains(&self, p: [f64; 2]) -> bool {
        self.signed_distance(p) <= 0.0
    }

    /// Pixel bounds `[u_min, u_max] × [v_min, v_max]` (continuous coordinates).
    fn bounds(&self) -> [f64; 4] {
        match *self {
            Shape::Disc { c, rho } => [c[0] - rho, c[0] + rho, c[1] - rho, c[1] + rho],
            Shape::Bar { a, b, half } => [
                a[0].min(b[0]) - half,
                a[0].max(b[0]) + half,
                a[1].min(b[1]) - half,
                a[1].max(b[1]) + half,
            ],
        }
    }
}

/// The image shape of a primitive, `None` when nothing of it is in front of the camera.
fn shape(view: &View, p: &Primitive) -> Option<Shape> {
    match p {
        Primitive::Dot { center, radius } => {
            let xc = view.to_camera(center);
            if xc[2] < view.min_depth {
                return None;
            }
            Some(Shape::Disc {
                c: view.pixel_of_camera(&xc),
                rho: view.intrinsics[0] * radius / xc[2],
            })
        }
        Primitive::Segment { a, b, width } => {
            let (mut ac, mut bc) = (view.to_camera(a), view.to_camera(b));
            let zmin = view.min_depth;
            if ac[2] < zmin && bc[2] < zmin {
                return None;
            }
            // clip the part nearer than min_depth
            if ac[2] < zmin || bc[2] < zmin {
                let s = (zmin - ac[2]) / (bc[2] - ac[2]);
                let cut = [
                    ac[0] + s * (bc[0] - ac[0]),
                    ac[1] + s * (bc[1] - ac[1]),
                    zmin,
                ];
                if ac[2] < zmin {
                    ac = cut;
                } else {
                    bc = cut;
                }
            }
            Some(Shape::Bar {
                a: view.pixel_of_camera(&ac),
                b: view.pixel_of_camera(&bc),
                half: 0.5 * width,
            })
        }
    }
}

/// Renders `scene` as `view` sees it (see the module docs).
pub fn render(view: &View, scene: &[Primitive], settings: &RenderSettings) -> GrayImage {
    let (w, h) = (view.width, view.height);
    let mut acc = vec![settings.background; w * h];
    let n = settings.supersample.max(1);
    let step = 1.0 / n as f64;
    for p in scene {
        let Some(sh) = shape(view, p) else { continue };
        let [u0, u1, v0, v1] = sh.bounds();
        if !(u0.is_finite() && u1.is_finite() && v0.is_finite() && v1.is_finite()) {
            continue;
        }
        // pixels whose square [i − ½, i + ½] × [j − ½, j + ½] meets the bounds
        let lo = |x: f64, max: usize| (x + 0.5).floor().clamp(0.0, max as f64) as usize;
        let (i0, i1) = (lo(u0, w), lo(u1, w.saturating_sub(1)) + 1);
        let (j0, j1) = (lo(v0, h), lo(v1, h.saturating_sub(1)) + 1);
        for j in j0..j1.min(h) {
            for i in i0..i1.min(w) {
                // whole pixels in or out from the centre's distance; the rim supersampled
                let d = sh.signed_distance([i as f64, j as f64]);
                let cov = if d >= HALF_DIAGONAL {
                    0.0
                } else if d <= -HALF_DIAGONAL {
                    1.0
                } else {
                    let mut inside = 0usize;
                    for a in 0..n {
                        for b in 0..n {
                            let x = i as f64 - 0.5 + (b as f64 + 0.5) * step;
                            let y = j as f64 - 0.5 + (a as f64 + 0.5) * step;
                            inside += usize::from(sh.contains([x, y]));
                        }
                    }
                    inside as f64 / (n * n) as f64
                };
                if cov > 0.0 {
                    let v = &mut acc[j * w + i];
                    *v += (settings.foreground - *v) * cov;
                }
            }
        }
    }
    if settings.blur_sigma > 0.0 {
        blur(&mut acc, w, h, settings.blur_sigma);
    }
    let mut rng = NoiseRng::new(settings.seed);
    let data = acc
        .iter()
        .map(|&v| {
            let v = if settings.noise_sigma > 0.0 {
                v + settings.noise_sigma * rng.normal()
            } else {
                v
            };
            v.round().clamp(0.0, 255.0) as u8
        })
        .collect();
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

/// Separable Gaussian blur of σ pixels, kernel radius ⌈3σ⌉, edges replicated.
fn blur(img: &mut [f64], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let mut k: Vec<f64> = (-r..=r)
        .map(|x| (-(x * x) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= sum);
    let mut tmp = vec![0.0; w * h];
    let clamp = |x: isize, n: usize| x.clamp(0, n as isize - 1) as usize;
    for j in 0..h {
        for i in 0..w {
            let mut s = 0.0;
            for (o, kv) in (-r..=r).zip(&k) {
                s += kv * img[j * w + clamp(i as isize + o, w)];
            }
            tmp[j * w + i] = s;
        }
    }
    for j in 0..h {
        for i in 0..w {
            let mut s = 0.0;
            for (o, kv) in (-r..=r).zip(&k) {
                s += kv * tmp[clamp(j as isize + o, h) * w + i];
            }
            img[j * w + i] = s;
        }
    }
}
