//! Image lines: a ridge map, the Hough transform, and a sub-pixel fit to the pixels of
//! each detected line (the paper's experiment found its two lines with the Hough
//! transform).
//!
//! 1. **Ridge map.** The scene's lines are bright bars on a darker background (rendered
//!    segments, or painted tape on a real object): a pixel votes when it is above the
//!    threshold (Otsu's by default), with weight = its level above the background level
//!    (the mean of the pixels below the threshold).
//! 2. **Hough transform.** A line is `n · p = ρ` with `n = (cos φ, sin φ)`, `φ ∈ [0, π)`,
//!    `p = (u, v)` in pixels (centres at integers), `ρ` in pixels. The ridge pixels of a
//!    lattice of one pixel in five (a knight's move apart, evenly spread along any line)
//!    add five times their weight to the bins `(φ_k, round(n_k · p))`; `phi_bins` bins of φ, 1-pixel bins of
//!    ρ (the windowed detection: one pixel in two, a checkerboard).
//! 3. **Peaks.** Bins that are the maximum of their neighbourhood (±`nms_phi` bins of
//!    φ, ±`nms_rho` px of ρ, φ wrapping with ρ's sign) and hold at least `min_votes` and
//!    `min_relative` of the strongest peak, strongest first, at most `max_lines`.
//! 4. **Sub-pixel fit.** The pixels within `fit_band` px of a peak's line are fitted by
//!    weighted total least squares (the line through their weighted centroid along the
//!    principal axis of their weighted scatter), with weight = level − background level
//!    for every pixel of the band, the anti-aliased rim below the threshold included
//!    (dropping it biases each row by its sub-pixel phase); `fit_passes` passes, each
//!    centred on the line of the one before. Quality: the Hough votes, the pixels above
//!    the threshold in the band, and the weighted RMS distance of the band's pixels to
//!    the fitted line. Peaks that refine to the same line (within 0.5° and `fit_band`
//!    px) count once.
//!
//! [`detect_line_near`] is the windowed detection of a tracker: the same steps over a
//! band around a predicted line only.
//!
//! An image line is undirected: `(n, ρ)` and `(−n, −ρ)` are the same line. The detector
//! returns `φ ∈ [0, π)`; carrying a consistent orientation from frame to frame is the
//! tracker's job.

use crate::detect::{foreground_split, foreground_split_spans};
use crate::image::{band_spans, floor, full_spans, GrayImage, Span};

/// Settings of [`detect_lines`].
#[derive(Clone, Debug, PartialEq)]
pub struct LineParams {
    /// Ridge threshold (grey level); `None`: Otsu's threshold of the image.
    pub threshold: Option<u8>,
    /// Number of φ bins over [0, π) (180: 1°; the fit makes the line sub-pixel, the bins
    /// only have to put it within the fit band).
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
    /// Half-width of the band around a peak's line whose pixels are fitted (px).
    pub fit_band: f64,
    /// Fits of the band, each centred on the line of the one before (the first on the
    /// Hough peak's line); at least 1.
    pub fit_passes: usize,
    /// Smallest level above the background level of Otsu's threshold (grey levels; see
    /// [`crate::detect::foreground_split`]): a window with no line in it has no ridge.
    pub min_contrast: f64,
}

