//! `vs sim SCENARIO [--out DIR] [--frames T,T,...] [--no-anim]`: run one scenario, write
//! its log, plots, summary and pictures of the camera view (`vs_sim::anim`).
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
use vs_sim::anim::{self, CameraFilm, FilmSettings};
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
/// log. Records no camera shots (`vs sweep`'s runs: no allocation in the loop).
///
/// # Errors
/// Scenario errors (naming the file and field), unsupported DOFs.
pub fn run_scenario(
    scn: &Scenario,
    feature: Arc<dyn FeatureModel>,
    progress: &dyn Fn(usize, usize),
) -> Result<(Summary, SimLog), String> {
    run_filmed(scn, feature, progress, false).map(|(s, l, _)| (s, l))
}

/// [`run_scenario`], and when `film` the camera's shots of the run for its pictures
/// (`Simulation::record_shots` at `vs_sim::anim::shot_interval`).
///
/// # Errors
/// As [`run_scenario`].
pub fn run_filmed(
    scn: &Scenario,
    feature: Arc<dyn FeatureModel>,
    progress: &dyn Fn(usize, usize),
    film: bool,
) -> Result<(Summary, SimLog, Option<CameraFilm>), String> {
    fn run<const N: usize>(
        scn: &Scenario,
        feature: Arc<dyn FeatureModel>,
        progress: &dyn Fn(usize, usize),
        film: bool,
    ) -> Result<(Summary, SimLog, Option<CameraFilm>), String> {
        let mut sim = scn
            .build_with_models::<N>(feature, &vs_generated::robots::models::<N>())
            .map_err(|e| e.to_string())?;
        if film {
            let t = &scn.file.timing;
            sim.record_shots(anim::shot_interval(t.duration, 1.0 / scn.file.camera.rate));
        }
        let summary = sim.run(&scn.name, progress);
        let film = film.then(|| CameraFilm::of_run(scn, &sim)).transpose()?;
        Ok((summary, sim.into_log(), film))
    }
    let dof = scn.robot_dof().map_err(|e| e.to_string())?;
    macro_rules! go {
        ($($n:literal),*) => {
            match dof {
                $($n => run::<$n>(scn, feature, progress, film),)*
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

/// The times of `vs sim --frames T,T,...` (s), each a number within the run of `scn`;
/// the defaults of `vs_sim::anim::default_times` without the flag.
///
/// # Errors
/// A value that is not a number, negative or after the run's end, naming `--frames`.
pub fn frame_times(scn: &Scenario, frames: Option<&str>) -> Result<Vec<f64>, String> {
    let duration = scn.file.timing.duration;
    let Some(text) = frames else {
        return Ok(anim::default_times(duration));
    };
    text.split(',')
        .map(|v| {
            let t: f64 = v.trim().parse().map_err(|_| {
                format!("--frames {text}: `{v}` is not a time in seconds (e.g. --frames 0,0.5,2)")
            })?;
            if t >= 0.0 && t <= duration {
                Ok(t)
            } else {
                Err(format!(
                    "--frames {text}: {v} is not a time within the run, 0 to {duration} s \
                     (timing.duration of {})",
                    scn.path.display()
                ))
            }
        })
        .collect()
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub(crate) fn progress_bar(len: u64, template: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// What `vs sim` writes of the camera view: `Some(frames)` for the animation and the
/// frames at the times of `frames` (`--frames`, [`frame_times`]), `None` for nothing
/// (`--no-anim`).
pub type Pictures<'a> = Option<Option<&'a str>>;

/// `vs sim SCENARIO [--out DIR] [--frames T,T,...] [--no-anim]`: runs the scenario with a
/// progress bar, writes `log.csv`, `summary.json`, the plots (`image_error`,
/// `parameter_error`, `lyapunov`, `joints`, each `.png` and `.svg`; for the image pipeline
/// also `pipelines`, the image error beside the same scenario's analytic run) and, unless
/// `pictures` is `None`, the camera's pictures (`camera.png`, an animation, and
/// `camera_t<T>.png`: `vs_sim::anim`) into `out` (default `out/<scenario name>` in the
/// current directory) and prints a summary to stdout. A run that does not converge is
/// not an error (see `converged` in the summary). Nothing is written when the scenario,
/// its feature or `--frames` is wrong.
///
/// # Errors
/// Scenario errors (naming the file and the field), a bad `--frames`, I/O and plotting
/// errors.
pub fn run_sim(scenario: &Path, out: Option<&Path>, pictures: Pictures) -> Result<(), String> {
    let scn = Scenario::load(scenario).map_err(|e| e.to_string())?;
    let feature = feature_model(&scn)?;
    let times = pictures.map(|f| frame_times(&scn, f)).transpose()?;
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
    let (summary, log, film) = run_filmed(
        &scn,
        feature.clone(),
        &|s, _| pb.set_position(s as u64),
        times.is_some(),
    )?;
    // on images, the same scenario on the model's y too (a few % of the image run), to
    // show what measuring in images changes
    let analytic = if scn.file.vision.pipeline == vs_sim::scenario::Pipeline::Image {
        let mut a = scn.clone();
        a.file.vision.pipeline = vs_sim::scenario::Pipeline::Analytic;
        Some(run_scenario(&a, feature, &|_, _| {})?)
    } else {
        None
    };
    pb.finish_and_clear();
    vs_sim::plot::write_run_outputs(&dir, &summary, &log)?;
    let mut wrote =
        "log.csv, summary.json, image_error/parameter_error/lyapunov/joints .png/.svg".to_string();
    if let Some((a_summary, a_log)) = &analytic {
        vs_sim::plot::write_pipeline_comparison(
            &dir,
            &scn.name,
            (&log, summary.settling_band),
            (a_log, a_summary.settling_band),
        )
        .map_err(|e| e.to_string())?;
        wrote += ", pipelines.png/.svg (the image error on images and on the model's y)";
    }
    if let (Some(film), Some(times)) = (film, times) {
        let w = film.write(&dir, &log, &times, &FilmSettings::default())?;
        let name = |p: &PathBuf| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        };
        wrote += &format!(
            ", {} ({} frames, {} kB), {}",
            name(&w.files[0]),
            w.frames,
            w.bytes.div_ceil(1000),
            w.files[1..].iter().map(name).collect::<Vec<_>>().join(", ")
        );
    }
    println!("{summary}");
    if let Some((a, _)) = &analytic {
        let t = |s: &Summary| {
            s.time_to_band
                .filter(|_| s.converged)
                .map_or("not settled".to_string(), |t| {
                    format!("settled in {t:.2} s")
                })
        };
        println!(
            "  the same on the model's y (analytic pipeline): {}, final max |Δy| {:.3e} \
             (on images: {}, {:.3e})",
            t(a),
            a.final_abs_error,
            t(&summary),
            summary.final_abs_error
        );
    }
    println!("  wrote {} ({wrote})", dir.display());
    Ok(())
}
