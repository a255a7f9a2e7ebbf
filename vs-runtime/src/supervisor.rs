//! Measurement supervision: what the controller does when its measurement is late,
//! missing, out of order or inconsistent, as on a real robot.
//!
//! The adaptive law ([`crate::controller`]) assumes a fresh, correct y at every tick. A
//! [`Supervisor`] sits between the camera pipeline and the law and decides, at every
//! tick, whether the law may act on the latest frame. Its rules:
//!
//! | what happens | what the supervisor does | condition reported |
//! |---|---|---|
//! | a frame arrives with an exposure older than the one in use (latency jitter) | discards it: never replaces a newer frame | [`Condition::FrameOutOfOrder`] |
//! | a frame's y is farther than `gate_i` from the prediction of the last two accepted frames, or not finite | rejects it (not used, not stored in the image history); the exposure counts as missing | [`Condition::MeasurementRejected`] |
//! | the pipeline reports no measurement for an exposure (a primitive lost, the feature out of view) | the exposure counts as missing | the pipeline's, e.g. [`Condition::MeasurementLost`] |
//! | no frame newer than `max_age` at a tick (dropped frames, a latency spike) | holds | [`Condition::MeasurementStale`] |
//! | no frame has arrived yet | holds | [`Condition::NoMeasurementYet`] |
//!
//! A frame is used at a tick only when it is the newest accepted exposure, no missing
//! exposure is newer than it, and it is at most `max_age` old: a stale frame is never
//! used as if it were fresh. An accepted frame is offered to the image history once, on
//! arrival.
//!
//! **Holding.** While the measurement is missing the adaptation is frozen (θ̂ does not
//! change, no image is stored) and the torque is
//!
//! ```text
//! τ = g(q) − K1 q̇ + β τ_img,    β ← max(0, β − Δt / ramp)
//! ```
//!
//! with `τ_img = −J_cᵀ(Â_cᵀBΔy + ½ΣΔy_i(BΔy)_i ∂ẑ_i/∂ξ)` the image term of the last tick
//! that acted on a valid frame: gravity compensation and damping, into which the image
//! term fades linearly over `ramp` seconds instead of vanishing in one tick (so τ does not
//! jump; `ramp = 0` switches at once). When a valid frame is back the law acts on it at
//! once (θ̂ adapts again) and its image term fades in the same way,
//! `τ = g − K1 q̇ + β τ_img(fresh)`, `β ← min(1, β + Δt / ramp)`. At the first tick β
//! starts at 1 if a valid frame is there (the law as the paper states it), else at 0.
//!
//! Damping alone does not bring the feature back into view: if it never returns, the
//! robot comes to rest held and the supervisor keeps reporting the condition.
//!
//! **The gate.** The prediction is linear in time from the last two accepted frames
//! (their y and exposure times), or the last one alone when the one before is more than
//! `max_age` older; `gate_i` is in the units of row i (e.g. pixels). The gate is skipped
//! (the frame accepted) when the last accepted frame is older than `max_age`: after a
//! hold the feature may have moved by more than any gate, and the tracker's own
//! correspondence check is then what protects the law.
//!
//! Everything is allocated in [`Supervisor::new`]; nothing allocates afterwards.

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

use nalgebra::SVector;

use crate::camera::Frame;
use crate::controller::{Condition, Controller};
use crate::feature::FeatureInfo;

/// The supervisor's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SupervisorConfig {
    /// Oldest frame the law may act on (s, from its exposure to the tick).
    pub max_age: f64,
    /// Time over which the image term fades out when the measurement is missing, and in
    /// when it is back (s); 0 switches at once.
    pub ramp: f64,
    /// Consistency gate of each row (feature units); empty: no gate.
    pub gate: Vec<f64>,
}

impl SupervisorConfig {
    /// The settings a camera with frame period `camera_period` (s) and processing latency
    /// `latency` (s, its largest value with jitter) wants: `max_age = latency + 2 camera
    /// periods` (one dropped frame is tolerated, two in a row hold), `ramp = 0.1 s`, no gate.
    pub fn for_camera(camera_period: f64, latency: f64) -> Self {
        SupervisorConfig {
            max_age: latency + 2.0 * camera_period + 1e-9,
            ramp: 0.1,
            gate: Vec::new(),
        }
    }
}

