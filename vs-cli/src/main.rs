//! The `vs` command line: inspect and evaluate features, generate code,
//! simulate and tune visual-servoing scenarios.
#![forbid(unsafe_code)]

mod eval;
mod features;
mod identify;
mod progress;
mod robot_gen;
mod sim;
mod sweep;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "vs",
    version,
    about = "Adaptive visual servoing with unknown feature geometry"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Show a feature's sizes, θ's monomials, measured signals and the operation counts of its generated functions.
    Inspect {
        /// A built-in feature name (`vs list` lists them) or a .vs file.
        feature: String,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Also analyse identifiability: exact structural rank and relations, the rank on the
        /// constraint manifold, and the generic rank of the stacked W against the number of images.
        #[arg(long)]
        identifiability: bool,
        /// Number of random views for the numerical ranks (with --identifiability).
        #[arg(long, value_name = "N", default_value_t = 200)]
        images: usize,
        /// True geometry λ for the generic rank, comma-separated (default: a random one).
        #[arg(long, value_name = "X,Y,...", allow_hyphen_values = true)]
        lambda: Option<String>,
        /// Use the raw monomials as θ instead of the reduced (base) parameters.
        #[arg(long)]
        raw: bool,
    },
    /// List the built-in features (the registry of vs_generated): name, file, m, dim θ, dim λ.
    List {
        /// Print a JSON array instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a feature on one JSON case read from stdin; prints one JSON object.
    Eval,
    /// Run a simulation scenario (TOML): progress bar, CSV log, plots and summary.json in DIR.
    Sim {
        /// The scenario file.
        scenario: std::path::PathBuf,
        /// Output directory (default: out/<scenario name>).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
    /// Run a scenario over a grid of gains in parallel and plot settling times.
    Sweep(sweep::SweepArgs),
    /// Print the generated Rust module of a feature.
    Gen {
        /// A built-in feature name or a .vs file.
        feature: String,
        /// Generate with the raw monomials as θ instead of the reduced (base) parameters.
        #[arg(long)]
        raw: bool,
    },
    /// Print the robot-specific dynamics module (forward dynamics, H, nle, g, camera pose and Jacobian) of a URDF chain.
    RobotGen {
        /// The URDF file.
        urdf: std::path::PathBuf,
        /// The camera link that ends the chain.
        #[arg(long, default_value = "camera")]
        camera: String,
        /// Module name (NAME in the generated code).
        #[arg(long)]
        name: String,
        /// Gravity built into the code, m/s² in the base frame (default 0,0,-9.81).
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        gravity: Option<String>,
        /// Also print the operation counts of the generated functions to stderr.
        #[arg(long)]
        ops: bool,
        /// Write the module to FILE (after a successful generation) instead of stdout.
        #[arg(long, value_name = "FILE")]
        out: Option<std::path::PathBuf>,
        /// Also check the traced functions against the generic algorithm at 20 random states.
        #[arg(long)]
        check: bool,
        /// Lock a joint at a position (rad, or m for a prismatic joint), its subtree merged
        /// into the parent body: JOINT=POSITION, repeatable (e.g. the Panda's fingers).
        #[arg(long, value_name = "JOINT=POSITION")]
        lock: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Inspect {
            feature,
            json,
            identifiability,
            images,
            lambda,
            raw,
        } => {
            let _progress = progress::Progress::start(&feature);
            inspect(
                &feature,
                json,
                identifiability.then_some((images, lambda)),
                param(raw),
            )
        }
        Cmd::List { json } => features::list(json),
        Cmd::Eval => eval::run(),
        Cmd::Sim { scenario, out } => sim::run_sim(&scenario, out.as_deref()),
        Cmd::Sweep(args) => sweep::run_sweep(&args),
        Cmd::RobotGen {
            urdf,
            camera,
            name,
            gravity,
            ops,
            out,
            check,
            lock,
        } => gravity
            .as_deref()
            .map(robot_gen::parse_gravity)
            .transpose()
            .and_then(|g| robot_gen::run(&urdf, &camera, &name, g, &lock, check))
            .and_then(|g| {
                match &out {
                    Some(p) => std::fs::write(p, &g.code)
                        .map_err(|e| format!("--out {}: {e}", p.display()))?,
                    None => print!("{}", g.code),
                }
                if ops {
                    for f in &g.ops {
                        eprintln!(
                            "{:24} {:5} add {:5} mul {:3} div {:2} sin_cos  ({} total)",
                            f.name,
                            f.ops.add,
                            f.ops.mul,
                            f.ops.div,
                            f.sin_cos,
                            f.ops.total()
                        );
                    }
                }
                Ok(())
            }),
        Cmd::Gen { feature, raw } => {
            let _progress = progress::Progress::start(&feature);
            features::load_with(&feature, param(raw)).map(|c| {
                let rt = vs_derive::codegen::module::RuntimePath::vs_runtime();
                vs_derive::progress::report(vs_derive::progress::Stage::Codegen);
                print!(
                    "{}",
                    vs_derive::codegen::module::format_file(
                        vs_derive::codegen::module::module_tokens(&c, Some(&rt))
                    )
                );
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}", e.trim_end());
            ExitCode::FAILURE
        }
    }
}

fn param(raw: bool) -> vs_derive::Parameterization {
    if raw {
        vs_derive::Parameterization::Raw
    } else {
        vs_derive::Parameterization::Reduced
    }
}

fn inspect(
    feature: &str,
    json: bool,
    identifiability: Option<(usize, Option<String>)>,
    param: vs_derive::Parameterization,
) -> Result<(), String> {
    let c = features::load_with(feature, param)?;
    let rk = identifiability
        .map(|(n, lambda)| identify::Report::new(&c, n, lambda.as_deref()))
        .transpose()?;
    let model = &c.analysis.model;
    let d = &c.analysis.derived;
    let theta = vs_derive::derive::theta_names(model, d);
    if json {
        let ops: serde_json::Map<String, serde_json::Value> = c
            .functions
            .iter()
            .map(|f| {
                (
                    f.name().to_string(),
                    serde_json::json!({"add": f.ops.add, "mul": f.ops.mul, "div": f.ops.div, "sqrt": f.ops.sqrt}),
                )
            })
            .collect();
        let mut v = serde_json::json!({
            "name": model.name,
            "m": model.rows.len(),
            "theta_dim": d.raw_dim(),
            "generated_dim": theta.len(),
            "form": if d.reduction.is_some() { "reduced" } else { "raw" },
            "theta": theta,
            "lambda_dim": model.syms.nl,
            "params": model.params.iter().map(|p| serde_json::json!({"name": p.name, "kind": p.kind.name(), "len": p.kind.len()})).collect::<Vec<_>>(),
            "measured": model.measured.iter().map(|m| serde_json::json!({"name": m.name, "len": m.len})).collect::<Vec<_>>(),
            "outputs": model.rows.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
            "ops": ops,
        });
        if let Some(r) = &rk {
            v["identifiability"] = r.json(&c);
            for key in [
                "structural_rank",
                "generic_rank",
                "scale_ambiguity",
                "images_needed",
                "reduced_dim",
            ] {
                v[key] = v["identifiability"][key].clone();
            }
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!(
        "feature {}: {}",
        model.name,
        model.doc.lines().next().unwrap_or("")
    );
    println!(
        "  m = {}, dim θ = {}{}, dim λ = {}",
        model.rows.len(),
        d.raw_dim(),
        if d.reduction.is_some() {
            format!(
                " monomials, generated in the reduced form: {} base parameters",
                theta.len()
            )
        } else {
            String::new()
        },
        model.syms.nl
    );
    let params: Vec<String> = model
        .params
        .iter()
        .map(|p| format!("{}: {}", p.name, p.kind.name()))
        .collect();
    println!("  params:   {}", params.join(", "));
    let meas: Vec<String> = model
        .measured
        .iter()
        .map(|m| format!("{} ({})", m.name, m.len))
        .collect();
    println!(
        "  measured: {}",
        if meas.is_empty() {
            "none".to_string()
        } else {
            meas.join(", ")
        }
    );
    println!("  θ = [{}]", theta.join(", "));
    if let Some(r) = &rk {
        print!("{}", r.text(&c));
    }
    println!("  generated functions (operation counts):");
    println!(
        "    {:<10} {:>7} {:>7} {:>5} {:>5}",
        "function", "add", "mul", "div", "sqrt"
    );
    for f in &c.functions {
        println!(
            "    {:<10} {:>7} {:>7} {:>5} {:>5}",
            f.name(),
            f.ops.add,
            f.ops.mul,
            f.ops.div,
            f.ops.sqrt
        );
    }
    Ok(())
}
