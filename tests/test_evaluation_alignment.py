"""Umeyama SE(3)/Sim(3) and yaw alignment recover known transforms."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.evaluation.alignment import align, umeyama, yaw_alignment
from fgloc.frames import euler_zyx_to_matrix, rot_z


def _points(rng, n=60):
    return rng.uniform(-5, 5, size=(n, 3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_umeyama_recovers_similarity(seed):
    rng = np.random.default_rng(seed)
    x = _points(rng)
    R = euler_zyx_to_matrix(*rng.uniform(-np.pi, np.pi, 3) * np.array([1, 0.45, 1]))
    t, s = rng.normal(size=3) * 10, float(rng.uniform(0.2, 5))
    y = s * x @ R.T + t
    R_e, t_e, s_e = umeyama(x, y, with_scale=True)
    np.testing.assert_allclose(R_e, R, atol=1e-10)
    np.testing.assert_allclose(t_e, t, atol=1e-9)
    assert s_e == pytest.approx(s, rel=1e-10)
    # without scale the rigid fit of rigidly moved points is exact too
    R_e, t_e, s_e = umeyama(x, x @ R.T + t)
    np.testing.assert_allclose(R_e, R, atol=1e-10)
    np.testing.assert_allclose(t_e, t, atol=1e-9)
    assert s_e == 1.0


def test_umeyama_returns_a_rotation_for_mirrored_points():
    rng = np.random.default_rng(5)
    x = _points(rng)
    y = x * np.array([1.0, 1.0, -1.0])                # a reflection: best proper rotation, det +1
    R, _, _ = umeyama(x, y)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_umeyama_degenerate_and_bad_shapes():
    x = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])   # collinear: rotation about the line undetermined
    with pytest.raises(ValueError, match="degenerate"):
        umeyama(x, x)
    with pytest.raises(ValueError, match="shape"):
        umeyama(x, x[:2])


def test_umeyama_matches_evo():
    from evo.core import geometry
    rng = np.random.default_rng(9)
    x = _points(rng)
    y = 1.3 * x @ rot_z(0.4).T + rng.normal(scale=0.1, size=x.shape)
    for with_scale in (False, True):
        r, t, c = geometry.umeyama_alignment(x.T, y.T, with_scale)
        R_e, t_e, s_e = umeyama(x, y, with_scale)
        np.testing.assert_allclose(R_e, r, atol=1e-12)
        np.testing.assert_allclose(t_e, t, atol=1e-12)
        assert s_e == pytest.approx(c, rel=1e-12)


def test_yaw_alignment_recovers_heading_and_offset():
    rng = np.random.default_rng(7)
    x = _points(rng)
    R, t = rot_z(-2.5), np.array([3.0, -1.0, 0.4])
    R_e, t_e = yaw_alignment(x, x @ R.T + t)
    np.testing.assert_allclose(R_e, R, atol=1e-12)
    np.testing.assert_allclose(t_e, t, atol=1e-12)
    A = align(x @ R.T + t, x, "yaw")
    assert A.yaw == pytest.approx(-2.5)
    p, _ = A.apply(x)
    np.testing.assert_allclose(p, x @ R.T + t, atol=1e-12)
    with pytest.raises(ValueError, match="mode"):
        align(x, x, "se2")
