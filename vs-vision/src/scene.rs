//! The default scene of a feature: one visible primitive per geometric parameter, so
//! that every scenario renders without a `[scene]` table.
//!
//! - a **point** is a dot (a sphere of radius [`SceneDefaults::dot_radius`]);
//! - a **line** `[u; m]` is a segment of it, ±[`SceneDefaults::half_length`] around its
//!   point nearest the camera's optical axis at the initial pose (the part the camera
//!   looks at);
//! - a **direction** `u` is a long segment along `u` (±[`SceneDefaults::direction_half_length`],
//!   as the paper's lines) through an anchor point: the anchors sit on a row
//!   [`SceneDefaults::anchor_spacing`] apart along the first camera's x axis, around a
//!   centre chosen so that every segment stays in view from every given view: among the
//!   points 0.5, 0.75, 1, 1.5 and 2 × [`SceneDefaults::anchor_depth`] in front of each
//!   view's camera, among those the first view sees every segment of (the tracks start
//!   there), the one from which most views see every segment over at least
//!   [`MIN_VISIBLE`] pixels, then whose shortest visible segment is longest (the paper's
//!   two lines: two segments across the image all along the motion; a motion that
//!   sweeps the view over more than the segments cover loses them for a while, which the
//!   tracker reports). Pass views sampled along the camera's trajectory (a
//!   direction's segment placed for the start alone leaves the image when the camera
//!   moves much).
//!
//! Segments are [`SceneDefaults::width`] pixels wide.
//!
//! A scenario's `[scene]` table ([`SceneSpec`]) changes these sizes, places the anchors
//! of directions itself, and adds distractors (dots and segments that are not the
//! feature's) and the grey levels of the background and the primitives:
//!
//! ```toml
//! [scene]
//! dot_radius = 0.006                 # m
//! width = 4.0                        # px, segments
//! anchors = { u1 = [1.2, 0.0, 0.4] } # m, base frame, one per direction (optional)
//! background = 30.0                  # grey levels
//! foreground = 220.0
//! distractors = [
//!   { dot = [1.3, 0.1, 0.3] },                                      # radius: dot_radius
//!   { segment = [[1.2, -0.2, 0.2], [1.2, 0.2, 0.2]], width = 2.0 }, # px
//! ]
//! occluders = [ { center = [1.0, 0.0, 0.3], radius = 0.05 } ]       # level: background
//! ```

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::Deserialize;
use vs_runtime::feature::{FeatureInfo, ParamKind};

use crate::render::{Primitive, View};

/// Shortest visible image length (px) of a direction's segment that counts as seen when
/// the default scene places the anchors.
pub const MIN_VISIBLE: f64 = 100.0;

/// Sizes of the default scene.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneDefaults {
    /// Radius of a point's dot (m).
    pub dot_radius: f64,
    /// Half the length of a line's segment (m).
    pub half_length: f64,
    /// Half the length of a direction's segment (m): long, as the paper's lines (edges
    /// across the whole view), so that it stays in view while the camera moves.
    pub direction_half_length: f64,
    /// Width of segments on the image (px).
    pub width: f64,
    /// Distance of the directions' anchors in front of the initial camera (m).
    pub anchor_depth: f64,
    /// Spacing of the directions' anchors along the initial camera's x axis (m).
    pub anchor_spacing: f64,
}

impl Default for SceneDefaults {
    /// Dots of 5 mm radius, line segments ±0.15 m and direction segments ±1 m long, 3 px
    /// wide, anchors 1 m in front of the camera and 0.08 m apart.
    fn default() -> Self {
        SceneDefaults {
            dot_radius: 0.005,
            half_length: 0.15,
            direction_half_length: 1.0,
            width: 3.0,
            anchor_depth: 1.0,
            anchor_spacing: 0.08,
        }
    }
}

/// The primitives of `info`'s parameters with values `lambda` (base frame), for the
/// cameras `views` (the first is the initial view; see the module docs), in the order of
/// `info.params`. An empty `views` gives an empty scene.
pub fn default_scene(
    info: &FeatureInfo,
    lambda: &[f64],
    views: &[View],
    d: &SceneDefaults,
) -> Vec<Primitive> {
    scene_with_anchors(info, lambda, views, d, &BTreeMap::new())
}

