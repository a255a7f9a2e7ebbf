//! Identifiability of θ (DESIGN §4, condition iii), numerically, for
//! `vs inspect --identifiability`; the exact part is
//! [`vs_derive::derive::Derived::structural`].
//!
//! * **On the constraint manifold**: the rank of the coefficient map
//!   θ ↦ (ξθ, ηθ) sampled at random *valid* known quantities (R a rotation,
//!   measured signals computed from some geometry): relations that hold only
//!   because RᵀR = I or a signal is a unit vector lower it below the exact rank.
//!   ξ and η come out of the generated `w_zeta`: `W(y = 0) = −ξ`,
//!   `W(y = 1) − W(y = 0) = η`.
//! * **Generic**: the rank of the stacked `W_j` of many views of one fixed true
//!   geometry against the number of images, its null space, and whether θ
//!   itself spans (part of) it: the scale of a homogeneous feature (`W θ = −ζ = 0`).
//!
//! Ranks are numerical: rows scaled to unit norm, columns to unit norm (the
//! monomials have different units), singular values relative to the largest;
//! the rank counts those above [`TOL`], and the *gap* (smallest kept over
//! largest dropped singular value) says how clear the cut is.
use nalgebra::DMatrix;
use vs_derive::compile::{Compiled, FunctionKind};
use vs_derive::identify::Sampler;

/// Relative singular-value threshold of the numerical ranks.
pub const TOL: f64 = 1e-9;

/// The intrinsics of the generic analysis: one camera for all views.
const K: [[f64; 3]; 3] = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];

/// A numerical rank with its evidence.
#[derive(Clone, Debug)]
pub struct NumRank {
    /// Number of singular values above `TOL` (relative).
    pub rank: usize,
    /// Singular values, largest first, relative to the largest.
    pub singular: Vec<f64>,
    /// Smallest kept over largest dropped singular value (∞ at full rank).
    pub gap: f64,
}

/// Rank of the rows (each `p` long) after column scaling, and the null space in θ
/// coordinates (unit vectors; empty unless there are at least `p` rows).
fn num_rank(rows: &[f64], p: usize) -> (NumRank, Vec<Vec<f64>>) {
    let mut w = DMatrix::from_row_slice(rows.len() / p.max(1), p, rows);
    let mut colnorm = vec![1.0; p];
    for (k, mut col) in w.column_iter_mut().enumerate() {
        let nrm = col.norm();
        if nrm > 0.0 {
            col /= nrm;
            colnorm[k] = nrm;
        }
    }
    let svd = w.svd(false, true);
    let mut null_space = Vec::new();
    if let Some(vt) = &svd.v_t {
        let top = svd
            .singular_values
            .iter()
            .copied()
            .fold(0.0, f64::max)
            .max(1e-300);
        if vt.nrows() == p {
            for i in 0..p {
                if svd.singular_values[i] / top <= TOL {
                    // W_scaled = W D⁻¹: W δ = 0 ⇔ W_scaled (D δ) = 0
                    let u: Vec<f64> = (0..p).map(|k| vt[(i, k)] / colnorm[k]).collect();
                    let nrm = u.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
                    null_space.push(u.iter().map(|x| x / nrm).collect());
                }
            }
        }
    }
    let mut s: Vec<f64> = svd.singular_values.iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s.resize(p, 0.0);
    let top = s.first().copied().unwrap_or(0.0).max(1e-300);
    let singular: Vec<f64> = s.iter().map(|x| x / top).collect();
    let rank = singular.iter().filter(|&&x| x > TOL).count();
    let gap = if rank == p || rank == 0 {
        f64::INFINITY
    } else {
        singular[rank - 1] / singular[rank].max(1e-300)
    };
    (
        NumRank {
            rank,
            singular,
            gap,
        },
        null_space,
    )
}

