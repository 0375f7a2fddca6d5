"""The thesis's reference UKF (chapter 6): sigma points, the unscented transform, a
filterpy-like filter class and the localiser that runs it on a flight folder."""
from ukf_baseline.config import InitialCovariance, UkfConfig, load_ukf_config
from ukf_baseline.sigma_points import ScaledSigmaPoints, scaled_weights
from ukf_baseline.thesis import UkfRun, initial_covariance, initial_pose, run_ukf, run_ukf_detailed
from ukf_baseline.ukf import UnscentedKalmanFilter
from ukf_baseline.unscented import angle_aware_mean, angle_aware_residual, cross_covariance, unscented_transform

__all__ = [
    "InitialCovariance", "UkfConfig", "load_ukf_config", "ScaledSigmaPoints", "scaled_weights",
    "UkfRun", "initial_covariance", "initial_pose", "run_ukf", "run_ukf_detailed", "UnscentedKalmanFilter",
    "angle_aware_mean", "angle_aware_residual", "cross_covariance", "unscented_transform",
]
