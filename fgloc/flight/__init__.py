"""Read and write the flight folder (flight-format spec, sections 2 and 4), strictly.

Every reader raises :class:`~fgloc.errors.FlightFormatError` (a MAVLink log in place of
telemetry.csv: :class:`~fgloc.errors.TelemetryError`) -- and no other exception, whatever
the bytes -- naming the file, the physical line number (1-based: the header is line 1
unless comment lines precede it) or YAML key, and what was expected.  Writers write to a
temporary file and rename (:mod:`fgloc.atomic`), and format floats with ``repr`` so
write -> read is bit-equal.  Units are the spec's (section 1): metres, seconds, radians --
telemetry ``lat,lon`` too (a value beyond +-pi/2 / +-2 pi, i.e. degrees, is refused).

Modules (the data itself, :class:`Flight` and its parts, is :mod:`fgloc.flightdata`)::

    textio    a file's text; the one-line error message naming file, line, column or key
    csvio     the strict CSV engine: named columns, typed cells, exact writers
    yamlio    the strict YAML engine: typed values, the line of every key
    files     one reader and one writer per file (camera.yaml ... flight.yaml), the format's
              columns, tolerances and plausibility bounds
    folder    the whole folder: its paths, read_flight (every file, cross-checked), write_flight
    outputs   what an estimator writes (spec section 4), read back; TUM; json_safe

API (all importable from ``fgloc.flight``)::

    read_flight(root[, detections=False]) -> Flight   write_flight(flight, root) -> Path
    read_detections_of(flight) -> Flight   (detections.csv for a flight read without it)
    read_camera(path) -> Camera            write_camera(camera, path)
    read_landmarks(path) -> LandmarkMap    write_landmarks(landmarks, path)
    read_telemetry(path) -> Telemetry      write_telemetry(telemetry, path)  (.tlog/.bin ->
                                            fgloc.telemetry.read_log)
    read_frames(path) -> Frames            write_frames(frames, path)
    read_detections(path) -> Detections    write_detections(detections, path)
    read_groundtruth(path) -> GroundTruth  write_groundtruth(gt, path)
    read_flight_meta(path) -> FlightMeta   write_flight_meta(meta, path)
    write_estimator_outputs(trajectory, out_dir, summary) -> Path   (spec section 4)
    read_trajectory_csv(path) -> Trajectory, read_tum(path) -> (t, p, q), read_summary(path)
    check_estimable(flight)                (what ``fgloc check`` adds to read_flight)

CSV conventions (where the spec is silent):

- UTF-8 (a BOM is accepted), LF or CRLF line endings, final newline optional;
- lines that are blank or whose first non-space character is ``#`` are comments, anywhere
  (line numbers in messages still count them);
- columns are found by name in any order; cells are stripped of surrounding spaces; unknown
  columns are ignored; standard CSV quoting is understood (file names with commas);
- numbers are decimal literals (``3``, ``-0.5``, ``1e-05``); ``nan``/``inf`` are rejected
  (except NaN sigmas in an estimator's trajectory.csv); integer columns also accept
  integral floats such as ``3.0`` (pandas writes those).

YAML: keys are checked strictly (an unknown or a repeated key in any flight file is an
error naming its line, catching typos such as ``time_ofset``); numbers may
be YAML ints/floats or plain numeric strings such as ``1e-05`` (YAML 1.1 reads those as
strings, YAML 1.2 writers emit them).
"""
from __future__ import annotations

from fgloc.flightdata import (Camera, Detections, Flight, FlightMeta, Frames, GroundTruth, Landmark,
                              LandmarkMap, Telemetry, repeated_id_rows)
from fgloc.flight.files import (CAMERA_KEYS, DEFAULT_FILES, DETECTIONS_COLUMNS, DISTORTION_MODELS,
                                DIST_LENGTHS, FRAMES_COLUMNS, FRAME_TIME_TOL, GROUNDTRUTH_COLUMNS,
                                LANDMARKS_KEYS, LANDMARK_KEYS, LATLON_LIMITS, LLA_COLUMNS, LOG_SUFFIXES,
                                META_KEYS, PLAUSIBLE, QUAT_COLUMNS, QUAT_NORM_TOL, RATE_COLUMNS,
                                ROTATION_TOL, TELEMETRY_COLUMNS, read_camera, read_detections,
                                read_flight_meta, read_frames, read_groundtruth, read_landmarks,
                                read_telemetry, write_camera, write_detections, write_flight_meta,
                                write_frames, write_groundtruth, write_landmarks, write_telemetry)
from fgloc.flight.folder import (TELEMETRY_LOGS, check_estimable, flight_inputs, flight_paths, read_detections_of,
                                 read_flight, write_flight)
from fgloc.flight.outputs import (SUMMARY_KEYS, TRAJECTORY_COLUMNS, TRAJECTORY_EXTRA_COLUMNS,
                                  TUM_QUAT_NORM_TOL, json_safe, read_summary, read_trajectory_csv, read_tum,
                                  write_estimator_outputs)

__all__ = [
    "Camera", "Detections", "Flight", "FlightMeta", "Frames", "GroundTruth", "Landmark", "LandmarkMap",
    "Telemetry", "repeated_id_rows", "CAMERA_KEYS", "DEFAULT_FILES", "DETECTIONS_COLUMNS",
    "DISTORTION_MODELS", "DIST_LENGTHS", "FRAMES_COLUMNS", "FRAME_TIME_TOL", "GROUNDTRUTH_COLUMNS",
    "LANDMARKS_KEYS", "LANDMARK_KEYS", "LATLON_LIMITS", "LLA_COLUMNS", "LOG_SUFFIXES", "META_KEYS",
    "PLAUSIBLE", "QUAT_COLUMNS", "QUAT_NORM_TOL", "RATE_COLUMNS", "ROTATION_TOL", "TELEMETRY_COLUMNS",
    "read_camera", "read_detections", "read_flight_meta", "read_frames", "read_groundtruth", "read_landmarks",
    "read_telemetry", "write_camera", "write_detections", "write_flight_meta", "write_frames",
    "write_groundtruth", "write_landmarks", "write_telemetry", "TELEMETRY_LOGS", "check_estimable",
    "flight_inputs", "flight_paths", "read_detections_of", "read_flight", "write_flight", "SUMMARY_KEYS", "TRAJECTORY_COLUMNS",
    "TRAJECTORY_EXTRA_COLUMNS", "TUM_QUAT_NORM_TOL", "json_safe", "read_summary", "read_trajectory_csv",
    "read_tum", "write_estimator_outputs",
]
