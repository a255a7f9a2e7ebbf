//! Simulation log (one row per logged sample), CSV output and the run summary.
//!
//! Columns, in order (SI units, feature units for y):
//!
//! | column | meaning |
//! |---|---|
//! | `t` | time (s) |
//! | `q.<joint>` | joint positions (rad or m) |
//! | `qd.<joint>` | joint velocities (rad/s or m/s) |
//! | `tau.<joint>` | torques held over the next step (N·m or N) |
//! | `y<i>` | true feature value (noise-free) |
//! | `dy<i>` | true image error `y − y_d` |
//! | `theta.<name>` | estimate θ̂ |
//! | `theta_err` | `‖θ̂ − θ‖` (θ the true monomials) |
//! | `V`, `V_kin`, `V_img`, `V_par` | Lyapunov function of eq. 24 and its three terms: `½ q̇ᵀ H q̇`, `½ Δyᵀ Z B Δy`, `½ Δθᵀ Γ Δθ` |
//! | `max_abs_dy` | `max_i |Δy_i|` |
//! | `images` | number of stored images |
//! | `beta` | weight of the image term in τ at the last tick: 1 servoing, 0 held, between while fading ([`vs_runtime::supervisor`]) |
//! | `frame_age` | age of the frame the law acted on at the last tick (s); NaN while held |

use std::fmt;
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use serde::Serialize;
use vs_runtime::controller::Condition;

/// Default memory budget of a [`SimLog`]'s rows: 256 MiB.
pub const DEFAULT_LOG_BYTES: usize = 256 << 20;

/// The simulation log; rows are stored flat, with capacity reserved up front so that
/// logging during the run does not allocate.
///
/// # Bounded memory
///
/// The log never holds more than `max_rows` rows (from a byte budget,
/// [`DEFAULT_LOG_BYTES`] unless [`SimLog::with_budget`] says otherwise), whatever the
/// run's length: when a full run would write more, the log **decimates**: once full,
/// it keeps every other row and from then on stores only every second offered row
/// (the stride doubles each time it fills again), so an hour-long soak at 1 kHz keeps a
/// uniformly spaced record of the whole run in bounded memory. The most recent offered
/// row is always present as the last row (a provisional row, replaced by the next
/// offer when it is off the stride), so final values are exact. [`SimLog::stride`]
/// says how many offered rows one stored row stands for; the summary reports it
/// (`log_stride`).
#[derive(Clone, Debug)]
pub struct SimLog {
    /// Joint names (`q.<name>` columns).
    pub joint_names: Vec<String>,
    /// θ's monomial names (`theta.<name>` columns).
    pub theta_names: Vec<String>,
    /// Number of joints.
    pub n: usize,
    /// Number of feature rows.
    pub m: usize,
    /// dim θ.
    pub p: usize,
    width: usize,
    data: Vec<f64>,
    /// Most stored rows before decimating (the provisional last row comes on top).
    max_rows: usize,
    /// One stored row per `stride` offered rows.
    stride: usize,
    /// Rows offered so far.
    offered: usize,
    /// The last stored row is off the stride (kept only as the latest value).
    provisional: bool,
}

/// Column offsets of the named scalar columns after θ̂ (relative to the θ̂ block end).
const TAIL: [&str; 9] = [
    "theta_err",
    "V",
    "V_kin",
    "V_img",
    "V_par",
    "max_abs_dy",
    "images",
    "beta",
    "frame_age",
];

impl SimLog {
    /// An empty log with room for `rows` rows, within [`DEFAULT_LOG_BYTES`].
    pub fn new(joint_names: Vec<String>, theta_names: Vec<String>, m: usize, rows: usize) -> Self {
        Self::with_budget(joint_names, theta_names, m, rows, DEFAULT_LOG_BYTES)
    }

    /// An empty log for a run that offers `rows` rows, storing at most `bytes` of rows
    /// (at least 2 rows plus the provisional last one): it reserves
    /// `min(rows, max_rows) + 1` rows up front and decimates beyond (see the type docs).
    pub fn with_budget(
        joint_names: Vec<String>,
        theta_names: Vec<String>,
        m: usize,
        rows: usize,
        bytes: usize,
    ) -> Self {
        let n = joint_names.len();
        let p = theta_names.len();
        let width = 1 + 3 * n + 2 * m + p + TAIL.len();
        let max_rows = (bytes / (width * std::mem::size_of::<f64>())).max(2);
        Self {
            joint_names,
            theta_names,
            n,
            m,
            p,
            width,
            data: Vec::with_capacity((rows.min(max_rows) + 1) * width),
            max_rows,
            stride: 1,
            offered: 0,
            provisional: false,
        }
    }

    /// How many offered rows one stored row stands for (1 unless the log decimated).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Most rows the log stores (besides the provisional latest row).
    pub fn max_rows(&self) -> usize {
        self.max_rows
    }

