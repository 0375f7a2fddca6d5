"""The GTSAM factor-graph smoother: attitude priors, velocity-between factors and landmark
factors (RAE or corners) over one O_LA variable and the calibration of a real flight (time
offset, velocity latency, camera misalignment, landmark positions, rolling shutter); batch and
fixed-lag behind :func:`smooth`.

``load_smoother_config(path=None) -> SmootherConfig``;
``smooth(flight, config, mode="batch"|"fixed-lag", lag=None, progress=True) -> Trajectory``.
"""
from fgloc.graph.config import SmootherConfig, load_smoother_config


def __getattr__(name):                     # the smoother itself loads on first use
    if name == "smooth":
        from fgloc.graph.smoother import smooth
        return smooth
    raise AttributeError(f"module 'fgloc.graph' has no attribute {name!r}")


__all__ = ["SmootherConfig", "load_smoother_config", "smooth"]
