"""The camera model: pinhole projection, lens distortion, undistortion and Jacobians.

One home for the camera of camera.yaml (spec section 2).  Two lens models, chosen by
``camera.distortion_model``:

- ``plumb_bob`` — OpenCV's polynomial model (``cv2.projectPoints``): ``dist`` is
  ``k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4]]]`` (4, 5, 8 or 12 coefficients; the
  14-coefficient tilted model is accepted only with zero tilt).  On normalised coordinates
  ``(x, y) = (X/Z, Y/Z)``, ``r2 = x^2 + y^2``::

      radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
      x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2) + s1 r2 + s2 r2^2
      y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y + s3 r2 + s4 r2^2

- ``equidistant`` — OpenCV's fisheye model (``cv2.fisheye.projectPoints``, Kalibr's
  ``pinhole-equidistant``): ``dist`` is ``k1, k2, k3, k4``; with ``r = |(x, y)|`` and
  ``theta = atan(r)`` (the angle of the ray from the optical axis)::

      theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
      (x_d, y_d) = (theta_d / r) (x, y)

Pixels are ``(u, v, 1) = K (x_d, y_d, 1)`` with the whole of K (skew included; OpenCV's
``projectPoints`` ignores ``K[0, 1]``, which every camera this project writes has zero).
Conventions: camera frame C is OpenCV's (X right, Y down, Z along the optical axis); the
centre of pixel (0, 0) is at (0.0, 0.0).  Points must be in front of the camera (``Z > 0``).

Pure numpy, vectorised over points.  Every function takes the camera (anything with ``K``,
``dist`` and ``distortion_model``) or the lens explicitly (``dist, model``).
"""
from __future__ import annotations

import numpy as np

#: camera.yaml ``distortion_model`` values.
MODELS = ("plumb_bob", "equidistant")
#: How many distortion coefficients each model accepts.
DIST_LENGTHS = {"plumb_bob": (4, 5, 8, 12, 14), "equidistant": (4,)}

_UNDISTORT_ITERATIONS = 30
_UNDISTORT_TOL = 1e-14          # normalised units


# --------------------------------------------------------------------------- lens
def lens(camera) -> tuple[np.ndarray, str]:
    """``(dist, model)`` of a camera, checked: a model in :data:`MODELS` and a coefficient
    count it accepts.  Raises ValueError naming the problem."""
    model = getattr(camera, "distortion_model", "plumb_bob") or "plumb_bob"
    dist = np.asarray(camera.dist, float).ravel()
    return check_lens(dist, model), model


def check_lens(dist, model: str) -> np.ndarray:
    """The distortion vector as float (k,), checked against ``model``."""
    if model not in MODELS:
        raise ValueError(f"distortion_model: expected one of {', '.join(MODELS)}, got {model!r}")
    dist = np.asarray(dist, float).ravel()
    if len(dist) not in DIST_LENGTHS[model]:
        raise ValueError(f"dist: the {model} model takes {DIST_LENGTHS[model]} coefficients, got {len(dist)}")
    if model == "plumb_bob" and len(dist) == 14 and np.any(dist[12:] != 0):
        raise ValueError("dist: the tilted-sensor terms (tau_x, tau_y) of OpenCV's 14-coefficient "
                         "model are not supported; they must be 0")
    return dist


def _plumb_bob_coefficients(dist):
    d = np.zeros(12)
    d[:min(len(dist), 12)] = dist[:12]
    return d   # k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4


