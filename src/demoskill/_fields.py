"""Typed access to the fields of a JSON document read back from disk.

Every file the package writes and reads again (a task's ``task.json``, a library's
``manifest.json``) is checked field by field on reading: a missing field or one of the wrong
type is one error naming the file and the field's path (``tasks[0].demos[1].scene``), never a
``KeyError`` from deep inside.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from demoskill.exceptions import DemoskillError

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


def join(where: str, key: str | int) -> str:
    """The path of ``key`` inside ``where``: ``a.b``, ``a[3]``."""
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if where else key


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