/// Function `kind` of `c` at a [`Sampler`] view (values of every variable below θ).
fn eval_at(c: &Compiled, kind: FunctionKind, view: &[f64]) -> Vec<f64> {
    c.function(kind)
        .eval(&|v| view.get(v as usize).copied().unwrap_or(f64::NAN))
}

/// Rows of `w_zeta`'s W at a view, each scaled to unit norm, appended to `rows`.
fn push_w_rows(c: &Compiled, view: &[f64], rows: &mut Vec<f64>) {
    let m = c.analysis.model.rows.len();
    let p = c.analysis.derived.theta.len();
    let wz = eval_at(c, FunctionKind::WZeta, view);
    for i in 0..m {
        push_unit(&wz[i * p..(i + 1) * p], rows);
    }
}

fn push_unit(row: &[f64], rows: &mut Vec<f64>) {
    let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
    rows.extend(row.iter().map(|x| x / norm));
}

/// Rank of θ ↦ (ξθ, ηθ) over `samples` random valid known quantities (a new
/// random geometry and intrinsics at each sample, [`Sampler::any_view`]).
pub fn manifold_rank(c: &Compiled, samples: usize, seed: u64) -> (NumRank, Vec<Vec<f64>>) {
    let m = c.analysis.model.rows.len();
    let p = c.analysis.derived.theta.len();
    let model = &c.analysis.model;
    let syms = model.syms;
    let mut rng = Sampler::new(seed);
    let mut rows = Vec::new();
    let (mut n, mut tries) = (0, 0);
    while n < samples && tries < 20 * samples {
        tries += 1;
        let Some(mut v) = rng.any_view(model) else {
            continue;
        };
        let mut w_at = |y: f64| {
            for i in 0..m {
                v[syms.var(vs_derive::symbols::Sym::Y(i)) as usize] = y;
            }
            eval_at(c, FunctionKind::WZeta, &v)
        };
        let (w0, w1) = (w_at(0.0), w_at(1.0));
        for i in 0..m {
            let xi: Vec<f64> = w0[i * p..(i + 1) * p].iter().map(|x| -x).collect();
            let eta: Vec<f64> = (0..p).map(|k| w1[i * p + k] - w0[i * p + k]).collect();
            push_unit(&xi, &mut rows);
            if eta.iter().any(|x| *x != 0.0) {
                push_unit(&eta, &mut rows);
            }
        }
        n += 1;
    }
    num_rank(&rows, p)
}

/// The generic analysis at one true geometry.
#[derive(Clone, Debug)]
pub struct Generic {
    /// The true geometry used.
    pub lambda: Vec<f64>,
    /// Rank of the stacked W of all images.
    pub rank: NumRank,
    /// Rank after 1, 2, … images.
    pub rank_by_images: Vec<usize>,
    /// Images stacked.
    pub images: usize,
    /// Fewest images whose stacked W reaches the final rank.
    pub images_needed: usize,
    /// Orthonormal basis of the null space (in the column-scaled coordinates
    /// divided back out and renormalized: directions in θ), one vector each.
    pub null_space: Vec<Vec<f64>>,
    /// θ(λ) lies in the null space (W θ = 0: the scale of a homogeneous feature).
    pub scale_ambiguity: bool,
}

