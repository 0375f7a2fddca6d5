"""The thesis's system models (chapter 4), shared by every estimator.

State (eq. 4.1, reordered to name frames): ``x = [X, Y, Z, yaw, pitch, roll, o_la]`` —
body origin in L (metres), the Z-Y-X Euler angles of R_L_B (the FLU body in L, radians) and
the landmark alignment angle.  Thesis note: the thesis's yaw is zero when the body x axis is
along Y_L (section 4.1.1); here yaw is the Euler yaw of R_L_B (zero along X_L) as the spec's
trajectory.csv defines it, so the two differ by pi/2.

Measurement (eq. 4.22-4.27): landmark corner 0 relative to the body, in the body frame,
as ``[range, azimuth, elevation]``.  Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.frames import R_L_B_from_autopilot, euler_zyx_to_matrix, matrix_to_euler_zyx, ned_to_l, wrap_angle

#: State indices.
IX_POS = slice(0, 3)
IX_ATT = slice(3, 6)   # yaw, pitch, roll of R_L_B
IX_OLA = 6
STATE_DIM = 7
#: Angle entries of the state and of an RAE measurement (for angle-aware means/residuals).
STATE_ANGLES = (3, 4, 5, 6)
RAE_ANGLES = (1, 2)


# --------------------------------------------------------------------------- attitude
def attitude_matrix(x):
    """R_L_B (..., 3, 3) from a state vector (..., 7) (yaw, pitch, roll at indices 3..5)."""
    x = np.asarray(x, dtype=float)
    return euler_zyx_to_matrix(x[..., 5], x[..., 4], x[..., 3])


def attitude_from_autopilot(roll, pitch, yaw, o_la):
    """(yaw, pitch, roll) of R_L_B from the autopilot's NED angles and o_la (eq. 4.14, spec §1)."""
    r, p, y = matrix_to_euler_zyx(R_L_B_from_autopilot(roll, pitch, yaw, o_la))
    return np.stack([y, p, r], axis=-1)


# --------------------------------------------------------------------------- motion, g
def motion_model(x_prev, v_ned, rpy_ned, dt):
    """Thesis motion model g (eq. 4.13-4.15), noise-free.

    Parameters
    ----------
    x_prev : ndarray of shape (7,) or (n, 7)
        Previous state(s); broadcasting over sigma points is supported.
    v_ned : ndarray of shape (3,)
        Telemetry velocity, NED, m/s.
    rpy_ned : ndarray of shape (3,)
        Autopilot roll, pitch, yaw (FRD in NED), radians.
    dt : float
        Time step delta, seconds.

    Returns
    -------
    ndarray like ``x_prev``: position advanced by ``dt * R_L_NED(o_la) v_ned`` (eq. 4.13 with
    the spec's rotation), attitude replaced by the autopilot's mapped into L (eq. 4.14),
    o_la constant.
    """
    x_prev = np.asarray(x_prev, dtype=float)
    x = x_prev.copy()
    o_la = x_prev[..., IX_OLA]
    x[..., IX_POS] = x_prev[..., IX_POS] + dt * ned_to_l(np.broadcast_to(v_ned, x_prev.shape[:-1] + (3,)), o_la)  # eq. 4.13
    x[..., IX_ATT] = attitude_from_autopilot(rpy_ned[0], rpy_ned[1], rpy_ned[2], o_la)  # eq. 4.14
    return x


# --------------------------------------------------------------------------- RAE
def cartesian_to_rae(v_b):
    """Body-frame vector(s) (..., 3) -> [range, azimuth, elevation] (..., 3).

    range (eq. 4.25) ``R = |v_B|``.  Elevation (eq. 4.27) ``beta = arccos(x_B/R) - pi/2``,
    computed as ``atan2(-x_B, hypot(y_B, z_B))`` (same value, accurate near the pole).
    Azimuth: the thesis's eq. 4.26 ``alpha = pi/2 - arctan(z_B / -y_B)`` has no quadrant and
    jumps by pi when y_B changes sign straight below the camera — where landmarks are.  Here
    ``alpha = atan2(y_B, -z_B)``: zero at nadir, continuous over the whole lower hemisphere;
    its only singular direction is the body x axis (and its branch cut straight up), both
    outside a downward camera's field of view.
    """
    v = np.asarray(v_b, dtype=float)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    rng = np.sqrt(x * x + y * y + z * z)                   # eq. 4.25
    az = np.arctan2(y, -z)                                  # replaces eq. 4.26
    el = np.arctan2(-x, np.hypot(y, z))                     # eq. 4.27
    return np.stack([rng, az, el], axis=-1)


