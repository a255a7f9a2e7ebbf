//! A simulation test of the user's own generated controller: the `midpoint` feature this
//! crate's build.rs generates, compiled in, run in closed loop on arm3 through the public
//! API (`vs_sim::scenario::Scenario`), converging. This is how a user's crate writes
//! "simulation tests of generated controllers".
use std::sync::Arc;

use user_feature_example::midpoint;
use vs_runtime::feature::FeatureModel;
use vs_sim::scenario::Scenario;

#[test]
fn midpoint_converges_on_arm3() {
    // the scenario names the feature file; the test runs the crate's compiled module of it
    let scn = Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/midpoint_arm3.toml"
    ))
    .unwrap();
    let feature: Arc<dyn FeatureModel> = Arc::new(vs_runtime::compiled!(midpoint));
    let (summary, log) = scn.run::<3>(feature, |_, _| {}).unwrap();
    assert!(summary.converged, "{summary}");
    assert!(summary.failure.is_none(), "{summary}");
    let last = log.len() - 1;
    let err = log.dy(last).iter().fold(0.0_f64, |a, d| a.max(d.abs()));
    assert!(err < 1e-3, "final |Δy| = {err} px");
}
