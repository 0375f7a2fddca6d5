"""Outliers for robustness studies: misread landmark ids.

A misread id circle gives a detection whose geometry is that of the landmark really seen but
whose ``landmark_id`` names another landmark of the map.  Only numpy here.
"""
from __future__ import annotations

import dataclasses

import numpy as np


def reassign_landmark_ids(detections, known_ids, share: float, rng=None):
    """A copy of ``detections`` (:class:`fgloc.flight.Detections`) with about ``share`` of its
    rows given another id drawn uniformly from ``known_ids`` (never the row's own id).

    Parameters
    ----------
    detections : fgloc.flight.Detections (not modified)
    known_ids : iterable of int, the map's ids (at least two)
    share : float in [0, 1], probability that a row's id is replaced
    rng : None, int or numpy Generator (``np.random.default_rng(rng)``)

    Returns
    -------
    (Detections, ndarray of bool (m,)): the corrupted copy and which rows were changed.
    """
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"share: expected a number in [0, 1], got {share!r}")
    known = np.array(sorted({int(i) for i in known_ids}), int)
    if len(known) < 2:
        raise ValueError(f"known_ids: expected at least two ids, got {known.tolist()}")
    rng = np.random.default_rng(rng)
    ids = np.asarray(detections.landmark_id, int).copy()
    changed = rng.random(len(ids)) < share
    for i in np.flatnonzero(changed):
        others = known[known != ids[i]]
        ids[i] = others[rng.integers(len(others))]
    return dataclasses.replace(detections, landmark_id=ids), changed
