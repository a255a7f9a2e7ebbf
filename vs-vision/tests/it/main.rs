//! vs-vision's tests in one binary: rendering against the projection it claims, and
//! dot detection against the rendered truth.
mod dots;
mod lines;
mod measure;
mod scenes;
mod track;
mod windows;

use vs_vision::render::View;

/// The paper's intrinsics `[fu, fv, u0, v0, s]` (640 × 480).
pub(crate) const K: [f64; 5] = [800.0, 800.0, 320.0, 240.0, 0.0];

/// A camera at the base origin looking along +z (R = I), 640 × 480.
pub(crate) fn identity_view() -> View {
    View::new(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0; 3],
        K,
        640,
        480,
    )
}
