//! Search windows: rendering only the windows gives the full frame's bytes there, and
//! windowed detection finds what full-frame detection finds, or reports the primitive
//! lost when it has left its window.

use vs_runtime::camera::NoiseRng;
use vs_vision::detect::{detect_dots, detect_dots_near, DotParams};
use vs_vision::image::{band_spans, rect_spans};
use vs_vision::lines::{detect_line_near, detect_lines, ImageLine, LineParams};
use vs_vision::render::{render, render_spans, Primitive, RenderSettings, View};
use vs_vision::track::{DirectedLine, DotTracker, Gates, LineTracker, Lost, TrackState};

use crate::{identity_view, K};

/// A segment at 1 m depth through the image point `c` (px) at `deg` degrees on the
/// image, `half` px long each side.
fn segment(c: [f64; 2], deg: f64, half: f64) -> Primitive {
    let (s, co) = deg.to_radians().sin_cos();
    let p = |k: f64| {
        [
            (c[0] + k * half * co - K[2]) / K[0],
            (c[1] + k * half * s - K[3]) / K[1],
            1.0,
        ]
    };
    Primitive::Segment {
        a: p(-1.0),
        b: p(1.0),
        width: 3.0,
    }
}

fn ends(view: &View, p: &Primitive) -> [[f64; 2]; 2] {
    match p {
        Primitive::Segment { a, b, .. } => [view.project(a).unwrap(), view.project(b).unwrap()],
        _ => unreachable!(),
    }
}

/// Angle (deg, undirected) between two lines and the largest distance of `pts` from one
/// to the other.
fn difference(a: &ImageLine, b: &ImageLine, pts: &[[f64; 2]]) -> (f64, f64) {
    let cos = (a.normal[0] * b.normal[0] + a.normal[1] * b.normal[1])
        .abs()
        .min(1.0);
    let d = pts
        .iter()
        .map(|&p| b.distance(a.foot(p)))
        .fold(0.0, f64::max);
    (cos.acos().to_degrees(), d)
}

#[test]
fn windows_render_as_the_full_frame() {
    let view = identity_view();
    let scene = [
        segment([300.0, 200.0], 20.0, 500.0),
        segment([340.0, 260.0], 80.0, 500.0),
        Primitive::Dot {
            center: [0.05, 0.03, 1.0],
            radius: 0.0075,
        },
    ];
    for blur in [0.0, 1.0] {
        let s = RenderSettings {
            blur_sigma: blur,
            noise_sigma: 10.0,
            seed: 7,
            ..RenderSettings::default()
        };
        let full = render(&view, &scene, &s);
        let mut spans = band_spans(640, 480, [0.3, -0.9], -150.0, 23.0);
        spans.extend(rect_spans(640, 480, [330.0, 400.0], [230.0, 300.0]));
        let part = render_spans(&view, &scene, &s, &spans);
        let mut inside = vec![false; 640 * 480];
        for sp in &spans {
            inside[sp.row * 640 + sp.start..sp.row * 640 + sp.end].fill(true);
        }
        let (mut same, mut outside_bg) = (0, true);
        for (k, (&ins, (&p, &f))) in inside
            .iter()
            .zip(part.data.iter().zip(&full.data))
            .enumerate()
        {
            if ins {
                assert_eq!(p, f, "blur {blur}, pixel {k}");
                same += 1;
            } else {
                outside_bg &= p == 20;
            }
        }
        assert!(same > 20_000 && outside_bg, "{same}");
        // spans off the image or empty are skipped
        let odd = [
            vs_vision::image::Span {
                row: 900,
                start: 0,
                end: 10,
            },
            vs_vision::image::Span {
                row: 3,
                start: 50,
                end: 10,
            },
            vs_vision::image::Span {
                row: 4,
                start: 600,
                end: 9000,
            },
        ];
        let part = render_spans(&view, &scene, &s, &odd);
        assert_eq!(part.data[4 * 640 + 610], full.data[4 * 640 + 610]);
    }
}

