//! Image formation and measurement for visual servoing (issue 12).
//!
//! The pipeline of a camera in the loop, as the paper's experiment ran it (a 100 fps
//! camera, image lines found by the Hough transform), in stages with one module each:
//!
//! 1. [`image`]: 8-bit grey images and the pixel convention of `docs/DESIGN.md` §7 (the
//!    centre of the pixel in column i, row j is at `(i, j)`; pixel (i, j) covers
//!    `[i − ½, i + ½] × [j − ½, j + ½]`).
//! 2. [`render`]: a scene of visible primitives in the base frame (dots; segments of
//!    3-D lines) imaged by a calibrated pinhole camera at a pose, anti-aliased by
//!    supersampling, with optional Gaussian blur and seeded sensor noise; [`scene`]: the
//!    default scene of a feature (a dot per point, a segment per line or direction).
//! 3. [`detect`]: dots by thresholding, connected components and grey-weighted
//!    centroids, each with its quality (pixels, weight, whether it touches the border);
//!    filled regions' area, centroid and second moments by the same image moments.
//! 4. [`lines`]: image lines by a ridge map, the Hough transform and a weighted
//!    total-least-squares fit to the pixels of each line.
//! 5. [`track`]: identities from frame to frame (gates, lost and merged primitives
//!    reported, not guessed) and a consistent orientation for image lines.
//! 6. [`measure`]: one track per parameter of a feature, started from the true
//!    projections at the first frame; per frame each parameter's image as a homogeneous
//!    3-vector, and y and s from them through the feature's generated `from_image`
//!    (`vs_runtime::feature::FeatureModel::y_from_image`); a lost parameter gives no y.
//!
//! [`draw`] makes pictures of the frames: the grey image in RGB (optionally shrunk) with
//! the detections and the desired features drawn over it.
//!
//! Search windows for tracked frames: a tracker's windows ([`image::Span`]s around its
//! predictions) are rendered alone by [`render::render_spans`] (the full frame's bytes
//! there) and searched alone by [`lines::detect_line_near`] and
//! [`detect::detect_dots_near`] (`update_image` of the trackers). Accuracy and speed
//! against OpenCV: `docs/vision.md`.
//!
//! ```
//! use vs_vision::render::{Primitive, RenderSettings, View};
//! use vs_vision::detect::{detect_dots, DotParams};
//! // a camera at the origin looking along +z (R = I: its columns are the camera axes)
//! let view = View::new([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3],
//!                      [800.0, 800.0, 320.0, 240.0, 0.0], 640, 480);
//! let dot = Primitive::Dot { center: [0.01, -0.02, 1.0], radius: 0.005 };
//! let img = vs_vision::render::render(&view, &[dot], &RenderSettings::default());
//! let dots = detect_dots(&img, &DotParams::default());
//! assert_eq!(dots.len(), 1);
//! let (u, v) = (800.0 * 0.01 + 320.0, 800.0 * -0.02 + 240.0);
//! assert!((dots[0].u - u).abs() < 0.02 && (dots[0].v - v).abs() < 0.02);
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod detect;
pub mod draw;
pub mod image;
pub mod lines;
pub mod measure;
pub mod render;
pub mod scene;
pub mod track;
