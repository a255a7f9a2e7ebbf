use vs_runtime::camera::NoiseRng;
use vs_vision::detect::{detect_dots, otsu_threshold, DotParams};
use vs_vision::image::GrayImage;
use vs_vision::render::{render, Primitive, RenderSettings, View};

use crate::{identity_view, K};

/// A camera pose that is not the identity: rotated about a tilted axis, shifted.
fn tilted_view() -> View {
    let (a, b) = (0.3_f64, -0.2_f64);
    // R = Rx(a) Ry(b), columns are the camera axes in the base frame
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, a.cos(), -a.sin()],
        [0.0, a.sin(), a.cos()],
    ];
    let ry = [
        [b.cos(), 0.0, b.sin()],
        [0.0, 1.0, 0.0],
        [-b.sin(), 0.0, b.cos()],
    ];
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| rx[i][k] * ry[k][j]).sum();
        }
    }
    View::new(r, [0.1, -0.05, -0.2], K, 640, 480)
}

/// Random base-frame points that `view` sees well inside the image, at 0.6–1.5 m.
fn points_in_view(view: &View, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = NoiseRng::new(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let (u, v) = (40.0 + 560.0 * rng.uniform(), 40.0 + 400.0 * rng.uniform());
        let z = 0.6 + 0.9 * rng.uniform();
        let xc = [(u - K[2]) / K[0] * z, (v - K[3]) / K[1] * z, z];
        // x = R x_c + t
        let r = &view.r;
        let x = [0, 1, 2].map(|i| (0..3).map(|k| r[i][k] * xc[k]).sum::<f64>() + view.t[i]);
        out.push(x);
    }
    out
}

#[test]
fn projection_inverts_the_back_projection() {
    let view = tilted_view();
    for x in points_in_view(&view, 20, 1) {
        let p = view.project(&x).unwrap();
        let xc = view.to_camera(&x);
        assert!((p[0] - (K[0] * xc[0] / xc[2] + K[2])).abs() < 1e-9);
        assert!(
            p[0] > 39.9 && p[0] < 600.1 && p[1] > 39.9 && p[1] < 440.1,
            "{p:?}"
        );
    }
    // behind the camera: not visible
    let behind = [0.0, 0.0, -1.0];
    assert_eq!(identity_view().project(&behind), None);
}

/// Noise-free dots: the grey-weighted centroid finds the projected centre to 0.02 px
/// for dots of 2.5–8 px radius at random sub-pixel positions.
#[test]
fn dot_centroids_are_subpixel_exact_without_noise() {
    let view = tilted_view();
    let pts = points_in_view(&view, 25, 2);
    let mut worst: f64 = 0.0;
    for (k, x) in pts.iter().enumerate() {
        let z = view.to_camera(x)[2];
        let radius_px = 2.5 + 5.5 * (k as f64 / 24.0);
        let dot = Primitive::Dot {
            center: *x,
            radius: radius_px * z / K[0],
        };
        let img = render(&view, &[dot], &RenderSettings::default());
        let dots = detect_dots(&img, &DotParams::default());
        assert_eq!(dots.len(), 1, "dot {k}: {dots:?}");
        let p = view.project(x).unwrap();
        let e = ((dots[0].u - p[0]).powi(2) + (dots[0].v - p[1]).powi(2)).sqrt();
        worst = worst.max(e);
        assert!(!dots[0].touches_border);
    }
    eprintln!("noise-free worst centroid error: {worst:.4} px");
    assert!(worst < 0.02, "worst centroid error {worst} px");
}

