//! The adaptive image-based visual-servoing controller (paper §IV, DESIGN §3), for any
//! [`FeatureModel`] (a compiled feature, [`crate::feature::Compiled`], or one loaded from
//! a file at run time) and any robot DOF `N`. The feature's sizes are run-time values; every
//! buffer is allocated once, in [`Controller::new`].
//!
//! # Control law (eq. 14, camera form)
//!
//! With `Δy = y − y_d`, `ξ = J_c q̇` the camera body twist `[v; ω]` (m/s, rad/s, camera
//! axes) and hats meaning "evaluated at θ̂":
//!
//! ```text
//! τ = g(q) − K1 q̇ − J_cᵀ [ Â_cᵀ B Δy + ½ Σ_i Δy_i (BΔy)_i (∂ẑ_i/∂ξ)ᵀ ]
//! dθ̂/dt = −Γ⁻¹ ( Y_cᵀ ξ + P θ̂ + r )
//! ```
//!
//! `g` is the gravity torque of the robot model (N·m), `K1` diagonal (N·m·s/rad), `B`
//! diagonal (N·m per (feature unit)² per unit of generalized depth), `Γ` diagonal, `Y_c`
//! the camera-form regressor of eq. 16 (so `Yᵀ q̇ = Y_cᵀ ξ`), and `P θ̂ + r = Σ_j W_jᵀ K3 e_j`
//! the accumulated image-history term ([`History`]).
//!
//! # Discretization
//!
//! A tick runs every [`Controller::period`] seconds T (27 ms in the paper). It computes τ
//! (held constant until the next tick, zero-order hold, by the caller) from the current
//! `q`, `q̇`, the latest camera [`Frame`] and θ̂, then advances θ̂ over one period with
//! the regressor term explicit and the (linear, dissipative) history term implicit:
//!
//! ```text
//! Γ (θ̂⁺ − θ̂) / T = −( Y_cᵀ ξ + P θ̂⁺ + r )   ⇔   (Γ + T P) θ̂⁺ = Γ θ̂ − T (Y_cᵀ ξ + r)
//! ```
//!
//! The history term `P θ̂ + r` can be far stiffer than the period (its rate
//! `λ_max(Γ^{-½} P Γ^{-½})` grows with K3, the number of stored images and the square of
//! the feature's units: thousands per second for pixel features), and explicit Euler on
//! it diverges as soon as `T · rate > 2`; the implicit (backward Euler) step is
//! unconditionally stable and keeps `Δθᵀ Γ Δθ` non-increasing under that term. The
//! matrix `Γ + T P` is SPD and changes only when an image is stored, so it is factored
//! (Cholesky) and inverted then ([`Controller::offer_frame`], O(dim θ³), at most
//! `capacity` times) into buffers allocated at construction, and a tick costs one
//! matrix–vector product, O(dim θ²), whatever the number of stored images. As T → 0 both
//! steps tend to the continuous law (eq. 22). [`Controller::adaptation_stiffness`]
//! reports `T · rate`.
//!
//! # Scale (homogeneous features)
//!
//! For a feature with `ς = γ = 0` ([`Feature::HOMOGENEOUS`](crate::feature::Feature::HOMOGENEOUS): line, angle, angle_persp)
//! θ and sθ give the same image for every s > 0, so θ is identifiable at most up to
//! scale and, left alone, the estimate drifts along that direction (towards ẑ → 0 or
//! without bound). The controller fixes the scale with the linear normalization
//!
//! ```text
//! cᵀ θ̂ = κ,   c = θ̂(0),   κ = ‖θ̂(0)‖²,
//! ```
//!
//! the hyperplane through the initial estimate orthogonal to it: the update is
//! projected Γ-orthogonally onto it, `dθ̂/dt = −Π Γ⁻¹ (…)` with
//! `Π = I − Γ⁻¹c cᵀ / (cᵀΓ⁻¹c)`, and the implicit step is solved with the constraint
//! (one Lagrange multiplier: `θ̂⁺ = θ̂_u − μ M⁻¹c`, `M = Γ + T P`). The true parameter on
//! that hyperplane is `θ* = s θ` with `s = κ / (cᵀθ)`; it is a valid true parameter
//! (same image, depths `s z`), and because `cᵀ(θ̂ − θ*) = 0` the projection leaves the
//! Lyapunov argument of eq. 24 unchanged with θ* in place of θ. The estimate therefore
//! converges to θ* (the angle between θ̂ and θ goes to 0) wherever θ is identifiable up
//! to scale. It needs `cᵀθ > 0`: an initial estimate within 90° of the truth in θ-space,
//! i.e. on the side of positive depths (otherwise θ* has negative depths). A fixed
//! component or a unit-norm constraint would also remove the drift, but the first needs
//! the sign of that component and the second is not convex, which breaks the proof.
//! [`Controller::scale_constraint`] returns `(c, κ)`.
//!
//! # Robustness (optional, [`Robust`])
//!
//! Measured images are noisy and late, and with them the paper's law lets θ̂ drift, and
//! nothing keeps ẑ > 0. Two standard modifications, each keeping the Lyapunov argument of
//! eq. 24, are selectable ([`Controller::set_robust`]):
//!
//! - **Depth projection** (`z_min`): after every update θ̂⁺ is projected Γ-orthogonally
//!   onto `C = {θ : ẑ_i(θ) ≥ z_min_i for every row, at the current pose}` (and the scale
//!   hyperplane for a homogeneous feature). ẑ is affine in θ (`ẑ = η θ + γ`), so `C` is an
//!   intersection of half-spaces, convex; when `z_min_i` is below the true generalized depth
//!   of row i along the run, the true θ is in `C`. The Γ-projection onto a convex set
//!   containing θ is non-expansive towards θ: `‖P(x) − θ‖_Γ ≤ ‖x − θ‖_Γ`, so it never
//!   increases `V_par = ½ Δθᵀ Γ Δθ` and every other term of V̇ is unchanged: the proof holds
//!   and ẑ stays above `z_min` at the poses where the law acts. It is computed by cyclic
//!   projections onto the violated half-spaces (each non-expansive, so their composition
//!   is too), with `η_i` from the generated `z_hat` (exactly affine: one evaluation per θ
//!   component, only in ticks where a bound is violated).
//! - **Dead zone** (`dead_zone`): the update is frozen while `max_i |Δy_i|` is within the
//!   dead zone (set it to the measurement noise). There the measured error cannot be told
//!   from noise, so the cancellation of `Δθᵀ Yᵀ q̇` that the proof relies on does not hold;
//!   freezing the update keeps θ̂ bounded and outside the zone the argument is the
//!   paper's (Ioannou & Sun, *Robust Adaptive Control*, §8.5). The torque law keeps acting.
//!
//! - **σ-modification** (`sigma`, 1/s): the law gains a leakage towards the initial
//!   estimate θ₀, `dθ̂/dt = −Γ⁻¹(Y_cᵀξ + Pθ̂ + r) − σ(θ̂ − θ₀)` (implicit in the step:
//!   `((1 + Tσ)Γ + TP) θ̂⁺ = Γ(θ̂ + Tσθ₀) − T(Y_cᵀξ + r)`). In V̇ it adds
//!   `−σ Δθᵀ Γ (θ̂ − θ₀) ≤ −σ/2 ‖Δθ‖²_Γ + σ/2 ‖θ − θ₀‖²_Γ`, so the parameter term
//!   decreases whenever `‖Δθ‖_Γ > ‖θ − θ₀‖_Γ` plus what the noise injects: θ̂ stays in a
//!   ball around θ whatever the (bounded) noise, at the price of a bias towards θ₀ that
//!   grows with σ (Ioannou & Kokotović 1983; Ioannou & Sun, *Robust Adaptive Control*,
//!   §8.4). Without excitation the estimate relaxes to θ₀ with time constant 1/σ.
//!
//! [`Controller::robust_stats`] counts the ticks where each acted.
//!
//! A tick never allocates and never returns non-finite numbers: non-finite inputs or
//! outputs are a [`Condition`] error, and a non-positive estimated depth ẑ_i (Assumption 2
//! violated by the estimate) is reported as a [`Condition`] warning in the [`Command`].

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

