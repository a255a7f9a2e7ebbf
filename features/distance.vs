/// Distance in pixels between the images of two unknown points (paper §V.A, eq. 33-35).
feature distance {
    param x1: point;
    param x2: point;
    measured d = normalize(image(x1) - image(x2));
    let c1 = cam(x1);
    let c2 = cam(x2);
    output y = dot(d, proj(c2.z * c1 - c1.z * c2)) / (c1.z * c2.z);
}
