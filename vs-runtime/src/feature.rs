//! The interface between generated feature code and the runtime.
//!
//! Every generated feature module implements [`Feature`] on its unit struct
//! `Feature` (e.g. `vs_generated::angle::Feature`). The const parameters are
//! the feature's sizes: `M` rows of y, `P = dim θ`, `L` unknown scalars λ and
//! `S` measured scalars. All arrays are fixed-size; nothing allocates.
//!
//! Conventions (DESIGN §1): `r` is the camera rotation in the base frame (its
//! columns are the camera axes), `t` the camera origin in the base frame (m),
//! `c = rᵀ t`, `k` the intrinsics (pixels), twists are `(v, ω)` in the camera
//! frame, linear part first.

/// 3 × 3 matrix by rows.
pub type Mat3 = [[f64; 3]; 3];
/// 3-vector.
pub type Vec3 = [f64; 3];

/// What the camera sees of a feature at one pose (simulation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation<const M: usize, const S: usize> {
    /// Feature value y.
    pub y: [f64; M],
    /// Measured signals s (e.g. unit directions in the image).
    pub s: [f64; S],
    /// True generalized depths z (for V of eq. 24 and the checks).
    pub z: [f64; M],
    /// Smallest camera depth of the feature's points (m), +∞ if it has none.
    pub min_depth: f64,
    /// Pixel bounding box of the feature's points `[u_min, v_min, u_max, v_max]`
    /// (the empty box `[+∞, +∞, −∞, −∞]` when the feature has no points).
    pub bbox: [f64; 4],
}

/// A generated image feature.
pub trait Feature<const M: usize, const P: usize, const L: usize, const S: usize> {
    /// Feature name (the file name of its definition).
    const NAME: &'static str;
    /// Names of θ's monomials, in θ's order.
    const THETA_NAMES: [&'static str; P];
    /// Names of the λ components, in λ's order.
    const LAMBDA_NAMES: [&'static str; L];
    /// The unknown parameters: (name, kind `point` / `direction` / `line`, offset in λ, length).
    const PARAMS: &'static [(&'static str, &'static str, usize, usize)];
    /// `p` and `z` have no θ-free part, so θ and sθ give the same image: θ is at most
    /// identifiable up to scale, and the controller fixes the scale
    /// ([`crate::controller`], "Scale").
    const HOMOGENEOUS: bool;

    /// True y, measured signals, depths and point pixels at camera pose (r, t).
    fn observe(r: &Mat3, t: &Vec3, k: &Mat3, lambda: &[f64; L]) -> Observation<M, S>;
    /// θ from a guess of λ (the monomial map).
    fn theta_of(lambda: &[f64; L]) -> [f64; P];
    /// Generalized depths `ẑ = η θ + γ`.
    fn z_hat(r: &Mat3, c: &Vec3, k: &Mat3, s: &[f64; S], theta: &[f64; P]) -> [f64; M];
    /// Depth-independent interaction matrix (camera form), `Z ẏ = A_c ξ`.
    fn a_c(
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64; S],
        y: &[f64; M],
        theta: &[f64; P],
    ) -> [[f64; 6]; M];
    /// `∂ẑ_i/∂ξ` (rows of 6).
    fn dz_dxi(r: &Mat3, c: &Vec3, k: &Mat3, s: &[f64; S], theta: &[f64; P]) -> [[f64; 6]; M];
    /// Regressor `Y_c` (6 × P) of eq. 16 in camera form, for error `dy` and gains `b`.
    fn y_c(
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64; S],
        y: &[f64; M],
        dy: &[f64; M],
        b: &[f64; M],
    ) -> [[f64; P]; 6];
    /// `W` (M × P) and `ζ` (M) of eq. 20–21: `e = W θ̂ + ζ`.
    fn w_zeta(
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64; S],
        y: &[f64; M],
    ) -> ([[f64; P]; M], [f64; M]);
    /// `None` when y and s are image quantities ([`Feature::from_image`] works), else
    /// the generator's reason: the output, the parameter and what of it the image does
    /// not show.
    const NOT_IMAGE: Option<&'static str>;
    /// y and s from what a camera image shows of the parameters, `image[i]` the image
    /// of parameter `i` ([`Feature::PARAMS`]' order) as a homogeneous 3-vector in pixels
    /// ([`ImageError`]'s docs list the forms).
    ///
    /// # Errors
    /// [`ImageError::NotImage`] for a feature that is not an image quantity,
    /// [`ImageError::Count`] for a wrong number of images, [`ImageError::NonFinite`]
    /// when an input or a result is not finite (a degenerate image).
    fn from_image(k: &Mat3, image: &[[f64; 3]]) -> Result<([f64; M], [f64; S]), ImageError>;
}

