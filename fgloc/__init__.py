"""fgloc — localise a multi-rotor from one downward camera, printed landmarks and telemetry.

The pipeline, as the package tree shows it::

    flight I/O (flight) -> detection (vision) -> measurements (models)
        -> estimators (ukf_baseline, graph) -> Trajectory -> evaluation / report

The Python API (:mod:`fgloc.api`, imported on first use so ``import fgloc`` stays light)::

    fgloc.read_flight, fgloc.detect, fgloc.smooth, fgloc.source, fgloc.run_ukf, fgloc.evaluate,
    fgloc.simulate, fgloc.write_simulation
"""
from fgloc.errors import FglocError

__version__ = "0.1.0"
_API = ("read_flight", "detect", "smooth", "source", "run_ukf", "evaluate", "simulate", "write_simulation")
__all__ = ["FglocError", "__version__", *_API]


def __getattr__(name):
    if name in _API:
        from fgloc import api
        value = getattr(api, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'fgloc' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
