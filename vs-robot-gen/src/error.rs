//! Errors of the URDF-to-module API ([`generate_module`](crate::generate_module),
//! [`check`](crate::check()), [`reference`](crate::reference)).

use std::fmt;
use std::path::PathBuf;

use vs_runtime::robot::RobotError;

use crate::{SpecError, MAX_DOF};

/// Why a module could not be generated, checked or written. Every message says what
/// is wrong and what to do.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The URDF could not be read, or the runtime could not extract a chain from it
    /// (missing camera frame, branching tree, unsupported joint, bad armature, ...).
    Robot(RobotError),
    /// The chain's number of moving joints is outside `1..=MAX_DOF`.
    Dof {
        /// The URDF file.
        urdf: PathBuf,
        /// The camera link that ends the chain.
        camera: String,
        /// Moving joints found from the base to the camera link.
        dof: usize,
    },
    /// The module name is not a Rust identifier of letters, digits and `_`.
    Name(String),
    /// The extracted chain cannot be generated.
    Spec {
        /// The URDF file.
        urdf: PathBuf,
        /// What is wrong with the chain.
        error: SpecError,
    },
    /// The traced functions differ from the runtime's generic algorithm by more than
    /// [`CHECK_TOLERANCE`](crate::CHECK_TOLERANCE) (a generator bug).
    Mismatch {
        /// The URDF file.
        urdf: PathBuf,
        /// The functions above the tolerance with their worst relative differences.
        failures: Vec<(&'static str, f64)>,
    },
    /// [`check`](crate::check()) has no generic-algorithm counterpart for a generated
    /// function (a function was added to [`FUNCTIONS`](crate::FUNCTIONS) only).
    NoReference(&'static str),
    /// A generated file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Robot(e) => write!(f, "{e}"),
            Error::Dof { urdf, camera, dof } => write!(
                f,
                "{}: the chain to '{camera}' has {dof} joints; vs robot-gen handles 1 to {MAX_DOF}",
                urdf.display()
            ),
            Error::Name(name) => write!(
                f,
                "`{name}` is not a module name; use letters, digits and _ (not first)"
            ),
            Error::Spec { urdf, error } => write!(f, "{}: {error}", urdf.display()),
            Error::Mismatch { urdf, failures } => {
                let bad: Vec<String> = failures
                    .iter()
                    .map(|(n, e)| format!("{n} {e:.1e}"))
                    .collect();
                write!(
                    f,
                    "{}: the traced functions differ from the generic algorithm ({}); this is a \
                     generator bug, please report it with the URDF",
                    urdf.display(),
                    bad.join(", ")
                )
            }
            Error::NoReference(name) => write!(
                f,
                "--check has no reference for the generated function `{name}`; add it to \
                 vs-robot-gen/src/check.rs"
            ),
            Error::Io { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Robot(e) => Some(e),
            Error::Spec { error, .. } => Some(error),
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<RobotError> for Error {
    fn from(e: RobotError) -> Self {
        Error::Robot(e)
    }
}
