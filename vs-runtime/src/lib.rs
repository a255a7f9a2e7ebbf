//! Runtime for adaptive image-based visual servoing (Wang & Liu).
//!
//! Modules: [`robot`] (URDF, kinematics, camera Jacobian, dynamics).
#![forbid(unsafe_code)]

pub mod robot;
