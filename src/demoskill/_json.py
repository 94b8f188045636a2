"""Values made ready for :func:`json.dumps`: NumPy scalars and arrays as Python numbers and
lists, mapping keys as strings."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


def jsonable(value: Any) -> Any:
    """``value`` with every mapping, sequence, NumPy scalar and array inside it turned into
    dicts (string keys), lists and Python numbers; anything else unchanged."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
