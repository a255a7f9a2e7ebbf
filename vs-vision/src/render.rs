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
//! `supersample × supersample` samples on a regular grid (only for the pixels on a
//! shape's rim; whole pixels inside or outside are 1 or 0), composed over the background
//! (`v ← v + (foreground − v) · coverage`, primitives in order); then an optional Gaussian
//! blur (σ in pixels, a lens's defocus) and sensor noise (Gaussian, σ in grey levels,
//! seeded, each pixel's from a hash of the seed and the pixel, so that a window renders
//! as the whole frame does: [`render_spans`]), rounded and clamped to 0..=255. The same
//! inputs and seed give the same bytes.
//!
//! **Approximation (stated):** a [`Primitive::Dot`] (a sphere of radius `radius`) is drawn
//! as the disc of radius `fu · radius / z_c` around the image of its centre. A real
//! sphere images as an ellipse whose centroid is off the image of the centre by a
//! relative amount of order `(radius / z_c)²` away from the optical axis; with this disc
//! a detected centroid measures the projected centre itself. A segment of a 3-D line is
//! exact (a line images as a line), drawn with a constant width in pixels.

use vs_runtime::camera::NoiseRng;

use crate::image::{ceil, ceil_i64, floor, floor_i64, full_spans, GrayImage, Span};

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
    /// An opaque sphere drawn at grey level `level` over the primitives before it in the
    /// scene (put it last to hide what is behind it: there is no depth test). A
    /// primitive it covers is not detected; one it covers in part is detected with a
    /// biased centroid or fit unless the detector's shape checks refuse it.
    Occluder {
        /// Centre (m, base frame).
        center: [f64; 3],
        /// Radius (m).
        radius: f64,
        /// Grey level (0–255).
        level: f64,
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
    Disc {
        c: [f64; 2],
        rho: f64,
    },
    /// `dir` is the unit vector from `a` to `b` (`[1, 0]` when they coincide), `len` the
    /// distance between them.
    Bar {
        a: [f64; 2],
        b: [f64; 2],
        half: f64,
        dir: [f64; 2],
        len: f64,
    },
}

impl Shape {
    /// Signed distance of the image point `p` from the shape's boundary (px; negative
    /// inside). It is 1-Lipschitz, so a pixel whose centre is more than √2/2 from the
    /// boundary is entirely inside or outside.
    fn signed_distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            Shape::Disc { c, rho } => ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt() - rho,
            Shape::Bar {
                a, half, dir, len, ..
            } => {
                let (px, py) = (p[0] - a[0], p[1] - a[1]);
                let s = px * dir[0] + py * dir[1];
                if s > 0.0 && s < len {
                    // beside the straight part: the distance across it
                    return (py * dir[0] - px * dir[1]).abs() - half;
                }
                let s = s.clamp(0.0, len);
                ((px - s * dir[0]).powi(2) + (py - s * dir[1]).powi(2)).sqrt() - half
            }
        }
    }

    /// The fraction of the `n × n` samples (spacing `step`, on a regular grid) of pixel
    /// `(i, j)` inside the shape, counted one by one.
    fn rim_coverage(&self, i: f64, j: f64, n: usize, step: f64) -> f64 {
        let sample = |k: usize| k as f64 * step + 0.5 * step - 0.5;
        let mut inside = 0usize;
        for r in 0..n {
            for k in 0..n {
                inside += usize::from(self.contains([i + sample(k), j + sample(r)]));
            }
        }
        inside as f64 / (n * n) as f64
    }

    /// Whether the image point `p` is inside.
    fn contains(&self, p: [f64; 2]) -> bool {
        self.signed_distance(p) <= 0.0
    }

    /// The interval of `u` where the row `v = y` meets the shape grown by `grow` px
    /// (`None` where it does not meet it).
    fn row_extent(&self, y: f64, grow: f64) -> Option<(f64, f64)> {
        let disc = |c: [f64; 2], r: f64| {
            let dy = y - c[1];
            (dy.abs() <= r).then(|| {
                let dx = (r * r - dy * dy).sqrt();
                (c[0] - dx, c[0] + dx)
            })
        };
        match *self {
            Shape::Disc { c, rho } => disc(c, rho + grow),
            Shape::Bar {
                a,
                b,
                half,
                dir,
                len,
            } => {
                let r = half + grow;
                // lo ≤ cx x + c0 ≤ hi as an interval of x
                let interval = |cx: f64, c0: f64, lo: f64, hi: f64| {
                    if cx.abs() < 1e-12 {
                        return (c0 >= lo && c0 <= hi)
                            .then_some((f64::NEG_INFINITY, f64::INFINITY));
                    }
                    let (p, q) = ((lo - c0) / cx, (hi - c0) / cx);
                    Some((p.min(q), p.max(q)))
                };
                // the straight part: |n̂ · (p − a)| ≤ r and 0 ≤ dir · (p − a) ≤ len
                let (nx, ny, dy) = (-dir[1], dir[0], y - a[1]);
                let across = interval(nx, ny * dy - nx * a[0], -r, r);
                let along = interval(dir[0], dir[1] * dy - dir[0] * a[0], 0.0, len);
                let slab = across.zip(along).and_then(|(p, q)| {
                    let (lo, hi) = (p.0.max(q.0), p.1.min(q.1));
                    (lo <= hi).then_some((lo, hi))
                });
                // the capsule is convex: the union of its three parts' intervals
                [disc(a, r), disc(b, r), slab]
                    .into_iter()
                    .flatten()
                    .reduce(|x, y| (x.0.min(y.0), x.1.max(y.1)))
            }
        }
    }

    /// Pixel bounds `[u_min, u_max] × [v_min, v_max]` (continuous coordinates).
    fn bounds(&self) -> [f64; 4] {
        match *self {
            Shape::Disc { c, rho } => [c[0] - rho, c[0] + rho, c[1] - rho, c[1] + rho],
            Shape::Bar { a, b, half, .. } => [
                a[0].min(b[0]) - half,
                a[0].max(b[0]) + half,
                a[1].min(b[1]) - half,
                a[1].max(b[1]) + half,
            ],
        }
    }
}

