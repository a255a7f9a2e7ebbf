//! The reference robots whose modules are checked in as `generated/src/robots/*.rs`
//! (the bindgen / prost "checked-in output" pattern): which URDF, camera frame and
//! output file each one has, and their regeneration as a library call.
//!
//! ```sh
//! cargo run -p vs-robot-gen --example regenerate            # rewrite what is out of date
//! cargo run -p vs-robot-gen --example regenerate -- --check # only report, exit 1 if stale
//! ```
//!
//! Paths are relative to the repository root; the header of each module records the
//! equivalent `vs robot-gen` command with these relative paths, so the files do not
//! depend on where the repository is; a robot with locked joints (the Panda's fingers)
//! records them as `--lock JOINT=POSITION`. Default gravity ([`DEFAULT_GRAVITY`](crate::DEFAULT_GRAVITY)) is built in.

use std::path::{Path, PathBuf};

use crate::chain::generate_recorded;
use crate::{Error, UrdfOptions};

/// A reference robot and its checked-in module.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceRobot {
    /// Module name (`NAME` in the generated code, `vs_generated::robots::NAME`).
    pub name: &'static str,
    /// The URDF, relative to the repository root.
    pub urdf: &'static str,
    /// The camera link that ends the chain.
    pub camera_frame: &'static str,
    /// The checked-in module, relative to the repository root.
    pub output: &'static str,
    /// Joints locked at fixed positions (rad / m) before the chain is extracted
    /// (`vs_runtime::robot::UrdfOptions::locked_joints`): the module is generated from
    /// the reduced model, and a `Robot` must be built with the same locks
    /// ([`ReferenceRobot::options`]) to accept it.
    pub locked_joints: &'static [(&'static str, f64)],
}

/// The reference robots, in `generated/src/robots/mod.rs` order.
pub const ROBOTS: [ReferenceRobot; 3] = [
    ReferenceRobot {
        name: "arm3",
        urdf: "reference/robots/arm3.urdf",
        camera_frame: "camera",
        output: "generated/src/robots/arm3.rs",
        locked_joints: &[],
    },
    ReferenceRobot {
        name: "ur5",
        urdf: "reference/robots/ur5.urdf",
        camera_frame: "camera",
        output: "generated/src/robots/ur5.rs",
        locked_joints: &[],
    },
    // The Panda's gripper fingers locked as in `reference/make_panda_reference.py`.
    ReferenceRobot {
        name: "panda",
        urdf: "reference/robots/panda.urdf",
        camera_frame: "camera",
        output: "generated/src/robots/panda.rs",
        locked_joints: &[("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)],
    },
];

/// The repository this crate was built from (its manifest directory's parent).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

impl ReferenceRobot {
    /// The URDF loader's options for this robot: its [`ReferenceRobot::locked_joints`].
    pub fn options(&self) -> UrdfOptions {
        self.locked_joints
            .iter()
            .fold(UrdfOptions::new(), |o, &(joint, position)| {
                o.lock(joint, position)
            })
    }

    /// The module text this robot's checked-in file must hold, generated from the
    /// URDF under the repository root `root`.
    ///
    /// # Errors
    /// As [`generate_module`](crate::generate_module).
    pub fn generate(&self, root: &Path) -> Result<String, Error> {
        let urdf = Path::new(self.urdf);
        generate_recorded(
            &root.join(urdf),
            urdf,
            self.camera_frame,
            self.name,
            None,
            &self.options(),
            &crate::EmitOptions::default(),
        )
        .map(|g| g.code)
    }

    /// Whether the checked-in file under `root` is byte-identical to a fresh
    /// generation (a missing file is not).
    ///
    /// # Errors
    /// As [`ReferenceRobot::generate`], or the file exists but cannot be read.
    pub fn is_up_to_date(&self, root: &Path) -> Result<bool, Error> {
        let code = self.generate(root)?;
        Ok(read(&root.join(self.output))?.as_deref() == Some(code.as_bytes()))
    }
}

/// The file's bytes, `None` if it does not exist.
fn read(path: &Path) -> Result<Option<Vec<u8>>, Error> {
    match std::fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(Error::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// The reference robots whose checked-in module under `root` is missing or differs
/// from a fresh generation.
///
/// # Errors
/// As [`ReferenceRobot::is_up_to_date`].
pub fn stale(root: &Path) -> Result<Vec<ReferenceRobot>, Error> {
    let mut out = Vec::new();
    for r in ROBOTS {
        if !r.is_up_to_date(root)? {
            out.push(r);
        }
    }
    Ok(out)
}

/// Whether every checked-in module under `root` is byte-identical to a fresh
/// generation.
///
/// # Errors
/// As [`ReferenceRobot::is_up_to_date`].
pub fn is_up_to_date(root: &Path) -> Result<bool, Error> {
    Ok(stale(root)?.is_empty())
}

/// Regenerates every reference module under `root`, writing only the files whose
/// content changes (an unchanged file keeps its modification time, so cargo does not
/// rebuild `vs-generated`); returns the robots whose file was written. Everything is
/// generated before anything is written, so an error leaves the files as they were.
///
/// # Errors
/// As [`ReferenceRobot::generate`], or a file cannot be read or written.
pub fn regenerate(root: &Path) -> Result<Vec<ReferenceRobot>, Error> {
    let mut todo = Vec::new();
    for r in ROBOTS {
        let code = r.generate(root)?;
        let path = root.join(r.output);
        if read(&path)?.as_deref() != Some(code.as_bytes()) {
            todo.push((r, path, code));
        }
    }
    let mut written = Vec::new();
    for (r, path, code) in todo {
        std::fs::write(&path, code).map_err(|source| Error::Io { path, source })?;
        written.push(r);
    }
    Ok(written)
}