impl Default for LineParams {
    /// Otsu, 180 φ bins, min votes 3000 (about 15 px of a bright line) and 25 % of the
    /// strongest peak, NMS ±3 bins and ±8 px, 8 lines, fit band 3 px, 3 fit passes (2
    /// suffice without blur, not with blur σ = 1 px: `examples/vision_accuracy.rs --blur 1`
    /// gives 0.014° RMS with 2, 0.0027° with 3), Otsu's threshold at least 50 grey levels
    /// above the background.
    fn default() -> Self {
        LineParams {
            threshold: None,
            phi_bins: 180,
            min_votes: 3000.0,
            min_relative: 0.25,
            nms_phi: 3,
            nms_rho: 8,
            max_lines: 8,
            fit_band: 3.0,
            fit_passes: 3,
            min_contrast: 50.0,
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
    /// Windowed detection ([`detect_line_near`]): the weight of the strongest other Hough
    /// peak of the window (a bin that is the maximum of its ±`nms_phi` × ±`nms_rho`
    /// neighbourhood, outside the best peak's): a second line near the predicted one (a
    /// spurious edge, a parallel line) makes it comparable to [`ImageLine::votes`]. 0 from
    /// [`detect_lines`], whose other peaks are other lines.
    pub rival: f64,
}

impl ImageLine {
    /// The angle φ of the normal (rad, in [0, π)).
    pub fn phi(&self) -> f64 {
        self.normal[1].atan2(self.normal[0])
    }

    /// The point of the line nearest the image point `p` (px).
    pub fn foot(&self, p: [f64; 2]) -> [f64; 2] {
        let d = self.normal[0] * p[0] + self.normal[1] * p[1] - self.rho;
        [p[0] - d * self.normal[0], p[1] - d * self.normal[1]]
    }

    /// Distance of the image point `p` (px) from the line.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        (self.normal[0] * p[0] + self.normal[1] * p[1] - self.rho).abs()
    }
}

/// The lines of `img`, strongest first (see the module docs).
pub fn detect_lines(img: &GrayImage, params: &LineParams) -> Vec<ImageLine> {
    let (w, h) = (img.width, img.height);
    let (t, bg) = foreground_split(img, params.threshold, params.min_contrast);
    let t = f64::from(t);
    let ridge = sparse_ridge(img, &full_spans(w, h), (t, bg), [0.0, 0.0], 5);
    let nphi = params.phi_bins.max(1);
    let rmax = ((w * w + h * h) as f64).sqrt().ceil() as isize + 1;
    let nrho = (2 * rmax + 1) as usize;
    let normals: Vec<[f64; 2]> = (0..nphi)
        .map(|k| {
            let (s, c) = (std::f64::consts::PI * k as f64 / nphi as f64).sin_cos();
            [c, s]
        })
        .collect();
    let acc = vote(&ridge, &normals, rmax as f64, nrho);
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
        f64::from(acc[k as usize * nrho + r as usize])
    };
    // a peak holds min_relative of the strongest, which is the largest bin
    let largest = acc.iter().fold(0.0f32, |m, &x| m.max(x));
    let floor = params
        .min_votes
        .max(params.min_relative * f64::from(largest));
    let mut peaks = Vec::new();
    for k in 0..nphi as isize {
        let row = &acc[k as usize * nrho..(k as usize + 1) * nrho];
        for r in 0..nrho as isize {
            let a = f64::from(row[r as usize]);
            if a < floor {
                continue;
            }
            // beaten by a neighbour in its row (ties broken by index, as below)
            let (ru, n) = (r as usize, nrho);
            if (ru > 0 && f64::from(row[ru - 1]) >= a) || (ru + 1 < n && f64::from(row[ru + 1]) > a)
            {
                continue;
            }
            let (dp, dr) = (params.nms_phi as isize, params.nms_rho as isize);
            // ties broken by index so a plateau yields one peak
            let beaten = |dk: isize, drr: isize| {
                let b = at(k + dk, r + drr);
                (dk, drr) != (0, 0) && (b > a || (b == a && (dk, drr) < (0, 0)))
            };
            // the nearest neighbours first: most bins are beaten there
            let near = (-1..=1).any(|dk| (-1..=1).any(|drr| beaten(dk, drr)));
            if !near && !(-dp..=dp).any(|dk| (-dr..=dr).any(|drr| beaten(dk, drr))) {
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
        .filter_map(|(votes, k, rho)| refine(img, (t, bg), normals[k], rho, params, votes))
        .fold(Vec::new(), |mut out: Vec<ImageLine>, l| {
            // two peaks of one line (side lobes of the bins) refine to the same line
            let centre = [0.5 * w as f64, 0.5 * h as f64];
            let foot = l.foot(centre);
            let same = |e: &ImageLine| {
                let cos = (e.normal[0] * l.normal[0] + e.normal[1] * l.normal[1]).abs();
                cos > 0.5f64.to_radians().cos() && e.distance(foot) < params.fit_band
            };
            if !out.iter().any(same) {
                out.push(l);
            }
            out
        })
}

/// The sub-pixel fit of the module docs, step 4: `fit_passes` weighted total-least-squares
/// fits to the pixels within `fit_band` of the line `n · p = rho`, each pass centred on
/// the line of the one before. Every pixel of the band counts with weight = its level
/// minus the background level `bg` (negative ones too, so that noise averages out
/// instead of pulling towards the band's centre), including the anti-aliased rim below
/// the threshold `t`; the quality counts the pixels above `t`. A pass whose pixels are
/// those of the pass before would give its line again: the passes stop there.
fn refine(
    img: &GrayImage,
    (t, bg): (f64, f64),
    n: [f64; 2],
    rho: f64,
    params: &LineParams,
    votes: f64,
) -> Option<ImageLine> {
    let above = level_above(t)?;
    let (mut n, mut rho) = (n, rho);
    let mut line = None;
    let (mut runs, mut last) = (Vec::new(), Vec::new());
    for _ in 0..params.fit_passes.max(1) {
        band_runs(img, above, n, rho, params.fit_band, &mut runs);
        if line.is_some() && runs == last {
            break;
        }
        let l = fit_runs(img, above, bg, &runs, votes)?;
        (n, rho) = (l.normal, l.rho);
        line = Some(l);
        std::mem::swap(&mut runs, &mut last);
    }
    line
}

/// The lowest 8-bit level above the threshold `t` (`None` when no level is).
fn level_above(t: f64) -> Option<u8> {
    if t < 0.0 {
        Some(0)
    } else if t < 255.0 {
        Some((floor(t) + 1.0) as u8)
    } else {
        None // 255 or more, or NaN
    }
}

/// A row's run of pixels `start..end` (`row`, `start`, `end`) in an image.
type Run = (usize, usize, usize);

/// The pixels one pass of [`refine`] fits, into `runs` (cleared first): those within
/// `band` px of the line `n · p = rho` and, along it, within `band` of the pixels there
/// at or above the level `above` (beyond them the band holds background only, whose
/// noise would weigh with the square of its distance along the line). On each row they
/// form one run, since the distance along the line is monotonic in `u` there.
fn band_runs(img: &GrayImage, above: u8, n: [f64; 2], rho: f64, band: f64, runs: &mut Vec<Run>) {
    runs.clear();
    let w = img.width;
    let spans = band_spans(w, img.height, n, rho, band);
    let row_of = |s: &Span| &img.data[s.row * w + s.start..s.row * w + s.end];
    // a row's extreme values along the line are at its first and last pixel above
    let along = |u: usize, v: usize| n[1] * u as f64 - n[0] * v as f64;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &spans {
        let row = row_of(s);
        let Some(f) = row.iter().position(|&p| p >= above) else {
            continue;
        };
        let l = row.iter().rposition(|&p| p >= above).unwrap_or(f);
        let (a, b) = (along(s.start + f, s.row), along(s.start + l, s.row));
        (lo, hi) = (lo.min(a.min(b)), hi.max(a.max(b)));
    }
    let (lo, hi) = (lo - band, hi + band);
    let inside = |u: usize, v: usize| {
        let a = along(u, v);
        a >= lo && a <= hi
    };
    for s in &spans {
        let (mut a, mut b) = (s.start, s.end);
        while a < b && !inside(a, s.row) {
            a += 1;
        }
        while b > a && !inside(b - 1, s.row) {
            b -= 1;
        }
        if a < b {
            runs.push((s.row, a, b));
        }
    }
}

/// Longest piece of a run summed in `u64` by [`fit_runs`]: Σ p o² ≤ 255 n³ / 3 < 2⁶⁴.
const MAX_PIECE: usize = 100_000;

/// One pass of [`refine`]: the weighted total-least-squares line of the pixels of `runs`.
///
/// The moments are summed in integers (the levels are bytes, the pixel coordinates
/// integers), which is exact, and weighted by `p − bg` once at the end: a run's sums of
/// `p o^k` (`o` the offset in the run) are a few branch-free integer operations per
/// pixel, moved to the first run's first pixel once per row.
fn fit_runs(img: &GrayImage, above: u8, bg: f64, runs: &[Run], votes: f64) -> Option<ImageLine> {
    fit_runs_in_pieces(img, above, bg, runs, votes, MAX_PIECE)
}

/// [`fit_runs`] with runs summed in pieces of at most `piece` pixels.
fn fit_runs_in_pieces(
    img: &GrayImage,
    above: u8,
    bg: f64,
    runs: &[Run],
    votes: f64,
    piece: usize,
) -> Option<ImageLine> {
    let w = img.width;
    let piece = piece.max(1);
    // moments about a pixel of the band, for precision
    let &(cv, cu, _) = runs.first()?;
    // integer moments about (cu, cv) [Σ, Σu, Σv, Σuu, Σuv, Σvv] of the levels p and of
    // the pixel counts (the weight is p − bg), of all the pixels and of those above the
    // threshold (the quality)
    let (mut all_p, mut all_n, mut ridge_p, mut ridge_n) =
        ([0i128; 6], [0i128; 6], [0i128; 6], [0i128; 6]);
    // adds a row's run starting at u0 (from cu) on row v (from cv), given Σ x o^k,
    // k = 0, 1, 2 (o = offset in the run); i128: exact for any image
    let add = |m: &mut [i128; 6], u0: i128, v: i128, [x0, x1, x2]: [i128; 3]| {
        let xu = u0 * x0 + x1;
        m[0] += x0;
        m[1] += xu;
        m[2] += v * x0;
        m[3] += u0 * u0 * x0 + 2 * u0 * x1 + x2;
        m[4] += v * xu;
        m[5] += v * v * x0;
    };
    let (cu, cv) = (cu as i128, cv as i128);
    // pieces of at most `piece` pixels, whose u64 sums of p o² cannot overflow
    let pieces = runs.iter().flat_map(|&(row, a, b)| {
        (a..b)
            .step_by(piece)
            .map(move |s| (row, s, (s + piece).min(b)))
    });
    for (row, a, b) in pieces {
        let px = &img.data[row * w + a..row * w + b];
        // Σ p o^k over the run and, for the pixels above the threshold, Σ o^k and
        // Σ p o^k (masked by all-ones or zero)
        let (mut sp, mut spo, mut spoo) = (0u64, 0u64, 0u64);
        let (mut rn, mut ro, mut roo, mut rp, mut rpo, mut rpoo) = (0u64, 0, 0, 0, 0, 0);
        for (o, &p) in px.iter().enumerate() {
            let (o, p) = (o as u64, u64::from(p));
            let m = u64::from(p >= u64::from(above)).wrapping_neg();
            let (po, oo) = (p * o, o * o);
            let poo = po * o;
            sp += p;
            spo += po;
            spoo += poo;
            rn += m & 1;
            ro += m & o;
            roo += m & oo;
            rp += m & p;
            rpo += m & po;
            rpoo += m & poo;
        }
        let cnt = (b - a) as u64;
        let (so, soo) = (cnt * (cnt - 1) / 2, (cnt - 1) * cnt * (2 * cnt - 1) / 6);
        let (u0, v) = (a as i128 - cu, row as i128 - cv);
        let i = |x: u64| i128::from(x);
        add(&mut all_p, u0, v, [i(sp), i(spo), i(spoo)]);
        add(&mut all_n, u0, v, [i(cnt), i(so), i(soo)]);
        if rn > 0 {
            add(&mut ridge_p, u0, v, [i(rp), i(rpo), i(rpoo)]);
            add(&mut ridge_n, u0, v, [i(rn), i(ro), i(roo)]);
        }
    }
    let (cu, cv) = (cu as f64, cv as f64);
    // the weighted moments, weight p − bg
    let weighted = |p: &[i128; 6], c: &[i128; 6]| {
        let mut m = [0.0; 6];
        for k in 0..6 {
            m[k] = p[k] as f64 - bg * c[k] as f64;
        }
        m
    };
    let (all, ridge) = (weighted(&all_p, &all_n), weighted(&ridge_p, &ridge_n));
    line_of_moments(&all, &ridge, ridge_n[0] as usize, [cu, cv], votes)
}

/// The weighted total-least-squares line of weighted moments `all` = `[Σw, Σwu, Σwv,
/// Σwuu, Σwuv, Σwvv]` about the pixel `origin` (px), with `pixels` pixels above the
/// threshold whose moments are `ridge` (the quality); `None` for fewer than 2 of them or
/// no positive weight.
fn line_of_moments(
    all: &[f64; 6],
    ridge: &[f64; 6],
    pixels: usize,
    [cu, cv]: [f64; 2],
    votes: f64,
) -> Option<ImageLine> {
    let sw = all[0];
    if pixels < 2 || sw.is_nan() || sw <= 0.0 {
        return None;
    }
    let central = |m: &[f64; 6]| {
        let (mu, mv) = (m[1] / m[0], m[2] / m[0]);
        (
            mu,
            mv,
            [
                m[3] / m[0] - mu * mu,
                m[4] / m[0] - mu * mv,
                m[5] / m[0] - mv * mv,
            ],
        )
    };
    let (mu, mv, [a, b, c]) = central(all);
    // the normal is the eigenvector of the smaller eigenvalue of the scatter matrix
    let theta = 0.5 * (2.0 * b).atan2(a - c); // principal (line) direction
    let (sd, cd) = theta.sin_cos();
    let mut normal = [-sd, cd];
    if normal[1] < 0.0 || (normal[1] == 0.0 && normal[0] < 0.0) {
        normal = [-normal[0], -normal[1]];
    }
    let rho = normal[0] * (mu + cu) + normal[1] * (mv + cv);
    // weighted mean square distance of the pixels above the threshold from the line
    let (ru, rv, [ra, rb, rc]) = central(ridge);
    let off = normal[0] * (ru + cu) + normal[1] * (rv + cv) - rho;
    let across = normal[0] * normal[0] * ra
        + 2.0 * normal[0] * normal[1] * rb
        + normal[1] * normal[1] * rc
        + off * off;
    Some(ImageLine {
        normal,
        rho,
        votes,
        pixels,
        residual: across.max(0.0).sqrt(),
        rival: 0.0,
    })
}

/// The sub-pixel fit alone ([`LineParams::fit_passes`] weighted total-least-squares
/// passes) started on the line `normal · p = rho`, with the threshold and background of
/// the band of half-width `band` px around it: a tracker's cheap update when its
/// prediction is within a few pixels (no Hough transform; `votes` and `rival` are 0).
/// `None` when the band holds no pixel above the threshold, or for a non-finite line.
pub fn fit_line_near(
    img: &GrayImage,
    normal: [f64; 2],
    rho: f64,
    band: f64,
    params: &LineParams,
) -> Option<ImageLine> {
    let len = normal[0].hypot(normal[1]);
    if !(len > 0.0 && len.is_finite() && rho.is_finite() && band > 0.0) {
        return None;
    }
    let (n, rho) = ([normal[0] / len, normal[1] / len], rho / len);
    let spans = band_spans(img.width, img.height, n, rho, band);
    let (t, bg) = foreground_split_spans(img, &spans, params.threshold, params.min_contrast);
    refine(img, (f64::from(t), bg), n, rho, params, 0.0)
}

/// Windowed detection (a search window around a predicted line, as a tracker has it):
/// the line within `gate_px` (px, measured at the foot of the image centre on the
/// prediction) and `gate_angle` (rad) of the predicted line `normal · p = rho`, found by a
/// Hough transform restricted to those offsets and angles over the pixels of the band
/// `gate_px + fit_band` around the prediction (threshold and background level from that
/// band's histogram, the same bins of φ as [`detect_lines`]), then refined as there.
/// Only the band's pixels are read. `None` when no peak in the window reaches
/// `min_votes` (the line left the window, or the window holds no line), or for a
/// non-finite prediction.
pub fn detect_line_near(
    img: &GrayImage,
    normal: [f64; 2],
    rho: f64,
    gate_px: f64,
    gate_angle: f64,
    params: &LineParams,
) -> Option<ImageLine> {
    let (w, h) = (img.width, img.height);
    let len = normal[0].hypot(normal[1]);
    if !(len > 0.0 && len.is_finite() && rho.is_finite() && gate_px >= 0.0 && gate_angle >= 0.0) {
        return None;
    }
    let (n0, rho) = ([normal[0] / len, normal[1] / len], rho / len);
    // no window is wider than the image
    let gate_px = gate_px.min((w as f64).hypot(h as f64));
    let spans = band_spans(w, h, n0, rho, gate_px + params.fit_band);
    let (t, bg) = foreground_split_spans(img, &spans, params.threshold, params.min_contrast);
    let t = f64::from(t);
    // the centre of rotation: the foot of the image centre on the prediction
    let centre = [0.5 * (w as f64 - 1.0), 0.5 * (h as f64 - 1.0)];
    let d0 = n0[0] * centre[0] + n0[1] * centre[1] - rho;
    let c = [centre[0] - d0 * n0[0], centre[1] - d0 * n0[1]];
    let step = std::f64::consts::PI / params.phi_bins.max(1) as f64;
    let kmax = (gate_angle / step).ceil().min(params.phi_bins as f64) as isize;
    let trig: Vec<[f64; 2]> = (-kmax..=kmax)
        .map(|k| {
            let (s, co) = (k as f64 * step).sin_cos();
            [co * n0[0] - s * n0[1], s * n0[0] + co * n0[1]]
        })
        .collect();
    let rmax = (gate_px + params.fit_band).ceil() as isize + 1;
    let nr = (2 * rmax + 1) as usize;
    let ridge = sparse_ridge(img, &spans, (t, bg), c, 2);
    let acc = vote(&ridge, &trig, rmax as f64, nr);
    // the strongest bin whose offset is within the gate
    let gate_bins = gate_px.round() as isize;
    let mut best: Option<(f64, usize, isize)> = None;
    for k in 0..trig.len() {
        for r in -gate_bins..=gate_bins {
            let a = f64::from(acc[k * nr + (r + rmax) as usize]);
            if a >= params.min_votes && best.is_none_or(|b| a > b.0) {
                best = Some((a, k, r));
            }
        }
    }
    let (votes, k, r) = best?;
    // the strongest other peak (a bin that is the maximum of its own neighbourhood,
    // outside the best one's): another line in the window. The spread of one short
    // segment's votes over φ has no such peak.
    let (dk, dr) = (params.nms_phi as isize, params.nms_rho as isize);
    let nk_bins = trig.len() as isize;
    let at = |k2: isize, r2: isize| f64::from(acc[k2 as usize * nr + (r2 + rmax) as usize]);
    let mut rival = 0.0_f64;
    for k2 in 0..nk_bins {
        for r2 in -gate_bins..=gate_bins {
            if (k2 - k as isize).abs() <= dk && (r2 - r).abs() <= dr {
                continue;
            }
            let a = at(k2, r2);
            if a <= rival {
                continue;
            }
            let peak = ((k2 - dk).max(0)..=(k2 + dk).min(nk_bins - 1))
                .all(|k3| ((r2 - dr).max(-rmax)..=(r2 + dr).min(rmax)).all(|r3| at(k3, r3) <= a));
            if peak {
                rival = a;
            }
        }
    }
    let nk = trig[k];
    let rho_k = nk[0] * c[0] + nk[1] * c[1] + r as f64;
    let mut line = refine(img, (t, bg), nk, rho_k, params, votes)?;
    line.rival = rival;
    // the refined line must still be in the window it was searched in
    let cos = (line.normal[0] * n0[0] + line.normal[1] * n0[1])
        .abs()
        .min(1.0);
    (cos.acos() <= gate_angle + step && line.distance(c) <= gate_px + 1.0).then_some(line)
}

/// The pixels `(i, j)` of `spans` above the level `t` on a lattice of one pixel in `k`
/// (`k` = 2: `i + j` even, a checkerboard; `k` = 5: `i + 2j` a multiple of 5, a knight's
/// move apart, one pixel in five of every row and of every column; evenly spread along
/// any line), as `(i − origin_u, j − origin_v, weight)` with `k` times their level above
/// `bg` for weight: the same votes on average at `1/k` of the work (the fit uses every
/// pixel). `k` is 2 or 5.
fn sparse_ridge(
    img: &GrayImage,
    spans: &[Span],
    (t, bg): (f64, f64),
    origin: [f64; 2],
    k: usize,
) -> Vec<(f64, f64, f64)> {
    let w = img.width;
    let m = if k == 2 { 1 } else { 2 }; // i ≡ −m j (mod k)
    let mut ridge = Vec::new();
    for s in spans {
        let phase = (k - (m * s.row) % k) % k; // the first i ≡ phase (mod k)
        let first = s.start + (phase + k - s.start % k) % k;
        let v = s.row as f64 - origin[1];
        let row = &img.data[s.row * w..s.row * w + s.end];
        for i in (first..s.end).step_by(k) {
            let p = f64::from(row[i]);
            if p > t {
                ridge.push((i as f64 - origin[0], v, k as f64 * (p - bg)));
            }
        }
    }
    ridge
}

/// The Hough accumulator of `ridge` (`normals.len()` rows of `nr` bins of ρ): each pixel
/// adds its weight to bin `round(n · p + offset)` of each normal's row, where that is in
/// range. Row by row, so that one row stays in the cache, with two partial rows so
/// that neighbouring pixels voting in one bin do not wait for each other.
fn vote(ridge: &[(f64, f64, f64)], normals: &[[f64; 2]], offset: f64, nr: usize) -> Vec<f32> {
    let mut acc = vec![0.0f32; normals.len() * nr];
    let mut part = vec![0.0f32; 2 * nr];
    let bin = |n: &[f64; 2], &(u, v, _): &(f64, f64, f64)| {
        // rounded by truncation where non-negative; out of range otherwise
        let x = n[0] * u + n[1] * v + offset + 0.5;
        (x >= 0.0 && x < nr as f64).then_some(x as usize)
    };
    for (row, n) in acc.chunks_exact_mut(nr).zip(normals) {
        part.iter_mut().for_each(|x| *x = 0.0);
        let (even, odd) = part.split_at_mut(nr);
        for pair in ridge.chunks(2) {
            if let Some(r) = bin(n, &pair[0]) {
                even[r] += pair[0].2 as f32;
            }
            if let Some(r) = pair.get(1).and_then(|p| bin(n, p)) {
                odd[r] += pair[1].2 as f32;
            }
        }
        for ((x, e), o) in row.iter_mut().zip(even.iter()).zip(odd.iter()) {
            *x = e + o;
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{render, Primitive, RenderSettings, View};
    use vs_runtime::camera::NoiseRng;

    /// The per-pixel floating-point sums [`fit_band`] replaced: the oracle its row-wise
    /// integer sums are checked against.
    #[allow(clippy::too_many_lines)]
    fn fit_band_per_pixel(
        img: &GrayImage,
        (t, bg): (f64, f64),
        n: [f64; 2],
        rho: f64,
        band: f64,
        votes: f64,
    ) -> Option<ImageLine> {
        let w = img.width;
        let spans = band_spans(w, img.height, n, rho, band);
        // moments about a point of the band, for precision
        let first = spans.first()?;
        let (cu, cv) = (first.start as f64, first.row as f64);
        // the extent along the line of the pixels above the threshold, grown by the band:
        // beyond it the band holds background only, whose noise would weigh with the
        // square of its distance along the line
        let along = |u: usize, v: usize| n[1] * u as f64 - n[0] * v as f64;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &spans {
            for (o, &p) in img.data[s.row * w + s.start..s.row * w + s.end]
                .iter()
                .enumerate()
            {
                if f64::from(p) > t {
                    let a = along(s.start + o, s.row);
                    (lo, hi) = (lo.min(a), hi.max(a));
                }
            }
        }
        let (lo, hi) = (lo - band, hi + band);
        // weighted moments [Σw, Σwu, Σwv, Σwuu, Σwuv, Σwvv] of all the pixels and of those
        // above the threshold (the quality)
        let (mut all, mut ridge) = ([0.0; 6], [0.0; 6]);
        let mut pixels = 0usize;
        for s in &spans {
            let v = s.row as f64 - cv;
            for (o, &p) in img.data[s.row * w + s.start..s.row * w + s.end]
                .iter()
                .enumerate()
            {
                let a = along(s.start + o, s.row);
                if a < lo || a > hi {
                    continue;
                }
                let u = (s.start + o) as f64 - cu;
                let wt = f64::from(p) - bg;
                let m = [wt, wt * u, wt * v, wt * u * u, wt * u * v, wt * v * v];
                all.iter_mut().zip(&m).for_each(|(x, y)| *x += y);
                if f64::from(p) > t {
                    pixels += 1;
                    ridge.iter_mut().zip(&m).for_each(|(x, y)| *x += y);
                }
            }
        }
        line_of_moments(&all, &ridge, pixels, [cu, cv], votes)
    }

    /// The row-wise integer moments give the per-pixel fit (to round-off) and the same
    /// pixel count, on random segments and lines (steep, shallow, axis-aligned, short,
    /// running off the image), with and without noise, at offsets and angles off the
    /// truth, and thresholds from below zero to above every level.
    #[test]
    fn fit_band_matches_the_per_pixel_sums() {
        let view = View::new(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0; 3],
            [800.0, 800.0, 320.0, 240.0, 0.0],
            640,
            480,
        );
        let mut rng = NoiseRng::new(7);
        let mut checked = 0;
        let mut compare =
            |k: u64, got: Option<ImageLine>, want: Option<ImageLine>| match (got, want) {
                (None, None) => {}
                (Some(g), Some(w)) => {
                    assert_eq!(g.pixels, w.pixels, "case {k}");
                    let d = (g.normal[0] - w.normal[0]).abs() + (g.normal[1] - w.normal[1]).abs();
                    assert!(
                        d < 1e-9,
                        "case {k}: normal {:?} against {:?}",
                        g.normal,
                        w.normal
                    );
                    assert!(
                        (g.rho - w.rho).abs() < 1e-7,
                        "case {k}: rho {} against {}",
                        g.rho,
                        w.rho
                    );
                    assert!((g.residual - w.residual).abs() < 1e-7, "case {k}: residual");
                    checked += 1;
                }
                (g, w) => panic!("case {k}: {g:?} against {w:?}"),
            };
        for k in 0..200 {
            let (cu, cv) = (100.0 + 440.0 * rng.uniform(), 80.0 + 320.0 * rng.uniform());
            let ang = match k % 8 {
                0 => 0.0,
                1 => std::f64::consts::FRAC_PI_2,
                _ => std::f64::consts::PI * rng.uniform(),
            };
            let half = 10.0 + 500.0 * rng.uniform();
            let (du, dv) = (half * ang.cos(), half * ang.sin());
            let back = |u: f64, v: f64| [(u - 320.0) / 800.0, (v - 240.0) / 800.0, 1.0];
            let settings = RenderSettings {
                noise_sigma: if k % 2 == 0 { 0.0 } else { 10.0 },
                seed: k,
                ..RenderSettings::default()
            };
            let img = render(
                &view,
                &[Primitive::Segment {
                    a: back(cu - du, cv - dv),
                    b: back(cu + du, cv + dv),
                    width: 1.0 + 4.0 * rng.uniform(),
                }],
                &settings,
            );
            let off = 2.0 * rng.uniform() - 1.0;
            let tilt = 0.02 * (rng.uniform() - 0.5);
            let n = [-(ang + tilt).sin(), (ang + tilt).cos()];
            let rho = n[0] * cu + n[1] * cv + off;
            let t = match k % 5 {
                0 => -1.0,
                1 => 300.0,
                2 => 124.6,
                _ => 125.0,
            };
            let band = 2.0 + 4.0 * rng.uniform();
            let got = level_above(t).and_then(|above| {
                let mut runs = Vec::new();
                band_runs(&img, above, n, rho, band, &mut runs);
                fit_runs(&img, above, 20.3, &runs, 1.0)
            });
            let want = fit_band_per_pixel(&img, (t, 20.3), n, rho, band, 1.0);
            // runs cut in pieces of 3 pixels (as runs longer than MAX_PIECE are)
            let pieces = level_above(t).and_then(|above| {
                let mut runs = Vec::new();
                band_runs(&img, above, n, rho, band, &mut runs);
                fit_runs_in_pieces(&img, above, 20.3, &runs, 1.0, 3)
            });
            compare(k, pieces, want.clone());
            compare(k, got, want);
            // the passes, stopped where the pixels repeat, against three passes in full
            let params = LineParams {
                fit_band: band,
                ..LineParams::default()
            };
            let got = refine(&img, (t, 20.3), n, rho, &params, 1.0);
            let mut want = None;
            let (mut n2, mut rho2) = (n, rho);
            for _ in 0..params.fit_passes {
                let Some(l) = fit_band_per_pixel(&img, (t, 20.3), n2, rho2, band, 1.0) else {
                    want = None;
                    break;
                };
                (n2, rho2) = (l.normal, l.rho);
                want = Some(l);
            }
            compare(k, got, want);
        }
        assert!(checked > 300, "only {checked} fits compared");
    }
}
