"""The one result type every estimator returns (UKF, batch and fixed-lag smoother).

Evaluation, reports and writers (spec section 4) take a :class:`Trajectory` and never care
which estimator produced it; what the estimator says about its run beside the poses is one
:class:`RunInfo`.  Only numpy here.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from fgloc.frames import matrix_to_euler_zyx, matrix_to_quat


@dataclass(frozen=True, eq=False)           # equality as a mapping (collections.abc.Mapping)
class RunInfo(Mapping):
    """What an estimator reports about its run, beside the poses: the figures both estimators
    share, typed, and each one's own in ``extras``.  summary.json (spec sections 4 and 5)
    holds them under these names (:meth:`as_summary`).

    Every field is None when not reported (a trajectory read back from another tool's
    summary.json); the estimators fill all of them (``calibration`` only when they estimate
    constants of the flight).  Read like the summary.json object it becomes:
    ``info["warnings"]``, ``info.get("updates_gated")`` find fields and extras alike.

    Attributes
    ----------
    unknown_id_detections : int, detections.csv rows naming an id not in landmarks.yaml (skipped)
    unknown_ids : list of int, those ids, ascending
    repeated_id_detections : int, rows whose id appears more than once in their frame (spec v2)
    init_o_la : float, radians, the landmark alignment angle the estimator started from
    warnings : list of str, one line each (also printed by the CLI)
    calibration : dict, the constants estimated (spec section 5), or None
    extras : dict, the estimator's own figures (counts, settings, timings), JSON-able
    """

    unknown_id_detections: int | None = None
    unknown_ids: list[int] | None = None
    repeated_id_detections: int | None = None
    init_o_la: float | None = None
    warnings: list[str] | None = None
    calibration: dict[str, Any] | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "RunInfo":
        """The shared keys of ``values`` (e.g. a summary.json object) as fields, the rest as
        ``extras``."""
        if isinstance(values, RunInfo):
            return values
        names = RUN_INFO_KEYS
        shared = {k: values[k] for k in names if k in values}
        return cls(**shared, extras={k: v for k, v in values.items() if k not in names})

    def as_summary(self) -> dict[str, Any]:
        """The summary.json keys: the fields reported, then the extras."""
        out = {k: getattr(self, k) for k in RUN_INFO_KEYS if getattr(self, k) is not None}
        out.update((k, v) for k, v in self.extras.items() if k not in out)
        return out

    def __getitem__(self, key: str) -> Any:
        if key in RUN_INFO_KEYS:
            value = getattr(self, key)
            if value is None:
                raise KeyError(key)
            return value
        return self.extras[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.as_summary())

    def __len__(self) -> int:
        return len(self.as_summary())


#: The summary.json names of the :class:`RunInfo` fields both estimators fill.
RUN_INFO_KEYS = tuple(f.name for f in fields(RunInfo) if f.name != "extras")


@dataclass(frozen=True)
class PosePairs:
    """The smoother's joint covariance of each pair of consecutive frames' poses (and the
    camera misalignment, when it is a variable): what a pose between two frames needs.

    Attributes
    ----------
    cov : ndarray of shape (n - 1, d, d), the joint marginal of ``[X(k), X(k + 1)(, M)]``,
        GTSAM tangents ([rotation, translation] per pose, translation in the body frame;
        M perturbed on the right), d = 12 or 15
    interval_sigma : ndarray of shape (n - 1, 3), the velocity-between factor's sigma per L
        axis over each interval, metres (its telemetry noise)
    misalignment : ndarray of shape (3,), the solved misalignment M as a rotation vector
        (zeros when not estimated)
    """

    cov: np.ndarray
    interval_sigma: np.ndarray
    misalignment: np.ndarray

    @property
    def with_misalignment(self) -> bool:
        return self.cov.shape[-1] == 15


@dataclass(frozen=True)
class Trajectory:
    """Estimated body poses in L, one per camera frame.

    Attributes
    ----------
    t : ndarray of shape (n,), seconds
    p_L : ndarray of shape (n, 3), body origin in L, metres
    R_L_B : ndarray of shape (n, 3, 3), FLU body orientation in L
    position_cov : ndarray of shape (n, 3, 3), marginal position covariance in L, m^2
    attitude_sigma : ndarray of shape (n, 3), 1-sigma of (roll, pitch, yaw) of R_L_B, radians
        (NaN where the estimator does not provide it)
    o_la, o_la_sigma : float, the landmark alignment angle and its 1-sigma, radians
    landmarks_in_view : ndarray of shape (n,), int, landmarks measured at each frame
    estimator : str, e.g. ``"ukf"``, ``"smoother-batch"``
    info : RunInfo, what the estimator reports about the run (summary.json); a mapping
        given here is read into one (:meth:`RunInfo.from_mapping`)
    pose_pairs : PosePairs or None, consecutive frames' joint covariances (the batch
        smoother's, when asked for)
    """

    t: np.ndarray
    p_L: np.ndarray
    R_L_B: np.ndarray
    position_cov: np.ndarray
    attitude_sigma: np.ndarray
    o_la: float
    o_la_sigma: float
    landmarks_in_view: np.ndarray
    estimator: str
    info: RunInfo = field(default_factory=RunInfo)
    pose_pairs: PosePairs | None = None

    def __post_init__(self):
        if not isinstance(self.info, RunInfo):
            object.__setattr__(self, "info", RunInfo.from_mapping(self.info or {}))
        n = len(self.t)
        for name, shape in (("p_L", (n, 3)), ("R_L_B", (n, 3, 3)), ("position_cov", (n, 3, 3)),
                            ("attitude_sigma", (n, 3)), ("landmarks_in_view", (n,))):
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"Trajectory.{name}: expected shape {shape}, got {np.shape(getattr(self, name))}")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def position_sigma(self) -> np.ndarray:
        """(n, 3) 1-sigma per L axis, metres."""
        return np.sqrt(np.clip(np.diagonal(self.position_cov, axis1=1, axis2=2), 0.0, None))

    @property
    def rpy(self) -> np.ndarray:
        """(n, 3) roll, pitch, yaw: Z-Y-X Euler angles of R_L_B, radians (spec section 4)."""
        return np.stack(matrix_to_euler_zyx(self.R_L_B), axis=-1)

    @property
    def quaternions(self) -> np.ndarray:
        """(n, 4) R_L_B as unit quaternions, TUM order (qx, qy, qz, qw)."""
        return matrix_to_quat(self.R_L_B)

    @property
    def with_landmarks(self) -> np.ndarray:
        """(n,) bool: frames where at least one landmark was measured."""
        return np.asarray(self.landmarks_in_view) > 0