/// [`default_scene`], with the anchor of each direction named in `anchors` (parameter
/// name → base-frame point, m) instead of the chosen one.
fn scene_with_anchors(
    info: &FeatureInfo,
    lambda: &[f64],
    views: &[View],
    d: &SceneDefaults,
    anchors: &BTreeMap<String, [f64; 3]>,
) -> Vec<Primitive> {
    let Some(initial) = views.first() else {
        return Vec::new();
    };
    let col = |v: &View, j: usize| Vector3::new(v.r[0][j], v.r[1][j], v.r[2][j]);
    let (x_axis, axis) = (col(initial, 0), col(initial, 2));
    let t = Vector3::from(initial.t);
    let segment = |c: Vector3<f64>, u: Vector3<f64>, half: f64| Primitive::Segment {
        a: (c - half * u).into(),
        b: (c + half * u).into(),
        width: d.width,
    };
    let dirs: Vec<Vector3<f64>> = info
        .params
        .iter()
        .filter(|p| p.kind == ParamKind::Direction)
        .map(|p| {
            let v = &lambda[p.offset..p.offset + p.len];
            Vector3::new(v[0], v[1], v[2]).normalize()
        })
        .collect();
    let directions = dirs.len();
    let shift = |k: usize| (k as f64 - 0.5 * (directions as f64 - 1.0)) * d.anchor_spacing;
    // the anchors' centre: the candidate that most views see all segments of (at least
    // MIN_VISIBLE px each), then whose shortest visible segment is longest
    let score_in = |v: &View, c: Vector3<f64>| -> f64 {
        let mut shortest = f64::INFINITY;
        for (k, u) in dirs.iter().enumerate() {
            let p = c + shift(k) * x_axis;
            let (a, b) = (
                p - d.direction_half_length * u,
                p + d.direction_half_length * u,
            );
            shortest = shortest.min(visible_length(v, &a.into(), &b.into()));
        }
        shortest
    };
    let score = |c: Vector3<f64>| -> (usize, f64) {
        let (mut seen, mut worst) = (0, f64::INFINITY);
        for v in views {
            let shortest = score_in(v, c);
            seen += usize::from(shortest >= MIN_VISIBLE);
            worst = worst.min(shortest);
        }
        (seen, worst)
    };
    let mut ahead = t + d.anchor_depth * axis;
    if directions > 0 {
        let mut best = score(ahead);
        for v in views {
            for f in [0.5, 0.75, 1.0, 1.5, 2.0] {
                let c = Vector3::from(v.t) + f * d.anchor_depth * col(v, 2);
                let sc = score(c);
                // the tracks start at the first view: it must see every segment
                let first = score_in(initial, c) >= MIN_VISIBLE;
                if first && (sc.0 > best.0 || (sc.0 == best.0 && sc.1 > best.1)) {
                    (ahead, best) = (c, sc);
                }
            }
        }
    }
    let mut k_dir = 0;
    let mut out = Vec::new();
    for p in &info.params {
        let v = &lambda[p.offset..p.offset + p.len];
        match p.kind {
            ParamKind::Point => out.push(Primitive::Dot {
                center: [v[0], v[1], v[2]],
                radius: d.dot_radius,
            }),
            ParamKind::Line => {
                let u = Vector3::new(v[0], v[1], v[2]).normalize();
                let m = Vector3::new(v[3], v[4], v[5]);
                // foot of the origin on the line, then the point nearest the optical axis
                let p0 = u.cross(&m);
                let w0 = p0 - t;
                let (b, du, ea) = (u.dot(&axis), u.dot(&w0), axis.dot(&w0));
                let denom = 1.0 - b * b;
                let s = if denom > 1e-9 {
                    (b * ea - du) / denom
                } else {
                    -du
                };
                out.push(segment(p0 + s * u, u, d.half_length));
            }
            ParamKind::Direction => {
                let u = dirs[k_dir];
                let anchor = match anchors.get(&p.name) {
                    Some(a) => Vector3::from(*a),
                    None => ahead + shift(k_dir) * x_axis,
                };
                out.push(segment(anchor, u, d.direction_half_length));
                k_dir += 1;
            }
        }
    }
    out
}

