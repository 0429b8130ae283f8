"""The energy model (paper section III, Table 1): the one formula for battery use.

Energy, in % of a full battery = SEL * seconds flying + HTEL * seconds hovering.
Works on floats and on numpy arrays alike (the assignment's prefix tables).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
import numpy.typing as npt

from .params import PlanParams

Seconds = TypeVar("Seconds", float, npt.NDArray[np.float64])


def energy_pct(params: PlanParams, flight_s: Seconds, hover_s: Seconds) -> Seconds:
    """Battery used (%) by ``flight_s`` seconds of flight and ``hover_s`` seconds of hovering."""
    return params.flight_drain_pct_s * flight_s + params.hover_drain_pct_s * hover_s