/// Without sensor noise only the pixels a shape reaches are composed (the rest is the
/// background the image is filled with): the same bytes as composing every pixel (a
/// noise of 1e-300 grey levels takes that path and changes no level).
#[test]
fn noiseless_rendering_composes_only_where_the_shapes_reach() {
    let view = identity_view();
    let scene = [
        segment([300.0, 200.0], 20.0, 500.0),
        segment([340.0, 260.0], 80.0, 500.0),
        segment([100.0, 400.0], 0.0, 300.0),
        Primitive::Dot {
            center: [0.05, 0.03, 1.0],
            radius: 0.0075,
        },
    ];
    let settings = |noise_sigma: f64| RenderSettings {
        noise_sigma,
        seed: 7,
        ..RenderSettings::default()
    };
    let mut spans = band_spans(640, 480, [0.3, -0.9], -150.0, 23.0);
    spans.extend(rect_spans(640, 480, [330.0, 400.0], [230.0, 300.0]));
    for spans in [None, Some(&spans)] {
        let draw = |s: &RenderSettings| match spans {
            None => render(&view, &scene, s),
            Some(sp) => render_spans(&view, &scene, s, sp),
        };
        let (fast, full) = (draw(&settings(0.0)), draw(&settings(1e-300)));
        assert!(fast.data == full.data, "windowed: {}", spans.is_some());
        let bright = fast.data.iter().filter(|&&p| p > 100).count();
        assert!(bright > 300, "{bright} bright pixels");
    }
}

/// Random segments, 150–600 px long, with and without noise: the line found in a window
/// around a prediction 6 px and 1° off is the full frame's line to 0.01 px over the
/// segment and 0.001°.
#[test]
fn windowed_line_is_the_full_frame_line() {
    let view = identity_view();
    let mut rng = NoiseRng::new(41);
    let params = LineParams::default();
    let (mut worst_deg, mut worst_px): (f64, f64) = (0.0, 0.0);
    for k in 0..24 {
        let c = [200.0 + 240.0 * rng.uniform(), 150.0 + 180.0 * rng.uniform()];
        let deg = 180.0 * rng.uniform();
        let seg = segment(c, deg, 75.0 + 225.0 * rng.uniform());
        let s = RenderSettings {
            noise_sigma: if k % 2 == 0 { 0.0 } else { 10.0 },
            seed: k,
            ..RenderSettings::default()
        };
        let img = render(&view, std::slice::from_ref(&seg), &s);
        let full = detect_lines(&img, &params);
        assert_eq!(full.len(), 1, "scene {k}: {full:?}");
        // the prediction: the true line turned by 1° about the centre and moved 6 px
        let [a, b] = ends(&view, &seg);
        let truth = DirectedLine::through(a, b);
        let phi = truth.normal[1].atan2(truth.normal[0]) + 1f64.to_radians();
        let n = [phi.cos(), phi.sin()];
        let rho = n[0] * c[0] + n[1] * c[1] + 6.0;
        let near = detect_line_near(&img, n, rho, 20.0, 0.1, &params)
            .unwrap_or_else(|| panic!("scene {k}: not found in its window"));
        let (deg_err, px_err) = difference(&near, &full[0], &[a, b]);
        worst_deg = worst_deg.max(deg_err);
        worst_px = worst_px.max(px_err);
    }
    eprintln!("windowed vs full frame: worst {worst_deg:.2e} deg, {worst_px:.2e} px");
    assert!(
        worst_deg < 1e-3 && worst_px < 0.01,
        "{worst_deg} deg {worst_px} px"
    );
}

