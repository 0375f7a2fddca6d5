"""Autopilot-clock bookkeeping: boots, late packets, one time base.  Only numpy (and
:mod:`fgloc.align`, itself numpy only).

Samples arrive in log order with times on the autopilot clock.  Time can step back for two
reasons, told apart by what follows the step (:func:`split_boots`):

* late packets (a telemetry radio or a GCS buffer delivering old messages): the stream
  catches up with its previous clock almost at once - the late samples are dropped;
* a reboot of the autopilot: the clock restarts and runs on from the lower value - a new
  boot segment starts.

The import keeps the boot segment with the most attitude samples, reports the others,
and merges attitude and velocity on the attitude time base (:func:`resample_linear`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.align import bracket_gap  # noqa: F401  (used as tl.bracket_gap)

#: ``split_boots`` label of a late (out-of-order) sample.
LATE = -1
#: ``split_boots`` label of a sample repeating the previous time.
DUPLICATE = -2
#: ``split_boots`` label of a lone sample far ahead of both neighbours (a corrupt time).
SPIKE = -3


def split_boots(t, min_boot_span: float) -> np.ndarray:
    """Label samples (in arrival order) with their boot segment, or as late / duplicate.

    Parameters
    ----------
    t : array_like of shape (n,)
        Sample times, seconds on the autopilot clock, in the order the log holds them.
    min_boot_span : float
        Seconds. After a step back of ``back`` seconds, the following samples (up to the
        first one later than the clock before the step) form a new boot when they advance
        by at least ``min(back / 2, min_boot_span)``; otherwise they are late packets.

    Returns
    -------
    labels : ndarray of shape (n,), int
        Boot segment index 0, 1, ... for kept samples (strictly increasing within each
        segment), :data:`LATE`, :data:`DUPLICATE` or :data:`SPIKE` for dropped ones.  A
        spike is one sample later than both neighbours while they are in order
        (``t[i-1] < t[i+1] < t[i]``): a corrupt time stamp, not a boot.
    """
    t = np.asarray(t, float)
    n = len(t)
    labels = np.full(n, LATE, dtype=int)
    if n == 0:
        return labels
    spike = np.zeros(n, bool)
    if n >= 3:
        spike[1:-1] = (t[2:] > t[:-2]) & (t[2:] < t[1:-1])
    labels[spike] = SPIKE
    te = np.where(spike, -np.inf, t)
    seg, hi = 0, t[0]
    labels[0] = 0
    i = 1
    while i < n:
        ti = t[i]
        if spike[i]:
            i += 1
            continue
        if ti > hi:
            labels[i], hi = seg, ti
            i += 1
        elif ti == hi:
            labels[i] = DUPLICATE
            i += 1
        else:
            back = hi - ti
            ahead = np.flatnonzero(te[i + 1:] > hi)
            j = i + 1 + int(ahead[0]) if len(ahead) else n
            climb = float(np.max(te[i:j]) - ti)
            if climb >= min(0.5 * back, min_boot_span):
                seg += 1
                labels[i], hi = seg, ti
                i += 1
            else:
                labels[i:j] = np.where(spike[i:j], SPIKE, LATE)
                i = j
    return labels


@dataclass(frozen=True)
class Segment:
    """One boot segment of a stream: sample indices (into the stream) and its span."""

    index: np.ndarray        # (m,) int, positions in the stream, arrival order
    t0: float
    t1: float

    @property
    def span(self) -> float:
        return self.t1 - self.t0


def segments(t, labels) -> list[Segment]:
    """The boot segments of ``split_boots`` labels, in segment order."""
    t = np.asarray(t, float)
    out = []
    for s in range(int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0):
        idx = np.flatnonzero(labels == s)
        if len(idx):
            out.append(Segment(idx, float(t[idx[0]]), float(t[idx[-1]])))
    return out


def longest(segs: list[Segment]) -> int:
    """Index of the segment with the most samples (the first one on ties).

    Counting samples rather than seconds keeps one corrupt far-future time stamp from
    making its segment look long."""
    return int(np.argmax([len(s.index) for s in segs]))


def best_overlap(segs: list[Segment], arrival, a0: int, a1: int) -> int | None:
    """Index of the segment whose arrival positions overlap [a0, a1] most (None if none do).

    ``arrival`` (n,) are the log positions of the stream's samples; boots are matched across
    streams by where they sit in the log, since their clocks restart together.
    """
    arrival = np.asarray(arrival)
    best, best_n = None, 0
    for k, s in enumerate(segs):
        pos = arrival[s.index]
        n = int(np.count_nonzero((pos >= a0) & (pos <= a1)))
        if n > best_n:
            best, best_n = k, n
    return best


def resample_linear(t_src, values, t_query) -> np.ndarray:
    """Linear interpolation of ``values`` (n, k) given at ``t_src`` (n,) to ``t_query`` (m,)."""
    values = np.asarray(values, float)
    return np.stack([np.interp(t_query, t_src, values[:, c]) for c in range(values.shape[1])], -1)


def resample_angle(t_src, angle, t_query, period: float = 2.0 * np.pi) -> np.ndarray:
    """Interpolate an angle (n,) along the shorter way round; result in [0, period)."""
    a = np.unwrap(np.asarray(angle, float), period=period)
    return np.mod(np.interp(t_query, t_src, a), period)


def covers(t_src, t_query, tolerance: float) -> bool:
    """True when every query time lies inside the source span widened by ``tolerance`` s."""
    t_src = np.asarray(t_src, float)
    tq = np.asarray(t_query, float)
    return bool(len(t_src) and tq.min() >= t_src[0] - tolerance and tq.max() <= t_src[-1] + tolerance)


def hold_resample(t_src, values, t_query, tolerance: float):
    """Linear interpolation inside the source span, holding the end values up to ``tolerance``
    seconds beyond it; returns None when a query time lies further outside."""
    return resample_linear(t_src, values, t_query) if covers(t_src, t_query, tolerance) else None


def physical_jumps(t, values, limit: float, angular: bool = False) -> np.ndarray:
    """(n,) bool: samples that jump away from their neighbours faster than the airframe can
    move -- damaged records that passed the log's checksum-free parse.

    ``values`` (n, k) at increasing times ``t`` (n,); ``limit`` is the largest physical rate of
    change (rad/s for attitude, m/s^2 for velocity), per component; ``angular`` compares
    components the short way round the circle (yaw crossing +-pi is not a jump).  A sample is
    a jump when it departs from the last good sample faster than ``limit``, the sample after it
    departs from it as fast and is consistent with the good one (out and back); a change that
    persists is kept (it is the motion, or a real step, not one damaged record).  The first
    sample is judged against the two after it; the last one against the last good one.
    """
    t = np.asarray(t, float)
    x = np.asarray(values, float).reshape(len(t), -1)
    n = len(t)
    bad = np.zeros(n, bool)
    if n < 3:
        return bad

    def rate(i, j):
        d = x[j] - x[i]
        if angular:
            d = (d + np.pi) % (2 * np.pi) - np.pi
        return float(np.max(np.abs(d))) / max(abs(t[j] - t[i]), 1e-6)

    if rate(0, 1) > limit and rate(0, 2) > limit and rate(1, 2) <= limit:
        bad[0] = True
    good = 1 if bad[0] else 0
    for i in range(good + 1, n):
        if rate(good, i) <= limit:
            good = i
        elif i + 1 < n and rate(i, i + 1) > limit and rate(good, i + 1) <= limit:
            bad[i] = True                       # out and straight back: one damaged record
        elif i + 1 == n:
            bad[i] = True                       # the last sample, away from everything before it
        else:
            good = i                            # a change that persists
    return bad