/// The image shape of a primitive and its grey level, `None` when nothing of it is in
/// front of the camera.
fn shape(view: &View, p: &Primitive, settings: &RenderSettings) -> Option<(Shape, f64)> {
    let disc = |center: &[f64; 3], radius: f64| {
        let xc = view.to_camera(center);
        (xc[2] >= view.min_depth).then(|| Shape::Disc {
            c: view.pixel_of_camera(&xc),
            rho: view.intrinsics[0] * radius / xc[2],
        })
    };
    match p {
        Primitive::Dot { center, radius } => Some((disc(center, *radius)?, settings.foreground)),
        Primitive::Occluder {
            center,
            radius,
            level,
        } => Some((disc(center, *radius)?, *level)),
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
            let (a, b) = (view.pixel_of_camera(&ac), view.pixel_of_camera(&bc));
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let dir = if len > 0.0 {
                [(b[0] - a[0]) / len, (b[1] - a[1]) / len]
            } else {
                [1.0, 0.0]
            };
            Some((
                Shape::Bar {
                    a,
                    b,
                    half: 0.5 * width,
                    dir,
                    len,
                },
                settings.foreground,
            ))
        }
    }
}

/// Renders `scene` as `view` sees it (see the module docs).
pub fn render(view: &View, scene: &[Primitive], settings: &RenderSettings) -> GrayImage {
    render_spans(view, scene, settings, &full_spans(view.width, view.height))
}

/// Renders only the pixels of `spans` (a search window: see [`crate::image::Span`]);
/// every other pixel is the background level, without noise. Inside the spans the bytes
/// are those of [`render`] (the noise of a pixel depends only on the seed and the pixel),
/// so a detector that reads only the spans sees the same image. The work is that of the
/// spans' pixels, except with blur, which is computed over the whole frame.
pub fn render_spans(
    view: &View,
    scene: &[Primitive],
    settings: &RenderSettings,
    spans: &[Span],
) -> GrayImage {
    let (w, h) = (view.width, view.height);
    let bg = settings.background.round().clamp(0.0, 255.0) as u8;
    let mut img = GrayImage::filled(w, h, bg);
    let shapes: Vec<(Shape, f64)> = scene
        .iter()
        .filter_map(|p| shape(view, p, settings))
        .filter(|s| s.0.bounds().iter().all(|x| x.is_finite()))
        .collect();
    let noise = Noise::new(settings);
    if settings.blur_sigma > 0.0 {
        let mut acc = vec![settings.background; w * h];
        let mut ext = vec![None; shapes.len()];
        for row in 0..h {
            row_extents(&shapes, row, &mut ext);
            compose_row(
                &shapes,
                &ext,
                settings,
                row,
                0,
                &mut acc[row * w..(row + 1) * w],
            );
        }
        blur(&mut acc, w, h, settings.blur_sigma);
        for s in spans.iter().filter(|s| s.row < h) {
            let end = s.end.min(w);
            let k0 = s.row * w + s.start.min(end);
            let k1 = s.row * w + end;
            noise.levels(&acc[k0..k1], k0, &mut img.data[k0..k1]);
        }
        return img;
    }
    let mut acc = Vec::with_capacity(w);
    let noiseless = settings.noise_sigma <= 0.0;
    // each row's extents computed once (the windows of several tracks share rows)
    let ns = shapes.len();
    let (mut cached, mut row_ext) = (vec![false; h], vec![None; h * ns]);
    for s in spans.iter().filter(|s| s.row < h) {
        let (mut start, mut end) = (s.start.min(w), s.end.min(w));
        let ext = &mut row_ext[s.row * ns..(s.row + 1) * ns];
        if !cached[s.row] {
            row_extents(&shapes, s.row, ext);
            cached[s.row] = true;
        }
        let ext = &*ext;
        if noiseless {
            // without noise a pixel no shape touches is the background the image was
            // filled with (the same byte): compose only where the shapes reach
            let (lo, hi) = ext
                .iter()
                .flatten()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(l, r)| {
                    (a.min(l), b.max(r))
                });
            if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
                continue;
            }
            start = start.max(ceil(lo).max(0.0) as usize);
            end = end.min((floor(hi) + 1.0).max(0.0) as usize);
        }
        if start >= end {
            continue;
        }
        acc.clear();
        acc.resize(end - start, settings.background);
        compose_row(&shapes, ext, settings, s.row, start, &mut acc);
        let k0 = s.row * w + start;
        noise.levels(&acc, k0, &mut img.data[k0..k0 + acc.len()]);
    }
    img
}

