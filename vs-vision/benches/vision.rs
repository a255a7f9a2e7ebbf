//! Time per frame of rendering plus detection of the paper's two lines at 640 × 480
//! (issue 12's speed targets: ≤ 3 ms for a full-frame detection, the first frame or a
//! reacquisition; ≤ 0.5 ms for a tracked frame), with divan like the workspace's other
//! benches:
//!
//! `cargo bench -p vs-vision --bench vision` (add e.g. `-- tracked` to filter).
//!
//! The scene: two 3 px wide segments 2 m long at about 1 m depth, crossing at about 60°
//! near the image centre and crossing the whole image (the paper's two lines), seen by a
//! camera with the paper's intrinsics. The frames cycle through 16 poses of the lines
//! (each frame moves them by up to 1 px and 0.1°, as at 100 fps), without noise and with
//! sensor noise σ = 10 grey levels, no blur.
//!
//! - `full_frame`: `render` + `detect_lines` of the whole image;
//! - `tracked`: `render_spans` of the trackers' windows + `LineTracker::update_image`
//!   (windowed detection, `Gates::default()`: ±20 px, ±0.1 rad); `tracked_gate8`: the
//!   same with gates of ±8 px, ±0.05 rad;
//! - `render_full`, `detect_full`, `render_windows`, `detect_windows`: the parts.
//!
//! On a shared machine read the median (and repeat the run).

use divan::{black_box, Bencher};
use vs_vision::lines::{detect_lines, LineParams};
use vs_vision::render::{render, render_spans, Primitive, RenderSettings, View};
use vs_vision::track::{DirectedLine, Gates, LineTracker, TrackState};

fn main() {
    divan::main();
}

/// The paper's intrinsics `[fu, fv, u0, v0, s]` (640 × 480).
const K: [f64; 5] = [800.0, 800.0, 320.0, 240.0, 0.0];

/// Number of frames cycled through.
const FRAMES: usize = 16;

fn view() -> View {
    View::new(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0; 3],
        K,
        640,
        480,
    )
}

/// The two segments of frame `f`: through points near the image centre at 1 m depth,
/// at angles 20° and 80° on the image, moving on a small closed path.
fn scene(f: usize) -> [Primitive; 2] {
    let s = std::f64::consts::TAU * f as f64 / FRAMES as f64;
    let line = |cx: f64, cy: f64, deg: f64| {
        let (c, w) = ([cx / K[0], cy / K[1], 1.0], deg.to_radians());
        let d = [w.cos(), w.sin(), 0.0];
        Primitive::Segment {
            a: [c[0] - d[0], c[1] - d[1], c[2]],
            b: [c[0] + d[0], c[1] + d[1], c[2]],
            width: 3.0,
        }
    };
    // 2.5 px and 0.25° amplitude: at most 1 px and 0.1° per frame
    [
        line(
            -20.0 + 2.5 * s.cos(),
            10.0 + 2.5 * s.sin(),
            20.0 + 0.25 * s.sin(),
        ),
        line(
            25.0 - 2.5 * s.sin(),
            -5.0 + 2.5 * s.cos(),
            80.0 - 0.25 * s.cos(),
        ),
    ]
}

fn settings(noise: f64, f: usize) -> RenderSettings {
    RenderSettings {
        noise_sigma: noise,
        seed: f as u64,
        ..RenderSettings::default()
    }
}

/// The true image lines of frame 0, directed, as the user clicks them at the start.
fn initial_lines(view: &View) -> Vec<DirectedLine> {
    scene(0)
        .iter()
        .map(|p| match p {
            Primitive::Segment { a, b, .. } => {
                DirectedLine::through(view.project(a).unwrap(), view.project(b).unwrap())
            }
            _ => unreachable!("the scene has segments only"),
        })
        .collect()
}

const NOISE: [f64; 2] = [0.0, 10.0];

#[divan::bench(args = NOISE)]
fn full_frame(bencher: Bencher, noise: f64) {
    let (view, params) = (view(), LineParams::default());
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        let img = render(&view, &scene(f), &settings(noise, f));
        let lines = detect_lines(black_box(&img), &params);
        assert_eq!(lines.len(), 2);
        lines
    });
}