# --------------------------------------------------------------------------- distortion
def distort_normalised(xy, dist, model: str = "plumb_bob") -> np.ndarray:
    """Distort normalised coordinates ``(..., 2)`` -> ``(..., 2)`` (the module's equations)."""
    dist = check_lens(dist, model)
    xy = np.asarray(xy, float)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    if model == "equidistant":
        s = _equidistant_scale(np.sqrt(r2), dist)[0]
        return xy * s[..., None]
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = _plumb_bob_coefficients(dist)
    radial = (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + r2 * (s1 + s2 * r2)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + r2 * (s3 + s4 * r2)
    return np.stack([xd, yd], axis=-1)


def _equidistant_scale(r, dist):
    """``s = theta_d / r`` and ``g = (ds/dr) / r`` for the fisheye model, both finite at
    ``r = 0`` (series limits ``s -> 1``, ``g -> 2 (k1 - 1/3)``)."""
    k1, k2, k3, k4 = dist
    theta = np.arctan(r)
    t2 = theta * theta
    poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    theta_d = theta * poly
    dtheta_d = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))   # d theta_d / d theta
    small = r < 1e-6
    r_safe = np.where(small, 1.0, r)
    s = np.where(small, 1.0 + (k1 - 1.0 / 3.0) * r * r, theta_d / r_safe)
    ds_dr = (dtheta_d / (1.0 + r_safe * r_safe) * r_safe - theta_d) / (r_safe * r_safe)
    g = np.where(small, 2.0 * (k1 - 1.0 / 3.0), ds_dr / r_safe)
    return s, g


def distortion_jacobian(xy, dist, model: str = "plumb_bob") -> np.ndarray:
    """``(..., 2, 2)`` d (x_d, y_d) / d (x, y) of :func:`distort_normalised`."""
    dist = check_lens(dist, model)
    xy = np.asarray(xy, float)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    J = np.empty(xy.shape[:-1] + (2, 2))
    if model == "equidistant":
        # x_d = s(r) x:  d x_d / d x = s + x (ds/dr) x / r = s + g x^2
        s, g = _equidistant_scale(np.sqrt(r2), dist)
        J[..., 0, 0] = s + g * x * x
        J[..., 0, 1] = g * x * y
        J[..., 1, 0] = g * x * y
        J[..., 1, 1] = s + g * y * y
        return J
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = _plumb_bob_coefficients(dist)
    a = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    b = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    da = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
    db = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2)
    radial = a / b
    dradial = (da * b - a * db) / (b * b)                    # d radial / d r2
    px = s1 + 2.0 * s2 * r2                                  # d prism_x / d r2
    py = s3 + 2.0 * s4 * r2
    J[..., 0, 0] = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x + 2 * x * px
    J[..., 0, 1] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y + 2 * y * px
    J[..., 1, 0] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y + 2 * x * py
    J[..., 1, 1] = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x + 2 * y * py
    return J


def undistort_normalised(xy_d, dist, model: str = "plumb_bob", initial=None) -> np.ndarray:
    """Invert :func:`distort_normalised`: distorted normalised ``(..., 2)`` -> undistorted.

    ``equidistant``: exact, a scalar Newton solve of ``theta_d(theta)`` per point (NaN where
    ``theta`` would reach 90 degrees).  ``plumb_bob``: Newton steps on the 2-D model from
    ``initial`` (default: the distorted point itself) until the step is below 1e-14; points
    that do not converge (outside the region where the polynomial is invertible) are NaN.
    """
    dist = check_lens(dist, model)
    xy_d = np.asarray(xy_d, float)
    if model == "equidistant":
        k1, k2, k3, k4 = dist
        theta_d = np.hypot(xy_d[..., 0], xy_d[..., 1])
        theta = np.minimum(theta_d, 1.5)
        for _ in range(_UNDISTORT_ITERATIONS):
            t2 = theta * theta
            f = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d
            df = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
            step = f / df
            theta = theta - step
            if np.all(np.abs(step) < _UNDISTORT_TOL):
                break
        t2 = theta * theta
        ok = (np.abs(theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d) < 1e-10) \
            & (theta >= 0) & (theta < np.pi / 2)
        small = theta_d < 1e-12
        scale = np.where(small, 1.0, np.tan(np.where(ok, theta, 0.0)) / np.where(small, 1.0, theta_d))
        out = xy_d * scale[..., None]
        out[~ok] = np.nan
        return out
    xy = xy_d.copy() if initial is None else np.array(initial, float)
    for _ in range(_UNDISTORT_ITERATIONS):
        r = distort_normalised(xy, dist, model) - xy_d
        J = distortion_jacobian(xy, dist, model)
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
        dx = (J[..., 1, 1] * r[..., 0] - J[..., 0, 1] * r[..., 1]) / det
        dy = (-J[..., 1, 0] * r[..., 0] + J[..., 0, 0] * r[..., 1]) / det
        xy[..., 0] -= dx
        xy[..., 1] -= dy
        if np.all(np.abs(dx) < _UNDISTORT_TOL) and np.all(np.abs(dy) < _UNDISTORT_TOL):
            break
    bad = ~(np.max(np.abs(distort_normalised(xy, dist, model) - xy_d), axis=-1) < 1e-10)
    xy[bad] = np.nan
    return xy


