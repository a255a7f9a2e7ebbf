//! The `vs` command's tests (it runs the built binary) in one test binary.
mod cli;
mod robot_gen;
mod sim_file;