#[divan::bench(args = NOISE)]
fn render_full(bencher: Bencher, noise: f64) {
    let view = view();
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        render(&view, black_box(&scene(f)), &settings(noise, f))
    });
}

#[divan::bench(args = NOISE)]
fn detect_full(bencher: Bencher, noise: f64) {
    let (view, params) = (view(), LineParams::default());
    let imgs: Vec<_> = (0..FRAMES)
        .map(|f| render(&view, &scene(f), &settings(noise, f)))
        .collect();
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        detect_lines(black_box(&imgs[f]), &params)
    });
}

/// A tracker that has seen frame 0.
fn tracker(view: &View) -> LineTracker {
    LineTracker::new(&initial_lines(view), [320.0, 240.0], Gates::default())
}

#[divan::bench(args = NOISE)]
fn tracked(bencher: Bencher, noise: f64) {
    tracked_with(bencher, noise, Gates::default());
}

/// Narrower gates (±8 px, ±0.05 rad; the frames move at most 1 px and 0.1° and the
/// tracker predicts the motion): windows of ±11 px instead of ±23 px.
#[divan::bench(args = NOISE)]
fn tracked_gate8(bencher: Bencher, noise: f64) {
    let gates = Gates {
        line_px: 8.0,
        line_angle: 0.05,
        ..Gates::default()
    };
    tracked_with(bencher, noise, gates);
}

fn tracked_with(bencher: Bencher, noise: f64, gates: Gates) {
    let (view, params) = (view(), LineParams::default());
    let mut tr = LineTracker::new(&initial_lines(&view), [320.0, 240.0], gates);
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        let windows = tr.windows(view.width, view.height, &params);
        let img = render_spans(&view, &scene(f), &settings(noise, f), &windows);
        let states = tr.update_image(black_box(&img), &params);
        assert!(states.iter().all(|s| matches!(s, TrackState::Tracked(_))));
        states
    });
}

/// The two-stage tracked frame (`LineTracker::update_lazy`, what the simulator's image
/// pipeline runs): render the fit-only bands (±6 px), fit each line from its prediction;
/// the Hough window only for a line the fit alone does not find.
#[divan::bench(args = NOISE)]
fn tracked_fit_first(bencher: Bencher, noise: f64) {
    let (view, params) = (view(), LineParams::default());
    let mut tr = tracker(&view);
    // the first frame (no detection to compare with yet) takes the Hough window
    let img0 = vs_vision::render::render(&view, &scene(0), &settings(noise, 0));
    tr.update_image(&img0, &params);
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        let (sc, st) = (scene(f), settings(noise, f));
        let img = render_spans(
            &view,
            &sc,
            &st,
            &tr.fit_windows(view.width, view.height, &params),
        );
        let states = tr.update_lazy(black_box(&img), &params, &mut |spans| {
            render_spans(&view, &sc, &st, spans)
        });
        assert!(states.iter().all(|s| matches!(s, TrackState::Tracked(_))));
        states
    });
}

#[divan::bench(args = NOISE)]
fn render_windows(bencher: Bencher, noise: f64) {
    let (view, params) = (view(), LineParams::default());
    let windows = tracker(&view).windows(view.width, view.height, &params);
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        render_spans(&view, black_box(&scene(f)), &settings(noise, f), &windows)
    });
}

#[divan::bench(args = NOISE)]
fn detect_windows(bencher: Bencher, noise: f64) {
    let (view, params) = (view(), LineParams::default());
    let tr0 = tracker(&view);
    let windows = tr0.windows(view.width, view.height, &params);
    let imgs: Vec<_> = (0..FRAMES)
        .map(|f| render_spans(&view, &scene(f), &settings(noise, f), &windows))
        .collect();
    let mut f = 0;
    bencher.bench_local(|| {
        f = (f + 1) % FRAMES;
        // the tracker of frame 0 each time: the same windows as the images were cut to
        let mut tr = tr0.clone();
        tr.update_image(black_box(&imgs[f]), &params)
    });
}
