use vs_runtime::camera::NoiseRng;
use vs_vision::lines::{detect_lines, ImageLine, LineParams};
use vs_vision::render::{render, Primitive, RenderSettings, View};

use crate::{identity_view, K};

/// A random 3-D segment whose image runs 150–350 px through the inner image, at depths
/// 0.8–1.4 m (ends at different depths: a perspective line).
fn segment(rng: &mut NoiseRng) -> ([f64; 3], [f64; 3]) {
    let back = |u: f64, v: f64, z: f64| [(u - K[2]) / K[0] * z, (v - K[3]) / K[1] * z, z];
    let (cu, cv) = (200.0 + 240.0 * rng.uniform(), 150.0 + 180.0 * rng.uniform());
    let ang = std::f64::consts::PI * rng.uniform();
    let half = 75.0 + 100.0 * rng.uniform();
    let (du, dv) = (half * ang.cos(), half * ang.sin());
    (
        back(cu - du, cv - dv, 0.8 + 0.6 * rng.uniform()),
        back(cu + du, cv + dv, 0.8 + 0.6 * rng.uniform()),
    )
}

/// Angle (rad, undirected) and the distances of the projected ends from `line`.
fn errors(view: &View, line: &ImageLine, a: &[f64; 3], b: &[f64; 3]) -> (f64, f64) {
    let (pa, pb) = (view.project(a).unwrap(), view.project(b).unwrap());
    let (ex, ey) = (pb[0] - pa[0], pb[1] - pa[1]);
    let len = (ex * ex + ey * ey).sqrt();
    let true_n = [-ey / len, ex / len];
    let cos = (true_n[0] * line.normal[0] + true_n[1] * line.normal[1]).abs();
    let ang = cos.min(1.0).acos();
    (ang, line.distance(pa).max(line.distance(pb)))
}

fn run(settings: &RenderSettings, n: usize, seed: u64) -> (f64, f64) {
    let view = identity_view();
    let mut rng = NoiseRng::new(seed);
    let (mut worst_ang, mut worst_d): (f64, f64) = (0.0, 0.0);
    for k in 0..n {
        let (a, b) = segment(&mut rng);
        let img = render(
            &view,
            &[Primitive::Segment { a, b, width: 3.0 }],
            &RenderSettings {
                seed: seed + k as u64,
                ..settings.clone()
            },
        );
        let lines = detect_lines(&img, &LineParams::default());
        assert!(!lines.is_empty(), "segment {k}: no line");
        let (ang, d) = errors(&view, &lines[0], &a, &b);
        worst_ang = worst_ang.max(ang);
        worst_d = worst_d.max(d);
        // the bar's own width: residual ≈ 3/√12 ≈ 0.87 px
        assert!(lines[0].residual < 1.2, "segment {k}: {:?}", lines[0]);
    }
    (worst_ang.to_degrees(), worst_d)
}

/// Noise-free: the fitted line is within 0.03° and 0.06 px of the projected segment (the
/// Hough bins alone are 0.25° and 1 px).
#[test]
fn lines_are_subpixel_without_noise() {
    let (ang, d) = run(&RenderSettings::default(), 12, 10);
    eprintln!("noise-free lines: worst angle {ang:.4}°, worst end distance {d:.4} px");
    assert!(ang < 0.03 && d < 0.06, "{ang}° {d} px");
}

/// Blur σ = 1 px and noise σ = 4 grey levels.
#[test]
fn lines_under_blur_and_noise() {
    let s = RenderSettings {
        blur_sigma: 1.0,
        noise_sigma: 4.0,
        ..RenderSettings::default()
    };
    let (ang, d) = run(&s, 12, 20);
    eprintln!("blur 1 px + noise 4 levels: worst angle {ang:.4}°, worst end distance {d:.4} px");
    assert!(ang < 0.05 && d < 0.1, "{ang}° {d} px");
}

/// The paper's scene: two lines crossing at 60°, both found, each matched to its own.
#[test]
fn two_crossing_lines_are_both_found() {
    let view = identity_view();
    let (a1, b1) = ([-0.15, -0.05, 1.0], [0.15, 0.05, 1.1]);
    let (a2, b2) = ([-0.05, -0.12, 1.2], [0.06, 0.12, 0.9]);
    let scene = [
        Primitive::Segment {
            a: a1,
            b: b1,
            width: 3.0,
        },
        Primitive::Segment {
            a: a2,
            b: b2,
            width: 3.0,
        },
    ];
    let img = render(&view, &scene, &RenderSettings::default());
    let lines = detect_lines(&img, &LineParams::default());
    assert_eq!(lines.len(), 2, "{lines:?}");
    for (a, b) in [(a1, b1), (a2, b2)] {
        let best = lines
            .iter()
            .map(|l| errors(&view, l, &a, &b))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        assert!(best.0.to_degrees() < 0.1 && best.1 < 0.3, "{best:?}");
    }
    // an empty image has no lines
    let blank = render(&view, &[], &RenderSettings::default());
    assert!(detect_lines(&blank, &LineParams::default()).is_empty());
}