/// Why [`Feature::from_image`] (or [`FeatureModel::y_from_image`]) gave no values.
///
/// The image of a parameter is a homogeneous 3-vector in pixels, any positive multiple:
/// a point's pixel `(u, v, 1)`; a line's image line `g` (the pixels `p` with
/// `g · (p, 1) = 0`, equal to `K⁻ᵀ m_c` up to scale); a direction's image direction
/// `(du, dv, 0)` (the paper's orthographic model of a direction). Lines and directions
/// are oriented as the model's: a tracker keeps the orientation from frame to frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageError {
    /// The feature is not an image quantity ([`Feature::NOT_IMAGE`],
    /// [`FeatureInfo::not_image`] say why): it has no function from images.
    NotImage,
    /// `expected` images (one per parameter), `found` given.
    Count {
        /// Number of parameters.
        expected: usize,
        /// Number of images given.
        found: usize,
    },
    /// An input or a result is not finite (e.g. a point at infinity, a zero line).
    NonFinite,
    /// The `y` or `s` buffer has not the feature's length (a programming error).
    BufferLen,
}

impl core::fmt::Display for ImageError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ImageError::NotImage => f.write_str("the feature is not an image quantity"),
            ImageError::Count { expected, found } => {
                write!(
                    f,
                    "{found} images given, the feature has {expected} parameters"
                )
            }
            ImageError::NonFinite => f.write_str("a degenerate image: non-finite value"),
            ImageError::BufferLen => f.write_str("the y or s buffer has the wrong length"),
        }
    }
}

impl std::error::Error for ImageError {}

/// The checks of a [`FeatureModel::y_from_image`] call that do not depend on how the
/// feature is evaluated: one image per parameter of `info` ([`ImageError::Count`]),
/// buffers of `m` and `s` values ([`ImageError::BufferLen`]), finite images
/// ([`ImageError::NonFinite`]).
///
/// # Errors
/// The first of those that fails.
pub fn check_image_call(
    info: &FeatureInfo,
    image: &[[f64; 3]],
    y: &[f64],
    s: &[f64],
) -> Result<(), ImageError> {
    if image.len() != info.params.len() {
        return Err(ImageError::Count {
            expected: info.params.len(),
            found: image.len(),
        });
    }
    if y.len() != info.m || s.len() != info.s {
        return Err(ImageError::BufferLen);
    }
    if !image.iter().flatten().all(|x| x.is_finite()) {
        return Err(ImageError::NonFinite);
    }
    Ok(())
}

/// `v` if every value is finite, else [`ImageError::NonFinite`] (what generated
/// `from_image` wrappers return).
pub fn finite_image<const M: usize, const S: usize>(
    v: ([f64; M], [f64; S]),
) -> Result<([f64; M], [f64; S]), ImageError> {
    if v.0.iter().chain(&v.1).all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(ImageError::NonFinite)
    }
}

/// `c = rᵀ t`.
pub fn c_of(r: &Mat3, t: &Vec3) -> Vec3 {
    let mut c = [0.0; 3];
    for (i, ci) in c.iter_mut().enumerate() {
        *ci = r[0][i] * t[0] + r[1][i] * t[1] + r[2][i] * t[2];
    }
    c
}

