"""Settings of the thesis UKF: the ``ukf:`` section of ``configs/thesis_sim.yaml``.

Defaults below equal the shipped config.  ``process`` and ``measurement`` are the thesis
noise models of :mod:`fgloc.models` (sections 4.2.1 and 4.3.1) and have no defaults: their
values are derived in the shipped config (see its comments and ``evaluation/derive_noise.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from fgloc.config import config_path, load_section
from fgloc.errors import ConfigError
from fgloc.models import STATE_DIM, MeasurementNoise, ProcessNoise


@dataclass(frozen=True)
class InitialCovariance:
    """The prior placed at the start frame around the pose of eq. 6.38 / Fig. 6.7, before that
    frame's measurement updates.

    Its covariance is the linearised propagation of the error sources of that pose — the
    autopilot attitude noise (``process.attitude_sigma``) and the start frame's landmark
    measurement noise (Rm) — through :func:`ukf_baseline.thesis.initial_pose`, times
    ``inflation**2``, plus floors.  Inflated because the start frame's landmarks are used both
    to centre the prior and in its first updates: the inflation keeps that reuse from
    over-weighting them (with 2, by 1/4) while the prior stays tight enough for the unscented
    updates to be nearly linear (a 10 cm / 0.1 rad prior leaves ~2 mm start errors on
    exact data).  The floors keep it positive definite when the noise is zero.
    """

    inflation: float = 2.0
    min_position_sigma: float = 0.001   # metres, per L axis
    min_o_la_sigma: float = 0.001       # radians


@dataclass(frozen=True)
class ThesisDefects:
    """What the thesis's own implementation most likely did where it departs from its text or
    from correct geometry; each off by default (the faithful, geometrically correct filter).

    Switched on one at a time or together (``configs/thesis_as_implemented.yaml``) they show
    which of them reproduce the thesis's Table 6.2 (``evaluation/thesis_defects.py``).

    azimuth_eq_4_26 : azimuth as eq. 4.26 literally, ``pi/2 - arctan(z_B / -y_B)``: no
        quadrant, it jumps by pi where y_B changes sign (straight below the camera) — in the
        measurements and in the filter's predicted measurements alike.
    reuse_sigma_points : the first measurement update of each frame reuses the sigma points
        propagated through g (filterpy's and many implementations' shortcut) instead of
        re-drawing them from the predicted mean and covariance (Table 6.1 step 5, eq. 6.25):
        the additive Qp (eq. 4.19-4.20) is then missing from that update's S and cross-covariance.
    attitude_lag_frames : the autopilot attitude (eq. 4.14) taken this many camera frames late
        (the sample of frame k - n used at frame k; 0 = on time): telemetry paired with the
        previous image.
    """

    azimuth_eq_4_26: bool = False
    reuse_sigma_points: bool = False
    attitude_lag_frames: int = 0


@dataclass(frozen=True)
class UkfConfig:
    """The thesis filter (Table 6.1, section 6.3).

    Attributes
    ----------
    process, measurement : thesis noise models (Qp, eq. 4.17-4.20; Rm, eq. 4.33-4.34).
    alpha, beta, kappa : sigma-point scaling (section 6.3: 1.08, 2, 0 -> 15 points).
    min_landmarks_to_start : the filter starts at the first frame with at least this many
        known landmarks measured (section 6.3: three).
    initial_covariance : the prior at the start frame (:class:`InitialCovariance`).
    velocity : ``"interval_mean"`` advances the position by the exact integral of the
        (piecewise-linear) telemetry velocity between the two frames; ``"frame"`` is eq. 4.13
        literally, ``delta * v(t_k)``.  They agree when the velocity is constant over the
        step; telemetry is not aligned with frames, so the integral is the default.
        Eq. 4.13 literally is one of the thesis defects (:class:`ThesisDefects`), kept here.
    innovation_gate : squared Mahalanobis distance above which a landmark update is skipped
        (e.g. 16.27 = chi2(3) at 99.9 %); ``null`` = no gating, as in the thesis.  With a gate
        the start frame must also pass it (a frame whose landmarks disagree, e.g. a misread
        id, is not used to start; one landmark may be left out).
    nis_window : innovation-consistency check: the normalised innovation squared (NIS) of
        the updates is averaged over windows of this many updates and compared with its
        chi-square band; the run warns when it is far outside (see ``nis_warn_factor``).
    nis_warn_factor : warn when a window's mean NIS exceeds ``factor x`` the upper 99.9 %
        band of chi2(3 n)/n, or falls below the lower band / factor.
    defects : :class:`ThesisDefects`, all off by default.  The C R^4 range noise (eq. 4.33)
        is already at the thesis's C (``measurement.range_c: 1.5e-8``, eq. 5.3).
    """

    process: ProcessNoise
    measurement: MeasurementNoise
    alpha: float = 1.08
    beta: float = 2.0
    kappa: float = 0.0
    min_landmarks_to_start: int = 3
    initial_covariance: InitialCovariance = field(default_factory=InitialCovariance)
    velocity: Literal["interval_mean", "frame"] = "interval_mean"
    innovation_gate: float | None = None
    nis_window: int = 20
    nis_warn_factor: float = 3.0
    defects: ThesisDefects = field(default_factory=ThesisDefects)

    def __post_init__(self):
        def bad(key, expected, got):
            raise ConfigError(f"ukf.{key}: expected {expected}, got {got!r}")
        if not self.alpha > 0:
            bad("alpha", "a number > 0", self.alpha)
        if self.kappa + STATE_DIM <= 0:                     # n + lambda = alpha^2 (n + kappa) > 0, eq. 6.37
            bad("kappa", f"n + kappa > 0 (n = {STATE_DIM})", self.kappa)
        if self.min_landmarks_to_start < 2:
            bad("min_landmarks_to_start", "an integer >= 2 (O_LA needs two landmarks)", self.min_landmarks_to_start)
        for key in ("inflation", "min_position_sigma", "min_o_la_sigma"):
            if not getattr(self.initial_covariance, key) > 0:
                bad(f"initial_covariance.{key}", "a number > 0", getattr(self.initial_covariance, key))
        if self.innovation_gate is not None and not self.innovation_gate > 0:
            bad("innovation_gate", "null or a number > 0", self.innovation_gate)
        if self.nis_window < 1:
            bad("nis_window", "an integer >= 1", self.nis_window)
        if not self.nis_warn_factor >= 1:
            bad("nis_warn_factor", "a number >= 1", self.nis_warn_factor)
        if self.defects.attitude_lag_frames < 0:
            bad("defects.attitude_lag_frames", "an integer >= 0", self.defects.attitude_lag_frames)
        pr, me = self.process, self.measurement
        for key, vals in (("velocity_sigma", pr.velocity_sigma), ("attitude_sigma", pr.attitude_sigma),
                          ("o_la_sigma", (pr.o_la_sigma,))):
            if any(not v >= 0 for v in vals):
                bad(f"process.{key}", "numbers >= 0", getattr(pr, key))
        if not me.range_c > 0:
            bad("measurement.range_c", "a number > 0", me.range_c)
        for key in ("azimuth_sigma", "elevation_sigma"):
            if not getattr(me, key) > 0:
                bad(f"measurement.{key}", "a number > 0", getattr(me, key))


DEFAULT_CONFIG = "thesis_sim.yaml"
#: Named presets: bundled config files with a ``ukf:`` (and ``simulation:``) section.
PRESETS = {"thesis_as_stated": "thesis_sim.yaml", "thesis_as_implemented": "thesis_as_implemented.yaml"}


def load_ukf_config(path: str | Path | None = None) -> UkfConfig:
    """The ``ukf:`` section of ``path`` (default: the bundled ``configs/thesis_sim.yaml``),
    strictly: unknown or malformed keys raise :class:`fgloc.errors.ConfigError`.

    ``path`` may also name a preset (:data:`PRESETS`): ``"thesis_as_stated"`` (the default
    config) or ``"thesis_as_implemented"`` (the thesis defects that reproduce Table 6.2).
    """
    if isinstance(path, str) and path in PRESETS:
        path = PRESETS[path]
    p = config_path(DEFAULT_CONFIG if path is None else path)
    try:
        return load_section(UkfConfig, p, "ukf")
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
