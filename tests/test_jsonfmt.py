"""The fast writers of the files' text give the very characters the standard library gives."""

from __future__ import annotations

import json
import math
import random
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.export.missionfiles import _num, wpl_row
from uavmission.jsonfmt import TABLE_MIN, dumps_indented, round_exact
from uavmission.mission import MavCmd, MavFrame, MissionItem

_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)  # any unicode: escapes, "nan" and "inf" inside strings too
)
_docs = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=5) | st.tuples(inner, inner) | st.dictionaries(st.text(max_size=6), inner, max_size=5)
    ),
    max_leaves=40,
)


def _either(fn: Any, *args: Any, **kwargs: Any) -> str:
    """The text, or the exception's type and message."""
    try:
        out: str = fn(*args, **kwargs)
        return out
    except (ValueError, TypeError) as exc:
        return f"{type(exc).__name__}: {exc}"


@settings(max_examples=400)
@given(doc=_docs, indent=st.sampled_from([0, 1, 4]))
def test_indented_json_is_the_standard_librarys_text(doc: Any, indent: int) -> None:
    """dumps_indented(doc, k) equals json.dumps(doc, indent=k, allow_nan=False) character for character, or raises
    the same error (NaN and infinity anywhere, nested containers, empty ones, tuples, escapes, big ints)."""
    assert _either(dumps_indented, doc, indent) == _either(json.dumps, doc, indent=indent, allow_nan=False)


def test_indented_json_hands_unknown_keys_and_types_to_json() -> None:
    """Non-string keys (json turns them into strings) and a float subclass are written as json writes them;
    a type json refuses is refused with json's message."""

    class Metres(float):
        pass

    for doc in ({1: "a", 2.5: [1], False: None, None: 0}, [Metres(2.5)], {"x": {1, 2}}):
        assert _either(dumps_indented, doc, 1) == _either(json.dumps, doc, indent=1, allow_nan=False)


def test_a_plan_json_sized_document_round_trips() -> None:
    """A manifest-shaped document of 3,000 waypoints: the same text as json.dumps, and it parses back equal."""
    rng = random.Random(5)
    wps = [
        {"x_m": rng.uniform(-5e3, 5e3), "covers": rng.random() < 0.5, "cell": [k, k + 1], "wait_s": 0.0}
        for k in range(3000)
    ]
    doc = {"tool": "uavmission", "drones": [{"name": "drone-01", "waypoints": wps, "trajectory": [[1.5, 2.0]]}]}
    text = dumps_indented(doc, 1)
    assert text == json.dumps(doc, indent=1, allow_nan=False)
    assert json.loads(text) == doc


@pytest.mark.parametrize("nd", [2, 3, 4, 6, 9])
def test_round_exact_is_pythons_round(nd: int) -> None:
    """round_exact(v, nd) is float(round(float(v), nd)) for every value, sign of zero included: random values of
    every magnitude, exact ties and their neighbours one ulp away, zeros, NaN, infinities, huge values."""
    rng = np.random.default_rng(nd)
    values = [rng.uniform(-s, s, 20_000) for s in (1e-3, 1.0, 180.0, 1e4, 1e7)]
    x = np.concatenate(values)
    ties = (np.floor(x * 10**nd) + 0.5) / 10**nd
    odd = np.array([0.0, -0.0, math.nan, math.inf, -math.inf, 1e300, -1e-300, 2.675, 0.125, -0.125, 1e12, 1e15])
    x = np.concatenate([x, ties, np.nextafter(ties, np.inf), np.nextafter(ties, -np.inf), odd])
    got = round_exact(x, nd)
    want = np.array([float(round(float(v), nd)) for v in x])
    same = (got == want) | (np.isnan(got) & np.isnan(want))
    assert same.all(), x[~same][:5]
    assert (np.signbit(got) == np.signbit(want)).all()
    assert round_exact(x.reshape(-1, 2), nd).shape == (x.size // 2, 2)


def _row_by_fields(seq: int, item: MissionItem, current: bool) -> str:
    """A .waypoints row field by field, each number through _num (how the rows were written before)."""
    p = item.params
    fields = [str(seq), "1" if current else "0", str(int(item.frame)), str(int(item.command))]
    fields += [_num(v, 8) for v in p[:6]] + [_num(p[6], 6), "1" if item.autocontinue else "0"]
    return "\t".join(fields)


def test_a_waypoints_row_is_written_field_by_field() -> None:
    """wpl_row (one format for the row) equals the row of fields formatted one by one: None and NaN as 0,
    no "-0" where a negative value rounds to zero (-4e-9 at 8 decimals, -4e-7 as the altitude), infinities."""
    rng = random.Random(11)
    special = [None, math.nan, 0.0, -0.0, -4e-9, -5e-9, -6e-9, 4e-9, -4e-7, -5e-7, -6e-7, -3.0, 1e20]
    special += [math.inf, -math.inf]
    for _ in range(5000):
        params = [rng.choice(special) if rng.random() < 0.6 else rng.uniform(-1, 1) * 10 ** rng.randint(-10, 3)
                  for _ in range(7)]  # fmt: skip
        item = MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL_RELATIVE_ALT,
                           params=tuple(params), autocontinue=rng.random() < 0.5)  # type: ignore[arg-type]  # fmt: skip
        current = rng.random() < 0.5
        assert wpl_row(7, item, current=current) == _row_by_fields(7, item, current)


_cells = _scalars | st.lists(_scalars, min_size=1, max_size=3) | st.just({"a": 1})  # a nested dict: not a table


@settings(max_examples=300)
@given(
    data=st.data(),
    width=st.integers(1, 4),
    rows=st.integers(TABLE_MIN - 1, TABLE_MIN + 8),
    as_dicts=st.booleans(),
    indent=st.sampled_from([0, 1, 4]),
)
def test_tables_of_records_are_the_standard_librarys_text(
    data: st.DataObject, width: int, rows: int, as_dicts: bool, indent: int
) -> None:
    """A list of records of one shape long enough to be written by one template (waypoints, trajectory rows,
    mission items): the same text as json.dumps, or its error, whatever each column holds (numbers, mixed scalars,
    strings with % and escapes, NaN, flat lists of one or several lengths, a nested dict), with keys holding %
    and, now and then, one row of another shape."""
    keys = data.draw(st.lists(st.text(max_size=4).map(lambda k: "%" + k), min_size=width, max_size=width, unique=True))
    kinds = [data.draw(st.sampled_from(["float", "int", "scalar", "pair", "cell"])) for _ in range(width)]
    strategies = {
        "float": st.floats(allow_nan=False, allow_infinity=False),
        "int": st.integers(-(2**65), 2**65),
        "scalar": _scalars,
        "pair": st.lists(st.floats(allow_nan=False) | st.integers(), min_size=2, max_size=2),
        "cell": _cells,
    }
    table: list[Any] = []
    for _ in range(rows):
        values = [data.draw(strategies[k]) for k in kinds]
        table.append(dict(zip(keys, values, strict=True)) if as_dicts else values)
    if data.draw(st.booleans()):
        table[data.draw(st.integers(0, rows - 1))] = data.draw(_docs)
    doc = {"drones": [{"waypoints": table}]}
    assert _either(dumps_indented, doc, indent) == _either(json.dumps, doc, indent=indent, allow_nan=False)