/// Bound of the sample indices of [`BarRow`] (samples beyond it, `n × width` samples
/// away, are as far as infinity).
const SAMPLE_LIMIT: i32 = 1_000_000_000;

/// Most samples per pixel side counted row by row on a bar's straight part (more are
/// counted one by one).
const MAX_ROW_SAMPLES: usize = 16;

/// The samples of the pixels of image row `j` inside a bar's straight part (where every
/// sample of a pixel projects inside the segment): sample row `r` of pixel `i` has its
/// samples `k` with `lo[r] − n i ≤ k ≤ hi[r] − n i` inside. Those are the samples `x` of
/// that row with `|n̂ · (x − a)| ≤ half`; as `n i` is an integer, the bounds of one image
/// row serve every pixel of it.
struct BarRow {
    lo: [i32; MAX_ROW_SAMPLES],
    hi: [i32; MAX_ROW_SAMPLES],
    /// `[max lo, min hi, min lo, max hi]` over the sample rows: a pixel whose samples
    /// `n i … n i + n − 1` are within `[max lo, min hi]` is covered, one beyond
    /// `[min lo, max hi]` is not.
    bounds: [i32; 4],
    /// The straight part: pixel centres whose projection on the segment is within
    /// `[along_min, along_max]` (px from `a`).
    along: [f64; 2],
    a: [f64; 2],
    dir: [f64; 2],
}

impl BarRow {
    /// The bounds for row `j` of a bar, `n` samples per pixel side (`None` for a disc,
    /// a bar too short to have a straight part, or more samples than
    /// [`MAX_ROW_SAMPLES`]).
    fn new(sh: &Shape, j: f64, n: usize) -> Option<BarRow> {
        let Shape::Bar {
            a, half, dir, len, ..
        } = *sh
        else {
            return None;
        };
        if n > MAX_ROW_SAMPLES || len <= 2.0 * HALF_DIAGONAL || !len.is_finite() {
            return None;
        }
        let (nx, ny) = (-dir[1], dir[0]);
        let nf = n as f64;
        let (mut lo, mut hi) = ([0i32; MAX_ROW_SAMPLES], [-1i32; MAX_ROW_SAMPLES]);
        // n̂ · (x − a) = nx x + c_r on sample row r, c_r = c_0 + r ny / n; the samples
        // x = i − ½ + (k + ½)/n with |nx x + c_r| ≤ half, as bounds on k + n i
        let c0 = ny * (j - 0.5 + 0.5 / nf - a[1]) - nx * a[0];
        let dc = ny / nf;
        let limit = f64::from(SAMPLE_LIMIT);
        let to_k = |x: f64| ((x + 0.5) * nf - 0.5).clamp(-limit, limit);
        if nx.abs() < 1e-12 {
            for r in 0..n {
                if (c0 + r as f64 * dc).abs() <= half {
                    (lo[r], hi[r]) = (-SAMPLE_LIMIT, SAMPLE_LIMIT);
                }
            }
        } else {
            let inv = 1.0 / nx;
            for r in 0..n {
                let c = c0 + r as f64 * dc;
                let (p, q) = ((-half - c) * inv, (half - c) * inv);
                lo[r] = ceil_i64(to_k(p.min(q))) as i32;
                hi[r] = floor_i64(to_k(p.max(q))) as i32;
            }
        }
        let bounds = (0..n).fold([i32::MIN, i32::MAX, i32::MAX, i32::MIN], |b, r| {
            [
                b[0].max(lo[r]),
                b[1].min(hi[r]),
                b[2].min(lo[r]),
                b[3].max(hi[r]),
            ]
        });
        Some(BarRow {
            lo,
            hi,
            bounds,
            along: [HALF_DIAGONAL, len - HALF_DIAGONAL],
            a,
            dir,
        })
    }