use std::sync::Arc;

use nalgebra::{Cholesky, DMatrix, SVector, Vector6};

use crate::camera::Frame;
use crate::feature::{c_of, FeatureModel, Mat3, TickTerms, Vec3};
use crate::history::{History, ImageMeta, SelectionPolicy};
use crate::robot::Robot;

/// Controller gains (all diagonal).
#[derive(Clone, Debug, PartialEq)]
pub struct Gains<const N: usize> {
    /// Joint velocity feedback K1 (N·m·s/rad).
    pub k1: [f64; N],
    /// Image error gain B, one per feature row (m values, each > 0).
    pub b: Vec<f64>,
    /// Adaptation gain Γ, one per θ component (dim θ values, each > 0).
    pub gamma: Vec<f64>,
    /// Image-history gain K3, one per feature row (m values, each ≥ 0).
    pub k3: Vec<f64>,
}

/// A reportable condition of the controller or the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Condition {
    /// The feature is not fully visible (see [`crate::camera::ViewCondition`]).
    View(crate::camera::ViewCondition),
    /// The estimated generalized depth of row `row` is `z_hat ≤ 0` (Assumption 2 does not
    /// hold for θ̂; the law is still applied but the stability proof no longer covers it).
    NonPositiveDepthEstimate {
        /// Feature row.
        row: usize,
        /// ẑ of that row.
        z_hat: f64,
    },
    /// q, q̇ or the frame holds a non-finite number.
    NonFiniteInput,
    /// The computed τ or dθ̂/dt is not finite (overflow for extreme gains or inputs).
    NonFiniteOutput,
    /// A measured image gave no y: parameter `param`'s primitive was lost by the tracker
    /// (not found, merged with another, at the image border), or the images were
    /// degenerate.
    MeasurementLost {
        /// Index of the parameter (in the feature's parameters).
        param: usize,
        /// Why.
        why: LossReason,
    },
    /// The newest valid frame is `age` seconds old, more than the supervisor's `max_age`
    /// (frames dropped or late): the robot is held ([`crate::supervisor`]).
    MeasurementStale {
        /// Age of the newest valid frame at the tick (s).
        age: f64,
    },
    /// A frame was rejected as inconsistent: row `row` of its y is `residual` (feature
    /// units) from the prediction of the frames before it, beyond the gate (an outlier,
    /// e.g. a spurious detection), or not finite (`residual` NaN).
    MeasurementRejected {
        /// Feature row.
        row: usize,
        /// |y − prediction| (feature units).
        residual: f64,
    },
    /// A frame arrived after a newer one (latency jitter) and was discarded: its exposure
    /// is `behind` seconds older than the frame in use.
    FrameOutOfOrder {
        /// How much older than the frame in use (s).
        behind: f64,
    },
    /// No frame has arrived yet (the pipeline's latency at the start of a run).
    NoMeasurementYet,
    /// The simulated plant's state stopped being finite (the integration diverged, e.g.
    /// under unstable gains); the simulator keeps the last finite state.
    PlantDiverged,
}

