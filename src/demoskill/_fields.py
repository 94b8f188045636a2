"""Typed access to the fields of a JSON document read back from disk.

Every file the package writes and reads again (a task's ``task.json``, a library's
``manifest.json``, a segmentation or frames JSON, a scene) is checked field by field on reading:
a missing field, one of the wrong type, or a number out of its range is one error naming the
file and the field's path (``tasks[0].demos[1].scene``), never a ``KeyError`` or an
``OverflowError`` from deep inside.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from demoskill.exceptions import DemoskillError

#: The range of an int64, which every integer read into an array must fit.
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1

_KINDS: Mapping[str, tuple[type, ...]] = {
    "object": (dict,),
    "list": (list,),
    "string": (str,),
    "integer": (int,),
    "number": (int, float),
    "boolean": (bool,),
}


class Fields:
    """Field checks of one document; errors are ``error_class(f"{source}: field 'path' ...")``.

    Parameters
    ----------
    source : str
        The file (and where in it), for messages.
    error_class : type
        A :class:`DemoskillError` subclass.
    """

    def __init__(self, source: Any, error_class: type[DemoskillError] = DemoskillError) -> None:
        self.file = source
        self.error_class = error_class

    def error(self, where: str, what: str) -> DemoskillError:
        return self.error_class(f"{self.file}: field '{where}' {what}")

    def get(self, obj: Any, key: str | int, kind: str, where: str, nullable: bool = False) -> Any:
        """``obj[key]``, checked to be of ``kind`` (or ``None`` when ``nullable``)."""
        path = join(where, key)
        if isinstance(key, int):
            if not isinstance(obj, list) or not 0 <= key < len(obj):
                raise self.error(path, "is missing")
            value = obj[key]
        else:
            if not isinstance(obj, dict) or key not in obj:
                raise self.error(path, "is missing")
            value = obj[key]
        if value is None and nullable:
            return None
        return self.check(value, kind, path)

    def check(self, value: Any, kind: str, path: str) -> Any:
        types = _KINDS[kind]
        is_bool = isinstance(value, bool)
        if not isinstance(value, types) or (is_bool and kind != "boolean"):
            raise self.error(path, f"has type {json_type(value)}; expected {kind}")
        return value

    def items(self, obj: Any, key: str, kind: str, where: str) -> list[Any]:
        """A list field whose every element has type ``kind``."""
        values = self.get(obj, key, "list", where)
        path = join(where, key)
        return [self.check(v, kind, f"{path}[{i}]") for i, v in enumerate(values)]

    def optional(self, obj: Any, key: str, kind: str, where: str, default: Any) -> Any:
        """``obj[key]`` of ``kind`` if present, else ``default``."""
        if isinstance(obj, dict) and key not in obj:
            return default
        return self.get(obj, key, kind, where)

    def integer(
        self,
        obj: Any,
        key: str | int,
        where: str,
        low: int = INT64_MIN,
        high: int = INT64_MAX,
        default: Any = ...,
    ) -> int:
        """An integer field within ``[low, high]`` (an int64 by default)."""
        if default is not ... and isinstance(obj, dict) and key not in obj:
            return default
        value = self.get(obj, key, "integer", where)
        return self.in_range(value, join(where, key), low, high)

    def in_range(self, value: Any, path: str, low: float, high: float) -> Any:
        if not low <= value <= high:
            raise self.error(path, f"is {_short(value)}; expected a value in [{low}, {high}]")
        return value

    def number(
        self,
        obj: Any,
        key: str | int,
        where: str,
        finite: bool = True,
        nullable: bool = False,
        default: Any = ...,
    ) -> float | None:
        """A number field (an integer is fine), finite unless ``finite=False``."""
        if default is not ... and isinstance(obj, dict) and key not in obj:
            return default
        value = self.get(obj, key, "number", where, nullable=nullable)
        if value is None:
            return None
        try:
            value = float(value)
        except OverflowError:  # an integer beyond any float
            value = math.copysign(math.inf, value)
        if finite and not math.isfinite(value):
            raise self.error(join(where, key), f"is {value!r}; expected a finite number")
        return value

    def integers(
        self, obj: Any, key: str, where: str, low: int = INT64_MIN, high: int = INT64_MAX
    ) -> np.ndarray:
        """A list of integers in ``[low, high]`` as an int64 array."""
        values = self.items(obj, key, "integer", where)
        path = join(where, key)
        for i, v in enumerate(values):
            self.in_range(v, f"{path}[{i}]", low, high)
        return np.array(values, dtype=np.int64)

    def numbers(self, obj: Any, key: str, where: str, finite: bool = False) -> np.ndarray:
        """A list of numbers as a float64 array (non-finite values allowed unless ``finite``)."""
        values = self.items(obj, key, "number", where)
        path = join(where, key)
        return np.array(
            [self.number(values, i, path, finite=finite) for i in range(len(values))], dtype=float
        )

    def mapping(self, obj: Any, key: str, kind: str, where: str) -> dict[str, Any]:
        """An object field whose every value has type ``kind``."""
        value = self.get(obj, key, "object", where)
        path = join(where, key)
        return {k: self.check(v, kind, join(path, k)) for k, v in value.items()}


def read_json(path: Path, what: str, error_class: type[DemoskillError]) -> Any:
    """The JSON document in file ``path`` (``what`` it holds, for messages), or one
    ``error_class`` naming the file: missing, unreadable, not UTF-8 text, not JSON."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise error_class(f"{path}: not a text file; a {what} is JSON") from None
    except OSError as exc:
        raise error_class(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error_class(
            f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    except RecursionError:
        raise error_class(f"{path}: JSON nested too deeply") from None


def join(where: str, key: str | int) -> str:
    """The path of ``key`` inside ``where``: ``a.b``, ``a[3]``."""
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if where else key


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 24 else f"{text[:10]}...({len(text)} digits)"


def json_type(value: Any) -> str:
    names = {
        dict: "object",
        list: "list",
        str: "string",
        bool: "boolean",
        int: "integer",
        float: "number",
        type(None): "null",
    }
    return names.get(type(value), type(value).__name__)
