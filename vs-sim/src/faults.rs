//! Seeded camera faults (a scenario's `[faults]` table) and the supervisor settings that
//! answer them.
//!
//! ```toml
//! [faults]
//! seed = 7                  # default: camera.seed + 1
//! drop_probability = 0.1    # each frame starts a burst of dropped frames with this probability
//! drop_burst = 3            # frames per burst (default 1)
//! latency_jitter = 0.01     # extra latency of each frame, uniform in [0, jitter) s
//! occlusions = [{ param = "x1", from = 1.0, to = 1.3 }]   # a primitive hidden (s)
//! outlier_probability = 0.05   # per frame: a spurious detection
//! outlier_size = 30.0       # analytic pipeline: the outlier's error on one row (feature units)
//! # the supervisor (vs_runtime::supervisor), with or without injected faults:
//! max_age = 0.03            # oldest frame the law acts on (default latency + jitter + 2 frames)
//! ramp = 0.1                # fade of the image term in and out of a hold (s)
//! gate = 10.0               # consistency gate of y, one value or one per row (default none)
//! ```
//!
//! What each fault is, in each pipeline:
//!
//! - **dropped frame**: the exposure never reaches the controller (not rendered, not
//!   measured, not delivered); the image tracker does not see it either.
//! - **latency jitter**: the frame arrives `latency + U[0, jitter)` after its exposure, so
//!   frames can arrive out of order (the supervisor discards the older one).
//! - **occlusion**: the parameter's primitive is hidden over `[from, to)`: the analytic
//!   pipeline reports it lost, the image pipeline does not render it (the tracker loses
//!   it, and finds it again where it was last seen when it is back).
//! - **outlier**: the analytic pipeline adds ±`outlier_size` to one random row of y (a
//!   gross measurement error, caught by the gate if one is set); the image pipeline
//!   renders a spurious primitive of the same kind next to one of the feature's, within
//!   the tracker's gate (the tracker must report the track ambiguous, not take it).
//!
//! A feature leaving the view is not injected: it happens when the motion takes it there,
//! and the supervisor holds the robot as for any missing measurement.

use serde::Deserialize;
use vs_runtime::camera::NoiseRng;

use crate::scenario::Scalars;

/// `[faults]` (see the [module docs](self)).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Seed of the fault generator (default: the camera's seed + 1).
    pub seed: Option<u64>,
    /// Probability that a frame starts a burst of dropped frames (0–1).
    #[serde(default)]
    pub drop_probability: f64,
    /// Frames per burst (≥ 1, default 1).
    pub drop_burst: Option<usize>,
    /// Extra latency of each frame, uniform in `[0, latency_jitter)` (s).
    #[serde(default)]
    pub latency_jitter: f64,
    /// Primitives hidden over intervals.
    #[serde(default)]
    pub occlusions: Vec<OcclusionSpec>,
    /// Probability per frame of a spurious detection (0–1).
    #[serde(default)]
    pub outlier_probability: f64,
    /// The analytic pipeline's outlier error on one row (feature units, default 30).
    pub outlier_size: Option<f64>,
    /// The supervisor's oldest usable frame (s); default latency + jitter + 2 camera
    /// periods.
    pub max_age: Option<f64>,
    /// The supervisor's fade time of the image term (s, default 0.1).
    pub ramp: Option<f64>,
    /// The supervisor's consistency gate of y (feature units): one value for every row or
    /// one per row; default none.
    pub gate: Option<Scalars>,
}

/// One occlusion: parameter `param` (by name) hidden over `[from, to)` seconds.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OcclusionSpec {
    /// The parameter's name in the feature (e.g. `"x1"`).
    pub param: String,
    /// Start (s).
    pub from: f64,
    /// End (s).
    pub to: f64,
}

/// An occlusion with its parameter resolved to an index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occlusion {
    /// Index of the parameter in the feature's parameters.
    pub param: usize,
    /// Start (s).
    pub from: f64,
    /// End (s).
    pub to: f64,
}

/// The faults of a run, checked and resolved ([`crate::scenario::Scenario`] builds it).
#[derive(Clone, Debug, PartialEq)]
pub struct Faults {
    /// Seed.
    pub seed: u64,
    /// See [`FaultSpec::drop_probability`].
    pub drop_probability: f64,
    /// See [`FaultSpec::drop_burst`].
    pub drop_burst: usize,
    /// See [`FaultSpec::latency_jitter`] (s).
    pub latency_jitter: f64,
    /// Occlusions.
    pub occlusions: Vec<Occlusion>,
    /// See [`FaultSpec::outlier_probability`].
    pub outlier_probability: f64,
    /// See [`FaultSpec::outlier_size`] (feature units).
    pub outlier_size: f64,
}

impl Faults {
    /// No fault.
    pub fn none() -> Self {
        Faults {
            seed: 0,
            drop_probability: 0.0,
            drop_burst: 1,
            latency_jitter: 0.0,
            occlusions: Vec::new(),
            outlier_probability: 0.0,
            outlier_size: 30.0,
        }
    }
}

/// What happens to one camera exposure ([`Injector::exposure`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExposureFaults {
    /// The frame is dropped.
    pub dropped: bool,
    /// Extra latency (s).
    pub jitter: f64,
    /// An outlier: `(parameter or row index draw in [0, 1), sign)`.
    pub outlier: Option<(f64, f64)>,
}

/// Draws the faults of each exposure, seeded and deterministic; allocation-free.
#[derive(Clone, Debug)]
pub struct Injector {
    /// The faults.
    pub faults: Faults,
    rng: NoiseRng,
    burst_left: usize,
    /// Counts: frames dropped, outliers injected.
    pub dropped: usize,
    /// Outliers injected.
    pub outliers: usize,
}

impl Injector {
    /// An injector of `faults`.
    pub fn new(faults: Faults) -> Self {
        Injector {
            rng: NoiseRng::new(faults.seed),
            faults,
            burst_left: 0,
            dropped: 0,
            outliers: 0,
        }
    }

    /// The faults of the next exposure. Every draw is made for every exposure, so one
    /// fault's setting does not change another's sequence.
    pub fn exposure(&mut self) -> ExposureFaults {
        let f = &self.faults;
        let (u_drop, u_jit, u_out, u_which, u_sign) = (
            self.rng.uniform(),
            self.rng.uniform(),
            self.rng.uniform(),
            self.rng.uniform(),
            self.rng.uniform(),
        );
        if self.burst_left == 0 && u_drop < f.drop_probability {
            self.burst_left = f.drop_burst;
        }
        let dropped = self.burst_left > 0;
        if dropped {
            self.burst_left -= 1;
            self.dropped += 1;
        }
        let outlier = (!dropped && u_out < f.outlier_probability)
            .then_some((u_which, if u_sign < 0.5 { -1.0 } else { 1.0 }));
        if outlier.is_some() {
            self.outliers += 1;
        }
        ExposureFaults {
            dropped,
            jitter: f.latency_jitter * u_jit,
            outlier,
        }
    }

    /// The parameter hidden at time `t` (s), if any (the first listed).
    pub fn occluded(&self, t: f64) -> Option<usize> {
        self.faults
            .occlusions
            .iter()
            .find(|o| t >= o.from && t < o.to)
            .map(|o| o.param)
    }

    /// Whether parameter `param` is hidden at time `t` (s).
    pub fn is_occluded(&self, param: usize, t: f64) -> bool {
        self.faults
            .occlusions
            .iter()
            .any(|o| o.param == param && t >= o.from && t < o.to)
    }
}
