//! `vs sweep SCENARIO --b ... --gamma ... --k1 ... [--k3 ...]`: run a scenario over a
//! grid of gains in parallel and plot the settling time, to tune a feature.
//!
//! Every combination of the listed values replaces the scenario's gains (a value applies
//! to all rows / joints / θ components); an omitted gain keeps the scenario's own value
//! (which may be a list; tables and plots then show its first entry).
//! A list is comma-separated numbers, and `a:b:n` expands to n log-spaced values from
//! a to b (`--b 1e-2:1e2:9`). Each run's summary (settling time `time_to_band` into the
//! noise-aware band of `summary.json`'s `settling_band`, 1 % of the initial error without
//! noise; `itae`; the RMS error over the last quarter; final error, largest rise of V,
//! failure) goes to `sweep.csv` and `sweep.json`; the best runs are printed by settling
//! time and by ITAE (which ranks noisy runs that settle alike); the plots
//! `settling_time_k1_<K1>` and `final_error_k1_<K1>` (PNG and SVG) show them against
//! log10 B, one line per Γ (and per K3 when several are given).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use serde::Serialize;
use vs_sim::plot::{LinePlot, Series};
use vs_sim::scenario::{Scalars, Scenario};

use crate::sim::{feature_model, progress_bar, run_scenario};

/// Command-line arguments of `vs sweep` ([`command`]).
#[derive(Debug, Clone)]
pub struct SweepArgs {
    /// The scenario file to tune.
    pub scenario: PathBuf,
    /// Values of B (image gain): each a number or a:b:n for n log-spaced values.
    pub b: Vec<String>,
    /// Values of Γ (adaptation gain), same syntax.
    pub gamma: Vec<String>,
    /// Values of K1 (velocity feedback, N·m·s/rad), same syntax.
    pub k1: Vec<String>,
    /// Values of K3 (image-history gain), same syntax.
    pub k3: Vec<String>,
    /// Override the scenario's duration (s).
    pub duration: Option<f64>,
    /// Parallel runs (default: the number of CPUs).
    pub jobs: Option<usize>,
    /// Output directory (default `out/<scenario name>_sweep`).
    pub out: Option<PathBuf>,
}

/// The `vs sweep` subcommand.
pub fn command() -> clap::Command {
    use clap::{value_parser, Arg};
    let values = |name: &'static str, value: &'static str, help: &'static str| {
        Arg::new(name)
            .long(name)
            .value_name(value)
            .value_delimiter(',')
            .allow_hyphen_values(true)
            .action(clap::ArgAction::Append)
            .help(help)
    };
    clap::Command::new("sweep")
        .about("Run a scenario over a grid of gains in parallel and plot settling times")
        .arg(
            Arg::new("scenario")
                .value_name("SCENARIO")
                .required(true)
                .value_parser(value_parser!(PathBuf))
                .help("The scenario file to tune"),
        )
        .arg(values(
            "b",
            "B",
            "Values of B (image gain): comma-separated, or a:b:n for n log-spaced values",
        ))
        .arg(values(
            "gamma",
            "GAMMA",
            "Values of Γ (adaptation gain), same syntax",
        ))
        .arg(values(
            "k1",
            "K1",
            "Values of K1 (velocity feedback, N·m·s/rad), same syntax",
        ))
        .arg(values(
            "k3",
            "K3",
            "Values of K3 (image-history gain), same syntax",
        ))
        .arg(
            Arg::new("duration")
                .long("duration")
                .value_name("DURATION")
                .value_parser(value_parser!(f64))
                .help("Override the scenario's duration (s)"),
        )
        .arg(
            Arg::new("jobs")
                .long("jobs")
                .value_name("JOBS")
                .value_parser(value_parser!(usize))
                .help("Parallel runs (default: the number of CPUs)"),
        )
        .arg(
            Arg::new("out")
                .long("out")
                .value_name("OUT")
                .value_parser(value_parser!(PathBuf))
                .help("Output directory (default `out/<scenario name>_sweep`)"),
        )
}

impl SweepArgs {
    /// The arguments parsed by [`command`].
    pub fn from_matches(m: &clap::ArgMatches) -> Self {
        let strings = |name: &str| -> Vec<String> {
            m.get_many::<String>(name)
                .map(|v| v.cloned().collect())
                .unwrap_or_default()
        };
        SweepArgs {
            scenario: m
                .get_one::<PathBuf>("scenario")
                .cloned()
                .unwrap_or_default(),
            b: strings("b"),
            gamma: strings("gamma"),
            k1: strings("k1"),
            k3: strings("k3"),
            duration: m.get_one::<f64>("duration").copied(),
            jobs: m.get_one::<usize>("jobs").copied(),
            out: m.get_one::<PathBuf>("out").cloned(),
        }
    }
}

