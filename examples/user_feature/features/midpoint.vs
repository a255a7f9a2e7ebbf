/// Image midpoint of two unknown 3-D points (pixels): not a built-in.
feature midpoint {
    param a: point;
    param b: point;
    let ca = cam(a);
    let cb = cam(b);
    output y = (proj(ca) * cb.z + proj(cb) * ca.z) / (2 * ca.z * cb.z);
}
