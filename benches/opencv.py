#!/usr/bin/env python3
"""OpenCV's registration on the sweep's data sets, for `aperture bench` to score.

Usage: opencv.py JOB OUT. JOB (written by the bench) lists per data set the detail and frame
files, the frame size, the focus region (detail pixels), the gate and the repeats. For each
method and frame this writes the map from frame pixels to detail pixels (row-major, or null
when the method found none) and the median over the repeats of the time per frame; the bench
scores the maps with its own registration error, so both sides are measured alike.

As in the bench: the detail is scaled to the frame size (area filter) and its features in the
focus region are found once, outside the timing; each frame is cropped to the region plus the
gate, and the time is detect + describe + match + fit. One thread (cv2.setNumThreads(1)).
"""

import json
import sys
import time

import cv2
import numpy as np

THRESHOLD = 2.0  # inlier threshold, pixels: the bench's RANSAC threshold


def orb():
    return cv2.ORB_create(nfeatures=1000)


def sift():
    return cv2.SIFT_create()


def cross_checked(norm):
    matcher = cv2.BFMatcher(norm, crossCheck=True)
    return lambda a, b: matcher.match(a, b)


def ratio_tested(norm, ratio=0.75):
    matcher = cv2.BFMatcher(norm)

    def match(a, b):
        pairs = matcher.knnMatch(a, b, k=2)
        return [p[0] for p in pairs if len(p) == 2 and p[0].distance < ratio * p[1].distance]

    return match


def homography(method):
    def fit(src, dst):
        if len(src) < 4:
            return None
        h, _ = cv2.findHomography(src, dst, method, THRESHOLD)
        return h

    return fit


def translation(src, dst):
    """One-point RANSAC over every match (the minimal sample of a shift), then the mean shift
    of the best hypothesis's inliers."""
    if len(src) < 1:
        return None
    d = dst - src
    inliers = (np.linalg.norm(d[:, None, :] - d[None, :, :], axis=2) <= THRESHOLD).sum(axis=1)
    best = d[np.linalg.norm(d - d[np.argmax(inliers)], axis=1) <= THRESHOLD].mean(axis=0)
    return np.array([[1.0, 0.0, best[0]], [0.0, 1.0, best[1]], [0.0, 0.0, 1.0]])


METHODS = {
    "opencv/orb1000+translation": (orb, cv2.NORM_HAMMING, cross_checked, translation),
    "opencv/orb1000+homography-ransac": (orb, cv2.NORM_HAMMING, cross_checked, homography(cv2.RANSAC)),
    "opencv/orb1000+homography-magsac": (orb, cv2.NORM_HAMMING, cross_checked, homography(cv2.USAC_MAGSAC)),
    "opencv/sift+ratio+homography": (sift, cv2.NORM_L2, ratio_tested, homography(cv2.RANSAC)),
}


def scaling(frm, to):
    """Pixel-centre scaling from `frm` pixels to `to` pixels: x' = (x + 0.5) s - 0.5."""
    sx, sy = to[0] / frm[0], to[1] / frm[1]
    return np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])


def run_set(s, name, method):
    make, norm, matcher_of, fit = METHODS[method]
    detector, match = make(), matcher_of(norm)
    fw, fh = s["frame_size"]
    detail = cv2.imread(s["detail"], cv2.IMREAD_GRAYSCALE)
    reference = cv2.resize(detail, (fw, fh), interpolation=cv2.INTER_AREA)
    to_detail = scaling((fw, fh), (detail.shape[1], detail.shape[0]))
    to_ref = np.linalg.inv(to_detail)
    x, y, w, h = s["focus"]
    (x0, y0), (x1, y1) = [(to_ref @ np.array([u, v, 1.0]))[:2] for u, v in ((x, y), (x + w, y + h))]
    x0, y0, x1, y1 = max(int(x0), 0), max(int(y0), 0), min(int(np.ceil(x1)) + 1, fw), min(int(np.ceil(y1)) + 1, fh)
    mask = np.zeros_like(reference)
    mask[y0:y1, x0:x1] = 255
    ref_kp, ref_desc = detector.detectAndCompute(reference, mask)
    ref_pts = np.float32([k.pt for k in ref_kp])
    gate = int(np.ceil(s["gate"] * fw)) + 16
    cx0, cy0, cx1, cy1 = max(x0 - gate, 0), max(y0 - gate, 0), min(x1 + gate, fw), min(y1 + gate, fh)
    frames = [cv2.imread(f, cv2.IMREAD_GRAYSCALE) for f in s["frames"]]

    def one(frame):
        crop = frame[cy0:cy1, cx0:cx1]
        kp, desc = detector.detectAndCompute(crop, None)
        if desc is None or ref_desc is None or len(kp) == 0:
            return None
        m = match(desc, ref_desc)
        if len(m) == 0:
            return None
        src = np.float32([kp[a.queryIdx].pt for a in m]) + np.float32([cx0, cy0])
        dst = ref_pts[[a.trainIdx for a in m]]
        to_ref_map = fit(src.reshape(-1, 2), dst.reshape(-1, 2))
        if to_ref_map is None or not np.all(np.isfinite(to_ref_map)):
            return None
        return to_detail @ to_ref_map

    times, maps = [], []
    for _ in range(max(s["repeat"], 1)):
        t0 = time.perf_counter()
        maps = [one(f) for f in frames]
        times.append((time.perf_counter() - t0) * 1e3 / max(len(frames), 1))
    return {
        "set": name,
        "config": method,
        "ms_per_frame": float(np.median(times)),
        "maps": [None if m is None else [float(v) for v in m.reshape(-1)] for m in maps],
    }


def main():
    job_path, out_path = sys.argv[1], sys.argv[2]
    cv2.setNumThreads(1)
    with open(job_path) as f:
        job = json.load(f)
    out = {"opencv": cv2.__version__, "results": []}
    for s in job["sets"]:
        for method in METHODS:
            out["results"].append(run_set(s, s["name"], method))
    with open(out_path, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