/// One run of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    /// B.
    pub b: f64,
    /// Γ.
    pub gamma: f64,
    /// K1.
    pub k1: f64,
    /// K3.
    pub k3: f64,
    /// Converged (see `summary.json`).
    pub converged: bool,
    /// Settling time into the band (s); `None` unless converged.
    pub time_to_band: Option<f64>,
    /// The settling band (feature units; see `summary.json`).
    pub settling_band: f64,
    /// `∫ t · max|Δy| dt` (feature units · s²).
    pub itae: f64,
    /// RMS of max|Δy| over the last quarter of the run (feature units).
    pub rms_error_last_quarter: f64,
    /// Final max |Δy|.
    pub final_abs_error: f64,
    /// Largest rise of V between samples relative to V(0).
    pub max_v_increase_rel: f64,
    /// Failure, if any.
    pub failure: Option<String>,
    /// How the camera measured y (`"analytic"` or `"image"`).
    pub pipeline: String,
    /// Exposures without a measurement (lost primitives, out of view, rejected).
    pub missing_frames: usize,
    /// Time the robot was held by the measurement supervisor (s).
    pub held_seconds: f64,
    /// Why the robot was held at the end, if it was (the run did not converge).
    pub held_at_end: Option<String>,
    /// Simulated seconds per wall second of this run.
    pub sim_seconds_per_wall_second: f64,
}

/// Parses `1e-3,2e-3` items or `a:b:n` log-spaced ranges.
pub fn parse_values(flag: &str, items: &[String]) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for it in items {
        let it = it.trim();
        if it.is_empty() {
            continue;
        }
        if let Some((a, rest)) = it.split_once(':') {
            let (b, n) = rest.split_once(':').ok_or_else(|| {
                format!("--{flag}: `{it}`: a range is a:b:n (n log-spaced values from a to b)")
            })?;
            let a: f64 = a
                .parse()
                .map_err(|_| format!("--{flag}: `{it}`: `{a}` is not a number"))?;
            let b: f64 = b
                .parse()
                .map_err(|_| format!("--{flag}: `{it}`: `{b}` is not a number"))?;
            let n: usize = n
                .parse()
                .map_err(|_| format!("--{flag}: `{it}`: `{n}` is not a count"))?;
            if !(a > 0.0 && b > 0.0) || n == 0 {
                return Err(format!(
                    "--{flag}: `{it}`: a log range needs a, b > 0 and n ≥ 1"
                ));
            }
            for k in 0..n {
                let f = if n == 1 {
                    0.0
                } else {
                    k as f64 / (n - 1) as f64
                };
                let v = 10f64.powf(a.log10() + f * (b.log10() - a.log10()));
                // 12 significant digits: `5:40:4` gives 40, not 40.000000000000014
                out.push(format!("{v:.11e}").parse().unwrap_or(v));
            }
        } else {
            out.push(
                it.parse()
                    .map_err(|_| format!("--{flag}: `{it}` is not a number"))?,
            );
        }
    }
    Ok(out)
}

/// The grid values of one gain: the given values, or the scenario's own gain (`None`)
/// when none are given.
fn axis(vals: Vec<f64>) -> Vec<Option<f64>> {
    if vals.is_empty() {
        vec![None]
    } else {
        vals.into_iter().map(Some).collect()
    }
}

/// The scalar a gain is plotted and tabulated with: the override, or the scenario's
/// value (its first entry for a list; NaN if empty).
fn shown(v: Option<f64>, s: &Scalars) -> f64 {
    v.unwrap_or_else(|| s.0.first().copied().unwrap_or(f64::NAN))
}

