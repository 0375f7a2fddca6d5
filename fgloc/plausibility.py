"""Plausibility as part of the estimate: a user's mistake of a known kind is *named*, never
left as a silent answer.

Two families of checks, each giving one-line warnings that name the constant or the file and
the likely cause:

- :func:`flight_warnings` -- what can be told from the flight folder alone, before any solve
  (``fgloc check`` prints them, the smoother carries them): the telemetry's attitude against
  its own velocity (a multi-rotor tilts towards where it accelerates, so velocity in ENU
  instead of NED, roll and pitch swapped, or an attitude in degrees show as a tilt that
  explains the acceleration worse than the corrected one); a camera.yaml whose noise, skew or
  distortion no lens has; landmarks all at one point; a pitch at +-pi/2 (gimbal lock).
- :func:`solution_warnings` -- after a solve: every calibrated constant against its prior
  (a constant the data drags far outside the prior stated for it is evidence of a mistake
  elsewhere, named by the constant), and the image scale (the estimated altitude) against
  the telemetry's vertical velocity integral.
"""
from __future__ import annotations

import numpy as np

from fgloc.frames import euler_zyx_to_matrix

#: A calibrated constant this many prior sigmas from its prior mean is warned about.
PRIOR_SIGMAS = 4.0
#: Gravity, m/s^2 (the tilt of a multi-rotor per unit horizontal acceleration).
GRAVITY = 9.81
#: The horizontal acceleration of a flight must vary by at least this much (m/s^2, rms) for
#: its tilt to tell the conventions apart; gentler flights are not judged.
MIN_ACCEL_RMS = 0.15
#: An alternative convention is named when it explains the acceleration this much better
#: (fraction of the variance) than the declared one, which itself explains at most half.
CONVENTION_MARGIN = 0.2
#: ... and explains at least this share itself (else the flight's tilt tells nothing).
MIN_EXPLAINED = 0.25
#: Smoothing window of the differentiated velocity, s.
ACCEL_WINDOW = 0.5
#: A tilt beyond this (rad) is no multi-rotor in flight: an attitude in degrees, or gimbal lock.
MAX_TILT = 1.2
#: Pitch this close to +-pi/2 (rad) makes Z-Y-X Euler angles singular (roll and yaw mix).
GIMBAL_LOCK_MARGIN = 0.05
#: An estimated camera this far below the landmarks' plane (m) is under the ground.
BELOW_GROUND = 0.05
#: camera.yaml: the smallest corner noise a detector reaches (px), the largest skew per fx,
#: the largest |coefficient| of a plumb_bob lens any calibration gives.
MIN_PIXEL_SIGMA = 0.01
MAX_SKEW_PER_FX = 0.01
MAX_PLUMB_BOB_COEFFICIENT = 100.0

#: The likely causes of a calibrated constant outside its prior, per constant (and axis).
CAUSES = {
    "camera_misalignment": (
        "roll and pitch swapped or in degrees, or camera.yaml R_body_camera wrong",
        "roll and pitch swapped or in degrees, or camera.yaml R_body_camera wrong",
        "the telemetry velocity in ENU instead of NED (vn and ve swapped, vd negated), yaw in degrees or "
        "roll and pitch swapped, or camera.yaml R_body_camera rotated about the optical axis"),
    "intrinsics": "camera.yaml's lens does not fit these images: K from a calibration at another image "
                  "resolution, fx / fy wrong, or another camera's camera.yaml",
    "time_offset": "frames and telemetry on different clocks beyond flight.yaml time_offset, or frames.csv "
                   "times in another unit",
    "velocity_latency": "the telemetry velocity delayed or in another frame (ENU instead of NED)",
    "readout_time": "camera.yaml readout_time wrong (rolling shutter)",
    "landmark_alignment_angle": "the telemetry velocity in ENU instead of NED, or landmarks.yaml o_la wrong",
}
_AXES = ("about camera x", "about camera y", "about camera z")


