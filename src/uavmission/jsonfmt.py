"""The files' numbers and JSON text, fast on large plans, the same characters as before.

* :func:`dumps_indented` is ``json.dumps(obj, indent=k, allow_nan=False)``
  character for character. The standard library encodes indented JSON in
  pure Python (its C encoder only writes compact text), 4 s for the
  ``plan.json`` of 40,000 cells; this writer joins each container's items
  in one step and uses the same C string escaping and ``float.__repr__``,
  about twice as fast; a list of at least :data:`TABLE_MIN` records of one
  shape (dicts with the same keys in the same order, or lists of one length,
  whose values are scalars or flat lists of scalars: waypoints, trajectory
  rows, mission items) is written as a table, one ``%`` template filled per
  row, column by column (``%r`` is ``repr``: the same float and int text).
  Anything it does not know (a non-string key, a type
  json would hand to ``default``, a text holding "nan" or "inf", which a
  float that is not JSON leaves) goes to ``json.dumps`` itself, which then
  writes it or raises as it always did.
* :func:`round_exact` is ``[float(round(float(v), nd)) for v in values]``
  for an array at once: ``rint(v * 10**nd) / 10**nd``, which is the same
  double wherever the product is far from a tie (its rounding error is far
  below the distance to one); the few values near a tie, huge or not finite
  are rounded by ``round`` itself.
"""

from __future__ import annotations

import json
from json.encoder import encode_basestring_ascii
from typing import Any

import numpy as np
import numpy.typing as npt

TIE_MARGIN = 1e-3  # |fraction - 1/2| below this: leave it to round()
EXACT_BELOW = 1e12  # |v * 10**nd| below this: the product's error (< 2e-4) is far below TIE_MARGIN

TABLE_MIN = 16  # rows from which a list of records of one shape is written by one template

_float_repr = float.__repr__
_int_repr = int.__repr__


class _Unsupported(Exception):
    """Something :func:`dumps_indented` leaves to ``json.dumps``."""


def dumps_indented(obj: Any, indent: int) -> str:
    """``json.dumps(obj, indent=indent, allow_nan=False)``, the same text, faster on large documents."""
    try:
        text = _encode(obj, "\n", " " * indent)
    except (_Unsupported, RecursionError):
        return json.dumps(obj, indent=indent, allow_nan=False)
    if "nan" in text or "inf" in text:  # perhaps a float that is not JSON (or only a string holding the letters)
        return json.dumps(obj, indent=indent, allow_nan=False)
    return text


_SCALARS: dict[type, Any] = {  # exactly these types (subclasses go the long way, as json treats them)
    float: _float_repr,  # NaN and infinity come out as nan / inf: dumps_indented looks for them
    int: _int_repr,
    str: encode_basestring_ascii,
    bool: {True: "true", False: "false"}.__getitem__,
    type(None): lambda _: "null",
}
_KEYS: dict[str, str] = {}  # key -> its text and ": "


def _key(k: Any) -> str:
    if not isinstance(k, str):
        raise _Unsupported
    text = _KEYS.get(k)
    if text is None:
        text = encode_basestring_ascii(k) + ": "
        if len(_KEYS) < 10_000:
            _KEYS[k] = text
    return text


def _encode(o: Any, nl: str, step: str) -> str:
    """``o`` at the indentation ``nl`` (a newline and the current level's spaces); ``step``: one level."""
    kind = type(o)
    scalar = _SCALARS.get(kind)
    if scalar is not None:
        out: str = scalar(o)
        return out
    inner = nl + step
    get = _SCALARS.get
    if kind is list:  # the usual containers first (a subclass takes the long way below, as json does)
        if not o:
            return "[]"
        if len(o) >= TABLE_MIN and (table := _table(o, inner, step)) is not None:
            return "[" + inner + table + nl + "]"
        parts = [f(v) if (f := get(type(v))) is not None else _encode(v, inner, step) for v in o]
        return "[" + inner + ("," + inner).join(parts) + nl + "]"
    if kind is dict:
        return _encode_dict(o, nl, inner, step)
    if isinstance(o, str):
        return encode_basestring_ascii(o)
    if o is None:
        return "null"
    if o is True:
        return "true"
    if o is False:
        return "false"
    if isinstance(o, int):
        return _int_repr(o)
    if isinstance(o, float):
        return _float_repr(o)
    if isinstance(o, list | tuple):
        if not o:
            return "[]"
        parts = [f(v) if (f := get(type(v))) is not None else _encode(v, inner, step) for v in o]
        return "[" + inner + ("," + inner).join(parts) + nl + "]"
    if isinstance(o, dict):
        return _encode_dict(o, nl, inner, step)
    raise _Unsupported