/// A line outside its window (30 px from the prediction, gate 20 px) or turned out of it
/// (0.3 rad, gate 0.1 rad) is not found; an empty frame has none.
#[test]
fn windowed_line_outside_the_window_is_not_found() {
    let view = identity_view();
    let params = LineParams::default();
    for noise in [0.0, 10.0] {
        let s = RenderSettings {
            noise_sigma: noise,
            ..RenderSettings::default()
        };
        let img = render(&view, &[segment([320.0, 240.0], 30.0, 400.0)], &s);
        let phi = 120f64.to_radians(); // the normal of a line at 30°
        let n = [phi.cos(), phi.sin()];
        let rho = n[0] * 320.0 + n[1] * 240.0;
        assert!(detect_line_near(&img, n, rho, 20.0, 0.1, &params).is_some());
        assert!(detect_line_near(&img, n, rho + 30.0, 20.0, 0.1, &params).is_none());
        let turned = [(phi + 0.3).cos(), (phi + 0.3).sin()];
        let rho_t = turned[0] * 320.0 + turned[1] * 240.0;
        assert!(
            detect_line_near(&img, turned, rho_t, 20.0, 0.1, &params).is_none(),
            "noise {noise}"
        );
        let blank = render(&view, &[], &s);
        assert!(detect_line_near(&blank, n, rho, 20.0, 0.1, &params).is_none());
        // bad input
        assert!(detect_line_near(&img, [0.0, 0.0], rho, 20.0, 0.1, &params).is_none());
        assert!(detect_line_near(&img, n, f64::NAN, 20.0, 0.1, &params).is_none());
        assert!(detect_line_near(&img, n, rho, f64::INFINITY, 0.1, &params).is_some());
        assert!(detect_line_near(&img, n, rho, 20.0, f64::NAN, &params).is_none());
    }
}

/// The paper's two lines tracked with windows through a sequence (2 px and 0.3° per
/// frame, noise σ = 10, rendering only the windows) agree with full-frame tracking to
/// 0.01 px; then one line jumps 40 px sideways (about 39 px across itself, out of its
/// window): it is lost, the other is not.
#[test]
fn windowed_tracking_follows_the_full_frame_tracking() {
    let view = identity_view();
    let params = LineParams::default();
    let scene = |f: f64, jump: f64| {
        [
            segment([300.0 + 2.0 * f, 220.0], 20.0 + 0.3 * f, 600.0),
            segment([340.0 + jump, 250.0 - 2.0 * f], 80.0 - 0.3 * f, 600.0),
        ]
    };
    let initial: Vec<DirectedLine> = scene(0.0, 0.0)
        .iter()
        .map(|p| {
            let [a, b] = ends(&view, p);
            DirectedLine::through(a, b)
        })
        .collect();
    let mut windowed = LineTracker::new(&initial, [320.0, 240.0], Gates::default());
    let mut full = windowed.clone();
    for f in 1..12 {
        let s = RenderSettings {
            noise_sigma: 10.0,
            seed: f,
            ..RenderSettings::default()
        };
        let sc = scene(f as f64, 0.0);
        let win = render_spans(&view, &sc, &s, &windowed.windows(640, 480, &params));
        let a = windowed.update_image(&win, &params);
        let b = full.update(&detect_lines(&render(&view, &sc, &s), &params));
        for (x, y) in a.iter().zip(&b) {
            match (x, y) {
                (TrackState::Tracked(x), TrackState::Tracked(y)) => {
                    let c = [320.0, 240.0];
                    let d = (x.signed_distance(c) - y.signed_distance(c)).abs();
                    let cos = x.normal[0] * y.normal[0] + x.normal[1] * y.normal[1];
                    assert!(d < 0.01 && cos > (1e-5f64).cos(), "frame {f}: {x:?} {y:?}");
                }
                _ => panic!("frame {f}: {a:?} {b:?}"),
            }
        }
    }
    let sc = scene(12.0, 40.0);
    let s = RenderSettings::default();
    let win = render_spans(&view, &sc, &s, &windowed.windows(640, 480, &params));
    let st = windowed.update_image(&win, &params);
    assert!(matches!(st[0], TrackState::Tracked(_)), "{st:?}");
    assert_eq!(st[1], TrackState::Lost(Lost::NotFound), "{st:?}");
}

