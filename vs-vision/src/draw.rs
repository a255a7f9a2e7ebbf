//! Pictures of camera images: a grey frame in RGB, with what was detected in it and the
//! desired features drawn over it (`vs camera`'s `overlay.png`, the frames of `vs sim`'s
//! camera animation).
//!
//! An [`RgbImage`] may be smaller than the camera image it shows (a shrink factor `k`:
//! each of its pixels is the mean of a `k × k` block). Everything is drawn in the camera
//! image's pixel coordinates (`docs/DESIGN.md` §7: pixel (i, j) is centred at (i, j)), so
//! a detection is placed where it was found whatever the picture's size; mark sizes are
//! in picture pixels. Lines are one picture pixel wide, not anti-aliased (a handful of
//! colours, which keeps a palette PNG of the picture small).
//!
//! The colours: [`TRACKED`] (green) for a detection, [`LOST`] (red) for a lost parameter
//! at its last known position, [`DESIRED`] (blue) for the desired features.
//!
//! ```
//! use vs_vision::draw::{Mark, RgbImage, TRACKED};
//! use vs_vision::image::GrayImage;
//! let mut pic = RgbImage::from_gray(&GrayImage::filled(640, 480, 20), 2);
//! assert_eq!((pic.width, pic.height), (320, 240));
//! // a dot found at pixel (100, 50) of the camera image: drawn around (49.75, 24.75)
//! pic.mark(&Mark::Dot([100.0, 50.0]), TRACKED);
//! assert_eq!(pic.get(50 + 6, 25), Some(TRACKED));
//! ```

use vs_runtime::feature::{FeatureInfo, ParamKind};

use crate::image::{clip_segment, GrayImage};
use crate::measure::{segment_line, true_images, ParamObservation};
use crate::render::{Primitive, View};

/// An RGB colour.
pub type Rgb = [u8; 3];

/// A tracked detection.
pub const TRACKED: Rgb = [40, 220, 40];
/// A lost parameter, where it was last seen.
pub const LOST: Rgb = [230, 40, 40];
/// A desired feature.
pub const DESIRED: Rgb = [60, 120, 255];

/// Radius of the ring around a detected dot (picture pixels).
const DOT_RING: f64 = 6.0;
/// Half the length of the arms of the cross on a detected dot (picture pixels).
const DOT_ARM: f64 = 9.0;
/// Radius of the ring of a desired dot (picture pixels).
const DESIRED_RING: f64 = 8.0;

/// An 8-bit RGB picture of a camera image (module docs), row-major, 3 bytes a pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width (picture pixels).
    pub width: usize,
    /// Height (picture pixels).
    pub height: usize,
    /// `width * height * 3` bytes: R, G, B of column `i`, row `j` at `3 (j width + i)`.
    pub data: Vec<u8>,
    /// Camera pixels per picture pixel (the shrink factor, ≥ 1).
    pub shrink: usize,
}

/// What a parameter looks like in a camera image, in its pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    /// A point's image `(u, v)` (px).
    Dot([f64; 2]),
    /// An image line `g`, the pixels `p` with `g · (p, 1) = 0` (e.g. `(n_x, n_y, −ρ)`).
    Line([f64; 3]),
}

impl Mark {
    /// A detection's mark: its tracked image line when it has one (a line or a
    /// direction), else its dot; `None` when the parameter is lost.
    pub fn of_observation(o: &ParamObservation) -> Option<Mark> {
        match (o.line, o.image) {
            (Some(l), _) => Some(Mark::Line([l.normal[0], l.normal[1], -l.rho])),
            (None, Some(g)) if g[2] != 0.0 => Some(Mark::Dot([g[0] / g[2], g[1] / g[2]])),
            _ => None,
        }
    }

    /// The true image of a primitive seen from `view`: a dot's centre, a segment's image
    /// line (through the projections of its middle; for a direction, the line the
    /// camera sees through the segment's anchor). `None` for an occluder and for a
    /// primitive whose middle is not in front of the camera.
    pub fn of_primitive(view: &View, p: &Primitive) -> Option<Mark> {
        match p {
            Primitive::Dot { center, .. } => view.project(center).map(Mark::Dot),
            Primitive::Segment { a, b, .. } => {
                let l = segment_line(view, a, b)?;
                Some(Mark::Line([l.normal[0], l.normal[1], -l.rho]))
            }
            Primitive::Occluder { .. } => None,
        }
    }
}