/// A scenario's `[scene]` table (module docs); every field is optional.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// [`SceneDefaults::dot_radius`] (m).
    pub dot_radius: Option<f64>,
    /// [`SceneDefaults::width`] (px).
    pub width: Option<f64>,
    /// [`SceneDefaults::half_length`] (m).
    pub line_half_length: Option<f64>,
    /// [`SceneDefaults::direction_half_length`] (m).
    pub direction_half_length: Option<f64>,
    /// The anchor point of a direction's segment, by parameter name (m, base frame).
    #[serde(default)]
    pub anchors: BTreeMap<String, [f64; 3]>,
    /// Grey level of the background (0–255).
    pub background: Option<f64>,
    /// Grey level of the primitives (0–255).
    pub foreground: Option<f64>,
    /// Dots and segments that are not the feature's.
    #[serde(default)]
    pub distractors: Vec<DistractorSpec>,
    /// Opaque spheres drawn over everything (e.g. something passing between the camera
    /// and the scene).
    #[serde(default)]
    pub occluders: Vec<OccluderSpec>,
}

/// An occluder of a `[scene]` table: `{ center = [x, y, z], radius = r, level = g }`, an
/// opaque sphere (m, base frame) drawn at grey level `g` (the background's by default)
/// over every other primitive ([`Primitive::Occluder`]).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OccluderSpec {
    /// Centre (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// Grey level (0–255).
    pub level: Option<f64>,
}

/// A distractor of a `[scene]` table: a dot or a segment (base frame, m).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged, deny_unknown_fields)]
pub enum DistractorSpec {
    /// `{ dot = [x, y, z], radius = r }` (radius: the scene's dot radius by default).
    Dot {
        /// Centre (m).
        dot: [f64; 3],
        /// Radius (m).
        radius: Option<f64>,
    },
    /// `{ segment = [[x, y, z], [x, y, z]], width = w }` (width: the scene's by default).
    Segment {
        /// End points (m).
        segment: [[f64; 3]; 2],
        /// Width (px).
        width: Option<f64>,
    },
}

/// A scene built from a [`SceneSpec`]: the feature's primitives (one per parameter, in
/// the parameters' order), the distractors, and the grey levels.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// One primitive per parameter of the feature.
    pub feature: Vec<Primitive>,
    /// The distractors.
    pub distractors: Vec<Primitive>,
    /// The occluders, drawn last.
    pub occluders: Vec<Primitive>,
    /// Background grey level.
    pub background: f64,
    /// Primitives' grey level.
    pub foreground: f64,
}

impl Scene {
    /// Every primitive to render: the feature's, the distractors, then the occluders.
    pub fn primitives(&self) -> Vec<Primitive> {
        self.feature
            .iter()
            .chain(&self.distractors)
            .chain(&self.occluders)
            .cloned()
            .collect()
    }

    /// `settings` with this scene's grey levels.
    pub fn settings(
        &self,
        settings: &crate::render::RenderSettings,
    ) -> crate::render::RenderSettings {
        crate::render::RenderSettings {
            background: self.background,
            foreground: self.foreground,
            ..settings.clone()
        }
    }
}

/// Checks a `[scene]` coordinate triple: finite numbers.
fn finite(field: &str, v: &[f64; 3]) -> Result<(), String> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!(
            "{field}: coordinates must be finite numbers (m), got {v:?}"
        ))
    }
}

/// Checks a `[scene]` size: a positive finite number.
fn positive(field: &str, v: f64, unit: &str) -> Result<f64, String> {
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "{field}: must be a positive number ({unit}), got {v}"
        ))
    }
}

