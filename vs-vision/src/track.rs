//! Tracking and correspondence: each image primitive of a feature keeps its identity
//! from frame to frame.
//!
//! The user initializes each track at the first frame, as one clicks on a real image
//! (the simulator uses the true projections at t = 0 for that, never afterwards). At
//! every frame a track takes the detection nearest its predicted position within a gate
//! (the last position moved by the last frame-to-frame motion, when the two frames before
//! were both measured: a constant-velocity guess of where to look, never a
//! measurement); it
//! is **lost**, not guessed, when:
//! - no detection is within the gate ([`Lost::NotFound`]),
//! - the detection it would take is also the nearest of another track: two primitives
//!   merged into one blob or one line ([`Lost::Merged`], both tracks),
//! - another detection that no other track takes is almost as near the prediction as
//!   the nearest one (its score, the distance in gates, within [`AMBIGUITY`] of the
//!   best): a spurious detection next to the primitive, which nearest-neighbour
//!   association could take for it ([`Lost::Ambiguous`]); for a line in windowed
//!   detection, a second line in its window with at least [`LINE_AMBIGUITY`] of its
//!   Hough votes,
//! - a dot touches the image border, so part of it may be cut off and its centroid is
//!   biased ([`Lost::AtBorder`]).
//!
//! A lost track keeps its last good position and is looked for there (same gate, no
//! motion carried over) at the next frames: found again, it is [`TrackState::Tracked`]
//! again and the caller sees the transition. No value is ever extrapolated into a
//! measurement.
//!
//! **Line orientation.** An image line from the Hough transform is undirected (φ ∈ [0, π):
//! the normal flips sign when a line turns through the vertical). A tracked line carries
//! a direction: each new detection is oriented so that its normal makes an acute angle
//! with the previous one, so the direction (and with it, e.g., the cosine of the angle
//! between two lines) is continuous across the wrap.

use crate::detect::{detect_dots_near, Dot, DotParams};
use crate::image::{band_spans, rect_spans, GrayImage, Span};
use crate::lines::{detect_line_near, fit_line_near, ImageLine, LineParams};

/// Why a track has no measurement in this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lost {
    /// No detection within the gate.
    NotFound,
    /// The nearest detection is also the nearest of another track.
    Merged,
    /// A second detection, taken by no other track, is within [`AMBIGUITY`] of the
    /// nearest one's score: which one is the primitive cannot be told.
    Ambiguous,
    /// The dot touches the image border (possibly cut off).
    AtBorder,
}

/// The state of a track after a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrackState<T> {
    /// Measured in this frame.
    Tracked(T),
    /// Not measured in this frame; the last good value is kept for the search.
    Lost(Lost),
}

/// How much farther than the best candidate (in gates: a dot's distance over its gate,
/// a line's angle and offset over theirs) a second candidate must be for the match to be
/// unambiguous: 0.25 (20 px for the default 80 px dot gate of a scenario).
pub const AMBIGUITY: f64 = 0.25;

/// A windowed line detection is ambiguous when the strongest other line in its window
/// ([`crate::lines::ImageLine::rival`]) has at least this fraction of its votes: 0.5.
pub const LINE_AMBIGUITY: f64 = 0.5;

/// Gates of the trackers.
#[derive(Clone, Debug, PartialEq)]
pub struct Gates {
    /// Largest motion of a dot between two frames (px).
    pub dot_px: f64,
    /// Largest change of a line's direction between two frames (rad).
    pub line_angle: f64,
    /// Largest change of a line's distance from its reference point (px).
    pub line_px: f64,
    /// Room for the dot itself around a dot's gate in windowed detection (px): the
    /// largest dot radius plus its anti-aliased or blurred rim.
    pub dot_margin: f64,
}

impl Default for Gates {
    /// 20 px for dots (windows 12 px wider); 0.1 rad and 20 px for lines.
    fn default() -> Self {
        Gates {
            dot_px: 20.0,
            line_angle: 0.1,
            line_px: 20.0,
            dot_margin: 12.0,
        }
    }
}

/// Tracks dots: one track per dot of the scene, in the caller's order.
#[derive(Clone, Debug)]
pub struct DotTracker {
    last: Vec<[f64; 2]>,
    /// Motion over the last frame (px), when the last two frames were both measured.
    motion: Vec<Option<[f64; 2]>>,
    /// The last frame measured the track (the initial position counts as measured).
    fresh: Vec<bool>,
    gates: Gates,
}

