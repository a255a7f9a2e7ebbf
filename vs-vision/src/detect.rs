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
//! segments and crossings of lines, are not dots).

use crate::image::GrayImage;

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
}

impl Default for DotParams {
    /// Otsu's threshold, 3 to 100 000 pixels, elongation at most 2, fill at least 0.5.
    fn default() -> Self {
        DotParams {
            threshold: None,
            min_pixels: 3,
            max_pixels: 100_000,
            max_elongation: 2.0,
            min_fill: 0.5,
        }
    }
}

/// A detected dot.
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
    let mut hist = [0u64; 256];
    for &p in &img.data {
        hist[p as usize] += 1;
    }
    let total = img.data.len() as f64;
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

/// The threshold (`threshold`, or Otsu's when `None`) and the background level (the
/// mean of the pixels at or below it; 0 when there are none) of `img`.
pub fn foreground_split(img: &GrayImage, threshold: Option<u8>) -> (u8, f64) {
    let t = threshold.unwrap_or_else(|| otsu_threshold(img));
    let (mut sum, mut n) = (0.0, 0usize);
    for &p in &img.data {
        if p <= t {
            sum += p as f64;
            n += 1;
        }
    }
    (t, if n > 0 { sum / n as f64 } else { 0.0 })
}

/// The dots of `img`, in raster order of their first pixel (see the module docs).
pub fn detect_dots(img: &GrayImage, params: &DotParams) -> Vec<Dot> {
    let (w, h) = (img.width, img.height);
    let (t, bg) = foreground_split(img, params.threshold);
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
        for &k in &members {
            let (i, j) = (k % w, k / w);
            border |= i == 0 || j == 0 || i == w - 1 || j == h - 1;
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
            if elongation <= params.max_elongation && fill >= params.min_fill {
                dots.push(Dot {
                    u,
                    v,
                    pixels,
                    weight: sw,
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
