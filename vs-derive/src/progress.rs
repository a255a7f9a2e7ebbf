//! A progress hook: which stage the generator is in, for a front end that
//! wants to show it when generation is slow (`vs inspect`, `vs gen` print it
//! on stderr after a second). Like `log`: one process-wide hook, nothing
//! happens when none is set.
use crate::compile::FunctionKind;
use std::sync::RwLock;

/// A stage of generation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Parsing the DSL.
    Parse,
    /// Evaluating the feature into polynomials p, z and the numeric `observe`.
    Model,
    /// Deriving θ, the reduction, A_c, ∂ẑ/∂ξ, Y_c, W, ζ.
    Derive,
    /// Simplifying one generated function.
    Simplify(FunctionKind),
    /// Emitting and formatting Rust code.
    Codegen,
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stage::Parse => f.write_str("parsing"),
            Stage::Model => f.write_str("evaluating p and z"),
            Stage::Derive => f.write_str("deriving θ, A_c, Y_c, W"),
            Stage::Simplify(k) => write!(f, "simplifying `{}`", k.name()),
            Stage::Codegen => f.write_str("formatting the code"),
        }
    }
}

/// A function told each stage as it starts.
pub type Hook = Box<dyn Fn(Stage) + Send + Sync>;

static HOOK: RwLock<Option<Hook>> = RwLock::new(None);

/// Set (or with `None` remove) the process-wide progress hook.
pub fn set_hook(hook: Option<Hook>) {
    if let Ok(mut h) = HOOK.write() {
        *h = hook;
    }
}

/// Tell the hook, if any, that `stage` starts.
pub fn report(stage: Stage) {
    if let Ok(h) = HOOK.read() {
        if let Some(h) = h.as_ref() {
            h(stage);
        }
    }
}
