"""Landmark layouts and the printed sheet's outline in L (spec section 3).

Only numpy here.  The landmark's own axes: origin at corner 0, x to the right along the
bottom row of inner corners, y up the sheet (away from the ID row), z out of the printed face.
"""
from __future__ import annotations

import numpy as np

from fgloc.flightdata import Landmark, LandmarkMap
from fgloc.frames import rot_z

def sheet_outline_own(square_size: float = 0.07) -> np.ndarray:
    """The sheet's four corners in the landmark's own axes, shape (4, 3), metres (z = 0).

    The design's geometry lives in one place, :mod:`fgloc.vision.artwork` (spec section 3):
    for 70 mm squares corner 0 sits 78.5 mm right of the sheet's left edge and 290 mm below
    its top edge, so the sheet spans x in [-78.5, 218.5] mm, y in [-130, 290] mm.
    """
    from fgloc.vision.artwork import sheet_outline_own as outline_2d
    xy = outline_2d(square_size)
    return np.column_stack([xy, np.zeros(len(xy))])


def sheet_outline_L(landmarks: LandmarkMap, landmark_id: int) -> np.ndarray:
    """One landmark's sheet corners in L, shape (4, 3), metres."""
    lm = landmarks.by_id()[landmark_id]
    return sheet_outline_own(landmarks.square_size) @ rot_z(lm.yaw).T + lm.position


def sheet_outlines_L(landmarks: LandmarkMap) -> np.ndarray:
    """Every landmark's sheet corners in L, shape (m, 4, 3), in ``landmarks.landmarks`` order."""
    own = sheet_outline_own(landmarks.square_size)
    return np.stack([own @ rot_z(lm.yaw).T + lm.position for lm in landmarks.landmarks]).reshape(-1, 4, 3)


def staggered_positions(n: int, spacing: float = 1.0, lateral_offset: float = 1.0) -> np.ndarray:
    """The thesis pattern (Figure 7.1, spec section 3): id 2k at (0, k*spacing, 0), id 2k+1 at
    (lateral_offset, (k + 0.5)*spacing, 0).  Shape (n, 3), metres."""
    ids = np.arange(n)
    k, odd = np.divmod(ids, 2)
    return np.stack([odd * lateral_offset, (k + 0.5 * odd) * spacing, np.zeros(n)], axis=1)


def grid_positions(n: int, spacing: float = 1.0, columns: int = 3) -> np.ndarray:
    """``columns`` landmarks per row along X_L, rows along Y_L, row-major ids, shape (n, 3)."""
    r, c = np.divmod(np.arange(n), columns)
    return np.stack([c * spacing, r * spacing, np.zeros(n)], axis=1).astype(float)


def make_layout(cfg) -> LandmarkMap:
    """The nominal landmark map for a :class:`fgloc.sim.config.LayoutConfig`.  With a
    placement error (``placement_error_sigma > 0``) the map declares it as its
    ``placement_sigma``, a landmarks.yaml's own value included (the truth is perturbed by it)."""
    sigma = cfg.placement_error_sigma if cfg.placement_error_sigma > 0 else None
    if cfg.kind == "file":
        from dataclasses import replace

        from fgloc.flight import read_landmarks
        lm = read_landmarks(cfg.path)
        return lm if sigma is None else replace(lm, placement_sigma=sigma)
    if cfg.kind == "thesis":
        pos = staggered_positions(cfg.n_landmarks, cfg.spacing, cfg.lateral_offset)
    elif cfg.kind == "sparse":
        pos = staggered_positions(cfg.n_landmarks, 2.0 * cfg.spacing, cfg.lateral_offset)
    elif cfg.kind == "grid":
        pos = grid_positions(cfg.n_landmarks, cfg.spacing, cfg.grid_columns)
    else:  # pragma: no cover - guarded by the config's Literal
        raise ValueError(f"unknown layout kind {cfg.kind!r}")
    lms = tuple(Landmark(id=i, position=p, yaw=0.0) for i, p in enumerate(pos))
    return LandmarkMap(square_size=cfg.square_size, squares=tuple(cfg.squares), id_bits=cfg.id_bits,
                       landmarks=lms, placement_sigma=sigma)


def perturb_layout(nominal: LandmarkMap, xy_sigma: float, yaw_sigma: float, rng=None) -> LandmarkMap:
    """The true map: each landmark moved by N(0, xy_sigma^2) in X_L and Y_L and turned by
    N(0, yaw_sigma^2) about Z_L (landmarks stay flat on the ground plane).  ``nominal`` is
    not modified."""
    rng = np.random.default_rng(rng)
    out = []
    for lm in nominal.landmarks:
        d = rng.normal(0.0, 1.0, 3) * np.array([xy_sigma, xy_sigma, yaw_sigma])
        out.append(Landmark(id=lm.id, position=np.asarray(lm.position, float) + [d[0], d[1], 0.0],
                            yaw=float(lm.yaw + d[2])))
    return LandmarkMap(square_size=nominal.square_size, squares=nominal.squares, id_bits=nominal.id_bits,
                       landmarks=tuple(out), placement_sigma=nominal.placement_sigma)


def layout_extent(landmarks: LandmarkMap) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) over every sheet corner in L, each (3,), metres."""
    pts = sheet_outlines_L(landmarks).reshape(-1, 3)
    return pts.min(axis=0), pts.max(axis=0)
