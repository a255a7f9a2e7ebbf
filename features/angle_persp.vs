/// Cosine of the angle between the images of two unknown 3-D lines, exact
/// perspective model: the normals of the image lines l = K^-T m_c.
feature angle_persp {
    param l1: line;
    param l2: line;
    measured nu1 = normalize(xy(image_line(l1)));
    measured nu2 = normalize(xy(image_line(l2)));
    let a = xy(transpose(Kinv) * moment(cam(l1)));
    let b = xy(transpose(Kinv) * moment(cam(l2)));
    output y = dot(a, b) / (dot(nu1, a) * dot(nu2, b));
}
