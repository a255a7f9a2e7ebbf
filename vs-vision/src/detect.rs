//! Detection of image primitives. Dots: a threshold (Otsu's by default), 8-connected
//! components of the pixels above it, and the grey-weighted centroid of each.
//!
//! The centroid weighs each pixel by its level above the background level (the mean of
//! the pixels below the threshold), over the component grown by one pixel so that the
//! anti-aliased rim, partly below the threshold, counts with its partial weight; that is
//! what makes it sub-pixel. Each dot carries its quality: the number of pixels above the
//! threshold, the total weight, and whether it touches the image border (then part of
//! it may be cut off and its centroid is biased: the tracker treats it as unreliable),
//! and its shape: elongation and fill (blobs that are not filled discs, such as
//! segments and crossings of lines, are not dots). With those shape checks relaxed the
//! same detector measures any filled region: its area (px², the zeroth moment over the
//! interior level) and centroid, and its central second moments (spread, orientation).

use crate::image::{GrayImage, Span};

/// Settings of [`detect_dots`].
#[derive(Clone, Debug, PartialEq)]
pub struct DotParams {
    /// Grey level a dot's pixels exceed; `None`: Otsu's threshold of the image.
    pub threshold: Option<u8>,
    /// Fewest pixels above the threshold for a dot (smaller blobs are noise).
    pub min_pixels: usize,
    /// Most pixels above the threshold for a dot (larger blobs are not dots).
    pub max_pixels: usize,
    /// Largest [`Dot::elongation`] of a dot (a segment or two crossing lines are blobs
    /// too, but not round ones).
    pub max_elongation: f64,
    /// Smallest [`Dot::fill`] of a dot (two crossing lines have round moments but fill
    /// little of the disc those moments describe).
    pub min_fill: f64,
    /// Smallest level above the background level of Otsu's threshold (grey levels; see
    /// [`foreground_split`]).
    pub min_contrast: f64,
}

impl Default for DotParams {
    /// Otsu's threshold (at least 50 grey levels above the background), 3 to 100 000
    /// pixels, elongation at most 2, fill at least 0.5.
    fn default() -> Self {
        DotParams {
            threshold: None,
            min_pixels: 3,
            max_pixels: 100_000,
            max_elongation: 2.0,
            min_fill: 0.5,
            min_contrast: 50.0,
        }
    }
}

/// A detected dot, or filled region (a blob: with `max_elongation` and `min_fill` of
/// [`DotParams`] relaxed, any bright filled region; its area and centroid are its image
/// moments).
#[derive(Clone, Debug, PartialEq)]
pub struct Dot {
    /// Centroid column coordinate (pixels; pixel centres at integers).
    pub u: f64,
    /// Centroid row coordinate (pixels).
    pub v: f64,
    /// Pixels above the threshold.
    pub pixels: usize,
    /// Total weight (grey levels above the background, summed).
    pub weight: f64,
    /// Area (px²) from the zeroth moment: [`Dot::weight`] divided by the blob's interior
    /// level above the background (the mean of its pixels whose 3 × 3 block is all
    /// above the threshold; its brightest pixel when it has none), so anti-aliased rim
    /// pixels count with their coverage.
    pub area: f64,
    /// Central second moments `[μ20, μ11, μ02]` (px², grey-weighted, normalized by the
    /// weight): the region's spread and orientation.
    pub moments: [f64; 3],
    /// The dot has a pixel on the image border (it may be cut off).
    pub touches_border: bool,
    /// √(λ_max / λ_min) of the weighted second moments: 1 for a disc, large for a bar.
    pub elongation: f64,
    /// Pixels above the threshold over the area `4π √(λ_max λ_min)` of the uniform
    /// ellipse with the same second moments: about 1 for a dot.
    pub fill: f64,
}

/// Otsu's threshold: the level that maximizes the between-class variance of the
/// histogram (pixels `> t` are the foreground); 255 (no foreground) for an image of one
/// level.
pub fn otsu_threshold(img: &GrayImage) -> u8 {
    otsu(&histogram(img.data.iter().copied()))
}

