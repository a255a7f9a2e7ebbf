//! vs-robot-gen's integration tests in one test binary.
mod generate;
mod reference;
