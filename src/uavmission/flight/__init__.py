"""Flight models, one per firmware: how long a sortie takes and what it drains.

| name        | what                                                                 |
|-------------|----------------------------------------------------------------------|
| `paper`     | the paper's: length / V + hovers (no acceleration, climb or landing) |
| `ardupilot` | ArduCopter's S-curves, climb, descent and landing, measured on SITL  |
| `px4`       | PX4's, measured on SIH                                               |

:func:`model_for` builds one from its name, the mission speed and any
parameter overrides (firmware parameter names, in the firmware's units, or
our measured constants such as ``stop_settle_s``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import ModuleType

from ..errors import ParameterError
from . import ardupilot, paper, px4
from .base import FlightModel, Phases, turn_rad
from .timeline import Event, Piece, Timeline, sortie_timeline

_MODULES: dict[str, ModuleType] = {"paper": paper, "ardupilot": ardupilot, "px4": px4}
FLIGHT_MODELS = tuple(_MODULES)


def model_values(name: str, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
    """The model's parameters: firmware defaults and measured constants, then ``overrides``."""
    mod = _module(name)
    values = {**mod.FIRMWARE_DEFAULTS, **mod.MEASURED}
    for key, value in (overrides or {}).items():
        if key not in values:
            known = ", ".join(values) or "none"
            raise ParameterError("model-param", f"the {name} flight model has no parameter {key!r}; it has {known}")
        if not value >= 0:
            raise ParameterError("model-param", f"expected {key} >= 0, got {value}")
        values[key] = float(value)
    return values


def model_for(name: str, speed_m_s: float, overrides: Mapping[str, float] | None = None) -> FlightModel:
    """The named flight model at mission speed ``speed_m_s``."""
    build: Callable[[float, dict[str, float]], FlightModel] = _module(name).build
    try:
        return build(speed_m_s, model_values(name, overrides))
    except ValueError as exc:  # a limit of 0 from an override
        raise ParameterError("model-param", str(exc)) from None


def _module(name: str) -> ModuleType:
    if name not in _MODULES:
        raise ParameterError("flight-model", f"unknown flight model {name!r}; choose one of {', '.join(_MODULES)}")
    return _MODULES[name]


__all__ = [
    "FLIGHT_MODELS",
    "Event",
    "FlightModel",
    "Phases",
    "Piece",
    "Timeline",
    "model_for",
    "model_values",
    "sortie_timeline",
    "turn_rad",
]
