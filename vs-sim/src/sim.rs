//! Closed-loop simulator: rigid-body robot, camera, adaptive controller.
//!
//! # Integration
//!
//! The plant `H(q) q̈ + C(q, q̇) q̇ + g(q) = τ` is integrated with the classical
//! fourth-order Runge–Kutta method on the state `(q, q̇)`, fixed step `dt`, with `q̈`
//! from [`Robot::forward_dynamics`] and τ held constant over each step (zero-order hold).
//! The robot's generated robot-specific code runs when one is attached
//! ([`Robot::attach_generated`]; scenarios attach it for the reference robots, see
//! [`Simulation::dynamics`]); that is what makes a step cheap: four forward-dynamics
//! calls per step are most of its cost.
//!
//! # Schedule
//!
//! Time is counted in integration steps `t_n = n dt`; every period is an integer
//! multiple of `dt` ([`SimConfig::from_periods`] checks it), so the schedule is exact and
//! deterministic. At the start of step n, in this order:
//!
//! 1. every `camera_every` steps the camera captures a [`Frame`] at the current pose
//!    (field-of-view check, noise) and offers it to the controller's image history;
//! 2. every `controller_every` steps the controller ticks with the current `q`, `q̇` and
//!    the latest frame: the new τ is held until its next tick, θ̂ advances over one
//!    controller period (see [`vs_runtime::controller`] for the discretization);
//! 3. every `log_every` steps (and at the last step) a log row is written: state, the τ
//!    held over this step, the true (noise-free) y and Δy, θ̂(t_n) (before this tick's
//!    update) and the Lyapunov function V of eq. 24 with the true θ and depths;
//! 4. one RK4 step.
//!
//! A feature leaving the view, or a non-finite controller input or output, stops the run
//! with the [`Condition`] recorded; ticks with ẑ ≤ 0 are counted.
//!
//! The camera pose of a step is computed once, as rotation rows and translation
//! ([`Robot::camera_rt`], no quaternion in between), for the capture and that step's
//! log row. Nothing allocates inside the loop (the log's capacity is reserved up front).

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use nalgebra::SVector;

use std::sync::Arc;

use crate::faults::{Faults, Injector};
use crate::log::{
    Dynamics, Event, EventKind, Failure, RunFacts, SimLog, Summary, SupervisionSummary, MAX_EVENTS,
};
use vs_runtime::camera::{Camera, CaptureBuffers, Frame};
use vs_runtime::controller::{Condition, Controller};
use vs_runtime::feature::FeatureModel;
use vs_runtime::robot::{Robot, RowsPose};
use vs_runtime::supervisor::{Supervisor, SupervisorConfig, Verdict};

/// Step counts of the schedule (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Integration step (s).
    pub dt: f64,
    /// Controller tick every this many steps.
    pub controller_every: usize,
    /// Camera frame every this many steps.
    pub camera_every: usize,
    /// Log row every this many steps.
    pub log_every: usize,
    /// Number of integration steps (duration / dt).
    pub steps: usize,
}

impl SimConfig {
    /// The schedule from periods in seconds. Each period must be a positive integer
    /// multiple of `dt` (within 1e-9 relative); the duration is rounded to whole steps.
    ///
    /// # Errors
    /// `(field, message)` naming the offending quantity.
    pub fn from_periods(
        dt: f64,
        controller_period: f64,
        camera_period: f64,
        log_period: f64,
        duration: f64,
    ) -> Result<Self, (&'static str, String)> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err((
                "dt",
                format!("must be a positive number of seconds, got {dt}"),
            ));
        }
        let mult = |name: &'static str, p: f64| -> Result<usize, (&'static str, String)> {
            let k = (p / dt).round();
            if !(p > 0.0 && p.is_finite()) || k < 1.0 || ((k * dt - p).abs() > 1e-9 * p) {
                return Err((
                    name,
                    format!("must be a positive integer multiple of dt = {dt} s, got {p} s"),
                ));
            }
            Ok(k as usize)
        };
        let controller_every = mult("controller_period", controller_period)?;
        let camera_every = mult("camera rate", camera_period)?;
        let log_every = mult("log_period", log_period)?;
        if !(duration > 0.0 && duration.is_finite()) {
            return Err((
                "duration",
                format!("must be a positive number of seconds, got {duration}"),
            ));
        }
        let steps = (duration / dt).round().max(1.0);
        // the step counter is exact up to 2^53 (and a usize must hold it)
        const MAX_STEPS: f64 = 9_007_199_254_740_992.0;
        if steps > MAX_STEPS || steps > usize::MAX as f64 {
            return Err((
                "duration",
                format!(
                    "{duration} s at dt = {dt} s is {steps:e} integration steps, more than the \
                     2^53 a run can count exactly; shorten the run or increase dt"
                ),
            ));
        }
        let steps = steps as usize;
        Ok(Self {
            dt,
            controller_every,
            camera_every,
            log_every,
            steps,
        })
    }

    /// The camera's frame period (s).
    pub fn camera_period(&self) -> f64 {
        self.camera_every as f64 * self.dt
    }

    /// Number of log rows a full run writes.
    pub fn log_rows(&self) -> usize {
        self.steps / self.log_every + 2
    }
}