# --------------------------------------------------------------------------- before a solve
def _accelerations(t, v_ned, window: float = ACCEL_WINDOW):
    """Horizontal acceleration (n, 2) NED from the velocity, smoothed over ``window`` s."""
    t = np.asarray(t, float)
    v = np.asarray(v_ned, float)[:, :2]
    if len(t) < 5:
        return None
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        return None
    a = np.gradient(v, t, axis=0)
    k = max(1, int(round(window / dt)))
    if k > 1 and len(a) > k:
        kernel = np.ones(k) / k
        a = np.stack([np.convolve(a[:, i], kernel, mode="same") for i in range(2)], axis=1)
    return a


def _tilt_acceleration(rpy):
    """The horizontal acceleration (n, 2) NED a multi-rotor's tilt produces: the thrust axis
    (FRD -z) in NED, its horizontal part scaled to vertical thrust g."""
    rpy = np.asarray(rpy, float)
    R = euler_zyx_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2]).reshape(len(rpy), 3, 3)
    up = -R[:, :, 2]                                    # thrust axis in NED
    vertical = np.where(np.abs(up[:, 2]) > 0.2, -up[:, 2], np.nan)
    return GRAVITY * up[:, :2] / vertical[:, None]


def _explained(a, pred) -> tuple[float, float]:
    """(share of the variance of ``a`` that ``k * pred`` explains, k) by least squares."""
    ok = np.all(np.isfinite(pred), axis=1) & np.all(np.isfinite(a), axis=1)
    if ok.sum() < 10:
        return float("nan"), float("nan")
    a, pred = a[ok] - a[ok].mean(axis=0), pred[ok] - pred[ok].mean(axis=0)
    den = float(np.sum(pred * pred))
    if den <= 0:
        return 0.0, 0.0
    k = float(np.sum(a * pred)) / den
    resid = a - k * pred
    return 1.0 - float(np.sum(resid * resid)) / max(float(np.sum(a * a)), 1e-300), k


def telemetry_warnings(telemetry, name: str = "telemetry.csv") -> list[str]:
    """The telemetry's attitude against its own velocity (see the module); [] when they agree
    or the flight accelerates too little to tell."""
    t, v, rpy = telemetry.t, telemetry.v_ned, telemetry.rpy
    out = []
    tilt = np.arccos(np.clip(np.cos(rpy[:, 0]) * np.cos(rpy[:, 1]), -1, 1))
    if np.any(np.abs(np.abs(rpy[:, 1]) - np.pi / 2) < GIMBAL_LOCK_MARGIN):
        i = int(np.flatnonzero(np.abs(np.abs(rpy[:, 1]) - np.pi / 2) < GIMBAL_LOCK_MARGIN)[0])
        out.append(f"{name}: pitch = {rpy[i, 1]:.4f} rad at t = {t[i]:.6g} s is at +-pi/2, where roll and yaw are "
                   "one rotation (gimbal lock): no multi-rotor flies so; attitude in another convention or in degrees?")
    elif np.quantile(tilt, 0.5) > MAX_TILT:
        out.append(f"{name}: the median tilt is {np.degrees(np.quantile(tilt, 0.5)):.0f} deg: no multi-rotor flies "
                   "so; roll and pitch in degrees, or of another body frame than FRD?")
    a = _accelerations(t, v)
    if a is None or not np.sqrt(np.mean(np.sum((a - a.mean(axis=0)) ** 2, axis=1))) > MIN_ACCEL_RMS:
        return out
    declared, k = _explained(a, _tilt_acceleration(rpy))
    if not np.isfinite(declared):
        return out
    alternatives = {
        "the velocity looks like ENU, not NED (vn and ve swapped, vd negated)":
            _explained(a[:, ::-1], _tilt_acceleration(rpy))[0],
        "roll and pitch look swapped": _explained(a, _tilt_acceleration(rpy[:, [1, 0, 2]]))[0],
        "roll and pitch look like degrees, not radians":
            _explained(a, _tilt_acceleration(np.column_stack([np.radians(rpy[:, :2]), rpy[:, 2]])))[0],
    }
    cause, best = max(alternatives.items(), key=lambda kv: kv[1] if np.isfinite(kv[1]) else -1.0)
    degrees = "roll and pitch look like degrees, not radians"
    if abs(k) < 0.1 and alternatives[degrees] > declared:     # a tilt tens of times what the acceleration needs
        cause, best = degrees, alternatives[degrees]
    if np.isfinite(best) and best > MIN_EXPLAINED and declared < 0.5 \
            and (best > declared + CONVENTION_MARGIN or cause == degrees and best > declared):
        out.append(f"{name}: the attitude explains {100 * max(declared, 0):.0f} % of the horizontal acceleration "
                   f"(a multi-rotor tilts where it accelerates), {100 * best:.0f} % if {cause.split(' look')[0]} "
                   f"were corrected: {cause}")
    elif declared > 0.5 and not 0.3 < k < 3.0:
        out.append(f"{name}: the tilt explains the horizontal acceleration only scaled by {k:.3g}: roll and pitch in "
                   "degrees, not radians?" if k < 0.3 else
                   f"{name}: the tilt explains the horizontal acceleration only scaled by {k:.3g}: velocity in "
                   "another unit than m/s?")
    return out


