//! vs-derive's integration tests in one test binary (one link instead of four).
mod errors;
mod fuzz;
mod limits;
mod simplified;