/// Stacked W of `images` random views of `lambda` (or of a random geometry).
pub fn generic(c: &Compiled, lambda: Option<&[f64]>, images: usize, seed: u64) -> Generic {
    let p = c.analysis.derived.theta.len();
    let model = &c.analysis.model;
    let mut rng = Sampler::new(seed);
    let lambda = match lambda {
        Some(l) => l.to_vec(),
        None => rng.geometry(model),
    };
    let mut rows: Vec<f64> = Vec::new();
    let mut rank_by_images = Vec::new();
    let (mut n, mut tries) = (0, 0);
    while n < images && tries < 20 * images {
        tries += 1;
        let Some(v) = rng.view(model, &lambda, &K) else {
            continue;
        };
        push_w_rows(c, &v, &mut rows);
        n += 1;
        // the rank grows by at most m per image; recompute while it may still grow
        let r = if rank_by_images.len() < 4 * p + 8 {
            num_rank(&rows, p).0.rank
        } else {
            *rank_by_images.last().unwrap_or(&0)
        };
        rank_by_images.push(r);
    }
    let (rank, null_space) = num_rank(&rows, p);
    let images_needed = rank_by_images
        .iter()
        .position(|&r| r >= rank.rank)
        .map_or(n, |i| i + 1);
    // scale: W θ = 0 at every view, relative to ‖W‖‖θ‖
    let theta = c
        .function(FunctionKind::ThetaOf)
        .eval(&|v| match model.syms.sym(v) {
            vs_derive::symbols::Sym::Lambda(i) => lambda[i],
            _ => f64::NAN,
        });
    let tn = theta.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
    let w = DMatrix::from_row_slice(rows.len() / p.max(1), p, &rows);
    let th = nalgebra::DVector::from_column_slice(&theta);
    let scale_ambiguity = w.nrows() > 0 && (&w * &th).amax() <= 1e-9 * tn * w.amax().max(1e-300);
    Generic {
        lambda,
        rank,
        rank_by_images,
        images: n,
        images_needed,
        null_space,
        scale_ambiguity,
    }
}

/// Everything `vs inspect --identifiability` reports.
pub struct Report {
    /// The exact analysis of the raw monomials.
    pub exact: vs_derive::identify::Structural,
    /// The raw monomials' names.
    pub raw_names: Vec<String>,
    /// The exact relations, as text.
    pub relations: Vec<String>,
    /// Rank on the constraint manifold (numerical).
    pub manifold: NumRank,
    /// Its null space in θ coordinates (unit vectors).
    pub manifold_null: Vec<Vec<f64>>,
    /// Generic rank at one true geometry.
    pub generic: Generic,
    /// dim θ of the compiled (default: reduced) form.
    pub dim: usize,
    /// Whether the compiled form is the reduced one.
    pub reduced: bool,
    /// Point depths that divide both p and z of a row.
    pub shared: Vec<vs_derive::identify::SharedFactor>,
}

impl Report {
    /// Analyse `c` with `images` random views; `lambda` as comma-separated numbers.
    pub fn new(c: &Compiled, images: usize, lambda: Option<&str>) -> Result<Report, String> {
        let model = &c.analysis.model;
        let d = &c.analysis.derived;
        let lambda = match lambda {
            None => None,
            Some(text) => Some(parse_lambda(text, model.syms.nl)?),
        };
        if images == 0 {
            return Err("error: --images must be at least 1".into());
        }
        let exact = d.structural(model).map_err(|e| format!("error: {e}"))?;
        let (manifold, manifold_null) = manifold_rank(c, images, 11);
        let raw: Vec<_> = d.raw_theta().to_vec();
        let relations = exact
            .relations()
            .iter()
            .map(|r| vs_derive::report::relation_text(model, &raw, r))
            .collect();
        Ok(Report {
            raw_names: raw
                .iter()
                .map(|m| vs_derive::derive::monomial_name(model, m))
                .collect(),
            relations,
            manifold,
            manifold_null,
            generic: generic(c, lambda.as_deref(), images, 7),
            dim: d.theta.len(),
            reduced: d.reduction.is_some(),
            shared: vs_derive::identify::shared_depth_factors(model),
            exact,
        })
    }

