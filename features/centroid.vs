/// Centroid (pixels) of the images of three unknown vertices (paper §V.C, eq. 46-47).
feature centroid {
    param x1: point;
    param x2: point;
    param x3: point;
    let c1 = cam(x1);
    let c2 = cam(x2);
    let c3 = cam(x3);
    let p = sum(proj(c1) * c2.z * c3.z, proj(c2) * c1.z * c3.z, proj(c3) * c1.z * c2.z);
    output y = (p / 3) / prod(c1.z, c2.z, c3.z);
}
