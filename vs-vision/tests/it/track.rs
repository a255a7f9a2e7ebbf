use crate::{identity_view, K};
use vs_vision::detect::{detect_dots, DotParams};
use vs_vision::lines::{detect_lines, LineParams};
use vs_vision::render::{render, Primitive, RenderSettings, View};
use vs_vision::track::{DirectedLine, DotTracker, Gates, LineTracker, Lost, TrackState};

fn dot(x: f64, y: f64) -> Primitive {
    Primitive::Dot {
        center: [x, y, 1.0],
        radius: 0.005,
    }
}

fn frame(view: &View, scene: &[Primitive]) -> Vec<vs_vision::detect::Dot> {
    detect_dots(
        &render(view, scene, &RenderSettings::default()),
        &DotParams::default(),
    )
}

/// Three dots drift across the image; a fourth dot (a distractor) appears; one dot is
/// occluded for a while, then two dots merge: every frame, each track is measured
/// exactly when its own dot is visible and separate, and never takes another's.
#[test]
fn dot_tracks_keep_their_identity_and_report_loss() {
    let view = identity_view();
    let start = [[-0.1, -0.05], [0.05, 0.0], [0.1, 0.1]];
    let px = |p: [f64; 2]| [K[0] * p[0] + K[2], K[1] * p[1] + K[3]];
    let mut tracker = DotTracker::new(&start.map(px), Gates::default());
    for f in 0..40 {
        let s = f as f64 * 0.002; // 1.6 px per frame
        let mut pos = start.map(|[x, y]| [x + s, y - 0.5 * s]);
        let occluded = (10..15).contains(&f); // dot 1 hidden
        if f >= 20 {
            // dot 2 walks onto dot 1 (≤ 9 px per frame) and stays on it from frame 30
            let a = ((f - 20) as f64 / 10.0).min(1.0);
            let onto = [pos[1][0] + 0.0005, pos[1][1]];
            pos[2] = [0, 1].map(|i| pos[2][i] + a * (onto[i] - pos[2][i]));
        }
        let gap = ((pos[2][0] - pos[1][0]).powi(2) + (pos[2][1] - pos[1][1]).powi(2)).sqrt();
        if (0.009..0.012).contains(&gap) {
            // the two discs (radius 5 mm = 4 px) and their anti-aliased rims just touch:
            // one blob or two, both are right
            tracker.update(&frame(&view, &pos.map(|p| dot(p[0], p[1]))));
            continue;
        }
        let merged_now = gap < 0.009;
        let mut scene: Vec<Primitive> = pos
            .iter()
            .enumerate()
            .filter(|&(k, _)| !(occluded && k == 1))
            .map(|(_, p)| dot(p[0], p[1]))
            .collect();
        if f >= 20 {
            scene.push(dot(-0.3, 0.2)); // a distractor far from every track
        }
        let states = tracker.update(&frame(&view, &scene));
        for (k, st) in states.iter().enumerate() {
            let merged = merged_now && k >= 1;
            match st {
                TrackState::Tracked(p) => {
                    assert!(
                        !(merged || occluded && k == 1),
                        "frame {f} track {k}: {st:?}"
                    );
                    let t = px(pos[k]);
                    assert!((p[0] - t[0]).abs() < 0.05 && (p[1] - t[1]).abs() < 0.05);
                }
                TrackState::Lost(why) => {
                    let want = if merged { Lost::Merged } else { Lost::NotFound };
                    assert!(
                        (occluded && k == 1 && *why == Lost::NotFound) || (merged && *why == want),
                        "frame {f} track {k}: {st:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_dot_at_the_border_is_not_trusted() {
    let view = identity_view();
    let edge = [-320.0 / 800.0, 0.0];
    let mut tracker = DotTracker::new(&[[0.0, 240.0]], Gates::default());
    let states = tracker.update(&frame(&view, &[dot(edge[0], edge[1])]));
    assert_eq!(states, [TrackState::Lost(Lost::AtBorder)]);
}

/// A line turning through the vertical, where the Hough normal flips sign: the tracked
/// direction turns smoothly, with no jump.
#[test]
fn line_orientation_is_continuous_through_the_hough_wrap() {
    let view = identity_view();
    let seg = |ang: f64| {
        let (c, s) = (ang.cos(), ang.sin());
        ([-0.15 * c, -0.15 * s, 1.0], [0.15 * c, 0.15 * s, 1.0])
    };
    let project =
        |(a, b): ([f64; 3], [f64; 3])| (view.project(&a).unwrap(), view.project(&b).unwrap());
    // the segment's direction angle goes from 80° to 100° (the normal through 180°)
    let a0 = 80f64.to_radians();
    let (pa, pb) = project(seg(a0));
    let mut tracker = LineTracker::new(
        &[DirectedLine::through(pa, pb)],
        [320.0, 240.0],
        Gates::default(),
    );
    let mut flips_seen = 0;
    let mut prev_dir = tracker.lines()[0].direction();
    for f in 1..=20 {
        let ang = a0 + (f as f64).to_radians();
        let (a, b) = seg(ang);
        let img = render(
            &view,
            &[Primitive::Segment { a, b, width: 3.0 }],
            &RenderSettings::default(),
        );
        let lines = detect_lines(&img, &LineParams::default());
        flips_seen += usize::from(lines[0].normal[0] > 0.0) ^ usize::from(ang < 90f64.to_radians());
        let states = tracker.update(&lines);
        let TrackState::Tracked(l) = states[0] else {
            panic!("frame {f}: {states:?}")
        };
        let d = l.direction();
        // the true direction from a to b, and continuity with the previous frame
        let (pa, pb) = project((a, b));
        let len = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt();
        let truth = [(pb[0] - pa[0]) / len, (pb[1] - pa[1]) / len];
        assert!(
            d[0] * truth[0] + d[1] * truth[1] > 0.9999,
            "frame {f}: {d:?} vs {truth:?}"
        );
        assert!(
            d[0] * prev_dir[0] + d[1] * prev_dir[1] > 0.99,
            "frame {f}: jump"
        );
        prev_dir = d;
    }
    // the detector's undirected normal did wrap in this run (the test covers the case)
    assert!(flips_seen > 0);
}

/// Two lines crossing: each track keeps its own line; a line that disappears is lost.
#[test]
fn line_tracks_are_matched_and_lost_lines_reported() {
    let view = identity_view();
    let l1 = ([-0.15, -0.05, 1.0], [0.15, 0.05, 1.0]);
    let l2 = ([-0.05, -0.12, 1.0], [0.06, 0.12, 1.0]);
    let dl = |(a, b): ([f64; 3], [f64; 3])| {
        DirectedLine::through(view.project(&a).unwrap(), view.project(&b).unwrap())
    };
    let mut tracker = LineTracker::new(&[dl(l1), dl(l2)], [320.0, 240.0], Gates::default());
    let bar = |(a, b): ([f64; 3], [f64; 3])| Primitive::Segment { a, b, width: 3.0 };
    let both = render(&view, &[bar(l1), bar(l2)], &RenderSettings::default());
    let states = tracker.update(&detect_lines(&both, &LineParams::default()));
    for (k, want) in [dl(l1), dl(l2)].iter().enumerate() {
        let TrackState::Tracked(l) = states[k] else {
            panic!("{states:?}")
        };
        assert!(l.normal[0] * want.normal[0] + l.normal[1] * want.normal[1] > 0.9999);
        assert!((l.rho - want.rho).abs() < 0.1, "{l:?} vs {want:?}");
    }
    let one = render(&view, &[bar(l2)], &RenderSettings::default());
    let states = tracker.update(&detect_lines(&one, &LineParams::default()));
    assert_eq!(states[0], TrackState::Lost(Lost::NotFound));
    assert!(matches!(states[1], TrackState::Tracked(_)));
}

/// A dot that speeds up to 30 px per frame, beyond the 20 px gate: the constant-velocity
/// prediction keeps it; after a loss the search restarts at the last position.
#[test]
fn a_fast_dot_is_followed_by_prediction() {
    let view = identity_view();
    let px = |x: f64| [K[0] * x + K[2], K[3]];
    let mut x = -0.25;
    let mut tracker = DotTracker::new(&[px(x)], Gates::default());
    for f in 1..=15 {
        let step = if f == 1 { 15.0 } else { 30.0 } / K[0];
        x += step;
        let states = tracker.update(&frame(&view, &[dot(x, 0.0)]));
        let TrackState::Tracked(p) = states[0] else {
            panic!("frame {f}: {states:?}")
        };
        assert!((p[0] - px(x)[0]).abs() < 0.05, "frame {f}: {p:?}");
    }
    // hidden for a frame, then back 10 px from where it was last seen: found, and the
    // stale motion is not used (the next frame's 5 px step is found from there)
    assert_eq!(tracker.update(&[]), [TrackState::Lost(Lost::NotFound)]);
    x += 10.0 / K[0];
    assert!(matches!(
        tracker.update(&frame(&view, &[dot(x, 0.0)]))[0],
        TrackState::Tracked(_)
    ));
    x += 5.0 / K[0];
    assert!(matches!(
        tracker.update(&frame(&view, &[dot(x, 0.0)]))[0],
        TrackState::Tracked(_)
    ));
}

/// A line that moves 30 px per frame across the image (beyond the 20 px gate) and turns
/// 2° per frame: followed by prediction, oriented as it started.
#[test]
fn a_fast_line_is_followed_by_prediction() {
    let view = identity_view();
    let seg = |f: usize| {
        let shift = if f == 0 {
            0.0
        } else {
            (15.0 + 30.0 * (f - 1) as f64) / K[0]
        };
        let ang = (30.0 + 2.0 * f as f64).to_radians();
        let (c, s) = (ang.cos(), ang.sin());
        // the line's normal in the image is (−s, c): move along it
        let (x0, y0) = (-0.05 - shift * s, -0.1 + shift * c);
        (
            [x0 - 0.3 * c, y0 - 0.3 * s, 1.0],
            [x0 + 0.3 * c, y0 + 0.3 * s, 1.0],
        )
    };
    let ends =
        |(a, b): ([f64; 3], [f64; 3])| (view.project(&a).unwrap(), view.project(&b).unwrap());
    let (pa, pb) = ends(seg(0));
    let mut tracker = LineTracker::new(
        &[DirectedLine::through(pa, pb)],
        [320.0, 240.0],
        Gates::default(),
    );
    for f in 1..=8 {
        let (a, b) = seg(f);
        let img = render(
            &view,
            &[Primitive::Segment { a, b, width: 3.0 }],
            &RenderSettings::default(),
        );
        let states = tracker.update(&detect_lines(&img, &LineParams::default()));
        let TrackState::Tracked(l) = states[0] else {
            panic!("frame {f}: {states:?}")
        };
        let want = {
            let (pa, pb) = ends((a, b));
            DirectedLine::through(pa, pb)
        };
        assert!(
            l.normal[0] * want.normal[0] + l.normal[1] * want.normal[1] > 0.9999,
            "frame {f}"
        );
        assert!(
            (l.rho - want.rho).abs() < 0.2,
            "frame {f}: {l:?} vs {want:?}"
        );
    }
}