    /// Bytes reserved for rows.
    pub fn reserved_bytes(&self) -> usize {
        self.data.capacity() * std::mem::size_of::<f64>()
    }

    /// Keeps every other stored row (the first included) and doubles the stride.
    fn decimate(&mut self) {
        let w = self.width;
        let rows = self.len();
        let mut kept = 0;
        for i in (0..rows).step_by(2) {
            if i != kept {
                self.data.copy_within(i * w..(i + 1) * w, kept * w);
            }
            kept += 1;
        }
        self.data.truncate(kept * w);
        self.stride *= 2;
    }

    /// Column names, in order.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["t".to_string()];
        for pre in ["q", "qd", "tau"] {
            h.extend(self.joint_names.iter().map(|j| format!("{pre}.{j}")));
        }
        h.extend((0..self.m).map(|i| format!("y{i}")));
        h.extend((0..self.m).map(|i| format!("dy{i}")));
        h.extend(self.theta_names.iter().map(|t| format!("theta.{t}")));
        h.extend(TAIL.iter().map(|s| s.to_string()));
        h
    }

    /// Appends a row (allocation-free while within the reserved capacity).
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        t: f64,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        y: &[f64],
        dy: &[f64],
        theta: &[f64],
        theta_err: f64,
        v: [f64; 4],
        images: usize,
        supervision: [f64; 2],
    ) {
        let max_abs_dy = dy.iter().fold(0.0_f64, |a, d| a.max(d.abs()));
        if self.provisional {
            self.data.truncate(self.data.len() - self.width);
            self.provisional = false;
        }
        let on_stride = self.offered.is_multiple_of(self.stride);
        self.offered += 1;
        if on_stride && self.len() == self.max_rows {
            // full: halve; this row is on the new stride iff its index is
            self.decimate();
        }
        self.provisional = !(self.offered - 1).is_multiple_of(self.stride);
        self.data.push(t);
        self.data.extend_from_slice(q);
        self.data.extend_from_slice(qd);
        self.data.extend_from_slice(tau);
        self.data.extend_from_slice(y);
        self.data.extend_from_slice(dy);
        self.data.extend_from_slice(theta);
        self.data.push(theta_err);
        self.data.extend_from_slice(&v);
        self.data.push(max_abs_dy);
        self.data.push(images as f64);
        self.data.extend_from_slice(&supervision);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.data.len() / self.width
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.width..(i + 1) * self.width]
    }

    /// Time of row `i` (s).
    pub fn t(&self, i: usize) -> f64 {
        self.row(i)[0]
    }

    /// Joint positions of row `i`.
    pub fn q(&self, i: usize) -> &[f64] {
        &self.row(i)[1..1 + self.n]
    }

    /// Joint velocities of row `i`.
    pub fn qd(&self, i: usize) -> &[f64] {
        &self.row(i)[1 + self.n..1 + 2 * self.n]
    }

    /// Torques of row `i`.
    pub fn tau(&self, i: usize) -> &[f64] {
        &self.row(i)[1 + 2 * self.n..1 + 3 * self.n]
    }

    /// True y of row `i`.
    pub fn y(&self, i: usize) -> &[f64] {
        let o = 1 + 3 * self.n;
        &self.row(i)[o..o + self.m]
    }

    /// Image error of row `i`.
    pub fn dy(&self, i: usize) -> &[f64] {
        let o = 1 + 3 * self.n + self.m;
        &self.row(i)[o..o + self.m]
    }

    /// θ̂ of row `i`.
    pub fn theta(&self, i: usize) -> &[f64] {
        let o = 1 + 3 * self.n + 2 * self.m;
        &self.row(i)[o..o + self.p]
    }

    fn tail(&self, i: usize, k: usize) -> f64 {
        self.row(i)[1 + 3 * self.n + 2 * self.m + self.p + k]
    }

    /// `‖θ̂ − θ‖` of row `i`.
    pub fn theta_err(&self, i: usize) -> f64 {
        self.tail(i, 0)
    }

    /// V of row `i` and its terms `[V, V_kin, V_img, V_par]`.
    pub fn v(&self, i: usize) -> [f64; 4] {
        [
            self.tail(i, 1),
            self.tail(i, 2),
            self.tail(i, 3),
            self.tail(i, 4),
        ]
    }

    /// `max |Δy_i|` of row `i`.
    pub fn max_abs_dy(&self, i: usize) -> f64 {
        self.tail(i, 5)
    }

    /// Stored images at row `i`.
    pub fn images(&self, i: usize) -> usize {
        self.tail(i, 6) as usize
    }

    /// Weight β of the image term at row `i` (1: servoing, 0: held).
    pub fn beta(&self, i: usize) -> f64 {
        self.tail(i, 7)
    }

    /// Age of the frame the law acted on at row `i` (s; NaN while held).
    pub fn frame_age(&self, i: usize) -> f64 {
        self.tail(i, 8)
    }

    /// Writes the log as CSV with the `csv` crate (RFC 4180: a header line, then one
    /// line per row; a column name holding a comma or a quote, e.g. from a joint name,
    /// is quoted; shortest round-trip float formatting).
    ///
    /// # Errors
    /// I/O errors.
    pub fn write_csv(&self, w: impl Write) -> std::io::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(self.header())?;
        let mut field = String::new();
        for i in 0..self.len() {
            for v in self.row(i) {
                field.clear();
                let _ = write!(field, "{v}");
                out.write_field(&field)?;
            }
            out.write_record(None::<&[u8]>)?;
        }
        out.flush()?;
        Ok(())
    }

    /// Writes the CSV to a file.
    ///
    /// # Errors
    /// I/O errors.
    pub fn write_csv_file(&self, path: &Path) -> std::io::Result<()> {
        let f = std::fs::File::create(path)?;
        let mut w = std::io::BufWriter::new(f);
        self.write_csv(&mut w)?;
        w.flush()
    }
}

