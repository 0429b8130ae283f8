"""Time and energy of flying and hovering (paper eq. 4-5 and Table 1).

Time of a route = straight-line length / V + hovers; energy (% of a full
battery) = SEL * flight seconds + HTEL * hover seconds.
"""

from __future__ import annotations

from .params import PlanParams


def energy_pct(params: PlanParams, flight_s: float, hover_s: float) -> float:
    return params.flight_drain_pct_s * flight_s + params.hover_drain_pct_s * hover_s


def max_sortie_s(params: PlanParams) -> float:
    """The longest a drone can fly (all moving) on a full battery."""
    return params.battery_pct / params.flight_drain_pct_s
