"""ArduCopter's flight model: its default parameters and what SITL measured.

Firmware parameters (ArduCopter 4.6 / 4.7-dev defaults, in ArduPilot's
units): libraries/AC_WPNav/AC_WPNav.cpp (WPNAV_SPEED_UP 250 cm/s,
WPNAV_SPEED_DN 150 cm/s, WPNAV_ACCEL 250 cm/s², WPNAV_ACCEL_Z 100 cm/s²,
WPNAV_JERK 1 m/s³), libraries/AC_AttitudeControl/AC_PosControl.cpp
(PSC_JERK_Z 5 m/s³), ArduCopter/Parameters.cpp (LAND_SPEED 50 cm/s,
LAND_ALT_LOW 1000 cm). The horizontal speed is the mission's
DO_CHANGE_SPEED, not WPNAV_SPEED.

Measured constants (ArduCopter 4.7-dev SITL, upstream master 2025-07-21,
``--model +``, default parameters; the flights in ``sitl/ardupilot/flights``
of the shared folder, 10 Hz tracks): 3.85 s on the pad between
MISSION_START and lift-off; the first run starts 0.15 s after the top of
the climb; the vehicle overshoots every holding waypoint by 0.3–0.7 m and
settles, 0.33 s beyond the S-curve; a turn at a stop costs about 0.2 s per
right angle (it yaws to the next leg); it waits 1.1 s above the land point
before descending and disarms 2.7 s after touchdown (as seen on the 1 Hz
HEARTBEAT).
"""

from __future__ import annotations

from .base import FlightModel, measured
from .profile import Limits

FIRMWARE_DEFAULTS: dict[str, float] = {
    "WPNAV_ACCEL": 250.0,  # cm/s²
    "WPNAV_JERK": 1.0,  # m/s³
    "WPNAV_SPEED_UP": 250.0,  # cm/s
    "WPNAV_SPEED_DN": 150.0,  # cm/s
    "WPNAV_ACCEL_Z": 100.0,  # cm/s²
    "PSC_JERK_Z": 5.0,  # m/s³
    "LAND_SPEED": 50.0,  # cm/s, below LAND_ALT_LOW
    "LAND_ALT_LOW": 1000.0,  # cm
}

MEASURED: dict[str, float] = {
    "spool_s": 3.85,
    "climb_settle_s": 0.15,
    "stop_settle_s": 0.4,
    "turn_s_per_rad": 0.3,
    "corner_s": 0.6,
    "land_delay_s": 1.1,
    "disarm_s": 2.7,
}


def build(speed_m_s: float, values: dict[str, float]) -> FlightModel:
    """The model at mission speed ``speed_m_s`` from firmware ``values`` (defaults + overrides)."""
    v = values
    return FlightModel(
        name="ardupilot",
        speed_m_s=speed_m_s,
        horizontal=Limits(speed_m_s=speed_m_s, accel_m_s2=v["WPNAV_ACCEL"] / 100.0, jerk_m_s3=v["WPNAV_JERK"]),
        climb=Limits(
            speed_m_s=v["WPNAV_SPEED_UP"] / 100.0, accel_m_s2=v["WPNAV_ACCEL_Z"] / 100.0, jerk_m_s3=v["PSC_JERK_Z"]
        ),
        descent_m_s=v["WPNAV_SPEED_DN"] / 100.0,
        descent_accel_m_s2=v["WPNAV_ACCEL_Z"] / 100.0,
        land_speed_m_s=v["LAND_SPEED"] / 100.0,
        land_alt_low_m=v["LAND_ALT_LOW"] / 100.0,
        **measured(v),
        params=dict(v),
    )