impl Condition {
    /// A stable machine-readable name (snake case), for logs and summaries.
    pub fn kind(&self) -> &'static str {
        use crate::camera::ViewCondition;
        match self {
            Condition::View(ViewCondition::OutOfView { .. }) => "out_of_view",
            Condition::View(ViewCondition::TooClose { .. }) => "too_close",
            Condition::View(ViewCondition::NonFinite) => "non_finite_observation",
            Condition::NonPositiveDepthEstimate { .. } => "non_positive_depth_estimate",
            Condition::NonFiniteInput => "non_finite_input",
            Condition::NonFiniteOutput => "non_finite_output",
            Condition::MeasurementLost { .. } => "measurement_lost",
            Condition::MeasurementStale { .. } => "measurement_stale",
            Condition::MeasurementRejected { .. } => "measurement_rejected",
            Condition::FrameOutOfOrder { .. } => "frame_out_of_order",
            Condition::NoMeasurementYet => "no_measurement_yet",
            Condition::PlantDiverged => "plant_diverged",
        }
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Condition::View(v) => v.fmt(f),
            Condition::NonPositiveDepthEstimate { row, z_hat } => {
                write!(
                    f,
                    "estimated generalized depth of row {row} is not positive (ẑ = {z_hat:.3e})"
                )
            }
            Condition::NonFiniteInput => {
                write!(f, "non-finite controller input (q, q̇ or the image)")
            }
            Condition::NonFiniteOutput => write!(f, "non-finite controller output (τ or dθ̂/dt)"),
            Condition::MeasurementLost { param, why } => {
                write!(
                    f,
                    "the image measurement of parameter {param} was lost: {why}"
                )
            }
            Condition::MeasurementStale { age } => write!(
                f,
                "the newest valid frame is {:.1} ms old, older than the supervisor's max_age",
                age * 1e3
            ),
            Condition::MeasurementRejected { row, residual } => write!(
                f,
                "a frame was rejected: row {row} of y is {residual:.3e} from the prediction \
                 of the frames before it, beyond the gate (an outlier), or not finite"
            ),
            Condition::FrameOutOfOrder { behind } => write!(
                f,
                "a frame arrived {:.1} ms older than the frame in use and was discarded",
                behind * 1e3
            ),
            Condition::NoMeasurementYet => write!(f, "no camera frame has arrived yet"),
            Condition::PlantDiverged => write!(
                f,
                "the simulated robot's state diverged (not finite after an integration step): \
                 unstable gains or a too large step"
            ),
        }
    }
}

/// Why a parameter's primitive has no measurement in a frame
/// ([`Condition::MeasurementLost`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossReason {
    /// No detection within the tracker's gate.
    NotFound,
    /// The detection is also another track's: two primitives merged.
    Merged,
    /// A second candidate as near as the first: which one is the primitive cannot be told.
    Ambiguous,
    /// The primitive touches the image border (possibly cut off).
    AtBorder,
    /// Hidden by an occlusion (the simulator's `[faults] occlusions`, analytic pipeline).
    Occluded,
}

impl std::fmt::Display for LossReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LossReason::NotFound => "not found within the tracker's gate",
            LossReason::Merged => "merged with another primitive",
            LossReason::Ambiguous => "ambiguous (a second candidate as near)",
            LossReason::AtBorder => "at the image border",
            LossReason::Occluded => "occluded",
        })
    }
}

/// Robust modifications of the adaptive law (see the [module docs](self), "Robustness").
/// The default applies none: the paper's law.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Robust {
    /// Lower bounds of the true generalized depths, one per row (ẑ's units, e.g. metres
    /// of depth for a point's row); empty: no projection.
    pub z_min: Vec<f64>,
    /// Dead zone of the image error (feature units, ≥ 0): the update is frozen while
    /// `max_i |Δy_i| ≤ dead_zone`. 0: none.
    pub dead_zone: f64,
    /// σ-modification (leakage) rate (1/s, ≥ 0): the law gains `−σ (θ̂ − θ₀)`, θ₀ the
    /// estimate when it is set (the initial estimate in a scenario). 0: none.
    pub sigma: f64,
}

/// How often the robust modifications acted ([`Controller::robust_stats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RobustStats {
    /// Ticks where θ̂ was projected to keep ẑ above `z_min`.
    pub projected: usize,
    /// Ticks where the projection could not reach every bound (θ̂ left where the cyclic
    /// projections ended; [`Condition::NonPositiveDepthEstimate`] reports ẑ ≤ 0).
    pub infeasible: usize,
    /// Ticks with the update frozen by the dead zone.
    pub dead_zone: usize,
}

/// Output of one tick. The image error and the estimated depths of the frame used are
/// [`Controller::last_dy`] and [`Controller::last_z_hat`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const N: usize> {
    /// Joint torques to hold until the next tick (N·m / N).
    pub tau: SVector<f64, N>,
    /// A non-fatal condition (ẑ ≤ 0), if any.
    pub warning: Option<Condition>,
}

