"""Turn results into plain JSON values (for summary.json and the dashboard's export)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["json_safe"]


def json_safe(obj: Any) -> Any:
    """Recursive JSON-safe copy of ``obj``.

    numpy arrays and scalars become Python lists and numbers, NaN and ±inf
    become ``None`` (JSON has neither), complex numbers become ``[re, im]``,
    mapping keys become strings, a dataclass instance (e.g. a design's margins) its fields;
    anything else is returned unchanged.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return json_safe(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f":            # fast path: no Python recursion over the elements
            out = obj.astype(object)
            out[~np.isfinite(obj)] = None
            return out.tolist()
        return json_safe(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [json_safe(float(obj.real)), json_safe(float(obj.imag))]
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj
