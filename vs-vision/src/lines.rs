//! Image lines: a ridge map, the Hough transform, and a sub-pixel fit to the pixels of
//! each detected line (the paper's experiment found its two lines with the Hough
//! transform).
//!
//! 1. **Ridge map.** The scene's lines are bright bars on a darker background (rendered
//!    segments, or painted tape on a real object): a pixel votes when it is above the
//!    threshold (Otsu's by default), with weight = its level above the background level
//!    (the mean of the pixels below the threshold).
//! 2. **Hough transform.** A line is `n · p = ρ` with `n = (cos φ, sin φ)`, `φ ∈ [0, π)`,
//!    `p = (u, v)` in pixels (centres at integers), `ρ` in pixels. Every ridge pixel adds
//!    its weight to the bins `(φ_k, round(n_k · p))`; `phi_bins` bins of φ, 1-pixel bins
//!    of ρ.
//! 3. **Peaks.** Bins that are the maximum of their neighbourhood (±`nms_phi` bins of
//!    φ, ±`nms_rho` px of ρ, φ wrapping with ρ's sign) and hold at least `min_votes` and
//!    `min_relative` of the strongest peak, strongest first, at most `max_lines`.
//! 4. **Sub-pixel fit.** The ridge pixels within `fit_band` px of a peak's line are fitted
//!    by weighted total least squares (the line through their weighted centroid along
//!    the principal axis of their weighted scatter). Quality: the Hough votes, the pixels
//!    used, and the weighted RMS distance of those pixels to the fitted line.
//!
//! An image line is undirected: `(n, ρ)` and `(−n, −ρ)` are the same line. The detector
//! returns `φ ∈ [0, π)`; carrying a consistent orientation from frame to frame is the
//! tracker's job.

use crate::detect::foreground_split;
use crate::image::GrayImage;

/// Settings of [`detect_lines`].
#[derive(Clone, Debug, PartialEq)]
pub struct LineParams {
    /// Ridge threshold (grey level); `None`: Otsu's threshold of the image.
    pub threshold: Option<u8>,
    /// Number of φ bins over [0, π) (720: 0.25°).
    pub phi_bins: usize,
    /// Smallest accumulated weight of a peak (grey levels above background × pixels).
    pub min_votes: f64,
    /// Smallest weight of a peak relative to the strongest one: lines through the
    /// crossing of two bars collect the crossing's pixels from every direction, a
    /// fraction of a real line's votes.
    pub min_relative: f64,
    /// Non-maximum suppression half-window in φ bins.
    pub nms_phi: usize,
    /// Non-maximum suppression half-window in ρ (pixels).
    pub nms_rho: usize,
    /// Most lines returned.
    pub max_lines: usize,
    /// Half-width of the band around a peak's line whose ridge pixels are fitted (px).
    pub fit_band: f64,
}

impl Default for LineParams {
    /// Otsu, 720 φ bins, min votes 3000 (about 15 px of a bright line) and 25 % of the
    /// strongest peak, NMS ±10 bins and ±8 px, 8 lines, fit band 3 px.
    fn default() -> Self {
        LineParams {
            threshold: None,
            phi_bins: 720,
            min_votes: 3000.0,
            min_relative: 0.25,
            nms_phi: 10,
            nms_rho: 8,
            max_lines: 8,
            fit_band: 3.0,
        }
    }
}

/// A detected image line `normal · (u, v) = rho`.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageLine {
    /// Unit normal `(cos φ, sin φ)`, `φ ∈ [0, π)`.
    pub normal: [f64; 2],
    /// Signed distance of the line from the image origin, pixel (0, 0) (px).
    pub rho: f64,
    /// Weight of its Hough peak.
    pub votes: f64,
    /// Ridge pixels used in the fit.
    pub pixels: usize,
    /// Weighted RMS distance of those pixels to the fitted line (px); about
    /// width / √12 for a clean bar of that width.
    pub residual: f64,
}

impl ImageLine {
    /// The angle φ of the normal (rad, in [0, π)).
    pub fn phi(&self) -> f64 {
        self.normal[1].atan2(self.normal[0])
    }

    /// Distance of the image point `p` (px) from the line.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        (self.normal[0] * p[0] + self.normal[1] * p[1] - self.rho).abs()
    }
}

