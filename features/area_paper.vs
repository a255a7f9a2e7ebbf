/// Area (pixels^2) of the image of a triangle, the paper's factorization
/// (eq. 49-51) with its typo corrected (the second factor uses cz2, not cz3).
feature area_paper {
    param x1: point;
    param x2: point;
    param x3: point;
    let c1 = cam(x1);
    let c2 = cam(x2);
    let c3 = cam(x3);
    let beta = c1.z * proj(c2) - c2.z * proj(c1);
    let alpha = c1.z * proj(c3) - c3.z * proj(c1);
    output y = cross2(beta, alpha) / (2 * c1.z * c1.z * c2.z * c3.z);
}
