"""fgloc — localise a multi-rotor from one downward camera, printed landmarks and telemetry.

The pipeline, as the package tree shows it::

    flight I/O (flight) -> detection (vision) -> measurements (models)
        -> estimators (ukf_baseline, graph) -> Trajectory -> evaluation / report
"""
from fgloc.errors import FglocError

__version__ = "0.1.0"
__all__ = ["FglocError", "__version__"]
