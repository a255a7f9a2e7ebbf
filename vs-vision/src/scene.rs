//! The default scene of a feature: one visible primitive per geometric parameter, so
//! that every scenario renders without a `[scene]` table.
//!
//! - a **point** is a dot (a sphere of radius [`SceneDefaults::dot_radius`]);
//! - a **line** `[u; m]` is a segment of it, ±[`SceneDefaults::half_length`] around its
//!   point nearest the camera's optical axis at the initial pose (the part the camera
//!   looks at);
//! - a **direction** `u` is a long segment along `u` (±[`SceneDefaults::direction_half_length`],
//!   as the paper's lines) through an anchor point: the anchors sit
//!   on a row around the mean, over the given views, of the point
//!   [`SceneDefaults::anchor_depth`] in front of each camera, [`SceneDefaults::anchor_spacing`]
//!   apart along the first camera's x axis (the paper's two lines: two segments of the
//!   directions through two points in view). Pass the initial and the desired view so
//!   that the segments stay in view along the way (a direction's segment seen only from
//!   the start leaves the image when the camera moves much).
//!
//! Segments are [`SceneDefaults::width`] pixels wide.

use nalgebra::Vector3;
use vs_runtime::feature::{FeatureInfo, ParamKind};

use crate::render::{Primitive, View};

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
    let Some(initial) = views.first() else {
        return Vec::new();
    };
    let col = |v: &View, j: usize| Vector3::new(v.r[0][j], v.r[1][j], v.r[2][j]);
    let (x_axis, axis) = (col(initial, 0), col(initial, 2));
    let t = Vector3::from(initial.t);
    let ahead = views
        .iter()
        .map(|v| Vector3::from(v.t) + d.anchor_depth * col(v, 2))
        .sum::<Vector3<f64>>()
        / views.len() as f64;
    let segment = |c: Vector3<f64>, u: Vector3<f64>, half: f64| Primitive::Segment {
        a: (c - half * u).into(),
        b: (c + half * u).into(),
        width: d.width,
    };
    let directions = info
        .params
        .iter()
        .filter(|p| p.kind == ParamKind::Direction)
        .count();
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
                let u = Vector3::new(v[0], v[1], v[2]).normalize();
                let shift = (k_dir as f64 - 0.5 * (directions as f64 - 1.0)) * d.anchor_spacing;
                k_dir += 1;
                out.push(segment(ahead + shift * x_axis, u, d.direction_half_length));
            }
        }
    }
    out
}