/// Dots: the windowed centroid is the full frame's (to 0.001 px without noise, 0.02 px
/// at σ = 10); a dot out of its window is not found, and one cut by the window's edge
/// counts as at the border.
#[test]
fn windowed_dots() {
    let view = identity_view();
    let params = DotParams::default();
    let mut rng = NoiseRng::new(5);
    for k in 0..12 {
        let (u, v) = (60.0 + 520.0 * rng.uniform(), 60.0 + 360.0 * rng.uniform());
        let dot = Primitive::Dot {
            center: [(u - K[2]) / K[0], (v - K[3]) / K[1], 1.0],
            radius: 0.0075,
        };
        let s = RenderSettings {
            noise_sigma: if k % 2 == 0 { 0.0 } else { 10.0 },
            seed: k,
            ..RenderSettings::default()
        };
        let img = render(&view, std::slice::from_ref(&dot), &s);
        let full = detect_dots(&img, &params);
        let near = detect_dots_near(&img, [u + 7.0, v - 5.0], 32.0, &params);
        assert_eq!((full.len(), near.len()), (1, 1), "dot {k}");
        let e = (full[0].u - near[0].u).hypot(full[0].v - near[0].v);
        // with noise the window's background level (from its 65 × 65 pixels, standard
        // error 0.15 grey levels) differs from the full frame's, and with it the weights
        // of the rim
        let tol = if s.noise_sigma > 0.0 { 0.02 } else { 0.001 };
        assert!(e < tol && !near[0].touches_border, "dot {k}: {e} px");
        assert!(detect_dots_near(&img, [u + 60.0, v], 32.0, &params).is_empty());
        let cut = detect_dots_near(&img, [u + 32.0, v], 32.0, &params);
        assert!(cut.iter().all(|d| d.touches_border), "dot {k}: {cut:?}");
    }
    // the tracker: found through its window, then lost when the dot jumps out of it
    let at = |u: f64| Primitive::Dot {
        center: [(u - K[2]) / K[0], 0.0, 1.0],
        radius: 0.0075,
    };
    let s = RenderSettings::default();
    let mut tr = DotTracker::new(&[[300.0, 240.0]], Gates::default());
    let img = render_spans(&view, &[at(305.0)], &s, &tr.windows(640, 480));
    assert!(
        matches!(tr.update_image(&img, &params)[0], TrackState::Tracked(p) if (p[0] - 305.0).abs() < 0.01)
    );
    let img = render_spans(&view, &[at(400.0)], &s, &tr.windows(640, 480));
    assert_eq!(
        tr.update_image(&img, &params)[0],
        TrackState::Lost(Lost::NotFound)
    );
}

/// A second line in a window shows as a rival Hough peak of comparable weight, and the
/// tracker reports the track ambiguous; one line alone, long or short (whose votes
/// spread over φ), has no rival of half its weight.
#[test]
fn a_second_line_in_the_window_makes_the_track_ambiguous() {
    use vs_vision::track::LINE_AMBIGUITY;
    let view = identity_view();
    let s = RenderSettings::default();
    let params = LineParams::default();
    let line_of = |p: &Primitive| {
        let [a, b] = ends(&view, p);
        DirectedLine::through(a, b)
    };
    for half in [300.0, 40.0] {
        let one = segment([320.0, 240.0], 20.0, half);
        let pred = line_of(&one);
        let img = render(&view, std::slice::from_ref(&one), &s);
        let l = detect_line_near(&img, pred.normal, pred.rho, 20.0, 0.1, &params).unwrap();
        assert!(
            l.rival < LINE_AMBIGUITY * l.votes,
            "half length {half}: rival {} of {}",
            l.rival,
            l.votes
        );
        // a parallel segment 12 px beside it, inside the ±20 px window
        let beside = segment([320.0 - 12.0 * 0.342, 240.0 + 12.0 * 0.940], 20.0, half);
        let img = render(&view, &[one.clone(), beside], &s);
        let l = detect_line_near(&img, pred.normal, pred.rho, 20.0, 0.1, &params).unwrap();
        assert!(
            l.rival >= LINE_AMBIGUITY * l.votes,
            "half length {half}: rival {} of {}",
            l.rival,
            l.votes
        );
        let mut tr = LineTracker::new(&[pred], [320.0, 240.0], Gates::default());
        assert_eq!(
            tr.update_image(&img, &params),
            vec![TrackState::Lost(Lost::Ambiguous)]
        );
    }
}

