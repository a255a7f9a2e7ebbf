/// Image line of an unknown 3-D line, normalized so that l = (y0, y1, 1).
/// The image line is l = K^-T m_c for the Plücker line [u; m] (DESIGN §1).
feature line {
    param l: line;
    let h = transpose(Kinv) * moment(cam(l));
    output y = h[0..2] / h.z;
}
