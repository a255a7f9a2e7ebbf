//! The adaptive image-based visual-servoing controller (paper §IV, DESIGN §3), generic
//! over any generated [`Feature`] and any robot DOF `N`.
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
//! A tick runs every [`Controller::period`] seconds (27 ms in the paper). It computes τ
//! (held constant until the next tick, zero-order hold, by the caller) and `dθ̂/dt` from
//! the current `q`, `q̇`, the latest camera [`Frame`] and θ̂, then advances θ̂ by one
//! explicit Euler step, `θ̂ ← θ̂ + T dθ̂/dt`. The history term is then stable when
//! `T · λ_max(Γ^{-½} P Γ^{-½}) < 2` ([`History::max_rate`]).
//!
//! A tick never allocates and never returns non-finite numbers: non-finite inputs or
//! outputs are a [`Condition`] error, and a non-positive estimated depth ẑ_i (Assumption 2
//! violated by the estimate) is reported as a [`Condition`] warning in the [`Command`].

use std::marker::PhantomData;

use nalgebra::{SVector, Vector6};

use crate::camera::Frame;
use crate::feature::{c_of, Feature, Mat3, Vec3};
use crate::history::{History, ImageMeta, SelectionPolicy};
use crate::robot::Robot;

/// Controller gains (all diagonal).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains<const N: usize, const M: usize, const P: usize> {
    /// Joint velocity feedback K1 (N·m·s/rad).
    pub k1: [f64; N],
    /// Image error gain B, one per feature row (must be > 0).
    pub b: [f64; M],
    /// Adaptation gain Γ, one per θ component (must be > 0).
    pub gamma: [f64; P],
    /// Image-history gain K3, one per feature row (≥ 0).
    pub k3: [f64; M],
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
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Condition::View(v) => v.fmt(f),
            Condition::NonPositiveDepthEstimate { row, z_hat } => {
                write!(f, "estimated generalized depth of row {row} is not positive (ẑ = {z_hat:.3e})")
            }
            Condition::NonFiniteInput => write!(f, "non-finite controller input (q, q̇ or the image)"),
            Condition::NonFiniteOutput => write!(f, "non-finite controller output (τ or dθ̂/dt)"),
        }
    }
}

/// Output of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const N: usize, const M: usize> {
    /// Joint torques to hold until the next tick (N·m / N).
    pub tau: SVector<f64, N>,
    /// Image error `Δy = y − y_d` of the frame used (feature units).
    pub dy: [f64; M],
    /// Estimated generalized depths ẑ at θ̂.
    pub z_hat: [f64; M],
    /// A non-fatal condition (ẑ ≤ 0), if any.
    pub warning: Option<Condition>,
}

/// The adaptive controller for feature `F` on a robot with `N` joints. See the
/// [module docs](self).
#[derive(Clone, Debug)]
pub struct Controller<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize> {
    robot: Robot<N>,
    k: Mat3,
    k1: SVector<f64, N>,
    b: [f64; M],
    gamma: [f64; P],
    gamma_inv: [f64; P],
    y_d: [f64; M],
    theta: [f64; P],
    history: History<M, P>,
    period: f64,
    _feature: PhantomData<fn() -> F>,
}