/// The controller's per-tick buffers (allocated in [`Controller::new`]).
#[derive(Clone, Debug)]
struct Work {
    dy: Box<[f64]>,
    bdy: Box<[f64]>,
    z_hat: Box<[f64]>,
    a: Box<[[f64; 6]]>,
    dz: Box<[[f64; 6]]>,
    /// `Y_c`, 6 × dim θ, row-major.
    yc: Box<[f64]>,
    /// `Y_cᵀ ξ`.
    yxi: Box<[f64]>,
    rhs: Box<[f64]>,
    next: Box<[f64]>,
    /// The feature's evaluation scratch ([`FeatureModel::scratch_len`]).
    scratch: Box<[f64]>,
    /// The pose of the last [`Controller::evaluate`] (`r` by rows, `c = rᵀt`) and its
    /// frame's measured signals: where the depth projection evaluates ẑ.
    r: Mat3,
    c: Vec3,
    s: Box<[f64]>,
    /// Depth projection: ẑ at θ̂⁺ (m), at a unit step (m), `η` (m × dim θ, by rows), a
    /// θ probe (dim θ) and a direction (dim θ).
    zn: Box<[f64]>,
    zk: Box<[f64]>,
    eta: Box<[f64]>,
    probe: Box<[f64]>,
    dir: Box<[f64]>,
    /// The image term `−J_cᵀ(Â_cᵀBΔy + ½ΣΔy_i(BΔy)_i ∂ẑ_i/∂ξ)` of the last evaluation.
    image_tau: Box<[f64]>,
}

/// The adaptive controller for a feature on a robot with `N` joints. See the
/// [module docs](self).
#[derive(Clone)]
pub struct Controller<const N: usize> {
    feature: Arc<dyn FeatureModel>,
    m: usize,
    p: usize,
    robot: Robot<N>,
    k: Mat3,
    k1: SVector<f64, N>,
    b: Box<[f64]>,
    gamma: Box<[f64]>,
    gamma_inv: Box<[f64]>,
    y_d: Box<[f64]>,
    theta: Box<[f64]>,
    history: History,
    /// `(Γ + T P)⁻¹`, by rows (dim θ × dim θ).
    minv: Box<[f64]>,
    /// Buffers of the factorization of `Γ + T P` and of its inverse (dim θ × dim θ).
    factor: Option<DMatrix<f64>>,
    inverse: Option<DMatrix<f64>>,
    /// Scale normalization `cᵀθ̂ = κ` (homogeneous features): `c`, `κ`, `M⁻¹c`, `cᵀM⁻¹c`.
    scale: Option<Box<Scale>>,
    period: f64,
    work: Work,
    robust: Robust,
    robust_stats: RobustStats,
    /// θ₀ of the σ-modification.
    prior: Box<[f64]>,
}

impl<const N: usize> std::fmt::Debug for Controller<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("feature", &self.feature.info().name)
            .field("robot", &self.robot.name())
            .field("theta", &self.theta)
            .field("images", &self.history.len())
            .field("period", &self.period)
            .finish_non_exhaustive()
    }
}

/// The scale normalization of a homogeneous feature (see the module docs).
#[derive(Clone, Debug)]
struct Scale {
    c: Box<[f64]>,
    kappa: f64,
    minv_c: Box<[f64]>,
    c_minv_c: f64,
    ginv_c: Box<[f64]>,
    c_ginv_c: f64,
}