def camera_warnings(camera, name: str = "camera.yaml") -> list[str]:
    """camera.yaml values within the format's bounds that no real camera has."""
    out = []
    fx = float(camera.K[0, 0])
    if camera.pixel_sigma is not None and camera.pixel_sigma < MIN_PIXEL_SIGMA:
        out.append(f"{name}: pixel_sigma = {camera.pixel_sigma:g} px is below what any corner detector reaches "
                   f"({MIN_PIXEL_SIGMA:g} px): state the calibration's reprojection RMS; with it the landmark "
                   "factors outweigh everything and the solution's sigmas are meaningless")
    if abs(float(camera.K[0, 1])) > MAX_SKEW_PER_FX * fx:
        out.append(f"{name}: skew K[0][1] = {camera.K[0, 1]:g} px is {abs(camera.K[0, 1]) / fx:.2g} x fx: real "
                   "sensors have none (0); K's first row mistyped?")
    if camera.distortion_model == "plumb_bob":
        d = np.asarray(camera.dist, float)
        if np.any(np.abs(d) > MAX_PLUMB_BOB_COEFFICIENT):
            i = int(np.argmax(np.abs(d)))
            out.append(f"{name}: dist[{i}] = {d[i]:g}: no calibrated lens has a coefficient beyond "
                       f"+-{MAX_PLUMB_BOB_COEFFICIENT:g}; the coefficients of another model or order?")
    return out


def landmark_warnings(landmarks, name: str = "landmarks.yaml") -> list[str]:
    """Landmarks that cannot localise anything: all at one point."""
    p = np.array([m.position for m in landmarks.landmarks], float)
    if len(p) > 1 and float(np.max(np.ptp(p[:, :2], axis=0))) < landmarks.square_size:
        return [f"{name}: all {len(p)} landmarks lie within one square ({landmarks.square_size:g} m) of each other: "
                "positions not filled in (all zero?); the map cannot place a camera between them"]
    return []


def flight_warnings(flight) -> list[str]:
    """Every check of the module that needs no solve (``fgloc check`` prints them)."""
    from pathlib import Path

    from fgloc.flight.folder import flight_paths
    paths = flight_paths(flight.root, flight.meta)
    tel_name = Path(flight.telemetry.source).name
    return (camera_warnings(flight.camera, paths["camera"].name)
            + landmark_warnings(flight.landmarks, paths["landmarks"].name)
            + telemetry_warnings(flight.telemetry, tel_name))


