//! `vs sim SCENARIO [--out DIR]`: run one scenario, write its log, plots and summary.
//!
//! The runtime's scenario runner is generic over the feature type and the robot DOF;
//! this module dispatches a scenario's feature name (one of the built-ins of
//! `vs_generated`) and its robot's DOF (3 or 6) to the concrete instantiation.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use vs_runtime::feature::Feature;
use vs_sim::log::{SimLog, Summary};
use vs_sim::scenario::Scenario;

/// The robot DOFs `vs sim` is instantiated for.
pub const SUPPORTED_DOFS: [usize; 2] = [3, 6];

fn run_generic<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize>(
    scn: &Scenario,
    progress: &dyn Fn(usize, usize),
) -> Result<(Summary, SimLog), String>
where
    F: Feature<M, P, L, S>,
{
    // The robot-specific generated dynamics of the reference robots, when the scenario
    // uses one of them (checked against the generic algorithm when attached).
    let models = vs_generated::robots::models::<N>();
    scn.run_with_models::<F, N, M, P, L, S>(&models, progress)
        .map_err(|e| e.to_string())
}

/// Runs a loaded scenario: dispatches on the feature name and the robot DOF, calls
/// `progress(step, steps)` during the run. Returns the summary (with which rigid-body
/// dynamics ran, `Summary::dynamics`: the generated code of `vs_generated::robots`
/// for the reference robots, else the generic algorithm) and the log.
///
/// # Errors
/// Scenario errors (naming the file and field), unknown features, unsupported DOFs.
pub fn run_scenario(
    scn: &Scenario,
    progress: &dyn Fn(usize, usize),
) -> Result<(Summary, SimLog), String> {
    let dof = scn.robot_dof().map_err(|e| e.to_string())?;
    macro_rules! go {
        ($m:ident) => {{
            use vs_generated::$m as f;
            match dof {
                3 => run_generic::<f::Feature, 3, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(scn, progress),
                6 => run_generic::<f::Feature, 6, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>(scn, progress),
                n => Err(format!(
                    "{}: robot.urdf: the chain to the camera frame has {n} joints; `vs sim` is built for \
                     {SUPPORTED_DOFS:?} (add the DOF to the dispatch in vs-cli/src/sim.rs)",
                    scn.path.display()
                )),
            }
        }};
    }
    macro_rules! dispatch {
        ($($name:ident),*) => {
            match scn.feature_name() {
                $(stringify!($name) => go!($name),)*
                other => Err(format!(
                    "{}: feature.name: unknown feature `{other}`; the built-in features are {}",
                    scn.path.display(),
                    crate::features::builtin_names().join(", ")
                )),
            }
        };
    }
    vs_generated::for_each_feature!(dispatch)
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
///
/// # Errors
/// Scenario errors (naming the file and the field), I/O and plotting errors.
pub fn run_sim(scenario: &Path, out: Option<&Path>) -> Result<(), String> {
    let scn = Scenario::load(scenario).map_err(|e| e.to_string())?;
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
    let (summary, log) = run_scenario(&scn, &|s, _| pb.set_position(s as u64))?;
    pb.finish_and_clear();
    vs_sim::plot::write_run_outputs(&dir, &summary, &log)?;
    println!("{summary}");
    println!(
        "  wrote {} (log.csv, summary.json, image_error/parameter_error/lyapunov/joints .png/.svg)",
        dir.display()
    );
    Ok(())
}
