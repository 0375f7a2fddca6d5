"""The simulator (issue 2, item 6): the thesis flight over the thesis layout, measured the
way the real pipeline measures it.

``load_sim_config(path) -> SimConfig``; ``simulate(config, seed) -> SimResult`` (``.flight``,
``.truth``); ``write_simulation(result, out_dir) -> Path``.
"""
from fgloc.sim.config import (CameraConfig, DetectionConfig, LayoutConfig, SimConfig, TelemetryConfig,
                              TrajectoryConfig, load_sim_config, sim_config_from_mapping)
from fgloc.sim.simulate import SimResult, SimTruth, make_camera, simulate, truth_mapping, write_simulation

__all__ = ["CameraConfig", "DetectionConfig", "LayoutConfig", "SimConfig", "TelemetryConfig",
           "TrajectoryConfig", "load_sim_config", "sim_config_from_mapping", "SimResult", "SimTruth",
           "make_camera", "simulate", "truth_mapping", "write_simulation"]