impl<F, const N: usize, const M: usize, const P: usize, const L: usize, const S: usize> Controller<F, N, M, P, L, S>
where
    F: Feature<M, P, L, S>,
{
    /// A controller for `robot` (the model used for `g(q)` and `J_c`), intrinsics `k`
    /// (pixels), desired image `y_d`, initial estimate `theta0` (e.g.
    /// `F::theta_of(&lambda_hat0)`), tick period `period` (s), gains and history.
    /// Allocates the history buffers (`P` of dim θ × dim θ) once, here.
    ///
    /// # Panics
    /// If a gain of `B` or `Γ` is not positive and finite, `K1` or `K3` negative, or
    /// `period` not positive.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: Robot<N>,
        k: Mat3,
        y_d: [f64; M],
        theta0: [f64; P],
        period: f64,
        gains: Gains<N, M, P>,
        policy: SelectionPolicy,
        capacity: usize,
    ) -> Self {
        assert!(period > 0.0 && period.is_finite(), "controller period must be > 0");
        assert!(gains.b.iter().all(|b| *b > 0.0 && b.is_finite()), "B must be positive");
        assert!(gains.gamma.iter().all(|g| *g > 0.0 && g.is_finite()), "Γ must be positive");
        assert!(gains.k1.iter().all(|k| *k >= 0.0 && k.is_finite()), "K1 must be ≥ 0");
        assert!(gains.k3.iter().all(|k| *k >= 0.0 && k.is_finite()), "K3 must be ≥ 0");
        Self {
            robot,
            k,
            k1: SVector::from(gains.k1),
            b: gains.b,
            gamma: gains.gamma,
            gamma_inv: gains.gamma.map(|g| 1.0 / g),
            y_d,
            theta: theta0,
            history: History::new(policy, capacity, gains.k3),
            period,
            _feature: PhantomData,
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
    pub fn theta_hat(&self) -> &[f64; P] {
        &self.theta
    }

    /// Replaces θ̂.
    pub fn set_theta_hat(&mut self, theta: [f64; P]) {
        self.theta = theta;
    }

    /// The desired image y_d.
    pub fn desired(&self) -> &[f64; M] {
        &self.y_d
    }

    /// Diagonal of B.
    pub fn b(&self) -> &[f64; M] {
        &self.b
    }

    /// Diagonal of Γ.
    pub fn gamma(&self) -> &[f64; P] {
        &self.gamma
    }

    /// Diagonal of Γ⁻¹.
    pub fn gamma_inv(&self) -> &[f64; P] {
        &self.gamma_inv
    }

    /// The image history.
    pub fn history(&self) -> &History<M, P> {
        &self.history
    }

    /// `T · λ_max(Γ^{-½} P Γ^{-½})`: the explicit Euler update of θ̂ is stable for the
    /// history term when this is below 2 (diagnostics, O(dim θ²) per power iteration).
    pub fn adaptation_stiffness(&self) -> f64 {
        self.period * self.history.max_rate(&self.gamma_inv)
    }

    /// Offers a camera frame to the image history (computes `W`, `ζ` at the frame's pose
    /// if the policy needs them). Returns whether it was stored. Never allocates.
    pub fn offer_frame(&mut self, frame: &Frame<M, S>) -> bool {
        let meta = ImageMeta { t: frame.t, r: frame.r, position: mat_vec(&frame.r, &frame.c), y: frame.y };
        let k = self.k;
        self.history.offer(&meta, || F::w_zeta(&frame.r, &frame.c, &k, &frame.s, &frame.y))
    }

    /// `g(q) − K1 q̇`: the torque to hold when no image is available (N·m).
    pub fn hold_torque(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        self.robot.gravity_torque(q) - self.k1.component_mul(qd)
    }

    /// Computes the command and `dθ̂/dt` at the current θ̂ without changing the state.
    ///
    /// # Errors
    /// [`Condition::NonFiniteInput`], [`Condition::NonFiniteOutput`].
    pub fn evaluate(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        frame: &Frame<M, S>,
        theta_dot: &mut [f64; P],
    ) -> Result<Command<N, M>, Condition> {
        if !(q.iter().chain(qd.iter()).chain(frame.y.iter()).chain(frame.s.iter()).all(|v| v.is_finite())) {
            return Err(Condition::NonFiniteInput);
        }
        let (pose, jc) = self.robot.camera_pose_jacobian(q);
        let rm = pose.rotation.to_rotation_matrix();
        let rm = rm.matrix();
        let r: Mat3 = [
            [rm[(0, 0)], rm[(0, 1)], rm[(0, 2)]],
            [rm[(1, 0)], rm[(1, 1)], rm[(1, 2)]],
            [rm[(2, 0)], rm[(2, 1)], rm[(2, 2)]],
        ];
        let tv = pose.translation.vector;
        let c = c_of(&r, &[tv[0], tv[1], tv[2]]);
        let y = &frame.y;
        let s = &frame.s;
        let theta = &self.theta;

        let mut dy = [0.0; M];
        let mut bdy = [0.0; M];
        for i in 0..M {
            dy[i] = y[i] - self.y_d[i];
            bdy[i] = self.b[i] * dy[i];
        }
        let a = F::a_c(&r, &c, &self.k, s, y, theta);
        let dz = F::dz_dxi(&r, &c, &self.k, s, theta);
        let z_hat = F::z_hat(&r, &c, &self.k, s, theta);

        // Camera-frame wrench of the image terms: Â_cᵀ BΔy + ½ Σ Δy_i (BΔy)_i ∂ẑ_i/∂ξ.
        let mut f = Vector6::zeros();
        for i in 0..M {
            let h = 0.5 * dy[i] * bdy[i];
            for j in 0..6 {
                f[j] += a[i][j] * bdy[i] + h * dz[i][j];
            }
        }
        let g = self.robot.gravity_torque(q);
        let tau = g - self.k1.component_mul(qd) - jc.tr_mul(&f);

        // Adaptation: dθ̂/dt = −Γ⁻¹ (Y_cᵀ ξ + P θ̂ + r).
        let xi = jc * qd;
        let yc = F::y_c(&r, &c, &self.k, s, y, &dy, &self.b);
        self.history.accumulated(theta, theta_dot);
        for (kk, td) in theta_dot.iter_mut().enumerate() {
            let mut acc = *td;
            for row in 0..6 {
                acc += yc[row][kk] * xi[row];
            }
            *td = -self.gamma_inv[kk] * acc;
        }

        if !(tau.iter().all(|v| v.is_finite()) && theta_dot.iter().all(|v| v.is_finite())) {
            return Err(Condition::NonFiniteOutput);
        }
        let warning = z_hat
            .iter()
            .position(|z| !(*z > 0.0))
            .map(|row| Condition::NonPositiveDepthEstimate { row, z_hat: z_hat[row] });
        Ok(Command { tau, dy, z_hat, warning })
    }

    /// One controller tick: the command at the current θ̂, then `θ̂ ← θ̂ + T dθ̂/dt`.
    /// Allocation-free.
    ///
    /// # Errors
    /// [`Condition::NonFiniteInput`], [`Condition::NonFiniteOutput`]; θ̂ is unchanged then.
    pub fn tick(
        &mut self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        frame: &Frame<M, S>,
    ) -> Result<Command<N, M>, Condition> {
        let mut theta_dot = [0.0; P];
        let cmd = self.evaluate(q, qd, frame, &mut theta_dot)?;
        let mut next = self.theta;
        for (t, td) in next.iter_mut().zip(&theta_dot) {
            *t += self.period * td;
        }
        if !next.iter().all(|v| v.is_finite()) {
            return Err(Condition::NonFiniteOutput);
        }
        self.theta = next;
        Ok(cmd)
    }
}

/// Camera pose at `q` as the feature interface wants it: `(r, t)` with `r` by rows
/// (columns are the camera axes in the base frame) and `t` the camera origin (m).
pub fn camera_rt<const N: usize>(robot: &Robot<N>, q: &SVector<f64, N>) -> (Mat3, Vec3) {
    let pose = robot.camera_pose(q);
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

fn mat_vec(r: &Mat3, c: &Vec3) -> Vec3 {
    let mut out = [0.0; 3];
    for (o, row) in out.iter_mut().zip(r) {
        *o = row[0] * c[0] + row[1] * c[1] + row[2] * c[2];
    }
    out
}
