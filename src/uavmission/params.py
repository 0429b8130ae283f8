"""Planning parameters (the paper's Table 1 and section IV defaults)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

from .camera import Survey
from .errors import ParameterError
from .flight import FLIGHT_MODELS, FlightModel, model_for, model_values

CAPTURES = ("hover", "distance")
LEGAL_CEILING_M = 120.0  # EU (EASA open category), UK CAA and US FAA Part 107: 120 m / 400 ft above ground


@dataclass(frozen=True, kw_only=True)
class PlanParams:
    """Everything that shapes a plan besides the field itself.

    Defaults are the paper's section IV values: R = 25 m, V = 5 m/s, HT = 1 s,
    SEL = 0.110 %/s at 5 m/s, HTEL = 0.0757 %/s, E = 100 %.
    """

    drones: int = 8
    radius_m: float = 25.0
    speed_m_s: float = 5.0
    hover_s: float = 1.0
    flight_drain_pct_s: float = 0.110
    hover_drain_pct_s: float = 0.0757
    battery_pct: float = 100.0
    altitude_m: float = 30.0
    heading_deg: float = 0.0
    max_cells: int = 4_000_000
    allow_partial: bool = False
    flight_model: str = "paper"  # paper | ardupilot | px4 (flight/)
    reserve_pct: float = 0.0  # kept free in every battery
    model_params: tuple[tuple[str, float], ...] = ()  # overrides of the flight model's parameters
    separation_m: float = 10.0  # no two drones closer horizontally ...
    vertical_separation_m: float = 5.0  # ... while this close vertically
    swap_s: float = 120.0  # a landed drone's battery swap, before its next sortie takes off
    max_sorties: int = 1  # sorties per drone at most (0: no limit); 1, the paper's: one battery each
    batteries: int = 0  # charged batteries in all (0: no limit)
    wait_room_s: float | None = None  # waiting every sortie keeps battery for (None: 10 s; 0 in the campaign search)
    capture: str = "hover"  # hover: stop at every covered cell | distance: fly through, camera triggered by distance
    camera: Survey | None = None  # the camera's footprint and spacings (camera.py); then radius_m = line spacing / 2
    boundary_margin_m: float = 0.0  # routes stay inside the area grown by this (boundary.py)

    def __post_init__(self) -> None:
        positive = {
            "drones": self.drones,
            "radius_m": self.radius_m,
            "speed_m_s": self.speed_m_s,
            "flight_drain_pct_s": self.flight_drain_pct_s,
            "battery_pct": self.battery_pct,
            "altitude_m": self.altitude_m,
            "max_cells": self.max_cells,
        }
        for name, value in positive.items():
            if not value > 0 or (isinstance(value, float) and math.isnan(value)):
                raise ParameterError(name, f"expected {name} > 0, got {value}")
        for name in ("radius_m", "speed_m_s", "flight_drain_pct_s", "altitude_m"):
            if math.isinf(getattr(self, name)):
                raise ParameterError(name, f"expected a finite {name}, got inf")
        if not self.hover_s >= 0 or math.isinf(self.hover_s):
            raise ParameterError("hover_s", f"expected hover_s >= 0, got {self.hover_s}")
        if not self.hover_drain_pct_s > 0 or math.isinf(self.hover_drain_pct_s):
            raise ParameterError("hover_drain_pct_s", f"expected hover_drain_pct_s > 0, got {self.hover_drain_pct_s}")
        if math.isfinite(self.battery_pct) and self.battery_pct > 100:
            raise ParameterError(
                "battery_pct", f"expected a battery of at most 100 % (inf: no limit), got {self.battery_pct:g}"
            )
        if not math.isfinite(self.heading_deg):
            raise ParameterError("heading_deg", f"expected a finite heading, got {self.heading_deg}")
        if int(self.drones) != self.drones:
            raise ParameterError("drones", f"expected a whole number of drones, got {self.drones}")
        if self.flight_model not in FLIGHT_MODELS:
            raise ParameterError(
                "flight_model", f"unknown flight model {self.flight_model!r}; choose one of {', '.join(FLIGHT_MODELS)}"
            )
        model_values(self.flight_model, dict(self.model_params))  # names and ranges
        if not (0 <= self.reserve_pct < self.battery_pct) or math.isinf(self.reserve_pct):
            raise ParameterError(
                "reserve_pct", f"expected 0 <= reserve_pct < battery_pct ({self.battery_pct:g}), got {self.reserve_pct}"
            )
        if not (self.swap_s >= 0 and math.isfinite(self.swap_s)):
            raise ParameterError("swap_s", f"expected a finite swap time >= 0 s, got {self.swap_s}")
        for name in ("max_sorties", "batteries"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 0:
                raise ParameterError(name, f"expected a whole number >= 0 for {name} (0: no limit), got {v}")
        if self.batteries and self.batteries < self.drones:
            raise ParameterError(
                "batteries", f"{self.batteries} batteries for {self.drones} drones: give at least one per drone"
            )
        if self.wait_room_s is not None and not (self.wait_room_s >= 0 and math.isfinite(self.wait_room_s)):
            raise ParameterError("wait_room_s", f"expected a finite wait room >= 0 s, got {self.wait_room_s}")
        for name in ("separation_m", "vertical_separation_m", "boundary_margin_m"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ParameterError(name, f"expected a finite {name} >= 0, got {v}")
        self._check_capture()

    def _check_capture(self) -> None:
        if self.capture not in CAPTURES:
            raise ParameterError("capture", f"expected capture {' or '.join(CAPTURES)}, got {self.capture!r}")
        if self.capture == "distance" and self.hover_s != 0:
            raise ParameterError(
                "hover_s",
                f"capture distance flies through the cells without stopping: expected hover_s 0, got {self.hover_s:g}",
            )
        cam = self.camera
        if cam is not None:
            if not math.isclose(cam.line_spacing_m, self.cell_m, rel_tol=1e-9):
                raise ParameterError(
                    "radius_m",
                    f"with a camera the cell side is its line spacing {cam.line_spacing_m:g} m, got {self.cell_m:g} m",
                )
            if not math.isclose(cam.altitude_m, self.altitude_m, rel_tol=1e-9):
                raise ParameterError(
                    "altitude_m",
                    f"the camera is computed at {cam.altitude_m:g} m, the plan flies at {self.altitude_m:g} m",
                )

    @property
    def cell_m(self) -> float:
        """Cell side D = 2R."""
        return 2.0 * self.radius_m

    @property
    def usable_pct(self) -> float:
        """The battery a sortie may use: battery minus the reserve."""
        return self.battery_pct - self.reserve_pct

    @property
    def trigger_distance_m(self) -> float | None:
        """The camera trigger distance with ``capture`` distance: the camera's photo spacing, else the
        cell side D (one photo per cell, as many as hovering takes); None with ``capture`` hover."""
        if self.capture != "distance":
            return None
        return self.camera.photo_spacing_m if self.camera is not None else self.cell_m

    def flight(self) -> FlightModel:
        """The flight model these parameters time sorties with."""
        return _model(self.flight_model, self.speed_m_s, self.model_params)

    def to_json(self) -> dict[str, Any]:
        """The parameters for the manifest (an infinite battery is written as null)."""
        out = asdict(self)
        if math.isinf(self.battery_pct):
            out["battery_pct"] = None
        del out["model_params"]
        out["flight_model_params"] = dict(self.flight().params)
        del out["camera"]  # plan.json has it as its own key, `camera`
        out["trigger_distance_m"] = self.trigger_distance_m
        return out


@lru_cache(maxsize=64)
def _model(name: str, speed_m_s: float, overrides: tuple[tuple[str, float], ...]) -> FlightModel:
    return model_for(name, speed_m_s, dict(overrides))
