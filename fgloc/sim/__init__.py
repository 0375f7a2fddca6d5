"""The simulator: the thesis flight over the thesis layout, measured the
way the real pipeline measures it, in an ideal world or one with a real flight's error sources.

``load_sim_config(path) -> SimConfig``; ``load_world(name_or_path) -> World``;
``simulate(config, seed, world=None) -> SimResult`` (``.flight``, ``.truth``);
``write_simulation(result, out_dir) -> Path``.
"""
from fgloc.sim.config import (CameraConfig, DetectionConfig, LayoutConfig, SimConfig, TelemetryConfig,
                              TrajectoryConfig, load_sim_config, sim_config_from_mapping)
from fgloc.sim.simulate import (CALIBRATION_KEYS, REFERENCE_FILE, SimResult, SimTruth, make_camera, simulate,
                                truth_mapping, write_simulation)
from fgloc.sim.world import SOURCES, LensError, ReferenceNoise, World, load_world, world_from_mapping

__all__ = ["CameraConfig", "DetectionConfig", "LayoutConfig", "SimConfig", "TelemetryConfig",
           "TrajectoryConfig", "load_sim_config", "sim_config_from_mapping", "SimResult", "SimTruth",
           "make_camera", "simulate", "truth_mapping", "write_simulation", "CALIBRATION_KEYS",
           "REFERENCE_FILE", "SOURCES", "LensError", "ReferenceNoise", "World", "load_world",
           "world_from_mapping"]
