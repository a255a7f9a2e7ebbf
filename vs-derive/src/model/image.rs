//! The image form of a feature: its value y and its measured signals computed from
//! what a camera image shows of each parameter, derived from the same definition.
//!
//! Each parameter's image is a homogeneous 3-vector `g` in pixels:
//!
//! | kind | `g` | what the image does not show |
//! |---|---|---|
//! | point | its pixel `(u, v, 1)` (any positive multiple) | its depth: `cam(x) = K⁻¹ g` up to scale |
//! | line | its image line `K⁻ᵀ m_c` (any positive multiple) | the scale of `m_c`, and its direction within the plane `m_c` through the camera |
//! | direction | its image direction `(du, dv, 0)` in pixels (any positive multiple) | `cam(u).z` (the paper's orthographic model: `xy(cam(u)) ∝ K̄⁻¹ (du, dv)`) |
//!
//! The feature is evaluated a third time (after the polynomial and the numeric
//! passes) with `cam(p)` built from `g` and those hidden quantities as unknowns of
//! their own ([`Frame::Image`](super::env::Frame)). It is an *image quantity* when
//! none of its outputs and measured signals changes with a hidden quantity or with
//! the scale of any `g`: that is checked at random samples (the values agree to
//! rounding, or they differ by orders of magnitude more), parameter by parameter, so
//! the failure names the parameter. Then the hidden quantities are set to 0 and the
//! result is the generated `from_image`. Orientation is not a hidden quantity: a line's
//! and a direction's `g` must be oriented as the model's (the tracker keeps that).
use super::env::{Env, Frame, ImageLayout, Mode};
use super::{run_items, Algebra, DagAlg, Param};
use crate::dsl::{FeatureDef, Item, ParamKind};
use crate::error::{Error, Result};
use crate::expr::{Dag, NodeId};
use crate::symbols::{Sym, Symbols};
use proc_macro2::Span;
use rand_core::{Rng, SeedableRng};
use std::collections::BTreeMap;

/// y and the measured signals of a feature from the images of its parameters.
#[derive(Clone, Debug)]
pub struct ImageModel {
    /// The expressions. Input `Sym::Lambda(3 i + k)` of the model's layout is component
    /// `k` of parameter `i`'s image (not λ); `Sym::K` and `Sym::Kinv` are the intrinsics.
    pub dag: Dag,
    /// Roots: the feature values y (m).
    pub y: Vec<NodeId>,
    /// Roots: the measured scalars s.
    pub s: Vec<NodeId>,
}

/// Why a feature is not an image quantity: it has no `from_image`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NotImage {
    /// The parameter whose hidden quantity changes an output.
    pub param: String,
    /// The output (`y` row or measured signal) that changes.
    pub output: String,
    /// What changes it, in words.
    pub reason: String,
}

impl std::fmt::Display for NotImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`{}` is not an image quantity: it changes with {} of `{}`, which a camera image does not show",
            self.output, self.reason, self.param
        )
    }
}

/// Random samples of the invariance check.
const SAMPLES: usize = 6;
/// Relative agreement of two evaluations that counts as equal.
const TOL: f64 = 1e-7;

/// The result of one pass in the image frame.
struct Pass {
    dag: Dag,
    y: Vec<NodeId>,
    s: Vec<NodeId>,
    /// Output names in root order (y rows, then measured scalars).
    names: Vec<String>,
}

