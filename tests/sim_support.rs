//! Helpers shared by the closed-loop simulation tests (`tests/sim_*.rs`); its macros
//! are in scope in every later module of `all.rs` (`#[macro_use]`).
#![allow(dead_code)]

use std::path::PathBuf;

use std::sync::Arc;

use vs_runtime::feature::FeatureModel;
use vs_sim::log::{SimLog, Summary};
use vs_sim::scenario::{FeatureSource, Scenario};
use vs_sim::sim::Simulation;

/// Path of a scenario shipped in `scenarios/`.
pub fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"))
}

/// Loads `scenarios/<name>.toml`.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(scenario_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the camera and the controller at every integration step `dt` (s), logging every
/// `log_every` steps, for `duration` seconds.
pub fn every_step(scn: &mut Scenario, dt: f64, duration: f64, log_every: usize) {
    let t = &mut scn.file.timing;
    t.dt = dt;
    t.controller_period = dt;
    t.duration = duration;
    t.log_period = Some(dt * log_every as f64);
    scn.file.camera.rate = 1.0 / dt;
}

/// The compiled built-in feature a scenario names (`[feature] name`).
pub fn model(scn: &Scenario) -> Arc<dyn FeatureModel> {
    match scn.feature_source().unwrap_or_else(|e| panic!("{e}")) {
        FeatureSource::Builtin(n) => {
            vs_generated::model(&n).unwrap_or_else(|| panic!("no built-in `{n}`"))
        }
        FeatureSource::File(p) => panic!("{}: a feature file, not a built-in", p.display()),
    }
}

/// Builds a scenario's simulation of its built-in feature on an `N`-joint robot (generic
/// dynamics).
pub fn build<const N: usize>(scn: &Scenario) -> Simulation<N> {
    scn.build::<N>(model(scn)).unwrap_or_else(|e| panic!("{e}"))
}

/// Builds and runs a scenario of its built-in feature on an `N`-joint robot.
pub fn run<const N: usize>(scn: &Scenario) -> (Summary, SimLog) {
    scn.run::<N>(model(scn), |_, _| {})
        .unwrap_or_else(|e| panic!("{e}"))
}

/// `run::<N>` of a scenario of the built-in feature `$m` (checked against the scenario).
macro_rules! run_builtin {
    ($m:ident, $n:literal, $scn:expr) => {{
        let scn: &vs_sim::scenario::Scenario = $scn;
        assert_eq!(
            scn.file.feature.name.as_deref(),
            Some(stringify!($m)),
            "the scenario's feature"
        );
        $crate::sim_support::run::<$n>(scn)
    }};
}

/// Largest rise of V between consecutive log rows, relative to V(0), and the largest
/// value of the parameter term `½ ΔθᵀΓΔθ` relative to V(0).
pub fn lyapunov_stats(log: &SimLog) -> (f64, f64) {
    let v0 = log.v(0)[0];
    let mut rise = 0.0_f64;
    let mut vpar = 0.0_f64;
    for i in 0..log.len() {
        if i > 0 {
            rise = rise.max(log.v(i)[0] - log.v(i - 1)[0]);
        }
        vpar = vpar.max(log.v(i)[3]);
    }
    (rise / v0, vpar / v0)
}

/// `scenarios/<name>.toml` with `extra` TOML appended (new tables), as a user would edit
/// it.
///
/// # Errors
/// The scenario's error, as text.
pub fn scenario_with(name: &str, extra: &str) -> Result<Scenario, String> {
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).unwrap() + extra;
    Scenario::from_str(&text, path).map_err(|e| e.to_string())
}
