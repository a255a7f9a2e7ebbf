//! The `vs` command line: inspect and evaluate features, generate code,
//! simulate and tune visual-servoing scenarios.
#![forbid(unsafe_code)]

mod camera;
mod eval;
mod features;
mod identify;
mod progress;
mod robot_gen;
mod sim;
mod sweep;

use clap::{value_parser, Arg, ArgAction, ArgMatches, Command};
use std::path::PathBuf;
use std::process::ExitCode;

// The command line is declared with clap's builder API rather than its derive: the
// derive's proc-macro crate cost ~31 s of a fresh clone's build on 2 cores (README,
// "Build times") for 25 arguments.

/// A positional, required argument shown as `<VALUE>`.
fn positional(name: &'static str, value: &'static str, help: &'static str) -> Arg {
    Arg::new(name).value_name(value).required(true).help(help)
}

/// A `--name` switch.
fn flag(name: &'static str, help: &'static str) -> Arg {
    Arg::new(name)
        .long(name)
        .action(ArgAction::SetTrue)
        .help(help)
}

/// A `--name <VALUE>` option.
fn option(name: &'static str, value: &'static str, help: &'static str) -> Arg {
    Arg::new(name).long(name).value_name(value).help(help)
}

/// The `vs` command and its subcommands.
fn cli() -> Command {
    Command::new("vs")
        .version(env!("CARGO_PKG_VERSION"))
        .about("Adaptive visual servoing with unknown feature geometry")
        .subcommand_required(true)
        .arg_required_else_help(true)
        .subcommand(
            Command::new("inspect")
                .about("Show a feature's sizes, θ's monomials, measured signals and the operation counts of its generated functions")
                .arg(positional("feature", "FEATURE", "A built-in feature name (`vs list` lists them) or a .vs file"))
                .arg(flag("json", "Print one JSON object instead of text"))
                .arg(flag("identifiability", "Also analyse identifiability: exact structural rank and relations, the rank on the constraint manifold, and the generic rank of the stacked W against the number of images"))
                .arg(
                    option("images", "N", "Number of random views for the numerical ranks (with --identifiability)")
                        .value_parser(value_parser!(usize))
                        .default_value("200"),
                )
                .arg(
                    option("lambda", "X,Y,...", "True geometry λ for the generic rank, comma-separated (default: a random one)")
                        .allow_hyphen_values(true),
                )
                .arg(flag("raw", "Use the raw monomials as θ instead of the reduced (base) parameters")),
        )
        .subcommand(
            Command::new("list")
                .about("List the built-in features (the registry of vs_generated): name, file, m, dim θ, dim λ")
                .arg(flag("json", "Print a JSON array instead of a table")),
        )
        .subcommand(Command::new("eval").about(
            "Evaluate a feature on one JSON case read from stdin; prints one JSON object",
        ))
        .subcommand(
            Command::new("sim")
                .about("Run a simulation scenario (TOML): progress bar, CSV log, plots, summary.json and the camera view (camera.png: an animation at 10 fps, half size, with the detections in green, lost parameters in red, the desired features in blue and the image error under it; camera_t<T>.png: single frames) in DIR")
                .arg(positional("scenario", "SCENARIO", "The scenario file").value_parser(value_parser!(PathBuf)))
                .arg(
                    option("out", "OUT", "Output directory (default: out/<scenario name>)")
                        .value_parser(value_parser!(PathBuf)),
                )
                .arg(
                    option("frames", "T,T,...", "Times (s, within the run) of the single frames of the camera view, camera_t<T>.png (default: the start, 25 %, 50 % and the end), written with the animation camera.png")
                        .allow_hyphen_values(true),
                )
                .arg(
                    flag("no-anim", "Write no pictures of the camera view (camera.png, camera_t<T>.png)")
                        .conflicts_with("frames"),
                ),
        )
        .subcommand(sweep::command())
        .subcommand(
            Command::new("camera")
                .about("Render the camera image of a scenario at time T, detect and track its primitives from t = 0, and write frame.png, overlay.png and detections.json (y from the detections beside the true y)")
                .arg(positional("scenario", "SCENARIO", "The scenario file").value_parser(value_parser!(PathBuf)))
                .arg(
                    option("t", "T", "Time of the frame (s), within the run; default 0 (the initial state)")
                        .value_parser(value_parser!(f64))
                        .allow_hyphen_values(true)
                        .default_value("0"),
                )
                .arg(
                    option("out", "DIR", "Output directory")
                        .value_parser(value_parser!(PathBuf))
                        .required(true),
                )
                .arg(
                    option("noise", "SIGMA", "Sensor noise, standard deviation in grey levels (default 0)")
                        .value_parser(value_parser!(f64))
                        .allow_hyphen_values(true)
                        .default_value("0"),
                )
                .arg(
                    option("blur", "SIGMA", "Gaussian blur of the optics, standard deviation in pixels (default 0)")
                        .value_parser(value_parser!(f64))
                        .allow_hyphen_values(true)
                        .default_value("0"),
                )
                .arg(
                    option("gate", "PX", "Tracking gate: how far (px) a dot may move from its predicted position between two frames; lines PX/2 and 0.2 rad")
                        .value_parser(value_parser!(f64))
                        .allow_hyphen_values(true)
                        .default_value("80"),
                ),
        )
        .subcommand(
            Command::new("gen")
                .about("Print the generated Rust module of a feature")
                .arg(positional("feature", "FEATURE", "A built-in feature name or a .vs file"))
                .arg(flag("raw", "Generate with the raw monomials as θ instead of the reduced (base) parameters")),
        )
        .subcommand(
            Command::new("robot-gen")
                .about("Print the robot-specific dynamics module (forward dynamics, H, nle, g, camera pose and Jacobian) of a URDF chain")
                .arg(positional("urdf", "URDF", "The URDF file").value_parser(value_parser!(PathBuf)))
                .arg(option("camera", "CAMERA", "The camera link that ends the chain").default_value("camera"))
                .arg(option("name", "NAME", "Module name (NAME in the generated code)").required(true))
                .arg(
                    option("gravity", "X,Y,Z", "Gravity built into the code, m/s² in the base frame (default 0,0,-9.81)")
                        .allow_hyphen_values(true),
                )
                .arg(flag("ops", "Also print the operation counts of the generated functions to stderr"))
                .arg(
                    option("out", "FILE", "Write the module to FILE (after a successful generation) instead of stdout")
                        .value_parser(value_parser!(PathBuf)),
                )
                .arg(flag("check", "Also check the traced functions against the generic algorithm at 20 random states"))
                .arg(flag("no-unsafe", "No unsafe code in the module (for a crate with #![forbid(unsafe_code)]): the fused forward dynamics only where the build has FMA, no run-time choice"))
                .arg(
                    option("lock", "JOINT=POSITION", "Lock a joint at a position (rad, or m for a prismatic joint), its subtree merged into the parent body: JOINT=POSITION, repeatable (e.g. the Panda's fingers)")
                        .action(ArgAction::Append),
                ),
        )
}