impl DotTracker {
    /// Tracks starting at the image positions `initial` (px).
    pub fn new(initial: &[[f64; 2]], gates: Gates) -> Self {
        DotTracker {
            last: initial.to_vec(),
            motion: vec![None; initial.len()],
            fresh: vec![true; initial.len()],
            gates,
        }
    }

    /// The gates.
    pub fn gates(&self) -> &Gates {
        &self.gates
    }

    /// The last good position of each track (px).
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.last
    }

    /// Where each track is looked for in the next frame (px): the last position moved by
    /// the last frame's motion, if any.
    pub fn predicted(&self) -> Vec<[f64; 2]> {
        self.last
            .iter()
            .zip(&self.motion)
            .map(|(p, m)| m.map_or(*p, |m| [p[0] + m[0], p[1] + m[1]]))
            .collect()
    }

    /// The search windows of the next frame in a `width × height` image: the square of
    /// half-side `dot_px + dot_margin` around each predicted position (what
    /// [`DotTracker::update_image`] reads; render only these with
    /// [`crate::render::render_spans`]). Overlapping windows repeat pixels.
    pub fn windows(&self, width: usize, height: usize) -> Vec<Span> {
        let half = self.gates.dot_px + self.gates.dot_margin;
        self.predicted()
            .iter()
            .flat_map(|p| {
                rect_spans(
                    width,
                    height,
                    [p[0] - half, p[0] + half],
                    [p[1] - half, p[1] + half],
                )
            })
            .collect()
    }

    /// Windowed detection and matching: the dots of each track's window
    /// ([`crate::detect::detect_dots_near`]; a dot seen in two windows counts once), matched
    /// as by [`DotTracker::update`].
    pub fn update_image(
        &mut self,
        img: &GrayImage,
        params: &DotParams,
    ) -> Vec<TrackState<[f64; 2]>> {
        let half = self.gates.dot_px + self.gates.dot_margin;
        let mut dots: Vec<Dot> = Vec::new();
        for p in self.predicted() {
            for d in detect_dots_near(img, p, half, params) {
                if !dots.iter().any(|e| (e.u - d.u).hypot(e.v - d.v) < 1.0) {
                    dots.push(d);
                }
            }
        }
        self.update(&dots)
    }

    /// Matches this frame's detections to the tracks; one state per track.
    pub fn update(&mut self, dots: &[Dot]) -> Vec<TrackState<[f64; 2]>> {
        let dist = |p: [f64; 2], d: &Dot| ((d.u - p[0]).powi(2) + (d.v - p[1]).powi(2)).sqrt();
        let gate = self.gates.dot_px;
        let predicted = self.predicted();
        assign(predicted.len(), dots.len(), |t, k| {
            let e = dist(predicted[t], &dots[k]);
            (e <= gate).then_some(e / gate)
        })
        .into_iter()
        .enumerate()
        .map(|(t, a)| match a {
            Err(lost) => {
                (self.motion[t], self.fresh[t]) = (None, false);
                TrackState::Lost(lost)
            }
            Ok(k) if dots[k].touches_border => {
                (self.motion[t], self.fresh[t]) = (None, false);
                TrackState::Lost(Lost::AtBorder)
            }
            Ok(k) => {
                let p = [dots[k].u, dots[k].v];
                let last = self.last[t];
                self.motion[t] = self.fresh[t].then(|| [p[0] - last[0], p[1] - last[1]]);
                (self.last[t], self.fresh[t]) = (p, true);
                TrackState::Tracked(p)
            }
        })
        .collect()
    }
}

/// A directed image line: unit normal `n` and `n · p = rho` (px); its direction is `n`
/// turned by −90°, `(n_y, −n_x)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectedLine {
    /// Unit normal.
    pub normal: [f64; 2],
    /// Signed distance from pixel (0, 0) along `normal` (px).
    pub rho: f64,
}

impl DirectedLine {
    /// The line through `a` and `b` (px), directed from `a` to `b`.
    pub fn through(a: [f64; 2], b: [f64; 2]) -> Self {
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = (ex * ex + ey * ey).sqrt();
        let normal = [-ey / len, ex / len];
        DirectedLine {
            normal,
            rho: normal[0] * a[0] + normal[1] * a[1],
        }
    }

