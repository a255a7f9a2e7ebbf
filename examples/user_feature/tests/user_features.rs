//! The user's features behave like the built-ins they can be compared with.
use user_feature_example::{horizontal_gap, midpoint};
use vs_generated::point;

const R: [[f64; 3]; 3] = [[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]];
const T: [f64; 3] = [0.1, -0.2, 0.05];
const K: [[f64; 3]; 3] = [[800.0, 0.5, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]];
const A: [f64; 3] = [0.3, 0.2, 2.0];
const B: [f64; 3] = [-0.4, 0.1, 1.5];

#[test]
fn midpoint_is_the_mean_of_the_two_image_points() {
    let lam = [A[0], A[1], A[2], B[0], B[1], B[2]];
    let y = midpoint::observe(&R, &T, &K, &lam).y;
    let (wa, wb) = (
        point::observe(&R, &T, &K, &A).y,
        point::observe(&R, &T, &K, &B).y,
    );
    for i in 0..2 {
        assert!((y[i] - 0.5 * (wa[i] + wb[i])).abs() < 1e-9, "{y:?}");
    }
    // 15 monomials, but the image sees a and b only through a + b and the symmetric
    // products a_i b_j + a_j b_i: the default (reduced) form has 9 parameters
    assert_eq!(midpoint::RAW_THETA_DIM, 15);
    assert_eq!(midpoint::THETA_DIM, 9);
    assert_eq!(midpoint::THETA_NAMES[0], "a.x + b.x");
}

#[test]
fn inline_feature_gap_and_its_interaction_matrix() {
    let lam = [A[0], A[1], A[2], B[0], B[1], B[2]];
    let o = horizontal_gap::observe(&R, &T, &K, &lam);
    let (wa, wb) = (
        point::observe(&R, &T, &K, &A).y,
        point::observe(&R, &T, &K, &B).y,
    );
    assert!((o.y[0] - (wa[0] - wb[0])).abs() < 1e-9);
    // A pure translation along camera x by h moves both points equally: the gap's
    // rate is A_c · (1, 0, 0, 0, 0, 0) / z, which must match a finite difference.
    let c = vs_runtime::feature::c_of(&R, &T);
    let ac = horizontal_gap::a_c(&R, &c, &K, &o.s, &o.y, &horizontal_gap::theta_of(&lam));
    let h = 1e-6;
    let shift = |s: f64| [T[0] + s * R[0][2], T[1] + s * R[1][2], T[2] + s * R[2][2]];
    let y1 = horizontal_gap::observe(&R, &shift(h), &K, &lam).y[0];
    let y0 = horizontal_gap::observe(&R, &shift(-h), &K, &lam).y[0];
    let zdy = o.z[0] * (y1 - y0) / (2.0 * h);
    assert!(
        (zdy - ac[0][2]).abs() < 1e-4 * ac[0][2].abs().max(1.0),
        "{zdy} vs {}",
        ac[0][2]
    );
}
