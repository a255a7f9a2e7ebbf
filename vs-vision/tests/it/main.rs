//! vs-vision's tests in one binary: rendering against the projection it claims, and
//! dot detection against the rendered truth.
mod dots;
