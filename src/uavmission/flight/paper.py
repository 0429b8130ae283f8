"""The paper's flight model (section III): straight lines at speed V, hovers, nothing else.

No acceleration, no climb, no landing: a sortie takes its horizontal length
/ V plus its hovers. It is what the paper's comparison and our experiments
use; it under-estimates a real flight by 40–90 % (see ``ardupilot.py``).
"""

from __future__ import annotations

from .base import FlightModel

FIRMWARE_DEFAULTS: dict[str, float] = {}
MEASURED: dict[str, float] = {}


def build(speed_m_s: float, values: dict[str, float]) -> FlightModel:
    return FlightModel(name="paper", speed_m_s=speed_m_s, horizontal=None, climb=None, params=dict(values))
