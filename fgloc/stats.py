"""Chi-square distribution functions, standard library only (no scipy dependency).

Shared by the smoother's chi-square gate (:mod:`fgloc.graph.noise`) and the evaluation's NEES
bands (:mod:`fgloc.evaluation.metrics`).  Accurate to ~1e-12 (tests compare with tables and
scipy where installed).
"""
from __future__ import annotations

import math

__all__ = ["gammainc_lower", "chi2_cdf", "chi2_ppf"]

_TINY = 1e-300


def gammainc_lower(a: float, x: float) -> float:
    """Regularised lower incomplete gamma function P(a, x), a > 0: the series for
    x < a + 1, else 1 - Q(a, x) with Q from Lentz's continued fraction (Numerical Recipes 6.2)."""
    if x <= 0:
        return 0.0
    lg = math.lgamma(a)
    if x < a + 1.0:
        term = total = 1.0 / a
        ap = a
        for _ in range(10000):
            ap += 1.0
            term *= x / ap
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return total * math.exp(-x + a * math.log(x) - lg)
    b = x + 1.0 - a
    c, d = 1.0 / _TINY, 1.0 / b
    h = d
    for i in range(1, 10000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = _TINY if abs(d) < _TINY else d
        c = b + an / c
        c = _TINY if abs(c) < _TINY else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return 1.0 - math.exp(-x + a * math.log(x) - lg) * h


def chi2_cdf(x: float, dof: float) -> float:
    """Chi-square(dof) cumulative distribution function: P(dof / 2, x / 2)."""
    return gammainc_lower(0.5 * dof, 0.5 * x)


def chi2_ppf(p: float, dof: float) -> float:
    """Chi-square(dof) quantile (inverse CDF), the value it stays below with probability ``p``,
    by bisection to ~1e-12 relative."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"chi2_ppf: p must be in (0, 1), got {p}")
    lo, hi = 0.0, max(1.0, dof)
    while chi2_cdf(hi, dof) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if chi2_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * max(hi, _TINY):
            break
    return 0.5 * (lo + hi)
