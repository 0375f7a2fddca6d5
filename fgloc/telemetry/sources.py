"""Which autopilot message feeds which telemetry quantity, in which unit, in which order.

The priority table (:class:`TelemetryConfig`, shipped as ``configs/telemetry.yaml``) lists,
for each quantity, message names from both log kinds (MAVLink ``.tlog`` and DataFlash
``.bin``); names that do not occur in a log are skipped.  The *first* listed message that
yields at least two valid samples in the selected boot segment is used, alone: sources are
never mixed within one quantity (two estimators' outputs spliced together would put a step
in the data).

Every extractor below turns one message into the spec's units (flight-format section 1):
seconds on the autopilot clock, m/s NED, radians (roll, pitch, yaw of FRD in NED, yaw in
[-pi, pi)), heading radians clockwise from north in [0, 2 pi), latitude/longitude in degrees
(converted to radians, the spec's unit, when the Telemetry is built) and altitude in metres above mean sea level.

Unit table (what the logs carry -> what fgloc uses)::

    ATTITUDE            time_boot_ms [ms]; roll, pitch, yaw [rad]
    ATTITUDE_QUATERNION time_boot_ms [ms]; q1..q4 = w, x, y, z of R_NED_FRD
    LOCAL_POSITION_NED  time_boot_ms [ms]; vx, vy, vz [m/s] NED
    GLOBAL_POSITION_INT time_boot_ms [ms]; vx, vy, vz [cm/s] NED; lat, lon [degE7];
                        alt [mm] AMSL; hdg [cdeg], 65535 = unknown; lat = lon = 0: no fix
    SYSTEM_TIME         time_unix_usec [us] (0 = unknown), time_boot_ms [ms]
    CAMERA_FEEDBACK     time_usec [us]: Unix epoch (values >= 1e15) else boot time; img_idx
    CAMERA_TRIGGER      time_usec [us] as CAMERA_FEEDBACK; seq
    ATT, AHR2 (DataFlash)  TimeUS [us]; Roll, Pitch [deg]; Yaw [deg] in 0..360
    XKF1, NKF1          TimeUS [us]; C (EKF core, newer logs); VN, VE, VD [m/s]
                        (older logs: XKF6 / NKF6 are core 1 of the same message)
    XKF4, NKF4          PI: index of the primary EKF core
    GPS (DataFlash)     TimeUS [us]; I (instance, newer logs); Status (3 = 3-D fix);
                        Spd [m/s] ground speed, GCrs [deg] course over ground, VZ [m/s] down;
                        Lat, Lng [deg]; Alt [m] AMSL; GWk, GMS [ms of GPS week]
    POS                 TimeUS [us]; Lat, Lng [deg]; Alt [m] AMSL
    CAM, TRIG           TimeUS [us]; Img (image number)
    ATTITUDE (rates)    rollspeed, pitchspeed, yawspeed [rad/s]: body rates p, q, r (FRD)
    IMU (DataFlash)     TimeUS [us]; I (instance, newer logs; IMU2 older); GyrX, GyrY, GyrZ [rad/s] FRD
    RATE                TimeUS [us]; R, P, Y [deg/s]: achieved body rates (FRD)

Where a DataFlash log declares units (FMTU), they are checked against this table: a log that
says anything else raises :class:`~fgloc.errors.TelemetryError` instead of being converted
with a wrong factor.

Not used, on purpose: ``GPS_RAW_INT`` (no vertical velocity), ``AHRS2`` and ``VFR_HUD`` (no
timestamp of their own).  DataFlash logs carry no heading separate from ``ATT.Yaw``, so the
``heading`` column is left out for them.  Only numpy here (no pymavlink).
"""
from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from fgloc.config import config_path, load_section

#: GPS epoch (1980-01-06) in Unix seconds.
GPS_EPOCH_UNIX = 315964800.0
#: CAMERA_FEEDBACK / CAMERA_TRIGGER time_usec at or above this is Unix time (after 2001-09).
UNIX_USEC_THRESHOLD = 1e15


