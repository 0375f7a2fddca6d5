"""The project's own exception types.

Errors a user can cause (bad files, bad configs, no landmark ever seen, an estimator that
cannot start) raise :class:`FglocError` or a subclass; the CLI prints them as one line and
exits with status 1.  Programming errors stay ordinary exceptions with tracebacks.
"""
from __future__ import annotations


class FglocError(Exception):
    """A problem the user can fix: the message names the file, row or key."""


class FlightFormatError(FglocError):
    """A flight folder file violates ``flight-format.md``."""


class ConfigError(FglocError):
    """A YAML config has a missing, unknown or malformed key."""


class TelemetryError(FglocError):
    """An autopilot log cannot be read or lacks what is needed."""


class EstimationError(FglocError):
    """An estimator cannot run on this data (e.g. no landmark is ever seen)."""


class VisionError(FglocError):
    """Images cannot be used (unreadable, wrong size, none left)."""
