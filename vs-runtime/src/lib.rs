//! Runtime for adaptive image-based visual servoing (Wang & Liu).
//!
//! Modules: [`robot`] (URDF, kinematics, camera Jacobian, dynamics).
#![forbid(unsafe_code)]

pub mod camera;
pub mod controller;
pub mod feature;
pub mod history;
pub mod log;
pub mod plot;
pub mod scenario;
pub mod sim;
pub mod robot;
