//! Simulator for adaptive image-based visual servoing (Wang & Liu), on top of the
//! controller crate [`vs_runtime`].
//!
//! Modules: [`sim`] (RK4 closed-loop simulator: rigid-body robot, camera, adaptive
//! controller), [`faults`] (seeded camera faults: dropped frames, jitter, occlusions,
//! outliers), [`scenario`] (TOML scenarios, generic runner), [`log`] (CSV log,
//! summary), [`plot`] (PNG/SVG plots), [`anim`] (pictures of the camera view of a run: an
//! animated PNG and single frames).
//!
//! What runs on a robot (the `Feature` interface, the controller, the image history, the
//! camera and robot models) is in `vs_runtime`, which a robot program links without this
//! crate and its dependencies (TOML, JSON, plotting).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod anim;
pub mod faults;
pub mod log;
pub mod plot;
pub mod scenario;
pub mod sim;