    /// The unit direction `(n_y, −n_x)`.
    pub fn direction(&self) -> [f64; 2] {
        [self.normal[1], -self.normal[0]]
    }

    /// Signed distance of `p` (px) from the line.
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] - self.rho
    }

    /// The point of the line nearest `p`.
    pub fn foot(&self, p: [f64; 2]) -> [f64; 2] {
        let d = self.signed_distance(p);
        [p[0] - d * self.normal[0], p[1] - d * self.normal[1]]
    }
}

/// Tracks image lines with a consistent orientation, one track per line of the scene.
#[derive(Clone, Debug)]
pub struct LineTracker {
    last: Vec<DirectedLine>,
    /// The image point each line's distance is measured at (its foot from the image
    /// centre at the start, then the foot of that point on the last good line).
    reference: Vec<[f64; 2]>,
    /// The line one frame before the last, when both frames were measured.
    before: Vec<Option<DirectedLine>>,
    /// The last frame measured the track (the initial line counts as measured).
    fresh: Vec<bool>,
    /// Pixels above the threshold and fit residual (px) of the last detection, 0 and
    /// NaN before the first: what a fit-only update must match ([`LineTracker::update_lazy`]).
    pixels: Vec<usize>,
    residual: Vec<f64>,
    gates: Gates,
}

/// Half-width of a fit-only update's band beyond [`LineParams::fit_band`] (px): how far
/// the line may be from its prediction for the fit alone to find it.
pub const FIT_ONLY_MARGIN: f64 = 3.0;

impl LineTracker {
    /// Tracks starting at the directed lines `initial`; `centre` is the image centre (px).
    pub fn new(initial: &[DirectedLine], centre: [f64; 2], gates: Gates) -> Self {
        LineTracker {
            last: initial.to_vec(),
            reference: initial.iter().map(|l| l.foot(centre)).collect(),
            before: vec![None; initial.len()],
            fresh: vec![true; initial.len()],
            pixels: vec![0; initial.len()],
            residual: vec![f64::NAN; initial.len()],
            gates,
        }
    }

    /// The last good line of each track.
    pub fn lines(&self) -> &[DirectedLine] {
        &self.last
    }

    /// Where each line is looked for in the next frame: the last one moved by the last
    /// frame's motion, if any.
    pub fn predicted(&self) -> Vec<DirectedLine> {
        (0..self.last.len())
            .map(|t| match self.before[t] {
                Some(b) => extrapolate(&b, &self.last[t]),
                None => self.last[t],
            })
            .collect()
    }

    /// The search windows of the next frame in a `width × height` image: the band of
    /// half-width `line_px + params.fit_band` around each predicted line (what
    /// [`LineTracker::update_image`] reads; render only these with
    /// [`crate::render::render_spans`]). Overlapping bands repeat pixels.
    pub fn windows(&self, width: usize, height: usize, params: &LineParams) -> Vec<Span> {
        self.bands(width, height, self.gates.line_px + params.fit_band)
    }

    /// The bands of half-width `half` px around each predicted line.
    fn bands(&self, width: usize, height: usize, half: f64) -> Vec<Span> {
        self.predicted()
            .iter()
            .flat_map(|p| band_spans(width, height, p.normal, p.rho, half))
            .collect()
    }

    /// The bands a fit-only update reads ([`LineTracker::update_lazy`]): half-width
    /// `fit_band + FIT_ONLY_MARGIN` around each prediction.
    pub fn fit_windows(&self, width: usize, height: usize, params: &LineParams) -> Vec<Span> {
        self.bands(width, height, params.fit_band + FIT_ONLY_MARGIN)
    }