/// A closed-loop simulation of a feature on a robot with `N` joints.
pub struct Simulation<const N: usize> {
    plant: Robot<N>,
    camera: Camera,
    feature: Arc<dyn FeatureModel>,
    lambda: Box<[f64]>,
    theta_true: Box<[f64]>,
    /// `s` of the scaled truth θ* = s θ (1 unless the feature is homogeneous).
    truth_scale: f64,
    controller: Controller<N>,
    config: SimConfig,
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    tau: SVector<f64, N>,
    step: usize,
    /// Decides at every tick whether the law may act on the newest frame.
    supervisor: Supervisor<N>,
    /// The supervisor's settings when given ([`Simulation::set_faults`]), else defaults.
    supervisor_config: Option<SupervisorConfig>,
    /// Seeded camera faults.
    injector: Injector,
    /// The last tick's β and frame age (log columns).
    supervision: [f64; 2],
    /// Measurement events, reserved up front ([`MAX_EVENTS`]).
    events: Vec<Event>,
    events_not_recorded: usize,
    capture: CaptureBuffers,
    /// Buffers of a log row: true y, Δy, θ̂ before the tick, and an observation.
    row_y: Box<[f64]>,
    row_dy: Box<[f64]>,
    row_theta: Box<[f64]>,
    row_obs: CaptureBuffers,
    log: SimLog,
    depth_warnings: usize,
    first_depth_warning: Option<f64>,
    /// The image pipeline, when the measurement is made in rendered images.
    vision: Option<Box<VisionLoop>>,
    /// Processing latency (s): a frame reaches the controller this long after its
    /// exposure (plus the faults' jitter). Frames in flight wait in `pending`.
    latency: f64,
    exposed: Frame,
    pending: Box<[InFlight]>,
    /// Σ over the frames of (measured y − true y)², per row, and the number of frames:
    /// the measurement noise the summary's settling band accounts for.
    noise_sq: Box<[f64]>,
    frames: usize,
    failure: Option<(f64, Condition)>,
    /// The seen y of the image pipeline's exposure at step `.0` (for that step's log row).
    seen_at: Option<(usize, Vec<f64>)>,
    /// Camera shots for pictures of the run, when recording.
    shots: Option<ShotRecorder>,
    /// Why an available generated model is not used (see [`Simulation::dynamics`]).
    dynamics_note: Option<String>,
    /// The camera pose of step `.0` (computed for the capture, reused by
    /// that step's log row: same state).
    pose_at: Option<(usize, RowsPose)>,
}

/// The image pipeline of a simulation (`[vision] pipeline = "image"`): each camera
/// frame is rendered, its primitives detected and tracked ([`vs_vision::measure`]), and
/// y and s computed from them by the feature's generated `from_image`, in place of the
/// model's y with noise. Unlike the analytic pipeline it allocates per frame (the image
/// and the detectors' buffers).
pub struct VisionLoop {
    /// The tracks of the feature's parameters.
    pub camera: vs_vision::measure::FeatureCamera,
    /// Everything rendered: the feature's primitives, distractors, occluders.
    pub scene: Vec<vs_vision::render::Primitive>,
    /// Rendering settings (grey levels, blur, noise; the seed advances per frame).
    pub settings: vs_vision::render::RenderSettings,
    /// The camera's intrinsics `[fu, fv, u0, v0, s]`, image size and smallest depth.
    pub view: vs_vision::render::View,
    /// Frames measured.
    pub frames: usize,
    /// The observations of the last frame measured (one per parameter).
    pub last: Vec<vs_vision::measure::ParamObservation>,
    scratch: Vec<f64>,
}

impl VisionLoop {
    /// A pipeline with these tracks, scene and settings; `view` gives the intrinsics and
    /// size (its pose is replaced at every frame).
    pub fn new(
        feature: &dyn FeatureModel,
        camera: vs_vision::measure::FeatureCamera,
        scene: Vec<vs_vision::render::Primitive>,
        settings: vs_vision::render::RenderSettings,
        view: vs_vision::render::View,
    ) -> Self {
        VisionLoop {
            camera,
            scene,
            settings,
            view,
            frames: 0,
            last: Vec::new(),
            scratch: vec![0.0; feature.scratch_len()],
        }
    }

