"""Renderer truth check: how far OpenCV's own chessboard finder (the thesis's detector,
findChessboardCorners + cornerSubPix on a crop around each sheet) lands from the renderer's
truth corners, over random poses at 1-3.5 m altitude, roll/pitch up to 15 deg, any yaw, on
full-resolution 2592x1944 frames with the default blur, noise, vignetting and brightness.

    python evaluation/render_corner_accuracy.py [--frames 12] [--scale 1.0] [--seed 0]

Prints the corner error RMS / 95th percentile / max (px), how many sheets were found and the
render time per frame (noisy on a shared machine).
"""
from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from fgloc.flight import Camera, Landmark, LandmarkMap
from fgloc.frames import R_BODY_CAMERA_THESIS, rot_x, rot_y, rot_z
from fgloc.vision.render import load_render_config, ray_map, render_frame, scale_camera


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cam = scale_camera(Camera((2592, 1944), np.array([[2571.4, 0, 1296.0], [0, 2571.4, 972.0], [0, 0, 1]]),
                              np.array([-0.03, 0.02, 0.0, 0.0, 0.0]), R_BODY_CAMERA_THESIS, np.zeros(3)), args.scale)
    lms = LandmarkMap(0.07, (4, 5), 4, tuple(
        Landmark(i, np.array([(i % 2) * 1.0, i // 2 + 0.5 * (i % 2), 0.0]), 0.0) for i in range(15)))
    cfg = load_render_config()
    ray_map(cam)
    errors, found, total, seconds = [], 0, 0, []
    for _ in range(args.frames):
        alt = rng.uniform(1.0, 3.5)
        roll, pitch = np.deg2rad(rng.uniform(-15, 15, 2))
        R = rot_z(rng.uniform(-np.pi, np.pi)) @ rot_y(pitch) @ rot_x(roll)
        p = np.array([rng.uniform(0.0, 1.0), rng.uniform(0.5, 6.5), alt])
        t0 = time.perf_counter()
        image, corners = render_frame(cam, lms, R, p, cfg, rng)
        seconds.append(time.perf_counter() - t0)
        for uv in corners.values():
            total += 1
            sq = np.linalg.norm(uv[1] - uv[0])
            x0, y0 = np.maximum(np.floor(uv.min(0) - 1.7 * sq), 0).astype(int)
            x1, y1 = np.ceil(uv.max(0) + 1.7 * sq).astype(int)
            crop = image[y0:y1, x0:x1]
            ok, c = cv2.findChessboardCorners(crop, (3, 4))
            if not ok:
                continue
            win = int(np.clip(sq / 6, 3, 11))
            c = cv2.cornerSubPix(crop, c, (win, win), (-1, -1),
                                 (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)).reshape(-1, 2) + [x0, y0]
            d = np.linalg.norm(c[:, None] - uv[None], axis=2).min(axis=1)
            found += 1
            errors.extend(d)
    e = np.asarray(errors)
    w, h = cam.image_size
    print(f"{args.frames} frames {w}x{h}, {total} landmarks with all corners in view, {found} found by OpenCV")
    if len(e):
        print(f"corner error vs truth: RMS {np.sqrt(np.mean(e ** 2)):.3f} px, p95 {np.percentile(e, 95):.3f} px, "
              f"max {e.max():.3f} px ({len(e)} corners)")
    print(f"render time: median {np.median(seconds):.2f} s/frame (shared 2-core machine)")


if __name__ == "__main__":
    main()