/// The image of one parameter seen by a camera at pose (r, t) with intrinsics `k`, in
/// the form [`Feature::from_image`] takes ([`ImageError`]'s docs): a point's
/// homogeneous pixel `K Rᵀ (x − t)` (scaled by its depth), a line's image line
/// `K⁻ᵀ Rᵀ (m − t × u)` (DESIGN §1), a direction's orthographic image direction
/// `K (Rᵀu)_xy` with 0 as third component. `lambda` is the parameter's slice of λ
/// (base frame); a slice too short for `kind` gives NaN.
pub fn param_image(kind: ParamKind, r: &Mat3, t: &Vec3, k: &Mat3, lambda: &[f64]) -> [f64; 3] {
    let rt = |v: [f64; 3]| -> [f64; 3] {
        core::array::from_fn(|i| r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2])
    };
    let kv = |v: [f64; 3]| -> [f64; 3] {
        core::array::from_fn(|i| k[i][0] * v[0] + k[i][1] * v[1] + k[i][2] * v[2])
    };
    let at = |i: usize| lambda.get(i).copied().unwrap_or(f64::NAN);
    match kind {
        ParamKind::Point => kv(rt([at(0) - t[0], at(1) - t[1], at(2) - t[2]])),
        ParamKind::Direction => {
            let u = rt([at(0), at(1), at(2)]);
            kv([u[0], u[1], 0.0])
        }
        ParamKind::Line => {
            let u = [at(0), at(1), at(2)];
            let txu = [
                t[1] * u[2] - t[2] * u[1],
                t[2] * u[0] - t[0] * u[2],
                t[0] * u[1] - t[1] * u[0],
            ];
            let m = rt([at(3) - txu[0], at(4) - txu[1], at(5) - txu[2]]);
            // K⁻ᵀ m for K = [[fu, s, u0], [0, fv, v0], [0, 0, 1]]: solve Kᵀ g = m
            let g0 = m[0] / k[0][0];
            let g1 = (m[1] - k[0][1] * g0) / k[1][1];
            [g0, g1, m[2] - k[0][2] * g0 - k[1][2] * g1]
        }
    }
}

/// Pixel bounding box and smallest depth of `(u, v, depth)` points.
pub fn bbox_of(points: &[[f64; 3]]) -> (f64, [f64; 4]) {
    let mut min_depth = f64::INFINITY;
    let mut bb: [f64; 4] = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in points {
        min_depth = min_depth.min(p[2]);
        bb[0] = bb[0].min(p[0]);
        bb[1] = bb[1].min(p[1]);
        bb[2] = bb[2].max(p[0]);
        bb[3] = bb[3].max(p[1]);
    }
    (min_depth, bb)
}

/// The kind of an unknown geometric parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamKind {
    /// A 3-D point `[x, y, z]` (m, base frame).
    Point,
    /// A direction `[u_x, u_y, u_z]` (unit vector, base frame).
    Direction,
    /// A Plücker line `[u; m]` (unit direction, moment m = p × u in m; DESIGN §1).
    Line,
}

impl ParamKind {
    /// The DSL's name of the kind (`point`, `direction`, `line`).
    pub fn name(self) -> &'static str {
        match self {
            ParamKind::Point => "point",
            ParamKind::Direction => "direction",
            ParamKind::Line => "line",
        }
    }

    /// The kind named `name` in the DSL, if any.
    pub fn from_name(name: &str) -> Option<ParamKind> {
        match name {
            "point" => Some(ParamKind::Point),
            "direction" => Some(ParamKind::Direction),
            "line" => Some(ParamKind::Line),
            _ => None,
        }
    }
}

/// One unknown parameter of a feature: its slice `lambda[offset..offset + len]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamInfo {
    /// Name in the feature definition.
    pub name: String,
    /// Kind.
    pub kind: ParamKind,
    /// Offset in λ.
    pub offset: usize,
    /// Number of scalars (3 or 6).
    pub len: usize,
}

/// What a feature is, independent of how its functions are evaluated: its name, sizes
/// and the names of θ's and λ's components.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureInfo {
    /// Feature name (the file name of its definition).
    pub name: String,
    /// Rows of y.
    pub m: usize,
    /// dim θ (in the generated parameterization).
    pub p: usize,
    /// dim λ.
    pub l: usize,
    /// Number of measured scalars s.
    pub s: usize,
    /// See [`Feature::HOMOGENEOUS`].
    pub homogeneous: bool,
    /// θ's component names, in θ's order.
    pub theta_names: Vec<String>,
    /// λ's component names, in λ's order.
    pub lambda_names: Vec<String>,
    /// The unknown parameters, in λ's order.
    pub params: Vec<ParamInfo>,
    /// `None` when the feature's y and s are image quantities (it can be measured from
    /// images, [`FeatureModel::y_from_image`]), else the generator's reason
    /// ([`Feature::NOT_IMAGE`]).
    pub not_image: Option<String>,
}

