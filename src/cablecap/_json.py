"""Strict JSON (RFC 8259) for everything cablecap writes: no ``NaN``, no ``Infinity``.

Python's :func:`json.dumps` writes a non-finite float as ``NaN`` or ``Infinity``, which
strict parsers (JavaScript's ``JSON.parse``, ``jq``) reject. Here such a number becomes
``null`` and, where it is the value of a key, a ``<key>_note`` beside it says why: the
caller's reason for that key, or what the number was ("infinite", "not a number").
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: The note beside a non-finite value that the caller gives no reason for.
_DEFAULT_NOTE = {"nan": "not a number: undefined here", "inf": "+infinity", "-inf": "-infinity"}


def _kind(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _plain(value: Any, notes: Mapping[str, str]) -> Any:
    """``value`` with NumPy scalars and arrays as Python ones and non-finite floats as None."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            plain = _plain(item, notes)
            out[str(key)] = plain
            raw = item.item() if isinstance(item, np.generic) else item
            if isinstance(raw, float) and not math.isfinite(raw):
                out[f"{key}_note"] = notes.get(str(key), _DEFAULT_NOTE[_kind(raw)])
        return out
    if isinstance(value, list | tuple):
        return [_plain(item, notes) for item in value]
    return value


def dumps(value: Any, *, notes: Mapping[str, str] | None = None, indent: int | None = 2) -> str:
    """``value`` as strict JSON: every non-finite float ``null``, with ``<key>_note`` beside
    it (``notes[key]`` where given); NumPy scalars and arrays as plain numbers and lists."""
    return json.dumps(_plain(value, notes or {}), indent=indent, allow_nan=False)
