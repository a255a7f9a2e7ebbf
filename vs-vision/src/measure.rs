//! From camera images to a feature's value: the image of each parameter, tracked from
//! frame to frame, in the form the generated `from_image` takes.
//!
//! [`FeatureCamera`] holds one track per parameter of a feature: a dot track for a point,
//! a line track for a line or a direction (the segment the scene draws for it). It is
//! initialized at the first frame from the true projections of the scene (as one clicks
//! on the primitives of a real image), never afterwards. At each frame
//! [`FeatureCamera::measure`] detects dots and lines in the whole image, matches them to
//! the tracks ([`crate::track`]) and returns, per parameter, its image as a homogeneous
//! 3-vector in pixels ([`vs_runtime::feature::ImageError`]'s docs):
//!
//! - a point: its dot's centroid `(u, v, 1)`;
//! - a line: its tracked image line `(n_x, n_y, −ρ)` (the pixels `p` with `n · p = ρ`),
//!   oriented as `K⁻ᵀ m_c` (the track starts from the segment's projection, directed
//!   along the line's `u`, and keeps its orientation);
//! - a direction: the tracked line's direction `(d_u, d_v, 0)`, the paper's orthographic
//!   model of the image of a direction (the measured line through the anchor, not the
//!   direction's vanishing point).
//!
//! [`y_from_image`] then computes y and s with the feature's `from_image`. A parameter
//! whose track is lost has no image ([`ParamObservation::image`] is `None`), and y is not
//! computed from a lost primitive: [`FrameError::Lost`] names it.

use vs_runtime::feature::{FeatureInfo, FeatureModel, ImageError, Mat3, ParamKind};

use crate::detect::{detect_dots, Dot, DotParams};
use crate::image::GrayImage;
use crate::lines::{detect_lines, ImageLine, LineParams};
use crate::render::{Primitive, View};
use crate::track::{DirectedLine, DotTracker, Gates, LineTracker, Lost, TrackState};

/// The quality of one parameter's detection in a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Quality {
    /// A dot: its number of pixels and its grey weight above the threshold.
    Dot {
        /// Connected pixels above the threshold.
        pixels: usize,
        /// Sum of grey levels above the threshold.
        weight: f64,
    },
    /// An image line: its Hough votes, the ridge pixels fitted and the RMS residual of
    /// the fit (px).
    Line {
        /// Hough votes of its peak.
        votes: f64,
        /// Ridge pixels of the fit.
        pixels: usize,
        /// RMS distance of those pixels from the fitted line (px).
        residual: f64,
    },
}

/// One parameter in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamObservation {
    /// Its image (homogeneous pixels, module docs), `None` when its track is lost.
    pub image: Option<[f64; 3]>,
    /// Why it is lost, when it is.
    pub lost: Option<Lost>,
    /// The detection's quality, when tracked.
    pub quality: Option<Quality>,
    /// A line's or a direction's tracked directed image line, when tracked.
    pub line: Option<DirectedLine>,
}

/// Why a [`FeatureCamera`] cannot be set up.
#[derive(Clone, Debug, PartialEq)]
pub enum SetupError {
    /// The feature is not an image quantity (the generator's reason).
    NotImage(String),
    /// The scene does not have one primitive of the right kind per parameter.
    Scene {
        /// The parameter.
        param: String,
        /// What is wrong.
        what: String,
    },
    /// A parameter's primitive is not in the image at the first frame (behind the
    /// camera, outside the frame, or a segment seen over fewer than
    /// [`crate::scene::MIN_VISIBLE`] pixels).
    NotInView {
        /// The parameter.
        param: String,
    },
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::NotImage(why) => write!(
                f,
                "{why}: the feature cannot be measured from images; use the analytic pipeline"
            ),
            SetupError::Scene { param, what } => write!(f, "scene: parameter `{param}`: {what}"),
            SetupError::NotInView { param } => write!(
                f,
                "parameter `{param}`: its primitive is not in the image at the first frame \
                 (behind the camera, outside the frame, or a segment seen over fewer than {} px), \
                 so its track cannot start; move the primitive (`[scene]`) or the start pose",
                crate::scene::MIN_VISIBLE
            ),
        }
    }
}

