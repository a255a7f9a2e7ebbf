//! Accuracy and time per frame of vs-vision's detectors against the truth, on rendered
//! 640 × 480 frames of random scenes (issue 12, "Accuracy and speed"):
//!
//! - a dot of image radius 6 px (a sphere of radius 7.5 mm at 1 m, fu = 800 px) at a
//!   random sub-pixel position, at least 30 px from the border;
//! - a segment 3 px wide and 150–300 px long on the image, at a random angle and
//!   position, its ends at least 10 px inside the image and at random depths 0.8–1.4 m
//!   (a perspective segment; its image is the bar between the projected ends).
//!
//! Each scene is rendered without noise and with sensor noise σ = 10 grey levels (blur
//! σ given by `--blur`, default 0: the 8 × 8 supersampled pixel area is the only
//! smoothing). Reported: RMS centroid error (px), RMS angle error of the strongest line
//! (degrees), RMS distance of the true segment midpoint from that line (px), misses, and
//! the mean time of a full-frame detection per frame (ms; `detect_dots` on the dot
//! frames, `detect_lines` on the segment frames; rendering is not included).
//!
//! With `--out DIR` the frames are written as PGM and their truth as `DIR/truth.json`,
//! so that the OpenCV peer (`bench/peers/opencv_vision.py DIR`) measures the same frames.
//! The results (JSON) go to stdout.
//!
//! `cargo run --release -p vs-vision --example vision_accuracy -- --n 200 --seed 1 --out /tmp/vision-frames`

use std::time::Instant;

use serde_json::{json, Value};
use vs_runtime::camera::NoiseRng;
use vs_vision::detect::{detect_dots, DotParams};
use vs_vision::lines::{detect_lines, LineParams};
use vs_vision::render::{render, Primitive, RenderSettings, View};

/// The paper's intrinsics `[fu, fv, u0, v0, s]` (640 × 480).
const K: [f64; 5] = [800.0, 800.0, 320.0, 240.0, 0.0];
const W: usize = 640;
const H: usize = 480;
/// Image radius of the dots (px).
const DOT_RADIUS_PX: f64 = 6.0;
/// Segment width on the image (px).
const SEGMENT_WIDTH: f64 = 3.0;
/// Noise levels of the two runs (grey levels).
const NOISE: [f64; 2] = [0.0, 10.0];

struct Options {
    n: usize,
    seed: u64,
    blur: f64,
    out: Option<std::path::PathBuf>,
}

fn options() -> Result<Options, String> {
    let mut o = Options {
        n: 200,
        seed: 1,
        blur: 0.0,
        out: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--n" => o.n = value()?.parse().map_err(|e| format!("--n: {e}"))?,
            "--seed" => o.seed = value()?.parse().map_err(|e| format!("--seed: {e}"))?,
            "--blur" => o.blur = value()?.parse().map_err(|e| format!("--blur: {e}"))?,
            "--out" => o.out = Some(value()?.into()),
            _ => return Err(format!("unknown argument {a}")),
        }
    }
    Ok(o)
}

/// A camera at the base origin looking along +z.
fn view() -> View {
    View::new(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0; 3],
        K,
        W,
        H,
    )
}

/// The camera-frame point at depth `z` whose image is `(u, v)`.
fn back(u: f64, v: f64, z: f64) -> [f64; 3] {
    [(u - K[2]) / K[0] * z, (v - K[3]) / K[1] * z, z]
}

/// A random dot scene: the primitive and its true image centre (px).
fn dot_scene(rng: &mut NoiseRng) -> (Primitive, [f64; 2]) {
    let (u, v) = (
        30.0 + (W as f64 - 61.0) * rng.uniform(),
        30.0 + (H as f64 - 61.0) * rng.uniform(),
    );
    let z = 1.0;
    let dot = Primitive::Dot {
        center: back(u, v, z),
        radius: DOT_RADIUS_PX * z / K[0],
    };
    (dot, [u, v])
}

/// A random segment scene: the primitive and its true image ends (px).
fn segment_scene(rng: &mut NoiseRng) -> (Primitive, [[f64; 2]; 2]) {
    loop {
        let len = 150.0 + 150.0 * rng.uniform();
        let ang = std::f64::consts::PI * rng.uniform();
        let (cu, cv) = (W as f64 * rng.uniform(), H as f64 * rng.uniform());
        let (du, dv) = (0.5 * len * ang.cos(), 0.5 * len * ang.sin());
        let ends = [[cu - du, cv - dv], [cu + du, cv + dv]];
        let inside = |p: &[f64; 2]| {
            p[0] >= 10.0 && p[0] <= W as f64 - 11.0 && p[1] >= 10.0 && p[1] <= H as f64 - 11.0
        };
        if !ends.iter().all(inside) {
            continue;
        }
        let seg = Primitive::Segment {
            a: back(ends[0][0], ends[0][1], 0.8 + 0.6 * rng.uniform()),
            b: back(ends[1][0], ends[1][1], 0.8 + 0.6 * rng.uniform()),
            width: SEGMENT_WIDTH,
        };
        return (seg, ends);
    }
}

fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    (x.iter().map(|e| e * e).sum::<f64>() / x.len() as f64).sqrt()
}