/// The outcome of a run, as written to `summary.json`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Feature name.
    pub feature: String,
    /// Robot DOF.
    pub dof: usize,
    /// dim θ.
    pub theta_dim: usize,
    /// The image error fell into the settling band ([`Summary::settling_band`]) and
    /// stayed there to the end, and the run was not stopped by a failure.
    pub converged: bool,
    /// First logged time (s) after which `max_i |Δy_i| ≤ 1 %` of its initial value until
    /// the end; `null` if never.
    pub time_to_1pct: Option<f64>,
    /// RMS over the camera frames of the measured y minus the true y, per row (feature
    /// units): the measurement noise (0 without noise); in the image pipeline, the RMS of
    /// y from the detections against the true y.
    pub measurement_noise_rms: Vec<f64>,
    /// How the camera measured y: `"analytic"` (the model's y plus noise) or `"image"`
    /// (rendered, detected, tracked: `[vision]`).
    pub pipeline: String,
    /// Frames rendered and measured by the image pipeline (0 for the analytic one).
    pub vision_frames: usize,
    /// Processing latency between a frame's exposure and the controller seeing it (s).
    pub latency: f64,
    /// The band the error must settle in (feature units): the larger of 1 % of the
    /// initial `max_i |Δy_i|` and [`NOISE_BAND`] times the largest
    /// [`Summary::measurement_noise_rms`] (no run can settle closer than its measurements:
    /// under 0.5 px of noise, 1 % of a 2 px error is 0.02 px).
    pub settling_band: f64,
    /// First logged time (s) after which `max_i |Δy_i| ≤ settling_band` until the end;
    /// `null` if never. Equal to `time_to_1pct` without noise.
    pub time_to_band: Option<f64>,
    /// Integral of time × absolute error, `∫ t · max_i |Δy_i| dt` over the logged samples
    /// (trapezoids; feature units · s²): the sweep's ranking of noisy runs.
    pub itae: f64,
    /// RMS of `max_i |Δy_i|` over the last quarter of the logged samples (feature units):
    /// the steady-state error under noise.
    pub rms_error_last_quarter: f64,
    /// `max_i |Δy_i|` at the end (feature units).
    pub final_abs_error: f64,
    /// `max_i |Δy_i|` at t = 0 (feature units).
    pub initial_abs_error: f64,
    /// Largest rise of V between consecutive logged samples (0 if V never rises).
    pub max_v_increase: f64,
    /// `max_v_increase / V(0)`.
    pub max_v_increase_rel: f64,
    /// V at t = 0.
    pub v_initial: f64,
    /// V at the end.
    pub v_final: f64,
    /// `‖θ̂ − θ‖` at t = 0.
    pub theta_error_initial: f64,
    /// `‖θ̂ − θ‖` at the end.
    pub theta_error_final: f64,
    /// Angle (rad) between θ̂ and the true θ at t = 0 (the error measure up to scale,
    /// for homogeneous features); `null` if θ is unknown or zero.
    pub theta_angle_initial: Option<f64>,
    /// Angle (rad) between θ̂ and the true θ at the end.
    pub theta_angle_final: Option<f64>,
    /// `max_k |θ̂_k|` over the run (boundedness).
    pub theta_hat_max_abs: f64,
    /// Number of stored images at the end.
    pub images_stored: usize,
    /// Numerical rank (1e-9 relative) of `P = Σ W_jᵀ K3 W_j` at the end: the number of
    /// directions of θ the stored images identify, out of dim θ.
    pub history_rank: usize,
    /// `T λ_max(Γ^{-½} P Γ^{-½})` at the end: the stiffness of the image-history term
    /// at the controller period (the implicit update of θ̂ is stable for any value).
    pub adaptation_stiffness: f64,
    /// Number of controller ticks with some ẑ_i ≤ 0.
    pub depth_warnings: usize,
    /// Time of the first such tick (s).
    pub first_depth_warning: Option<f64>,
    /// Robust law ([`vs_runtime::controller::Robust`]): ticks where θ̂ was projected to
    /// keep ẑ above `adaptation.z_min`.
    pub depth_projections: usize,
    /// Of those, ticks where the projection could not reach every bound.
    pub depth_projections_infeasible: usize,
    /// Robust law: ticks with the update frozen by `adaptation.dead_zone`.
    pub dead_zone_ticks: usize,
    /// Why and when the run stopped early, if it did.
    pub failure: Option<Failure>,
    /// What the measurement supervisor did: faults, holds, refused frames and every
    /// event ([`vs_runtime::supervisor`], `[faults]`).
    pub supervision: SupervisionSummary,
    /// Offered log rows per stored row: 1, or a power of 2 when a long run made the
    /// bounded log decimate ([`SimLog`]); the log-based figures (time to 1 %, largest
    /// rise of V) are then at that coarser spacing.
    pub log_stride: usize,
    /// Simulated time (s).
    pub sim_seconds: f64,
    /// Wall-clock time of the simulation loop (s).
    pub wall_seconds: f64,
    /// `sim_seconds / wall_seconds`.
    pub sim_seconds_per_wall_second: f64,
    /// The plant's rigid-body dynamics: generated code of a model, or the generic
    /// algorithm (with the reason when a generated model was refused).
    pub dynamics: Dynamics,
}

