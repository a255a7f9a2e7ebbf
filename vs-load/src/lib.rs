//! A feature definition loaded at run time, as a [`FeatureModel`]: no Rust toolchain,
//! no cargo invocation.
//!
//! [`LoadedFeature::from_source`] runs the generator (`vs_derive`: DSL → polynomials →
//! derivatives → simplification, the same pipeline as a build.rs) and lowers every
//! generated function to a register-machine [`Program`] (`vs_derive::codegen::program`):
//! the same expression trees the Rust emitter prints, evaluated in the same order, so the
//! values are the compiled code's, bit for bit (tested for every built-in in the
//! workspace's tests). The controller and the simulator take it exactly like a compiled
//! feature (`vs_runtime::feature::Compiled`); evaluation never allocates (the registers
//! are the caller's `scratch`, [`FeatureModel::scratch_len`] long) and never panics: a
//! buffer of the wrong length (a programming error) yields NaN outputs, which the
//! controller reports as a non-finite output.
//!
//! ```
//! use vs_runtime::feature::FeatureModel;
//! let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../features/point.vs")).unwrap();
//! let f = vs_load::LoadedFeature::from_source(&src, None).unwrap();
//! let mut theta = vec![0.0; f.info().p];
//! f.theta_of(&[0.1, 0.2, 2.0], &mut theta, &mut vec![0.0; f.scratch_len()]);
//! assert_eq!(theta.len(), f.info().p);
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

use std::path::Path;

use vs_derive::codegen::program::Program;
use vs_derive::compile::{Compiled, FunctionKind, Input};
use vs_runtime::feature::{
    FeatureInfo, FeatureModel, ImageError, Mat3, ObservationBuf, ParamInfo, ParamKind, TickTerms,
    Vec3,
};

/// A feature generated at run time from its definition, evaluated by register-machine
/// programs. See the [crate docs](crate).
#[derive(Clone, Debug)]
pub struct LoadedFeature {
    info: FeatureInfo,
    observe: Program,
    theta_of: Program,
    z_hat: Program,
    a_c: Program,
    dz_dxi: Program,
    y_c: Program,
    w_zeta: Program,
    /// `from_image`, when the feature is an image quantity.
    from_image: Option<Program>,
    /// `a_c`, `dz_dxi`, `z_hat`, `y_c` as one program (shared subexpressions, one call).
    tick: Program,
    /// Output ranges of `tick`, in that order.
    tick_ranges: [std::ops::Range<usize>; 4],
    /// Registers: the largest frame of the programs (the outputs are read from it).
    regs: usize,
}

/// The named input arrays of one call, by [`Input`].
#[derive(Clone, Copy)]
struct Args<'a> {
    r: &'a [f64],
    t: &'a [f64],
    c: &'a [f64],
    k: &'a [f64],
    lambda: &'a [f64],
    s: &'a [f64],
    y: &'a [f64],
    dy: &'a [f64],
    b: &'a [f64],
    theta: &'a [f64],
    image: &'a [f64],
}

const NONE: &[f64] = &[];

impl<'a> Args<'a> {
    fn new() -> Self {
        Args {
            r: NONE,
            t: NONE,
            c: NONE,
            k: NONE,
            lambda: NONE,
            s: NONE,
            y: NONE,
            dy: NONE,
            b: NONE,
            theta: NONE,
            image: NONE,
        }
    }

    /// The camera-pose inputs `r`, `c`, `k` (matrices row-major) and the measured `s`.
    fn pose(r: &'a Mat3, c: &'a Vec3, k: &'a Mat3, s: &'a [f64]) -> Self {
        Args {
            r: r.as_flattened(),
            c,
            k: k.as_flattened(),
            s,
            ..Args::new()
        }
    }

    fn with_theta(self, theta: &'a [f64]) -> Self {
        Args { theta, ..self }
    }

    fn get(&self, i: Input) -> &'a [f64] {
        match i {
            Input::R => self.r,
            Input::T => self.t,
            Input::C => self.c,
            Input::K => self.k,
            Input::Lambda => self.lambda,
            Input::S => self.s,
            Input::Y => self.y,
            Input::Dy => self.dy,
            Input::B => self.b,
            Input::Theta => self.theta,
            Input::Image => self.image,
        }
    }
}