impl FeatureInfo {
    /// True when some parameter is a point (the camera then puts its pixel noise on the
    /// points' images, [`crate::camera`]).
    pub fn has_points(&self) -> bool {
        self.params.iter().any(|p| p.kind == ParamKind::Point)
    }
}

/// What the camera sees of a feature at one pose, in buffers sized once for the feature
/// ([`ObservationBuf::new`]): the runtime-sized form of [`Observation`].
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationBuf {
    /// Feature value y (m).
    pub y: Vec<f64>,
    /// Measured signals s.
    pub s: Vec<f64>,
    /// True generalized depths z (m).
    pub z: Vec<f64>,
    /// Smallest camera depth of the feature's points (m), +∞ if it has none.
    pub min_depth: f64,
    /// Pixel bounding box of the feature's points `[u_min, v_min, u_max, v_max]`.
    pub bbox: [f64; 4],
}

impl ObservationBuf {
    /// Zeroed buffers for feature `info` (allocates; once, outside any loop).
    pub fn new(info: &FeatureInfo) -> Self {
        Self {
            y: vec![0.0; info.m],
            s: vec![0.0; info.s],
            z: vec![0.0; info.m],
            min_depth: f64::INFINITY,
            bbox: [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
        }
    }
}

/// The outputs of [`FeatureModel::tick_terms`]: `Â_c` (m rows of 6), `∂ẑ/∂ξ` (m rows of
/// 6), ẑ (m) and `Y_c` (6 × p, row-major).
#[derive(Debug)]
pub struct TickTerms<'a> {
    /// `Â_c`.
    pub a_c: &'a mut [[f64; 6]],
    /// `∂ẑ/∂ξ`.
    pub dz_dxi: &'a mut [[f64; 6]],
    /// ẑ.
    pub z_hat: &'a mut [f64],
    /// `Y_c`.
    pub y_c: &'a mut [f64],
}