/// What happened to the measurement along a run (`summary.json`'s `supervision`).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct SupervisionSummary {
    /// The supervisor's oldest usable frame (s).
    pub max_age: f64,
    /// The supervisor's fade time of the image term (s).
    pub ramp: f64,
    /// Frames dropped by `[faults]` (never delivered).
    pub dropped_frames: usize,
    /// Outliers injected by `[faults]`.
    pub outliers_injected: usize,
    /// Exposures the pipeline gave no measurement for (a primitive lost, the feature out
    /// of view), or rejected by the gate.
    pub missing_frames: usize,
    /// Frames rejected by the consistency gate.
    pub rejected_frames: usize,
    /// Frames discarded for arriving after a newer one.
    pub out_of_order_frames: usize,
    /// Number of holds (transitions from acting to holding; the wait for the first
    /// frame counts when there is one).
    pub holds: usize,
    /// Controller ticks held.
    pub held_ticks: usize,
    /// Held time (s): held ticks × controller period.
    pub held_seconds: f64,
    /// Why the robot was held at the end of the run, if it was.
    pub held_at_end: Option<String>,
    /// The events, in time order (at most [`MAX_EVENTS`]).
    pub events: Vec<Event>,
    /// Events beyond [`MAX_EVENTS`], counted but not recorded.
    pub events_not_recorded: usize,
}

impl SupervisionSummary {
    /// The first recorded event of kind `event`.
    pub fn first(&self, event: EventKind) -> Option<&Event> {
        self.events.iter().find(|e| e.event == event)
    }
}

/// Most events a run records ([`SupervisionSummary::events`]); the event buffer is
/// reserved up front so that recording does not allocate.
pub const MAX_EVENTS: usize = 4096;

/// What a measurement event was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The robot starts being held (the condition says why).
    Hold,
    /// The law acts again after a hold.
    Resume,
    /// A frame was dropped (`[faults]`).
    Dropped,
    /// An exposure had no measurement (lost primitive, out of view).
    Missing,
    /// A frame was refused (rejected by the gate, or out of order).
    Refused,
}

/// One measurement event. In `summary.json`:
/// `{"time": 1.02, "event": "hold", "kind": "measurement_lost", "message": "..."}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    /// Simulated time (s): the tick for holds and resumptions, the exposure for frames.
    pub time: f64,
    /// What happened.
    pub event: EventKind,
    /// The condition (for a resumption: the one that caused the hold).
    pub condition: Option<Condition>,
}

impl Serialize for Event {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Event", 4)?;
        st.serialize_field("time", &self.time)?;
        st.serialize_field("event", &self.event)?;
        st.serialize_field("kind", &self.condition.map(|c| c.kind()))?;
        st.serialize_field("message", &self.condition.map(|c| c.to_string()))?;
        st.end()
    }
}