    /// Renders the frame exposed at `frame.t` at pose (r by rows, t), measures it and
    /// writes y and s into `frame`; otherwise the condition (`frame` unchanged): a lost
    /// parameter, or degenerate images. The parameters `faults` occludes at `frame.t` are
    /// not rendered; `spurious = Some((u, offset))` adds a spurious primitive next to the
    /// parameter `⌊u · params⌋`, `offset` px beside it.
    fn measure(
        &mut self,
        feature: &dyn FeatureModel,
        r: &crate::sim::Mat3Rows,
        t: &[f64; 3],
        faults: &Injector,
        spurious: Option<(f64, f64)>,
        frame: &mut Frame,
    ) -> Result<(), Condition> {
        self.view.r = *r;
        self.view.t = *t;
        self.settings.seed = self.settings.seed.wrapping_add(1);
        // tracked frames: only what the trackers read is rendered (the fit-only bands,
        // then the Hough windows of the lines whose fit-only update failed)
        let params = feature.info().params.len();
        let hidden = |k: usize| k < params && faults.is_occluded(k, frame.t);
        let faulty = spurious.is_some() || (0..params).any(hidden);
        let mut scene: Vec<vs_vision::render::Primitive> = Vec::new();
        if faulty {
            scene = (0..self.scene.len())
                .filter(|&k| !hidden(k))
                .map(|k| self.scene[k].clone())
                .collect();
            if let Some((u, offset)) = spurious {
                let k = ((u * params as f64) as usize).min(params.saturating_sub(1));
                if let Some(x) = spurious_near(&self.scene[k], &self.view, offset) {
                    scene.push(x);
                }
            }
        }
        let (view, settings) = (&self.view, &self.settings);
        let drawn = if faulty { &scene } else { &self.scene };
        let (w, h) = (view.width, view.height);
        self.last = self.camera.measure_tracked(w, h, &mut |spans| {
            vs_vision::render::render_spans(view, drawn, settings, spans)
        });
        let k = vs_vision::measure::intrinsics_matrix(&self.view);
        self.frames += 1;
        vs_vision::measure::y_from_image(
            feature,
            &k,
            &self.last,
            &mut frame.y,
            &mut frame.s,
            &mut self.scratch,
        )
        .map_err(|e| match e {
            vs_vision::measure::FrameError::Lost { param, why } => {
                use vs_runtime::controller::LossReason;
                use vs_vision::track::Lost;
                let why = match why {
                    Lost::NotFound => LossReason::NotFound,
                    Lost::Merged => LossReason::Merged,
                    Lost::Ambiguous => LossReason::Ambiguous,
                    Lost::AtBorder => LossReason::AtBorder,
                };
                Condition::MeasurementLost { param, why }
            }
            vs_vision::measure::FrameError::Image(_) => {
                Condition::View(vs_runtime::camera::ViewCondition::NonFinite)
            }
        })
    }
}

impl VisionLoop {
    /// y as a perfect detector would measure it from `view`: the feature's `from_image`
    /// of the images of its primitives in this scene (a direction's image is that of its
    /// segment through the anchor, not the orthographic one of the model), noise-free.
    /// For a feature whose model is exact in the image this is the model's y; for
    /// `angle` (the paper's orthographic model) it is the cosine the camera sees. `None`
    /// when a primitive is not in front of the camera or the images are degenerate.
    /// Allocates.
    pub fn seen_y(
        &mut self,
        feature: &dyn FeatureModel,
        lambda: &[f64],
        view: &vs_vision::render::View,
    ) -> Option<Vec<f64>> {
        let info = feature.info();
        let g = vs_vision::measure::seen_images(info, lambda, &self.scene, view)?;
        let k = vs_vision::measure::intrinsics_matrix(view);
        let (mut y, mut s) = (vec![0.0; info.m], vec![0.0; info.s]);
        feature
            .y_from_image(&k, &g, &mut y, &mut s, &mut self.scratch)
            .ok()?;
        Some(y)
    }
}

/// A primitive like `p`, moved `offset` px sideways on the image of `view` (along the
/// camera's x axis for a dot; across a segment's image): a spurious detection next to
/// it. `None` for an occluder, or a primitive behind the camera.
fn spurious_near(
    p: &vs_vision::render::Primitive,
    view: &vs_vision::render::View,
    offset: f64,
) -> Option<vs_vision::render::Primitive> {
    use vs_vision::render::Primitive;
    let axis = |j: usize| [view.r[0][j], view.r[1][j], view.r[2][j]];
    let fu = view.intrinsics[0];
    let shift = |x: &[f64; 3], a: &[f64; 3]| -> Option<[f64; 3]> {
        let z = view.to_camera(x)[2];
        (z > view.min_depth).then(|| {
            let d = offset * z / fu;
            [x[0] + d * a[0], x[1] + d * a[1], x[2] + d * a[2]]
        })
    };
    match p {
        Primitive::Dot { center, radius } => Some(Primitive::Dot {
            center: shift(center, &axis(0))?,
            radius: *radius,
        }),
        Primitive::Segment { a, b, width } => {
            let (pa, pb) = (view.project(a)?, view.project(b)?);
            // across the image segment: the camera axis more perpendicular to it
            let ax = if (pb[0] - pa[0]).abs() > (pb[1] - pa[1]).abs() {
                axis(1)
            } else {
                axis(0)
            };
            Some(Primitive::Segment {
                a: shift(a, &ax)?,
                b: shift(b, &ax)?,
                width: *width,
            })
        }
        Primitive::Occluder { .. } => None,
    }
}

/// A frame between its exposure and its arrival at the controller.
struct InFlight {
    frame: Frame,
    /// Arrival time (s).
    arrival: f64,
    /// The pipeline had no measurement for this exposure, and why.
    missing: Option<Condition>,
    used: bool,
}

impl InFlight {
    fn new(info: &vs_runtime::feature::FeatureInfo) -> Self {
        InFlight {
            frame: Frame::new(info),
            arrival: 0.0,
            missing: None,
            used: false,
        }
    }
}

