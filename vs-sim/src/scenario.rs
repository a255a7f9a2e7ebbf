//! Scenarios: a simulation described in a TOML file, and the generic runner.
//!
//! A scenario names the robot (URDF, camera frame and mount, initial state), the camera
//! (intrinsics, image size, rate, noise), the feature (its true geometry and the initial
//! estimate λ̂(0)), the desired image (given directly or as the image seen at a joint
//! configuration), the gains, the image-history policy and the timings. Every table
//! rejects unknown fields; errors name the file, the field and (for syntax and type
//! errors) the line and column. Paths are relative to the scenario file.
//!
//! ```toml
//! name = "example"                 # optional, default: the file stem
//! description = "free text"        # optional
//!
//! [robot]
//! urdf = "../reference/robots/arm3.urdf"
//! camera_frame = "camera"          # default "camera"
//! camera_offset = { xyz = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }  # optional extra mount (m, rad)
//! q0 = [0.1, 0.5, 0.9]             # rad, one per joint
//! qd0 = [0.0, 0.0, 0.0]            # optional, rad/s
//! armature = 0.1                   # optional, kg·m² (kg): reflected rotor inertia, a
//!                                  # number (every joint) or one per joint; default 0
//! locked_joints = { finger = 0.02 } # optional: joints fixed at a position (rad / m),
//!                                  # their subtrees merged into the parent body
//!
//! [camera]
//! fu = 800.0                       # pixels
//! fv = 800.0
//! u0 = 320.0
//! v0 = 240.0
//! skew = 0.0                       # optional
//! width = 640                      # pixels
//! height = 480
//! rate = 100.0                     # frames per second
//! min_depth = 0.05                 # optional, m (default 0.01)
//! noise_std = 0.0                  # optional, pixel noise std (px; on y for line/direction features)
//! seed = 1                         # optional
//!
//! [feature]
//! name = "angle"                   # a built-in feature ...
//! # file = "my_feature.vs"         # ... or a feature definition (relative to this file)
//! truth = { u1 = [1.0, 0.0, 0.0], u2 = [0.0, 0.0, 1.0] }     # true λ, by parameter
//! initial = { u1 = [0.6, 0.6, 0.6], u2 = [0.8, 0.6, 0.1] }   # λ̂(0)
//! # a line parameter is 6 Plücker numbers [u; m] or { point = [..], direction = [..] }
//!
//! [desired]
//! q = [0.0, 0.6, 1.1]              # the image seen at this configuration ...
//! # y = [0.5]                      # ... or the feature value itself
//!
//! [gains]                          # each a number (all rows) or a list
//! k1 = 20.0                        # N·m·s/rad, one per joint
//! b = 10.0                         # one per feature row
//! k3 = 1.0                         # one per feature row
//! gamma = 5.0                      # one per θ component
//!
//! [adaptation]                     # optional
//! policy = "novelty"               # "novelty" (default), "first_distinct" or "none"
//! capacity = 30                    # stored images at most
//! min_gain = 1.5                   # novelty: smallest information gain (nats)
//! regularization = 1e-3            # novelty: relative ε
//! min_translation = 0.01           # first_distinct: m
//! min_rotation = 0.02              # first_distinct: rad
//! min_dy = 1e300                   # first_distinct: feature units
//!
//! [timing]
//! dt = 0.001                       # integration step (s)
//! controller_period = 0.027        # s, multiple of dt
//! duration = 10.0                  # s
//! log_period = 0.01                # optional, s, multiple of dt (default ≈ 10 ms)
//!
//! [vision]                         # optional
//! pipeline = "analytic"            # or "image": rendered, detected, tracked frames
//! latency = 0.0                    # s between exposure and the controller
//!
//! [faults]                         # optional: seeded faults, supervisor (crate::faults)
//! drop_probability = 0.0
//! ```

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use std::sync::Arc;

use crate::log::{SimLog, Summary};
use crate::sim::{SimConfig, Simulation};
use vs_runtime::camera::{Camera, Intrinsics};
use vs_runtime::controller::{camera_rt, Controller, Gains};
use vs_runtime::feature::{FeatureInfo, FeatureModel, ParamInfo, ParamKind};
use vs_runtime::history::SelectionPolicy;
use vs_runtime::robot::{GeneratedModel, Robot, RobotError, UrdfOptions};
use vs_runtime::supervisor::SupervisorConfig;

/// The whole scenario file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name (default: the file stem).
    pub name: Option<String>,
    /// Free text.
    pub description: Option<String>,
    /// `[robot]`.
    pub robot: RobotSpec,
    /// `[camera]`.
    pub camera: CameraSpec,
    /// `[feature]`.
    pub feature: FeatureSpec,
    /// `[desired]`.
    pub desired: DesiredSpec,
    /// `[gains]`.
    pub gains: GainsSpec,
    /// `[adaptation]`.
    #[serde(default)]
    pub adaptation: AdaptationSpec,
    /// `[timing]`.
    pub timing: TimingSpec,
    /// `[scene]`: what camera images of the scenario show (`vs_vision::scene::SceneSpec`);
    /// without it, the feature's default scene.
    pub scene: Option<vs_vision::scene::SceneSpec>,
    /// `[vision]`: how the camera measures y.
    #[serde(default)]
    pub vision: VisionSpec,
    /// `[faults]`: seeded camera faults and the measurement supervisor's settings
    /// ([`crate::faults`]).
    pub faults: Option<crate::faults::FaultSpec>,
}