/// A feature whose sizes are known at run time: what the controller, the camera and the
/// simulator work with. It is object safe, so one controller type serves a feature
/// compiled into the program ([`Compiled`], the generated module of `vs_generated` or of
/// a user's build.rs) and one loaded from a `.vs` file at run time (an interpreted
/// program, `vs_derive`), behind `Arc<dyn FeatureModel>`.
///
/// Slices have the lengths of [`FeatureModel::info`] (`m`, `p`, `l`, `s`); matrices are
/// row-major (`a_c`, `dz_dxi`: m rows of 6; `y_c`: 6 × p; `w`: m × p). Every method takes a
/// `scratch` buffer of at least [`FeatureModel::scratch_len`] numbers (the registers of an
/// interpreted program; a compiled feature needs none), so evaluation never allocates and
/// one model can be shared by threads, each with its own scratch.
///
/// # Panics
/// Implementations may panic when a slice does not have its documented length (a
/// programming error; the controller and the simulator size every buffer from `info`).
pub trait FeatureModel: Send + Sync {
    /// Name, sizes and component names.
    fn info(&self) -> &FeatureInfo;
    /// Length of the `scratch` buffer the methods need.
    fn scratch_len(&self) -> usize {
        0
    }
    /// True y, measured signals, depths and point pixels at camera pose (r, t), into `out`.
    #[allow(clippy::too_many_arguments)]
    fn observe(
        &self,
        r: &Mat3,
        t: &Vec3,
        k: &Mat3,
        lambda: &[f64],
        out: &mut ObservationBuf,
        scratch: &mut [f64],
    );
    /// θ from a guess of λ (the monomial map), into `theta`.
    fn theta_of(&self, lambda: &[f64], theta: &mut [f64], scratch: &mut [f64]);
    /// Generalized depths `ẑ = η θ + γ`, into `out` (m).
    #[allow(clippy::too_many_arguments)]
    fn z_hat(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        theta: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    );
    /// Depth-independent interaction matrix (camera form), `Z ẏ = A_c ξ`, into `out`.
    #[allow(clippy::too_many_arguments)]
    fn a_c(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        theta: &[f64],
        out: &mut [[f64; 6]],
        scratch: &mut [f64],
    );
    /// `∂ẑ_i/∂ξ`, into `out` (m rows of 6).
    #[allow(clippy::too_many_arguments)]
    fn dz_dxi(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        theta: &[f64],
        out: &mut [[f64; 6]],
        scratch: &mut [f64],
    );
    /// Regressor `Y_c` (6 × p, row-major) of eq. 16 in camera form, into `out`.
    #[allow(clippy::too_many_arguments)]
    fn y_c(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        dy: &[f64],
        b: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    );
    /// Everything one controller tick needs at once: [`FeatureModel::a_c`],
    /// [`FeatureModel::dz_dxi`], [`FeatureModel::z_hat`] at θ̂ and [`FeatureModel::y_c`]
    /// for the error `dy` and gains `b`, into `out`. The default calls the four methods;
    /// an implementation may share their common subexpressions (a loaded feature runs
    /// them as one program) but must give the same values.
    #[allow(clippy::too_many_arguments)]
    fn tick_terms(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        dy: &[f64],
        b: &[f64],
        theta: &[f64],
        out: TickTerms<'_>,
        scratch: &mut [f64],
    ) {
        self.a_c(r, c, k, s, y, theta, out.a_c, scratch);
        self.dz_dxi(r, c, k, s, theta, out.dz_dxi, scratch);
        self.z_hat(r, c, k, s, theta, out.z_hat, scratch);
        self.y_c(r, c, k, s, y, dy, b, out.y_c, scratch);
    }
    /// `W` (m × p, row-major) and `ζ` (m) of eq. 20–21, into `w` and `zeta`.
    #[allow(clippy::too_many_arguments)]
    fn w_zeta(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        w: &mut [f64],
        zeta: &mut [f64],
        scratch: &mut [f64],
    );
    /// y (m) and s from the images of the parameters ([`Feature::from_image`]), into
    /// `y` and `s`; on an error they are left as they were.
    ///
    /// # Errors
    /// As [`Feature::from_image`]; also [`ImageError::BufferLen`] when `y` or `s` has
    /// the wrong length.
    fn y_from_image(
        &self,
        k: &Mat3,
        image: &[[f64; 3]],
        y: &mut [f64],
        s: &mut [f64],
        scratch: &mut [f64],
    ) -> Result<(), ImageError>;
}

/// A compiled [`Feature`] as a [`FeatureModel`]: the generated functions, called through
/// fixed-size arrays (the slices are reinterpreted, not copied, on the way in; results are
/// copied out). Build it with [`Compiled::new`], e.g.
/// `Compiled::<angle::Feature, { angle::M }, { angle::THETA_DIM }, { angle::LAMBDA_DIM },
/// { angle::MEAS_DIM }>::new()`, or with `vs_generated::model(name)`.
pub struct Compiled<F, const M: usize, const P: usize, const L: usize, const S: usize> {
    info: FeatureInfo,
    _feature: core::marker::PhantomData<fn() -> F>,
}

impl<F, const M: usize, const P: usize, const L: usize, const S: usize> core::fmt::Debug
    for Compiled<F, M, P, L, S>
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Compiled({})", self.info.name)
    }
}

impl<F, const M: usize, const P: usize, const L: usize, const S: usize> Compiled<F, M, P, L, S>
where
    F: Feature<M, P, L, S>,
{
    /// The model of `F` (allocates its names once).
    pub fn new() -> Self {
        let params = F::PARAMS
            .iter()
            .map(|&(name, kind, offset, len)| ParamInfo {
                name: name.to_string(),
                // the generator emits only these three names (vs_derive's ParamKind)
                kind: ParamKind::from_name(kind).unwrap_or(ParamKind::Point),
                offset,
                len,
            })
            .collect();
        Self {
            info: FeatureInfo {
                name: F::NAME.to_string(),
                m: M,
                p: P,
                l: L,
                s: S,
                homogeneous: F::HOMOGENEOUS,
                theta_names: F::THETA_NAMES.iter().map(|s| s.to_string()).collect(),
                lambda_names: F::LAMBDA_NAMES.iter().map(|s| s.to_string()).collect(),
                params,
                not_image: F::NOT_IMAGE.map(str::to_string),
            },
            _feature: core::marker::PhantomData,
        }
    }
}

