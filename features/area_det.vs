/// Area (pixels^2) of the image of a triangle, determinant form:
/// 2 area = det(K) det[x_c1 x_c2 x_c3] / (cz1 cz2 cz3) (DESIGN §4).
feature area_det {
    param x1: point;
    param x2: point;
    param x3: point;
    let c1 = cam(x1);
    let c2 = cam(x2);
    let c3 = cam(x3);
    output y = (det(K) * det3(c1, c2, c3)) / (2 * c1.z * c2.z * c3.z);
}