    /// The JSON object (keys documented in the README).
    pub fn json(&self, _c: &Compiled) -> serde_json::Value {
        let g = &self.generic;
        serde_json::json!({
            "theta_dim": self.exact.dim,
            "structural_rank": self.manifold.rank.min(self.exact.rank),
            "structural_rank_exact": self.exact.rank_exact,
            "structural_rank_reduced": self.exact.rank,
            "structural_rank_manifold": self.manifold.rank,
            "structural_gap": finite(self.manifold.gap),
            "homogeneous": self.exact.homogeneous,
            "dependent": self.relations,
            "generic_rank": g.rank.rank,
            "generic_gap": finite(g.rank.gap),
            "generic_null_dim": self.dim - g.rank.rank,
            "scale_ambiguity": g.scale_ambiguity,
            "images": g.images,
            "images_needed": g.images_needed,
            "rank_by_images": g.rank_by_images,
            "generic_singular_values": g.rank.singular,
            "structural_singular_values": self.manifold.singular,
            "null_space": g.null_space,
            "structural_null_space": self.manifold_null,
            "raw_theta": self.raw_names,
            "lambda": g.lambda,
            "reduced_dim": self.exact.rank,
            "generated_dim": self.dim,
            "generated_form": if self.reduced { "reduced" } else { "raw" },
            "tolerance": TOL,
            "shared_factors": self.shared.iter().map(|f| serde_json::json!({"row": f.row, "factor": format!("cam({}).z", f.param)})).collect::<Vec<_>>(),
        })
    }

    /// The text block.
    pub fn text(&self, _c: &Compiled) -> String {
        use std::fmt::Write as _;
        let g = &self.generic;
        let mut s = String::new();
        let _ = writeln!(s, "  identifiability (rank tolerance {TOL:e} relative):");
        let _ = writeln!(
            s,
            "    structural, exact (free R, c, K, s): rank {} of {} raw monomials{}",
            self.exact.rank_exact,
            self.exact.dim,
            if self.exact.homogeneous {
                "; homogeneous (ς = γ = 0)"
            } else {
                ""
            }
        );
        for r in &self.relations {
            let _ = writeln!(s, "      {r}");
        }
        let _ = writeln!(
            s,
            "    structural, on valid poses and signals ({} samples): rank {} (gap {:.1e}); {} relation(s) on rotations folded into the reduced form",
            g.images,
            self.manifold.rank,
            self.manifold.gap,
            self.exact.on_rotations.len()
        );
        let _ = writeln!(
            s,
            "    generic, stacked W of {} views of one geometry: rank {} of dim θ = {} (gap {:.1e}); reached after {} images",
            g.images, g.rank.rank, self.dim, g.rank.gap, g.images_needed
        );
        let _ = writeln!(
            s,
            "    null space {}{}",
            self.dim - g.rank.rank,
            if g.scale_ambiguity {
                ", contains θ itself: the scale of a homogeneous feature"
            } else {
                ""
            }
        );
        for f in &self.shared {
            let _ = writeln!(
                s,
                "    warning: p and z of row {} share the factor cam({}).z: y is unchanged if it is cancelled in the feature file, and as it is θ has directions no image identifies (they depend on the geometry, no reduction removes them)",
                f.row, f.param
            );
        }
        let _ = writeln!(
            s,
            "    reduced parameterization: {} parameters ({}){}",
            self.exact.rank,
            if self.reduced {
                "generated, the default"
            } else if self.exact.rank == self.exact.dim {
                "= the raw monomials"
            } else {
                "raw form generated"
            },
            if self.exact.rank == self.exact.dim {
                ""
            } else {
                "; θ_b = G θ_raw, see THETA_NAMES"
            }
        );
        s
    }
}

fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn parse_lambda(text: &str, nl: usize) -> Result<Vec<f64>, String> {
    let vals: Result<Vec<f64>, String> = text
        .split(',')
        .enumerate()
        .map(|(i, t)| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "error: --lambda: component {} (`{}`) is not a finite number",
                        i + 1,
                        t.trim()
                    )
                })
        })
        .collect();
    let vals = vals?;
    if vals.len() != nl {
        return Err(format!(
            "error: --lambda has {} numbers, the feature has {nl} unknown scalars\n  = help: give λ in the order of `vs inspect FEATURE --json`'s lambda names",
            vals.len()
        ));
    }
    Ok(vals)
}