/// The marks of a feature's parameters as its model images them from `view`, with
/// `scene[i]` the primitive of parameter `i` (true geometry `lambda`): a point's dot and a
/// line's image line as [`Mark::of_primitive`]; a direction, whose orthographic image
/// `(d_u, d_v, 0)` ([`crate::measure::true_images`]) has no position, as the line of that
/// direction through the principal point. A primitive not in front of the camera has
/// no mark.
pub fn model_marks(
    info: &FeatureInfo,
    lambda: &[f64],
    scene: &[Primitive],
    view: &View,
) -> Vec<Mark> {
    let images = true_images(info, lambda, view);
    let [_, _, u0, v0, _] = view.intrinsics;
    info.params
        .iter()
        .zip(scene)
        .zip(images)
        .filter_map(|((p, prim), g)| match p.kind {
            ParamKind::Direction => {
                let (du, dv) = (g[0], g[1]);
                let norm = du.hypot(dv);
                (norm > 0.0 && norm.is_finite()).then(|| {
                    let (du, dv) = (du / norm, dv / norm);
                    Mark::Line([-dv, du, dv * u0 - du * v0])
                })
            }
            _ => Mark::of_primitive(view, prim),
        })
        .collect()
}

/// The detections of one frame as marks: each tracked parameter's in [`TRACKED`], each
/// lost one's at `last[i]` (its last tracked observation, if any) in [`LOST`].
pub fn detections(obs: &[ParamObservation], last: &[Option<ParamObservation>]) -> Vec<(Mark, Rgb)> {
    obs.iter()
        .enumerate()
        .filter_map(|(i, o)| match Mark::of_observation(o) {
            Some(m) => Some((m, TRACKED)),
            None => last
                .get(i)
                .copied()
                .flatten()
                .as_ref()
                .and_then(Mark::of_observation)
                .map(|m| (m, LOST)),
        })
        .collect()
}

impl RgbImage {
    /// The grey image in RGB, shrunk by `shrink` (≥ 1; each picture pixel the rounded
    /// mean of a `shrink × shrink` block; a partial block at the right or bottom edge is
    /// dropped).
    pub fn from_gray(img: &GrayImage, shrink: usize) -> Self {
        let k = shrink.max(1);
        let (w, h) = (img.width / k, img.height / k);
        let mut data = vec![0u8; w * h * 3];
        let n = (k * k) as u32;
        // `while` loops: in the dev profile (opt-level 1, debug assertions) a `Range`'s
        // `next` is a call, which made this loop most of an animation's time
        let src = &img.data;
        let (mut j, mut o) = (0, 0);
        while j < h {
            let mut i = 0;
            while i < w {
                let mut sum = 0u32;
                let mut row = j * k * img.width + i * k;
                let mut dj = 0;
                while dj < k {
                    let mut di = 0;
                    while di < k {
                        sum += u32::from(src[row + di]);
                        di += 1;
                    }
                    row += img.width;
                    dj += 1;
                }
                let g = ((sum + n / 2) / n) as u8;
                data[o] = g;
                data[o + 1] = g;
                data[o + 2] = g;
                o += 3;
                i += 1;
            }
            j += 1;
        }
        RgbImage {
            width: w,
            height: h,
            data,
            shrink: k,
        }
    }

    /// The colour of picture pixel `(i, j)` (`None` outside).
    pub fn get(&self, i: usize, j: usize) -> Option<Rgb> {
        (i < self.width && j < self.height).then(|| {
            let o = 3 * (j * self.width + i);
            [self.data[o], self.data[o + 1], self.data[o + 2]]
        })
    }

    /// Sets picture pixel `(i, j)` (nothing outside the picture).
    pub fn set(&mut self, i: i64, j: i64, c: Rgb) {
        if i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height {
            let o = 3 * (j as usize * self.width + i as usize);
            self.data[o..o + 3].copy_from_slice(&c);
        }
    }