/// One pass of the definition in the image frame.
fn pass(def: &FeatureDef, params: &[Param], syms: Symbols, layout: ImageLayout) -> Result<Pass> {
    let mut alg = DagAlg {
        syms,
        dag: Dag::new(),
    };
    let mut s_roots = Vec::new();
    let mut names = Vec::new();
    let mut mnames = def.items.iter().filter_map(|i| match i {
        Item::Measured { name, .. } => Some(name.to_string()),
        _ => None,
    });
    let (rows, _) = {
        let mut env = Env {
            alg: &mut alg,
            params,
            names: BTreeMap::new(),
            mode: Mode::Model,
            frame: Frame::Image,
            image: Some(layout),
        };
        run_items(def, &mut env, &mut |env, _i, expr| {
            let v = env.eval(expr)?;
            let v = env.deparam(v);
            let name = mnames.next().unwrap_or_default();
            let (vals, scalar) = super::measured_scalars(&v, expr)?;
            if scalar {
                names.push(name);
            } else {
                names.extend((0..vals.len()).map(|k| format!("{name}[{k}]")));
            }
            s_roots.extend(vals);
            Ok(v)
        })?
    };
    let mut y = Vec::new();
    let mut out_names: Vec<String> = rows.iter().map(|r| r.name.clone()).collect();
    for r in &rows {
        y.push(alg.div(&r.p, &r.z, Span::call_site())?);
    }
    out_names.extend(names);
    Ok(Pass {
        dag: alg.dag,
        y,
        s: s_roots,
        names: out_names,
    })
}

/// Number of hidden quantities of a parameter: its base-frame coordinates (a direct
/// use), then a line's in-plane direction `a` (3) or a direction's `w` (1).
fn hidden_len(kind: ParamKind) -> usize {
    kind.len()
        + match kind {
            ParamKind::Point => 0,
            ParamKind::Direction => 1,
            ParamKind::Line => 3,
        }
}

struct Uniform(rand_xoshiro::SplitMix64);