/// Blur σ = 1 px and noise σ = 3 grey levels: still within 0.15 px (radius 5 px).
#[test]
fn dot_centroids_under_blur_and_noise() {
    let view = identity_view();
    let pts = points_in_view(&view, 20, 3);
    let mut sq = 0.0;
    for (k, x) in pts.iter().enumerate() {
        let settings = RenderSettings {
            blur_sigma: 1.0,
            noise_sigma: 3.0,
            seed: k as u64,
            ..RenderSettings::default()
        };
        let dot = Primitive::Dot {
            center: *x,
            radius: 5.0 * x[2] / K[0],
        };
        let img = render(&view, &[dot], &settings);
        let dots = detect_dots(&img, &DotParams::default());
        assert_eq!(dots.len(), 1, "dot {k}: {} found", dots.len());
        let p = view.project(x).unwrap();
        let e2 = (dots[0].u - p[0]).powi(2) + (dots[0].v - p[1]).powi(2);
        assert!(e2.sqrt() < 0.15, "dot {k}: error {} px", e2.sqrt());
        sq += e2;
    }
    let rms = (sq / pts.len() as f64).sqrt();
    eprintln!("blur 1 px + noise 3 levels: rms centroid error {rms:.4} px");
    assert!(rms < 0.08, "rms {rms} px");
}

#[test]
fn rendering_is_deterministic_and_seeded() {
    let view = identity_view();
    let scene = [
        Primitive::Dot {
            center: [0.05, 0.02, 1.0],
            radius: 0.004,
        },
        Primitive::Segment {
            a: [-0.1, -0.1, 1.0],
            b: [0.1, 0.05, 1.2],
            width: 2.0,
        },
    ];
    let s = RenderSettings {
        blur_sigma: 0.8,
        noise_sigma: 2.0,
        seed: 7,
        ..RenderSettings::default()
    };
    let a = render(&view, &scene, &s);
    let b = render(&view, &scene, &s);
    assert_eq!(a, b);
    let c = render(&view, &scene, &RenderSettings { seed: 8, ..s });
    assert_ne!(a, c);
    let pgm = a.to_pgm();
    assert!(pgm.starts_with(b"P5\n640 480\n255\n"));
    assert_eq!(pgm.len(), 15 + 640 * 480);
}

/// A segment covers the pixels within half its width of the projected 2-D segment and
/// none far from it; its anti-aliased coverage sums to length × width.
#[test]
fn a_segment_covers_its_projection() {
    let view = identity_view();
    let (a, b) = ([-0.1, -0.05, 1.0], [0.15, 0.1, 1.0]);
    let s = RenderSettings::default();
    let img = render(&view, &[Primitive::Segment { a, b, width: 3.0 }], &s);
    let (pa, pb) = (view.project(&a).unwrap(), view.project(&b).unwrap());
    let len = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt();
    // covered area (pixels) from the grey levels, against the capsule's area
    let area: f64 = img
        .data
        .iter()
        .map(|&p| (p as f64 - s.background) / (s.foreground - s.background))
        .sum();
    let capsule = len * 3.0 + std::f64::consts::PI * 1.5 * 1.5;
    assert!(
        (area - capsule).abs() / capsule < 0.01,
        "{area} vs {capsule}"
    );
    // the midpoint is fully covered, a point 5 px off the segment not at all
    let mid = [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0];
    assert_eq!(
        img.get(mid[0].round() as usize, mid[1].round() as usize),
        Some(230)
    );
    let (nx, ny) = (-(pb[1] - pa[1]) / len, (pb[0] - pa[0]) / len);
    let off = [mid[0] + 5.0 * nx, mid[1] + 5.0 * ny];
    assert_eq!(
        img.get(off[0].round() as usize, off[1].round() as usize),
        Some(20)
    );
}

#[test]
fn several_dots_and_a_dot_at_the_border() {
    let view = identity_view();
    let scene: Vec<Primitive> = [[-0.1, -0.1], [0.1, 0.05], [0.0, 0.12]]
        .iter()
        .map(|&[x, y]| Primitive::Dot {
            center: [x, y, 1.0],
            radius: 0.005,
        })
        .chain([Primitive::Dot {
            // centre exactly on the left border
            center: [-320.0 / 800.0, 0.0, 1.0],
            radius: 0.005,
        }])
        .collect();
    let img = render(&view, &scene, &RenderSettings::default());
    let dots = detect_dots(&img, &DotParams::default());
    assert_eq!(dots.len(), 4, "{dots:?}");
    assert_eq!(dots.iter().filter(|d| d.touches_border).count(), 1);
    let cut = dots.iter().find(|d| d.touches_border).unwrap();
    // half of it is outside: the centroid is pulled inside by ~4r/3π = 1.7 px
    assert!(cut.u > 1.0, "{cut:?}");
}

