"""Flown tracks: ``<name>.csv`` (time_s, lat_deg, lon_deg, alt_rel_m, battery_pct, phase) and GeoJSON."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .model import TrackPoint

CSV_FIELDS = ("time_s", "lat_deg", "lon_deg", "alt_rel_m", "battery_pct", "phase")


def write_track(folder: Path, name: str, points: list[TrackPoint]) -> tuple[Path, Path]:
    """Write the track as CSV and as a GeoJSON LineString; return both paths."""
    folder.mkdir(parents=True, exist_ok=True)
    csv_path, geo_path = folder / f"{name}.csv", folder / f"{name}.geojson"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_FIELDS)
        for p in points:
            w.writerow(
                (f"{p.time_s:.3f}", f"{p.lat_deg:.9f}", f"{p.lon_deg:.9f}", f"{p.alt_rel_m:.3f}",
                 f"{p.battery_pct:.4f}", p.phase)
            )  # fmt: skip
    feature = {
        "type": "Feature",
        "properties": {
            "name": name,
            "time_s": [round(p.time_s, 3) for p in points],
            "battery_pct": [round(p.battery_pct, 4) for p in points],
        },
        "geometry": {
            "type": "LineString",
            "coordinates": [[p.lon_deg, p.lat_deg, round(p.alt_rel_m, 3)] for p in points],
        },
    }
    doc = {"type": "FeatureCollection", "features": [feature]}
    geo_path.write_text(json.dumps(doc, allow_nan=False) + "\n", encoding="utf-8")
    return csv_path, geo_path


def read_track(path: Path) -> list[TrackPoint]:
    """Read a track CSV written by :func:`write_track`."""
    with path.open(encoding="utf-8") as fh:
        return [
            TrackPoint(
                time_s=float(r["time_s"]),
                lat_deg=float(r["lat_deg"]),
                lon_deg=float(r["lon_deg"]),
                alt_rel_m=float(r["alt_rel_m"]),
                battery_pct=float(r["battery_pct"]),
                phase=r["phase"],
            )
            for r in csv.DictReader(fh)
        ]
