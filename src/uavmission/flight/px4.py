"""PX4's flight model (multicopter): its default parameters and what SITL measured.

Firmware parameters (PX4 v1.15 defaults, SI units as PX4 uses them):
src/modules/mc_pos_control/multicopter_autonomous_params.c and
multicopter_position_control_limits_params.c (MPC_ACC_HOR 3 m/s²,
MPC_JERK_AUTO 4 m/s³, MPC_Z_V_AUTO_UP 3 m/s, MPC_Z_V_AUTO_DN 1.5 m/s,
MPC_ACC_UP_MAX 4 m/s², MPC_ACC_DOWN_MAX 3 m/s²), and the landing
(MPC_LAND_SPEED 0.7 m/s below MPC_LAND_ALT2 5 m). The horizontal speed is
the mission's DO_CHANGE_SPEED.

Measured constants (PX4 1.15 SIH quadrotor, airframe 10040, real time; the
flight in ``sitl/px4/flights`` of the shared folder, 4 drones): see MEASURED.
Fitted on those four flights only, so less sure than the ArduCopter model.
Checked on 2026-12-24 against PX4 v1.15.4 SIH at speed-up 4 (``sitl/fly.py
--firmware px4``, the example field, 4 drones): −2.1 … +1.4 % over six runs.

PX4 does not come to rest at a waypoint with a 1 s hold: the hold starts when
the vehicle enters the acceptance radius, and it passes the waypoint at
1.0-1.2 m/s, 0.2-1.24 m from it, then accelerates on. The model's *stop*
(rest for the hold + ``stop_settle_s``) stands for that slow pass: the
times match, the positions differ by about a metre around each stop.
"""

from __future__ import annotations

from .base import FlightModel, measured
from .profile import Limits

FIRMWARE_DEFAULTS: dict[str, float] = {
    "MPC_ACC_HOR": 3.0,  # m/s²
    "MPC_JERK_AUTO": 4.0,  # m/s³
    "MPC_Z_V_AUTO_UP": 3.0,  # m/s
    "MPC_Z_V_AUTO_DN": 1.5,  # m/s
    "MPC_ACC_UP_MAX": 4.0,  # m/s²
    "MPC_ACC_DOWN_MAX": 3.0,  # m/s²
    "MPC_LAND_SPEED": 0.7,  # m/s
    "MPC_LAND_ALT2": 5.0,  # m
}

MEASURED: dict[str, float] = {
    "spool_s": 2.0,  # arming to lift-off (not in the recorded flights, which start at lift-off)
    "climb_settle_s": 4.3,  # the take-off climbs slower than MPC_Z_V_AUTO_UP: 15.5-16.9 s to 30 m
    "stop_settle_s": 0.2,  # 50 m legs with a 1 s hold: 13.1-13.4 s, the S-curve plus the hold
    "turn_s_per_rad": 1.3,  # it yaws to the next leg at a stop: +1.5-2 s per right angle
    "corner_s": 0.3,
    "land_delay_s": 3.0,
    "disarm_s": 2.0,  # COM_DISARM_LAND
}


def build(speed_m_s: float, values: dict[str, float]) -> FlightModel:
    """The model at mission speed ``speed_m_s`` from firmware ``values`` (defaults + overrides)."""
    v = values
    return FlightModel(
        name="px4",
        speed_m_s=speed_m_s,
        horizontal=Limits(speed_m_s=speed_m_s, accel_m_s2=v["MPC_ACC_HOR"], jerk_m_s3=v["MPC_JERK_AUTO"]),
        climb=Limits(speed_m_s=v["MPC_Z_V_AUTO_UP"], accel_m_s2=v["MPC_ACC_UP_MAX"], jerk_m_s3=v["MPC_JERK_AUTO"]),
        descent_m_s=v["MPC_Z_V_AUTO_DN"],
        descent_accel_m_s2=v["MPC_ACC_DOWN_MAX"],
        land_speed_m_s=v["MPC_LAND_SPEED"],
        land_alt_low_m=v["MPC_LAND_ALT2"],
        **measured(v),
        params=dict(v),
    )
