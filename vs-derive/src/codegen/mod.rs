//! Code generation.
pub mod module;

pub mod body;
