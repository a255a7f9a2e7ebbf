/// Image points of three unknown 3-D points (pixels), m = 6: the classic
/// point-based IBVS task for a 6-DOF arm.
feature points3 {
    param x1: point;
    param x2: point;
    param x3: point;
    let c1 = cam(x1);
    let c2 = cam(x2);
    let c3 = cam(x3);
    output y1 = proj(c1) / c1.z;
    output y2 = proj(c2) / c2.z;
    output y3 = proj(c3) / c3.z;
}
