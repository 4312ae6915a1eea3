"""JSON-safe values: JSON has no NaN or infinity."""

from __future__ import annotations

import math
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON has no NaN or infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj``: non-finite floats become null (``finite``), and anything else
    that JSON cannot hold raises (``allow_nan=False``) instead of writing NaN or Infinity, which
    no strict JSON reader accepts."""
    import json

    return json.dumps(finite(obj), allow_nan=False, **kwargs)