/// `[vision]`: `pipeline = "analytic"` (the default: the model's y plus `camera.noise_std`)
/// or `"image"` (each frame rendered, its primitives detected and tracked, y from them by
/// the feature's generated `from_image`: `vs_vision`), with the rendering settings.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VisionSpec {
    /// `"analytic"` or `"image"`.
    #[serde(default = "default_pipeline")]
    pub pipeline: Pipeline,
    /// Sensor noise of the rendered images (grey levels).
    #[serde(default)]
    pub noise: f64,
    /// Gaussian blur of the optics (px).
    #[serde(default)]
    pub blur: f64,
    /// Tracking gate: how far (px) a dot may move from its prediction between two frames;
    /// lines half of it and 0.2 rad.
    #[serde(default = "default_gate")]
    pub gate: f64,
    /// Processing latency between exposure and the controller seeing the frame (s), for
    /// either pipeline: the frame arrives at the first step at or after exposure +
    /// latency, with its exposure time and pose; until the first one arrives the
    /// controller holds the robot (gravity compensation and damping, no adaptation).
    #[serde(default)]
    pub latency: f64,
}

/// How the camera measures y.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Pipeline {
    /// The model's y of the true geometry, plus `camera.noise_std`.
    Analytic,
    /// Rendered, detected and tracked images.
    Image,
}

fn default_pipeline() -> Pipeline {
    Pipeline::Analytic
}
fn default_gate() -> f64 {
    80.0
}

impl Default for VisionSpec {
    fn default() -> Self {
        VisionSpec {
            pipeline: default_pipeline(),
            noise: 0.0,
            blur: 0.0,
            gate: default_gate(),
            latency: 0.0,
        }
    }
}

/// `[robot]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// URDF path, relative to the scenario file.
    pub urdf: PathBuf,
    /// Camera link name.
    #[serde(default = "default_camera_frame")]
    pub camera_frame: String,
    /// Extra fixed camera mount after the camera link.
    pub camera_offset: Option<OffsetSpec>,
    /// Initial joint positions (rad / m).
    pub q0: Vec<f64>,
    /// Initial joint velocities (rad/s / m/s), default zero.
    pub qd0: Option<Vec<f64>>,
    /// Gravity in the base frame (m/s²), default `[0, 0, -9.81]`.
    pub gravity: Option<[f64; 3]>,
    /// Joint armature, the reflected inertia of each joint's rotor and gearing (kg·m² /
    /// kg; [`Robot::set_armature`]): one number for every joint or one per joint.
    /// Default zero (the bare URDF model).
    pub armature: Option<Scalars>,
    /// Joints locked at fixed positions (rad / m), by URDF joint name: a locked joint's
    /// subtree becomes part of its parent's rigid body ([`UrdfOptions::locked_joints`]),
    /// e.g. the Panda's fingers, `{ panda_finger_joint1 = 0.02, panda_finger_joint2 = 0.02 }`.
    #[serde(default)]
    pub locked_joints: BTreeMap<String, f64>,
}

fn default_camera_frame() -> String {
    "camera".to_string()
}

/// A fixed transform: translation (m) and URDF roll-pitch-yaw (rad).
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetSpec {
    /// Translation (m).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (rad), `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// `[camera]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Focal length u (pixels).
    pub fu: f64,
    /// Focal length v (pixels).
    pub fv: f64,
    /// Principal point u (pixels).
    pub u0: f64,
    /// Principal point v (pixels).
    pub v0: f64,
    /// Skew (pixels).
    #[serde(default)]
    pub skew: f64,
    /// Image width (pixels).
    pub width: f64,
    /// Image height (pixels).
    pub height: f64,
    /// Frames per second.
    pub rate: f64,
    /// Smallest admissible point depth (m).
    #[serde(default = "default_min_depth")]
    pub min_depth: f64,
    /// Pixel noise std (pixels; on y, in feature units, for features without points).
    #[serde(default)]
    pub noise_std: f64,
    /// Noise seed.
    #[serde(default)]
    pub seed: u64,
}

fn default_min_depth() -> f64 {
    0.01
}

/// `[feature]`: exactly one of `name` (a built-in) and `file` (a `.vs` definition).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureSpec {
    /// Built-in feature name.
    pub name: Option<String>,
    /// A feature definition (`.vs`), relative to the scenario file.
    pub file: Option<PathBuf>,
    /// True λ by parameter name.
    pub truth: BTreeMap<String, ParamValue>,
    /// Initial estimate λ̂(0) by parameter name.
    pub initial: BTreeMap<String, ParamValue>,
}

/// `[desired]`: exactly one of `y`, `q`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesiredSpec {
    /// Desired feature value.
    pub y: Option<Vec<f64>>,
    /// Joint configuration whose image is the desired one.
    pub q: Option<Vec<f64>>,
}

/// `[gains]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    /// K1, one per joint (N·m·s/rad).
    pub k1: Scalars,
    /// B, one per feature row.
    pub b: Scalars,
    /// K3, one per feature row.
    pub k3: Scalars,
    /// Γ, one per θ component.
    pub gamma: Scalars,
}

/// Image-history selection.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PolicyName {
    /// [`SelectionPolicy::Novelty`].
    Novelty,
    /// [`SelectionPolicy::FirstDistinct`].
    FirstDistinct,
    /// [`SelectionPolicy::None`].
    None,
}

/// `[adaptation]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptationSpec {
    /// Policy.
    #[serde(default = "default_policy")]
    pub policy: PolicyName,
    /// Largest number of stored images.
    #[serde(default = "default_capacity")]
    pub capacity: usize,
    /// Novelty: smallest information gain (nats).
    #[serde(default = "default_min_gain")]
    pub min_gain: f64,
    /// Novelty: relative regularization.
    #[serde(default = "default_regularization")]
    pub regularization: f64,
    /// FirstDistinct: m.
    #[serde(default = "default_min_translation")]
    pub min_translation: f64,
    /// FirstDistinct: rad.
    #[serde(default = "default_min_rotation")]
    pub min_rotation: f64,
    /// FirstDistinct: feature units.
    #[serde(default = "default_min_dy")]
    pub min_dy: f64,
    /// Robust law: lower bounds of the true generalized depths (ẑ units; a number or one
    /// per row): θ̂ is projected to keep every ẑ above them
    /// (`vs_runtime::controller::Robust`). Absent: no projection.
    #[serde(default)]
    pub z_min: Option<Scalars>,
    /// Robust law: dead zone of the image error (feature units): the update is frozen
    /// while `max_i |Δy_i|` is within it. 0: none.
    #[serde(default)]
    pub dead_zone: f64,
    /// Robust law: σ-modification rate (1/s): a leakage `−σ (θ̂ − θ̂(0))` in the
    /// adaptive law. 0: none.
    #[serde(default)]
    pub sigma: f64,
}