/// The histogram of grey levels.
fn histogram(levels: impl Iterator<Item = u8>) -> [u64; 256] {
    // four interleaved counts: runs of one level (the background) would otherwise make
    // each increment wait for the one before
    let mut part = [[0u64; 256]; 4];
    for (k, p) in levels.enumerate() {
        part[k & 3][p as usize] += 1;
    }
    sum_parts(&part)
}

/// The sum of partial histograms.
fn sum_parts(part: &[[u64; 256]; 4]) -> [u64; 256] {
    std::array::from_fn(|l| part.iter().map(|h| h[l]).sum())
}

/// Otsu's threshold of a histogram (see [`otsu_threshold`]).
fn otsu(hist: &[u64; 256]) -> u8 {
    let total: f64 = hist.iter().map(|&c| c as f64).sum();
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    let (mut best, mut best_t) = (-1.0, 255u8);
    for (t, &c) in hist.iter().enumerate().take(255) {
        w0 += c as f64;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = t as u8;
        }
    }
    best_t
}

/// The threshold and the background level of `img`: the threshold is `threshold`, or
/// when `None` Otsu's, raised to `min_contrast` grey levels above the background level
/// when it is lower (Otsu's threshold of an image that is nearly all noisy background
/// splits the noise, not a small bright primitive from it); the background level is the
/// mean of the pixels at or below the threshold (0 when there are none).
pub fn foreground_split(img: &GrayImage, threshold: Option<u8>, min_contrast: f64) -> (u8, f64) {
    split(
        &histogram(img.data.iter().copied()),
        threshold,
        min_contrast,
    )
}

/// [`foreground_split`] of the pixels of `spans` (a search window's).
pub fn foreground_split_spans(
    img: &GrayImage,
    spans: &[Span],
    threshold: Option<u8>,
    min_contrast: f64,
) -> (u8, f64) {
    let w = img.width;
    let mut part = [[0u64; 256]; 4];
    for s in spans.iter().filter(|s| s.row < img.height) {
        let end = s.end.min(w);
        let row = &img.data[s.row * w + s.start.min(end)..s.row * w + end];
        let mut chunks = row.chunks_exact(4);
        for c in &mut chunks {
            for (h, &p) in part.iter_mut().zip(c) {
                h[p as usize] += 1;
            }
        }
        for &p in chunks.remainder() {
            part[0][p as usize] += 1;
        }
    }
    split(&sum_parts(&part), threshold, min_contrast)
}

/// The threshold and background level of a histogram (see [`foreground_split`]).
fn split(hist: &[u64; 256], threshold: Option<u8>, min_contrast: f64) -> (u8, f64) {
    let mean_below = |t: u8| {
        let (mut sum, mut n) = (0.0, 0u64);
        for (l, &c) in hist.iter().enumerate().take(t as usize + 1) {
            sum += l as f64 * c as f64;
            n += c;
        }
        if n > 0 {
            sum / n as f64
        } else {
            0.0
        }
    };
    let Some(t) = threshold else {
        let t = otsu(hist);
        let bg = mean_below(t);
        if f64::from(t) >= bg + min_contrast {
            return (t, bg);
        }
        let t = (bg + min_contrast).ceil().clamp(0.0, 255.0) as u8;
        return (t, mean_below(t));
    };
    (t, mean_below(t))
}