/// The verdict on an arriving frame ([`Supervisor::receive`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Accepted: the law may act on it; `stored` says whether the image history kept it.
    Accepted {
        /// The image history stored it.
        stored: bool,
    },
    /// Not used, with why ([`Condition::FrameOutOfOrder`] or
    /// [`Condition::MeasurementRejected`]).
    Refused(Condition),
}

/// What a supervised tick did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Supervised<const N: usize> {
    /// Torque to hold until the next tick (N·m / N).
    pub tau: SVector<f64, N>,
    /// Why the robot is held (no valid measurement), or `None` when the law acted.
    pub held: Option<Condition>,
    /// The weight β of the image term in τ (0–1).
    pub beta: f64,
    /// Age of the frame the law acted on (s), when it acted.
    pub frame_age: Option<f64>,
    /// The law's non-fatal warning (ẑ ≤ 0), when it acted.
    pub warning: Option<Condition>,
}

/// How often each rule acted ([`Supervisor::stats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SupervisorStats {
    /// Frames accepted.
    pub accepted: usize,
    /// Frames discarded as older than the one in use.
    pub out_of_order: usize,
    /// Frames rejected by the gate (or not finite).
    pub rejected: usize,
    /// Exposures reported missing by the pipeline.
    pub missing: usize,
    /// Ticks held.
    pub held_ticks: usize,
    /// Transitions from acting to holding.
    pub holds: usize,
}

/// Decides at every tick whether the adaptive law may act (see the [module docs](self)).
#[derive(Clone, Debug)]
pub struct Supervisor<const N: usize> {
    config: SupervisorConfig,
    /// The newest accepted frame, and the accepted frame before it.
    frame: Frame,
    prev_y: Box<[f64]>,
    prev_t: f64,
    have_frame: bool,
    have_prev: bool,
    /// Exposure time and condition of the newest missing exposure.
    missing: Option<(f64, Condition)>,
    beta: Option<f64>,
    image_tau: SVector<f64, N>,
    last_tick: f64,
    held: Option<Condition>,
    stats: SupervisorStats,
}