/// A camera frame kept for a picture of the run ([`Simulation::record_shots`]): what the
/// camera saw and what was measured in it.
#[derive(Clone, Debug)]
pub struct CameraShot {
    /// Exposure time (s).
    pub t: f64,
    /// Joint positions at the exposure (rad / m).
    pub q: Vec<f64>,
    /// The measured y of the frame (feature units), `None` when nothing was measured.
    pub y: Option<Vec<f64>>,
    /// The image pipeline's observations, one per parameter (`None`: analytic pipeline).
    pub observations: Option<Vec<vs_vision::measure::ParamObservation>>,
    /// The image pipeline's render settings of this frame (its noise seed among them).
    pub render: Option<vs_vision::render::RenderSettings>,
}

/// Keeps a [`CameraShot`] every `every` seconds of exposure time.
struct ShotRecorder {
    every: f64,
    next: f64,
    shots: Vec<CameraShot>,
}

/// Copies `src` into `dst` (same feature: same lengths; no allocation).
fn copy_frame(dst: &mut Frame, src: &Frame) {
    dst.t = src.t;
    dst.y.copy_from_slice(&src.y);
    dst.s.copy_from_slice(&src.s);
    dst.r = src.r;
    dst.c = src.c;
}

/// A rotation by rows (`r[i][j] = R(i, j)`).
pub type Mat3Rows = [[f64; 3]; 3];

impl<const N: usize> Simulation<N> {
    /// Measures y in rendered images instead of the model's y with noise (see
    /// [`VisionLoop`]).
    pub fn set_vision(&mut self, vision: VisionLoop) {
        self.vision = Some(Box::new(vision));
    }

    /// Keeps a [`CameraShot`] of the first camera frame at or after every multiple of
    /// `every` seconds (for an animation of the camera view); allocates per shot, so
    /// recording is off by default (and in the allocation tests).
    pub fn record_shots(&mut self, every: f64) {
        self.shots = Some(ShotRecorder {
            every: every.max(self.config.dt),
            next: 0.0,
            shots: Vec::new(),
        });
    }

    /// The shots recorded so far ([`Simulation::record_shots`]).
    pub fn shots(&self) -> &[CameraShot] {
        self.shots.as_ref().map_or(&[], |r| &r.shots)
    }

    /// Records a shot of the exposure at `t` if one is due.
    fn maybe_shoot(&mut self, t: f64, measured: bool) {
        let Some(rec) = self.shots.as_mut() else {
            return;
        };
        if t + 1e-9 < rec.next {
            return;
        }
        rec.next += rec.every * ((t - rec.next) / rec.every).floor().max(0.0) + rec.every;
        let v = self.vision.as_deref();
        rec.shots.push(CameraShot {
            t,
            q: self.q.as_slice().to_vec(),
            y: measured.then(|| self.exposed.y.to_vec()),
            observations: v.map(|v| v.last.clone()),
            render: v.map(|v| v.settings.clone()),
        });
    }

    /// The image pipeline, if one is set.
    pub fn vision(&self) -> Option<&VisionLoop> {
        self.vision.as_deref()
    }

    /// Sets the processing latency (s, ≥ 0): each frame reaches the controller (its image
    /// history and its ticks) `latency` after its exposure, at the first integration step
    /// at or after that time; the frame keeps its exposure time and pose, so the
    /// controller never takes it for a fresh one. Until the first frame arrives the
    /// controller holds the robot (`g(q) − K1 q̇`, no adaptation). Allocates the frames in
    /// flight once, here.
    ///
    /// # Panics
    /// If `latency` is negative or not finite.
    pub fn set_latency(&mut self, latency: f64) {
        assert!(latency >= 0.0 && latency.is_finite(), "latency must be ≥ 0");
        self.latency = latency;
        self.reconfigure();
    }

    /// Sets the camera faults (allocates the frames in flight for their jitter) and the
    /// measurement supervisor's settings (`supervisor`; `None`: the defaults for this
    /// camera, latency and jitter, [`SupervisorConfig::for_camera`]; kept when the
    /// latency changes afterwards).
    pub fn set_faults(&mut self, faults: Faults, supervisor: Option<SupervisorConfig>) {
        self.injector = Injector::new(faults);
        self.supervisor_config = supervisor;
        self.reconfigure();
    }

    /// Sizes the frames in flight for the latency and the jitter and builds the
    /// supervisor (the given settings, or the defaults for them). Allocates, once.
    fn reconfigure(&mut self) {
        let period = self.config.camera_period();
        let most = self.latency + self.injector.faults.latency_jitter;
        let cap = (most / period).ceil() as usize + 2;
        let info = self.feature.info();
        self.pending = (0..cap).map(|_| InFlight::new(info)).collect();
        let sup = self
            .supervisor_config
            .clone()
            .unwrap_or_else(|| SupervisorConfig::for_camera(period, most));
        self.supervisor = Supervisor::new(info, sup);
    }

    /// The measurement supervisor.
    pub fn supervisor(&self) -> &Supervisor<N> {
        &self.supervisor
    }