    /// Tracked detection in two stages, the way a tracker at a high frame rate is cheap:
    /// first the sub-pixel fit alone, started on each prediction over `first` (an image
    /// holding at least [`LineTracker::fit_windows`]); it is kept when the fitted line
    /// is within [`FIT_ONLY_MARGIN`] px and the angle gate of the prediction, has at
    /// least 70 % of the last detection's pixels and a residual at most 1.5 × the last
    /// one plus 0.3 px (the same bar, where it was predicted). The tracks that fail (and
    /// every track at its first frame) get the windowed Hough search of
    /// [`LineTracker::update_image`], with its ambiguity check, over the image that
    /// `more` returns for their windows. Matching as by [`LineTracker::update`].
    pub fn update_lazy(
        &mut self,
        first: &GrayImage,
        params: &LineParams,
        more: &mut dyn FnMut(&[Span]) -> GrayImage,
    ) -> Vec<TrackState<DirectedLine>> {
        let pred = self.predicted();
        let n = pred.len();
        let mut found: Vec<Option<ImageLine>> = vec![None; n];
        for t in 0..n {
            if self.pixels[t] == 0 {
                continue;
            }
            let p = &pred[t];
            let band = params.fit_band + FIT_ONLY_MARGIN;
            let Some(l) = fit_line_near(first, p.normal, p.rho, band, params) else {
                continue;
            };
            let cos = (l.normal[0] * p.normal[0] + l.normal[1] * p.normal[1])
                .abs()
                .min(1.0);
            let foot = p.foot(self.reference[t]);
            let near = l.distance(foot) <= FIT_ONLY_MARGIN && cos.acos() <= self.gates.line_angle;
            let same_bar = l.pixels as f64 >= 0.7 * self.pixels[t] as f64
                && l.residual <= 1.5 * self.residual[t] + 0.3;
            if near && same_bar {
                found[t] = Some(l);
            }
        }
        let mut ambiguous = vec![false; n];
        let failed: Vec<usize> = (0..n).filter(|&t| found[t].is_none()).collect();
        if !failed.is_empty() {
            let (w, h) = (first.width, first.height);
            let g = &self.gates;
            let spans: Vec<Span> = failed
                .iter()
                .flat_map(|&t| {
                    band_spans(
                        w,
                        h,
                        pred[t].normal,
                        pred[t].rho,
                        g.line_px + params.fit_band,
                    )
                })
                .collect();
            let img = more(&spans);
            for &t in &failed {
                self.search(&img, &pred[t], params, &mut found[t], &mut ambiguous[t]);
            }
        }
        self.match_found(found, ambiguous)
    }

    /// The detections of each track's own search (`found`, `ambiguous`), counted once when
    /// two tracks found the same line, matched by [`LineTracker::update`]; an ambiguous
    /// track that matched nothing is [`Lost::Ambiguous`]. Records the pixels and residual
    /// of each track's detection.
    fn match_found(
        &mut self,
        found: Vec<Option<ImageLine>>,
        ambiguous: Vec<bool>,
    ) -> Vec<TrackState<DirectedLine>> {
        let mut lines: Vec<ImageLine> = Vec::new();
        for l in found.iter().flatten() {
            let same = |e: &ImageLine| {
                let cos = e.normal[0] * l.normal[0] + e.normal[1] * l.normal[1];
                cos.abs() > (1e-3f64).cos() && (cos.signum() * e.rho - l.rho).abs() < 0.5
            };
            if !lines.iter().any(same) {
                lines.push(l.clone());
            }
        }
        let mut states = self.update(&lines);
        for (t, (s, a)) in states.iter_mut().zip(ambiguous).enumerate() {
            if a && *s == TrackState::Lost(Lost::NotFound) {
                *s = TrackState::Lost(Lost::Ambiguous);
            }
            if let (TrackState::Tracked(_), Some(l)) = (&*s, &found[t]) {
                (self.pixels[t], self.residual[t]) = (l.pixels, l.residual);
            }
        }
        states
    }

    /// Windowed detection and matching: the line in each track's window
    /// ([`crate::lines::detect_line_near`] with the track's gates; one line found from two
    /// windows counts once, so two tracks on it are merged), matched as by
    /// [`LineTracker::update`].
    pub fn update_image(
        &mut self,
        img: &GrayImage,
        params: &LineParams,
    ) -> Vec<TrackState<DirectedLine>> {
        let pred = self.predicted();
        let mut found: Vec<Option<ImageLine>> = vec![None; pred.len()];
        let mut ambiguous = vec![false; pred.len()];
        for (t, p) in pred.iter().enumerate() {
            self.search(img, p, params, &mut found[t], &mut ambiguous[t]);
        }
        self.match_found(found, ambiguous)
    }

