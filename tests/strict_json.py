"""A strict JSON parser for the tests: ``NaN``, ``Infinity`` and ``-Infinity`` are errors,
as they are for JavaScript's ``JSON.parse`` and ``jq`` (RFC 8259 has no such numbers)."""

from __future__ import annotations

import json
from typing import Any


def _refuse(constant: str) -> Any:
    raise ValueError(f"not strict JSON: {constant}")


def loads(text: str) -> Any:
    return json.loads(text, parse_constant=_refuse)
