"""JSON helpers: results written as strict JSON (NaN/inf become null, numpy scalars plain)."""

from __future__ import annotations

import math
from typing import Any


def json_safe(value: Any) -> Any:
    """``value`` with NaN/inf replaced by None and numpy scalars by Python ones, recursively."""
    if hasattr(value, "item") and callable(value.item) and not isinstance(value, dict | list):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value