@dataclass(frozen=True)
class TelemetryConfig:
    """Settings of the autopilot-log import (section ``telemetry:`` of ``configs/telemetry.yaml``).

    Attributes
    ----------
    attitude, velocity, heading, position, rates, camera : tuple of str
        Message names in priority order, for each quantity (see the module docstring);
        ``rates`` are the body angular rates p, q, r (FRD, rad/s; spec v2).
    ekf_core : int or None
        EKF core whose XKF1/NKF1 velocity is used; None follows the primary core that
        XKF4/NKF4 ``PI`` reports over time (core 0 when the log has no XKF4/NKF4).
    gps_instance : int
        DataFlash GPS instance (field ``I``) used for velocity, position and Unix time.
    gps_min_status : int
        Minimum DataFlash GPS ``Status`` (fix type) for a sample to count: 3 = 3-D fix.
    gps_leap_seconds : int
        GPS - UTC leap seconds, for Unix time from DataFlash GPS week/ms (18 since 2017).
    max_gap : float
        Seconds. Telemetry rows further apart than this are reported as a gap; an attitude
        row whose bracketing velocity samples are further apart is dropped (not bridged).
    reboot_min_span : float
        Seconds. When time steps back, the samples that follow are a new boot if, before
        catching up with the old clock, they advance by at least min(half the step back,
        this); otherwise they are late (out-of-order) packets, dropped and counted.
    max_speed : float
        m/s. Velocities with a component above this are implausible: dropped and counted.
    max_angular_rate : float
        rad/s. An attitude sample that departs from its neighbours faster than this and
        comes straight back is a damaged record: dropped and counted; body rates above it
        are implausible values.
    max_acceleration : float
        m/s^2. The same for velocity samples.
    system_id : int or None
        tlog: the MAVLink system id of the vehicle; None takes the (system, component)
        that sends the most attitude messages (a GCS or a second vehicle is ignored).
    """

    attitude: tuple[str, ...] = ("ATTITUDE", "ATTITUDE_QUATERNION", "ATT", "AHR2")
    velocity: tuple[str, ...] = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "XKF1", "NKF1", "GPS")
    heading: tuple[str, ...] = ("GLOBAL_POSITION_INT",)
    position: tuple[str, ...] = ("GLOBAL_POSITION_INT", "POS", "GPS")
    camera: tuple[str, ...] = ("CAMERA_FEEDBACK", "CAMERA_TRIGGER", "CAM", "TRIG")
    rates: tuple[str, ...] = ("ATTITUDE", "IMU", "RATE")
    ekf_core: int | None = None
    gps_instance: int = 0
    gps_min_status: int = 3
    gps_leap_seconds: int = 18
    max_gap: float = 1.0
    reboot_min_span: float = 2.0
    max_speed: float = 150.0
    max_angular_rate: float = 20.0
    max_acceleration: float = 50.0
    system_id: int | None = None

    def __post_init__(self):
        from fgloc.errors import ConfigError
        for name in ("attitude", "velocity", "heading", "position", "rates", "camera"):
            for msg in getattr(self, name):
                if msg not in KNOWN[name]:
                    raise ConfigError(
                        f"telemetry.{name}: unknown message '{msg}' (expected some of: "
                        f"{', '.join(KNOWN[name])})")
        if not self.attitude or not self.velocity:
            raise ConfigError("telemetry: attitude and velocity need at least one source each")
        if min(self.max_gap, self.reboot_min_span, self.max_speed, self.max_angular_rate, self.max_acceleration) <= 0:
            raise ConfigError("telemetry: max_gap, reboot_min_span, max_speed, max_angular_rate and "
                              "max_acceleration must be > 0")


def load_telemetry_config(path=None) -> TelemetryConfig:
    """The ``telemetry:`` section of ``path`` (default: the bundled ``configs/telemetry.yaml``)."""
    from fgloc.errors import ConfigError
    p = config_path(path or "telemetry")
    try:
        return load_section(TelemetryConfig, p, "telemetry")
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None


