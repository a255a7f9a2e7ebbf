//! Code generation.
pub mod module;

pub mod body;
pub mod layout;
pub mod program;
