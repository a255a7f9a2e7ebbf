//! Every cross-crate test, one module per topic, in one test binary: one link of the
//! whole workspace instead of one per file (README, "Build times").
//!
//! `alloc`, `sim_alloc` and `robot_generated` count allocations with the per-thread
//! counting allocator installed here.

#[global_allocator]
static GLOBAL: vs_tests::CountingAlloc = vs_tests::CountingAlloc;

#[macro_use]
mod sim_support;

mod alloc;
mod camera_noise;
mod dims;
mod identifiability;
mod identities;
mod image;
mod loaded;
mod program;
mod robot_generated;
mod sim_alloc;
mod sim_conditions;
mod sim_faults;
mod sim_features;
mod sim_history;
mod sim_paper;
mod sim_robust;
mod sim_vision;
mod snapshots;
mod supervisor;
