//! Code generation.
pub mod module;

pub mod body;
pub mod program;