    /// The coverage of pixel `(i, j)` if it is on the straight part (`None` otherwise).
    fn coverage(&self, i: usize, j: f64, n: usize) -> Option<f64> {
        let s = (i as f64 - self.a[0]) * self.dir[0] + (j - self.a[1]) * self.dir[1];
        if s < self.along[0] || s > self.along[1] {
            return None;
        }
        // sample indices fit in i32 for any image narrower than SAMPLE_LIMIT / n px
        let base = (n * i) as i32;
        let last = n as i32 - 1;
        let [in_lo, in_hi, out_lo, out_hi] = self.bounds;
        if base >= in_lo && base + last <= in_hi {
            return Some(1.0);
        }
        if base + last < out_lo || base > out_hi {
            return Some(0.0);
        }
        let inside: i32 = self.lo[..n]
            .iter()
            .zip(&self.hi[..n])
            .map(|(&lo, &hi)| ((hi - base).min(last) - (lo - base).max(0) + 1).max(0))
            .sum();
        Some(inside as f64 / (n * n) as f64)
    }
}

/// Where row `row` meets each shape, grown by half a pixel diagonal
/// ([`Shape::row_extent`]), into `out` (one entry per shape).
fn row_extents(shapes: &[(Shape, f64)], row: usize, out: &mut [Option<(f64, f64)>]) {
    for (o, (sh, _)) in out.iter_mut().zip(shapes) {
        *o = sh.row_extent(row as f64, HALF_DIAGONAL + 1e-9);
    }
}

/// Composes the shapes over the pixels `start..start + acc.len()` of row `row` (`acc`
/// holds the levels so far); only the pixels a shape may touch (`extents`, from
/// [`row_extents`]) are visited.
fn compose_row(
    shapes: &[(Shape, f64)],
    extents: &[Option<(f64, f64)>],
    settings: &RenderSettings,
    row: usize,
    start: usize,
    acc: &mut [f64],
) {
    let n = settings.supersample.max(1);
    let step = 1.0 / n as f64;
    let end = start + acc.len();
    let j = row as f64;
    for ((sh, level), ext) in shapes.iter().zip(extents) {
        let Some((lo, hi)) = *ext else {
            continue;
        };
        let i0 = ceil(lo).max(start as f64);
        let i1 = (floor(hi) + 1.0).min(end as f64);
        if i0.is_nan() || i1.is_nan() || i0 >= i1 {
            continue;
        }
        // (the sample indices of the row within i32, far from SAMPLE_LIMIT)
        let bar_row = (end * n < SAMPLE_LIMIT as usize / 2)
            .then(|| BarRow::new(sh, j, n))
            .flatten();
        for i in i0 as usize..i1 as usize {
            // on a bar's straight part the samples counted row by row (whole pixels in or
            // out from the sample bounds); elsewhere whole pixels in or out from the
            // centre's distance, the rim supersampled
            let cov = match bar_row.as_ref().and_then(|b| b.coverage(i, j, n)) {
                Some(c) => c,
                None => {
                    let d = sh.signed_distance([i as f64, j]);
                    if d >= HALF_DIAGONAL {
                        0.0
                    } else if d <= -HALF_DIAGONAL {
                        1.0
                    } else {
                        sh.rim_coverage(i as f64, j, n, step)
                    }
                }
            };
            if cov > 0.0 {
                let v = &mut acc[i - start];
                *v += (level - *v) * cov;
            }
        }
    }
}

/// Number of fixed standard-normal draws the sensor noise picks from.
const NOISE_TABLE: usize = 1 << 16; // 16 bits of a hash pick one

/// Sensor noise that depends only on the seed and the pixel: pixel `k`'s noise is one of
/// [`NOISE_TABLE`] fixed standard-normal draws (from [`NoiseRng`], seed 0, made once),
/// times σ, picked by 16 bits of a SplitMix64 hash of `(seed, ⌊k / 4⌋)` (bits
/// `16 (k mod 4)` and up: one hash serves four pixels).
struct Noise {
    sigma: f64,
    seed: u64,
}