# --------------------------------------------------------------------------- pixels
def pinhole_project(points_C, K) -> np.ndarray:
    """Points ``(n, 3)`` in C -> undistorted pixels ``(n, 2)`` (no distortion)."""
    points_C = np.asarray(points_C, float).reshape(-1, 3)
    K = np.asarray(K, float)
    return (points_C[:, :2] / points_C[:, 2:3]) @ K[:2, :2].T + K[:2, 2]


def normalised_to_pixels(xy, K) -> np.ndarray:
    """Normalised image-plane points ``(..., 2)`` -> pixels ``(..., 2)`` through K."""
    K = np.asarray(K, float)
    return np.asarray(xy, float) @ K[:2, :2].T + K[:2, 2]


def pixels_to_normalised(uv, K) -> np.ndarray:
    """Pixels ``(..., 2)`` -> normalised image-plane points ``(..., 2)`` through K^-1."""
    K = np.asarray(K, float)
    uv = np.asarray(uv, float)
    y = (uv[..., 1] - K[1, 2]) / K[1, 1]
    x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x, y], axis=-1)


def project(points_C, camera) -> np.ndarray:
    """Points ``(n, 3)`` in the camera frame C, metres -> distorted pixels ``(n, 2)``."""
    dist, model = lens(camera)
    points_C = np.asarray(points_C, float).reshape(-1, 3)
    xy = points_C[:, :2] / points_C[:, 2:3]
    return normalised_to_pixels(distort_normalised(xy, dist, model), camera.K)


def project_jacobian(points_C, camera) -> np.ndarray:
    """``(n, 2, 3)`` d pixels / d points_C of :func:`project` (analytic)."""
    dist, model = lens(camera)
    P = np.asarray(points_C, float).reshape(-1, 3)
    inv_z = 1.0 / P[:, 2]
    xy = P[:, :2] * inv_z[:, None]
    d_xy = np.zeros((len(P), 2, 3))                     # d (x, y) / d (X, Y, Z)
    d_xy[:, 0, 0] = inv_z
    d_xy[:, 1, 1] = inv_z
    d_xy[:, :, 2] = -xy * inv_z[:, None]
    K2 = np.asarray(camera.K, float)[:2, :2]
    return K2 @ distortion_jacobian(xy, dist, model) @ d_xy


