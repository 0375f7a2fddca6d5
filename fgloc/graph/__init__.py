"""The GTSAM factor-graph smoother (issue 3): RAE landmark factors, velocity-between factors,
attitude priors and one O_LA variable; batch and fixed-lag behind :func:`smooth`.

``load_smoother_config(path=None) -> SmootherConfig``;
``smooth(flight, config, mode="batch"|"fixed-lag", lag=None, progress=True) -> Trajectory``.
"""
from fgloc.graph.config import SmootherConfig, load_smoother_config
from fgloc.graph.smoother import smooth

__all__ = ["SmootherConfig", "load_smoother_config", "smooth"]