def rae_to_cartesian(rae):
    """Inverse of :func:`cartesian_to_rae`: (..., 3) -> body-frame vector(s) (..., 3)."""
    rae = np.asarray(rae, dtype=float)
    r, a, e = rae[..., 0], rae[..., 1], rae[..., 2]
    h = r * np.cos(e)
    return np.stack([-r * np.sin(e), h * np.sin(a), -h * np.cos(a)], axis=-1)


def rae_jacobian(v_b):
    """d[range, azimuth, elevation] / d v_B, shape (..., 3, 3), analytic."""
    v = np.asarray(v_b, dtype=float)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    r2 = x * x + y * y + z * z
    r = np.sqrt(r2)
    q2 = y * y + z * z
    q = np.sqrt(q2)
    J = np.zeros(v.shape[:-1] + (3, 3))
    J[..., 0, 0], J[..., 0, 1], J[..., 0, 2] = x / r, y / r, z / r
    # az = atan2(y, -z)
    J[..., 1, 1], J[..., 1, 2] = -z / q2, y / q2
    # el = atan2(-x, q)
    J[..., 2, 0] = -q / r2
    J[..., 2, 1] = x * y / (q * r2)
    J[..., 2, 2] = x * z / (q * r2)
    return J


def landmark_in_body(p_body_L, R_L_B, p_landmark_L):
    """Landmark point relative to the body, in B: ``R_L_B^T (p_landmark - p_body)``.

    Thesis note: eq. 4.22 writes ``x_L = X_t - X_L`` (body minus landmark) while calling it
    the landmark relative to the multi-rotor; the geometry (and the measured PnP vector)
    needs landmark minus body, used here.  Eq. 4.23 is the rotation into B.
    """
    d = np.asarray(p_landmark_L, float) - np.asarray(p_body_L, float)
    return np.einsum("...ji,...j->...i", np.asarray(R_L_B, float), d)


def measurement_model(x, p_landmark_L):
    """Thesis measurement model h (eq. 4.22-4.27), noise-free: state(s) (..., 7) and one
    landmark's corner 0 in L (3,) -> [range, azimuth, elevation] (..., 3)."""
    x = np.asarray(x, dtype=float)
    return cartesian_to_rae(landmark_in_body(x[..., IX_POS], attitude_matrix(x), p_landmark_L))


def rae_residual(a, b):
    """``a - b`` for RAE vectors (..., 3), angles wrapped to [-pi, pi)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d[..., 1:] = wrap_angle(d[..., 1:])
    return d


def state_residual(a, b):
    """``a - b`` for state vectors (..., 7), angle entries wrapped."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d[..., 3:7] = wrap_angle(d[..., 3:7])
    return d


# --------------------------------------------------------------------------- noise
@dataclass(frozen=True)
class ProcessNoise:
    """Thesis process noise (section 4.2.1), 1-sigma values.

    ``velocity_sigma`` (m/s, per L axis X, Y, Z) becomes position sigma ``sigma_v * dt``
    (eq. 4.17-4.18); attitude sigmas (rad) are constant; ``o_la_sigma`` (rad) is the O_LA
    random-walk per step (zero: a constant state).
    """

    velocity_sigma: tuple[float, float, float]
    attitude_sigma: tuple[float, float, float]   # yaw, pitch, roll
    o_la_sigma: float = 0.0


@dataclass(frozen=True)
class MeasurementNoise:
    """Thesis measurement noise (section 4.3.1): ``sigma_R^2 = C R^4`` (eq. 4.33) and
    constant azimuth / elevation sigmas (eq. 4.34), radians."""

    range_c: float
    azimuth_sigma: float
    elevation_sigma: float


def process_noise(noise: ProcessNoise, dt: float) -> np.ndarray:
    """Diagonal Qp (7, 7) for a step of ``dt`` seconds (eq. 4.17-4.20)."""
    sig_pos = np.asarray(noise.velocity_sigma, float) * dt            # eq. 4.17
    diag = np.concatenate([sig_pos**2,                                 # eq. 4.18
                           np.asarray(noise.attitude_sigma, float) ** 2,
                           [noise.o_la_sigma**2]])
    return np.diag(diag)                                               # eq. 4.20


def measurement_noise(noise: MeasurementNoise, rng) -> np.ndarray:
    """Diagonal Rm (3, 3) for a measured range ``rng`` metres (eq. 4.33-4.34)."""
    return np.diag([noise.range_c * float(rng) ** 4,                   # eq. 4.33
                    noise.azimuth_sigma**2, noise.elevation_sigma**2])  # eq. 4.34