/// Which rigid-body dynamics the simulated plant used. In `summary.json`:
/// `{"kind": "generated", "model": "arm3"}` or `{"kind": "generic", "note": null}`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Dynamics {
    /// Robot-specific generated code (`vs_generated::robots::<model>`), checked against
    /// the generic algorithm when attached.
    Generated {
        /// The generated model's name.
        model: String,
    },
    /// The generic recursive algorithms (RNEA, CRBA, ABA).
    Generic {
        /// Why an available generated model was not used, if one was refused.
        note: Option<String>,
    },
}

impl Default for Dynamics {
    fn default() -> Self {
        Dynamics::Generic { note: None }
    }
}

impl fmt::Display for Dynamics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dynamics::Generated { model } => write!(f, "generated {model}"),
            Dynamics::Generic { note: None } => write!(f, "generic"),
            Dynamics::Generic { note: Some(n) } => write!(f, "generic ({n})"),
        }
    }
}

/// Why a run stopped early: the controller's typed [`Condition`] and when. In
/// `summary.json`: `{"time": 0.006, "kind": "out_of_view", "message": "..."}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Failure {
    /// Simulated time of the failing step (s).
    pub time: f64,
    /// What happened.
    pub condition: Condition,
}

impl Failure {
    /// A stable machine-readable name of the condition (`summary.json`'s `kind`).
    pub fn kind(&self) -> &'static str {
        self.condition.kind()
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at t = {:.3} s: {}", self.time, self.condition)
    }
}