/// Angle (degrees, undirected) between the true segment and a detected line, and the
/// distance (px) of the true midpoint from that line.
fn line_errors(ends: &[[f64; 2]; 2], line: &vs_vision::lines::ImageLine) -> (f64, f64) {
    let (ex, ey) = (ends[1][0] - ends[0][0], ends[1][1] - ends[0][1]);
    let len = (ex * ex + ey * ey).sqrt();
    let n = [-ey / len, ex / len];
    let cos = (n[0] * line.normal[0] + n[1] * line.normal[1])
        .abs()
        .min(1.0);
    let mid = [
        0.5 * (ends[0][0] + ends[1][0]),
        0.5 * (ends[0][1] + ends[1][1]),
    ];
    (cos.acos().to_degrees(), line.distance(mid))
}

fn write_frame(
    out: &Option<std::path::PathBuf>,
    name: &str,
    img: &vs_vision::image::GrayImage,
) -> Result<(), String> {
    if let Some(dir) = out {
        std::fs::write(dir.join(name), img.to_pgm()).map_err(|e| format!("{name}: {e}"))?;
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("vision_accuracy: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let o = options()?;
    if let Some(dir) = &o.out {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let view = view();
    let mut rng = NoiseRng::new(o.seed);
    let dots: Vec<_> = (0..o.n).map(|_| dot_scene(&mut rng)).collect();
    let segments: Vec<_> = (0..o.n).map(|_| segment_scene(&mut rng)).collect();
    let (dot_params, line_params) = (DotParams::default(), LineParams::default());
    let mut results = Vec::new();
    let mut truth = Vec::new();
    for (ci, &noise) in NOISE.iter().enumerate() {
        let settings = |k: usize| RenderSettings {
            blur_sigma: o.blur,
            noise_sigma: noise,
            seed: o.seed * 1_000_003 + (ci * o.n + k) as u64,
            ..RenderSettings::default()
        };
        // dots
        let (mut errs, mut misses, mut secs) = (Vec::new(), 0usize, 0.0);
        let mut dot_truth = Vec::new();
        for (k, (dot, c)) in dots.iter().enumerate() {
            let img = render(&view, std::slice::from_ref(dot), &settings(k));
            let t0 = Instant::now();
            let found = detect_dots(&img, &dot_params);
            secs += t0.elapsed().as_secs_f64();
            let e = found
                .iter()
                .map(|d| ((d.u - c[0]).powi(2) + (d.v - c[1]).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            if e < 3.0 {
                errs.push(e);
            } else {
                misses += 1;
            }
            let file = format!("dot_n{noise:.0}_{k:04}.pgm");
            write_frame(&o.out, &file, &img)?;
            dot_truth.push(json!({"file": file, "u": c[0], "v": c[1], "radius_px": DOT_RADIUS_PX}));
        }
        let dot_result = json!({
            "rms_px": rms(&errs), "max_px": errs.iter().cloned().fold(0.0, f64::max),
            "misses": misses, "ms_per_frame": 1e3 * secs / o.n as f64,
        });
        // segments
        let (mut angs, mut offs, mut misses, mut secs) = (Vec::new(), Vec::new(), 0usize, 0.0);
        let mut seg_truth = Vec::new();
        for (k, (seg, ends)) in segments.iter().enumerate() {
            let img = render(&view, std::slice::from_ref(seg), &settings(o.n + k));
            let t0 = Instant::now();
            let found = detect_lines(&img, &line_params);
            secs += t0.elapsed().as_secs_f64();
            match found.first() {
                Some(l) => {
                    let (a, d) = line_errors(ends, l);
                    angs.push(a);
                    offs.push(d);
                }
                None => misses += 1,
            }
            let file = format!("seg_n{noise:.0}_{k:04}.pgm");
            write_frame(&o.out, &file, &img)?;
            seg_truth
                .push(json!({"file": file, "a": ends[0], "b": ends[1], "width_px": SEGMENT_WIDTH}));
        }
        let line_result = json!({
            "rms_angle_deg": rms(&angs), "max_angle_deg": angs.iter().cloned().fold(0.0, f64::max),
            "rms_mid_offset_px": rms(&offs), "max_mid_offset_px": offs.iter().cloned().fold(0.0, f64::max),
            "misses": misses, "ms_per_frame": 1e3 * secs / o.n as f64,
        });
        results.push(json!({"noise_sigma": noise, "dot": dot_result, "line": line_result}));
        truth.push(json!({"noise_sigma": noise, "dots": dot_truth, "segments": seg_truth}));
    }
    let settings = json!({
        "n": o.n, "seed": o.seed, "blur_sigma": o.blur, "width": W, "height": H,
        "intrinsics": K, "dot_radius_px": DOT_RADIUS_PX, "segment_width_px": SEGMENT_WIDTH,
        "segment_length_px": [150.0, 300.0], "supersample": RenderSettings::default().supersample,
        "background": RenderSettings::default().background,
        "foreground": RenderSettings::default().foreground,
    });
    if let Some(dir) = &o.out {
        let t = json!({"settings": settings, "configs": truth});
        let path = dir.join("truth.json");
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&t).map_err(|e| e.to_string())?,
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let out: Value = json!({"tool": "vs-vision", "settings": settings, "results": results});
    println!(
        "{}",
        serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
    );
    Ok(())
}
