"""Evaluation settings (``configs/evaluation.yaml``) as a frozen dataclass."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from fgloc.config import config_path, load_section


@dataclass(frozen=True)
class EvaluationConfig:
    """See ``configs/evaluation.yaml`` for the meaning of each key (defaults equal it)."""

    max_dt: float = 0.01
    align: Literal["none", "se3", "sim3", "yaw"] = "none"
    relative_delta: float = 1.0
    relative_unit: Literal["m", "s", "frames"] = "m"
    flight_max_dt: float = 0.1
    sigma_k: float = 3.0
    ellipse_every: int = 3
    nees_confidence: float = 0.95
    residual_flag_sigma: float = 3.0
    residual_min_scale: float = 0.001
    figure_dpi: int = 110


def load_evaluation_config(path: str | Path | None = None) -> EvaluationConfig:
    """Read an :class:`EvaluationConfig` (the bundled ``evaluation.yaml`` by default)."""
    return load_section(EvaluationConfig, config_path(path or "evaluation.yaml"))