impl Uniform {
    fn next(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// What one check perturbs of a parameter.
#[derive(Clone, Copy)]
enum Probe {
    /// Its base-frame coordinates (a direct use of the parameter).
    Direct,
    /// The scale of its image `g` (a point's depth, a line's moment).
    Scale,
    /// Its kind's hidden quantity (a line's direction, a direction's `cam(u).z`).
    Kind,
}

fn reason(kind: ParamKind, probe: Probe) -> &'static str {
    match (kind, probe) {
        (_, Probe::Direct) => "the base-frame coordinates (a direct use)",
        (ParamKind::Point, _) => "the depth",
        (ParamKind::Line, Probe::Scale) => "the scale of the moment (the distance)",
        (ParamKind::Line, Probe::Kind) => "the direction within its plane of sight",
        (ParamKind::Direction, Probe::Scale) => "the length of the image direction",
        (ParamKind::Direction, Probe::Kind) => "the depth component `cam(u).z`",
    }
}

/// The image form of a feature, or why it has none.
///
/// # Errors
/// [`NotImage`] naming the parameter and the output when some output or measured
/// signal is not invariant ([the module docs](self)).
pub(super) fn analyze(
    def: &FeatureDef,
    params: &[Param],
    syms: Symbols,
) -> std::result::Result<ImageModel, NotImage> {
    let np = params.len();
    let mut hidden = Vec::with_capacity(np);
    let mut at = 3 * np;
    for p in params {
        hidden.push(at);
        at += hidden_len(p.kind);
    }
    let check_syms = Symbols {
        nl: at,
        ns: 0,
        m: 0,
    };
    let failed = |e: Error| NotImage {
        param: params.first().map(|p| p.name.clone()).unwrap_or_default(),
        output: def.name.to_string(),
        reason: format!("(the image form cannot be evaluated: {e})"),
    };
    let Pass {
        dag: check,
        y: cy,
        s: cs,
        names,
    } = pass(
        def,
        params,
        check_syms,
        ImageLayout {
            hidden: hidden.clone(),
            zero_hidden: false,
        },
    )
    .map_err(failed)?;
    let Pass { dag, y, s, .. } = pass(
        def,
        params,
        syms,
        ImageLayout {
            hidden: hidden.clone(),
            zero_hidden: true,
        },
    )
    .map_err(failed)?;
    let check_roots: Vec<NodeId> = cy.iter().chain(&cs).copied().collect();
    let emit_roots: Vec<NodeId> = y.iter().chain(&s).copied().collect();

    let mut rng = Uniform(rand_xoshiro::SplitMix64::from_seed(
        0x1a6e_u64.to_le_bytes(),
    ));
    let eval = |dag: &Dag, roots: &[NodeId], syms: Symbols, x: &[f64], k: &[[f64; 3]; 3]| {
        let ki = inv_k(k);
        dag.eval(roots, &|v| match syms.sym(v) {
            Sym::Lambda(i) => x[i],
            Sym::K(i, j) => k[i][j],
            Sym::Kinv(i, j) => ki[i][j],
            _ => f64::NAN,
        })
    };
    let same = |a: &[f64], b: &[f64]| -> Option<usize> {
        a.iter()
            .zip(b)
            .position(|(x, y)| (x - y).abs() > TOL * x.abs().max(y.abs()).max(1.0))
    };
    let mut done = 0;
    for _ in 0..20 * SAMPLES {
        if done == SAMPLES {
            break;
        }
        let k = [
            [
                rng.range(500.0, 1000.0),
                rng.range(-2.0, 2.0),
                rng.range(280.0, 360.0),
            ],
            [0.0, rng.range(500.0, 1000.0), rng.range(200.0, 280.0)],
            [0.0, 0.0, 1.0],
        ];
        let mut x = vec![0.0; at];
        for (i, p) in params.iter().enumerate() {
            let g = match p.kind {
                ParamKind::Point => {
                    let w = rng.range(0.5, 3.0);
                    [rng.range(40.0, 600.0) * w, rng.range(40.0, 440.0) * w, w]
                }
                ParamKind::Line => [
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-300.0, 300.0),
                ],
                ParamKind::Direction => [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0],
            };
            x[3 * i..3 * i + 3].copy_from_slice(&g);
        }
        for v in &mut x[3 * np..] {
            *v = rng.range(-1.0, 1.0);
        }
        let base = eval(&check, &check_roots, check_syms, &x, &k);
        if base.iter().any(|v| !v.is_finite() || v.abs() > 1e9) {
            continue;
        }
        done += 1;
        for (i, p) in params.iter().enumerate() {
            for probe in [Probe::Direct, Probe::Kind, Probe::Scale] {
                let mut x2 = x.clone();
                let h = hidden[i];
                match probe {
                    Probe::Direct => {
                        for v in &mut x2[h..h + p.kind.len()] {
                            *v = rng.range(-1.0, 1.0);
                        }
                    }
                    Probe::Scale => {
                        let a = rng.range(0.3, 3.0);
                        for v in &mut x2[3 * i..3 * i + 3] {
                            *v *= a;
                        }
                    }
                    Probe::Kind => {
                        for v in &mut x2[h + p.kind.len()..h + hidden_len(p.kind)] {
                            *v = rng.range(-1.0, 1.0);
                        }
                    }
                }
                let moved = eval(&check, &check_roots, check_syms, &x2, &k);
                if let Some(o) = same(&base, &moved) {
                    return Err(NotImage {
                        param: p.name.clone(),
                        output: names[o].clone(),
                        reason: reason(p.kind, probe).into(),
                    });
                }
            }
        }
        // the emitted form (hidden quantities 0) gives the same values
        let emitted = eval(&dag, &emit_roots, syms, &x[..3 * np], &k);
        if let Some(o) = same(&base, &emitted) {
            return Err(NotImage {
                param: params.first().map(|p| p.name.clone()).unwrap_or_default(),
                output: names[o].clone(),
                reason: "(its value where the hidden quantities are 0)".into(),
            });
        }
    }
    if done < SAMPLES {
        return Err(NotImage {
            param: params.first().map(|p| p.name.clone()).unwrap_or_default(),
            output: names.first().cloned().unwrap_or_default(),
            reason: "(no finite value at random images)".into(),
        });
    }
    Ok(ImageModel { dag, y, s })
}

/// Inverse of an upper-triangular intrinsics matrix (`k[2] = [0, 0, 1]`).
pub(crate) fn inv_k(k: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let (a, d) = (1.0 / k[0][0], 1.0 / k[1][1]);
    let b = -k[0][1] * a * d;
    [
        [a, b, -(k[0][2] * a + k[1][2] * b)],
        [0.0, d, -k[1][2] * d],
        [0.0, 0.0, 1.0],
    ]
}