impl<F, const M: usize, const P: usize, const L: usize, const S: usize> Default
    for Compiled<F, M, P, L, S>
where
    F: Feature<M, P, L, S>,
{
    fn default() -> Self {
        Self::new()
    }
}

/// [`Compiled::new`] of a generated feature module, by its path: the sizes are the
/// module's constants (`M`, `THETA_DIM`, `LAMBDA_DIM`, `MEAS_DIM`).
///
/// ```text
/// let f: std::sync::Arc<dyn vs_runtime::feature::FeatureModel> =
///     std::sync::Arc::new(vs_runtime::compiled!(vs_generated::raw::area_paper));
/// ```
#[macro_export]
macro_rules! compiled {
    ($module:path) => {{
        use $module as module;
        $crate::feature::Compiled::<
            module::Feature,
            { module::M },
            { module::THETA_DIM },
            { module::LAMBDA_DIM },
            { module::MEAS_DIM },
        >::new()
    }};
}

/// `x` as a fixed-size array reference (no copy).
#[inline(always)]
fn arr<const K: usize>(x: &[f64]) -> &[f64; K] {
    x.try_into()
        .expect("FeatureModel: a slice does not have the feature's size")
}

impl<F, const M: usize, const P: usize, const L: usize, const S: usize> FeatureModel
    for Compiled<F, M, P, L, S>
where
    F: Feature<M, P, L, S>,
{
    fn info(&self) -> &FeatureInfo {
        &self.info
    }

    fn observe(
        &self,
        r: &Mat3,
        t: &Vec3,
        k: &Mat3,
        lambda: &[f64],
        out: &mut ObservationBuf,
        _scratch: &mut [f64],
    ) {
        let o = F::observe(r, t, k, arr::<L>(lambda));
        out.y.copy_from_slice(&o.y);
        out.s.copy_from_slice(&o.s);
        out.z.copy_from_slice(&o.z);
        out.min_depth = o.min_depth;
        out.bbox = o.bbox;
    }

    fn theta_of(&self, lambda: &[f64], theta: &mut [f64], _scratch: &mut [f64]) {
        theta.copy_from_slice(&F::theta_of(arr::<L>(lambda)));
    }

    fn z_hat(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        theta: &[f64],
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        out.copy_from_slice(&F::z_hat(r, c, k, arr::<S>(s), arr::<P>(theta)));
    }

    fn a_c(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        theta: &[f64],
        out: &mut [[f64; 6]],
        _scratch: &mut [f64],
    ) {
        out.copy_from_slice(&F::a_c(r, c, k, arr::<S>(s), arr::<M>(y), arr::<P>(theta)));
    }

    fn dz_dxi(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        theta: &[f64],
        out: &mut [[f64; 6]],
        _scratch: &mut [f64],
    ) {
        out.copy_from_slice(&F::dz_dxi(r, c, k, arr::<S>(s), arr::<P>(theta)));
    }

    fn y_c(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        dy: &[f64],
        b: &[f64],
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let yc = F::y_c(r, c, k, arr::<S>(s), arr::<M>(y), arr::<M>(dy), arr::<M>(b));
        for (o, row) in out.chunks_exact_mut(P.max(1)).zip(&yc) {
            o.copy_from_slice(row);
        }
    }

    fn w_zeta(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        y: &[f64],
        w: &mut [f64],
        zeta: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let (wm, z) = F::w_zeta(r, c, k, arr::<S>(s), arr::<M>(y));
        for (o, row) in w.chunks_exact_mut(P.max(1)).zip(&wm) {
            o.copy_from_slice(row);
        }
        zeta.copy_from_slice(&z);
    }

    fn y_from_image(
        &self,
        k: &Mat3,
        image: &[[f64; 3]],
        y: &mut [f64],
        s: &mut [f64],
        _scratch: &mut [f64],
    ) -> Result<(), ImageError> {
        check_image_call(&self.info, image, y, s)?;
        let (Ok(y), Ok(s)) = (<&mut [f64; M]>::try_from(y), <&mut [f64; S]>::try_from(s)) else {
            return Err(ImageError::BufferLen);
        };
        (*y, *s) = F::from_image(k, image)?;
        Ok(())
    }
}
