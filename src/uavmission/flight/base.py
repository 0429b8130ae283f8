"""What every flight model provides: the time and energy of a sortie, phase by phase.

A sortie is: spool-up on the pad, the climb to the mission altitude, a
series of *runs* (stop-to-stop moves, each along a polyline through
pass-through waypoints), a *stop* at every waypoint with a hold, and the
descent and landing at the end point. A model is the firmware's limits
(speed, acceleration, jerk, climb and descent rates) plus a few constants
measured on the real autopilot (how long the motors spool up, how long the
vehicle settles at a stop). The ``paper`` model is the same structure with
infinite acceleration, no climb and no landing: length / V + hovers.

Energy follows the paper's two drains: ``flight_drain_pct_s`` while the
vehicle moves (horizontally, climbing or descending), ``hover_drain_pct_s``
while it is stationary (holds, settling at a stop, spooling up on the pad,
waiting to disarm). Both are the user's figures; the reserve is kept apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .profile import FloatArray, Limits, move_time_s


@dataclass(frozen=True, kw_only=True)
class Phases:
    """Seconds a part of a sortie spends moving and stationary."""

    moving_s: float = 0.0
    stationary_s: float = 0.0

    @property
    def total_s(self) -> float:
        return self.moving_s + self.stationary_s


@dataclass(frozen=True, kw_only=True)
class FlightModel:
    """One firmware's flight model at one mission speed and altitude.

    ``horizontal`` is None for the paper's model (infinite acceleration):
    a run of length L then takes L / speed.
    """

    name: str
    speed_m_s: float
    horizontal: Limits | None
    climb: Limits | None  # None: the paper's instant climb
    descent_m_s: float = math.inf
    land_speed_m_s: float = math.inf
    land_alt_low_m: float = 0.0
    descent_accel_m_s2: float = math.inf
    spool_s: float = 0.0  # MISSION_START -> the vehicle leaves the pad
    climb_settle_s: float = 0.0  # top of climb -> the first run starts
    stop_settle_s: float = 0.0  # overshoot and settle at every holding waypoint
    turn_s_per_rad: float = 0.0  # yawing to the next leg at a stop
    corner_s: float = 0.0  # passing a pass-through waypoint
    land_delay_s: float = 0.0  # stopped above the land point -> descent starts
    disarm_s: float = 0.0  # touchdown -> disarmed
    params: dict[str, float] = field(default_factory=dict)  # the firmware parameters it was built from

    @property
    def is_paper(self) -> bool:
        return self.horizontal is None

    # -- the pieces ------------------------------------------------------------------------
    def move_s(self, length_m: FloatArray | float) -> FloatArray:
        """Stop-to-stop time of a run of ``length_m`` (vectorised)."""
        d = np.asarray(length_m, dtype=np.float64)
        if self.horizontal is None:
            out: FloatArray = d / self.speed_m_s
            return out
        return move_time_s(d, self.horizontal)

    def takeoff(self, altitude_m: float) -> Phases:
        """MISSION_START on the pad -> ready to fly the first run at ``altitude_m``."""
        if self.climb is None:
            return Phases()
        climb = float(move_time_s(altitude_m, self.climb))
        return Phases(moving_s=climb, stationary_s=self.spool_s + self.climb_settle_s)

    def descent_s(self, altitude_m: float) -> tuple[float, float]:
        """(fast part, slow part) of the final descent from ``altitude_m`` to touchdown."""
        if math.isinf(self.descent_m_s):
            return 0.0, 0.0
        low = min(self.land_alt_low_m, altitude_m)
        fast = (altitude_m - low) / self.descent_m_s
        ramp = 0.5 * self.descent_m_s / self.descent_accel_m_s2 if fast > 0 else 0.0
        slow = low / self.land_speed_m_s
        return fast + ramp, slow

    def landing(self, altitude_m: float) -> Phases:
        """Stopped above the land point at ``altitude_m`` -> disarmed on the ground."""
        fast, slow = self.descent_s(altitude_m)
        return Phases(moving_s=fast + slow, stationary_s=self.land_delay_s + self.disarm_s)

    def stop_s(self, hold_s: float, turn_rad: float = 0.0) -> float:
        """Stationary seconds at a waypoint that holds ``hold_s`` (and turns by ``turn_rad``)."""
        return hold_s + self.stop_settle_s + self.turn_s_per_rad * abs(turn_rad)

    def stop_bound_s(self, hold_s: float) -> float:
        """An upper bound of :meth:`stop_s` over the turns of a grid tour (at most a right angle)."""
        return self.stop_s(hold_s, math.pi / 2)


MEASURED_KEYS = ("spool_s", "climb_settle_s", "stop_settle_s", "turn_s_per_rad", "corner_s", "land_delay_s", "disarm_s")


def measured(values: dict[str, float]) -> dict[str, float]:
    """The measured constants of a model's parameter values, as :class:`FlightModel` fields."""
    return {k: values[k] for k in MEASURED_KEYS}


def turn_rad(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    """The change of heading at b on the way a -> b -> c (0 when a leg has no length)."""
    ux, uy, vx, vy = bx - ax, by - ay, cx - bx, cy - by
    if math.hypot(ux, uy) < 1e-9 or math.hypot(vx, vy) < 1e-9:
        return 0.0
    return abs(math.atan2(ux * vy - uy * vx, ux * vx + uy * vy))
