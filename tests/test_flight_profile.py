"""The jerk-limited profile (flight/profile.py) against closed forms worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavmission.flight import model_for, sortie_timeline
from uavmission.flight.profile import Limits, move_distance_m, move_time_s, peak_speed_m_s

ARDU = Limits(speed_m_s=5.0, accel_m_s2=2.5, jerk_m_s3=1.0)  # ArduCopter defaults at 5 m/s


def test_long_leg_reaches_speed_with_triangular_acceleration() -> None:
    """50 m at 5 m/s, J = 1: A never reached (A²/J = 6.25 > 5), ramps 2·sqrt(5) s over 5·sqrt(5) m each."""
    ramp = 2 * math.sqrt(5.0)
    want = 2 * ramp + (50.0 - 2 * 5.0 * ramp / 2) / 5.0
    assert float(move_time_s(50.0, ARDU)) == pytest.approx(want, rel=1e-12)
    assert float(peak_speed_m_s(50.0, ARDU)) == 5.0


def test_short_leg_peaks_below_the_speed() -> None:
    """20 m: v·2·sqrt(v/J) = 20 gives v = 10^(2/3) m/s, the move is all ramps."""
    v = 10.0 ** (2 / 3)
    assert float(peak_speed_m_s(20.0, ARDU)) == pytest.approx(v, rel=1e-12)
    assert float(move_time_s(20.0, ARDU)) == pytest.approx(4 * math.sqrt(v), rel=1e-12)


def test_fast_leg_uses_trapezoidal_acceleration() -> None:
    """50 m at 10 m/s: v² + v·A²/J − L·A = 0 (v > A²/J), each ramp v/A + A/J."""
    lim = Limits(speed_m_s=10.0, accel_m_s2=2.5, jerk_m_s3=1.0)
    b = 2.5**2 / 1.0
    v = (-b + math.sqrt(b * b + 4 * 2.5 * 50.0)) / 2
    assert float(peak_speed_m_s(50.0, lim)) == pytest.approx(v, rel=1e-12)
    assert float(move_time_s(50.0, lim)) == pytest.approx(2 * (v / 2.5 + 2.5), rel=1e-12)


@given(st.floats(0.5, 2000.0), st.floats(1.0, 15.0), st.floats(0.5, 5.0), st.floats(0.3, 8.0))
def test_distance_runs_from_zero_to_the_length_without_going_back(l_m: float, v: float, a: float, j: float) -> None:
    """The position along a move starts at 0, never decreases, and reaches L exactly at the move's end."""
    lim = Limits(speed_m_s=v, accel_m_s2=a, jerk_m_s3=j)
    total = float(move_time_s(l_m, lim))
    t = np.linspace(0.0, total, 400)
    s = move_distance_m(t, l_m, lim)
    assert s[0] == pytest.approx(0.0, abs=1e-9) and s[-1] == pytest.approx(l_m, rel=1e-9)
    assert np.all(np.diff(s) >= -1e-9)
    assert np.max(np.diff(s) / np.diff(t)) <= v * (1 + 1e-6)  # never faster than the speed limit
    assert total >= l_m / v  # never faster than the paper's model


def test_climb_and_landing_match_the_measured_phases() -> None:
    """ArduCopter to 30 m: spool 3.85 s + 14.7 s climb; landing from 30 m: 20 m at 1.5 m/s and 10 m at 0.5 m/s."""
    m = model_for("ardupilot", 5.0)
    up = m.takeoff(30.0)
    climb = Limits(speed_m_s=2.5, accel_m_s2=1.0, jerk_m_s3=5.0)
    assert up.moving_s == pytest.approx(float(move_time_s(30.0, climb)))
    assert up.total_s == pytest.approx(18.7, abs=0.2)  # measured: horizontal motion starts 18.6-18.7 s after start
    down = m.landing(30.0)
    assert down.moving_s == pytest.approx(20 / 1.5 + 0.75 + 10 / 0.5)
    assert down.total_s + 1.82 == pytest.approx(39.6, abs=0.5)  # measured from 1 m before the stop: 39.2-40.1 s


def test_paper_timeline_is_length_over_speed_plus_hovers() -> None:
    """The paper's model has no climb, no landing, no stop time: a sortie lasts length / V + hovers."""
    pts = [(0.0, 0.0), (30.0, 40.0), (30.0, 90.0), (0.0, 0.0)]
    tl = sortie_timeline(model_for("paper", 5.0), pts, [1.0, 2.0], 30.0)
    assert tl.total_s == pytest.approx((50 + 50 + math.hypot(30, 90)) / 5 + 3)
    assert tl.arrivals_s[0] == pytest.approx(10.0) and tl.departures_s[0] == pytest.approx(11.0)


def test_timeline_positions_follow_the_mission() -> None:
    """On the pad at 0, at altitude over each stop while it holds, on the landing point at the end."""
    m = model_for("ardupilot", 5.0)
    pts = [(0.0, 0.0), (50.0, 0.0), (50.0, 50.0), (100.0, 50.0)]
    tl = sortie_timeline(m, pts, [1.0, 0.0], 30.0)
    assert tl.stops == (True, True)  # the last waypoint before the landing is a stop even without a hold
    p = tl.position(np.array([0.0, tl.arrivals_s[0] + 0.5, tl.total_s + 5.0]))
    assert np.allclose(p[0], [0, 0, 0]) and np.allclose(p[1], [50, 0, 30]) and np.allclose(p[2], [100, 50, 0])
