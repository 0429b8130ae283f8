"""Local metric frame: WGS84 degrees <-> metres on a tangent plane.

The only module that imports pyproj. The frame is an azimuthal equidistant
projection centred on the field, x east and y true north (not UTM, whose
grid north is rotated), optionally turned by ``heading_deg`` so the grid
can follow a field's long side: with heading h, the frame's +y axis points
h degrees clockwise from true north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from pyproj import Geod, Transformer

FloatArray = npt.NDArray[np.float64]

_GEOD = Geod(ellps="WGS84")


@dataclass(frozen=True, kw_only=True)
class LocalFrame:
    """A tangent plane at (``lat0_deg``, ``lon0_deg``), metres, turned by ``heading_deg``."""

    lat0_deg: float
    lon0_deg: float
    heading_deg: float = 0.0
    _fwd: Transformer = field(init=False, repr=False, compare=False)
    _inv: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        fwd, inv = _transformers(self.proj4)
        object.__setattr__(self, "_fwd", fwd)
        object.__setattr__(self, "_inv", inv)

    @property
    def proj4(self) -> str:
        return (
            f"+proj=aeqd +lat_0={self.lat0_deg:.10f} +lon_0={self.lon0_deg:.10f} "
            "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
        )

    def to_local(self, lon_deg: npt.ArrayLike, lat_deg: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Degrees (lon, lat) to frame metres (x, y)."""
        e, n = self._fwd.transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        e = np.asarray(e, dtype=np.float64)
        n = np.asarray(n, dtype=np.float64)
        if self.heading_deg == 0.0:
            return e, n
        h = math.radians(self.heading_deg)
        c, s = math.cos(h), math.sin(h)
        return c * e - s * n, s * e + c * n

    def to_geodetic(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Frame metres (x, y) to degrees (lon, lat)."""
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        if self.heading_deg != 0.0:
            h = math.radians(self.heading_deg)
            c, s = math.cos(h), math.sin(h)
            x, y = c * x + s * y, -s * x + c * y
        lon, lat = self._inv.transform(x, y)
        return np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)

    def to_json(self) -> dict[str, object]:
        return {
            "kind": "aeqd",
            "lat0_deg": self.lat0_deg,
            "lon0_deg": self.lon0_deg,
            "heading_deg": self.heading_deg,
            "proj4": self.proj4,
        }


@lru_cache(maxsize=64)
def _transformers(proj4: str) -> tuple[Transformer, Transformer]:
    """WGS84 <-> ``proj4`` transformers; building one costs ~10 ms, so frames share them."""
    fwd = Transformer.from_crs("EPSG:4326", proj4, always_xy=True)
    inv = Transformer.from_crs(proj4, "EPSG:4326", always_xy=True)
    return fwd, inv


def offset_deg(lat_deg: float, lon_deg: float, east_m: float, north_m: float) -> tuple[float, float]:
    """The point ``east_m``, ``north_m`` from (lat, lon) along geodesics: (lat, lon)."""
    dist = math.hypot(east_m, north_m)
    if dist == 0.0:
        return lat_deg, lon_deg
    az = math.degrees(math.atan2(east_m, north_m))
    lon, lat, _ = _GEOD.fwd(lon_deg, lat_deg, az, dist)
    return float(lat), float(lon)


def geodesic_distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Distance along the WGS84 ellipsoid, metres."""
    _, _, dist = _GEOD.inv(lon1, lat1, lon2, lat2)
    return float(dist)