#[test]
fn otsu_separates_two_levels_and_small_blobs_are_rejected() {
    let mut img = GrayImage::filled(50, 40, 30);
    for j in 10..20 {
        for i in 10..25 {
            img.data[j * 50 + i] = 200;
        }
    }
    img.data[35 * 50 + 40] = 200; // a single hot pixel
    let t = otsu_threshold(&img);
    assert!((30..200).contains(&t), "{t}");
    let dots = detect_dots(&img, &DotParams::default());
    assert_eq!(dots.len(), 1, "{dots:?}");
    assert!((dots[0].u - 17.0).abs() < 1e-9 && (dots[0].v - 14.5).abs() < 1e-9);
    assert_eq!(dots[0].pixels, 150);
    // a uniform image has no dots
    assert!(detect_dots(&GrayImage::filled(20, 20, 90), &DotParams::default()).is_empty());
}

/// A filled region's area and centroid by its image moments: a disc of 20 px radius and
/// a capsule (a 12 px wide, 40 px long segment with round ends) at 30°.
#[test]
fn filled_regions_area_centroid_and_orientation_by_moments() {
    let view = crate::identity_view();
    let regions = DotParams {
        max_elongation: f64::INFINITY,
        min_fill: 0.0,
        ..DotParams::default()
    };
    for (i, (u, v)) in [(200.3, 150.7), (401.55, 301.25), (320.0, 240.0)]
        .into_iter()
        .enumerate()
    {
        let (x, y) = ((u - 320.0) / 800.0, (v - 240.0) / 800.0);
        let disc = Primitive::Dot {
            center: [x, y, 1.0],
            radius: 20.0 / 800.0,
        };
        let img = render(&view, &[disc], &RenderSettings::default());
        let d = &detect_dots(&img, &regions)[0];
        let area = std::f64::consts::PI * 400.0;
        assert!(
            (d.area - area).abs() < 0.005 * area,
            "case {i}: area {} vs {area}",
            d.area
        );
        assert!(
            (d.u - u).abs() < 0.01 && (d.v - v).abs() < 0.01,
            "case {i}: {d:?}"
        );
        // a uniform disc: μ20 = μ02 = r²/4, μ11 = 0
        let [a, b, c] = d.moments;
        assert!(
            (a - 100.0).abs() < 2.0 && (c - 100.0).abs() < 2.0 && b.abs() < 0.5,
            "{:?}",
            d.moments
        );
    }
    let (len, w, ang) = (40.0, 12.0, 30f64.to_radians());
    let (cu, cv) = (310.4, 250.6);
    let end = |s: f64| {
        let (u, v) = (
            cu + s * 0.5 * len * ang.cos(),
            cv + s * 0.5 * len * ang.sin(),
        );
        [(u - 320.0) / 800.0, (v - 240.0) / 800.0, 1.0]
    };
    let bar = Primitive::Segment {
        a: end(-1.0),
        b: end(1.0),
        width: w,
    };
    let img = render(&view, &[bar], &RenderSettings::default());
    let found = detect_dots(&img, &regions);
    assert_eq!(found.len(), 1);
    let d = &found[0];
    let area = len * w + std::f64::consts::PI * (w / 2.0) * (w / 2.0);
    assert!(
        (d.area - area).abs() < 0.01 * area,
        "capsule area {} vs {area}",
        d.area
    );
    assert!((d.u - cu).abs() < 0.01 && (d.v - cv).abs() < 0.01, "{d:?}");
    let [a, b, c] = d.moments;
    let orientation = 0.5 * (2.0 * b).atan2(a - c);
    assert!(
        (orientation - ang).abs() < 0.01,
        "orientation {orientation} vs {ang}"
    );
    // as a dot it is refused (elongated)
    assert!(detect_dots(&img, &DotParams::default()).is_empty());
}
