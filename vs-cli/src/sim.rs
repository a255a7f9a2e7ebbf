//! `vs sim SCENARIO [--out DIR]`: run one scenario, write its log, plots and summary.
//!
//! The feature is a run-time [`FeatureModel`]: a built-in's compiled functions
//! (`vs_generated::model`) or a `.vs` file generated at load time
//! ([`crate::features::model_of_file`]). The robot's DOF is a compile-time constant of the
//! robot model; this module dispatches the scenario's DOF to the instantiations 1 to
//! [`MAX_DOF`].

use std::path::{Path, PathBuf};
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use vs_runtime::feature::FeatureModel;
use vs_sim::log::{SimLog, Summary};
use vs_sim::scenario::{FeatureSource, Scenario};

/// The largest robot DOF `vs sim` is instantiated for (every chain of 1 to 7 joints).
pub const MAX_DOF: usize = 7;

/// The scenario's feature as a run-time model: a built-in by name, or a feature file
/// generated now.
///
/// # Errors
/// `[feature]` with both or neither of `name` and `file`, an unknown built-in, a file
/// that cannot be read or does not generate (the generator's located error), each
/// prefixed by the scenario's path and the field.
pub fn feature_model(scn: &Scenario) -> Result<Arc<dyn FeatureModel>, String> {
    match scn.feature_source().map_err(|e| e.to_string())? {
        FeatureSource::Builtin(name) => vs_generated::model(&name).ok_or_else(|| {
            format!(
                "{}: feature.name: unknown feature `{name}`; the built-in features are {} \
                 (or give `file = \"my_feature.vs\"`)",
                scn.path.display(),
                crate::features::builtin_names().join(", ")
            )
        }),
        FeatureSource::File(path) => crate::features::model_of_file(&path)
            .map_err(|e| format!("{}: feature.file: {}", scn.path.display(), e.trim_end())),
    }
}

/// Runs a loaded scenario with `feature` (from [`feature_model`]): dispatches on the
/// robot DOF, calls `progress(step, steps)` during the run. Returns the summary (with
/// which rigid-body dynamics ran, `Summary::dynamics`: the generated code of
/// `vs_generated::robots` for the reference robots, else the generic algorithm) and the
/// log.
///
/// # Errors
/// Scenario errors (naming the file and field), unsupported DOFs.
pub fn run_scenario(
    scn: &Scenario,
    feature: Arc<dyn FeatureModel>,
    progress: &dyn Fn(usize, usize),
) -> Result<(Summary, SimLog), String> {
    let dof = scn.robot_dof().map_err(|e| e.to_string())?;
    macro_rules! go {
        ($($n:literal),*) => {
            match dof {
                $($n => scn
                    .run_with_models::<$n>(feature, &vs_generated::robots::models::<$n>(), progress)
                    .map_err(|e| e.to_string()),)*
                n => Err(format!(
                    "{}: robot.urdf: the chain to the camera frame has {n} joints; `vs sim` runs \
                     chains of 1 to {MAX_DOF} joints",
                    scn.path.display()
                )),
            }
        };
    }
    go!(1, 2, 3, 4, 5, 6, 7)
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub(crate) fn progress_bar(len: u64, template: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// `vs sim SCENARIO [--out DIR]`: runs the scenario with a progress bar, writes
/// `log.csv`, `summary.json` and the plots (`image_error`, `parameter_error`,
/// `lyapunov`, `joints`, each `.png` and `.svg`) into `out` (default
/// `out/<scenario name>` in the current directory) and prints a summary to stdout.
/// A run that does not converge is not an error (see `converged` in the summary).
/// Nothing is written when the scenario or its feature does not load.
///
/// # Errors
/// Scenario errors (naming the file and the field), I/O and plotting errors.
pub fn run_sim(scenario: &Path, out: Option<&Path>) -> Result<(), String> {
    let scn = Scenario::load(scenario).map_err(|e| e.to_string())?;
    let feature = feature_model(&scn)?;
    let dir: PathBuf = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new("out").join(&scn.name));
    let steps = (scn.file.timing.duration / scn.file.timing.dt)
        .round()
        .max(1.0) as u64;
    let pb = progress_bar(
        steps,
        "{msg} [{bar:40}] {percent:>3}% sim time, {elapsed} elapsed, eta {eta}",
    );
    pb.set_message(format!("simulating {}", scn.name));
    let (summary, log) = run_scenario(&scn, feature, &|s, _| pb.set_position(s as u64))?;
    pb.finish_and_clear();
    vs_sim::plot::write_run_outputs(&dir, &summary, &log)?;
    println!("{summary}");
    println!(
        "  wrote {} (log.csv, summary.json, image_error/parameter_error/lyapunov/joints .png/.svg)",
        dir.display()
    );
    Ok(())
}
