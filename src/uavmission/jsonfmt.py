"""The files' numbers and JSON text, fast on large plans, the same characters as before.

* :func:`dumps_indented` is ``json.dumps(obj, indent=k, allow_nan=False)``
  character for character. The standard library encodes indented JSON in
  pure Python (its C encoder only writes compact text), 4 s for the
  ``plan.json`` of 40,000 cells; this writer joins each container's items
  in one step and uses the same C string escaping and ``float.__repr__``,
  about twice as fast. Anything it does not know (a non-string key, a type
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