impl<const N: usize> Controller<N> {
    /// A controller for `feature` on `robot` (the model used for `g(q)` and `J_c`),
    /// intrinsics `k` (pixels), desired image `y_d` (m values), initial estimate `theta0`
    /// (dim θ values, e.g. `theta_of` of a guess λ̂), tick period `period` (s), gains
    /// and history. Allocates every buffer (the history's `P` of dim θ × dim θ
    /// among them) once, here.
    ///
    /// # Panics
    /// If a length does not match the feature's sizes, a gain of `B` or `Γ` is not
    /// positive and finite, `K1` or `K3` negative, or `period` not positive.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: Robot<N>,
        feature: Arc<dyn FeatureModel>,
        k: Mat3,
        y_d: &[f64],
        theta0: &[f64],
        period: f64,
        gains: Gains<N>,
        policy: SelectionPolicy,
        capacity: usize,
    ) -> Self {
        let (m, p) = (feature.info().m, feature.info().p);
        assert_eq!(y_d.len(), m, "y_d must have m = {m} values");
        assert_eq!(theta0.len(), p, "θ̂(0) must have dim θ = {p} values");
        assert_eq!(gains.b.len(), m, "B must have m = {m} values");
        assert_eq!(gains.k3.len(), m, "K3 must have m = {m} values");
        assert_eq!(gains.gamma.len(), p, "Γ must have dim θ = {p} values");
        assert!(
            period > 0.0 && period.is_finite(),
            "controller period must be > 0"
        );
        assert!(
            gains.b.iter().all(|b| *b > 0.0 && b.is_finite()),
            "B must be positive"
        );
        assert!(
            gains.gamma.iter().all(|g| *g > 0.0 && g.is_finite()),
            "Γ must be positive"
        );
        assert!(
            gains.k1.iter().all(|k| *k >= 0.0 && k.is_finite()),
            "K1 must be ≥ 0"
        );
        assert!(
            gains.k3.iter().all(|k| *k >= 0.0 && k.is_finite()),
            "K3 must be ≥ 0"
        );
        let zeros = |n: usize| vec![0.0; n].into_boxed_slice();
        let mut minv = zeros(p * p);
        for i in 0..p {
            minv[i * p + i] = 1.0 / gains.gamma[i];
        }
        let work = Work {
            dy: zeros(m),
            bdy: zeros(m),
            z_hat: zeros(m),
            a: vec![[0.0; 6]; m].into_boxed_slice(),
            dz: vec![[0.0; 6]; m].into_boxed_slice(),
            yc: zeros(6 * p),
            yxi: zeros(p),
            rhs: zeros(p),
            next: zeros(p),
            scratch: zeros(feature.scratch_len()),
            r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            c: [0.0; 3],
            s: zeros(feature.info().s),
            zn: zeros(m),
            zk: zeros(m),
            eta: zeros(m * p),
            probe: zeros(p),
            dir: zeros(p),
            image_tau: zeros(N),
        };
        let mut ctrl = Self {
            history: History::new(policy, capacity, &gains.k3, p),
            feature,
            m,
            p,
            robot,
            k,
            minv,
            factor: Some(DMatrix::zeros(p, p)),
            inverse: Some(DMatrix::zeros(p, p)),
            k1: SVector::from(gains.k1),
            gamma_inv: gains.gamma.iter().map(|g| 1.0 / g).collect(),
            b: gains.b.into(),
            gamma: gains.gamma.into(),
            y_d: y_d.into(),
            theta: theta0.into(),
            scale: None,
            period,
            work,
            robust: Robust::default(),
            robust_stats: RobustStats::default(),
            prior: theta0.into(),
        };
        ctrl.reset_scale();
        ctrl
    }

    /// Sets the scale normalization to the hyperplane through the current θ̂
    /// (homogeneous features only) and its factors.
    fn reset_scale(&mut self) {
        if !self.feature.info().homogeneous {
            return;
        }
        let c: Box<[f64]> = self.theta.clone();
        let kappa = dot(&c, &c);
        assert!(
            kappa > 0.0 && kappa.is_finite(),
            "θ̂ = 0 is not a valid estimate of a homogeneous feature (ẑ = 0)"
        );
        let ginv_c: Box<[f64]> = c
            .iter()
            .zip(self.gamma_inv.iter())
            .map(|(c, g)| g * c)
            .collect();
        self.scale = Some(Box::new(Scale {
            kappa,
            minv_c: vec![0.0; self.p].into_boxed_slice(),
            c_minv_c: 0.0,
            c_ginv_c: dot(&c, &ginv_c),
            ginv_c,
            c,
        }));
        self.refresh_scale();
    }

    /// Recomputes `M⁻¹c` after `M = Γ + T P` changed.
    fn refresh_scale(&mut self) {
        let p = self.p;
        if let Some(sc) = self.scale.as_deref_mut() {
            for (i, o) in sc.minv_c.iter_mut().enumerate() {
                *o = dot(&self.minv[i * p..(i + 1) * p], &sc.c);
            }
            sc.c_minv_c = dot(&sc.c, &sc.minv_c);
        }
    }

    /// The feature.
    pub fn feature(&self) -> &Arc<dyn FeatureModel> {
        &self.feature
    }

    /// The scale normalization `(c, κ)` with `cᵀθ̂ = κ` of a homogeneous feature
    /// ([module docs](self), "Scale"), `None` otherwise.
    pub fn scale_constraint(&self) -> Option<(&[f64], f64)> {
        self.scale.as_deref().map(|s| (&s.c[..], s.kappa))
    }

    /// The representative of the true θ that the estimate converges to: θ itself, or
    /// for a homogeneous feature `θ* = s θ` on the normalization hyperplane, with `s`.
    /// `s ≤ 0` means the initial estimate is more than 90° from θ (see "Scale").
    pub fn scaled_truth(&self, theta: &[f64]) -> (Vec<f64>, f64) {
        match self.scale.as_deref() {
            None => (theta.to_vec(), 1.0),
            Some(sc) => {
                let s = sc.kappa / dot(&sc.c, theta);
                (theta.iter().map(|x| s * x).collect(), s)
            }
        }
    }

    /// The robot model.
    pub fn robot(&self) -> &Robot<N> {
        &self.robot
    }

    /// Tick period T (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The current estimate θ̂.
    pub fn theta_hat(&self) -> &[f64] {
        &self.theta
    }

    /// Replaces θ̂ (for a homogeneous feature this also re-centres the scale
    /// normalization on the new θ̂, see "Scale" in the module docs).
    ///
    /// # Panics
    /// If `theta` does not have dim θ values.
    pub fn set_theta_hat(&mut self, theta: &[f64]) {
        self.theta.copy_from_slice(theta);
        self.reset_scale();
    }

    /// The desired image y_d.
    pub fn desired(&self) -> &[f64] {
        &self.y_d
    }

    /// Sets the desired image y_d (feature units), e.g. to what the camera measures at a
    /// taught pose.
    ///
    /// # Panics
    /// If `y_d` does not have m values or is not finite.
    pub fn set_desired(&mut self, y_d: &[f64]) {
        assert_eq!(y_d.len(), self.m, "y_d must have m = {} values", self.m);
        assert!(y_d.iter().all(|v| v.is_finite()), "y_d must be finite");
        self.y_d.copy_from_slice(y_d);
    }

    /// Diagonal of B.
    pub fn b(&self) -> &[f64] {
        &self.b
    }

    /// Diagonal of Γ.
    pub fn gamma(&self) -> &[f64] {
        &self.gamma
    }

    /// Diagonal of Γ⁻¹.
    pub fn gamma_inv(&self) -> &[f64] {
        &self.gamma_inv
    }

    /// The image history.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The image error `Δy = y − y_d` of the frame of the last [`Controller::evaluate`]
    /// or [`Controller::tick`] (feature units).
    pub fn last_dy(&self) -> &[f64] {
        &self.work.dy
    }

    /// The estimated generalized depths ẑ at θ̂ of the last evaluation.
    pub fn last_z_hat(&self) -> &[f64] {
        &self.work.z_hat
    }

    /// The regressor term `Y_cᵀ ξ = Yᵀ q̇` of the adaptive law from the last evaluation.
    pub fn last_regressor_term(&self) -> &[f64] {
        &self.work.yxi
    }

    /// `T · λ_max(Γ^{-½} P Γ^{-½})`: how stiff the history term is at the tick period
    /// (explicit Euler would diverge above 2; the implicit step used here does not, but
    /// far above 1 it approaches a projection onto `W_j Δθ = 0` within one tick).
    /// Diagnostics, O(dim θ²) per power iteration.
    pub fn adaptation_stiffness(&self) -> f64 {
        self.period * self.history.max_rate(&self.gamma_inv)
    }

    /// Offers a camera frame to the image history (computes `W`, `ζ` at the frame's pose
    /// if the policy needs them). Returns whether it was stored. Never allocates.
    pub fn offer_frame(&mut self, frame: &Frame) -> bool {
        let meta = ImageMeta {
            t: frame.t,
            r: frame.r,
            position: mat_vec(&frame.r, &frame.c),
            y: &frame.y,
        };
        let k = self.k;
        let feature = &self.feature;
        let scratch = &mut self.work.scratch;
        let stored = self.history.offer(&meta, |w, zeta| {
            feature.w_zeta(&frame.r, &frame.c, &k, &frame.s, &frame.y, w, zeta, scratch)
        });
        if stored {
            self.refactor();
            self.refresh_scale();
        }
        stored
    }

    /// Recomputes `(Γ + T P)⁻¹` by nalgebra's Cholesky factorization (O(dim θ³), in
    /// buffers allocated at construction). `Γ + T P` is symmetric positive definite
    /// (Γ > 0, P ⪰ 0); should rounding ever make the factorization fail, the previous
    /// inverse is kept (it belongs to a subset of the stored images, so the law stays the
    /// paper's with fewer images).
    fn refactor(&mut self) {
        let (Some(mut a), Some(mut inv)) = (self.factor.take(), self.inverse.take()) else {
            return;
        };
        let p = self.p;
        let pm = self.history.p_matrix();
        let t = self.period;
        for i in 0..p {
            for j in 0..p {
                a[(i, j)] = t * 0.5 * (pm[i * p + j] + pm[j * p + i])
                    + if i == j {
                        // σ-modification: (1 + Tσ)Γ + TP
                        (1.0 + t * self.robust.sigma) * self.gamma[i]
                    } else {
                        0.0
                    };
            }
        }
        let ch = Cholesky::new_unchecked(a);
        let l = ch.l_dirty();
        if (0..p).all(|i| l[(i, i)] > 0.0 && l[(i, i)].is_finite()) {
            inv.fill_with_identity();
            ch.solve_mut(&mut inv);
            for i in 0..p {
                for j in 0..p {
                    // symmetrize: the two triangles of the computed inverse differ by rounding
                    self.minv[i * p + j] = 0.5 * (inv[(i, j)] + inv[(j, i)]);
                }
            }
        }
        self.factor = Some(ch.unpack_dirty());
        self.inverse = Some(inv);
    }

    /// The continuous adaptive law `dθ̂/dt = −Γ⁻¹ (Y_cᵀ ξ + P θ̂ + r)` at the current θ̂,
    /// given `Y_cᵀ ξ` (from [`Controller::evaluate`], [`Controller::last_regressor_term`]),
    /// into `out` (dim θ). Cost O(dim θ²).
    pub fn theta_rate(&self, yc_xi: &[f64], out: &mut [f64]) {
        self.history.accumulated(&self.theta, out);
        for k in 0..self.p {
            out[k] = -self.gamma_inv[k] * (out[k] + yc_xi[k])
                - self.robust.sigma * (self.theta[k] - self.prior[k]);
        }
        if let Some(sc) = self.scale.as_deref() {
            // Γ-orthogonal projection onto cᵀ dθ̂ = 0
            let mu = dot(&sc.c, out) / sc.c_ginv_c;
            for k in 0..self.p {
                out[k] -= mu * sc.ginv_c[k];
            }
        }
    }

    /// The image term of the last [`Controller::evaluate`] (N·m / N):
    /// `−J_cᵀ(Â_cᵀBΔy + ½ Σ_i Δy_i (BΔy)_i ∂ẑ_i/∂ξ)`, the part of τ that acts on the
    /// measurement (τ = g − K1 q̇ + this).
    pub fn last_image_torque(&self) -> SVector<f64, N> {
        SVector::from_column_slice(&self.work.image_tau)
    }

    /// `g(q) − K1 q̇`: the torque to hold when no image is available (N·m).
    pub fn hold_torque(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        self.robot.gravity_torque(q) - self.k1.component_mul(qd)
    }

    /// Computes the command at the current θ̂ without changing θ̂; the image error, ẑ and
    /// the regressor term `Y_cᵀ ξ = Yᵀ q̇` of the adaptive law are then
    /// [`Controller::last_dy`], [`Controller::last_z_hat`] and
    /// [`Controller::last_regressor_term`]. Allocation-free.
    ///
    /// # Errors
    /// [`Condition::NonFiniteInput`], [`Condition::NonFiniteOutput`].
    pub fn evaluate(
        &mut self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        frame: &Frame,
    ) -> Result<Command<N>, Condition> {
        if !(q
            .iter()
            .chain(qd.iter())
            .chain(frame.y.iter())
            .chain(frame.s.iter())
            .all(|v| v.is_finite()))
        {
            return Err(Condition::NonFiniteInput);
        }
        // pose, Jacobian and gravity from one kinematics pass
        let (pose, jc, g) = self.robot.kinematics_and_gravity(q);
        let (r, t) = rt_of(&pose);
        let c = c_of(&r, &t);
        let y = &frame.y[..];
        let s = &frame.s[..];
        let w = &mut self.work;
        (w.r, w.c) = (r, c);
        w.s.copy_from_slice(s);
        let f = &*self.feature;

        for i in 0..self.m {
            w.dy[i] = y[i] - self.y_d[i];
            w.bdy[i] = self.b[i] * w.dy[i];
        }
        f.tick_terms(
            &r,
            &c,
            &self.k,
            s,
            y,
            &w.dy,
            &self.b,
            &self.theta,
            TickTerms {
                a_c: &mut w.a,
                dz_dxi: &mut w.dz,
                z_hat: &mut w.z_hat,
                y_c: &mut w.yc,
            },
            &mut w.scratch,
        );

        // Camera-frame wrench of the image terms: Â_cᵀ BΔy + ½ Σ Δy_i (BΔy)_i ∂ẑ_i/∂ξ.
        let mut wrench = Vector6::zeros();
        for i in 0..self.m {
            let h = 0.5 * w.dy[i] * w.bdy[i];
            for j in 0..6 {
                wrench[j] += w.a[i][j] * w.bdy[i] + h * w.dz[i][j];
            }
        }
        let image_tau = -jc.tr_mul(&wrench);
        w.image_tau.copy_from_slice(image_tau.as_slice());
        let tau = g - self.k1.component_mul(qd) + image_tau;

        // Regressor term of the adaptive law: Yᵀ q̇ = Y_cᵀ ξ.
        let xi = jc * qd;
        let p = self.p;
        for (kk, o) in w.yxi.iter_mut().enumerate() {
            let mut acc = 0.0;
            for row in 0..6 {
                acc += w.yc[row * p + kk] * xi[row];
            }
            *o = acc;
        }

        if !(tau.iter().all(|v| v.is_finite()) && w.yxi.iter().all(|v| v.is_finite())) {
            return Err(Condition::NonFiniteOutput);
        }
        let warning = w.z_hat.iter().position(|z| !(*z > 0.0)).map(|row| {
            Condition::NonPositiveDepthEstimate {
                row,
                z_hat: w.z_hat[row],
            }
        });
        Ok(Command { tau, warning })
    }

    /// One controller tick: the command at the current θ̂, then θ̂ advanced over one
    /// period, `θ̂⁺ = (Γ + T P)⁻¹ (Γ θ̂ − T (Y_cᵀ ξ + r))` (see the [module docs](self)).
    /// Allocation-free; O(dim θ²) beyond the generated functions.
    ///
    /// # Errors
    /// [`Condition::NonFiniteInput`], [`Condition::NonFiniteOutput`]; θ̂ is unchanged then.
    pub fn tick(
        &mut self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        frame: &Frame,
    ) -> Result<Command<N>, Condition> {
        let cmd = self.evaluate(q, qd, frame)?;
        if self.robust.dead_zone > 0.0
            && self
                .work
                .dy
                .iter()
                .all(|d| d.abs() <= self.robust.dead_zone)
        {
            self.robust_stats.dead_zone += 1;
            return Ok(cmd);
        }
        let t = self.period;
        let p = self.p;
        let r = self.history.r_vector();
        let w = &mut self.work;
        // θ̂⁺ = (Γ + T P)⁻¹ (Γ θ̂ − T (Y_cᵀ ξ + r)): a matrix–vector product with the
        // inverse kept from the last stored image (rows independent, no dependency chain).
        let ts = t * self.robust.sigma;
        for i in 0..p {
            w.rhs[i] = self.gamma[i] * (self.theta[i] + ts * self.prior[i]) - t * (w.yxi[i] + r[i]);
        }
        for (i, n) in w.next.iter_mut().enumerate() {
            *n = dot(&self.minv[i * p..(i + 1) * p], &w.rhs);
        }
        if let Some(sc) = self.scale.as_deref() {
            // the constrained implicit step: θ̂⁺ = θ̂_u − μ M⁻¹c with cᵀθ̂⁺ = κ
            let mu = (dot(&sc.c, &w.next) - sc.kappa) / sc.c_minv_c;
            for k in 0..p {
                w.next[k] -= mu * sc.minv_c[k];
            }
        }
        if !w.next.iter().all(|v| v.is_finite()) {
            return Err(Condition::NonFiniteOutput);
        }
        if !self.robust.z_min.is_empty() {
            self.project_depths();
            if !self.work.next.iter().all(|v| v.is_finite()) {
                return Err(Condition::NonFiniteOutput);
            }
        }
        self.theta.copy_from_slice(&self.work.next);
        Ok(cmd)
    }

    /// Sets the robust modifications of the adaptive law ([`Robust`]).
    ///
    /// # Panics
    /// If `z_min` is neither empty nor one value per row, or a value is not finite, or
    /// `dead_zone` is negative or not finite.
    pub fn set_robust(&mut self, robust: Robust) {
        assert!(
            robust.z_min.is_empty() || robust.z_min.len() == self.m,
            "z_min must have m = {} values",
            self.m
        );
        assert!(
            robust.z_min.iter().all(|z| z.is_finite()),
            "z_min must be finite"
        );
        assert!(
            robust.dead_zone >= 0.0 && robust.dead_zone.is_finite(),
            "the dead zone must be ≥ 0"
        );
        assert!(
            robust.sigma >= 0.0 && robust.sigma.is_finite(),
            "σ must be ≥ 0"
        );
        let leak = robust.sigma != self.robust.sigma;
        self.robust = robust;
        if leak {
            // θ₀ = the estimate now; M = (1 + Tσ)Γ + TP
            self.prior.copy_from_slice(&self.theta);
            self.refactor();
            self.refresh_scale();
        }
    }

    /// The robust modifications in use.
    pub fn robust(&self) -> &Robust {
        &self.robust
    }

    /// How often they acted so far.
    pub fn robust_stats(&self) -> RobustStats {
        self.robust_stats
    }

    /// Projects `work.next` Γ-orthogonally onto `{θ : ẑ_i(θ) ≥ z_min_i}` at the pose of
    /// the last evaluation (cyclic projections onto the violated half-spaces, within the
    /// scale hyperplane of a homogeneous feature). Allocation-free.
    fn project_depths(&mut self) {
        const PASSES: usize = 8;
        let (m, p) = (self.m, self.p);
        let f = &*self.feature;
        let w = &mut self.work;
        let z_min = &self.robust.z_min;
        let zhat = |w: &mut Work, theta_is_probe: bool| {
            let (theta, out) = if theta_is_probe {
                (&w.probe[..], &mut w.zk[..])
            } else {
                (&w.next[..], &mut w.zn[..])
            };
            f.z_hat(&w.r, &w.c, &self.k, &w.s, theta, out, &mut w.scratch);
        };
        zhat(w, false);
        if (0..m).all(|i| w.zn[i] >= z_min[i]) {
            return;
        }
        self.robust_stats.projected += 1;
        // η = ∂ẑ/∂θ, exact for ẑ affine in θ: ẑ(θ̂⁺ + e_k) − ẑ(θ̂⁺)
        for k in 0..p {
            w.probe.copy_from_slice(&w.next);
            w.probe[k] += 1.0;
            zhat(w, true);
            for i in 0..m {
                w.eta[i * p + k] = w.zk[i] - w.zn[i];
            }
        }
        for _ in 0..PASSES {
            let mut moved = false;
            // ẑ of the current iterate
            zhat(w, false);
            for i in 0..m {
                if w.zn[i] >= z_min[i] {
                    continue;
                }
                // direction Γ⁻¹ηᵢ, within the scale hyperplane when there is one
                let eta = &w.eta[i * p..(i + 1) * p];
                for k in 0..p {
                    w.dir[k] = self.gamma_inv[k] * eta[k];
                }
                if let Some(sc) = self.scale.as_deref() {
                    let mu = dot(&sc.c, &w.dir) / sc.c_ginv_c;
                    for k in 0..p {
                        w.dir[k] -= mu * sc.ginv_c[k];
                    }
                }
                let gain = dot(eta, &w.dir);
                if !(gain > 0.0) {
                    continue;
                }
                let alpha = (z_min[i] - w.zn[i]) / gain;
                for k in 0..p {
                    w.next[k] += alpha * w.dir[k];
                }
                // the other rows' ẑ move too: update them from η
                for j in 0..m {
                    w.zn[j] += alpha * dot(&w.eta[j * p..(j + 1) * p], &w.dir);
                }
                moved = true;
            }
            if !moved {
                break;
            }
        }
        zhat(w, false);
        if (0..m).any(|i| w.zn[i] < z_min[i] - 1e-9 * z_min[i].abs().max(1.0)) {
            self.robust_stats.infeasible += 1;
        }
    }
}