impl SceneSpec {
    /// The scene of `info`'s parameters with values `lambda`, for the `views` along the
    /// camera's trajectory ([`default_scene`] with this table's sizes and anchors).
    ///
    /// # Errors
    /// A field that is not valid, named as `scene.FIELD` with what to give instead: a size
    /// that is not a positive number, a grey level outside 0–255 or a foreground no
    /// brighter than the background, an anchor of a parameter that is not a direction of
    /// the feature, a non-finite coordinate, a segment of zero length.
    pub fn build(
        &self,
        info: &FeatureInfo,
        lambda: &[f64],
        views: &[View],
    ) -> Result<Scene, String> {
        let mut d = SceneDefaults::default();
        if let Some(v) = self.dot_radius {
            d.dot_radius = positive("scene.dot_radius", v, "m")?;
        }
        if let Some(v) = self.width {
            d.width = positive("scene.width", v, "px")?;
        }
        if let Some(v) = self.line_half_length {
            d.half_length = positive("scene.line_half_length", v, "m")?;
        }
        if let Some(v) = self.direction_half_length {
            d.direction_half_length = positive("scene.direction_half_length", v, "m")?;
        }
        let level = |name: &str, v: Option<f64>, default: f64| -> Result<f64, String> {
            match v {
                None => Ok(default),
                Some(v) if (0.0..=255.0).contains(&v) => Ok(v),
                Some(v) => Err(format!("scene.{name}: a grey level is 0 to 255, got {v}")),
            }
        };
        let settings = crate::render::RenderSettings::default();
        let background = level("background", self.background, settings.background)?;
        let foreground = level("foreground", self.foreground, settings.foreground)?;
        if foreground <= background + 10.0 {
            return Err(format!(
                "scene.foreground: {foreground} is not brighter than the background {background} \
                 by more than 10 grey levels: nothing could be detected"
            ));
        }
        let directions: Vec<&str> = info
            .params
            .iter()
            .filter(|p| p.kind == ParamKind::Direction)
            .map(|p| p.name.as_str())
            .collect();
        for (name, a) in &self.anchors {
            if !directions.contains(&name.as_str()) {
                return Err(format!(
                    "scene.anchors.{name}: `{}` has no direction parameter `{name}`; {}",
                    info.name,
                    if directions.is_empty() {
                        "it has no directions, so remove `anchors`".to_string()
                    } else {
                        format!("its directions are {}", directions.join(", "))
                    }
                ));
            }
            finite(&format!("scene.anchors.{name}"), a)?;
        }
        let mut distractors = Vec::new();
        for (i, x) in self.distractors.iter().enumerate() {
            let field = format!("scene.distractors[{i}]");
            distractors.push(match x {
                DistractorSpec::Dot { dot, radius } => {
                    finite(&format!("{field}.dot"), dot)?;
                    Primitive::Dot {
                        center: *dot,
                        radius: positive(
                            &format!("{field}.radius"),
                            radius.unwrap_or(d.dot_radius),
                            "m",
                        )?,
                    }
                }
                DistractorSpec::Segment { segment, width } => {
                    finite(&format!("{field}.segment[0]"), &segment[0])?;
                    finite(&format!("{field}.segment[1]"), &segment[1])?;
                    if segment[0] == segment[1] {
                        return Err(format!("{field}.segment: its two ends are the same point"));
                    }
                    Primitive::Segment {
                        a: segment[0],
                        b: segment[1],
                        width: positive(&format!("{field}.width"), width.unwrap_or(d.width), "px")?,
                    }
                }
            });
        }
        let mut occluders = Vec::new();
        for (i, o) in self.occluders.iter().enumerate() {
            let field = format!("scene.occluders[{i}]");
            finite(&format!("{field}.center"), &o.center)?;
            occluders.push(Primitive::Occluder {
                center: o.center,
                radius: positive(&format!("{field}.radius"), o.radius, "m")?,
                level: level(&format!("occluders[{i}].level"), o.level, background)?,
            });
        }
        Ok(Scene {
            feature: scene_with_anchors(info, lambda, views, &d, &self.anchors),
            distractors,
            occluders,
            background,
            foreground,
        })
    }
}

/// Length (px) of the part of the segment `a`–`b` (base frame) that `view` images inside
/// its frame: the segment clipped to `min_depth` in front of the camera, projected, and
/// clipped to the image rectangle `[−½, width − ½] × [−½, height − ½]`.
pub fn visible_length(view: &View, a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (ca, cb) = (view.to_camera(a), view.to_camera(b));
    let z0 = view.min_depth;
    // clip in depth: the parameter range [s0, s1] of a + s (b − a) with z ≥ z0
    let (mut s0, mut s1) = (0.0_f64, 1.0_f64);
    let dz = cb[2] - ca[2];
    if dz.abs() < 1e-15 {
        if ca[2] < z0 {
            return 0.0;
        }
    } else {
        let s = (z0 - ca[2]) / dz;
        if dz > 0.0 {
            s0 = s0.max(s);
        } else {
            s1 = s1.min(s);
        }
    }
    if s0 >= s1 {
        return 0.0;
    }
    let at = |s: f64| -> [f64; 3] { std::array::from_fn(|i| ca[i] + s * (cb[i] - ca[i])) };
    let (p, q) = (view.pixel_of_camera(&at(s0)), view.pixel_of_camera(&at(s1)));
    let rect = [
        -0.5,
        -0.5,
        view.width as f64 - 0.5,
        view.height as f64 - 0.5,
    ];
    crate::image::clip_segment(p, q, rect).map_or(0.0, |(a, b)| (b[0] - a[0]).hypot(b[1] - a[1]))
}
