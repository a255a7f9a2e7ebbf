#!/usr/bin/env python3
"""OpenCV peer of vs-vision's accuracy benchmark (issue 12): the same frames, the same
truth, the same error measures, OpenCV's usual pipelines.

Reads DIR/truth.json and the PGM frames written by
`cargo run --release -p vs-vision --example vision_accuracy -- --out DIR`, and prints a
JSON of results (RMS errors and mean time per frame, from Python, file reading excluded).

- Lines: cv2.Canny(img, 50, 150) -> cv2.HoughLines(edges, rho=1 px, theta=1 deg,
  threshold=80), the strongest line -> cv2.fitLine(DIST_L2) on the edge pixels within
  BAND px of that Hough line ("fitLine" below). The Hough line alone is reported too, and
  a variant whose band (4 px) takes in both edges of the 3 px stripe ("fitLine, both
  edges"), which is fairer to OpenCV than the usual one-edge band.
- Dots: Otsu's threshold (cv2.threshold with THRESH_OTSU; also a fixed threshold at the
  mid-level between background and foreground), cv2.moments of the binary
  image (the centroid m10/m00, m01/m00); also the grey-weighted moments of the pixels
  above the threshold (cv2.moments of the grey image masked by the threshold).

Errors as in the Rust example: RMS Euclidean centroid error (px); for the strongest line,
the undirected angle to the true segment (deg) and the distance of the true segment
midpoint from it (px).

Usage: bench/peers/.venv-cv/bin/python bench/peers/opencv_vision.py DIR
(venv: python3 -m venv bench/peers/.venv-cv &&
 bench/peers/.venv-cv/bin/pip install opencv-python-headless numpy)
"""

import json
import math
import sys
import time

import cv2
import numpy as np

BAND = 2.0
BAND_BOTH = 4.0


def rms(x):
    return math.sqrt(sum(e * e for e in x) / len(x)) if x else float("nan")


def line_errors(a, b, normal, rho):
    """Angle (deg) between segment a-b and the line normal . p = rho, and the distance of
    the segment's midpoint from that line (px)."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    ln = math.hypot(ex, ey)
    n = (-ey / ln, ex / ln)
    cos = min(1.0, abs(n[0] * normal[0] + n[1] * normal[1]))
    mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
    return math.degrees(math.acos(cos)), abs(normal[0] * mid[0] + normal[1] * mid[1] - rho)


def detect_line(img, blur=False):
    """(Hough line, fitLine one edge, fitLine both edges), each (normal, rho) or None;
    with blur, Canny runs on the image smoothed by cv2.GaussianBlur 5 x 5, sigma 1 px."""
    if blur:
        img = cv2.GaussianBlur(img, (5, 5), 1.0)
    edges = cv2.Canny(img, 50, 150)
    lines = cv2.HoughLines(edges, 1, np.pi / 180, 80)
    if lines is None or len(lines) == 0:
        return None, None, None
    rho, theta = (float(v) for v in lines[0][0][:2])
    normal = (math.cos(theta), math.sin(theta))
    vs, us = np.nonzero(edges)
    dist = np.abs(normal[0] * us + normal[1] * vs - rho)
    fits = []
    for band in (BAND, BAND_BOTH):
        near = dist <= band
        if near.sum() < 2:
            fits.append(None)
            continue
        pts = np.stack([us[near], vs[near]], axis=1).astype(np.float32)
        vx, vy, x0, y0 = (float(v) for v in cv2.fitLine(pts, cv2.DIST_L2, 0, 0.01, 0.01).ravel())
        n = (-vy, vx)
        fits.append((n, n[0] * x0 + n[1] * y0))
    return (normal, rho), fits[0], fits[1]


def detect_dot(img, level=None):
    """(binary centroid, grey-weighted centroid above the threshold), each (u, v) or None;
    the threshold is Otsu's, or level when given."""
    if level is None:
        t, binary = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    else:
        t, binary = cv2.threshold(img, level, 255, cv2.THRESH_BINARY)
    m = cv2.moments(binary, True)
    masked = cv2.bitwise_and(img, binary)
    g = cv2.moments(masked, False)
    out = []
    for mm in (m, g):
        out.append((mm["m10"] / mm["m00"], mm["m01"] / mm["m00"]) if mm["m00"] > 0 else None)
    return out


def timed(root, frames, detect):
    """detect() of each frame's image (read from root), and the seconds it took in all."""
    found, secs = [], 0.0
    for f in frames:
        img = cv2.imread(f"{root}/{f['file']}", cv2.IMREAD_UNCHANGED)
        t0 = time.perf_counter()
        found.append(detect(img))
        secs += time.perf_counter() - t0
    return found, secs


def dots(root, frames, detect):
    """Errors and time of a dot pipeline."""
    errs = {"binary": [], "grey": []}
    misses = {"binary": 0, "grey": 0}
    all_found, secs = timed(root, frames, detect)
    for d, found in zip(frames, all_found):
        for key, c in zip(("binary", "grey"), found):
            e = math.hypot(c[0] - d["u"], c[1] - d["v"]) if c else float("inf")
            if e < 3.0:
                errs[key].append(e)
            else:
                misses[key] += 1
    return {
        "rms_px": rms(errs["binary"]),
        "max_px": max(errs["binary"], default=float("nan")),
        "misses": misses["binary"],
        "grey_rms_px": rms(errs["grey"]),
        "grey_misses": misses["grey"],
        "ms_per_frame": 1e3 * secs / max(len(frames), 1),
    }


def lines(root, frames, detect):
    """Errors and time of a line pipeline."""
    keys = ("hough", "fitline", "fitline_both")
    ang = {k: [] for k in keys}
    off = {k: [] for k in keys}
    misses = 0
    all_found, secs = timed(root, frames, detect)
    for s, found in zip(frames, all_found):
        if found[0] is None:
            misses += 1
            continue
        for k, l in zip(keys, found):
            if l is None:
                continue
            a, o = line_errors(s["a"], s["b"], l[0], l[1])
            ang[k].append(a)
            off[k].append(o)
    out = {"misses": misses, "ms_per_frame": 1e3 * secs / max(len(frames), 1)}
    for k in keys:
        out[k] = {
            "rms_angle_deg": rms(ang[k]),
            "rms_mid_offset_px": rms(off[k]),
            "max_angle_deg": max(ang[k], default=float("nan")),
            "max_mid_offset_px": max(off[k], default=float("nan")),
        }
    return out


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    root = sys.argv[1]
    with open(f"{root}/truth.json") as f:
        truth = json.load(f)
    results = []
    mid = 0.5 * (truth["settings"]["background"] + truth["settings"]["foreground"])
    for cfg in truth["configs"]:
        dot = {
            "otsu": dots(root, cfg["dots"], detect_dot),
            "fixed_mid_level": dots(root, cfg["dots"], lambda img: detect_dot(img, mid)),
        }
        line = {
            "canny": lines(root, cfg["segments"], detect_line),
            "blur5_canny": lines(root, cfg["segments"], lambda img: detect_line(img, True)),
        }
        results.append({"noise_sigma": cfg["noise_sigma"], "dot": dot, "line": line})
    print(json.dumps({
        "tool": f"OpenCV {cv2.__version__} (Python {sys.version.split()[0]})",
        "settings": truth["settings"],
        "band_px": [BAND, BAND_BOTH],
        "results": results,
    }, indent=2))


if __name__ == "__main__":
    main()