impl Noise {
    fn new(settings: &RenderSettings) -> Self {
        Noise {
            sigma: settings.noise_sigma,
            seed: mix(settings.seed ^ 0x6A09_E667_F3BC_C909),
        }
    }

    /// The 8-bit levels `out` of the pixels `k0, k0 + 1, …` whose noise-free levels are
    /// `v`.
    fn levels(&self, v: &[f64], k0: usize, out: &mut [u8]) {
        // rounded (half up) by truncation of a non-negative number
        let byte = |x: f64| (x.clamp(0.0, 255.0) + 0.5) as u8;
        if self.sigma <= 0.0 {
            out.iter_mut().zip(v).for_each(|(o, &x)| *o = byte(x));
            return;
        }
        let table = noise_table();
        let (mut group, mut hash) = (usize::MAX, 0u64);
        for (o, (out, &x)) in out.iter_mut().zip(v).enumerate() {
            let k = k0 + o;
            if k / 4 != group {
                group = k / 4;
                hash = mix(self.seed ^ (group as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            }
            let i = (hash >> (16 * (k % 4))) as usize & (NOISE_TABLE - 1);
            *out = byte(x + self.sigma * f64::from(table[i]));
        }
    }
}

/// SplitMix64's output function: a bijective mixing of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The fixed standard-normal draws of [`Noise`].
fn noise_table() -> &'static [f32] {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = NoiseRng::new(0);
        (0..NOISE_TABLE).map(|_| rng.normal() as f32).collect()
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pixel's samples counted one by one with [`Shape::contains`] (the definition
    /// of the coverage), composed as [`compose_row`] composes: the oracle of the
    /// row-wise sample counts and the whole-pixel shortcuts.
    fn render_by_samples(view: &View, scene: &[Primitive], settings: &RenderSettings) -> Vec<u8> {
        let (w, h) = (view.width, view.height);
        let n = settings.supersample.max(1);
        let shapes: Vec<(Shape, f64)> = scene
            .iter()
            .filter_map(|p| shape(view, p, settings))
            .collect();
        let mut out = vec![0u8; w * h];
        for j in 0..h {
            for i in 0..w {
                let mut v = settings.background;
                for (sh, level) in &shapes {
                    let cov = sh.rim_coverage(i as f64, j as f64, n, 1.0 / n as f64);
                    if cov > 0.0 {
                        v += (level - v) * cov;
                    }
                }
                out[j * w + i] = (v.clamp(0.0, 255.0) + 0.5) as u8;
            }
        }
        out
    }

    /// The renderer's bytes equal the sample-by-sample oracle's on random scenes of
    /// bars (long, short, axis-aligned, ends in view, 0.5–6 px wide) and discs, at 1, 3, 8
    /// and 16 samples per pixel side.
    #[test]
    fn rendering_counts_the_samples_of_every_pixel() {
        let view = View::new(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0; 3],
            [800.0, 800.0, 60.0, 40.0, 0.0],
            120,
            80,
        );
        let back = |u: f64, v: f64| [(u - 60.0) / 800.0, (v - 40.0) / 800.0, 1.0];
        let mut rng = NoiseRng::new(3);
        let mut differing = 0;
        for k in 0..48 {
            let mut scene = Vec::new();
            for _ in 0..3 {
                let (cu, cv) = (120.0 * rng.uniform(), 80.0 * rng.uniform());
                let ang = match k % 6 {
                    0 => 0.0,
                    1 => std::f64::consts::FRAC_PI_2,
                    _ => std::f64::consts::PI * rng.uniform(),
                };
                let half = 0.3 + 60.0 * rng.uniform();
                let (du, dv) = (half * ang.cos(), half * ang.sin());
                scene.push(Primitive::Segment {
                    a: back(cu - du, cv - dv),
                    b: back(cu + du, cv + dv),
                    width: 0.5 + 5.5 * rng.uniform(),
                });
            }
            scene.push(Primitive::Dot {
                center: back(120.0 * rng.uniform(), 80.0 * rng.uniform()),
                radius: (1.0 + 8.0 * rng.uniform()) / 800.0,
            });
            let settings = RenderSettings {
                supersample: [1, 3, 8, 16][k % 4],
                ..RenderSettings::default()
            };
            let got = render(&view, &scene, &settings);
            let want = render_by_samples(&view, &scene, &settings);
            differing += got.data.iter().zip(&want).filter(|(a, b)| a != b).count();
        }
        assert_eq!(
            differing, 0,
            "{differing} pixels differ from the sample count"
        );
    }
}