    /// The measurement events so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Records an event (counted beyond [`MAX_EVENTS`]; never allocates).
    fn event(&mut self, time: f64, event: EventKind, condition: Option<Condition>) {
        if self.events.len() < MAX_EVENTS {
            self.events.push(Event {
                time,
                event,
                condition,
            });
        } else {
            self.events_not_recorded += 1;
        }
    }

    /// The processing latency (s).
    pub fn latency(&self) -> f64 {
        self.latency
    }

    /// Delivers the frames in flight that have arrived by `t`, in arrival order, to the
    /// supervisor (which accepts a frame, offering it to the image history, or refuses
    /// it), and the reports of exposures without a measurement.
    fn deliver(&mut self, t: f64) {
        let due = t + 1e-9 * self.config.dt;
        while let Some(k) = self.earliest().filter(|&k| self.pending[k].arrival <= due) {
            self.pending[k].used = false;
            let exposure = self.pending[k].frame.t;
            if let Some(c) = self.pending[k].missing {
                self.supervisor.report_missing(exposure, c);
                self.event(exposure, EventKind::Missing, Some(c));
                continue;
            }
            let verdict = self
                .supervisor
                .receive(&mut self.controller, &self.pending[k].frame);
            if let Verdict::Refused(c) = verdict {
                self.event(exposure, EventKind::Refused, Some(c));
            }
        }
    }

    /// The frame in flight that arrives first, if any.
    fn earliest(&self) -> Option<usize> {
        (0..self.pending.len())
            .filter(|&k| self.pending[k].used)
            .min_by(|&a, &b| self.pending[a].arrival.total_cmp(&self.pending[b].arrival))
    }

    /// Puts the exposure in `exposed` (or only its time, for a missing measurement) into
    /// flight, arriving at `arrival`. When every slot is taken, the earliest arrival is
    /// delivered first.
    fn send(&mut self, arrival: f64, missing: Option<Condition>) {
        let k = match (self.pending.iter().position(|f| !f.used), self.earliest()) {
            (Some(k), _) => k,
            (None, first) => {
                let first = first.unwrap_or(0);
                self.deliver(self.pending[first].arrival);
                first
            }
        };
        let slot = &mut self.pending[k];
        copy_frame(&mut slot.frame, &self.exposed);
        slot.arrival = arrival;
        slot.missing = missing;
        slot.used = true;
    }

    /// A simulation of `plant` (the true robot) seen by `camera`, the true geometry
    /// `lambda` of the controller's feature, under `controller`, from `(q0, qd0)`.
    /// Reserves the whole log and every buffer.
    ///
    /// # Panics
    /// If `lambda` does not have the feature's dim λ values.
    pub fn new(
        plant: Robot<N>,
        camera: Camera,
        lambda: &[f64],
        controller: Controller<N>,
        config: SimConfig,
        q0: SVector<f64, N>,
        qd0: SVector<f64, N>,
    ) -> Self {
        let feature = controller.feature().clone();
        let info = feature.info();
        assert_eq!(
            lambda.len(),
            info.l,
            "λ must have dim λ = {} values",
            info.l
        );
        let log = SimLog::new(
            plant.joint_names().to_vec(),
            info.theta_names.clone(),
            info.m,
            config.log_rows(),
        );
        // for a homogeneous feature, the representative of θ the estimator converges to
        let mut theta = vec![0.0; info.p];
        let mut scratch = vec![0.0; feature.scratch_len()];
        feature.theta_of(lambda, &mut theta, &mut scratch);
        let (theta_true, truth_scale) = controller.scaled_truth(&theta);
        let zeros = |n: usize| vec![0.0; n].into_boxed_slice();
        Self {
            theta_true: theta_true.into(),
            truth_scale,
            supervisor: Supervisor::new(
                info,
                SupervisorConfig::for_camera(config.camera_period(), 0.0),
            ),
            supervisor_config: None,
            injector: Injector::new(Faults::none()),
            supervision: [0.0, f64::NAN],
            events: Vec::with_capacity(MAX_EVENTS),
            events_not_recorded: 0,
            capture: CaptureBuffers::new(&*feature),
            row_y: zeros(info.m),
            row_dy: zeros(info.m),
            row_theta: zeros(info.p),
            row_obs: CaptureBuffers::new(&*feature),
            plant,
            camera,
            lambda: lambda.into(),
            controller,
            config,
            q: q0,
            qd: qd0,
            tau: SVector::zeros(),
            step: 0,
            log,
            depth_warnings: 0,
            first_depth_warning: None,
            noise_sq: zeros(info.m),
            frames: 0,
            vision: None,
            latency: 0.0,
            exposed: Frame::new(info),
            pending: (0..2).map(|_| InFlight::new(info)).collect(),
            failure: None,
            shots: None,
            seen_at: None,
            dynamics_note: None,
            pose_at: None,
            feature,
        }
    }

    /// The plant (the true robot).
    pub fn plant(&self) -> &Robot<N> {
        &self.plant
    }

    /// Which rigid-body dynamics the plant uses: generated robot-specific code
    /// ([`Robot::attach_generated`]) or the generic algorithm, with the reason when a
    /// generated model was available but refused.
    pub fn dynamics(&self) -> Dynamics {
        match self.plant.generated_model_name() {
            Some(m) => Dynamics::Generated {
                model: m.to_string(),
            },
            None => Dynamics::Generic {
                note: self.dynamics_note.clone(),
            },
        }
    }

