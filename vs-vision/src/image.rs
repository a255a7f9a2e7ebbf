//! 8-bit grey images (row-major, 0 black, 255 white) and a binary PGM writer for
//! looking at them.

/// An 8-bit grey image, row-major: the value of column `i`, row `j` is
/// `data[j * width + i]`; the centre of that pixel is at image coordinates `(i, j)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrayImage {
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
    /// Grey levels, `width * height` of them.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// An image of `width × height` pixels, all of level `level`.
    pub fn filled(width: usize, height: usize, level: u8) -> Self {
        GrayImage {
            width,
            height,
            data: vec![level; width * height],
        }
    }

    /// The level of column `i`, row `j` (`None` outside the image).
    pub fn get(&self, i: usize, j: usize) -> Option<u8> {
        (i < self.width && j < self.height).then(|| self.data[j * self.width + i])
    }

    /// The image as a binary PGM file (`P5`), which any image viewer opens.
    pub fn to_pgm(&self) -> Vec<u8> {
        let mut out = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        out.extend_from_slice(&self.data);
        out
    }
}

/// A run of pixels of one image row: columns `start..end` (`end` excluded) of row `row`.
/// Lists of spans describe the regions of interest that windowed rendering and
/// detection work on (search windows around the previous detections).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// Row (pixels).
    pub row: usize,
    /// First column (pixels).
    pub start: usize,
    /// One past the last column (pixels).
    pub end: usize,
}

/// Every pixel of a `width × height` image, one span per row.
pub fn full_spans(width: usize, height: usize) -> Vec<Span> {
    (0..height)
        .filter(|_| width > 0)
        .map(|row| Span {
            row,
            start: 0,
            end: width,
        })
        .collect()
}

/// The pixels of a `width × height` image whose centres `p` are within `half` px of the
/// line `normal · p = rho` (`normal` need not be unit; it is normalized), row by row; none
/// for a zero or non-finite normal, or a negative or non-finite `half`.
pub fn band_spans(width: usize, height: usize, normal: [f64; 2], rho: f64, half: f64) -> Vec<Span> {
    let len = normal[0].hypot(normal[1]);
    if !(len > 0.0 && len.is_finite() && rho.is_finite() && half >= 0.0 && half.is_finite()) {
        return Vec::new();
    }
    let (nx, ny, rho) = (normal[0] / len, normal[1] / len, rho / len);
    let mut out = Vec::new();
    if nx.abs() < 1e-12 {
        // a horizontal band: whole rows
        for row in 0..height {
            if (rho - ny * row as f64).abs() <= half && width > 0 {
                out.push(Span {
                    row,
                    start: 0,
                    end: width,
                });
            }
        }
        return out;
    }
    // on row j the band is nx · i ∈ rho − ny j ± half: i between (rho ∓ half)/nx − j ny/nx
    let inv = 1.0 / nx;
    let (a0, b0, step) = ((rho - half) * inv, (rho + half) * inv, -ny * inv);
    // only the rows where the band can meet the image (a row more each side; each row is
    // still checked below): lo + j step ≤ width and hi + j step ≥ −1
    let (lo0, hi0) = (a0.min(b0), a0.max(b0));
    let (mut first, mut last) = (0.0, height as f64);
    if step.abs() > 1e-12 {
        let (p, q) = ((width as f64 - lo0) / step, (-1.0 - hi0) / step);
        let (j0, j1) = if step > 0.0 { (q, p) } else { (p, q) };
        first = (floor(j0) - 1.0).max(0.0);
        last = (ceil(j1) + 2.0).min(height as f64);
    } else if lo0 > width as f64 || hi0 < -1.0 {
        return out;
    }
    if first.partial_cmp(&last) != Some(std::cmp::Ordering::Less) {
        return out;
    }
    out.reserve(last as usize - first as usize);
    // the bounds clamped to [−1, width + 1] first, for ceil_i64 and floor_i64
    let clamp = |x: f64| x.clamp(-1.0, width as f64 + 1.0);
    for row in first as usize..last as usize {
        let (a, b) = (a0 + row as f64 * step, b0 + row as f64 * step);
        let start = ceil_i64(clamp(a.min(b))).max(0);
        let end = (floor_i64(clamp(a.max(b))) + 1).min(width as i64);
        if start < end {
            out.push(Span {
                row,
                start: start as usize,
                end: end as usize,
            });
        }
    }
    out
}

/// The pixels of the rectangle `[u0, u1] × [v0, v1]` (pixel centres, inclusive, clamped
/// to a `width × height` image), row by row.
pub fn rect_spans(width: usize, height: usize, u: [f64; 2], v: [f64; 2]) -> Vec<Span> {
    let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64);
    let (i0, i1) = (clamp(u[0].ceil(), width), clamp(u[1].floor() + 1.0, width));
    let (j0, j1) = (
        clamp(v[0].ceil(), height),
        clamp(v[1].floor() + 1.0, height),
    );
    if !(i0 < i1 && j0 < j1) {
        return Vec::new();
    }
    (j0 as usize..j1 as usize)
        .map(|row| Span {
            row,
            start: i0 as usize,
            end: i1 as usize,
        })
        .collect()
}

impl GrayImage {
    /// The `width × height` block whose top-left pixel is `(u0, v0)`, cut to the image
    /// (empty when it misses the image).
    pub fn crop(&self, u0: usize, v0: usize, width: usize, height: usize) -> GrayImage {
        let (u1, v1) = (
            u0.saturating_add(width).min(self.width),
            v0.saturating_add(height).min(self.height),
        );
        let (w, h) = (u1.saturating_sub(u0), v1.saturating_sub(v0));
        let mut data = Vec::with_capacity(w * h);
        for j in v0..v0 + h {
            data.extend_from_slice(&self.data[j * self.width + u0..j * self.width + u0 + w]);
        }
        GrayImage {
            width: w,
            height: h,
            data,
        }
    }
}

/// ⌊x⌋ by a conversion to an integer (the standard library's calls libm on targets
/// without a rounding instruction, measurably slower in the per-row loops here).
pub(crate) fn floor(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= 4.0e15 {
        return x.floor(); // large, infinite or NaN
    }
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// ⌈x⌉, as [`floor`].
pub(crate) fn ceil(x: f64) -> f64 {
    -floor(-x)
}

/// ⌊x⌋ as an integer by a conversion, for |x| ≤ 1e15 (no NaN check: NaN gives 0, as
/// `as` does).
pub(crate) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t - i64::from(t as f64 > x)
}

/// ⌈x⌉ as an integer, as [`floor_i64`].
pub(crate) fn ceil_i64(x: f64) -> i64 {
    let t = x as i64;
    t + i64::from((t as f64) < x)
}

/// The part of the segment `a`–`b` inside the rectangle `[x0, y0, x1, y1]`
/// (Liang–Barsky), `None` when it misses it.
pub(crate) fn clip_segment(
    a: [f64; 2],
    b: [f64; 2],
    rect: [f64; 4],
) -> Option<([f64; 2], [f64; 2])> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a[0] - rect[0]),
        (dx, rect[2] - a[0]),
        (-dy, a[1] - rect[1]),
        (dy, rect[3] - a[1]),
    ] {
        if p.abs() < 1e-15 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then(|| {
        (
            [a[0] + t0 * dx, a[1] + t0 * dy],
            [a[0] + t1 * dx, a[1] + t1 * dy],
        )
    })
}