/// The value of a string argument (`None` when absent).
fn string(m: &ArgMatches, name: &str) -> Option<String> {
    m.get_one::<String>(name).cloned()
}

/// The value of a path argument (`None` when absent).
fn path(m: &ArgMatches, name: &str) -> Option<PathBuf> {
    m.get_one::<PathBuf>(name).cloned()
}

fn main() -> ExitCode {
    let matches = cli().get_matches();
    let (name, m) = matches.subcommand().expect("a subcommand is required");
    let result = match name {
        "inspect" => {
            let feature = string(m, "feature").unwrap_or_default();
            let _progress = progress::Progress::start(&feature);
            inspect(
                &feature,
                m.get_flag("json"),
                m.get_flag("identifiability").then(|| {
                    (
                        m.get_one::<usize>("images").copied().unwrap_or(200),
                        string(m, "lambda"),
                    )
                }),
                param(m.get_flag("raw")),
            )
        }
        "list" => features::list(m.get_flag("json")),
        "eval" => eval::run(),
        "sim" => {
            let frames = string(m, "frames");
            sim::run_sim(
                &path(m, "scenario").unwrap_or_default(),
                path(m, "out").as_deref(),
                (!m.get_flag("no-anim")).then_some(frames.as_deref()),
            )
        }
        "sweep" => sweep::run_sweep(&sweep::SweepArgs::from_matches(m)),
        "camera" => {
            let get = |n: &str| m.get_one::<f64>(n).copied().unwrap_or(0.0);
            let (noise, blur, gate) = (get("noise"), get("blur"), get("gate"));
            if !(noise >= 0.0 && noise.is_finite() && blur >= 0.0 && blur.is_finite()) {
                Err(format!(
                    "--noise {noise} --blur {blur}: must be finite numbers ≥ 0"
                ))
            } else if !(gate > 0.0 && gate.is_finite()) {
                Err(format!(
                    "--gate {gate}: must be a positive number of pixels"
                ))
            } else {
                let render = vs_vision::render::RenderSettings {
                    noise_sigma: noise,
                    blur_sigma: blur,
                    ..Default::default()
                };
                let gates = vs_vision::track::Gates {
                    dot_px: gate,
                    line_px: gate / 2.0,
                    line_angle: 0.2,
                    ..Default::default()
                };
                camera::run_camera(
                    &path(m, "scenario").unwrap_or_default(),
                    &path(m, "out").unwrap_or_default(),
                    &camera::CameraArgs {
                        t: get("t"),
                        render,
                        gates,
                    },
                )
            }
        }
        "robot-gen" => {
            let urdf = path(m, "urdf").unwrap_or_default();
            let camera = string(m, "camera").unwrap_or_default();
            let name = string(m, "name").unwrap_or_default();
            let lock: Vec<String> = m
                .get_many::<String>("lock")
                .map(|v| v.cloned().collect())
                .unwrap_or_default();
            let out = path(m, "out");
            let (ops, check) = (m.get_flag("ops"), m.get_flag("check"));
            let emit = vs_robot_gen::EmitOptions {
                runtime_dispatch: !m.get_flag("no-unsafe"),
            };
            string(m, "gravity")
                .as_deref()
                .map(robot_gen::parse_gravity)
                .transpose()
                .and_then(|g| robot_gen::run(&urdf, &camera, &name, g, &lock, check, &emit))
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
                })
        }
        "gen" => {
            let feature = string(m, "feature").unwrap_or_default();
            let _progress = progress::Progress::start(&feature);
            features::load_with(&feature, param(m.get_flag("raw"))).map(|c| {
                let rt = vs_derive::codegen::module::RuntimePath::vs_runtime();
                vs_derive::progress::report(vs_derive::progress::Stage::Codegen);
                print!(
                    "{}",
                    vs_derive::codegen::module::module_source(&c, Some(&rt))
                );
            })
        }
        other => Err(format!("unknown subcommand `{other}`")),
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
            .all_functions()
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
            "not_image": c.from_image.as_ref().err().map(|e| e.to_string()),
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
    for f in c.all_functions() {
        println!(
            "    {:<10} {:>7} {:>7} {:>5} {:>5}",
            f.name(),
            f.ops.add,
            f.ops.mul,
            f.ops.div,
            f.ops.sqrt
        );
    }
    match &c.from_image {
        Ok(_) => println!("  measurable in images: yes (`from_image`; `vs camera`)"),
        Err(e) => println!("  measurable in images: no: {e}"),
    }
    Ok(())
}
