"""Jerk-limited motion: the S-curve an autopilot flies between two stops.

A multirotor in AUTO starts and stops every leg with a jerk-limited profile
(ArduCopter's SCurve, PX4's jerk-limited trajectory generator): acceleration
ramps up at jerk ``J`` to at most ``A``, speed grows to at most ``V``, and
the stop mirrors the start. The profile is symmetric, so the distance to
reach speed ``v`` is ``v * t / 2`` where ``t`` is the time it takes.

Everything here is closed form and works on numpy arrays: the assignment
times thousands of legs at once, the trajectory sampler millions of points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Speed, acceleration and jerk limits of one axis (m/s, m/s², m/s³)."""

    speed_m_s: float
    accel_m_s2: float
    jerk_m_s3: float

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "accel_m_s2", "jerk_m_s3"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"expected {name} > 0, got {v}")


def ramp_time_s(v_m_s: FloatArray | float, lim: Limits) -> FloatArray:
    """Time to go from rest to ``v`` (≤ lim.speed) with jerk and acceleration limits."""
    v = np.asarray(v_m_s, dtype=np.float64)
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    tri = 2.0 * np.sqrt(np.maximum(v, 0.0) / j)  # acceleration never reaches A
    trap = v / a + a / j
    out: FloatArray = np.where(v <= a * a / j, tri, trap)
    return out


def peak_speed_m_s(length_m: FloatArray | float, lim: Limits) -> FloatArray:
    """The top speed of a stop-to-stop move of ``length_m`` (capped at lim.speed)."""
    d = np.maximum(np.asarray(length_m, dtype=np.float64), 0.0)
    a, j, vmax = lim.accel_m_s2, lim.jerk_m_s3, lim.speed_m_s
    # the move is all ramps: d = v * ramp_time(v); solve for v on each branch
    v_tri = (d * np.sqrt(j) / 2.0) ** (2.0 / 3.0)
    b = a * a / j
    v_trap = 0.5 * (-b + np.sqrt(b * b + 4.0 * a * d))
    v = np.where(v_tri <= b, v_tri, v_trap)
    out: FloatArray = np.minimum(v, vmax)
    return out


def move_time_s(length_m: FloatArray | float, lim: Limits) -> FloatArray:
    """Duration of a stop-to-stop move of ``length_m`` along a straight line."""
    d = np.maximum(np.asarray(length_m, dtype=np.float64), 0.0)
    v = peak_speed_m_s(d, lim)
    t_ramp = ramp_time_s(v, lim)
    cruise = np.where(v > 0, (d - v * t_ramp) / np.where(v > 0, v, 1.0), 0.0)
    out: FloatArray = 2.0 * t_ramp + np.maximum(cruise, 0.0)
    return out


def _ramp_distance(t: FloatArray, v: float, lim: Limits) -> FloatArray:
    """Distance covered ``t`` seconds into a ramp from rest to ``v`` (t within the ramp)."""
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    big_t = float(ramp_time_s(v, lim))
    if v <= a * a / j:
        t1 = big_t / 2.0  # jerk up, then jerk down
        a_peak = j * t1
    else:
        t1 = a / j
        a_peak = a
    d_total = v * big_t / 2.0
    t = np.clip(t, 0.0, big_t)
    # first jerk phase
    s1 = j * np.minimum(t, t1) ** 3 / 6.0
    v1 = j * t1 * t1 / 2.0
    s_t1 = j * t1**3 / 6.0
    # constant-acceleration phase (empty for the triangular ramp)
    tc = np.clip(t - t1, 0.0, big_t - 2.0 * t1)
    s2 = s_t1 + v1 * tc + a_peak * tc * tc / 2.0
    # last jerk phase, counted back from the end of the ramp
    u = big_t - t
    s3 = d_total - (v * u - j * u**3 / 6.0)
    out: FloatArray = np.where(t <= t1, s1, np.where(t <= big_t - t1, s2, s3))
    return out


def move_distance_m(t_s: FloatArray, length_m: float, lim: Limits) -> FloatArray:
    """Distance from the start ``t_s`` seconds into a stop-to-stop move of ``length_m``."""
    t = np.asarray(t_s, dtype=np.float64)
    if length_m <= 0:
        return np.zeros_like(t)
    v = float(peak_speed_m_s(length_m, lim))
    tr = float(ramp_time_s(v, lim))
    total = float(move_time_s(length_m, lim))
    d_ramp = v * tr / 2.0
    acc = _ramp_distance(t, v, lim)
    cruise = d_ramp + v * (t - tr)
    dec = length_m - _ramp_distance(total - t, v, lim)
    out: FloatArray = np.where(t <= tr, acc, np.where(t <= total - tr, cruise, dec))
    return np.clip(out, 0.0, length_m)