/// The input slices of `p` from `args`, in its order (at most one per [`Input`]).
fn inputs<'a>(p: &Program, args: &Args<'a>) -> ([&'a [f64]; 10], usize) {
    let mut list: [&[f64]; 10] = [NONE; 10];
    let inputs = p.inputs();
    for (slot, &i) in list.iter_mut().zip(inputs) {
        *slot = args.get(i);
    }
    (list, inputs.len().min(10))
}

impl LoadedFeature {
    /// Generates the feature defined by `src` (`file` names it in errors) in the default
    /// (reduced) parameterization and builds its programs.
    ///
    /// # Errors
    /// The generator's located error (file:line:col, what, what to do), or a program
    /// that cannot be built (too large for 32-bit register indices).
    pub fn from_source(src: &str, file: Option<&Path>) -> Result<Self, String> {
        let c = vs_derive::compile_str(src, file).map_err(|e| e.to_string())?;
        Self::from_compiled(&c)
    }

    /// Reads and generates a feature file.
    ///
    /// # Errors
    /// I/O errors naming the file, and those of [`LoadedFeature::from_source`].
    pub fn from_file(path: &Path) -> Result<Self, String> {
        let src = std::fs::read_to_string(path)
            .map_err(|e| format!("error: cannot read {}: {e}", path.display()))?;
        Self::from_source(&src, Some(path))
    }

    /// The programs of an already generated feature.
    ///
    /// # Errors
    /// A program that cannot be built.
    pub fn from_compiled(c: &Compiled) -> Result<Self, String> {
        let model = &c.analysis.model;
        let prog = |kinds: &[FunctionKind]| {
            Program::new(c, kinds)
                .map_err(|e| format!("error: feature `{}`: {kinds:?}: {e:?}", model.name))
        };
        let theta_names = vs_derive::derive::theta_names(model, &c.analysis.derived);
        let params = model
            .params
            .iter()
            .map(|p| {
                Ok(ParamInfo {
                    name: p.name.clone(),
                    kind: ParamKind::from_name(p.kind.name())
                        .ok_or_else(|| format!("error: parameter `{}`: unknown kind", p.name))?,
                    offset: p.offset,
                    len: p.kind.len(),
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        let info = FeatureInfo {
            name: model.name.clone(),
            m: model.rows.len(),
            p: theta_names.len(),
            l: model.syms.nl,
            s: model.syms.ns,
            homogeneous: c.analysis.derived.homogeneous,
            theta_names,
            lambda_names: vs_derive::derive::lambda_names(model),
            params,
            not_image: c.from_image.as_ref().err().map(|e| e.to_string()),
        };
        const TICK: [FunctionKind; 4] = [
            FunctionKind::AC,
            FunctionKind::DzDxi,
            FunctionKind::ZHat,
            FunctionKind::YC,
        ];
        let tick = prog(&TICK)?;
        let tick_ranges = TICK.map(|k| tick.output_range(k).unwrap_or(0..0));
        let observe = prog(&[FunctionKind::Observe])?;
        let w_zeta = prog(&[FunctionKind::WZeta])?;
        let theta_of = prog(&[FunctionKind::ThetaOf])?;
        let z_hat = prog(&[FunctionKind::ZHat])?;
        let a_c = prog(&[FunctionKind::AC])?;
        let dz_dxi = prog(&[FunctionKind::DzDxi])?;
        let y_c = prog(&[FunctionKind::YC])?;
        let from_image = match &c.from_image {
            Ok(_) => Some(prog(&[FunctionKind::FromImage])?),
            Err(_) => None,
        };
        let regs = [
            &observe, &theta_of, &z_hat, &a_c, &dz_dxi, &y_c, &w_zeta, &tick,
        ]
        .into_iter()
        .chain(&from_image)
        .map(|p| p.regs_len())
        .max()
        .unwrap_or(0);
        Ok(LoadedFeature {
            info,
            observe,
            theta_of,
            z_hat,
            a_c,
            dz_dxi,
            y_c,
            w_zeta,
            from_image,
            tick,
            tick_ranges,
            regs,
        })
    }

    /// Runs `p` on `args` into `outs` (its outputs one after the other); NaN outputs
    /// when `scratch` is shorter than [`FeatureModel::scratch_len`] or the lengths of
    /// `outs` do not add up to the program's outputs.
    fn eval(&self, p: &Program, args: &Args<'_>, outs: &mut [&mut [f64]], scratch: &mut [f64]) {
        let (list, n) = inputs(p, args);
        let done = match scratch.get_mut(..self.regs) {
            Some(regs) => p.eval_into(&list[..n], outs, regs).is_ok(),
            None => false,
        };
        if !done {
            outs.iter_mut().for_each(|o| o.fill(f64::NAN));
        }
    }

    /// Runs `p` on `args` and returns its outputs, where it wrote them in `scratch`;
    /// `None` when `scratch` is shorter than [`FeatureModel::scratch_len`].
    fn frame<'s>(&self, p: &Program, args: &Args<'_>, scratch: &'s mut [f64]) -> Option<&'s [f64]> {
        let (list, n) = inputs(p, args);
        p.eval_in(&list[..n], scratch.get_mut(..self.regs)?).ok()
    }
}

impl FeatureModel for LoadedFeature {
    fn info(&self) -> &FeatureInfo {
        &self.info
    }

    fn scratch_len(&self) -> usize {
        self.regs
    }

    fn observe(
        &self,
        r: &Mat3,
        t: &Vec3,
        k: &Mat3,
        lambda: &[f64],
        out: &mut ObservationBuf,
        scratch: &mut [f64],
    ) {
        let (m, s) = (self.info.m, self.info.s);
        let args = Args {
            r: r.as_flattened(),
            t,
            k: k.as_flattened(),
            lambda,
            ..Args::new()
        };
        let Some(outs) = self.frame(&self.observe, &args, scratch) else {
            out.y.fill(f64::NAN);
            return;
        };
        if out.y.len() != m || out.s.len() != s || out.z.len() != m {
            out.y.fill(f64::NAN);
            return;
        }
        out.y.copy_from_slice(&outs[..m]);
        out.s.copy_from_slice(&outs[m..m + s]);
        out.z.copy_from_slice(&outs[m + s..2 * m + s]);
        // the same reduction as the generated `observe` (`bbox_of` over (u, v, depth))
        let (mut md, mut bb) = (
            f64::INFINITY,
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
        );
        for p in outs[2 * m + s..].chunks_exact(3) {
            md = md.min(p[2]);
            bb[0] = bb[0].min(p[0]);
            bb[1] = bb[1].min(p[1]);
            bb[2] = bb[2].max(p[0]);
            bb[3] = bb[3].max(p[1]);
        }
        out.min_depth = md;
        out.bbox = bb;
    }

    fn theta_of(&self, lambda: &[f64], theta: &mut [f64], scratch: &mut [f64]) {
        let args = Args {
            lambda,
            ..Args::new()
        };
        self.eval(&self.theta_of, &args, &mut [theta], scratch);
    }

    fn z_hat(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        theta: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        let args = Args::pose(r, c, k, s).with_theta(theta);
        self.eval(&self.z_hat, &args, &mut [out], scratch);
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
        scratch: &mut [f64],
    ) {
        let args = Args {
            y,
            ..Args::pose(r, c, k, s).with_theta(theta)
        };
        self.eval(&self.a_c, &args, &mut [out.as_flattened_mut()], scratch);
    }

    fn dz_dxi(
        &self,
        r: &Mat3,
        c: &Vec3,
        k: &Mat3,
        s: &[f64],
        theta: &[f64],
        out: &mut [[f64; 6]],
        scratch: &mut [f64],
    ) {
        let args = Args::pose(r, c, k, s).with_theta(theta);
        self.eval(&self.dz_dxi, &args, &mut [out.as_flattened_mut()], scratch);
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
        scratch: &mut [f64],
    ) {
        let args = Args {
            y,
            dy,
            b,
            ..Args::pose(r, c, k, s)
        };
        self.eval(&self.y_c, &args, &mut [out], scratch);
    }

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
        let args = Args {
            y,
            dy,
            b,
            ..Args::pose(r, c, k, s).with_theta(theta)
        };
        let mut dst: [&mut [f64]; 4] = [
            out.a_c.as_flattened_mut(),
            out.dz_dxi.as_flattened_mut(),
            out.z_hat,
            out.y_c,
        ];
        if dst
            .iter()
            .zip(&self.tick_ranges)
            .all(|(d, r)| d.len() == r.len())
        {
            self.eval(&self.tick, &args, &mut dst, scratch);
        } else {
            dst.iter_mut().for_each(|d| d.fill(f64::NAN));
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
        scratch: &mut [f64],
    ) {
        let args = Args {
            y,
            ..Args::pose(r, c, k, s)
        };
        if zeta.len() == self.info.m {
            self.eval(&self.w_zeta, &args, &mut [w, zeta], scratch);
        } else {
            w.fill(f64::NAN);
            zeta.fill(f64::NAN);
        }
    }

    fn y_from_image(
        &self,
        k: &Mat3,
        image: &[[f64; 3]],
        y: &mut [f64],
        s: &mut [f64],
        scratch: &mut [f64],
    ) -> Result<(), ImageError> {
        let Some(p) = &self.from_image else {
            return Err(ImageError::NotImage);
        };
        vs_runtime::feature::check_image_call(&self.info, image, y, s)?;
        let args = Args {
            k: k.as_flattened(),
            image: image.as_flattened(),
            ..Args::new()
        };
        let Some(outs) = self.frame(p, &args, scratch) else {
            return Err(ImageError::BufferLen);
        };
        if !outs.iter().all(|x| x.is_finite()) {
            return Err(ImageError::NonFinite);
        }
        let (a, b) = outs.split_at(y.len());
        y.copy_from_slice(a);
        s.copy_from_slice(b);
        Ok(())
    }
}