impl std::error::Error for SetupError {}

/// Why a frame gave no y.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Parameter `param` (index in the feature's parameters) is lost in this frame.
    Lost {
        /// Its index.
        param: usize,
        /// Why.
        why: Lost,
    },
    /// The feature's `from_image` refused the images.
    Image(ImageError),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Lost { param, why } => write!(f, "parameter {param} lost: {why:?}"),
            FrameError::Image(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for FrameError {}

#[derive(Clone, Copy, Debug)]
enum Slot {
    Dot(usize),
    Line(usize, ParamKind),
}

/// Tracks the image primitives of a feature's parameters (module docs).
#[derive(Clone, Debug)]
pub struct FeatureCamera {
    slots: Vec<Slot>,
    dots: DotTracker,
    lines: LineTracker,
    /// Dot detection settings.
    pub dot_params: DotParams,
    /// Line detection settings.
    pub line_params: LineParams,
}

/// The directed image line of the segment `a`–`b` near its middle, seen from `view`
/// (directed from `a` to `b`), `None` when that part is not in front of the camera.
pub fn segment_line(view: &View, a: &[f64; 3], b: &[f64; 3]) -> Option<DirectedLine> {
    let at = |s: f64| -> [f64; 3] { std::array::from_fn(|i| a[i] + s * (b[i] - a[i])) };
    let (p, q) = (view.project(&at(0.49))?, view.project(&at(0.51))?);
    let l = DirectedLine::through(p, q);
    (l.normal.iter().all(|x| x.is_finite()) && l.rho.is_finite()).then_some(l)
}

impl FeatureCamera {
    /// Tracks for the parameters of `info`, with `scene[i]` the primitive of parameter
    /// `i` (a dot for a point, a segment for a line or a direction, as
    /// [`crate::scene::default_scene`] makes them), started at their true projections in
    /// `view` (the first frame).
    ///
    /// # Errors
    /// [`SetupError`]: the feature is not an image quantity, the scene does not fit the
    /// parameters, or a primitive is not in front of the camera.
    pub fn new(
        info: &FeatureInfo,
        scene: &[Primitive],
        view: &View,
        gates: Gates,
    ) -> Result<Self, SetupError> {
        if let Some(why) = &info.not_image {
            return Err(SetupError::NotImage(why.clone()));
        }
        let mut slots = Vec::new();
        let (mut dots, mut lines) = (Vec::new(), Vec::new());
        for (i, p) in info.params.iter().enumerate() {
            let scene_err = |what: &str| SetupError::Scene {
                param: p.name.clone(),
                what: what.to_string(),
            };
            let not_in_view = || SetupError::NotInView {
                param: p.name.clone(),
            };
            match (p.kind, scene.get(i)) {
                (ParamKind::Point, Some(Primitive::Dot { center, .. })) => {
                    slots.push(Slot::Dot(dots.len()));
                    let p = view.project(center).ok_or_else(not_in_view)?;
                    let inside = p[0] >= 0.0
                        && p[1] >= 0.0
                        && p[0] <= view.width as f64 - 1.0
                        && p[1] <= view.height as f64 - 1.0;
                    if !inside {
                        return Err(not_in_view());
                    }
                    dots.push(p);
                }
                (ParamKind::Line | ParamKind::Direction, Some(Primitive::Segment { a, b, .. })) => {
                    slots.push(Slot::Line(lines.len(), p.kind));
                    if crate::scene::visible_length(view, a, b) < crate::scene::MIN_VISIBLE {
                        return Err(not_in_view());
                    }
                    lines.push(segment_line(view, a, b).ok_or_else(not_in_view)?);
                }
                (_, None) => return Err(scene_err("the scene has no primitive for it")),
                (ParamKind::Point, Some(_)) => return Err(scene_err("a point needs a dot")),
                (_, Some(_)) => return Err(scene_err("a line or a direction needs a segment")),
            }
        }
        let centre = [
            0.5 * (view.width as f64 - 1.0),
            0.5 * (view.height as f64 - 1.0),
        ];
        Ok(FeatureCamera {
            slots,
            dots: DotTracker::new(&dots, gates.clone()),
            lines: LineTracker::new(&lines, centre, gates),
            dot_params: DotParams::default(),
            line_params: LineParams::default(),
        })
    }

    /// The trackers' gates.
    pub fn gates(&self) -> &Gates {
        self.dots.gates()
    }

    /// Detects, matches and returns each parameter's observation in this frame.
    pub fn measure(&mut self, img: &GrayImage) -> Vec<ParamObservation> {
        let any_dot = self.slots.iter().any(|s| matches!(s, Slot::Dot(_)));
        let any_line = self.slots.iter().any(|s| matches!(s, Slot::Line(..)));
        let found_dots: Vec<Dot> = if any_dot {
            detect_dots(img, &self.dot_params)
        } else {
            Vec::new()
        };
        let found_lines: Vec<ImageLine> = if any_line {
            detect_lines(img, &self.line_params)
        } else {
            Vec::new()
        };
        let dot_states = self.dots.update(&found_dots);
        let line_states = self.lines.update(&found_lines);
        self.observations(&dot_states, &line_states, &found_dots, &found_lines)
    }

    /// The pixels the next [`FeatureCamera::measure_windowed`] reads: every track's search
    /// window (render only these with [`crate::render::render_spans`]).
    pub fn windows(&self, width: usize, height: usize) -> Vec<crate::image::Span> {
        let mut spans = self.dots.windows(width, height);
        spans.extend(self.lines.windows(width, height, &self.line_params));
        spans
    }

    /// [`FeatureCamera::measure`] within the tracks' search windows only (the trackers'
    /// `update_image`: the same detectors on the windows, far less work than a full
    /// frame). The detections' quality is not reported in this mode.
    pub fn measure_windowed(&mut self, img: &GrayImage) -> Vec<ParamObservation> {
        let dot_states = self.dots.update_image(img, &self.dot_params);
        let line_states = self.lines.update_image(img, &self.line_params);
        self.observations(&dot_states, &line_states, &[], &[])
    }

    /// [`FeatureCamera::measure_windowed`] rendering only what it reads, in two stages:
    /// `render(spans)` is asked first for the dots' windows and the lines' fit-only bands
    /// ([`LineTracker::fit_windows`]), then, only for the lines whose fit-only update
    /// fails, for their Hough windows ([`LineTracker::update_lazy`]). `render` must give
    /// the same pixel the same value in both calls (a deterministic renderer, or crops of
    /// one camera image). The cheap path of a tracker at a high frame rate.
    pub fn measure_tracked(
        &mut self,
        width: usize,
        height: usize,
        render: &mut dyn FnMut(&[crate::image::Span]) -> GrayImage,
    ) -> Vec<ParamObservation> {
        let mut spans = self.dots.windows(width, height);
        spans.extend(self.lines.fit_windows(width, height, &self.line_params));
        let first = render(&spans);
        let dot_states = self.dots.update_image(&first, &self.dot_params);
        let line_states = self.lines.update_lazy(&first, &self.line_params, render);
        self.observations(&dot_states, &line_states, &[], &[])
    }

    /// Each parameter's observation from its track's state (and the quality of the
    /// detection it took, found among `found_*`).
    fn observations(
        &self,
        dot_states: &[TrackState<[f64; 2]>],
        line_states: &[TrackState<DirectedLine>],
        found_dots: &[Dot],
        found_lines: &[ImageLine],
    ) -> Vec<ParamObservation> {
        self.slots
            .iter()
            .map(|slot| match *slot {
                Slot::Dot(k) => match dot_states[k] {
                    TrackState::Tracked(p) => ParamObservation {
                        image: Some([p[0], p[1], 1.0]),
                        lost: None,
                        quality: found_dots
                            .iter()
                            .find(|d| d.u == p[0] && d.v == p[1])
                            .map(|d| Quality::Dot {
                                pixels: d.pixels,
                                weight: d.weight,
                            }),
                        line: None,
                    },
                    TrackState::Lost(why) => lost(why),
                },
                Slot::Line(k, kind) => match line_states[k] {
                    TrackState::Tracked(l) => ParamObservation {
                        image: Some(match kind {
                            ParamKind::Direction => {
                                let d = l.direction();
                                [d[0], d[1], 0.0]
                            }
                            _ => [l.normal[0], l.normal[1], -l.rho],
                        }),
                        lost: None,
                        quality: found_lines
                            .iter()
                            .find(|x| {
                                x.rho.abs() == l.rho.abs() && x.normal[0].abs() == l.normal[0].abs()
                            })
                            .map(|x| Quality::Line {
                                votes: x.votes,
                                pixels: x.pixels,
                                residual: x.residual,
                            }),
                        line: Some(l),
                    },
                    TrackState::Lost(why) => lost(why),
                },
            })
            .collect()
    }
}

fn lost(why: Lost) -> ParamObservation {
    ParamObservation {
        image: None,
        lost: Some(why),
        quality: None,
        line: None,
    }
}

/// y and s from one frame's observations through the feature's `from_image`, into `y`
/// and `s` (left unchanged on an error).
///
/// # Errors
/// [`FrameError::Lost`] for the first lost parameter (y is never computed from a lost
/// primitive), [`FrameError::Image`] when `from_image` refuses the images.
pub fn y_from_image(
    feature: &dyn FeatureModel,
    k: &Mat3,
    obs: &[ParamObservation],
    y: &mut [f64],
    s: &mut [f64],
    scratch: &mut [f64],
) -> Result<(), FrameError> {
    let mut images = [[0.0; 3]; 16];
    if obs.len() > images.len() {
        return Err(FrameError::Image(ImageError::Count {
            expected: feature.info().params.len(),
            found: obs.len(),
        }));
    }
    for (i, o) in obs.iter().enumerate() {
        match (o.image, o.lost) {
            (Some(g), _) => images[i] = g,
            (None, why) => {
                return Err(FrameError::Lost {
                    param: i,
                    why: why.unwrap_or(Lost::NotFound),
                })
            }
        }
    }
    feature
        .y_from_image(k, &images[..obs.len()], y, s, scratch)
        .map_err(FrameError::Image)
}

/// The true images of `info`'s parameters with values `lambda` seen from `view`
/// ([`vs_runtime::feature::param_image`]; a point's as `(u, v, 1)`), for comparison with
/// the measured ones.
pub fn true_images(info: &FeatureInfo, lambda: &[f64], view: &View) -> Vec<[f64; 3]> {
    let k = intrinsics_matrix(view);
    info.params
        .iter()
        .map(|p| {
            let g = vs_runtime::feature::param_image(
                p.kind,
                &view.r,
                &view.t,
                &k,
                &lambda[p.offset..p.offset + p.len],
            );
            match p.kind {
                ParamKind::Point => [g[0] / g[2], g[1] / g[2], 1.0],
                _ => g,
            }
        })
        .collect()
}

/// The intrinsics matrix `K` of a view (pixels).
pub fn intrinsics_matrix(view: &View) -> Mat3 {
    let [fu, fv, u0, v0, s] = view.intrinsics;
    [[fu, s, u0], [0.0, fv, v0], [0.0, 0.0, 1.0]]
}

/// What the camera truly sees of each parameter, in the form of [`FeatureCamera`]'s
/// images: [`true_images`], except that a direction's image is the direction of its
/// segment's true (perspective) image line in `view`, not the orthographic model's (the
/// two differ by the model's error, e.g. for the paper's `angle`). `None` when a
/// direction's segment has no image line (its middle is not in front of the camera).
pub fn seen_images(
    info: &FeatureInfo,
    lambda: &[f64],
    scene: &[Primitive],
    view: &View,
) -> Option<Vec<[f64; 3]>> {
    let mut g = true_images(info, lambda, view);
    for (gi, (p, prim)) in g.iter_mut().zip(info.params.iter().zip(scene)) {
        if let (ParamKind::Direction, Primitive::Segment { a, b, .. }) = (p.kind, prim) {
            let d = segment_line(view, a, b)?.direction();
            *gi = [d[0], d[1], 0.0];
        }
    }
    Some(g)
}