def project_with_jacobians(points_C, camera, intrinsics: bool = False):
    """:func:`project` and :func:`project_jacobian` in one pass, and optionally the pixels'
    Jacobian with respect to the lens parameters :data:`INTRINSICS` (plumb_bob only; the
    other coefficients held).

    points_C (n, 3) -> (uv (n, 2), d uv / d points_C (n, 2, 3), d uv / d INTRINSICS (n, 2, 8)
    or None)."""
    dist, model = lens(camera)
    K = np.asarray(camera.K, float)
    P = np.asarray(points_C, float).reshape(-1, 3)
    inv_z = 1.0 / P[:, 2]
    xy = P[:, :2] * inv_z[:, None]
    xy_d = distort_normalised(xy, dist, model)
    uv = normalised_to_pixels(xy_d, K)
    d_xy = np.zeros((len(P), 2, 3))                     # d (x, y) / d (X, Y, Z)
    d_xy[:, 0, 0] = inv_z
    d_xy[:, 1, 1] = inv_z
    d_xy[:, :, 2] = -xy * inv_z[:, None]
    J = K[:2, :2] @ distortion_jacobian(xy, dist, model) @ d_xy
    if not intrinsics:
        return uv, J, None
    if model != "plumb_bob":
        raise ValueError(f"the lens Jacobian is for plumb_bob lenses, not {model!r}")
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    k4, k5, k6 = _plumb_bob_coefficients(dist)[5:8]
    b = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))          # the rational model's denominator
    # d (x_d, y_d) / d (k1, k2, p1, p2)
    dxd = np.stack([x * r2 / b, x * r2 * r2 / b, 2 * x * y, r2 + 2 * x * x], -1)
    dyd = np.stack([y * r2 / b, y * r2 * r2 / b, r2 + 2 * y * y, 2 * x * y], -1)
    H = np.zeros((len(P), 2, 8))
    H[:, 0, 0], H[:, 0, 2] = xy_d[:, 0], 1.0
    H[:, 1, 1], H[:, 1, 3] = xy_d[:, 1], 1.0
    H[:, 0, 4:] = K[0, 0] * dxd + K[0, 1] * dyd
    H[:, 1, 4:] = K[1, 1] * dyd
    return uv, J, H


#: The lens parameters a smoother can refine, in order (:func:`intrinsics_vector`).
INTRINSICS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")


def intrinsics_vector(camera) -> np.ndarray:
    """(8,) [fx, fy, cx, cy, k1, k2, p1, p2] of a plumb_bob camera."""
    K, dist = np.asarray(camera.K, float), np.asarray(camera.dist, float)
    d = np.zeros(4)
    d[:min(4, len(dist))] = dist[:4]
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], *d])


def with_intrinsics(camera, vec) -> "Lens":
    """The camera's lens with :data:`INTRINSICS` replaced by ``vec`` (skew and the other
    distortion coefficients kept)."""
    K = np.array(camera.K, float)
    K[0, 0], K[1, 1], K[0, 2], K[1, 2] = np.asarray(vec, float)[:4]
    dist = np.array(camera.dist, float)
    if len(dist) < 4:
        dist = np.r_[dist, np.zeros(4 - len(dist))]
    dist[:4] = np.asarray(vec, float)[4:8]
    return Lens(K, dist, getattr(camera, "distortion_model", "plumb_bob"))


def undistort_points(uv, camera) -> np.ndarray:
    """Distorted pixels ``(n, 2)`` -> undistorted normalised image coordinates ``(n, 2)``
    (the ray ``(x, y, 1)`` in C); NaN where the lens model cannot be inverted."""
    dist, model = lens(camera)
    xy_d = pixels_to_normalised(np.asarray(uv, float).reshape(-1, 2), camera.K)
    return undistort_normalised(xy_d, dist, model)


def undistort_pixels(uv, camera) -> np.ndarray:
    """Distorted pixels ``(n, 2)`` -> the pixels an ideal pinhole camera with the same K
    would see ``(n, 2)``."""
    return normalised_to_pixels(undistort_points(uv, camera), camera.K)


def distort_pixels(uv_pinhole, camera) -> np.ndarray:
    """Inverse of :func:`undistort_pixels`: ideal pinhole pixels ``(n, 2)`` -> distorted."""
    dist, model = lens(camera)
    xy = pixels_to_normalised(np.asarray(uv_pinhole, float).reshape(-1, 2), camera.K)
    return normalised_to_pixels(distort_normalised(xy, dist, model), camera.K)


class Lens:
    """A minimal stand-in for camera.yaml where only the lens is at hand (K, dist, model)."""

    __slots__ = ("K", "dist", "distortion_model")

    def __init__(self, K, dist, distortion_model: str = "plumb_bob"):
        self.K = np.asarray(K, float)
        self.dist = check_lens(dist, distortion_model)
        self.distortion_model = distortion_model