def _encode_dict(o: dict[Any, Any], nl: str, inner: str, step: str) -> str:
    if not o:
        return "{}"
    keys = _KEYS
    get = _SCALARS.get
    parts = [
        (keys.get(k) or _key(k)) + (f(v) if (f := get(type(v))) is not None else _encode(v, inner, step))
        for k, v in o.items()
    ]
    return "{" + inner + ("," + inner).join(parts) + nl + "}"


_NUMBERS = frozenset((float, int))  # exactly these: "%r" writes them as their own repr does
_SCALAR_TYPES = frozenset(_SCALARS)


def _scalar_text(v: Any) -> str:
    out: str = _SCALARS[type(v)](v)
    return out


def _table(rows: list[Any], nl: str, step: str) -> str | None:
    """The items of ``rows`` (each at the indentation ``nl``) joined as :func:`_encode` joins them, when they are
    records of one shape (see the module docstring); None when they are not (or hold something else)."""
    kinds = set(map(type, rows))
    if len(kinds) != 1:
        return None
    kind = kinds.pop()
    inner = nl + step
    if kind is dict:
        shapes = set(map(tuple, map(dict.keys, rows)))
        if len(shapes) != 1:
            return None
        names = shapes.pop()
        if not names or not all(type(k) is str for k in names):
            return None
        cols = list(zip(*map(dict.values, rows), strict=True))
        opening, closing = "{", "}"
    elif kind is list:
        widths = set(map(len, rows))
        if len(widths) != 1 or 0 in widths:
            return None
        names = None
        cols = list(zip(*rows, strict=True))
        opening, closing = "[", "]"
    else:
        return None
    pieces: list[str] = []
    args: list[Any] = []
    for col in cols:
        got = _column(col, inner, step)
        if got is None:
            return None
        pieces.append(got[0])
        args += got[1]
    if names is not None:
        pieces = [_key(k).replace("%", "%%") + p for k, p in zip(names, pieces, strict=True)]
    template = opening + inner + ("," + inner).join(pieces) + nl + closing
    return ("," + nl).join(map(template.__mod__, zip(*args, strict=True)))


def _column(col: tuple[Any, ...], nl: str, step: str, *, nested: bool = False) -> tuple[str, list[Any]] | None:
    """One field of every record (at the indentation ``nl``): its template and the columns that fill it."""
    types = set(map(type, col))
    if types <= _NUMBERS:
        return "%r", [col]
    if types <= _SCALAR_TYPES:
        return "%s", [list(map(_scalar_text, col))]
    if nested or types != {list}:
        return None
    widths = set(map(len, col))
    if len(widths) != 1 or 0 in widths:
        return None
    inner = nl + step
    pieces: list[str] = []
    args: list[Any] = []
    for sub in zip(*col, strict=True):
        got = _column(sub, inner, step, nested=True)
        if got is None:
            return None
        pieces.append(got[0])
        args += got[1]
    return "[" + inner + ("," + inner).join(pieces) + nl + "]", args


def round_exact(values: npt.ArrayLike, nd: int) -> npt.NDArray[np.float64]:
    """``float(round(float(v), nd))`` for every value (``nd`` >= 0), as an array of the same shape."""
    x = np.asarray(values, dtype=np.float64)
    scale = 10.0**nd
    with np.errstate(invalid="ignore", over="ignore"):
        s = x * scale
        k = np.rint(s)
        frac = s - np.floor(s)
        odd = ~(np.abs(s) < EXACT_BELOW) | (np.abs(frac - 0.5) < TIE_MARGIN)  # NaN, inf, huge, near a tie
    out: npt.NDArray[np.float64] = k / scale
    if odd.any():
        flat, src = out.reshape(-1), x.reshape(-1)
        for q in np.flatnonzero(odd.reshape(-1)).tolist():
            flat[q] = round(float(src[q]), nd)
    return out