fn default_policy() -> PolicyName {
    PolicyName::Novelty
}
fn default_capacity() -> usize {
    30
}
fn default_min_gain() -> f64 {
    1.5
}
fn default_regularization() -> f64 {
    1e-3
}
fn default_min_translation() -> f64 {
    0.01
}
fn default_min_rotation() -> f64 {
    0.02
}
fn default_min_dy() -> f64 {
    f64::INFINITY
}

impl Default for AdaptationSpec {
    fn default() -> Self {
        Self {
            policy: default_policy(),
            capacity: default_capacity(),
            z_min: None,
            dead_zone: 0.0,
            sigma: 0.0,
            min_gain: default_min_gain(),
            regularization: default_regularization(),
            min_translation: default_min_translation(),
            min_rotation: default_min_rotation(),
            min_dy: default_min_dy(),
        }
    }
}

/// `[timing]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSpec {
    /// Integration step (s).
    pub dt: f64,
    /// Controller period (s).
    pub controller_period: f64,
    /// Duration (s).
    pub duration: f64,
    /// Log period (s).
    pub log_period: Option<f64>,
}

/// A number or a list of numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalars(pub Vec<f64>);

impl Scalars {
    /// Expands to `n` values: a single number is repeated.
    fn expand(&self, n: usize, field: &str, what: &str) -> Result<Vec<f64>, String> {
        match self.0.len() {
            1 => Ok(vec![self.0[0]; n]),
            k if k == n => Ok(self.0.clone()),
            k => Err(format!(
                "{field}: expected one number or {n} numbers ({what}), got {k}"
            )),
        }
    }
}

