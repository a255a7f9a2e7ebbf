//! Runtime for adaptive image-based visual servoing (Wang & Liu).
//!
//! Modules: [`robot`] (URDF, kinematics, camera Jacobian, dynamics), [`feature`] (the
//! interface of generated features), [`camera`] (intrinsics, field of view, noise, rate),
//! [`controller`] (the adaptive law of §IV), [`history`] (stored images, `P θ̂ + r`),
//! [`sim`] (RK4 closed-loop simulator), [`scenario`] (TOML scenarios, generic runner),
//! [`log`] (CSV log, summary), [`plot`] (PNG/SVG plots).
#![forbid(unsafe_code)]

pub mod camera;
pub mod controller;
pub mod feature;
pub mod history;
pub mod log;
pub mod plot;
pub mod robot;
pub mod scenario;
pub mod sim;