/// The dots of `img`, in raster order of their first pixel (see the module docs).
pub fn detect_dots(img: &GrayImage, params: &DotParams) -> Vec<Dot> {
    let (w, h) = (img.width, img.height);
    let (t, bg) = foreground_split(img, params.threshold, params.min_contrast);
    let mut label = vec![0u32; w * h];
    let mut dots = Vec::new();
    let mut stack = Vec::new();
    let mut members = Vec::new();
    let mut next = 0u32;
    for start in 0..w * h {
        if img.data[start] <= t || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        members.clear();
        while let Some(k) = stack.pop() {
            members.push(k);
            for n in block(k, w, h) {
                if img.data[n] > t && label[n] == 0 {
                    label[n] = next;
                    stack.push(n);
                }
            }
        }
        let pixels = members.len();
        if pixels < params.min_pixels || pixels > params.max_pixels {
            continue;
        }
        // the component and its one-pixel rim (rim pixels not claimed by another blob)
        let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
        let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
        let mut border = false;
        let mut seen = std::collections::BTreeSet::new();
        let (mut inner_sum, mut inner_n, mut brightest) = (0.0, 0usize, 0u8);
        for &k in &members {
            let (i, j) = (k % w, k / w);
            border |= i == 0 || j == 0 || i == w - 1 || j == h - 1;
            brightest = brightest.max(img.data[k]);
            if block(k, w, h).count() == 9 && block(k, w, h).all(|n| img.data[n] > t) {
                inner_sum += img.data[k] as f64;
                inner_n += 1;
            }
            for n in block(k, w, h) {
                if (label[n] == 0 || label[n] == next) && seen.insert(n) {
                    let wt = (img.data[n] as f64 - bg).max(0.0);
                    let (u, v) = ((n % w) as f64, (n / w) as f64);
                    sw += wt;
                    su += wt * u;
                    sv += wt * v;
                    suu += wt * u * u;
                    suv += wt * u * v;
                    svv += wt * v * v;
                }
            }
        }
        if sw > 0.0 {
            let (u, v) = (su / sw, sv / sw);
            // central second moments and the ratio of their eigenvalues
            let (a, b, c) = (suu / sw - u * u, suv / sw - u * v, svv / sw - v * v);
            let (mean, dev) = (0.5 * (a + c), (0.25 * (a - c) * (a - c) + b * b).sqrt());
            let (l1, l2) = (mean + dev, (mean - dev).max(1e-12));
            let elongation = (l1 / l2).sqrt();
            let fill = pixels as f64 / (4.0 * std::f64::consts::PI * (l1 * l2).sqrt());
            let level = if inner_n > 0 {
                inner_sum / inner_n as f64
            } else {
                brightest as f64
            };
            if elongation <= params.max_elongation && fill >= params.min_fill {
                dots.push(Dot {
                    u,
                    v,
                    pixels,
                    weight: sw,
                    area: sw / (level - bg).max(1e-9),
                    moments: [a, b, c],
                    touches_border: border,
                    elongation,
                    fill,
                });
            }
        }
    }
    dots
}

/// The indices of the 3 × 3 block of pixels around pixel `k` (itself included) that lie
/// in a `w × h` image.
fn block(k: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (i, j) = (k % w, k / w);
    let cols = i.saturating_sub(1)..(i + 2).min(w);
    (j.saturating_sub(1)..(j + 2).min(h))
        .flat_map(move |nj| cols.clone().map(move |ni| nj * w + ni))
}

/// Windowed detection (a search window around a predicted dot, as a tracker has it): the
/// dots of the square of half-side `half` px around `centre` (px), detected as by
/// [`detect_dots`] on that square alone (its own threshold), in image coordinates. A dot
/// on the square's edge counts as touching the border (part of it may be outside the
/// window). Only the square's pixels are read; none for a window off the image or a
/// non-finite one.
pub fn detect_dots_near(
    img: &GrayImage,
    centre: [f64; 2],
    half: f64,
    params: &DotParams,
) -> Vec<Dot> {
    let (lo_u, hi_u) = ((centre[0] - half).ceil(), (centre[0] + half).floor());
    let (lo_v, hi_v) = ((centre[1] - half).ceil(), (centre[1] + half).floor());
    if !(lo_u.is_finite() && hi_u.is_finite() && lo_v.is_finite() && hi_v.is_finite()) {
        return Vec::new();
    }
    let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64) as usize;
    let (u0, u1) = (clamp(lo_u, img.width), clamp(hi_u + 1.0, img.width));
    let (v0, v1) = (clamp(lo_v, img.height), clamp(hi_v + 1.0, img.height));
    if u0 >= u1 || v0 >= v1 {
        return Vec::new();
    }
    let window = img.crop(u0, v0, u1 - u0, v1 - v0);
    detect_dots(&window, params)
        .into_iter()
        .map(|d| Dot {
            u: d.u + u0 as f64,
            v: d.v + v0 as f64,
            ..d
        })
        .collect()
}