/// The lines of `img`, strongest first (see the module docs).
pub fn detect_lines(img: &GrayImage, params: &LineParams) -> Vec<ImageLine> {
    let (w, h) = (img.width, img.height);
    let (t, bg) = foreground_split(img, params.threshold);
    // ridge pixels (u, v, weight)
    let ridge: Vec<(f64, f64, f64)> = img
        .data
        .iter()
        .enumerate()
        .filter(|(_, &p)| p > t)
        .map(|(k, &p)| ((k % w) as f64, (k / w) as f64, p as f64 - bg))
        .collect();
    let nphi = params.phi_bins.max(1);
    let rmax = ((w * w + h * h) as f64).sqrt().ceil() as isize + 1;
    let nrho = (2 * rmax + 1) as usize;
    let trig: Vec<(f64, f64)> = (0..nphi)
        .map(|k| (std::f64::consts::PI * k as f64 / nphi as f64).sin_cos())
        .collect();
    let mut acc = vec![0.0f64; nphi * nrho];
    for &(u, v, wt) in &ridge {
        for (k, &(s, c)) in trig.iter().enumerate() {
            let r = (c * u + s * v).round() as isize + rmax;
            acc[k * nrho + r as usize] += wt;
        }
    }
    // peaks: local maxima over the window, φ wrapping onto (φ − π, −ρ)
    let at = |k: isize, r: isize| -> f64 {
        let (k, r) = if k < 0 {
            (k + nphi as isize, 2 * rmax - r)
        } else if k >= nphi as isize {
            (k - nphi as isize, 2 * rmax - r)
        } else {
            (k, r)
        };
        if r < 0 || r >= nrho as isize {
            return 0.0;
        }
        acc[k as usize * nrho + r as usize]
    };
    let mut peaks = Vec::new();
    for k in 0..nphi as isize {
        for r in 0..nrho as isize {
            let a = acc[k as usize * nrho + r as usize];
            if a < params.min_votes {
                continue;
            }
            let (dp, dr) = (params.nms_phi as isize, params.nms_rho as isize);
            let mut is_max = true;
            'window: for dk in -dp..=dp {
                for drr in -dr..=dr {
                    if dk == 0 && drr == 0 {
                        continue;
                    }
                    let b = at(k + dk, r + drr);
                    // ties broken by index so a plateau yields one peak
                    if b > a || (b == a && (dk, drr) < (0, 0)) {
                        is_max = false;
                        break 'window;
                    }
                }
            }
            if is_max {
                peaks.push((a, k as usize, (r - rmax) as f64));
            }
        }
    }
    peaks.sort_by(|x, y| y.0.total_cmp(&x.0));
    let strongest = peaks.first().map_or(0.0, |p| p.0);
    peaks.retain(|p| p.0 >= params.min_relative * strongest);
    peaks.truncate(params.max_lines);
    peaks
        .into_iter()
        .filter_map(|(votes, k, rho)| {
            let (s, c) = trig[k];
            fit(&ridge, [c, s], rho, params.fit_band, votes)
        })
        .collect()
}

/// Weighted total-least-squares line through the ridge pixels within `band` of
/// `n · p = rho`.
fn fit(
    ridge: &[(f64, f64, f64)],
    n: [f64; 2],
    rho: f64,
    band: f64,
    votes: f64,
) -> Option<ImageLine> {
    let near: Vec<&(f64, f64, f64)> = ridge
        .iter()
        .filter(|(u, v, _)| (n[0] * u + n[1] * v - rho).abs() <= band)
        .collect();
    let sw: f64 = near.iter().map(|p| p.2).sum();
    if near.len() < 2 || sw <= 0.0 {
        return None;
    }
    let mu = near.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
    let mv = near.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
    let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
    for &&(u, v, wt) in &near {
        let (du, dv) = (u - mu, v - mv);
        suu += wt * du * du;
        suv += wt * du * dv;
        svv += wt * dv * dv;
    }
    // the normal is the eigenvector of the smaller eigenvalue of the scatter matrix
    let theta = 0.5 * (2.0 * suv).atan2(suu - svv); // principal (line) direction
    let (sd, cd) = theta.sin_cos();
    let mut normal = [-sd, cd];
    if normal[1] < 0.0 || (normal[1] == 0.0 && normal[0] < 0.0) {
        normal = [-normal[0], -normal[1]];
    }
    let rho = normal[0] * mu + normal[1] * mv;
    let res2 = near
        .iter()
        .map(|&&(u, v, wt)| {
            let d = normal[0] * u + normal[1] * v - rho;
            wt * d * d
        })
        .sum::<f64>()
        / sw;
    Some(ImageLine {
        normal,
        rho,
        votes,
        pixels: near.len(),
        residual: res2.sqrt(),
    })
}
