//! Regenerates the checked-in robot modules `generated/src/robots/*.rs` from
//! `reference/robots/*.urdf` (`vs_robot_gen::reference::regenerate`):
//!
//! ```sh
//! cargo run -p vs-robot-gen --example regenerate [-- [--check] [REPO_ROOT]]
//! ```
//!
//! Rewrites only what is out of date and names it; with `--check` writes nothing
//! and exits with status 1 if a file is out of date. `REPO_ROOT` defaults to the
//! repository this example was built from. Does not depend on `vs-generated`, so it
//! runs even when the checked-in modules do not compile.

use std::path::PathBuf;
use std::process::ExitCode;

use vs_robot_gen::reference;

fn main() -> ExitCode {
    let mut check = false;
    let mut root = None;
    for a in std::env::args().skip(1) {
        match a.as_str() {
            "--check" => check = true,
            s if s.starts_with('-') => {
                eprintln!(
                    "regenerate: unknown option `{s}`; usage: regenerate [--check] [REPO_ROOT]"
                );
                return ExitCode::from(2);
            }
            s => root = Some(PathBuf::from(s)),
        }
    }
    let root = root.unwrap_or_else(reference::repo_root);
    let result = if check {
        reference::stale(&root)
    } else {
        reference::regenerate(&root)
    };
    match result {
        Ok(robots) if robots.is_empty() => {
            for r in reference::ROBOTS {
                eprintln!("{}: up to date", r.output);
            }
            ExitCode::SUCCESS
        }
        Ok(robots) => {
            for r in &robots {
                if check {
                    eprintln!("{}: out of date with {}", r.output, r.urdf);
                } else {
                    eprintln!("{}: regenerated from {}", r.output, r.urdf);
                }
            }
            if check {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("regenerate: {e}");
            ExitCode::FAILURE
        }
    }
}