impl<const N: usize> Supervisor<N> {
    /// A supervisor for frames of feature `info`. Allocates its frame buffers once.
    ///
    /// # Panics
    /// If `max_age` or `ramp` is negative or NaN, or `gate` is neither empty nor one
    /// positive value per row.
    pub fn new(info: &FeatureInfo, config: SupervisorConfig) -> Self {
        assert!(config.max_age >= 0.0, "max_age must be ≥ 0");
        assert!(
            config.ramp >= 0.0 && config.ramp.is_finite(),
            "ramp must be ≥ 0"
        );
        assert!(
            config.gate.is_empty() || config.gate.len() == info.m,
            "the gate must have m = {} values",
            info.m
        );
        assert!(config.gate.iter().all(|g| *g > 0.0), "gates must be > 0");
        Supervisor {
            config,
            frame: Frame::new(info),
            prev_y: vec![0.0; info.m].into(),
            prev_t: 0.0,
            have_frame: false,
            have_prev: false,
            missing: None,
            beta: None,
            image_tau: SVector::zeros(),
            last_tick: 0.0,
            held: None,
            stats: SupervisorStats::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// How often each rule acted so far.
    pub fn stats(&self) -> SupervisorStats {
        self.stats
    }

    /// The newest accepted frame, if any.
    pub fn frame(&self) -> Option<&Frame> {
        self.have_frame.then_some(&self.frame)
    }

    /// Why the robot is held now (`None`: the law acted at the last tick).
    pub fn held(&self) -> Option<Condition> {
        self.held
    }

    /// A frame arrives (after the pipeline's latency; `frame.t` is its exposure time):
    /// accepted (the newest valid measurement, offered to `controller`'s image history)
    /// or refused. Allocation-free.
    pub fn receive(&mut self, controller: &mut Controller<N>, frame: &Frame) -> Verdict {
        if self.have_frame && !(frame.t > self.frame.t) {
            self.stats.out_of_order += 1;
            return Verdict::Refused(Condition::FrameOutOfOrder {
                behind: self.frame.t - frame.t,
            });
        }
        if let Some(c) = self.inconsistency(frame) {
            self.stats.rejected += 1;
            self.report_missing(frame.t, c);
            return Verdict::Refused(c);
        }
        if self.have_frame {
            self.prev_y.copy_from_slice(&self.frame.y);
            self.prev_t = self.frame.t;
            self.have_prev = true;
        }
        self.frame.t = frame.t;
        self.frame.y.copy_from_slice(&frame.y);
        self.frame.s.copy_from_slice(&frame.s);
        self.frame.r = frame.r;
        self.frame.c = frame.c;
        self.have_frame = true;
        if self.missing.is_some_and(|(t, _)| t <= frame.t) {
            self.missing = None;
        }
        self.stats.accepted += 1;
        Verdict::Accepted {
            stored: controller.offer_frame(frame),
        }
    }

    /// The gate's verdict on `frame` (see the module docs), `None` when consistent.
    fn inconsistency(&self, frame: &Frame) -> Option<Condition> {
        if let Some(row) = frame
            .y
            .iter()
            .chain(frame.s.iter())
            .position(|v| !v.is_finite())
        {
            return Some(Condition::MeasurementRejected {
                row: row.min(frame.y.len().saturating_sub(1)),
                residual: f64::NAN,
            });
        }
        if self.config.gate.is_empty()
            || !self.have_frame
            || frame.t - self.frame.t > self.config.max_age
        {
            return None;
        }
        let (t1, y1) = (self.frame.t, &self.frame.y);
        let slope = self.have_prev && t1 - self.prev_t <= self.config.max_age && t1 > self.prev_t;
        for i in 0..y1.len() {
            let pred = if slope {
                y1[i] + (y1[i] - self.prev_y[i]) * (frame.t - t1) / (t1 - self.prev_t)
            } else {
                y1[i]
            };
            let residual = (frame.y[i] - pred).abs();
            if residual > self.config.gate[i] {
                return Some(Condition::MeasurementRejected { row: i, residual });
            }
        }
        None
    }

    /// The pipeline gives no measurement for the exposure at `t` (s), because of
    /// `condition`: the frames before it are not used any more (the robot is held until
    /// a valid frame exposed after `t` arrives).
    pub fn report_missing(&mut self, t: f64, condition: Condition) {
        self.stats.missing += 1;
        if !self.have_frame || t > self.frame.t {
            self.missing = Some((t, condition));
        }
    }

    /// Why the law may not act at time `now` (s), or `None`.
    fn hold_reason(&self, now: f64) -> Option<Condition> {
        if let Some((_, c)) = self.missing {
            return Some(c);
        }
        if !self.have_frame {
            return Some(Condition::NoMeasurementYet);
        }
        let age = now - self.frame.t;
        (age > self.config.max_age).then_some(Condition::MeasurementStale { age })
    }

    /// One tick at time `now` (s): the adaptive law on the newest valid frame
    /// ([`Controller::tick`], θ̂ adapts), or the hold (see the [module docs](self)).
    /// Allocation-free.
    ///
    /// # Errors
    /// The law's [`Condition::NonFiniteInput`] and [`Condition::NonFiniteOutput`]
    /// (θ̂ unchanged), and the former for a non-finite `q`, `q̇` while holding.
    pub fn tick(
        &mut self,
        controller: &mut Controller<N>,
        now: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> Result<Supervised<N>, Condition> {
        let dt = (now - self.last_tick).max(0.0);
        self.last_tick = now;
        let step = if self.config.ramp > 0.0 {
            dt / self.config.ramp
        } else {
            1.0
        };
        let reason = self.hold_reason(now);
        let Some(why) = reason else {
            let cmd = controller.tick(q, qd, &self.frame)?;
            self.image_tau = controller.last_image_torque();
            let beta = self.beta.map_or(1.0, |b| (b + step).min(1.0));
            self.beta = Some(beta);
            self.held = None;
            return Ok(Supervised {
                tau: cmd.tau - self.image_tau * (1.0 - beta),
                held: None,
                beta,
                frame_age: Some(now - self.frame.t),
                warning: cmd.warning,
            });
        };
        if !q.iter().chain(qd.iter()).all(|v| v.is_finite()) {
            return Err(Condition::NonFiniteInput);
        }
        let beta = self.beta.map_or(0.0, |b| (b - step).max(0.0));
        self.beta = Some(beta);
        if self.held.is_none() {
            self.stats.holds += 1;
        }
        self.held = Some(why);
        self.stats.held_ticks += 1;
        Ok(Supervised {
            tau: controller.hold_torque(q, qd) + self.image_tau * beta,
            held: Some(why),
            beta,
            frame_age: None,
            warning: None,
        })
    }
}
