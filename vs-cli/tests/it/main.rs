//! The `vs` command's tests (it runs the built binary) in one test binary.
mod build;
mod camera;
mod cli;
mod robot_gen;
mod sim_camera;
mod sim_file;

/// The repository root (the CLI's working directory in these tests).
pub(crate) const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// Runs the built `vs` with `args` in [`ROOT`]: (success, stdout, stderr).
pub(crate) fn vs_at_root(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vs"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