# --------------------------------------------------------------------------- after a solve
def prior_warnings(calibration: dict, priors: dict, names: dict[str, tuple[str, ...]] | None = None) -> list[str]:
    """Each calibrated constant more than :data:`PRIOR_SIGMAS` prior sigmas from its prior mean.

    ``calibration``: the solution's constants (summary.json ``calibration``: scalars, vectors,
    or the lens as a {name: value} mapping); ``priors``: name -> (mean, sigma) arrays;
    ``names``: component labels per constant (e.g. the lens's fx, fy, ...)."""
    out = []
    for name, (mean, sigma) in priors.items():
        if name not in calibration:
            continue
        value = calibration[name]
        labels = (names or {}).get(name)
        if isinstance(value, dict):
            labels = tuple(value)
            value = [value[k] for k in labels]
        value = np.atleast_1d(np.asarray(value, float))
        mean, sigma = np.atleast_1d(np.asarray(mean, float)), np.atleast_1d(np.asarray(sigma, float))
        if value.shape != mean.shape or sigma.shape != mean.shape:
            continue
        z = np.abs(value - mean) / np.where(sigma > 0, sigma, np.nan)
        for i in np.flatnonzero(z > PRIOR_SIGMAS):
            label = labels[i] if labels and i < len(labels) else (_AXES[i] if name == "camera_misalignment" else "")
            cause = CAUSES.get(name, "a mistake in the flight's files")
            cause = cause[i] if isinstance(cause, tuple) else cause
            unit = " deg" if name in ("camera_misalignment", "landmark_alignment_angle") else ""
            scale = 180 / np.pi if unit else 1.0
            out.append(f"{name}{' ' + label if label else ''} = {value[i] * scale:.4g}{unit} is {z[i]:.0f} sigma from "
                       f"its prior {mean[i] * scale:.4g} +- {sigma[i] * scale:.3g}{unit}: likely {cause}")
    return out


def altitude_warnings(t, z_L, telemetry, time_offset: float = 0.0, min_climb: float = 0.3,
                      tolerance: float = 0.05) -> list[str]:
    """The estimated altitude against the integral of the telemetry's vertical velocity: a
    lens focal length wrong by some per cent scales every altitude by as much (a flat map
    cannot tell fx from height), the velocity integral does not.  Judged when the flight
    climbs or descends by ``min_climb`` m or more; warned beyond ``tolerance`` (fraction)."""
    t = np.asarray(t, float)
    z = np.asarray(z_L, float)
    ok = np.isfinite(z)
    tt = np.asarray(telemetry.t, float)
    below = ok & (z < -BELOW_GROUND)
    if below.any():
        return [f"{int(below.sum())} of {int(ok.sum())} estimated positions lie below the landmarks' plane (lowest "
                f"z = {float(np.min(z[ok])):.3g} m): the image scale is off; camera.yaml fx / fy far too small "
                "(K calibrated at another image resolution?) or landmarks.yaml square_size wrong"]
    if ok.sum() < 5 or len(tt) < 5:
        return []
    up = -np.asarray(telemetry.v_ned, float)[:, 2]
    climb = np.concatenate([[0.0], np.cumsum(0.5 * (up[1:] + up[:-1]) * np.diff(tt))])
    t_tel = t[ok] + time_offset
    inside = (t_tel >= tt[0]) & (t_tel <= tt[-1])
    if inside.sum() < 5:
        return []
    h_vel = np.interp(t_tel[inside], tt, climb)
    h_est = z[ok][inside]
    if float(np.ptp(h_vel)) < min_climb:
        return []
    h_vel, h_est = h_vel - h_vel.mean(), h_est - h_est.mean()
    scale = float(np.sum(h_est * h_vel) / np.sum(h_vel * h_vel))
    if abs(scale - 1.0) > tolerance:
        return [f"the estimated altitude changes {scale:.3f} x as much as the telemetry's vertical velocity "
                f"integrates to ({100 * (scale - 1):+.0f} %): the image scale is off; camera.yaml fx / fy wrong by "
                "about as much (K calibrated at another image resolution?)"]
    return []
