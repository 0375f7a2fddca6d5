"""Smoother settings: the ``smoother:`` section of ``configs/smoother.yaml`` as frozen dataclasses.

Defaults here equal the shipped config (a test checks it); :func:`load_smoother_config`
rejects unknown keys and wrong types with the file and key named (``fgloc.config``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from fgloc.config import config_path, load_section
from fgloc.errors import ConfigError


@dataclass(frozen=True)
class ThesisNoiseConfig:
    """``measurement: thesis`` noise (eq. 4.33-4.34): sigma_R^2 = C R^4, constant angle sigmas (rad)."""

    range_c: float = 1.5e-8
    azimuth_sigma: float = 1.05e-5
    elevation_sigma: float = 1.21e-5


@dataclass(frozen=True)
class MeasurementConfig:
    """How landmark detections enter the graph.

    model : ``thesis`` (diagonal RAE, eq. 4.33-4.34), ``propagated`` (corner pixel noise
        through PnP into a full 3x3 RAE covariance), ``corners`` (12 reprojection residuals
        per detection: the information limit, and the only one that places each corner at
        its own row's time and can refine the lens) or ``auto`` (corners when detections.csv
        has the corner columns, else propagated).
    pixel_sigma : corner noise (px, 1 sigma) used when camera.yaml has no ``pixel_sigma``.
    """

    model: Literal["auto", "thesis", "propagated", "corners"] = "auto"
    pixel_sigma: float = 0.5
    thesis: ThesisNoiseConfig = field(default_factory=ThesisNoiseConfig)


@dataclass(frozen=True)
class RobustConfig:
    """Robust kernel on landmark factors and the chi-square gate.

    kernel : ``huber``, ``cauchy`` or ``none``; k : its threshold on the whitened residual norm
    of a 3-dof RAE factor (a measurement is *down-weighted* when its whitened norm exceeds the
    threshold at the solution); a d-dof factor (corners: 24) uses ``k sqrt(d / 3)``.
    gate_probability : chi-square quantile for rejection (dof = residual dimension);
    gate_iterations : re-solves after rejecting (batch); 0 disables the gate.
    """

    kernel: Literal["huber", "cauchy", "none"] = "cauchy"
    k: float = 3.0
    gate_probability: float = 0.9999
    gate_iterations: int = 2


@dataclass(frozen=True)
class MotionConfig:
    """Telemetry factors.

    velocity_sigma : m/s per L axis (X, Y, Z).  velocity_noise : ``interval`` - a
        velocity-between factor over delta seconds gets sigma = velocity_sigma * delta
        (eq. 4.17, the velocity error constant over the interval); ``samples`` - white noise
        on every telemetry sample, propagated through the trapezoid weights of the integral
        (sigma * sqrt(sum w_i^2)), and the attitude prior's covariance likewise scaled by the
        slerp weights.  Floored at ``min_position_sigma`` metres.
    attitude_sigma : radians, autopilot yaw, pitch, roll (1 sigma), mapped to the rotation
        tangent space at each frame's attitude.
    max_gap : longest telemetry gap (s) a factor may span; ``gap_policy`` ``error`` raises,
        ``inflate`` adds ``gap_velocity_sigma`` (m/s) times the gap to the position sigma
        and counts the frames.
    """

    velocity_sigma: tuple[float, float, float] = (0.05, 0.05, 0.05)
    velocity_noise: Literal["interval", "samples"] = "samples"
    attitude_sigma: tuple[float, float, float] = (0.00328, 0.00503, 0.00415)
    min_position_sigma: float = 1.0e-4
    max_gap: float = 1.0
    gap_policy: Literal["error", "inflate"] = "error"
    gap_velocity_sigma: float = 1.0


@dataclass(frozen=True)
class OlaConfig:
    """O_LA: one scalar variable with a weak prior at its initial value (from the data).

    prior_sigma : rad, when the initialisation found O_LA from the data (hundreds of times the
        posterior sigma on the thesis flight, so it does not bias the solution, but it keeps
        the fixed-lag smoother from wandering while only one landmark has been seen, when
        O_LA is unobservable).  unobserved_prior_sigma : rad, when it could not.
    """

    prior_sigma: float = 0.1
    unobserved_prior_sigma: float = 3.0


@dataclass(frozen=True)
class TimeOffsetConfig:
    """Camera - telemetry time offset (s, spec section 1) as a variable ``T(0)``.

    estimate : find it from scratch and refine it in the graph.  search_range : seconds
        either side of flight.yaml's ``time_offset`` the coarse search covers (vision attitude
        against telemetry attitude); search_step : its grid step, s.  prior_sigma : s, the
        prior around the coarse estimate in the graph.  rate_window : s either side over
        which the telemetry's body rate and velocity are averaged for the effect of a shift
        (the raw samples' noise would pose as motion).
    """

    estimate: bool = True
    search_range: float = 2.0
    search_step: float = 0.005
    prior_sigma: float = 0.05
    rate_window: float = 0.5


@dataclass(frozen=True)
class LatencyConfig:
    """GPS velocity latency apart from the attitude (s) as a variable ``D(0)``: the velocity
    factors integrate the telemetry velocity shifted by time offset + latency.  Off by
    default: shifting the integral of noisy samples moves it by their noise as much as by the
    motion, so on gentle flights the estimate follows the noise (the coarse search's velocity
    cue still starts it when switched on)."""

    estimate: bool = False
    prior_sigma: float = 0.1


@dataclass(frozen=True)
class MisalignmentConfig:
    """Camera misalignment ``M(0)`` (spec section 5): one rotation absorbing a mounting error
    and a constant attitude bias; ``prior_sigma`` rad per axis around the identity."""

    estimate: bool = True
    prior_sigma: float = 0.035


@dataclass(frozen=True)
class IntrinsicsConfig:
    """The lens as a variable ``K(0)`` (corners model, plumb_bob lens): [fx, fy, cx, cy] px and
    [k1, k2, p1, p2], priors of ``prior_sigma`` around camera.yaml's calibration.

    ``prior_sigma`` is the calibration's own uncertainty (``fgloc calibrate`` prints it), not a
    loose guard: the flight refines what it sees of the lens and the rest keeps the prior's
    uncertainty, which reaches the poses' covariances.  So the lens is never pinned by the
    observability check (a lens error is shared by every frame: left out of the model it is a
    bias the covariances cannot show)."""

    estimate: bool = True
    prior_sigma: tuple[float, float, float, float, float, float, float, float] = (
        0.5, 0.5, 1.0, 1.0, 0.001, 0.002, 0.0001, 0.0001)


@dataclass(frozen=True)
class RollingShutterConfig:
    """Rolling shutter (spec section 1) in the landmark factors, from camera.yaml
    ``readout_time``.  estimate_readout : make the readout a variable ``S(0)`` with a prior of
    ``readout_prior_sigma`` s around camera.yaml's value.  rae_row : the image row whose
    time an RAE point (corner 0 from PnP) takes: ``centroid`` (mean row of its corners) or
    ``corner0``.  interpolation : the polynomial the pose follows over a row's delay, through
    frame k and its neighbours' estimated poses: ``quartic`` (k-2, k-1, k+1, k+2), ``cubic``
    (k-1, k+1, k+2) or ``quadratic`` (k-1, k+1).  body_rate : what turns the pose over a row's delay: ``poses`` (that
    polynomial in the rotations; more accurate than a logged gyro), ``telemetry`` (its ``p, q,
    r``) or ``auto`` (the telemetry's when it has them)."""

    model: bool = True
    estimate_readout: bool = False
    readout_prior_sigma: float = 0.01
    rae_row: Literal["centroid", "corner0"] = "centroid"
    interpolation: Literal["quartic", "cubic", "quadratic"] = "quartic"
    body_rate: Literal["auto", "telemetry", "poses"] = "poses"


@dataclass(frozen=True)
class CalibrationConfig:
    """The constants of a real flight, estimated from the flight itself.

    enabled : false gives the uncalibrated smoother (declared offset, nominal mounting,
        global shutter, the map as given unless ``refinement.enabled`` is true).
    observability : a constant whose posterior sigma is above this share of its prior sigma
        was not observed by the flight: it stays at its prior and a warning names it.
    """

    enabled: bool = True
    time_offset: TimeOffsetConfig = field(default_factory=TimeOffsetConfig)
    velocity_latency: LatencyConfig = field(default_factory=LatencyConfig)
    misalignment: MisalignmentConfig = field(default_factory=MisalignmentConfig)
    intrinsics: IntrinsicsConfig = field(default_factory=IntrinsicsConfig)
    rolling_shutter: RollingShutterConfig = field(default_factory=RollingShutterConfig)
    observability: float = 0.5


@dataclass(frozen=True)
class RefinementConfig:
    """Landmarks as variables with priors of ``placement_sigma`` (landmarks.yaml, else this).

    enabled : ``auto`` - whenever calibration is on and landmarks.yaml gives a
    ``placement_sigma``; ``true`` / ``false`` - always / never.  yaw_sigma : rad, the prior
    of each sheet's yaw (corners model: a sheet turned about its corner 0 moves its corners)."""

    enabled: bool | Literal["auto"] = "auto"
    placement_sigma: float = 0.005
    yaw_sigma: float = 0.01


@dataclass(frozen=True)
class FixedLagConfig:
    """``gtsam.IncrementalFixedLagSmoother`` settings; ``lag`` in seconds.

    first_pose_sigma : metres / radians of the weak prior on the first pose (its initial value).
    gate_prediction_sigma, gate_prediction_rotation_sigma : metres, radians: uncertainty of
        the predicted pose used to gate a new frame's detections before insertion (the
        telemetry attitude's own error is a few mrad).
    interpolation : the rolling shutter's interpolation in the window (see
        :class:`RollingShutterConfig`; ``quadratic``: a frame's detections go in one frame
        late, with the smallest cliques).
    calibration : how the constants of an earlier (batch) run enter: ``prior`` - variables
        whose priors are that run's posteriors, so their uncertainty reaches the poses'
        covariances; ``fixed`` - held at its values.
    """

    lag: float = 2.0
    relinearize_threshold: float = 0.001
    relinearize_skip: int = 1
    first_pose_sigma: float = 10.0
    gate_prediction_sigma: float = 0.05
    gate_prediction_rotation_sigma: float = 0.01
    interpolation: Literal["quartic", "cubic", "quadratic"] = "quadratic"
    calibration: Literal["prior", "fixed"] = "prior"


@dataclass(frozen=True)
class OptimizerConfig:
    """Levenberg-Marquardt (batch), GTSAM's algorithm either way.

    backend : ``python`` - the LM loop driven from Python over vectorised residuals
        (``smoother.levenberg_marquardt``, the faster one) or ``gtsam`` -
        ``gtsam.LevenbergMarquardtOptimizer`` calling every factor itself; same solution.
    max_iterations, relative_error_tol, absolute_error_tol : ``gtsam.checkConvergence`` on the
        cost before and after each iteration.  lambda_initial, lambda_factor,
        lambda_upper_bound : damping ``lambda I``, multiplied by the factor after a rejected
        step and divided after an accepted one; at the upper bound LM gives up.
    """

    backend: Literal["python", "gtsam"] = "python"
    max_iterations: int = 100
    relative_error_tol: float = 1.0e-4
    absolute_error_tol: float = 1.0e-6
    lambda_initial: float = 1.0e-5
    lambda_factor: float = 10.0
    lambda_upper_bound: float = 1.0e5


@dataclass(frozen=True)
class InitialisationConfig:
    """Initial values from the data (never from truth).

    cluster_radius : metres; per-detection position hypotheses of one frame closer than this
        agree.  window : seconds of neighbouring frames whose dead-reckoned offsets vote.
    ola_grid_step : radians of the O_LA grid search (refined afterwards).
    pair_window : seconds; detections of different landmarks this close in time are paired
        in the O_LA search; max_pairs : at most this many pairs (a fixed-seed random subset).
    vision_max_detections : at most this many detections (evenly spread) solve PnP for the
        vision-yaw O_LA when no pair can see it.
    reidentify : a detection whose landmark, seen from its frame's initial position, lies
        within ``cluster_radius`` of exactly one other landmark takes that id (a misread id
        circle; :func:`fgloc.graph.initialise.reidentify`).
    fallback_neighbours : a frame with no detection within ``window`` takes its consensus from
        the detections nearest in time: this many on each side of the nearest one (count).
    """

    cluster_radius: float = 0.25
    window: float = 3.0
    ola_grid_step: float = 0.02
    pair_window: float = 1.0
    max_pairs: int = 20000
    vision_max_detections: int = 200
    fallback_neighbours: int = 5
    reidentify: bool = True


@dataclass(frozen=True)
class SmootherConfig:
    measurement: MeasurementConfig = field(default_factory=MeasurementConfig)
    robust: RobustConfig = field(default_factory=RobustConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    o_la: OlaConfig = field(default_factory=OlaConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    refinement: RefinementConfig = field(default_factory=RefinementConfig)
    fixed_lag: FixedLagConfig = field(default_factory=FixedLagConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    initialisation: InitialisationConfig = field(default_factory=InitialisationConfig)

    def without_calibration(self) -> "SmootherConfig":
        """The same settings with calibration off (``fgloc smooth --no-calibration``)."""
        return replace(self, calibration=replace(self.calibration, enabled=False))

    def __post_init__(self):
        checks = [
            (self.measurement.pixel_sigma > 0, "measurement.pixel_sigma must be > 0"),
            (self.robust.k > 0, "robust.k must be > 0"),
            (0.5 < self.robust.gate_probability < 1.0, "robust.gate_probability must lie in (0.5, 1)"),
            (self.robust.gate_iterations >= 0, "robust.gate_iterations must be >= 0"),
            (all(s > 0 for s in self.motion.velocity_sigma), "motion.velocity_sigma must be > 0"),
            (all(s > 0 for s in self.motion.attitude_sigma), "motion.attitude_sigma must be > 0"),
            (self.motion.max_gap > 0, "motion.max_gap must be > 0"),
            (self.o_la.prior_sigma > 0, "o_la.prior_sigma must be > 0"),
            (self.o_la.unobserved_prior_sigma > 0, "o_la.unobserved_prior_sigma must be > 0"),
            (self.calibration.time_offset.prior_sigma > 0, "calibration.time_offset.prior_sigma must be > 0"),
            (self.calibration.time_offset.search_range >= 0, "calibration.time_offset.search_range must be >= 0"),
            (self.calibration.time_offset.search_step > 0, "calibration.time_offset.search_step must be > 0"),
            (self.calibration.time_offset.rate_window > 0, "calibration.time_offset.rate_window must be > 0"),
            (self.calibration.time_offset.search_range / self.calibration.time_offset.search_step <= 1e5,
             "calibration.time_offset.search_range / search_step must be at most 1e5 grid points"),
            (self.calibration.velocity_latency.prior_sigma > 0, "calibration.velocity_latency.prior_sigma must be > 0"),
            (self.calibration.misalignment.prior_sigma > 0, "calibration.misalignment.prior_sigma must be > 0"),
            (all(v > 0 for v in self.calibration.intrinsics.prior_sigma),
             "calibration.intrinsics.prior_sigma must be > 0"),
            (self.calibration.rolling_shutter.readout_prior_sigma > 0,
             "calibration.rolling_shutter.readout_prior_sigma must be > 0"),
            (0 < self.calibration.observability <= 1, "calibration.observability must lie in (0, 1]"),
            (self.refinement.placement_sigma > 0, "refinement.placement_sigma must be > 0"),
            (self.refinement.yaw_sigma > 0, "refinement.yaw_sigma must be > 0"),
            (self.fixed_lag.lag > 0, "fixed_lag.lag must be > 0"),
            (self.optimizer.max_iterations > 0, "optimizer.max_iterations must be > 0"),
            (self.optimizer.relative_error_tol >= 0 and self.optimizer.absolute_error_tol >= 0,
             "optimizer.relative_error_tol and absolute_error_tol must be >= 0"),
            (self.optimizer.lambda_initial > 0, "optimizer.lambda_initial must be > 0"),
            (self.optimizer.lambda_factor > 1, "optimizer.lambda_factor must be > 1"),
            (self.optimizer.lambda_upper_bound > self.optimizer.lambda_initial,
             "optimizer.lambda_upper_bound must exceed lambda_initial"),
            (self.initialisation.cluster_radius > 0, "initialisation.cluster_radius must be > 0"),
            (self.initialisation.window > 0, "initialisation.window must be > 0"),
            (self.initialisation.ola_grid_step > 0, "initialisation.ola_grid_step must be > 0"),
            (self.initialisation.pair_window > 0, "initialisation.pair_window must be > 0"),
            (self.initialisation.max_pairs > 0, "initialisation.max_pairs must be > 0"),
            (self.initialisation.vision_max_detections > 0, "initialisation.vision_max_detections must be > 0"),
            (self.initialisation.fallback_neighbours >= 0, "initialisation.fallback_neighbours must be >= 0"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ConfigError(f"smoother config: {msg}")


def load_smoother_config(path: str | Path | None = None) -> SmootherConfig:
    """The ``smoother:`` section of ``path`` (default: the bundled ``configs/smoother.yaml``)."""
    p = config_path(path or "smoother.yaml")
    try:
        return load_section(SmootherConfig, p, "smoother")
    except ConfigError as exc:
        if str(exc).startswith("smoother config:"):
            raise ConfigError(f"{p}: {str(exc)[len('smoother config: '):]}") from None
        raise
