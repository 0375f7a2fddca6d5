"""The world a simulated flight happens in: the error sources of a real flight.

A :class:`World` names every way a real flight differs from what its files declare — the
camera-telemetry clock offset, the GPS velocity latency, landmark placement errors, the camera
mount's misalignment, the autopilot's attitude bias (constant, optionally drifting), the
rolling shutter, the exposure (motion blur), the lens calibration's own error, the corner
noise, the gyro noise of the body rates and a reference (RTK) receiver's noise.  Each is a
named value; 0 (or null) switches it off, and the ideal world switches every one off.

Worlds are YAML files with one ``world:`` section (``configs/world_ideal.yaml``,
``configs/world_real.yaml`` or a user's file of the same format), read strictly by
:func:`load_world` (unknown keys and bad values are one error naming the file and key).

Every random draw comes from the simulation seed; :func:`draw_world` gives each source its own
child stream of :class:`numpy.random.SeedSequence`, so switching one source off leaves the
draws of the others unchanged.  Rotations: ``Exp``/``Log`` of SO(3) (rotation vectors, rad).
Only numpy here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from fgloc.frames import so3_exp, so3_log   # noqa: F401 (the rotations of this module's sources)
from fgloc.config import config_dir, config_path, from_mapping, load_yaml
from fgloc.errors import ConfigError

#: The worlds shipped in configs/ (``world_<name>.yaml``).
BUNDLED_WORLDS = ("ideal", "real")


def effective_misalignment(R_body_camera, mount_error, attitude_bias) -> np.ndarray:
    """The one rotation (spec section 5) that absorbs a mount error and an attitude bias.

    With the autopilot reporting ``R_L_B_rep = R_L_B_true Exp(beta)`` and the camera truly
    mounted at ``R_bc Exp(mu)``, the camera's true orientation is
    ``R_L_B_rep Exp(-beta) R_bc Exp(mu) = R_L_B_rep R_bc Exp(m)`` with
    ``m = Log(Exp(-R_bc^T beta) Exp(mu))`` (``R^T Exp(x) R = Exp(R^T x)``).  Returns m (3,), rad.
    """
    R_bc = np.asarray(R_body_camera, float)
    beta = np.asarray(attitude_bias, float)
    return so3_log(so3_exp(-R_bc.T @ beta) @ so3_exp(np.asarray(mount_error, float)))


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class LensError:
    """How far the true lens lies from camera.yaml's calibration (1-sigma of each value).

    K_sigma : fx, fy, cx, cy, pixels of the full-resolution image.  dist_sigma : k1, k2, p1, p2, k3 (OpenCV plumb_bob).
    """

    K_sigma: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    dist_sigma: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ReferenceNoise:
    """A reference receiver's error on groundtruth_rtk.csv, per L axis x, y, z (metres).

    sigma : white (frame-to-frame independent) 1-sigma.  correlated_sigma : 1-sigma of a slow
    first-order Gauss-Markov component with time constant ``correlation_time`` (s).
    """

    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    correlated_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    correlation_time: float = 30.0


@dataclass(frozen=True)
class World:
    """Every error source of a simulated flight (``world:`` section of a world file).

    time_offset : s, the true camera-telemetry clock offset (a frame stamped t is taken at
        telemetry time t + time_offset); flight.yaml does not declare it.
    velocity_latency : s, telemetry velocity late relative to the attitude:
        v_reported(t) = v_true(t - velocity_latency).
    placement_sigma : m, 1-sigma X/Y placement error of each sheet; placement_yaw_sigma : rad.
        landmarks.yaml gets ``placement_sigma`` of the same size.
    mount_error : rad, |mu| of the camera mount's misalignment R_bc_true = R_bc Exp(mu)
        (direction drawn uniformly per seed).
    attitude_bias_sigma : rad, 1-sigma per body axis of the constant autopilot attitude bias
        beta: R_L_B_reported = R_L_B_true Exp(beta) (FLU body).
    attitude_drift_sigma : rad/sqrt(s), random-walk drift of beta per axis.
    attitude_drift_amplitude : rad, per-axis amplitude of a sinusoidal drift of beta
        (random phase) with period ``attitude_drift_period`` (s).
    readout_time : s, rolling-shutter readout (row 0 to the last row); camera.yaml states it.
    exposure_time : s or null; camera.yaml states it.  The renderer integrates the image over
        the exposure, centred on each row's time; in the detections-only simulation a
        centred exposure moves no corner (its blur is symmetric), so it adds nothing there —
        the corner noise measured on blurred renders covers its jitter.
    lens : the true lens minus camera.yaml's (:class:`LensError`).
    pixel_sigma : px, corner noise (1 sigma per coordinate); null keeps the simulation
        config's ``detection.pixel_sigma``.
    declared_pixel_sigma : px, what camera.yaml's ``pixel_sigma`` states (a user writes the
        reprojection RMS of the camera's calibration, which holds the lens model's own error
        as well as the corners' noise); null: ``pixel_sigma``.
    gyro_sigma : rad/s, white noise of the body rates p, q, r in telemetry.csv; null writes
        no rate columns (a v1 telemetry.csv).
    reference : groundtruth_rtk.csv's noise (:class:`ReferenceNoise`); null writes no file.
    """

    name: str = "ideal"
    time_offset: float = 0.0
    velocity_latency: float = 0.0
    placement_sigma: float = 0.0
    placement_yaw_sigma: float = 0.0
    mount_error: float = 0.0
    attitude_bias_sigma: float = 0.0
    attitude_drift_sigma: float = 0.0
    attitude_drift_amplitude: float = 0.0
    attitude_drift_period: float = 120.0
    readout_time: float = 0.0
    exposure_time: float | None = None
    lens: LensError = field(default_factory=LensError)
    pixel_sigma: float | None = None
    declared_pixel_sigma: float | None = None
    gyro_sigma: float | None = None
    reference: ReferenceNoise | None = None

    def without(self, *names: str) -> "World":
        """A copy with the named sources switched off (their ideal value)."""
        ideal = World()
        return replace(self, **{n: getattr(ideal, n) for n in names})

    def only(self, *names: str) -> "World":
        """A copy of the ideal world with only the named sources of this one (name kept)."""
        return replace(World(name=self.name), **{n: getattr(self, n) for n in names})

    @property
    def is_ideal(self) -> bool:
        """True when every source is off (the simulator's output is then the ideal flight)."""
        return all(getattr(self, f.name) == getattr(World(), f.name) for f in fields(self) if f.name != "name")


#: The error sources (every field but ``name``), for loops over "one source at a time".
SOURCES = tuple(f.name for f in fields(World) if f.name != "name")


def validate_world(world: World, where: str = "world") -> World:
    """Range checks beyond types; raises :class:`ConfigError` naming the key."""
    nonneg = ["velocity_latency", "placement_sigma", "placement_yaw_sigma", "mount_error",
              "attitude_bias_sigma", "attitude_drift_sigma", "attitude_drift_amplitude", "readout_time"]
    for key in nonneg:
        if getattr(world, key) < 0:
            raise ConfigError(f"{where}.{key}: expected a value >= 0 (0 switches it off), got {getattr(world, key)!r}")
    if not world.attitude_drift_period > 0:
        raise ConfigError(f"{where}.attitude_drift_period: expected seconds > 0, got {world.attitude_drift_period!r}")
    if world.mount_error >= math.pi / 2:
        raise ConfigError(f"{where}.mount_error: expected a small angle in radians, got {world.mount_error!r}")
    for key in ("exposure_time", "pixel_sigma", "declared_pixel_sigma", "gyro_sigma"):
        v = getattr(world, key)
        if v is not None and v < 0:
            raise ConfigError(f"{where}.{key}: expected a value >= 0 (or null), got {v!r}")
    for key in ("K_sigma", "dist_sigma"):
        if min(getattr(world.lens, key)) < 0:
            raise ConfigError(f"{where}.lens.{key}: expected sigmas >= 0, got {list(getattr(world.lens, key))}")
    if world.reference is not None:
        ref = world.reference
        for key in ("sigma", "correlated_sigma"):
            if min(getattr(ref, key)) < 0:
                raise ConfigError(f"{where}.reference.{key}: expected sigmas >= 0, got {list(getattr(ref, key))}")
        if not ref.correlation_time > 0:
            raise ConfigError(f"{where}.reference.correlation_time: expected seconds > 0, got {ref.correlation_time!r}")
    return world


def world_from_mapping(data: dict, where: str = "world") -> World:
    """Build and validate a :class:`World` from a ``world:`` mapping."""
    return validate_world(from_mapping(World, data, where), where)


def world_path(name_or_path: str | Path) -> Path:
    """The file of a world: a bundled name (``ideal``, ``real``) or a path to a world file."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if str(name_or_path) in BUNDLED_WORLDS:
        return config_dir() / f"world_{name_or_path}.yaml"
    if p.suffix in (".yaml", ".yml") or p.parent != Path("."):
        raise ConfigError(f"{name_or_path}: no such world file")
    return config_path(f"world_{name_or_path}.yaml")


def load_world(name_or_path: str | Path | None = "ideal") -> World:
    """A world by bundled name (``ideal`` | ``real``) or from a YAML file with a ``world:``
    section; None is the ideal world."""
    if name_or_path is None:
        return World()
    path = world_path(name_or_path)
    data = load_yaml(path)
    unknown = sorted(set(data) - {"world"})
    if unknown:
        raise ConfigError(f"{path}: unknown key '{unknown[0]}' (expected one section: world)")
    section = dict(data.get("world") or {})
    section.setdefault("name", path.stem)                   # a user's world is named after its file
    return world_from_mapping(section, f"{path}: world")


# --------------------------------------------------------------------------- draws
#: The order of the world's child streams (appending a source keeps the others' draws).
STREAMS = ("mount", "attitude_bias", "attitude_drift", "lens", "gyro", "reference")


@dataclass(frozen=True)
class WorldDraw:
    """The random constants of one world and seed.

    mount_error (3,) rad: mu, R_bc_true = R_bc Exp(mu).  attitude_bias (3,) rad: beta.
    K_true (3, 3), dist_true (5,): the true lens.  rngs : {stream: Generator} for the draws
    made later (drift, gyro noise, reference noise).
    """

    mount_error: np.ndarray
    attitude_bias: np.ndarray
    K_true: np.ndarray
    dist_true: np.ndarray
    rngs: dict


def world_streams(root: np.random.Generator) -> dict:
    """{stream: Generator}: independent children of the simulation's root generator,
    spawned after the simulator's own three (placement, telemetry, pixels)."""
    return dict(zip(STREAMS, root.spawn(len(STREAMS))))


def draw_world(world: World, K, dist, rngs: dict, pixel_scale: float = 1.0) -> WorldDraw:
    """Draw the world's constants from its streams (each source from its own stream).
    ``pixel_scale`` carries the lens's K sigmas (full-resolution pixels) to a camera
    simulated at another resolution (``camera.resolution_scale``)."""
    g = rngs["mount"]
    axis = g.normal(size=3)
    axis /= np.linalg.norm(axis)
    mu = world.mount_error * axis                        # |mu| = mount_error, uniform direction
    beta = world.attitude_bias_sigma * rngs["attitude_bias"].normal(size=3)
    g = rngs["lens"]
    dK = g.normal(size=4) * np.asarray(world.lens.K_sigma, float) * pixel_scale
    dd = g.normal(size=5) * np.asarray(world.lens.dist_sigma, float)
    K_true = np.array(K, float).copy()
    K_true[0, 0] += dK[0]
    K_true[1, 1] += dK[1]
    K_true[0, 2] += dK[2]
    K_true[1, 2] += dK[3]
    d = np.asarray(dist, float).ravel()                   # plumb_bob (5 or more) or equidistant (4)
    dd = dd[:len(d)] if len(d) < 5 else np.r_[dd, np.zeros(len(d) - 5)]
    return WorldDraw(mount_error=mu, attitude_bias=beta, K_true=K_true, dist_true=d + dd, rngs=rngs)


def attitude_error(world: World, beta, t, rng) -> np.ndarray:
    """(n, 3) rotation vectors (rad, FLU body) of the autopilot's attitude error at times
    ``t`` (n,): the constant ``beta`` plus the configured drift (random walk from the first
    sample, sinusoid with a random phase per axis)."""
    t = np.asarray(t, float)
    err = np.tile(np.asarray(beta, float), (len(t), 1))
    steps = rng.normal(size=(len(t), 3))
    phase = rng.uniform(0.0, 2.0 * np.pi, 3)
    if world.attitude_drift_sigma > 0 and len(t) > 1:
        dt = np.diff(t, prepend=t[0])[:, None]
        err += np.cumsum(steps * world.attitude_drift_sigma * np.sqrt(dt), axis=0)
    if world.attitude_drift_amplitude > 0:
        err += world.attitude_drift_amplitude * np.sin(2.0 * np.pi * t[:, None] / world.attitude_drift_period + phase)
    return err


def reference_noise(ref: ReferenceNoise, t, rng) -> np.ndarray:
    """(n, 3) reference-receiver position errors at times ``t`` (n,), metres: white
    N(0, sigma^2) plus a stationary first-order Gauss-Markov process (exact discretisation,
    ``x_k = a x_{k-1} + sqrt(1 - a^2) s w_k``, a = exp(-dt / tau))."""
    t = np.asarray(t, float)
    n = len(t)
    white = rng.normal(size=(n, 3)) * np.asarray(ref.sigma, float)
    w = rng.normal(size=(n, 3))
    s = np.asarray(ref.correlated_sigma, float)
    slow = np.zeros((n, 3))
    if n:
        slow[0] = s * w[0]
    for k in range(1, n):
        a = math.exp(-(t[k] - t[k - 1]) / ref.correlation_time)
        slow[k] = a * slow[k - 1] + math.sqrt(1.0 - a * a) * s * w[k]
    return white + slow