    /// Records why a generated model is not used (shown by [`Simulation::dynamics`]).
    pub fn set_dynamics_note(&mut self, note: String) {
        self.dynamics_note = Some(note);
    }

    /// Current time (s).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.config.dt
    }

    /// Current `(q, q̇)`.
    pub fn state(&self) -> (&SVector<f64, N>, &SVector<f64, N>) {
        (&self.q, &self.qd)
    }

    /// The feature.
    pub fn feature(&self) -> &Arc<dyn FeatureModel> {
        &self.feature
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<N> {
        &self.controller
    }

    /// The controller, mutably: e.g. to offer it images from elsewhere before the run
    /// (persistent excitation from a prior exploration) or to change θ̂.
    pub fn controller_mut(&mut self) -> &mut Controller<N> {
        &mut self.controller
    }

    /// The true θ; for a homogeneous feature the representative `θ* = s θ` on the
    /// controller's scale normalization (see [`Controller::scaled_truth`]).
    pub fn theta_true(&self) -> &[f64] {
        &self.theta_true
    }

    /// The true geometry λ.
    pub fn lambda(&self) -> &[f64] {
        &self.lambda
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// What the simulated camera sees from joint positions `q`, as a
    /// [`vs_vision::render::View`]: the plant's camera pose, the camera's intrinsics and
    /// image size, and its `min_depth` (at least 1 mm) as the nearest depth drawn.
    pub fn camera_view(&self, q: &SVector<f64, N>) -> vs_vision::render::View {
        let pose = self.plant.camera_rt(q);
        let cam = &self.camera;
        let i = &cam.intrinsics;
        let mut view = vs_vision::render::View::new(
            pose.rotation,
            pose.translation,
            [i.fu, i.fv, i.u0, i.v0, i.skew],
            cam.width as usize,
            cam.height as usize,
        );
        view.min_depth = cam.min_depth.max(1e-3);
        view
    }

    /// Runs to the end (or the first failure) and returns the camera's views along the
    /// way, one at the start and one every `every` seconds: what a scene must stay
    /// visible from ([`vs_vision::scene::default_scene`]).
    pub fn views_along(&mut self, every: f64) -> Vec<vs_vision::render::View> {
        let mut views = vec![self.camera_view(&self.q)];
        let mut next = every;
        while self.advance() {
            if self.time() >= next {
                next += every;
                views.push(self.camera_view(&self.q));
            }
        }
        views
    }

    /// The newest accepted camera frame (the one the law acts on unless the supervisor
    /// holds), if any.
    pub fn latest_frame(&self) -> Option<&Frame> {
        self.supervisor.frame()
    }

    /// The log so far.
    pub fn log(&self) -> &SimLog {
        &self.log
    }

    /// Why the run stopped early, with the time (s).
    pub fn failure(&self) -> Option<(f64, Condition)> {
        self.failure
    }

    /// The schedule.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The Lyapunov function of eq. 24 at the current state, `[V, ½q̇ᵀHq̇, ½ΔyᵀZBΔy,
    /// ½ΔθᵀΓΔθ]`, with the true y, depths and θ, and the true y and `Δy` (allocates the
    /// last two).
    pub fn lyapunov(&mut self) -> ([f64; 4], Vec<f64>, Vec<f64>) {
        self.row_theta.copy_from_slice(self.controller.theta_hat());
        let (v, _) = self.lyapunov_row();
        (v, self.row_y.to_vec(), self.row_dy.to_vec())
    }

    /// [`Simulation::lyapunov`] for the estimate in `row_theta`, into `row_y`, `row_dy`;
    /// also returns `‖θ̂ − θ‖`. Allocation-free.
    fn lyapunov_row(&mut self) -> ([f64; 4], f64) {
        let pose = match self.pose_at {
            Some((n, pose)) if n == self.step => pose,
            _ => self.plant.camera_rt(&self.q),
        };
        let (obs, scratch) = self.row_obs.parts_mut();
        self.feature.observe(
            &pose.rotation,
            &pose.translation,
            self.camera.k(),
            &self.lambda,
            obs,
            scratch,
        );
        // the image pipeline's true y: what a perfect detector sees (VisionLoop::seen_y),
        // computed by this step's exposure when there was one
        let step = self.step;
        let seen = match self.vision.as_deref_mut() {
            Some(_) if self.seen_at.as_ref().is_some_and(|(n, _)| *n == step) => {
                self.seen_at.take().map(|(_, y)| y)
            }
            Some(v) => {
                let mut view = v.view.clone();
                (view.r, view.t) = (pose.rotation, pose.translation);
                v.seen_y(&*self.feature, &self.lambda, &view)
            }
            None => None,
        };
        let o = self.row_obs.observation();
        let b = self.controller.b();
        let yd = self.controller.desired();
        let mut v_img = 0.0;
        for i in 0..o.y.len() {
            self.row_y[i] = seen.as_ref().map_or(o.y[i], |y| y[i]);
            self.row_dy[i] = self.row_y[i] - yd[i];
            v_img += 0.5 * self.truth_scale * o.z[i] * b[i] * self.row_dy[i] * self.row_dy[i];
        }
        let g = self.controller.gamma();
        let (mut v_par, mut err2) = (0.0, 0.0);
        for k in 0..self.theta_true.len() {
            let d = self.row_theta[k] - self.theta_true[k];
            v_par += 0.5 * g[k] * d * d;
            err2 += d * d;
        }
        let v_kin = self.plant.kinetic_energy(&self.q, &self.qd);
        ([v_kin + v_img + v_par, v_kin, v_img, v_par], err2.sqrt())
    }

    /// A log row at time `t` with θ̂ = `row_theta`.
    fn log_row(&mut self, t: f64) {
        let (v, err) = self.lyapunov_row();
        let images = self.controller.history().len();
        self.log.push(
            t,
            self.q.as_slice(),
            self.qd.as_slice(),
            self.tau.as_slice(),
            &self.row_y,
            &self.row_dy,
            &self.row_theta,
            err,
            v,
            images,
            self.supervision,
        );
    }

    /// Runs the events of the current step and integrates it. Returns `false` when the
    /// run is over (duration reached or failure). Allocation-free.
    pub fn advance(&mut self) -> bool {
        let n = self.step;
        let cfg = self.config;
        let t = self.time();
        if n > cfg.steps || self.failure.is_some() {
            return false;
        }
        if n.is_multiple_of(cfg.camera_every) {
            self.expose(t);
        }
        self.deliver(t);
        let logging = n.is_multiple_of(cfg.log_every) || n == cfg.steps;
        if logging {
            self.row_theta.copy_from_slice(self.controller.theta_hat());
        }
        if n.is_multiple_of(cfg.controller_every) {
            let was_held = self.supervisor.held();
            match self
                .supervisor
                .tick(&mut self.controller, t, &self.q, &self.qd)
            {
                Ok(cmd) => {
                    self.tau = cmd.tau;
                    self.supervision = [cmd.beta, cmd.frame_age.unwrap_or(f64::NAN)];
                    if cmd.warning.is_some() {
                        self.depth_warnings += 1;
                        self.first_depth_warning.get_or_insert(t);
                    }
                    match (was_held, cmd.held) {
                        (None, Some(c)) => self.event(t, EventKind::Hold, Some(c)),
                        (Some(c), None) => self.event(t, EventKind::Resume, Some(c)),
                        _ => {}
                    }
                }
                Err(c) => {
                    self.failure = Some((t, c));
                    return false;
                }
            }
        }
        if logging {
            self.log_row(t);
        }
        if n == cfg.steps {
            self.step += 1;
            return false;
        }
        if !self.rk4(cfg.dt) {
            self.failure = Some((t + cfg.dt, Condition::PlantDiverged));
            return false;
        }
        self.step += 1;
        true
    }

    /// The camera exposure at time `t`: faults drawn, the frame captured (and measured in
    /// the image pipeline) and put into flight, or the missing measurement reported.
    fn expose(&mut self, t: f64) {
        let faults = self.injector.exposure();
        if faults.dropped {
            self.event(t, EventKind::Dropped, None);
            return;
        }
        let arrival = t + self.latency + faults.jitter;
        let pose = self.plant.camera_rt(&self.q);
        self.pose_at = Some((self.step, pose));
        self.exposed.t = t;
        if let Err(v) = self.camera.capture(
            &*self.feature,
            t,
            &pose.rotation,
            &pose.translation,
            &self.lambda,
            &mut self.capture,
            &mut self.exposed,
        ) {
            self.maybe_shoot(t, false);
            self.send(arrival, Some(Condition::View(v)));
            return;
        }
        let occluded = self.injector.occluded(t);
        if let Some(v) = self.vision.as_deref_mut() {
            // y and s from the rendered image instead of the model's noise
            // a spurious primitive a fifth of the tracker's gate away: ambiguous
            let spurious = faults
                .outlier
                .map(|(u, sign)| (u, sign * 0.2 * v.camera.gates().dot_px));
            if let Err(c) = v.measure(
                &*self.feature,
                &pose.rotation,
                &pose.translation,
                &self.injector,
                spurious,
                &mut self.exposed,
            ) {
                self.maybe_shoot(t, false);
                self.send(arrival, Some(c));
                return;
            }
        } else {
            if let Some(param) = occluded {
                self.maybe_shoot(t, false);
                let why = vs_runtime::controller::LossReason::Occluded;
                self.send(arrival, Some(Condition::MeasurementLost { param, why }));
                return;
            }
        }
        // the measurement noise, before any outlier (which the settling band must not
        // take for noise); in the image pipeline against what a perfect detector sees
        let seen = match self.vision.as_deref_mut() {
            Some(v) => {
                // the view of this exposure (set by `measure`)
                let view = v.view.clone();
                v.seen_y(&*self.feature, &self.lambda, &view)
            }
            None => None,
        };
        let truth = seen.as_deref().unwrap_or(&self.capture.observation().y);
        for ((acc, m), t) in self.noise_sq.iter_mut().zip(&self.exposed.y).zip(truth) {
            *acc += (m - t) * (m - t);
        }
        // this step's log row sees the same pose: it reuses the seen y
        self.seen_at = seen.map(|y| (self.step, y));
        if self.vision.is_none() {
            if let Some((u, sign)) = faults.outlier {
                let m = self.exposed.y.len();
                let row = ((u * m as f64) as usize).min(m - 1);
                self.exposed.y[row] += sign * self.injector.faults.outlier_size;
            }
        }
        self.maybe_shoot(t, true);
        self.frames += 1;
        self.send(arrival, None);
    }

    /// One classical RK4 step of `(q, q̇)` with the held τ ([`rk4_step`]); `false`
    /// (state unchanged) when the step is not finite.
    fn rk4(&mut self, h: f64) -> bool {
        match rk4_step(&self.plant, &self.q, &self.qd, &self.tau, h) {
            Some((q1, qd1)) => {
                (self.q, self.qd) = (q1, qd1);
                true
            }
            // the plant diverged (e.g. unstable gains): keep the last finite state
            None => false,
        }
    }

    /// Runs to the end (or the first failure); `progress(step, steps)` is called every
    /// 1024 steps and at the end. Returns the summary.
    pub fn run(&mut self, scenario: &str, mut progress: impl FnMut(usize, usize)) -> Summary {
        let start = Instant::now();
        let t0 = self.time();
        while self.advance() {
            if self.step.is_multiple_of(1024) {
                progress(self.step, self.config.steps);
            }
        }
        let wall = start.elapsed().as_secs_f64();
        progress(self.config.steps, self.config.steps);
        self.summary(
            scenario,
            wall,
            self.time().min(self.config.steps as f64 * self.config.dt) - t0,
        )
    }

    /// The summary of the run so far.
    pub fn summary(&self, scenario: &str, wall_seconds: f64, sim_seconds: f64) -> Summary {
        Summary::from_log(
            &self.log,
            RunFacts {
                theta_true: self.theta_true.to_vec(),
                dynamics: self.dynamics(),
                scenario: scenario.to_string(),
                feature: self.feature.info().name.clone(),
                adaptation_stiffness: self.controller.adaptation_stiffness(),
                history_rank: self.controller.history().rank(1e-9),
                depth_warnings: self.depth_warnings,
                robust: self.controller.robust_stats(),
                pipeline: if self.vision.is_some() {
                    "image"
                } else {
                    "analytic"
                }
                .into(),
                vision_frames: self.vision.as_ref().map_or(0, |v| v.frames),
                latency: self.latency,
                measurement_noise_rms: self
                    .noise_sq
                    .iter()
                    .map(|s| (s / self.frames.max(1) as f64).sqrt())
                    .collect(),
                first_depth_warning: self.first_depth_warning,
                supervision: self.supervision_summary(),
                failure: self
                    .failure
                    .map(|(time, condition)| Failure { time, condition }),
                sim_seconds,
                wall_seconds,
            },
        )
    }

    /// What the supervisor and the faults did so far.
    pub fn supervision_summary(&self) -> SupervisionSummary {
        let st = self.supervisor.stats();
        let cfg = self.supervisor.config();
        SupervisionSummary {
            max_age: cfg.max_age,
            ramp: cfg.ramp,
            dropped_frames: self.injector.dropped,
            outliers_injected: self.injector.outliers,
            missing_frames: st.missing,
            rejected_frames: st.rejected,
            out_of_order_frames: st.out_of_order,
            holds: st.holds,
            held_ticks: st.held_ticks,
            held_seconds: st.held_ticks as f64 * self.controller.period(),
            held_at_end: self.supervisor.held().map(|c| c.kind().to_string()),
            events: self.events.clone(),
            events_not_recorded: self.events_not_recorded,
        }
    }

    /// Consumes the simulation, returning its log.
    pub fn into_log(self) -> SimLog {
        self.log
    }
}

/// One classical RK4 step of the plant's rigid-body dynamics: the state `(q, q̇)`
/// (rad or m, rad/s or m/s) advanced by `h` seconds under the joint torques `tau`
/// (N·m or N) held constant over the step, four evaluations of
/// [`Robot::forward_dynamics`]. `None` when the new state is not finite. This is the
/// simulator's whole plant step (what `bench/peers` compares with MuJoCo's RK4).
pub fn rk4_step<const N: usize>(
    plant: &Robot<N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    tau: &SVector<f64, N>,
    h: f64,
) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
    let fd = |q: &SVector<f64, N>, qd: &SVector<f64, N>| plant.forward_dynamics(q, qd, tau);
    let (q, qd) = (*q, *qd);
    let a1 = fd(&q, &qd);
    let v1 = qd;
    let v2 = qd + a1 * (0.5 * h);
    let a2 = fd(&(q + v1 * (0.5 * h)), &v2);
    let v3 = qd + a2 * (0.5 * h);
    let a3 = fd(&(q + v2 * (0.5 * h)), &v3);
    let v4 = qd + a3 * h;
    let a4 = fd(&(q + v3 * h), &v4);
    let (q1, qd1) = (
        q + (v1 + (v2 + v3) * 2.0 + v4) * (h / 6.0),
        qd + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0),
    );
    q1.iter()
        .chain(qd1.iter())
        .all(|v| v.is_finite())
        .then_some((q1, qd1))
}
