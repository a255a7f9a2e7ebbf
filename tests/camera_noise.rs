//! Pixel noise: for point features every image point moves by `noise_std`
//! pixels (standard deviation per axis), and y and the measured signals come
//! from the displaced points; features without points get noise on y.
use vs_runtime::camera::{Camera, CaptureBuffers, Frame, Intrinsics};

/// One frame of the built-in feature `name` (through its run-time model).
fn capture(cam: &mut Camera, name: &str, t: f64, lam: &[f64]) -> Frame {
    let f = vs_generated::model(name).unwrap();
    let mut buf = CaptureBuffers::new(&*f);
    let mut frame = Frame::new(f.info());
    cam.capture(&*f, t, &R, &T, lam, &mut buf, &mut frame)
        .unwrap();
    frame
}

const R: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]; // looking along base +x
const T: [f64; 3] = [0.0, 0.0, 0.3];

fn camera(noise: f64) -> Camera {
    let k = Intrinsics {
        fu: 800.0,
        fv: 780.0,
        u0: 320.0,
        v0: 240.0,
        skew: 1.5,
    };
    Camera::new(k, 640.0, 480.0, 100.0, 0.05, noise, 42)
}

#[test]
fn point_noise_is_in_pixels() {
    use vs_generated::point as f;
    let lam = [1.5, 0.1, 0.35];
    let mut cam = camera(2.0);
    let truth = f::observe(&R, &T, cam.k(), &lam).y;
    let n = 4000;
    let (mut s1, mut s2) = ([0.0; 2], [0.0; 2]);
    for i in 0..n {
        let fr = capture(&mut cam, f::NAME, i as f64 * 0.01, &lam);
        for k in 0..2 {
            let d = fr.y[k] - truth[k];
            s1[k] += d;
            s2[k] += d * d;
        }
    }
    for k in 0..2 {
        let mean = s1[k] / n as f64;
        let std = (s2[k] / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.15, "axis {k}: mean {mean}");
        assert!((std - 2.0).abs() < 0.1, "axis {k}: std {std} px, want 2");
    }
}

#[test]
fn distance_noise_moves_y_and_the_measured_direction_together() {
    use vs_generated::distance as f;
    let lam = [1.5, 0.1, 0.35, 1.8, -0.2, 0.2];
    let mut cam = camera(1.0);
    let truth = f::observe(&R, &T, cam.k(), &lam);
    let mut changed_s = false;
    for i in 0..50 {
        let fr = capture(&mut cam, f::NAME, i as f64 * 0.01, &lam);
        // the measured direction stays a unit vector and y stays a length
        let norm = (fr.s[0] * fr.s[0] + fr.s[1] * fr.s[1]).sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
        assert!(fr.y[0] > 0.0);
        // two points with 1 px noise each: the distance moves by O(1) px
        assert!((fr.y[0] - truth.y[0]).abs() < 8.0);
        changed_s |= (fr.s[0] - truth.s[0]).abs() > 1e-6;
    }
    assert!(
        changed_s,
        "the measured signal must see the pixel noise too"
    );
}

#[test]
fn no_noise_is_exact() {
    use vs_generated::angle as f;
    let lam = [0.7, 0.7, 0.0, 0.7, 0.0, 0.7];
    let mut cam = camera(0.0);
    let truth = f::observe(&R, &T, cam.k(), &lam);
    let fr = capture(&mut cam, f::NAME, 0.0, &lam);
    assert_eq!(fr.y, truth.y.to_vec());
    assert_eq!(fr.s, truth.s.to_vec());
}
