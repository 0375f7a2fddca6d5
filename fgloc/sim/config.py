"""Simulator settings: the ``simulation:`` section of ``configs/thesis_sim.yaml``.

Frozen dataclasses built strictly by :func:`fgloc.config.from_mapping` (unknown keys are
rejected with the file and key named).  Every default equals the shipped thesis config; the
shipped YAML documents where each value comes from (thesis section or derivation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np

from fgloc.camera import check_lens
from fgloc.config import config_path, from_mapping, load_yaml, section_of
from fgloc.errors import ConfigError

#: The thesis camera mounting (spec section 1): downward camera, image-down pointing forward.
_THESIS_MOUNT = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))


@dataclass(frozen=True)
class LayoutConfig:
    """Where the landmarks lie (spec section 3).

    kind : ``thesis`` (staggered: id 2k at (0, k*spacing), id 2k+1 at (lateral_offset,
        (k + 0.5)*spacing)), ``sparse`` (the same staggered pattern at twice the spacing),
        ``grid`` (``grid_columns`` columns at ``spacing``, row-major ids) or ``file`` (a
        landmarks.yaml at ``path``).
    placement_error_sigma : 1-sigma of the true X/Y placement error, metres; the written map
        stays nominal, the truth carries the perturbed positions.
    placement_yaw_sigma : 1-sigma of the true yaw placement error, radians.
    """

    kind: Literal["thesis", "sparse", "grid", "file"] = "thesis"
    n_landmarks: int = 15
    spacing: float = 1.0
    lateral_offset: float = 1.0
    grid_columns: int = 3
    path: str | None = None
    square_size: float = 0.07
    squares: tuple[int, int] = (4, 5)
    id_bits: int = 4
    placement_error_sigma: float = 0.0
    placement_yaw_sigma: float = 0.0


@dataclass(frozen=True)
class TrajectoryConfig:
    """The flown path (thesis section 6.4).

    kind : ``snake`` (climb, then a weave along +Y_L over the layout, heading following the
        velocity), ``lawnmower`` (parallel legs along Y_L, fixed heading), ``hover`` (climb
        and hold over the layout centre with a small circular drift), ``cross`` (a leg along
        Y_L and a leg along X_L through the layout's centre, fixed heading).
    altitude : cruise height of the body origin above the landmark plane, metres.
    speed : cruise ground speed, m/s.  amplitude / wavelength : the snake's lateral weave
        (metres), in along-track metres.  start_altitude : height at t = 0 (on the ground
        the camera sits a little above the plane).  climb_time, accel_time : durations of the
        climb and of the speed ramps, seconds.  margin : how far before the first and past
        the last landmark the cruise starts and ends, metres.  tail_time : hover after the
        cruise, seconds.  lane_spacing : lawnmower leg spacing, metres.  hover_time,
        hover_radius : hover duration (s) and drift radius (m).
    """

    kind: Literal["snake", "lawnmower", "hover", "cross"] = "snake"
    altitude: float = 3.0
    start_altitude: float = 0.3
    speed: float = 0.5
    amplitude: float = 0.5
    wavelength: float = 5.0
    climb_time: float = 8.0
    accel_time: float = 3.0
    margin: float = 1.5
    tail_time: float = 3.0
    lane_spacing: float = 1.0
    hover_time: float = 20.0
    hover_radius: float = 0.2


@dataclass(frozen=True)
class CameraConfig:
    """The Raspicam v1.3 (thesis section 3.3.3) as a pinhole camera with OpenCV distortion.

    ``f_px = focal_length_mm / pixel_size_um * 1000 * resolution_scale`` (3.6 mm / 1.4 um =
    2571.4 px); the image is ``image_size * resolution_scale`` (same field of view).  ``dist`` is k1, k2, p1, p2, k3
    for ``distortion_model: plumb_bob``, k1..k4 for ``equidistant`` (a fisheye, spec v2).
    """

    image_size: tuple[int, int] = (2592, 1944)
    focal_length_mm: float = 3.6
    pixel_size_um: float = 1.4
    resolution_scale: float = 1.0
    dist: tuple[float, ...] = (-0.03, 0.02, 0.0, 0.0, 0.0)
    R_body_camera: tuple[tuple[float, float, float], tuple[float, float, float],
                         tuple[float, float, float]] = _THESIS_MOUNT
    t_body_camera: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distortion_model: str = "plumb_bob"

    @property
    def size_px(self) -> tuple[int, int]:
        """(width, height) in pixels after ``resolution_scale``."""
        return (int(round(self.image_size[0] * self.resolution_scale)),
                int(round(self.image_size[1] * self.resolution_scale)))

    @property
    def f_px(self) -> float:
        return self.focal_length_mm / self.pixel_size_um * 1000.0 * self.resolution_scale

    @property
    def K(self) -> np.ndarray:
        """Principal point at the full-resolution image centre (W/2, H/2) — the spec's
        example — carried to the scaled image with OpenCV's pixel-centre convention
        (``u' = s (u + 0.5) - 0.5``, as :func:`fgloc.vision.render.scale_camera` does)."""
        s = self.resolution_scale
        cx = s * (self.image_size[0] / 2.0 + 0.5) - 0.5
        cy = s * (self.image_size[1] / 2.0 + 0.5) - 0.5
        return np.array([[self.f_px, 0.0, cx], [0.0, self.f_px, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class TelemetryConfig:
    """The autopilot's telemetry: NED velocity and FRD-in-NED attitude with white Gaussian
    noise (thesis section 4.2.1), at its own rate; its first sample ``start_offset`` seconds
    before the first frame (so samples are not aligned with frames)."""

    rate: float = 10.0
    start_offset: float = 0.437
    velocity_sigma: tuple[float, float, float] = (0.05, 0.05, 0.05)        # N, E, D, m/s
    attitude_sigma: tuple[float, float, float] = (0.00415, 0.00503, 0.00328)  # roll, pitch, yaw, rad


@dataclass(frozen=True)
class DetectionConfig:
    """How a landmark measurement is made (thesis section 5.3).

    pixel_sigma : 1-sigma of the Gaussian noise on each corner coordinate, pixels of the
        simulated image (constant in pixels whatever the resolution, thesis section 3.3.3).
    pnp_method : ``iterative`` (IPPE start refined by Levenberg-Marquardt, the maximum
        likelihood pose under Gaussian pixel noise) or ``ippe`` (planar closed form only).
    min_depth : the sheet must lie at least this far in front of the camera, metres.
    border_px : the sheet's outline must lie this many pixels inside the image.
    """

    pixel_sigma: float = 0.0465
    pnp_method: Literal["iterative", "ippe"] = "iterative"
    min_depth: float = 0.1
    border_px: float = 0.0


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulator needs (the ``simulation:`` section).

    frame_rate : camera frames per second.  duration : seconds of flight to record; None
    records the trajectory's own length (a longer duration hovers at the end point, a shorter
    one cuts the flight).  o_la : the true landmark alignment angle, rad.  time_offset :
    camera - telemetry clock offset, s.
    """

    frame_rate: float = 5.0
    duration: float | None = None
    o_la: float = 0.3
    time_offset: float = 0.0
    name: str = "thesis-sim"
    layout: LayoutConfig = field(default_factory=LayoutConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)

    def replace(self, **changes) -> "SimConfig":
        """A copy with fields changed; nested sections by ``section__field=value``
        (e.g. ``detection__pixel_sigma=0.0``)."""
        top, nested = {}, {}
        for key, value in changes.items():
            if "__" in key:
                sec, name = key.split("__", 1)
                nested.setdefault(sec, {})[name] = value
            else:
                top[key] = value
        for sec, kv in nested.items():
            top[sec] = replace(getattr(self, sec), **kv)
        return replace(self, **top)


def validate_sim_config(cfg: SimConfig, where: str = "simulation") -> SimConfig:
    """Range checks beyond types; raises :class:`ConfigError` naming the key."""
    checks = [
        ("frame_rate", cfg.frame_rate > 0, "a positive rate in Hz"),
        ("duration", cfg.duration is None or cfg.duration > 0, "seconds > 0 (or null)"),
        ("telemetry.rate", cfg.telemetry.rate > 0, "a positive rate in Hz"),
        ("telemetry.start_offset", cfg.telemetry.start_offset >= 0, "seconds >= 0"),
        ("telemetry.velocity_sigma", min(cfg.telemetry.velocity_sigma) >= 0, "sigmas >= 0"),
        ("telemetry.attitude_sigma", min(cfg.telemetry.attitude_sigma) >= 0, "sigmas >= 0"),
        ("detection.pixel_sigma", cfg.detection.pixel_sigma >= 0, "a sigma >= 0"),
        ("detection.min_depth", cfg.detection.min_depth > 0, "metres > 0"),
        ("camera.resolution_scale", cfg.camera.resolution_scale > 0, "a positive scale"),
        ("camera.focal_length_mm", cfg.camera.focal_length_mm > 0, "millimetres > 0"),
        ("camera.pixel_size_um", cfg.camera.pixel_size_um > 0, "micrometres > 0"),
        ("layout.n_landmarks", cfg.layout.n_landmarks >= 1, "at least 1"),
        ("layout.n_landmarks", cfg.layout.n_landmarks <= 2 ** cfg.layout.id_bits,
         f"at most 2**id_bits = {2 ** cfg.layout.id_bits}"),
        ("layout.spacing", cfg.layout.spacing > 0, "metres > 0"),
        ("layout.grid_columns", cfg.layout.grid_columns >= 1, "at least 1"),
        ("layout.placement_error_sigma", cfg.layout.placement_error_sigma >= 0, "a sigma >= 0"),
        ("layout.placement_yaw_sigma", cfg.layout.placement_yaw_sigma >= 0, "a sigma >= 0"),
        ("layout.path", cfg.layout.kind != "file" or bool(cfg.layout.path), "a landmarks.yaml path when kind is file"),
        ("trajectory.altitude", cfg.trajectory.altitude > cfg.trajectory.start_altitude >= 0,
         "altitude > start_altitude >= 0"),
        ("trajectory.speed", cfg.trajectory.speed > 0, "m/s > 0"),
        ("trajectory.climb_time", cfg.trajectory.climb_time > 0, "seconds > 0"),
        ("trajectory.accel_time", cfg.trajectory.accel_time > 0, "seconds > 0"),
        ("trajectory.wavelength", cfg.trajectory.wavelength > 0, "metres > 0"),
        ("trajectory.tail_time", cfg.trajectory.tail_time >= 0, "seconds >= 0"),
        ("trajectory.hover_time", cfg.trajectory.hover_time > 0, "seconds > 0"),
        ("trajectory.lane_spacing", cfg.trajectory.lane_spacing > 0, "metres > 0"),
    ]
    for key, ok, expected in checks:
        if not ok:
            raise ConfigError(f"{where}.{key}: expected {expected}")
    if not math.isclose(float(np.linalg.det(np.asarray(cfg.camera.R_body_camera))), 1.0, abs_tol=1e-6):
        raise ConfigError(f"{where}.camera.R_body_camera: expected a rotation matrix (det +1)")
    try:
        check_lens(cfg.camera.dist, cfg.camera.distortion_model)
    except ValueError as e:
        raise ConfigError(f"{where}.camera.{e}") from None
    return cfg


def sim_config_from_mapping(data: dict, where: str = "simulation", base_dir: Path | None = None) -> SimConfig:
    """Build and validate a :class:`SimConfig` from the ``simulation:`` mapping.  A relative
    ``layout.path`` is resolved against ``base_dir`` (the config file's folder)."""
    cfg = validate_sim_config(from_mapping(SimConfig, data, where), where)
    if cfg.layout.path and base_dir is not None and not Path(cfg.layout.path).is_absolute():
        cfg = cfg.replace(layout__path=str((base_dir / cfg.layout.path).resolve()))
    return cfg


def load_sim_config(path: str | Path | None = None) -> SimConfig:
    """The ``simulation:`` section of a YAML config (default: the bundled thesis_sim.yaml)."""
    path = config_path(path if path is not None else "thesis_sim.yaml")
    data = load_yaml(path)
    section = section_of(data, "simulation", path)     # unknown top-level sections are errors
    return sim_config_from_mapping(section, f"{path}: simulation", path.parent)
