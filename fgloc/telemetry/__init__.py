"""Telemetry from real autopilot logs: MAVLink ``.tlog`` and DataFlash ``.bin``.

``read_log(path, config=None)`` returns a :class:`TelemetryImport` (``.telemetry``, the
spec's :class:`fgloc.flight.Telemetry`; ``.report``, what was used and dropped).
``write_tlog(telemetry, path, ...)`` writes a MAVLink 2 telemetry log with pymavlink's
encoder (users convert a CSV to a tlog; tests build logs with it).
"""
from fgloc.telemetry.mavlink import read_log, sniff_kind
from fgloc.telemetry.report import CameraTriggers, ImportReport, TelemetryImport
from fgloc.telemetry.sources import TelemetryConfig, load_telemetry_config
from fgloc.telemetry.writer import write_tlog

__all__ = ["read_log", "sniff_kind", "write_tlog", "TelemetryImport", "ImportReport", "CameraTriggers",
           "TelemetryConfig", "load_telemetry_config"]