/// `vs sweep`: runs the grid in parallel with a progress bar, writes `sweep.csv`,
/// `sweep.json` and the settling-time plots into the output directory, prints a table
/// and the best combination.
///
/// # Errors
/// Bad values, scenario errors (of the base scenario), I/O and plotting errors.
pub fn run_sweep(args: &SweepArgs) -> Result<(), String> {
    let base = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    let bs = axis(parse_values("b", &args.b)?);
    let gammas = axis(parse_values("gamma", &args.gamma)?);
    let k1s = axis(parse_values("k1", &args.k1)?);
    let k3s = axis(parse_values("k3", &args.k3)?);
    let mut grid = Vec::new();
    for &k1 in &k1s {
        for &k3 in &k3s {
            for &gamma in &gammas {
                for &b in &bs {
                    grid.push((b, gamma, k1, k3));
                }
            }
        }
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .clamp(1, grid.len().max(1));
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}_sweep", base.name)));
    // One model for every run (a feature file is generated once).
    let feature = feature_model(&base)?;
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;

    // Which rigid-body dynamics ran (the same for every point: same URDF and gravity).
    let dynamics = std::sync::OnceLock::<String>::new();
    let pb = progress_bar(
        grid.len() as u64,
        "{msg} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
    );
    pb.set_message(format!("sweeping {} on {jobs} threads", base.name));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<SweepPoint, String>>>> =
        Mutex::new(vec![None; grid.len()]);
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= grid.len() {
                    break;
                }
                let (b, gamma, k1, k3) = grid[i];
                let mut scn = base.clone();
                let g = &mut scn.file.gains;
                for (slot, v) in [
                    (&mut g.b, b),
                    (&mut g.gamma, gamma),
                    (&mut g.k1, k1),
                    (&mut g.k3, k3),
                ] {
                    if let Some(v) = v {
                        *slot = Scalars(vec![v]);
                    }
                }
                let g = &base.file.gains;
                let (b, gamma, k1, k3) = (
                    shown(b, &g.b),
                    shown(gamma, &g.gamma),
                    shown(k1, &g.k1),
                    shown(k3, &g.k3),
                );
                if let Some(d) = args.duration {
                    scn.file.timing.duration = d;
                }
                let r = run_scenario(&scn, feature.clone(), &|_, _| {}).map(|(s, _)| {
                    let _ = dynamics.set(s.dynamics.to_string());
                    SweepPoint {
                        b,
                        gamma,
                        k1,
                        k3,
                        converged: s.converged,
                        time_to_band: s.time_to_band.filter(|_| s.converged),
                        settling_band: s.settling_band,
                        itae: s.itae,
                        rms_error_last_quarter: s.rms_error_last_quarter,
                        final_abs_error: s.final_abs_error,
                        max_v_increase_rel: s.max_v_increase_rel,
                        failure: s.failure.map(|f| f.to_string()),
                        pipeline: s.pipeline.clone(),
                        missing_frames: s.supervision.missing_frames,
                        held_seconds: s.supervision.held_seconds,
                        held_at_end: s.supervision.held_at_end.clone(),
                        sim_seconds_per_wall_second: s.sim_seconds_per_wall_second,
                    }
                });
                if let Ok(mut res) = results.lock() {
                    res[i] = Some(r);
                }
                pb.inc(1);
            });
        }
    });
    pb.finish_and_clear();
    let results = results
        .into_inner()
        .map_err(|_| "a sweep worker panicked".to_string())?;
    let mut points = Vec::with_capacity(results.len());
    for r in results {
        match r {
            Some(Ok(p)) => points.push(p),
            Some(Err(e)) => return Err(e),
            None => return Err("a sweep run did not finish".into()),
        }
    }

    // Outputs.
    let mut csv = String::from("b,gamma,k1,k3,converged,time_to_band,settling_band,itae,rms_error_last_quarter,final_abs_error,max_v_increase_rel,failure,pipeline,missing_frames,held_seconds,held_at_end,sim_seconds_per_wall_second\n");
    for p in &points {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.b,
            p.gamma,
            p.k1,
            p.k3,
            p.converged,
            p.time_to_band.map(|t| t.to_string()).unwrap_or_default(),
            p.settling_band,
            p.itae,
            p.rms_error_last_quarter,
            p.final_abs_error,
            p.max_v_increase_rel,
            p.failure.as_deref().unwrap_or("").replace(',', ";"),
            p.pipeline,
            p.missing_frames,
            p.held_seconds,
            p.held_at_end.as_deref().unwrap_or(""),
            p.sim_seconds_per_wall_second
        ));
    }
    let path = dir.join("sweep.csv");
    std::fs::write(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
    let path = dir.join("sweep.json");
    let js = serde_json::to_string_pretty(&points).map_err(|e| e.to_string())?;
    std::fs::write(&path, js + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
    let g = &base.file.gains;
    let k1s: Vec<f64> = k1s.iter().map(|v| shown(*v, &g.k1)).collect();
    let k3s: Vec<f64> = k3s.iter().map(|v| shown(*v, &g.k3)).collect();
    let gammas: Vec<f64> = gammas.iter().map(|v| shown(*v, &g.gamma)).collect();
    for &k1 in &k1s {
        let mut settle = Vec::new();
        let mut fin = Vec::new();
        for &k3 in &k3s {
            for &gamma in &gammas {
                let name = if k3s.len() > 1 {
                    format!("Γ = {gamma:.3e}, K3 = {k3:.3e}")
                } else {
                    format!("Γ = {gamma:.3e}")
                };
                let sel: Vec<&SweepPoint> = points
                    .iter()
                    .filter(|p| p.k1 == k1 && p.k3 == k3 && p.gamma == gamma)
                    .collect();
                settle.push(Series {
                    name: name.clone(),
                    points: sel
                        .iter()
                        .filter_map(|p| p.time_to_band.map(|t| (p.b.log10(), t)))
                        .collect(),
                });
                fin.push(Series {
                    name,
                    points: sel
                        .iter()
                        .map(|p| (p.b.log10(), p.final_abs_error))
                        .collect(),
                });
            }
        }
        let tag = format!("{k1}").replace('.', "p");
        LinePlot {
            title: &format!(
                "{}: settling time into the band (K1 = {k1}; missing = not settled)",
                base.name
            ),
            x_label: "log10 B",
            y_label: "settling time (s)",
            log_y: false,
            series: settle,
        }
        .write(&dir.join(format!("settling_time_k1_{tag}")))
        .map_err(|e| e.to_string())?;
        LinePlot {
            title: &format!("{}: final image error (K1 = {k1})", base.name),
            x_label: "log10 B",
            y_label: "max |Δy| at the end",
            log_y: true,
            series: fin,
        }
        .write(&dir.join(format!("final_error_k1_{tag}")))
        .map_err(|e| e.to_string())?;
    }

    println!(
        "{:>11} {:>11} {:>9} {:>9} {:>10} {:>10} {:>12} {:>12} {:>10}  failure or hold",
        "B", "Γ", "K1", "K3", "band", "t_band (s)", "ITAE", "final |Δy|", "ΔV+/V0"
    );
    for p in &points {
        println!(
            "{:>11.3e} {:>11.3e} {:>9.3} {:>9.3e} {:>10.3e} {:>10} {:>12.4e} {:>12.3e} {:>10.2e}  {}",
            p.b,
            p.gamma,
            p.k1,
            p.k3,
            p.settling_band,
            p.time_to_band
                .map(|t| format!("{t:.3}"))
                .unwrap_or_else(|| "-".into()),
            p.itae,
            p.final_abs_error,
            p.max_v_increase_rel,
            match (&p.failure, &p.held_at_end) {
                (Some(f), _) => f.clone(),
                (None, Some(h)) => format!("held at the end: {h}"),
                (None, None) if p.held_seconds > 0.0 => format!("held {:.3} s", p.held_seconds),
                _ => String::new(),
            }
        );
    }
    for (name, swept, own) in [
        ("K1", &args.k1, &base.file.gains.k1),
        ("B", &args.b, &base.file.gains.b),
        ("K3", &args.k3, &base.file.gains.k3),
        ("Γ", &args.gamma, &base.file.gains.gamma),
    ] {
        if swept.is_empty() && own.0.len() > 1 {
            println!(
                "({name} is not swept: the scenario's list of {} values ran; the table shows its first)",
                own.0.len()
            );
        }
    }
    // the block a user copies: each gain as it ran, the swept value or the scenario's
    // own (a per-joint or per-row list stays a list)
    let g = &base.file.gains;
    let gain = |swept: &[String], v: f64, own: &Scalars| -> String {
        if !swept.is_empty() {
            format!("{v:e}")
        } else if own.0.len() == 1 {
            format!("{:e}", own.0[0])
        } else {
            let items: Vec<String> = own.0.iter().map(|x| format!("{x:e}")).collect();
            format!("[{}]", items.join(", "))
        }
    };
    let block = |p: &SweepPoint| {
        format!(
            "  [gains]\n  k1 = {}\n  b = {}\n  k3 = {}\n  gamma = {}",
            gain(&args.k1, p.k1, &g.k1),
            gain(&args.b, p.b, &g.b),
            gain(&args.k3, p.k3, &g.k3),
            gain(&args.gamma, p.gamma, &g.gamma),
        )
    };
    let fastest = points.iter().filter(|p| p.converged).min_by(|a, b| {
        a.time_to_band
            .unwrap_or(f64::INFINITY)
            .total_cmp(&b.time_to_band.unwrap_or(f64::INFINITY))
    });
    match fastest {
        Some(p) => println!(
            "fastest: settles into its band ({:.3e}) in {:.3} s with\n{}",
            p.settling_band,
            p.time_to_band.unwrap_or(f64::NAN),
            block(p)
        ),
        None => println!(
            "no combination converged (error within its settling band) within the duration"
        ),
    }
    // ITAE ranks every run that was not stopped, settled or not
    let smallest = points
        .iter()
        .filter(|p| p.failure.is_none() && p.itae.is_finite())
        .min_by(|a, b| a.itae.total_cmp(&b.itae));
    if let Some(p) = smallest {
        println!(
            "smallest ITAE: {:.4e} (RMS error over the last quarter {:.3e}) with\n{}",
            p.itae,
            p.rms_error_last_quarter,
            block(p)
        );
    }
    if let Some(d) = dynamics.get() {
        println!("dynamics: {d}");
    }
    println!(
        "{} of {} runs converged; wrote {} (sweep.csv, sweep.json, settling_time_k1_*.png/svg)",
        points.iter().filter(|p| p.converged).count(),
        points.len(),
        dir.display()
    );
    Ok(())
}