/// Camera pose at `q` as the feature interface wants it: `(r, t)` with `r` by rows
/// (columns are the camera axes in the base frame) and `t` the camera origin (m).
pub fn camera_rt<const N: usize>(robot: &Robot<N>, q: &SVector<f64, N>) -> (Mat3, Vec3) {
    rt_of(&robot.camera_pose(q))
}

/// A pose as the feature interface wants it: `r` by rows, `t` the origin (m).
pub fn rt_of(pose: &nalgebra::Isometry3<f64>) -> (Mat3, Vec3) {
    let rm = pose.rotation.to_rotation_matrix();
    let rm = rm.matrix();
    let r: Mat3 = [
        [rm[(0, 0)], rm[(0, 1)], rm[(0, 2)]],
        [rm[(1, 0)], rm[(1, 1)], rm[(1, 2)]],
        [rm[(2, 0)], rm[(2, 1)], rm[(2, 2)]],
    ];
    let t = pose.translation.vector;
    (r, [t[0], t[1], t[2]])
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four partial sums: shorter dependency chains than one left-to-right sum.
    let mut s = [0.0; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s[0] += x * y;
    }
    (s[0] + s[1]) + (s[2] + s[3])
}

fn mat_vec(r: &Mat3, c: &Vec3) -> Vec3 {
    let mut out = [0.0; 3];
    for (o, row) in out.iter_mut().zip(r) {
        *o = row[0] * c[0] + row[1] * c[1] + row[2] * c[2];
    }
    out
}
