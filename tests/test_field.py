"""Field input: the real fields load, and each bad file gives one clear FieldError."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from conftest import BAD_FIELDS
from uavmission.errors import FieldError
from uavmission.field import load_field, localize, rect_field

EXPECTED = {
    "not_a_collection.geojson": "FeatureCollection",
    "no_area.geojson": "role = 'area'",
    "bowtie_area.geojson": "invalid polygon",
    "swapped_lat_lon.geojson": "out of range",
    "base_in_nofly.geojson": "inside no-fly zone tower",
    "unknown_role.geojson": "properties.role",
    "nofly_is_a_point.geojson": "must be a Polygon",
    "not_json.geojson": "not a JSON file",
}


@pytest.mark.parametrize(("name", "phrase"), sorted(EXPECTED.items()))
def test_bad_fields_name_the_file_and_the_problem(name: str, phrase: str) -> None:
    """Each bad field file raises FieldError whose one-line message names the file and the mistake."""
    with pytest.raises(FieldError) as info:
        load_field(BAD_FIELDS / name)
    msg = str(info.value)
    assert name in msg and phrase in msg and "\n" not in msg


def test_every_bad_file_is_covered() -> None:
    """No bad-input data file is left without a test case."""
    assert {p.name for p in BAD_FIELDS.glob("*.geojson")} == set(EXPECTED)


def test_missing_file_is_a_field_error(tmp_path: Path) -> None:
    """A path that does not exist gives 'no such file' with the path."""
    with pytest.raises(FieldError, match="no such file"):
        load_field(tmp_path / "nope.geojson")


def test_pennovation_has_its_four_no_fly_zones(pennovation_field_path: Path) -> None:
    """The Pennovation field reads with its area, four no-fly polygons and one base."""
    fld = load_field(pennovation_field_path)
    assert len(fld.nofly) == 4 and len(fld.bases) == 1
    lf = localize(fld)
    minx, miny, maxx, maxy = lf.area.bounds
    assert 230 < maxx - minx < 255 and 290 < maxy - miny < 310  # 242 x 300 m per shared/fields/README.md


def test_rect_field_is_axis_aligned_in_its_frame() -> None:
    """A --rect field is an exact L x W box in its local frame, centred on the origin of the frame."""
    lf = localize(rect_field(length_m=950, width_m=600, origin_lat_deg=60.0, origin_lon_deg=10.0))
    minx, miny, maxx, maxy = lf.area.bounds
    assert abs(maxx - minx - 950) < 1e-6 and abs(maxy - miny - 600) < 1e-6
    assert abs(lf.area.area - 950 * 600) < 1e-3


def test_rect_obstacles_are_deterministic_cells() -> None:
    """The same seed draws the same obstacle cells; another seed draws others."""
    a = rect_field(length_m=500, width_m=500, origin_lat_deg=1, origin_lon_deg=1, obstacles=5, seed=7)
    b = rect_field(length_m=500, width_m=500, origin_lat_deg=1, origin_lon_deg=1, obstacles=5, seed=7)
    c = rect_field(length_m=500, width_m=500, origin_lat_deg=1, origin_lon_deg=1, obstacles=5, seed=8)
    assert [z.name for z in a.nofly] == [z.name for z in b.nofly] != [z.name for z in c.nofly]


QGC_PLAN = Path(__file__).resolve().parent / "fields" / "pennovation_qgc.plan"


def test_a_real_qgc_plan_is_a_field(pennovation_field_path: Path) -> None:
    """A QGroundControl .plan reads as a field: inclusion = area, exclusions = no-fly, rally points = bases."""
    fld = load_field(QGC_PLAN)
    assert len(fld.nofly) == 4 and [b.name for b in fld.bases] == [f"rally-{k}" for k in range(1, 6)]
    geo = load_field(pennovation_field_path)  # the same site, converted by hand to GeoJSON
    assert fld.area.symmetric_difference(geo.area).area < 1e-3 * geo.area.area


def test_a_plan_without_inclusion_fence_is_refused(tmp_path: Path) -> None:
    """A .plan with no inclusion polygon says to draw the work area as one."""
    bad = tmp_path / "nofence.plan"
    bad.write_text('{"fileType": "Plan", "geoFence": {"polygons": []}, "mission": {}, "rallyPoints": {}}')
    with pytest.raises(FieldError, match="inclusion"):
        load_field(bad)


def test_rect_origin_is_the_south_west_corner() -> None:
    """--origin is the rectangle's south-west corner to the millimetre, even for 10 km at 60 degrees north."""
    fld = rect_field(length_m=10_000, width_m=8_000, origin_lat_deg=60.0, origin_lon_deg=10.0)
    lf = localize(fld)
    minx, miny, _, _ = lf.area.bounds
    x, y = lf.frame.to_local([10.0], [60.0])
    assert abs(x[0] - minx) < 1e-3 and abs(y[0] - miny) < 1e-3


def test_plan_circles_and_takeoff_base(tmp_path: Path) -> None:
    """A .plan's exclusion circle becomes a no-fly polygon, and without rally points its TAKEOFF is the base."""
    doc = json.loads(QGC_PLAN.read_text())
    lat, lon = doc["rallyPoints"]["points"][3][:2]  # about 130 m from the TAKEOFF position
    doc["geoFence"]["circles"] = [{"circle": {"center": [lat, lon], "radius": 15.0}, "inclusion": False, "version": 1}]
    doc["rallyPoints"]["points"] = []
    path = tmp_path / "circle.plan"
    path.write_text(json.dumps(doc))
    fld = load_field(path)
    assert len(fld.nofly) == 5 and [b.name for b in fld.bases] == ["takeoff"]
    disc = localize(fld).nofly[-1][1]
    assert abs(disc.area - math.pi * 15.0**2) < 0.01 * math.pi * 15.0**2  # a 64-gon of radius 15 m
