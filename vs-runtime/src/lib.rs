//! What runs on the robot in adaptive image-based visual servoing (Wang & Liu).
//!
//! Modules: [`robot`] (URDF, kinematics, camera Jacobian, dynamics), [`feature`] (the
//! interface of generated features), [`camera`] (intrinsics, field of view, noise, rate),
//! [`controller`] (the adaptive law of §IV), [`history`] (stored images, `P θ̂ + r`), [`supervisor`] (what the controller does
//! when the measurement is late, missing or inconsistent).
//!
//! Its only normal dependencies are nalgebra and, behind the default-on cargo feature
//! `urdf`, the URDF parser: a robot program links it without the simulator. The
//! simulator, scenarios, logs and plots are in the crate `vs-sim`.
#![forbid(unsafe_code)]

pub mod camera;
pub mod controller;
pub mod feature;
pub mod history;
pub mod robot;
pub mod supervisor;