impl Serialize for Failure {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Failure", 3)?;
        st.serialize_field("time", &self.time)?;
        st.serialize_field("kind", self.kind())?;
        st.serialize_field("message", &self.condition.to_string())?;
        st.end()
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The settling band in measurement-noise RMS ([`Summary::settling_band`]): an error
/// within one RMS of the measurement noise cannot be told from zero in a frame. (The
/// true error of the closed loop is the noise filtered by the loop, usually well inside
/// it: on `distance_arm3` with 0.5 px of pixel noise, 0.72 px of noise on y, the true
/// error's RMS over the last quarter is 0.08 px. Three RMS would be 2.15 px there,
/// nearly the whole initial error of 2.33 px: no criterion.)
pub const NOISE_BAND: f64 = 1.0;

/// Run facts that the log does not hold.
#[derive(Clone, Debug, Default)]
pub struct RunFacts {
    /// The true θ (as the log's `theta_err` uses it); empty if unknown.
    pub theta_true: Vec<f64>,
    /// See [`Summary::dynamics`].
    pub dynamics: Dynamics,
    /// See [`Summary::supervision`].
    pub supervision: SupervisionSummary,
    /// Scenario name.
    pub scenario: String,
    /// Feature name.
    pub feature: String,
    /// See [`Summary::adaptation_stiffness`].
    pub adaptation_stiffness: f64,
    /// See [`Summary::history_rank`].
    pub history_rank: usize,
    /// See [`Summary::depth_warnings`].
    pub depth_warnings: usize,
    /// See [`Summary::first_depth_warning`].
    pub first_depth_warning: Option<f64>,
    /// See [`Summary::measurement_noise_rms`] (empty: no noise known).
    pub measurement_noise_rms: Vec<f64>,
    /// See [`Summary::pipeline`].
    pub pipeline: String,
    /// See [`Summary::vision_frames`].
    pub vision_frames: usize,
    /// See [`Summary::latency`].
    pub latency: f64,
    /// How often the robust modifications acted.
    pub robust: vs_runtime::controller::RobustStats,
    /// See [`Summary::failure`].
    pub failure: Option<Failure>,
    /// Simulated time (s).
    pub sim_seconds: f64,
    /// Wall time (s).
    pub wall_seconds: f64,
}

impl Summary {
    /// Computes the summary of a log.
    pub fn from_log(log: &SimLog, facts: RunFacts) -> Self {
        let rows = log.len();
        let (initial, fin) = if rows > 0 {
            (log.max_abs_dy(0), log.max_abs_dy(rows - 1))
        } else {
            (0.0, 0.0)
        };
        let settle = |thr: f64| {
            let mut time_to = None;
            for i in (0..rows).rev() {
                if log.max_abs_dy(i) <= thr {
                    time_to = Some(log.t(i));
                } else {
                    break;
                }
            }
            time_to
        };
        let time_to = settle(0.01 * initial);
        let noise = facts
            .measurement_noise_rms
            .iter()
            .fold(0.0_f64, |a, &b| a.max(b));
        let band = (0.01 * initial).max(NOISE_BAND * noise);
        let time_to_band = settle(band);
        let mut itae = 0.0;
        for i in 1..rows {
            let (t0, t1) = (log.t(i - 1), log.t(i));
            itae += 0.5 * (t1 - t0) * (t0 * log.max_abs_dy(i - 1) + t1 * log.max_abs_dy(i));
        }
        let last = rows - rows.div_ceil(4).min(rows);
        let rms_last = if rows > last {
            ((last..rows).map(|i| log.max_abs_dy(i).powi(2)).sum::<f64>() / (rows - last) as f64)
                .sqrt()
        } else {
            0.0
        };
        let mut max_inc = 0.0_f64;
        let mut theta_max = 0.0_f64;
        for i in 0..rows {
            if i > 0 {
                max_inc = max_inc.max(log.v(i)[0] - log.v(i - 1)[0]);
            }
            theta_max = log.theta(i).iter().fold(theta_max, |a, t| a.max(t.abs()));
        }
        let v0 = if rows > 0 { log.v(0)[0] } else { 0.0 };
        let angle = |i: usize| -> Option<f64> {
            let th = log.theta(i);
            let t = &facts.theta_true;
            let (nt, nh) = (norm(t), norm(th));
            (t.len() == th.len() && rows > 0 && nt > 0.0 && nh > 0.0).then(|| {
                let c = t.iter().zip(th).map(|(a, b)| a * b).sum::<f64>() / (nt * nh);
                c.clamp(-1.0, 1.0).acos()
            })
        };
        let (angle0, angle1) = if rows > 0 {
            (angle(0), angle(rows - 1))
        } else {
            (None, None)
        };
        let converged = facts.failure.is_none()
            && facts.supervision.held_at_end.is_none()
            && time_to_band.is_some()
            && rows > 0;
        Summary {
            scenario: facts.scenario,
            feature: facts.feature,
            dof: log.n,
            theta_dim: log.p,
            converged,
            time_to_1pct: time_to,
            measurement_noise_rms: facts.measurement_noise_rms,
            pipeline: if facts.pipeline.is_empty() {
                "analytic".into()
            } else {
                facts.pipeline
            },
            vision_frames: facts.vision_frames,
            latency: facts.latency,
            settling_band: band,
            time_to_band,
            itae,
            rms_error_last_quarter: rms_last,
            final_abs_error: fin,
            initial_abs_error: initial,
            max_v_increase: max_inc,
            max_v_increase_rel: if v0 > 0.0 { max_inc / v0 } else { 0.0 },
            v_initial: v0,
            v_final: if rows > 0 { log.v(rows - 1)[0] } else { 0.0 },
            theta_error_initial: if rows > 0 { log.theta_err(0) } else { 0.0 },
            theta_error_final: if rows > 0 {
                log.theta_err(rows - 1)
            } else {
                0.0
            },
            theta_angle_initial: angle0,
            theta_angle_final: angle1,
            theta_hat_max_abs: theta_max,
            images_stored: if rows > 0 { log.images(rows - 1) } else { 0 },
            history_rank: facts.history_rank,
            adaptation_stiffness: facts.adaptation_stiffness,
            depth_warnings: facts.depth_warnings,
            first_depth_warning: facts.first_depth_warning,
            depth_projections: facts.robust.projected,
            depth_projections_infeasible: facts.robust.infeasible,
            dead_zone_ticks: facts.robust.dead_zone,
            failure: facts.failure,
            supervision: facts.supervision,
            log_stride: log.stride(),
            dynamics: facts.dynamics,
            sim_seconds: facts.sim_seconds,
            wall_seconds: facts.wall_seconds,
            sim_seconds_per_wall_second: if facts.wall_seconds > 0.0 {
                facts.sim_seconds / facts.wall_seconds
            } else {
                f64::INFINITY
            },
        }
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "scenario {} — feature {} (dim θ = {}) on a {}-DOF robot",
            self.scenario, self.feature, self.theta_dim, self.dof
        )?;
        let band = if self.settling_band > 1.0001 * 0.01 * self.initial_abs_error {
            format!(
                "{:.3e} ({NOISE_BAND} × the measurement noise RMS {:.3e}; 1 % of the initial error is {:.3e})",
                self.settling_band,
                self.measurement_noise_rms.iter().fold(0.0_f64, |a, &b| a.max(b)),
                0.01 * self.initial_abs_error
            )
        } else {
            "1 % of its initial value".to_string()
        };
        match (self.converged, self.time_to_band) {
            (true, Some(t)) => writeln!(
                f,
                "  converged: image error within {band} from t = {t:.3} s"
            )?,
            _ => writeln!(
                f,
                "  NOT converged (image error did not stay within {band})"
            )?,
        }
        writeln!(
            f,
            "  max |Δy|: {:.4e} at t = 0 → {:.4e} at the end",
            self.initial_abs_error, self.final_abs_error
        )?;
        writeln!(
            f,
            "  V: {:.4e} → {:.4e}, largest rise between samples {:.3e} ({:.2e} of V(0))",
            self.v_initial, self.v_final, self.max_v_increase, self.max_v_increase_rel
        )?;
        writeln!(
            f,
            "  ‖θ̂ − θ‖: {:.4e} → {:.4e}; max |θ̂_k| {:.3e}; {} stored images identifying {} of {} θ directions; T·λmax(Γ⁻¹P) = {:.3}",
            self.theta_error_initial,
            self.theta_error_final,
            self.theta_hat_max_abs,
            self.images_stored,
            self.history_rank,
            self.theta_dim,
            self.adaptation_stiffness
        )?;
        if let (Some(a0), Some(a1)) = (self.theta_angle_initial, self.theta_angle_final) {
            writeln!(
                f,
                "  angle between θ̂ and θ: {:.4e}° → {:.4e}°",
                a0.to_degrees(),
                a1.to_degrees()
            )?;
        }
        if self.depth_warnings > 0 {
            writeln!(
                f,
                "  warning: ẑ ≤ 0 at {} ticks (first at t = {:.3} s)",
                self.depth_warnings,
                self.first_depth_warning.unwrap_or(f64::NAN)
            )?;
        }
        if self.depth_projections > 0 || self.dead_zone_ticks > 0 {
            writeln!(
                f,
                "  robust law: θ̂ projected to keep ẑ ≥ z_min at {} ticks ({} infeasible); update frozen by the dead zone at {} ticks",
                self.depth_projections, self.depth_projections_infeasible, self.dead_zone_ticks
            )?;
        }
        if let Some(fail) = &self.failure {
            writeln!(f, "  FAILURE {fail}")?;
        }
        if self.log_stride > 1 {
            writeln!(
                f,
                "  log decimated to every {}th sample (bounded log memory)",
                self.log_stride
            )?;
        }
        write!(
            f,
            "  simulated {:.2} s in {:.3} s wall ({:.0} sim s / wall s)",
            self.sim_seconds, self.wall_seconds, self.sim_seconds_per_wall_second
        )?;
        write!(f, "\n  dynamics: {}", self.dynamics)?;
        if self.pipeline != "analytic" {
            write!(
                f,
                "\n  measured in images: {} frames rendered, detected and tracked",
                self.vision_frames
            )?;
        }
        let sv = &self.supervision;
        if sv.holds > 0 || sv.missing_frames + sv.dropped_frames + sv.out_of_order_frames > 0 {
            write!(
                f,
                "\n  measurement: {} dropped, {} missing, {} rejected, {} out of order; held {} \
                 time(s), {:.3} s in all{}",
                sv.dropped_frames,
                sv.missing_frames,
                sv.rejected_frames,
                sv.out_of_order_frames,
                sv.holds,
                sv.held_seconds,
                match &sv.held_at_end {
                    Some(k) => format!(" (held at the end: {k})"),
                    None => String::new(),
                }
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_statistics() {
        let mut log = SimLog::new(vec!["j".into()], vec!["a".into()], 1, 10);
        let dys = [1.0, 0.5, 0.005, 0.02, 0.009, 0.001];
        let vs = [4.0, 3.0, 3.5, 2.0, 1.0, 1.2];
        for (i, (dy, v)) in dys.iter().zip(&vs).enumerate() {
            log.push(
                i as f64 * 0.1,
                &[0.0],
                &[0.0],
                &[0.0],
                &[*dy],
                &[*dy],
                &[-3.0],
                0.1,
                [*v, 0.0, 0.0, 0.0],
                i,
                [1.0, 0.0],
            );
        }
        let s = Summary::from_log(
            &log,
            RunFacts {
                wall_seconds: 1.0,
                sim_seconds: 0.5,
                dynamics: Dynamics::Generated {
                    model: "arm3".into(),
                },
                theta_true: vec![2.0],
                ..Default::default()
            },
        );
        assert_eq!(s.dynamics.to_string(), "generated arm3");
        let js = serde_json::to_value(&s).unwrap();
        assert_eq!(js["dynamics"]["kind"], "generated");
        assert_eq!(js["dynamics"]["model"], "arm3");
        assert!(js["failure"].is_null());
        let fail = Failure {
            time: 0.25,
            condition: Condition::NonFiniteInput,
        };
        let js = serde_json::to_value(fail).unwrap();
        assert_eq!(js["kind"], "non_finite_input");
        assert_eq!(js["time"], 0.25);
        assert!(js["message"].as_str().unwrap().contains("non-finite"));
        // θ̂ = −3 against θ = 2: opposite directions, angle π
        let pi = std::f64::consts::PI;
        assert!((s.theta_angle_final.unwrap() - pi).abs() < 1e-12);
        assert!(s.converged);
        assert_eq!(s.time_to_1pct, Some(0.4));
        assert_eq!(s.final_abs_error, 0.001);
        assert!((s.max_v_increase - 0.5).abs() < 1e-12);
        assert_eq!(s.theta_hat_max_abs, 3.0);
        assert_eq!(s.images_stored, 5);
        let mut csv = Vec::new();
        log.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert!(text.starts_with(
            "t,q.j,qd.j,tau.j,y0,dy0,theta.a,theta_err,V,V_kin,V_img,V_par,max_abs_dy,images,beta,frame_age\n"
        ));
        assert_eq!(text.lines().count(), 7);
        // no noise: the band is 1 %, settling as to 1 %
        assert_eq!(s.settling_band, 0.01);
        assert_eq!(s.time_to_band, s.time_to_1pct);
        // ITAE by trapezoids of t·|Δy| at t = 0, 0.1, …, 0.5
        let f: Vec<f64> = dys
            .iter()
            .enumerate()
            .map(|(i, d)| 0.1 * i as f64 * d)
            .collect();
        let itae: f64 = f.windows(2).map(|w| 0.05 * (w[0] + w[1])).sum();
        assert!((s.itae - itae).abs() < 1e-15, "{} vs {itae}", s.itae);
        // last quarter: the last 2 of 6 rows (ceil 6/4)
        let rms = ((0.009_f64.powi(2) + 0.001_f64.powi(2)) / 2.0).sqrt();
        assert!((s.rms_error_last_quarter - rms).abs() < 1e-15);

        // noise of 0.03 RMS on y: the band widens to it, and the run settles into it at
        // t = 0.2 although it never stays below 1 %
        let mut noisy = log.clone();
        noisy.push(
            0.6,
            &[0.0],
            &[0.0],
            &[0.0],
            &[0.02],
            &[0.02],
            &[-3.0],
            0.1,
            [1.0, 0.0, 0.0, 0.0],
            6,
            [1.0, 0.0],
        );
        let facts = |noise: Vec<f64>| RunFacts {
            measurement_noise_rms: noise,
            ..Default::default()
        };
        let quiet = Summary::from_log(&noisy, facts(vec![]));
        assert!(!quiet.converged && quiet.time_to_1pct.is_none());
        let s = Summary::from_log(&noisy, facts(vec![0.01, 0.03]));
        assert_eq!(s.settling_band, 0.03);
        assert_eq!(s.time_to_band, Some(0.2));
        assert!(s.converged);
        assert!(
            s.to_string()
                .contains("within 3.000e-2 (1 × the measurement noise RMS"),
            "{s}"
        );
    }

    fn push_t(log: &mut SimLog, t: f64) {
        log.push(
            t,
            &[t],
            &[0.0],
            &[0.0],
            &[t],
            &[t],
            &[0.0],
            0.0,
            [t, 0.0, 0.0, 0.0],
            0,
            [1.0, 0.0],
        );
    }

    /// A log offered far more rows than its budget keeps a uniformly spaced subset in
    /// the memory reserved up front, with the latest row always last.
    #[test]
    fn a_long_run_decimates_in_bounded_memory() {
        let width = 1 + 3 + 2 + 1 + TAIL.len();
        let mut log = SimLog::with_budget(
            vec!["j".into()],
            vec!["a".into()],
            1,
            1_000_000,
            100 * width * 8,
        );
        assert_eq!(log.max_rows(), 100);
        let reserved = log.reserved_bytes();
        assert!(reserved <= 101 * width * 8, "{reserved}");
        for k in 0..10_000 {
            push_t(&mut log, k as f64);
            assert!(log.len() <= 101, "{k}: {}", log.len());
            assert_eq!(log.t(log.len() - 1), k as f64, "the latest row is last");
        }
        assert_eq!(log.reserved_bytes(), reserved, "no reallocation");
        // 10 000 rows into 100: stride 128 (10 000 / 128 = 78.1 rows on the stride)
        assert_eq!(log.stride(), 128);
        for i in 0..log.len() - 1 {
            assert_eq!(log.t(i), (i * 128) as f64, "uniform spacing");
        }
        assert_eq!(log.len(), 79 + 1);
        let s = Summary::from_log(&log, RunFacts::default());
        assert_eq!(s.log_stride, 128);
        assert!(s.to_string().contains("decimated to every 128th"), "{s}");
    }

    /// Column names with commas or quotes are quoted in log.csv.
    #[test]
    fn csv_quotes_odd_column_names() {
        let mut log = SimLog::new(vec!["elbow, left".into()], vec!["a\"b".into()], 1, 2);
        push_t(&mut log, 0.5);
        let mut csv = Vec::new();
        log.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert!(
            text.starts_with("t,\"q.elbow, left\",\"qd.elbow, left\",\"tau.elbow, left\",y0,dy0,\"theta.a\"\"b\","),
            "{text}"
        );
        assert!(
            text.lines()
                .nth(1)
                .unwrap()
                .starts_with("0.5,0.5,0,0,0.5,0.5,0,"),
            "{text}"
        );
    }
}
