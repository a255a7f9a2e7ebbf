//! The builder a crate calls from its `build.rs` (like `prost-build`).
//!
//! In `build.rs`'s `main`:
//! ```no_run
//! vs_derive::Builder::new()
//!     .feature_dir("features")          // every *.vs file in it
//!     .runtime_crate("::vs_runtime")    // implement vs_runtime's Feature trait
//!     .compile_or_exit("features.rs");  // writes $OUT_DIR/features.rs
//! ```
//! and in `src/lib.rs`: `include!(concat!(env!("OUT_DIR"), "/features.rs"));`
use crate::codegen::module::RuntimePath;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Generator configuration for a `build.rs`.
#[derive(Clone, Debug, Default)]
pub struct Builder {
    dirs: Vec<PathBuf>,
    files: Vec<PathBuf>,
    /// The runtime crate path, parsed by [`Builder::runtime_crate`] (an invalid
    /// one is reported by [`Builder::generate`]).
    runtime: Option<Result<RuntimePath>>,
    rerun: bool,
    param: crate::reduce::Parameterization,
    math: crate::codegen::body::Math,
}

/// The result of a run: the formatted source and the features it holds.
#[derive(Clone, Debug)]
pub struct Generated {
    /// The formatted Rust source of all modules.
    pub source: String,
    /// One entry per feature, in output order.
    pub features: Vec<crate::compile::Compiled>,
    /// The feature file of each entry of `features`.
    pub files: Vec<PathBuf>,
}

impl Generated {
    /// Writes the source to `$OUT_DIR/<file_name>` (only when it changed, so that
    /// dependents are not rebuilt needlessly).
    pub fn write_to_out_dir(&self, file_name: &str) -> Result<PathBuf> {
        let out = std::env::var_os("OUT_DIR").ok_or_else(|| {
            Error::plain("OUT_DIR is not set")
                .help("call Builder::compile from a build script, or use Builder::generate")
        })?;
        let path = PathBuf::from(out).join(file_name);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(self.source.as_str()) {
            std::fs::write(&path, &self.source)
                .map_err(|e| Error::plain(format!("cannot write {}: {e}", path.display())))?;
        }
        Ok(path)
    }
}

impl Builder {
    /// A builder with no inputs, no runtime trait, printing `rerun-if-changed`.
    pub fn new() -> Builder {
        Builder {
            rerun: true,
            ..Builder::default()
        }
    }
    /// Add every `*.vs` file of a directory (sorted by name, so output order is stable).
    pub fn feature_dir(mut self, dir: impl AsRef<Path>) -> Builder {
        self.dirs.push(dir.as_ref().to_path_buf());
        self
    }
    /// Add one feature file.
    pub fn feature_file(mut self, file: impl AsRef<Path>) -> Builder {
        self.files.push(file.as_ref().to_path_buf());
        self
    }
    /// Implement `<path>::feature::Feature` for each generated `Feature` struct.
    /// The path is parsed here; if it is not a Rust path, [`Builder::generate`]
    /// returns that error.
    pub fn runtime_crate(mut self, path: &str) -> Builder {
        self.runtime = Some(RuntimePath::parse(path));
        self
    }
    /// Which θ the generated code uses: [`Parameterization::Reduced`](crate::Parameterization)
    /// (the default: the base parameters, identical to the raw monomials when all
    /// are identifiable) or `Raw` (the paper's monomials).
    pub fn parameterization(mut self, param: crate::reduce::Parameterization) -> Builder {
        self.param = param;
        self
    }
    /// Where the generated code takes `sqrt` from (the only float function it calls):
    /// [`Math::Std`](crate::Math) (the default, `f64::sqrt`, needs `std`) or
    /// `Math::Libm` (`::libm::sqrt`, so the modules use `core` only and can be
    /// `include!`d in a `#![no_std]` crate, which must then depend on the `libm`
    /// crate). Nothing else in the output changes; both square roots are correctly
    /// rounded, so the values are the same. A runtime trait impl
    /// ([`Builder::runtime_crate`]) is still emitted if asked for; leave it out on
    /// a microcontroller unless the runtime crate is `no_std` too.
    /// See `examples/no_std_feature`.
    pub fn math(mut self, math: crate::codegen::body::Math) -> Builder {
        self.math = math;
        self
    }
    /// Do not print `cargo:rerun-if-changed` lines (when not run from a build script).
    pub fn quiet(mut self) -> Builder {
        self.rerun = false;
        self
    }

