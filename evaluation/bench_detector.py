"""Detector benchmark: accuracy and speed, printed.

Renders frames with :func:`fgloc.vision.render.render_frame` (the renderer's default blur,
noise, brightness changes, vignetting, textured ground — some frames on plain ground) at
random poses: altitude 1-3.5 m, roll and pitch up to 15 deg, any yaw, 3-6 landmark sheets of
distinct random ids at random positions and yaws under the camera.  Then, on the same
frames, in one run:

* **accuracy**: id correct (of detections matching a truth board), recall of the landmarks
  whose whole sheet is in view, corner RMS error against the renderer's truth;
* **speed**: ``fgloc.vision.pipeline.detect_flight`` over the frames as a flight folder
  (PNG decode included, process pool of ``--workers``), frames per second;
* **thesis ratio**: on the first ``--thesis-frames`` frames, the thesis's method
  (:mod:`fgloc.vision.thesis_detector`) and this detector, both in-process on one thread,
  time per frame and recall side by side;
* **field light**: ``--field-frames`` frames of the simulated thesis flight (seed 0) with
  sheets wholly in view, evenly spread over it, each rendered twice: clean, and with a random
  mix of the renderer's bad-day conditions (``RenderConfig.conditions``: each of motion blur,
  shadow edge, glare, vignetting, gamma, JPEG 75 with probability 1/2, at least one; shadow
  edges across a sheet, glare beside its ID row; fixed seeds).  The detector with local
  contrast and with the board-wide black/white rule it replaced (``local_contrast: false``)
  on the same frames: recall of the sheets wholly in view, wrong ids, corner RMS against the
  renderer's truth; and their time per clean frame, in-process on one thread, interleaved.

Usage: ``python evaluation/bench_detector.py [--frames 40] [--thesis-frames 4] [--workers 2]
[--scale 1.0] [--seed 0] [--field-frames 60] [--field-scale 1.0]``.  The machine is shared:
timings are noisy, quote them with the load.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ALT = (1.0, 3.5)   # altitude range of the frames, m


def make_frames(n, scale=1.0, seed=0, plain_every=4, progress=True):
    """Render ``n`` random frames; returns (camera, [(image, layout, truth, in_view ids)])."""
    from dataclasses import replace

    from tqdm import tqdm

    from fgloc.flight import Landmark, LandmarkMap
    from fgloc.frames import R_L_B_from_autopilot
    from fgloc.sim import load_sim_config
    from fgloc.sim.simulate import make_camera
    from fgloc.vision.render import RenderConfig, render_frame, scale_camera, sheet_in_view

    rng = np.random.default_rng(seed)
    cam_cfg = load_sim_config().camera
    camera = scale_camera(make_camera(cam_cfg), scale)
    base = RenderConfig()
    out = []
    for i in tqdm(range(n), desc="render", unit="frame", disable=None if progress else True, file=sys.stderr):
        alt = rng.uniform(*ALT)
        roll, pitch = rng.uniform(-np.radians(15), np.radians(15), 2)
        yaw = rng.uniform(-np.pi, np.pi)
        R_L_B = R_L_B_from_autopilot(roll, pitch, yaw, 0.0)
        p_L = np.array([0.0, 0.0, alt])
        # sheets around the point below the camera's optical axis, inside the footprint
        c_L = p_L + R_L_B @ camera.R_body_camera @ np.array([0.0, 0.0, 1.0]) * alt
        c_L[2] = 0.0
        half = np.array([0.45, 0.33]) * alt
        want = int(rng.integers(3, 7))
        placed = []
        for _ in range(200):
            if len(placed) == want:
                break
            pos = c_L + np.r_[rng.uniform(-half[0], half[0]), rng.uniform(-half[1], half[1]), 0.0]
            if all(np.linalg.norm(pos - q.position) > 0.62 for q in placed):
                placed.append(Landmark(-1, pos, float(rng.uniform(-np.pi, np.pi))))
        ids = rng.choice(16, len(placed), replace=False)
        layout = LandmarkMap(0.07, (4, 5), 4, tuple(Landmark(int(k), q.position, q.yaw) for k, q in zip(ids, placed)))
        cfg = replace(base, ground_contrast=0.0) if plain_every and i % plain_every == plain_every - 1 else base
        image, truth = render_frame(camera, layout, R_L_B, p_L, cfg, rng)
        in_view = {int(k) for k in ids if sheet_in_view(camera, layout, int(k), R_L_B, p_L)}
        out.append((image, layout, truth, in_view))
    return camera, out


def score(found, truth, in_view, tol_px=3.0):
    """(in view, recalled, detections, id correct, corner errors (k,)) for one frame.

    found : {id: (12, 2)} detected; a detection matches the truth board whose corner 0 is
    within ``tol_px`` (whatever id it read); its id is correct when it equals that board's.
    """
    recalled = correct = 0
    errs = []
    matched = set()
    for lid, c in found:
        best = min(truth, key=lambda k: np.linalg.norm(truth[k][0] - c[0]), default=None)
        if best is None or np.linalg.norm(truth[best][0] - c[0]) > tol_px:
            continue
        matched.add(best)
        if best == lid:
            correct += 1
            errs.append(np.sqrt(np.mean(np.sum((c - truth[best]) ** 2, axis=1))))
    recalled = len(matched & in_view)
    return len(in_view), recalled, len(found), correct, np.asarray(errs)


def thesis_flight_frames(n, scale=1.0, seed=0, progress=True):
    """``n`` frames of the simulated thesis flight with sheets wholly in view, each rendered
    clean and under a random mix of the field's bad-day conditions.

    Returns (camera, landmarks (the map), [(clean, field image, conditions, truth, in view ids)]).
    """
    from dataclasses import replace

    from tqdm import tqdm

    from fgloc.sim import load_sim_config
    from fgloc.sim.simulate import simulate
    from fgloc.vision.render import FIELD_CONDITIONS, RenderConfig, render_frame, scale_camera, sheet_in_view

    result = simulate(load_sim_config(), seed=0)
    truth = result.truth
    camera = scale_camera(result.flight.camera, scale)
    landmarks = truth.landmarks
    with_sheets = [k for k in range(len(truth.t)) if len(truth.visible[k])]
    picks = sorted({with_sheets[i] for i in np.linspace(0, len(with_sheets) - 1, n).round().astype(int)})
    base = RenderConfig()
    out = []
    for k in tqdm(picks, desc="render field frames", unit="frame", disable=None if progress else True, file=sys.stderr):
        rng = np.random.default_rng([seed, k])
        names = ()
        while not names:
            names = tuple(c for c in FIELD_CONDITIONS if rng.uniform() < 0.5)
        R_L_B, p_L = truth.R_L_B[k], truth.p_L[k]
        clean, corners = render_frame(camera, landmarks, R_L_B, p_L, base, np.random.default_rng([seed, k, 0]))
        field, _ = render_frame(camera, landmarks, R_L_B, p_L, replace(base, conditions=names),
                                np.random.default_rng([seed, k, 1]))
        in_view = {lid for lid in corners if sheet_in_view(camera, landmarks, lid, R_L_B, p_L)}
        out.append((clean, field, names, corners, in_view))
    return camera, result.flight.landmarks, out


def field_scores(det, images, frames, tol_px=3.0):
    """(in view, recalled with the right id, wrong ids, detections on no board, corner errors,
    missed (frame index, id, conditions) list) of ``det`` over ``images`` (one per frame)."""
    n_view = n_ok = n_wrong = n_phantom = 0
    errs, missed = [], []
    for i, (image, (_clean, _field, names, truth, in_view)) in enumerate(zip(images, frames)):
        res = det.detect(image)
        right = set()
        for b in res.boards + res.unknown:
            best = min(truth, key=lambda k: np.linalg.norm(truth[k][0] - b.corners_px[0]), default=None)
            if best is None or np.linalg.norm(truth[best][0] - b.corners_px[0]) > tol_px:
                n_phantom += 1
            elif b.landmark_id != best:
                n_wrong += 1
            else:
                right.add(best)
                errs.append(np.mean(np.sum((b.corners_px - truth[best]) ** 2, axis=1)))
        n_view += len(in_view)
        n_ok += len(in_view & right)
        missed += [(i, lid, names) for lid in sorted(in_view - right)]
    return n_view, n_ok, n_wrong, n_phantom, np.sqrt(np.asarray(errs)), missed


def field_benchmark(n, scale, seed, det_cfg, progress=True, repeats=3) -> None:
    """Print the field-light section (see the module docstring)."""
    from dataclasses import replace

    import cv2

    from fgloc.vision.detector import Detector

    camera, landmarks, frames = thesis_flight_frames(n, scale, seed, progress)
    w, h = camera.image_size
    local = Detector(camera, landmarks, replace(det_cfg, local_contrast=True))
    board_wide = Detector(camera, landmarks, replace(det_cfg, local_contrast=False))
    print(f"\nfield light: {len(frames)} frames of the simulated thesis flight at {w}x{h}, "
          f"{sum(len(f[4]) for f in frames)} sheets wholly in view; conditions per frame drawn at random")
    counts = {c: sum(c in f[2] for f in frames) for c in sorted({c for f in frames for c in f[2]})}
    print("  frames with each condition: " + ", ".join(f"{c} {k}" for c, k in counts.items()))
    rows = {}
    for name, det in (("board-wide black/white (before)", board_wide), ("local contrast", local)):
        for light, idx in (("clean", 0), ("field", 1)):
            rows[name, light] = field_scores(det, [f[idx] for f in frames], frames)
    print(f"  {'detector':33s} {'frames':6s} {'recall in view':>18s} {'wrong ids':>9s} {'phantoms':>8s} {'corner RMS':>11s}")
    for (name, light), (n_view, n_ok, n_wrong, n_phantom, errs, _m) in rows.items():
        rms = float(np.sqrt(np.mean(errs ** 2))) if len(errs) else float("nan")
        print(f"  {name:33s} {light:6s} {n_ok:4d}/{n_view:<4d} = {100.0 * n_ok / max(n_view, 1):6.2f} % "
              f"{n_wrong:9d} {n_phantom:8d} {rms:8.3f} px")
    print("  targets (local contrast, field): recall >= 98 %, 0 wrong ids, corners <= 0.2 px RMS")
    for i, lid, names in rows["local contrast", "field"][5]:
        print(f"  missed with local contrast: frame {i} landmark {lid} ({', '.join(names)})")
    # speed on the clean frames, one thread, the two detectors interleaved frame by frame
    cv2.setNumThreads(1)
    t = {"before": [], "local": []}
    for clean, *_rest in frames:
        per = {"before": [], "local": []}
        for _ in range(repeats):
            for key, det in (("before", board_wide), ("local", local)):
                t0 = time.perf_counter()
                det.detect(clean)
                per[key].append(time.perf_counter() - t0)
        for key in t:
            t[key].append(min(per[key]))
    before, after = float(np.sum(t["before"])), float(np.sum(t["local"]))
    print(f"  speed on the clean frames (best of {repeats} per frame, 1 thread): before {1000 * before / len(frames):.1f} ms"
          f"/frame, local contrast {1000 * after / len(frames):.1f} ms/frame: ratio {after / before:.3f}   (target <= 1.2)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--thesis-frames", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--field-frames", type=int, default=60, help="thesis-flight frames in the field-light section (0: skip)")
    ap.add_argument("--field-scale", type=float, default=1.0, help="resolution scale of the field-light frames")
    args = ap.parse_args(argv)

    from fgloc.vision.pipeline import load_detector_config

    det_cfg, pipe_cfg = load_detector_config()
    if args.frames:
        random_poses_benchmark(args, det_cfg, pipe_cfg)
    if args.field_frames:
        field_benchmark(args.field_frames, args.field_scale, args.seed, det_cfg)
    return 0


def random_poses_benchmark(args, det_cfg, pipe_cfg) -> None:
    """Print the accuracy, speed and thesis-ratio sections (see the module docstring)."""
    import cv2

    from fgloc.flight import Frames, Landmark, LandmarkMap, read_detections, write_camera, write_frames, write_landmarks
    from fgloc.vision.detector import Detector
    from fgloc.vision.pipeline import detect_flight
    from fgloc.vision.thesis_detector import detect_thesis

    camera, frames = make_frames(args.frames, args.scale, args.seed)
    all_ids = LandmarkMap(0.07, (4, 5), 4, tuple(Landmark(i, np.array([float(i), 0.0, 0.0])) for i in range(16)))
    w, h = camera.image_size
    print(f"frames: {len(frames)} at {w}x{h}, {sum(len(f[1].landmarks) for f in frames)} sheets placed, "
          f"{sum(len(f[3]) for f in frames)} fully in view; load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores (shared machine: timings are noisy)")

    with tempfile.TemporaryDirectory(prefix="fgloc-bench-") as tmp:
        root = Path(tmp)
        write_camera(camera, root / "camera.yaml")
        write_landmarks(all_ids, root / "landmarks.yaml")
        (root / "images").mkdir()
        names = []
        for i, (image, *_rest) in enumerate(frames):
            names.append(f"frame_{i:06d}.png")
            cv2.imwrite(str(root / "images" / names[-1]), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        write_frames(Frames(np.arange(len(frames)), np.arange(len(frames)) * 0.2, tuple(names)), root / "frames.csv")
        report = detect_flight(root, det_cfg, workers=args.workers, progress=True, force=True, pipeline=pipe_cfg)
        dets = read_detections(root / "detections.csv")

    tot = rec = n_det = ok = 0
    errs = []
    for i, (_img, _layout, truth, in_view) in enumerate(frames):
        m = dets.frame == i
        found = list(zip(dets.landmark_id[m].tolist(), dets.corners_px[m]))
        a, b, c, d, e = score(found, truth, in_view)
        tot, rec, n_det, ok = tot + a, rec + b, n_det + c, ok + d
        errs.append(e)
    errs = np.concatenate(errs) if errs else np.zeros(0)
    fps = len(frames) / report.seconds
    print("\naccuracy (pipeline output vs renderer truth)")
    print(f"  recall of landmarks fully in view : {rec}/{tot} = {100.0 * rec / max(tot, 1):.2f} %   (target >= 99 %)")
    print(f"  id correct                        : {ok}/{n_det} = {100.0 * ok / max(n_det, 1):.2f} %   (target >= 99.9 %)")
    print(f"  corner RMS error                  : {np.sqrt(np.mean(errs ** 2)):.4f} px (max per board "
          f"{errs.max():.4f} px, {len(errs)} boards)   (target <= 0.15 px)")
    print(f"  rejected candidates               : {report.rejected}")
    print("\nspeed (detect_flight: PNG decode + detection, process pool)")
    print(f"  {len(frames)} frames in {report.seconds:.2f} s on {report.workers} workers = {fps:.2f} frames/s   (target >= 5)")

    k = min(args.thesis_frames, len(frames))
    if k:
        cv2.setNumThreads(1)
        det = Detector(camera, all_ids, det_cfg)
        t_fast = t_thesis = 0.0
        by_ground: dict[str, list[float]] = {}
        r_fast = r_thesis = n_view = 0
        print(f"\nthesis method vs this detector on the first {k} frames (in-process, 1 thread each)")
        for i in range(k):
            image, _layout, truth, in_view = frames[i]
            t0 = time.perf_counter()
            fast = det.detect(image)
            t1 = time.perf_counter()
            slow = detect_thesis(image, camera, all_ids, det_cfg)
            t2 = time.perf_counter()
            sf = score([(b.landmark_id, b.corners_px) for b in fast.boards], truth, in_view)
            ss = score([(b.landmark_id, b.corners_px) for b in slow.boards], truth, in_view)
            n_view += sf[0]
            r_fast += sf[1]
            r_thesis += ss[1]
            t_fast += t1 - t0
            t_thesis += t2 - t1
            ground = "plain" if i % 4 == 3 else "textured"
            by_ground.setdefault(ground, [0.0, 0.0])
            by_ground[ground][0] += t2 - t1
            by_ground[ground][1] += t1 - t0
            print(f"  frame {i} ({ground:8s}, {sf[0]} in view): thesis {t2 - t1:7.2f} s, recall {ss[1]}/{ss[0]}; "
                  f"fast {1000 * (t1 - t0):6.1f} ms, recall {sf[1]}/{sf[0]}")
        print(f"  total: thesis {t_thesis:.2f} s (recall {r_thesis}/{n_view}), fast {t_fast:.3f} s "
              f"(recall {r_fast}/{n_view}): {t_thesis / max(t_fast, 1e-9):.0f}x faster   (target >= 20x, "
              f"equal or better recall: {'yes' if r_fast >= r_thesis else 'NO'})")
        for ground, (ts, tf) in sorted(by_ground.items()):
            print(f"  {ground} ground only: {ts / max(tf, 1e-9):.0f}x faster")


if __name__ == "__main__":
    sys.exit(main())
