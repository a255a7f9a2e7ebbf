/// Cosine of the angle between the images of two unknown 3-D directions,
/// the paper's orthographic model Omega (§V.B, eq. 40-45).
feature angle {
    param u1: direction;
    param u2: direction;
    measured nu1 = normalize(image_dir(u1));
    measured nu2 = normalize(image_dir(u2));
    let a = xy(cam(u1));
    let b = xy(cam(u2));
    output y = dot(a, b) / (dot(nu1, a) * dot(nu2, b));
}