/// The two-stage tracked update (`LineTracker::update_lazy`): the first frame and a line
/// farther than the fit-only band from its prediction take the Hough window (`more` is
/// called); a line where predicted takes the fit alone, and gives the Hough path's line
/// to 0.01 px.
#[test]
fn a_tracked_line_is_updated_by_the_fit_alone_when_it_is_where_predicted() {
    let view = identity_view();
    let s = RenderSettings::default();
    let params = LineParams::default();
    let at = |dv: f64| segment([320.0, 240.0 + dv], 20.0, 250.0);
    let [a, b] = ends(&view, &at(0.0));
    let start = DirectedLine::through(a, b);
    let mut lazy = LineTracker::new(&[start], [320.0, 240.0], Gates::default());
    let mut full = lazy.clone();
    for (k, dv) in [0.0, 1.0, 2.0, 14.0, 15.0, 16.0].into_iter().enumerate() {
        let scene = [at(dv)];
        let img = render(&view, &scene, &s);
        let mut asked = 0;
        let got = lazy.update_lazy(&img, &params, &mut |spans| {
            asked += 1;
            render_spans(&view, &scene, &s, spans)
        });
        let want = full.update_image(&img, &params);
        // the first frame has no detection to compare with; the jump to 14 px is beyond
        // ±6 px, and so is the next prediction (14 + 12 px of motion, at 15)
        let hough = matches!(k, 0 | 3 | 4);
        assert_eq!(asked, usize::from(hough), "frame {k} (dv {dv})");
        match (got[0], want[0]) {
            (TrackState::Tracked(g), TrackState::Tracked(w)) => {
                let cos = g.normal[0] * w.normal[0] + g.normal[1] * w.normal[1];
                assert!(cos > (1e-5f64).cos(), "frame {k}: angle");
                assert!(
                    (g.rho - w.rho).abs() < 0.01,
                    "frame {k}: {} vs {}",
                    g.rho,
                    w.rho
                );
            }
            other => panic!("frame {k}: {other:?}"),
        }
    }
}

/// `band_spans` (which visits only the rows the band can meet) holds exactly the pixels
/// within `half` of the line, for random lines of every slope, inside and outside the
/// image.
#[test]
fn band_spans_are_the_pixels_within_the_band() {
    let mut rng = vs_runtime::camera::NoiseRng::new(3);
    let (w, h) = (64usize, 48usize);
    for case in 0..400 {
        let phi = std::f64::consts::PI * rng.uniform();
        let n = [phi.cos(), phi.sin()];
        let rho = -40.0 + 140.0 * rng.uniform();
        let half = 0.2 + 8.0 * rng.uniform();
        let spans = band_spans(w, h, n, rho, half);
        let mut got = vec![false; w * h];
        for s in &spans {
            for i in s.start..s.end {
                assert!(!got[s.row * w + i], "case {case}: pixel twice");
                got[s.row * w + i] = true;
            }
        }
        for j in 0..h {
            for i in 0..w {
                let d = (n[0] * i as f64 + n[1] * j as f64 - rho).abs();
                if (d - half).abs() > 1e-9 {
                    assert_eq!(got[j * w + i], d <= half, "case {case}: pixel ({i}, {j})");
                }
            }
        }
    }
}
