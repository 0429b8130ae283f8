"""Near-misses between the fleet's vehicles: closer than ``separation_m`` horizontally while
closer than ``vertical_m`` vertically (plan.json ``params.separation_m`` / ``vertical_separation_m``,
defaults 10 m and 5 m, the "real fleet" issue's rule).

Checked while any vehicle of the fleet is flying -- from the first take-off to the last
landing, on the ground too (a drone waiting on a pad another drone lands on is a near-miss).
A near-miss is one episode per pair: from the moment the pair comes within both limits until
it leaves them, with its closest approach.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

DEFAULT_SEPARATION_M = 10.0
DEFAULT_VERTICAL_SEPARATION_M = 5.0
CSV_FIELDS = (
    "drone_a", "drone_b", "start_s", "end_s", "min_horizontal_m", "vertical_m", "time_s", "lat_deg", "lon_deg",
)  # fmt: skip
_M_PER_DEG_LAT = 111_320.0


@dataclass(kw_only=True)
class NearMiss:
    """One episode; ``time_s``, ``min_horizontal_m``, ``vertical_m`` and the position at the closest approach."""

    drone_a: str
    drone_b: str
    start_s: float
    end_s: float
    min_horizontal_m: float
    vertical_m: float
    time_s: float
    lat_deg: float
    lon_deg: float

    def describe(self) -> str:
        return (
            f"near miss: {self.drone_a} and {self.drone_b} {self.min_horizontal_m:.1f} m apart horizontally, "
            f"{self.vertical_m:.1f} m vertically, at t={self.time_s:.1f} s ({self.lat_deg:.7f},{self.lon_deg:.7f})"
        )


@dataclass(frozen=True, kw_only=True)
class Where:
    """A vehicle's position at one moment."""

    name: str
    lat_deg: float
    lon_deg: float
    alt_rel_m: float


def horizontal_m(a: Where, b: Where) -> float:
    """Local flat-earth distance; exact enough below a few hundred metres, where it matters."""
    k = math.cos(math.radians((a.lat_deg + b.lat_deg) / 2.0))
    return math.hypot((b.lat_deg - a.lat_deg) * _M_PER_DEG_LAT, (b.lon_deg - a.lon_deg) * _M_PER_DEG_LAT * k)


class NearMissMonitor:
    """Feed :meth:`update` the fleet's positions; read ``episodes`` (closed and open)."""

    def __init__(self, separation_m: float = DEFAULT_SEPARATION_M, vertical_m: float = DEFAULT_VERTICAL_SEPARATION_M):
        if not separation_m > 0 or not vertical_m > 0:
            raise ValueError("expected separations > 0 m")
        self.separation_m = separation_m
        self.vertical_m = vertical_m
        self.episodes: list[NearMiss] = []
        self._open: dict[tuple[str, str], NearMiss] = {}

    def update(self, time_s: float, where: list[Where]) -> list[NearMiss]:
        """Check every pair at ``time_s``; return the episodes that began now."""
        began: list[NearMiss] = []
        close_now: set[tuple[str, str]] = set()
        for i, a in enumerate(where):
            for b in where[i + 1 :]:
                h = horizontal_m(a, b)
                v = abs(a.alt_rel_m - b.alt_rel_m)
                if h >= self.separation_m or v >= self.vertical_m:
                    continue
                pair = (a.name, b.name)
                close_now.add(pair)
                lat, lon = (a.lat_deg + b.lat_deg) / 2.0, (a.lon_deg + b.lon_deg) / 2.0
                ep = self._open.get(pair)
                if ep is None:
                    ep = NearMiss(drone_a=a.name, drone_b=b.name, start_s=time_s, end_s=time_s, min_horizontal_m=h,
                                  vertical_m=v, time_s=time_s, lat_deg=lat, lon_deg=lon)  # fmt: skip
                    self._open[pair] = ep
                    self.episodes.append(ep)
                    began.append(ep)
                ep.end_s = time_s
                if h < ep.min_horizontal_m:
                    ep.min_horizontal_m, ep.vertical_m, ep.time_s, ep.lat_deg, ep.lon_deg = h, v, time_s, lat, lon
        for pair in set(self._open) - close_now:
            del self._open[pair]
        return began

    def pause(self) -> None:
        """Nobody flies: open episodes end here."""
        self._open.clear()

    def write_csv(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(CSV_FIELDS)
            for e in self.episodes:
                w.writerow(
                    (e.drone_a, e.drone_b, f"{e.start_s:.2f}", f"{e.end_s:.2f}", f"{e.min_horizontal_m:.2f}",
                     f"{e.vertical_m:.2f}", f"{e.time_s:.2f}", f"{e.lat_deg:.7f}", f"{e.lon_deg:.7f}")
                )  # fmt: skip
        return path