    fn inputs(&self) -> Result<Vec<PathBuf>> {
        let mut out = Vec::new();
        for d in &self.dirs {
            let rd = std::fs::read_dir(d).map_err(|e| {
                Error::plain(format!(
                    "cannot read the feature directory {}: {e}",
                    d.display()
                ))
                .help("pass an existing directory to Builder::feature_dir")
            })?;
            let mut files: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "vs"))
                .collect();
            files.sort();
            if self.rerun {
                println!("cargo:rerun-if-changed={}", d.display());
            }
            out.extend(files);
        }
        out.extend(self.files.iter().cloned());
        Ok(out)
    }

    /// Run the generator and return the formatted source (on a large stack,
    /// [`crate::limits`]).
    pub fn generate(&self) -> Result<Generated> {
        crate::limits::with_stack(|| self.generate_here())
    }

    fn generate_here(&self) -> Result<Generated> {
        let runtime = self.runtime.clone().transpose()?;
        let mut source = String::from(
            "// @generated by vs-derive. Do not edit: change the feature files instead.\n",
        );
        let inputs = self.inputs()?;
        if self.rerun {
            for f in &inputs {
                println!("cargo:rerun-if-changed={}", f.display());
            }
        }
        // one job per feature file, on worker threads (crate::limits::parallel_map);
        // the runtime path crosses as text (a parsed path holds spans)
        let rt = runtime.as_ref().map(|r| r.text());
        let (param, math) = (self.param, self.math);
        let one = |f: &PathBuf| -> std::result::Result<_, crate::error::Detached> {
            let run = || -> Result<_> {
                let src = std::fs::read_to_string(f).map_err(|e| {
                    Error::plain(format!("cannot read feature file {}: {e}", f.display()))
                })?;
                let c = crate::compile_str_with(&src, Some(f), param)?;
                let runtime = rt.as_deref().map(RuntimePath::parse).transpose()?;
                let code = crate::codegen::module::module_source_with(&c, runtime.as_ref(), math);
                Ok((c, code))
            };
            run().map_err(Error::detach)
        };
        let done = crate::limits::parallel_map(inputs.iter().collect(), one);
        let mut features = Vec::new();
        let mut files = Vec::new();
        let mut names = std::collections::BTreeMap::new();
        for (f, r) in inputs.into_iter().zip(done) {
            let (c, code) = r?;
            if let Some(prev) = names.insert(c.analysis.model.name.clone(), f.clone()) {
                return Err(Error::plain(format!(
                    "two feature files define `{}`: {} and {}",
                    c.analysis.model.name,
                    prev.display(),
                    f.display()
                ))
                .help("feature names must be unique: they name the generated modules"));
            }
            source.push_str(&code);
            features.push(c);
            files.push(f);
        }
        crate::progress::report(crate::progress::Stage::Codegen);
        Ok(Generated {
            source,
            features,
            files,
        })
    }

    /// Generate into `$OUT_DIR/<file_name>`.
    pub fn compile(&self, file_name: &str) -> Result<PathBuf> {
        self.generate()?.write_to_out_dir(file_name)
    }

    /// [`Builder::compile`], printing a readable error and exiting with status 1 on failure
    /// (what a `build.rs` wants: cargo shows the message under the build script's output).
    pub fn compile_or_exit(&self, file_name: &str) -> PathBuf {
        or_exit(self.compile(file_name))
    }
}

/// The value, or the readable error printed and exit status 1: what a `build.rs`
/// wants (cargo shows the message under the build script's output).
pub fn or_exit<T>(r: Result<T>) -> T {
    r.unwrap_or_else(|e| {
        eprintln!("\n{e}");
        std::process::exit(1)
    })
}