    /// Camera pixel coordinates → picture coordinates (a block of `k` camera pixels from
    /// `k i` is picture pixel `i`, centred at camera `k i + (k − 1)/2`).
    pub fn to_picture(&self, p: [f64; 2]) -> [f64; 2] {
        let k = self.shrink as f64;
        [(p[0] + 0.5) / k - 0.5, (p[1] + 0.5) / k - 0.5]
    }

    /// A segment between two picture points (one pixel wide, clipped to the picture).
    pub fn picture_segment(&mut self, a: [f64; 2], b: [f64; 2], c: Rgb) {
        if !(a.iter().chain(&b).all(|x| x.is_finite())) {
            return;
        }
        // clip to a margin around the picture (a far end point would take long steps)
        let (w, h) = (self.width as f64, self.height as f64);
        let Some((a, b)) = clip_segment(a, b, [-1.0, -1.0, w, h]) else {
            return;
        };
        let n = (b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil().max(1.0) as usize;
        for s in 0..=n {
            let f = s as f64 / n as f64;
            let (x, y) = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]));
            self.set(x.round() as i64, y.round() as i64, c);
        }
    }

    /// A segment between two camera-image points.
    pub fn segment(&mut self, a: [f64; 2], b: [f64; 2], c: Rgb) {
        let (a, b) = (self.to_picture(a), self.to_picture(b));
        self.picture_segment(a, b, c);
    }

    /// A ring of `radius` picture pixels around a camera-image point.
    pub fn ring(&mut self, centre: [f64; 2], radius: f64, c: Rgb) {
        let [x, y] = self.to_picture(centre);
        if !(x.is_finite() && y.is_finite()) {
            return;
        }
        let r = radius.ceil() as i64 + 1;
        let (ci, cj) = (x.round() as i64, y.round() as i64);
        for j in cj - r..=cj + r {
            for i in ci - r..=ci + r {
                let d = ((i as f64 - x).powi(2) + (j as f64 - y).powi(2)).sqrt();
                if (d - radius).abs() < 0.5 {
                    self.set(i, j, c);
                }
            }
        }
    }

    /// The part of the image line `g` (`g · (p, 1) = 0`, camera pixels) inside the image.
    pub fn image_line(&mut self, g: [f64; 3], c: Rgb) {
        // the camera image this picture shows
        let k = self.shrink as f64;
        let (wf, hf) = (self.width as f64 * k - 1.0, self.height as f64 * k - 1.0);
        let mut pts: Vec<[f64; 2]> = Vec::new();
        if g[1].abs() > 1e-12 {
            for x in [0.0, wf] {
                let y = -(g[0] * x + g[2]) / g[1];
                if (0.0..=hf).contains(&y) {
                    pts.push([x, y]);
                }
            }
        }
        if g[0].abs() > 1e-12 {
            for y in [0.0, hf] {
                let x = -(g[1] * y + g[2]) / g[0];
                if (0.0..=wf).contains(&x) {
                    pts.push([x, y]);
                }
            }
        }
        if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
            self.segment(*a, *b, c);
        }
    }

    /// A detection: a dot as a ring with a cross, a line across the image.
    pub fn mark(&mut self, m: &Mark, c: Rgb) {
        match *m {
            Mark::Dot(p) => {
                self.ring(p, DOT_RING, c);
                let [x, y] = self.to_picture(p);
                self.picture_segment([x - DOT_ARM, y], [x + DOT_ARM, y], c);
                self.picture_segment([x, y - DOT_ARM], [x, y + DOT_ARM], c);
            }
            Mark::Line(g) => self.image_line(g, c),
        }
    }

    /// A desired feature, in [`DESIRED`]: a dot as a wider ring, a line across the
    /// image.
    pub fn desired(&mut self, m: &Mark) {
        match *m {
            Mark::Dot(p) => self.ring(p, DESIRED_RING, DESIRED),
            Mark::Line(g) => self.image_line(g, DESIRED),
        }
    }

    /// The overlay of a frame: the desired features ([`RgbImage::desired`]), then the
    /// detections ([`detections`]) over them.
    pub fn overlay(&mut self, detections: &[(Mark, Rgb)], desired: &[Mark]) {
        for m in desired {
            self.desired(m);
        }
        for (m, c) in detections {
            self.mark(m, *c);
        }
    }
}
