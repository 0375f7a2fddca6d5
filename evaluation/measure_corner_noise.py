"""Corner noise as the fgloc detector achieves it on rendered frames of a real-world flight.

Simulates a flight in a world (default ``real``: rolling shutter, exposure blur, the true lens
and mounting), renders a subset of its frames with :func:`fgloc.vision.render.render_flight`
at full resolution (rolling shutter row by row, motion blur over the exposure, optical blur,
sensor noise, vignetting, brightness as configs/render.yaml), detects them with
:class:`fgloc.vision.detector.Detector` and compares each corner with the renderer's
``truth_corners.csv``.  The figure it prints (per-coordinate RMS, rounded up) is what
configs/world_real.yaml ``pixel_sigma`` states.

    python evaluation/measure_corner_noise.py [--world real] [--frames 16] [--seed 0]
        [--scale 1.0] [--plot corner_noise.png]

Prints: boards detected / in the truth, per-coordinate RMS (u, v, both), radial error
percentiles (50, 90, 95, 99 %) and maximum, in pixels.
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import cv2
import numpy as np

from fgloc.sim import load_sim_config, load_world, simulate
from fgloc.vision.detector import Detector
from fgloc.vision.render import load_render_config, read_truth_corners, render_flight


def subset(result, frames: np.ndarray):
    """The simulation restricted to ``frames`` (indices): the frames the renderer draws."""
    fl, tr = result.flight, result.truth
    fr = fl.frames
    sub_frames = dataclasses.replace(fr, frame=fr.frame[frames], t=fr.t[frames],
                                     file=tuple(fr.file[i] for i in frames))
    truth = dataclasses.replace(tr, t=tr.t[frames], t_capture=tr.t_capture[frames], p_L=tr.p_L[frames],
                                R_L_B=tr.R_L_B[frames], v_L=tr.v_L[frames])
    return dataclasses.replace(result, flight=dataclasses.replace(fl, frames=sub_frames), truth=truth)


def measure(world_name: str = "real", n_frames: int = 16, seed: int = 0, scale: float = 1.0,
            config: str = "thesis_sim.yaml", progress: bool = True):
    """Render ``n_frames`` frames with landmarks in view and detect them.  Returns
    (errors (k, 2) detected minus true corner, px; boards detected; boards in the truth)."""
    sim = load_sim_config(config)
    if scale != 1.0:
        sim = sim.replace(camera__resolution_scale=sim.camera.resolution_scale * scale)
    world = load_world(world_name)
    result = simulate(sim, seed=seed, world=world)
    seen = np.flatnonzero([len(v) > 0 for v in result.truth.visible])
    pick = seen[np.linspace(0, len(seen) - 1, min(n_frames, len(seen))).round().astype(int)]
    sub = subset(result, np.unique(pick))
    detector = Detector(result.flight.camera, result.flight.landmarks)
    errors, found, total = [], 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        report = render_flight(sub, Path(tmp), load_render_config(), rng=seed, progress=progress)
        truth = read_truth_corners(report.truth_corners_csv)
        images = {int(k): p for k, p in zip(sub.flight.frames.frame, report.images)}
        by_frame: dict[int, dict[int, np.ndarray]] = {}
        for (k, lid), uv in truth.items():
            by_frame.setdefault(k, {})[lid] = uv
        for k, corners in sorted(by_frame.items()):
            image = cv2.imread(str(images[k]), cv2.IMREAD_GRAYSCALE)
            boards = {b.landmark_id: b for b in detector.detect(image).boards}
            total += len(corners)
            for lid, uv in corners.items():
                if lid in boards:
                    found += 1
                    errors.append(boards[lid].corners_px - uv)
    return (np.concatenate(errors) if errors else np.zeros((0, 2))), found, total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="real", help="ideal | real | a world FILE (default real)")
    ap.add_argument("--frames", type=int, default=16, help="frames to render (default 16)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scale", type=float, default=1.0, help="resolution scale of the camera (default 1)")
    ap.add_argument("--config", default="thesis_sim.yaml", help="simulation config (default thesis_sim.yaml)")
    ap.add_argument("--plot", type=Path, default=None, help="write a histogram of the corner errors here")
    args = ap.parse_args()
    err, found, total = measure(args.world, args.frames, args.seed, args.scale, args.config)
    print(f"world {args.world}, seed {args.seed}, scale {args.scale:g}: {found} of {total} boards detected, "
          f"{len(err)} corners")
    if not len(err):
        print("no corners detected")
        return
    radial = np.linalg.norm(err, axis=1)
    rms_u, rms_v = np.sqrt(np.mean(err**2, axis=0))
    print(f"per-coordinate RMS: u {rms_u:.4f} px, v {rms_v:.4f} px, both {np.sqrt(np.mean(err**2)):.4f} px")
    print(f"mean (bias): u {err[:, 0].mean():+.4f} px, v {err[:, 1].mean():+.4f} px")
    pct = np.percentile(radial, [50, 90, 95, 99])
    print("radial error: " + ", ".join(f"p{q} {v:.4f}" for q, v in zip((50, 90, 95, 99), pct))
          + f", max {radial.max():.4f} px")
    if args.plot is not None:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
        ax[0].hist(err[:, 0], bins=60, alpha=0.6, label="u")
        ax[0].hist(err[:, 1], bins=60, alpha=0.6, label="v")
        ax[0].set_xlabel("detected - true corner (px)")
        ax[0].legend()
        ax[1].hist(radial, bins=60)
        ax[1].set_xlabel("radial corner error (px)")
        fig.suptitle(f"fgloc detector on rendered frames, world {args.world}")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"plot -> {args.plot}")


if __name__ == "__main__":
    main()