    /// The windowed Hough search around the prediction `p`: the line found, or
    /// `ambiguous` when a second line in the window is almost as strong (not this track's
    /// to take).
    fn search(
        &self,
        img: &GrayImage,
        p: &DirectedLine,
        params: &LineParams,
        found: &mut Option<ImageLine>,
        ambiguous: &mut bool,
    ) {
        let g = &self.gates;
        if let Some(l) = detect_line_near(img, p.normal, p.rho, g.line_px, g.line_angle, params) {
            if l.rival >= LINE_AMBIGUITY * l.votes {
                *ambiguous = true;
            } else {
                *found = Some(l);
            }
        }
    }

    /// Matches this frame's detections to the tracks; one state per track, each tracked
    /// line oriented like its previous one.
    pub fn update(&mut self, lines: &[ImageLine]) -> Vec<TrackState<DirectedLine>> {
        let predicted = self.predicted();
        // candidate k for track t: oriented like the prediction, within both gates
        let score = |t: usize, l: &ImageLine| -> Option<f64> {
            let p = &predicted[t];
            let c = orient(p, l);
            let cos = (c.normal[0] * p.normal[0] + c.normal[1] * p.normal[1]).min(1.0);
            let ang = cos.acos();
            let d = c.signed_distance(p.foot(self.reference[t])).abs();
            (ang <= self.gates.line_angle && d <= self.gates.line_px)
                .then_some(ang / self.gates.line_angle + d / self.gates.line_px)
        };
        assign(self.last.len(), lines.len(), |t, k| score(t, &lines[k]))
            .into_iter()
            .enumerate()
            .map(|(t, a)| match a {
                Err(lost) => {
                    (self.before[t], self.fresh[t]) = (None, false);
                    TrackState::Lost(lost)
                }
                Ok(k) => {
                    let c = orient(&predicted[t], &lines[k]);
                    self.before[t] = self.fresh[t].then_some(self.last[t]);
                    self.reference[t] = c.foot(self.reference[t]);
                    (self.last[t], self.fresh[t]) = (c, true);
                    TrackState::Tracked(c)
                }
            })
            .collect()
    }
}

/// The line after `last` if it moves as it did from `before` to `last`: the normal turned
/// by the same angle, `rho` changed by the same amount.
fn extrapolate(before: &DirectedLine, last: &DirectedLine) -> DirectedLine {
    let (b, l) = (before.normal, last.normal);
    let turn = (b[0] * l[1] - b[1] * l[0]).atan2(b[0] * l[0] + b[1] * l[1]);
    let (s, c) = turn.sin_cos();
    DirectedLine {
        normal: [c * l[0] - s * l[1], s * l[0] + c * l[1]],
        rho: 2.0 * last.rho - before.rho,
    }
}

/// `l` as a directed line whose normal makes an acute angle with `prev`'s.
fn orient(prev: &DirectedLine, l: &ImageLine) -> DirectedLine {
    let s = if prev.normal[0] * l.normal[0] + prev.normal[1] * l.normal[1] < 0.0 {
        -1.0
    } else {
        1.0
    };
    DirectedLine {
        normal: [s * l.normal[0], s * l.normal[1]],
        rho: s * l.rho,
    }
}

/// Each of `tracks` tracks' detection among `detections`: the one of least
/// `score(track, detection)` (`None`: outside the gate), or why there is none (none in
/// the gate, or also the choice of another track: merged).
fn assign(
    tracks: usize,
    detections: usize,
    score: impl Fn(usize, usize) -> Option<f64>,
) -> Vec<Result<usize, Lost>> {
    let nearest: Vec<Option<usize>> = (0..tracks)
        .map(|t| {
            (0..detections)
                .filter_map(|k| score(t, k).map(|s| (k, s)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(k, _)| k)
        })
        .collect();
    let ambiguous = |t: usize, k: usize| {
        let Some(best) = score(t, k) else {
            return false;
        };
        (0..detections).any(|k2| {
            k2 != k
                && !nearest.contains(&Some(k2))
                && score(t, k2).is_some_and(|s| s - best < AMBIGUITY)
        })
    };
    nearest
        .iter()
        .enumerate()
        .map(|(t, n)| match *n {
            None => Err(Lost::NotFound),
            Some(k) if nearest.iter().filter(|&&m| m == Some(k)).count() > 1 => Err(Lost::Merged),
            Some(k) if ambiguous(t, k) => Err(Lost::Ambiguous),
            Some(k) => Ok(k),
        })
        .collect()
}
