"""Evaluation: metrics (pure numpy), alignment, plots (matplotlib) and the HTML report.

``metrics`` and ``alignment`` import numpy only; ``plots`` and ``report`` import matplotlib
lazily, so importing this package stays cheap.
"""
from fgloc.evaluation.alignment import Alignment, align, umeyama, yaw_alignment
from fgloc.evaluation.metrics import (
    ApeResult, ErrorStats, RelativeResult, TrajectoryEvaluation, ape, associate, chi2_interval,
    chi2_ppf, error_stats, euler_errors_deg, evaluate_associated, evaluate_trajectory, interpolate_positions,
    interpolate_rotations, mean_absolute_error, nees, orientation_error_deg, position_errors,
    relative_error, rmse, share_inside_3sigma,
)

__all__ = [
    "Alignment", "align", "umeyama", "yaw_alignment", "ApeResult", "ErrorStats", "RelativeResult",
    "TrajectoryEvaluation", "ape", "associate", "chi2_interval", "chi2_ppf", "error_stats",
    "euler_errors_deg", "evaluate_associated", "evaluate_trajectory", "interpolate_positions", "interpolate_rotations",
    "mean_absolute_error", "nees", "orientation_error_deg", "position_errors", "relative_error",
    "rmse", "share_inside_3sigma",
]
