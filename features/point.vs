/// Image point of an unknown 3-D point (pixels). Paper §V, ref. [8].
feature point {
    param x: point;
    let c = cam(x);
    output y = proj(c) / c.z;
}