impl<'de> Deserialize<'de> for Scalars {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Scalars;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a list of numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Scalars, E> {
                Ok(Scalars(vec![v]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Scalars, E> {
                Ok(Scalars(vec![v as f64]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scalars, E> {
                Ok(Scalars(vec![v as f64]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Scalars, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    out.push(x);
                }
                Ok(Scalars(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// A parameter value: its λ components, or for a line a point and a direction.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// The components in λ's order (3 for a point or direction, 6 Plücker `[u; m]` for a line).
    Components(Vec<f64>),
    /// A line through `point` (m) along `direction` (normalized): `[u; p × u]`.
    Line {
        /// A point of the line (m, base frame).
        point: [f64; 3],
        /// Its direction (normalized on use).
        direction: [f64; 3],
    },
}

impl<'de> Deserialize<'de> for ParamValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ParamValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a list of numbers, or a table { point = [x, y, z], direction = [x, y, z] } for a line")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ParamValue, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    out.push(x);
                }
                Ok(ParamValue::Components(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ParamValue, A::Error> {
                let (mut point, mut direction) = (None, None);
                while let Some(k) = map.next_key::<String>()? {
                    match k.as_str() {
                        "point" => point = Some(map.next_value::<[f64; 3]>()?),
                        "direction" => direction = Some(map.next_value::<[f64; 3]>()?),
                        other => {
                            return Err(de::Error::unknown_field(other, &["point", "direction"]))
                        }
                    }
                }
                Ok(ParamValue::Line {
                    point: point.ok_or_else(|| de::Error::missing_field("point"))?,
                    direction: direction.ok_or_else(|| de::Error::missing_field("direction"))?,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// Where a scenario's feature comes from ([`Scenario::feature_source`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FeatureSource {
    /// A built-in feature, by name.
    Builtin(String),
    /// A feature definition file (path resolved against the scenario's directory).
    File(PathBuf),
}

/// An error in a scenario: the file and what is wrong (naming the field).
#[derive(Debug)]
pub struct ScenarioError {
    /// The scenario file.
    pub path: PathBuf,
    /// The message (TOML errors keep their line and column).
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for ScenarioError {}

/// A loaded scenario: the parsed file, its path and the resolved URDF path.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// The scenario file.
    pub path: PathBuf,
    /// The parsed file (public so that sweeps can override gains).
    pub file: ScenarioFile,
}

impl Scenario {
    /// Reads and parses a scenario file.
    ///
    /// # Errors
    /// I/O and TOML errors (with line and column), prefixed by the path.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|e| ScenarioError {
            path: path.clone(),
            message: format!("cannot read the scenario: {e}"),
        })?;
        Self::from_str(&text, path)
    }

    /// Parses scenario text; `path` names it in errors and anchors relative paths.
    ///
    /// # Errors
    /// TOML errors (with line and column), prefixed by the path.
    pub fn from_str(text: &str, path: PathBuf) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError {
            path: path.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let name = file.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        });
        Ok(Self { name, path, file })
    }

    fn err(&self, message: impl Into<String>) -> ScenarioError {
        ScenarioError {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// The URDF path, resolved against the scenario file's directory.
    pub fn urdf_path(&self) -> PathBuf {
        let base = self.path.parent().unwrap_or(Path::new("."));
        base.join(&self.file.robot.urdf)
    }

    /// Where the feature comes from: `[feature] name` or `file` (resolved against the
    /// scenario file's directory).
    ///
    /// # Errors
    /// Both or neither given (naming the fields).
    pub fn feature_source(&self) -> Result<FeatureSource, ScenarioError> {
        let f = &self.file.feature;
        match (&f.name, &f.file) {
            (Some(_), Some(_)) => Err(self.err(
                "feature: give either `name` (a built-in feature) or `file` (a .vs definition), not both",
            )),
            (None, None) => Err(self.err(
                "feature: missing `name` (a built-in feature, `vs list` lists them) or `file` (a .vs definition, relative to the scenario)",
            )),
            (Some(n), None) => Ok(FeatureSource::Builtin(n.clone())),
            (None, Some(p)) => {
                let base = self.path.parent().unwrap_or(Path::new("."));
                Ok(FeatureSource::File(base.join(p)))
            }
        }
    }

    /// A short name of the feature for messages: the built-in name or the file's path
    /// as written in the scenario.
    pub fn feature_label(&self) -> String {
        let f = &self.file.feature;
        match (&f.name, &f.file) {
            (Some(n), _) => n.clone(),
            (None, Some(p)) => p.display().to_string(),
            (None, None) => "?".to_string(),
        }
    }

    /// Number of moving joints on the chain to the camera frame.
    ///
    /// # Errors
    /// The URDF cannot be read or has no such chain (message names `robot.urdf`).
    pub fn robot_dof(&self) -> Result<usize, ScenarioError> {
        match Robot::<0>::from_urdf_file_with_options(
            self.urdf_path(),
            &self.file.robot.camera_frame,
            &self.urdf_options(),
        ) {
            Ok(_) => Ok(0),
            Err(e) => match e.cause() {
                RobotError::DofMismatch { found, .. } => Ok(*found),
                _ => Err(self.err(format!("robot.urdf: {e}"))),
            },
        }
    }

    /// The URDF options of `[robot]` (locked joints).
    fn urdf_options(&self) -> UrdfOptions {
        UrdfOptions {
            locked_joints: self.file.robot.locked_joints.clone(),
        }
    }

    fn robot<const N: usize>(&self) -> Result<Robot<N>, ScenarioError> {
        let spec = &self.file.robot;
        let mut robot = Robot::<N>::from_urdf_file_with_options(
            self.urdf_path(),
            &spec.camera_frame,
            &self.urdf_options(),
        )
        .map_err(|e| self.err(format!("robot.urdf: {e}")))?;
        if let Some(off) = spec.camera_offset {
            let [r, p, y] = off.rpy;
            let iso = Isometry3::from_parts(
                Translation3::new(off.xyz[0], off.xyz[1], off.xyz[2]),
                UnitQuaternion::from_euler_angles(r, p, y),
            );
            robot.set_camera_offset(iso);
        }
        if let Some(g) = spec.gravity {
            robot.set_gravity(g.into());
        }
        if let Some(a) = &spec.armature {
            let v = a
                .expand(N, "robot.armature", "one per joint")
                .map_err(|e| self.err(e))?;
            robot
                .set_armature(std::array::from_fn(|k| v[k]))
                .map_err(|e| self.err(format!("robot.armature: {e}")))?;
        }
        Ok(robot)
    }

    fn joint_vec<const N: usize>(
        &self,
        field: &str,
        v: &[f64],
        names: &[String],
    ) -> Result<SVector<f64, N>, ScenarioError> {
        if v.len() != N {
            return Err(self.err(format!(
                "{field}: expected {N} values (one per joint: {}), got {}",
                names.join(", "),
                v.len()
            )));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(self.err(format!("{field}[{i}]: not a finite number")));
        }
        Ok(SVector::from_column_slice(v))
    }

    /// λ from a `truth` / `initial` table, by the feature's parameters (in λ's order,
    /// component names from its λ names `param.component`), each checked as a value of
    /// its kind (see [`check_param`]).
    fn lambda(
        &self,
        field: &str,
        table: &BTreeMap<String, ParamValue>,
        info: &FeatureInfo,
    ) -> Result<Vec<f64>, ScenarioError> {
        let comps_of = |par: &ParamInfo| -> Vec<&str> {
            info.lambda_names[par.offset..par.offset + par.len]
                .iter()
                .map(|n| n.split_once('.').map_or(n.as_str(), |(_, c)| c))
                .collect()
        };
        let listing = info
            .params
            .iter()
            .map(|p| format!("{} ({} numbers: {})", p.name, p.len, comps_of(p).join(", ")))
            .collect::<Vec<_>>()
            .join("; ");
        for key in table.keys() {
            if !info.params.iter().any(|p| &p.name == key) {
                return Err(self.err(format!(
                    "{field}.{key}: `{}` has no parameter `{key}`; its parameters are {listing}",
                    self.feature_label()
                )));
            }
        }
        let mut out = vec![0.0; info.l];
        for par in &info.params {
            let p = &par.name;
            let comps = comps_of(par);
            let Some(v) = table.get(p) else {
                return Err(self.err(format!("{field}: missing parameter `{p}` ({listing})")));
            };
            let vals: Vec<f64> = match v {
                ParamValue::Components(c) => c.clone(),
                ParamValue::Line { point, direction } => {
                    if par.kind != ParamKind::Line {
                        return Err(self.err(format!(
                            "{field}.{p}: a {{ point, direction }} table is only for line parameters; `{p}` is a {}: give {} numbers ({})",
                            par.kind.name(),
                            comps.len(),
                            comps.join(", ")
                        )));
                    }
                    if let Some(i) = point.iter().chain(direction).position(|x| !x.is_finite()) {
                        let (what, k) = if i < 3 {
                            ("point", i)
                        } else {
                            ("direction", i - 3)
                        };
                        return Err(
                            self.err(format!("{field}.{p}.{what}[{k}]: not a finite number"))
                        );
                    }
                    let n =
                        (direction[0].powi(2) + direction[1].powi(2) + direction[2].powi(2)).sqrt();
                    if !(n > 0.0) {
                        return Err(
                            self.err(format!("{field}.{p}.direction: must be a non-zero vector"))
                        );
                    }
                    let u = direction.map(|d| d / n);
                    let m = [
                        point[1] * u[2] - point[2] * u[1],
                        point[2] * u[0] - point[0] * u[2],
                        point[0] * u[1] - point[1] * u[0],
                    ];
                    vec![u[0], u[1], u[2], m[0], m[1], m[2]]
                }
            };
            if vals.len() != comps.len() {
                return Err(self.err(format!(
                    "{field}.{p}: expected {} numbers ({}), got {}",
                    comps.len(),
                    comps.join(", "),
                    vals.len()
                )));
            }
            check_param(par.kind, &vals).map_err(|e| self.err(format!("{field}.{p}: {e}")))?;
            out[par.offset..par.offset + vals.len()].copy_from_slice(&vals);
        }
        Ok(out)
    }

    /// Assumption 2 of the paper (z > 0) for the true geometry at a configuration.
    fn check_depth(&self, field: &str, z: &[f64]) -> Result<(), ScenarioError> {
        match z.iter().position(|z| !(*z > 0.0)) {
            None => Ok(()),
            Some(i) => Err(self.err(format!(
                "feature.truth: at {field} the true generalized depth z[{i}] = {:.4e} is not positive \
                 (Assumption 2 of the paper; the controller would push the image away from the goal). \
                 For a homogeneous feature such as `line`, whose z changes sign with the orientation \
                 of the line, reverse the line's direction",
                z[i]
            ))),
        }
    }

    /// Builds the simulation of `feature` (the scenario's feature: the caller resolves
    /// [`Scenario::feature_source`]) on a robot with `N` joints (the caller dispatches on
    /// [`Scenario::robot_dof`]).
    ///
    /// ```
    /// use vs_sim::scenario::Scenario;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/point_arm3.toml");
    /// let mut scn = Scenario::load(path).unwrap();
    /// scn.file.timing.duration = 0.5;
    /// // a compiled feature (or `vs_load::LoadedFeature` for a .vs file at run time)
    /// let feature = vs_generated::model("point").unwrap();
    /// let mut sim = scn.build::<3>(feature).unwrap();
    /// let summary = sim.run(&scn.name, |_, _| {});
    /// assert!(summary.failure.is_none());
    /// assert!(sim.log().len() > 10);
    /// ```
    ///
    /// # Errors
    /// Any inconsistency, naming the field.
    pub fn build<const N: usize>(
        &self,
        feature: Arc<dyn FeatureModel>,
    ) -> Result<Simulation<N>, ScenarioError> {
        self.build_with_models(feature, &[])
    }

    /// As [`Scenario::build`], with robot-specific generated dynamics: the model of
    /// `models` made for the scenario's URDF (robot name and camera frame, e.g.
    /// `vs_generated::robots::models::<N>()`) is attached to the robot (plant and
    /// controller) after [`Robot::attach_generated`]'s numerical check. A model that
    /// fails the check (edited URDF, other gravity) is not used: the generic algorithms
    /// run and [`Simulation::dynamics`] says why.
    ///
    /// # Errors
    /// As [`Scenario::build`].
    pub fn build_with_models<const N: usize>(
        &self,
        feature: Arc<dyn FeatureModel>,
        models: &[GeneratedModel<N>],
    ) -> Result<Simulation<N>, ScenarioError> {
        let f = &self.file;
        let info = feature.info().clone();
        let (m, p) = (info.m, info.p);
        if let Some(name) = &f.feature.name {
            if *name != info.name {
                return Err(self.err(format!(
                    "feature.name: `{name}` dispatched to `{}`",
                    info.name
                )));
            }
        }
        if m > N {
            return Err(self.err(format!(
                "feature: `{}` has m = {m} image rows but the robot has only {N} joints; the \
                 controller needs m ≤ n (Theorem 1): use a robot with more joints or a smaller feature",
                info.name
            )));
        }
        let mut robot = self.robot::<N>()?;
        let refused = robot.attach_matching(models).err();
        let names = robot.joint_names().to_vec();
        let q0 = self.joint_vec::<N>("robot.q0", &f.robot.q0, &names)?;
        let qd0 = match &f.robot.qd0 {
            Some(v) => self.joint_vec::<N>("robot.qd0", v, &names)?,
            None => SVector::zeros(),
        };

        // Camera.
        let c = &f.camera;
        for (name, v) in [
            ("camera.fu", c.fu),
            ("camera.fv", c.fv),
            ("camera.width", c.width),
            ("camera.height", c.height),
            ("camera.rate", c.rate),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(self.err(format!("{name}: must be a positive number, got {v}")));
            }
        }
        if !(c.noise_std >= 0.0 && c.noise_std.is_finite()) {
            return Err(self.err(format!(
                "camera.noise_std: must be ≥ 0, got {}",
                c.noise_std
            )));
        }
        if !(c.min_depth.is_finite()) {
            return Err(self.err("camera.min_depth: must be a finite number of metres"));
        }
        let intr = Intrinsics {
            fu: c.fu,
            fv: c.fv,
            u0: c.u0,
            v0: c.v0,
            skew: c.skew,
        };
        let camera = Camera::new(
            intr,
            c.width,
            c.height,
            c.rate,
            c.min_depth,
            c.noise_std,
            c.seed,
        );

        // Feature geometry.
        let lambda = self.lambda("feature.truth", &f.feature.truth, &info)?;
        let lambda_hat = self.lambda("feature.initial", &f.feature.initial, &info)?;

        // Desired image.
        let y_d: Vec<f64> = match (&f.desired.y, &f.desired.q) {
            (Some(_), Some(_)) => return Err(self.err("desired: give either `y` or `q`, not both")),
            (None, None) => return Err(self.err("desired: missing `y` (the desired feature value) or `q` (a joint configuration whose image is the desired one)")),
            (Some(y), None) => {
                if y.len() != m {
                    return Err(self.err(format!("desired.y: expected {m} values (feature `{}` has m = {m}), got {}", info.name, y.len())));
                }
                if let Some(i) = y.iter().position(|x| !x.is_finite()) {
                    return Err(self.err(format!("desired.y[{i}]: not a finite number")));
                }
                y.clone()
            }
            (None, Some(q)) => {
                let qd = self.joint_vec::<N>("desired.q", q, &names)?;
                let (r, t) = camera_rt(&robot, &qd);
                let o = camera
                    .observe(&*feature, &r, &t, &lambda)
                    .map_err(|v| self.err(format!("desired.q: at this configuration {v}")))?;
                self.check_depth("desired.q", &o.z)?;
                o.y
            }
        };
        {
            let (r, t) = camera_rt(&robot, &q0);
            let o = camera
                .observe(&*feature, &r, &t, &lambda)
                .map_err(|v| self.err(format!("robot.q0: at the initial configuration {v}")))?;
            self.check_depth("robot.q0", &o.z)?;
        }

        // Gains.
        let g = &f.gains;
        let k1 =
            g.k1.expand(N, "gains.k1", "one per joint")
                .map_err(|e| self.err(e))?;
        let b =
            g.b.expand(m, "gains.b", "one per feature row")
                .map_err(|e| self.err(e))?;
        let k3 =
            g.k3.expand(m, "gains.k3", "one per feature row")
                .map_err(|e| self.err(e))?;
        let gamma = g
            .gamma
            .expand(p, "gains.gamma", "one per θ component")
            .map_err(|e| self.err(e))?;
        let check = |name: &str, v: &[f64], strict: bool| -> Result<(), ScenarioError> {
            match v
                .iter()
                .position(|x| !(x.is_finite() && (if strict { *x > 0.0 } else { *x >= 0.0 })))
            {
                Some(i) => Err(self.err(format!(
                    "{name}[{i}]: must be {} and finite, got {}",
                    if strict { "> 0" } else { "≥ 0" },
                    v[i]
                ))),
                None => Ok(()),
            }
        };
        check("gains.k1", &k1, false)?;
        check("gains.b", &b, true)?;
        check("gains.k3", &k3, false)?;
        check("gains.gamma", &gamma, true)?;
        let gains = Gains::<N> {
            k1: std::array::from_fn(|i| k1[i]),
            b,
            gamma,
            k3,
        };

        // History.
        let a = &f.adaptation;
        let policy = match a.policy {
            PolicyName::None => SelectionPolicy::None,
            PolicyName::FirstDistinct => SelectionPolicy::FirstDistinct {
                min_translation: a.min_translation,
                min_rotation: a.min_rotation,
                min_dy: a.min_dy,
            },
            PolicyName::Novelty => {
                if !(a.regularization > 0.0 && a.regularization.is_finite()) {
                    return Err(self.err("adaptation.regularization: must be > 0"));
                }
                SelectionPolicy::Novelty {
                    min_gain: a.min_gain,
                    regularization: a.regularization,
                }
            }
        };

        // Timing.
        let t = &f.timing;
        let log_period = t
            .log_period
            .unwrap_or_else(|| (0.01 / t.dt).ceil().max(1.0) * t.dt);
        let config = SimConfig::from_periods(
            t.dt,
            t.controller_period,
            1.0 / c.rate,
            log_period,
            t.duration,
        )
        .map_err(|(field, msg)| {
            let field = if field == "camera rate" {
                "camera.rate (its period 1/rate)".to_string()
            } else {
                format!("timing.{field}")
            };
            self.err(format!("{field}: {msg}"))
        })?;

        let k = *camera.k();
        let mut theta0 = vec![0.0; p];
        let mut scratch = vec![0.0; feature.scratch_len()];
        feature.theta_of(&lambda_hat, &mut theta0, &mut scratch);
        if let Some(i) = theta0.iter().position(|x| !x.is_finite()) {
            return Err(self.err(format!(
                "feature.initial: θ̂(0)[{i}] ({}) is not finite",
                info.theta_names[i]
            )));
        }
        if info.homogeneous && theta0.iter().all(|x| *x == 0.0) {
            return Err(self.err(
                "feature.initial: θ̂(0) = 0, which a homogeneous feature cannot use (every ẑ = 0); give a non-degenerate initial geometry",
            ));
        }
        let controller = Controller::<N>::new(
            robot.clone(),
            feature,
            k,
            &y_d,
            &theta0,
            t.controller_period,
            gains,
            policy,
            a.capacity,
        );
        let z_min = match &a.z_min {
            None => Vec::new(),
            Some(z) => {
                let z = z
                    .expand(m, "adaptation.z_min", "one per feature row")
                    .map_err(|e| self.err(e))?;
                if let Some(i) = z.iter().position(|v| !v.is_finite()) {
                    return Err(self.err(format!("adaptation.z_min[{i}]: not a finite number")));
                }
                z
            }
        };
        if !(a.dead_zone >= 0.0 && a.dead_zone.is_finite()) {
            return Err(self.err(format!(
                "adaptation.dead_zone: must be ≥ 0 (feature units), got {}",
                a.dead_zone
            )));
        }
        if !(a.sigma >= 0.0 && a.sigma.is_finite()) {
            return Err(self.err(format!(
                "adaptation.sigma: must be ≥ 0 (1/s), got {}",
                a.sigma
            )));
        }
        let mut controller = controller;
        controller.set_robust(vs_runtime::controller::Robust {
            z_min,
            dead_zone: a.dead_zone,
            sigma: a.sigma,
        });
        if !(f.vision.latency >= 0.0 && f.vision.latency.is_finite()) {
            return Err(self.err(format!(
                "vision.latency: must be ≥ 0 s, got {}",
                f.vision.latency
            )));
        }
        let mut sim = Simulation::new(robot, camera, &lambda, controller, config, q0, qd0);
        if f.vision.pipeline == Pipeline::Image {
            let mut v = self.vision_loop(&sim, &q0)?;
            if let Some(q) = &f.desired.q {
                // the desired image is what the camera measures at the taught pose (for
                // `angle` the perspective cosine, not the orthographic model's)
                let view = sim.camera_view(&self.joint_vec::<N>("desired.q", q, &names)?);
                let y = v
                    .seen_y(&**sim.feature(), sim.lambda(), &view)
                    .ok_or_else(|| {
                        self.err("desired.q: the scene's primitives are not measurable from there")
                    })?;
                sim.controller_mut().set_desired(&y);
            }
            sim.set_vision(v);
        }
        sim.set_latency(f.vision.latency);
        if let Some(spec) = &f.faults {
            let period = sim.config().camera_period();
            let (faults, sup) =
                self.faults(spec, &*sim.feature().clone(), f.vision.latency, period)?;
            sim.set_faults(faults, Some(sup));
        }
        if let Some(e) = refused {
            sim.set_dynamics_note(e.to_string());
        }
        Ok(sim)
    }

    /// `[faults]`, checked: the faults and the supervisor's settings.
    fn faults(
        &self,
        spec: &crate::faults::FaultSpec,
        feature: &dyn vs_runtime::feature::FeatureModel,
        latency: f64,
        period: f64,
    ) -> Result<(crate::faults::Faults, SupervisorConfig), ScenarioError> {
        use crate::faults::{Faults, Occlusion};
        let info = feature.info();
        let prob = |name: &str, p: f64| {
            if (0.0..=1.0).contains(&p) {
                Ok(p)
            } else {
                Err(self.err(format!(
                    "faults.{name}: must be a probability in [0, 1], got {p}"
                )))
            }
        };
        let nonneg = |name: &str, x: f64| {
            if x >= 0.0 && x.is_finite() {
                Ok(x)
            } else {
                Err(self.err(format!("faults.{name}: must be ≥ 0 and finite, got {x}")))
            }
        };
        let burst = spec.drop_burst.unwrap_or(1);
        if burst == 0 {
            return Err(self.err("faults.drop_burst: must be at least 1 frame"));
        }
        let mut occlusions = Vec::new();
        for (i, o) in spec.occlusions.iter().enumerate() {
            let Some(param) = info.params.iter().position(|p| p.name == o.param) else {
                return Err(self.err(format!(
                    "faults.occlusions[{i}].param: the feature `{}` has no parameter `{}`; its \
                     parameters are {}",
                    info.name,
                    o.param,
                    info.params
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            };
            if !(o.from.is_finite() && o.to.is_finite() && o.from >= 0.0 && o.to > o.from) {
                return Err(self.err(format!(
                    "faults.occlusions[{i}]: needs 0 ≤ from < to (s), got from = {}, to = {}",
                    o.from, o.to
                )));
            }
            occlusions.push(Occlusion {
                param,
                from: o.from,
                to: o.to,
            });
        }
        let faults = Faults {
            seed: spec.seed.unwrap_or(self.file.camera.seed.wrapping_add(1)),
            drop_probability: prob("drop_probability", spec.drop_probability)?,
            drop_burst: burst,
            latency_jitter: nonneg("latency_jitter", spec.latency_jitter)?,
            occlusions,
            outlier_probability: prob("outlier_probability", spec.outlier_probability)?,
            outlier_size: nonneg("outlier_size", spec.outlier_size.unwrap_or(30.0))?,
        };
        let mut sup = SupervisorConfig::for_camera(period, latency + faults.latency_jitter);
        if let Some(a) = spec.max_age {
            sup.max_age = nonneg("max_age", a)?;
        }
        if let Some(r) = spec.ramp {
            sup.ramp = nonneg("ramp", r)?;
        }
        if let Some(g) = &spec.gate {
            let g = g
                .expand(info.m, "faults.gate", "one per feature row")
                .map_err(|e| self.err(e))?;
            if let Some(i) = g.iter().position(|v| !(*v > 0.0 && v.is_finite())) {
                return Err(self.err(format!(
                    "faults.gate[{i}]: must be a positive number (feature units), got {}",
                    g[i]
                )));
            }
            sup.gate = g;
        }
        Ok((faults, sup))
    }

    /// What camera images of the scenario's simulation `sim` show (`[scene]` or the
    /// feature's default scene, `vs_vision::scene`), placed for the camera's view at
    /// `robot.q0` and, when `desired.q` is given, the desired view: the scene the image
    /// pipeline renders, and the one pictures of an analytic run draw.
    ///
    /// # Errors
    /// A wrong `robot.q0`, `desired.q` or `[scene]` table, naming the field.
    pub fn scene<const N: usize>(
        &self,
        sim: &Simulation<N>,
    ) -> Result<vs_vision::scene::Scene, ScenarioError> {
        let names = sim.plant().joint_names();
        let q0 = self.joint_vec::<N>("robot.q0", &self.file.robot.q0, names)?;
        let mut views = vec![sim.camera_view(&q0)];
        if let Some(q) = &self.file.desired.q {
            views.push(sim.camera_view(&self.joint_vec::<N>("desired.q", q, names)?));
        }
        self.file
            .scene
            .clone()
            .unwrap_or_default()
            .build(sim.feature().info(), sim.lambda(), &views)
            .map_err(|e| self.err(e))
    }

    /// The image pipeline of `[vision] pipeline = "image"`: the scene
    /// ([`Scenario::scene`]), the tracks started at the true projections of the initial
    /// view.
    fn vision_loop<const N: usize>(
        &self,
        sim: &Simulation<N>,
        q0: &SVector<f64, N>,
    ) -> Result<crate::sim::VisionLoop, ScenarioError> {
        let feature = &**sim.feature();
        let v = &self.file.vision;
        for (name, x) in [("noise", v.noise), ("blur", v.blur)] {
            if !(x >= 0.0 && x.is_finite()) {
                return Err(self.err(format!("vision.{name}: must be ≥ 0, got {x}")));
            }
        }
        if !(v.gate > 0.0 && v.gate.is_finite()) {
            return Err(self.err(format!(
                "vision.gate: must be a positive number of pixels, got {}",
                v.gate
            )));
        }
        let info = feature.info();
        if let Some(why) = &info.not_image {
            return Err(self.err(format!(
                "vision.pipeline: \"image\" needs a feature measurable in images, and {why}"
            )));
        }
        let start = sim.camera_view(q0);
        let scene = self.scene(sim)?;
        let gates = vs_vision::track::Gates {
            dot_px: v.gate,
            line_px: v.gate / 2.0,
            line_angle: 0.2,
            ..Default::default()
        };
        let tracks = vs_vision::measure::FeatureCamera::new(info, &scene.feature, &start, gates)
            .map_err(|e| self.err(format!("vision: {e}")))?;
        let settings = scene.settings(&vs_vision::render::RenderSettings {
            noise_sigma: v.noise,
            blur_sigma: v.blur,
            seed: self.file.camera.seed,
            ..Default::default()
        });
        Ok(crate::sim::VisionLoop::new(
            feature,
            tracks,
            scene.primitives(),
            settings,
            start,
        ))
    }

    /// Builds and runs the scenario; `progress(step, steps)` is called during the run.
    ///
    /// # Errors
    /// As [`Scenario::build`].
    pub fn run<const N: usize>(
        &self,
        feature: Arc<dyn FeatureModel>,
        progress: impl FnMut(usize, usize),
    ) -> Result<(Summary, SimLog), ScenarioError> {
        self.run_with_models::<N>(feature, &[], progress)
    }

    /// As [`Scenario::run`] with [`Scenario::build_with_models`]; which dynamics ran
    /// is [`Summary::dynamics`].
    ///
    /// # Errors
    /// As [`Scenario::build`].
    pub fn run_with_models<const N: usize>(
        &self,
        feature: Arc<dyn FeatureModel>,
        models: &[GeneratedModel<N>],
        progress: impl FnMut(usize, usize),
    ) -> Result<(Summary, SimLog), ScenarioError> {
        let mut sim = self.build_with_models::<N>(feature, models)?;
        let summary = sim.run(&self.name, progress);
        Ok((summary, sim.into_log()))
    }
}

/// Checks a parameter value of kind `kind` (its λ components): finite numbers; a direction
/// non-zero; a line `[u; m]` with `u ≠ 0` and `u · m = 0` (a Plücker line: the moment is
/// orthogonal to the direction) within `1e-9 |u| |m|` plus round-off.
///
/// # Errors
/// What is wrong and what to give instead.
pub fn check_param(kind: ParamKind, v: &[f64]) -> Result<(), String> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(format!("component {i} is not a finite number ({})", v[i]));
    }
    let norm = |a: &[f64]| a.iter().map(|x| x * x).sum::<f64>().sqrt();
    match kind {
        ParamKind::Point => Ok(()),
        ParamKind::Direction => {
            if norm(&v[..3]) > 0.0 {
                Ok(())
            } else {
                Err("a direction must be a non-zero vector".to_string())
            }
        }
        ParamKind::Line => {
            let (u, m) = (&v[..3], &v[3..6]);
            let (nu, nm) = (norm(u), norm(m));
            if !(nu > 0.0) {
                return Err(
                    "a line [u; m] needs a non-zero direction u (or give { point = [..], direction = [..] })"
                        .to_string(),
                );
            }
            let um = u[0] * m[0] + u[1] * m[1] + u[2] * m[2];
            if um.abs() > 1e-9 * nu * nm + 4.0 * f64::EPSILON * nu * nm {
                return Err(format!(
                    "[u; m] = {v:?} is not a Plücker line: u · m = {um:.3e} must be 0 (m = p × u for a point p of \
                     the line); give {{ point = [..], direction = [..] }} instead"
                ));
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[robot]
urdf = "robots/arm3.urdf"
q0 = [0.0, 0.5, 1.0]

[camera]
fu = 800
fv = 800.0
u0 = 320.0
v0 = 240.0
width = 640
height = 480
rate = 100.0

[feature]
name = "angle"
truth = { u1 = [1.0, 0.0, 0.0], u2 = [0.0, 0.0, 1.0] }
initial = { u1 = [0.6, 0.6, 0.6], u2 = [0.8, 0.6, 0.1] }

[desired]
y = [0.5]

[gains]
k1 = 20
b = [1.5e-5]
k3 = 0.001
gamma = 2e8

[timing]
dt = 0.001
controller_period = 0.027
duration = 1.0
"#;

    #[test]
    fn parses_a_good_file() {
        let s = Scenario::from_str(GOOD, PathBuf::from("/x/scenarios/paper.toml")).unwrap();
        assert_eq!(s.name, "paper");
        assert_eq!(s.file.gains.k1, Scalars(vec![20.0]));
        assert_eq!(s.file.adaptation.policy, PolicyName::Novelty);
        assert_eq!(
            s.urdf_path(),
            PathBuf::from("/x/scenarios/robots/arm3.urdf")
        );
    }

    #[test]
    fn unknown_field_is_named_with_line_and_path() {
        let bad = GOOD.replace("rate = 100.0", "fps = 100.0");
        let e = Scenario::from_str(&bad, PathBuf::from("scen.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("scen.toml: "), "{e}");
        assert!(e.contains("fps"), "{e}");
        assert!(e.contains("line 13"), "{e}");
    }

    #[test]
    fn missing_field_is_named() {
        let bad = GOOD.replace("duration = 1.0\n", "");
        let e = Scenario::from_str(&bad, PathBuf::from("scen.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field `duration`"), "{e}");
    }

    #[test]
    fn wrong_type_is_reported() {
        let bad = GOOD.replace("k1 = 20", "k1 = \"twenty\"");
        let e = Scenario::from_str(&bad, PathBuf::from("scen.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("a number or a list of numbers"), "{e}");
        assert!(e.contains("line 24") && e.contains("k1 = "), "{e}");
    }

    #[test]
    fn line_table_value() {
        let v: BTreeMap<String, ParamValue> =
            toml::from_str("l = { point = [1.0, 0.0, 0.0], direction = [0.0, 2.0, 0.0] }").unwrap();
        assert_eq!(
            v["l"],
            ParamValue::Line {
                point: [1.0, 0.0, 0.0],
                direction: [0.0, 2.0, 0.0]
            }
        );
    }
}