# ----------------------------------------------------------------- source descriptions
#: Messages that can feed each quantity, per log kind.
TLOG = {
    "attitude": ("ATTITUDE", "ATTITUDE_QUATERNION"),
    "velocity": ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"),
    "heading": ("GLOBAL_POSITION_INT",),
    "position": ("GLOBAL_POSITION_INT",),
    "camera": ("CAMERA_FEEDBACK", "CAMERA_TRIGGER"),
    "rates": ("ATTITUDE",),
}
DATAFLASH = {
    "attitude": ("ATT", "AHR2"),
    "velocity": ("XKF1", "NKF1", "GPS"),
    "heading": (),
    "position": ("POS", "GPS"),
    "camera": ("CAM", "TRIG"),
    "rates": ("IMU", "RATE"),
}
KNOWN = {k: TLOG[k] + DATAFLASH[k] for k in TLOG}

#: Units a DataFlash log may declare (FMTU) for the fields fgloc converts.
DATAFLASH_UNITS = {
    "ATT": {"Roll": ("deg",), "Pitch": ("deg",), "Yaw": ("deg", "degheading")},
    "AHR2": {"Roll": ("deg",), "Pitch": ("deg",), "Yaw": ("deg", "degheading")},
    "XKF1": {"VN": ("m/s",), "VE": ("m/s",), "VD": ("m/s",)},
    "NKF1": {"VN": ("m/s",), "VE": ("m/s",), "VD": ("m/s",)},
    "GPS": {"Spd": ("m/s",), "GCrs": ("deg", "degheading"), "VZ": ("m/s",), "Lat": ("deglatitude", "deg"),
            "Lng": ("deglongitude", "deg"), "Alt": ("m",)},
    "POS": {"Lat": ("deglatitude", "deg"), "Lng": ("deglongitude", "deg"), "Alt": ("m",)},
    "IMU": {"GyrX": ("rad/s",), "GyrY": ("rad/s",), "GyrZ": ("rad/s",)},
    "RATE": {"R": ("deg/s",), "P": ("deg/s",), "Y": ("deg/s",)},
}


def deg_attitude(roll_deg, pitch_deg, yaw_deg):
    """DataFlash ATT/AHR2 degrees (yaw 0..360) -> radians, yaw wrapped to [-pi, pi); (n, 3)."""
    from fgloc.frames import wrap_angle
    r = np.deg2rad(np.asarray(roll_deg, float))
    p = np.deg2rad(np.asarray(pitch_deg, float))
    y = wrap_angle(np.deg2rad(np.asarray(yaw_deg, float)))
    return np.stack([r, p, y], -1)


def quaternion_attitude(q_wxyz):
    """ATTITUDE_QUATERNION (n, 4) in MAVLink order w, x, y, z -> roll, pitch, yaw (n, 3), rad."""
    from fgloc.frames import matrix_to_euler_zyx, quat_to_matrix
    q = np.asarray(q_wxyz, float)
    roll, pitch, yaw = matrix_to_euler_zyx(quat_to_matrix(q[:, [1, 2, 3, 0]]))
    return np.stack([roll, pitch, yaw], -1)


def gps_velocity(speed, course_deg, vz_down):
    """DataFlash GPS ground speed (m/s), course over ground (deg from north, clockwise) and
    vertical speed (m/s, down positive) -> NED velocity (n, 3), m/s."""
    c = np.deg2rad(np.asarray(course_deg, float))
    s = np.asarray(speed, float)
    return np.stack([s * np.cos(c), s * np.sin(c), np.asarray(vz_down, float)], -1)


def gps_unix_time(week, ms_of_week, leap_seconds):
    """GPS week and milliseconds of week -> Unix seconds (UTC)."""
    return GPS_EPOCH_UNIX + np.asarray(week, float) * 604800.0 + np.asarray(ms_of_week, float) * 1e-3 \
        - float(leap_seconds)
