"""Fitted DMPs as data: their settings and learned state, for saving with a task.

A fitted DMP is its constructor settings plus the attributes ``fit`` set (the weights, start,
goal, τ, ...). :func:`dmp_to_state` turns one into a JSON-able description and a flat mapping
of named arrays (``.npz``-ready, no pickle); :func:`dmp_from_state` rebuilds an object that
plans exactly as the original did, bit for bit. Nested DMPs (the parts of a
:class:`~demoskill.dmp.PoseDMP`) are described recursively, their arrays named by their path
(``position_dmp_/goal_``).

Every attribute of a DMP object is stored, so a new fitted attribute is saved without a change
here; a value of a type this module cannot describe is a :class:`~demoskill.exceptions.DMPError`
at save time, never a silent loss.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from demoskill.dmp.dmp import DMP
from demoskill.dmp.log_quaternion import LogQuaternionDMP
from demoskill.dmp.pose import PoseDMP
from demoskill.dmp.quaternion import ComponentwiseQuaternionDMP, QuaternionDMP
from demoskill.exceptions import DMPError

#: The classes a state may name (by class name).
DMP_CLASSES: dict[str, type] = {
    cls.__name__: cls
    for cls in (DMP, LogQuaternionDMP, QuaternionDMP, ComponentwiseQuaternionDMP, PoseDMP)
}

_SEPARATOR = "/"


def dmp_to_state(dmp: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Describe ``dmp`` as ``(meta, arrays)``: JSON-able metadata and named arrays.

    Parameters
    ----------
    dmp : DMP, QuaternionDMP, ComponentwiseQuaternionDMP or PoseDMP
        Fitted or not.

    Returns
    -------
    meta : dict
        ``{"class": name, "values": {attribute: JSON value}, "arrays": [attribute, ...],
        "children": {attribute: meta}}``; tuples are stored as ``{"tuple": [...]}``.
    arrays : dict of str to ndarray
        Every array attribute, keyed by its path (``child/attribute``).
    """
    arrays: dict[str, np.ndarray] = {}
    meta = _describe(dmp, "", arrays)
    return meta, arrays


def dmp_from_state(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> Any:
    """Rebuild the DMP that :func:`dmp_to_state` described.

    Raises
    ------
    DMPError
        An unknown class, a missing array or a malformed description.
    """
    try:
        return _rebuild(meta, arrays, "")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DMPError(f"not a valid DMP state ({type(exc).__name__}: {exc})") from None


def _describe(obj: Any, path: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    name = type(obj).__name__
    if DMP_CLASSES.get(name) is not type(obj):
        raise DMPError(f"cannot save a {name}: not one of {', '.join(DMP_CLASSES)}")
    values: dict[str, Any] = {}
    array_names: list[str] = []
    children: dict[str, Any] = {}
    for key, value in vars(obj).items():
        where = f"{path}{key}"
        if isinstance(value, np.ndarray):
            arrays[where] = value
            array_names.append(key)
        elif type(value).__name__ in DMP_CLASSES:
            children[key] = _describe(value, where + _SEPARATOR, arrays)
        else:
            values[key] = _json_value(value, where)
    return {"class": name, "values": values, "arrays": array_names, "children": children}


def _json_value(value: Any, where: str) -> Any:
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value)
    if isinstance(value, tuple | list):
        items = [_json_value(v, where) for v in value]
        return {"tuple": items} if isinstance(value, tuple) else items
    raise DMPError(f"cannot save DMP attribute {where!r} of type {type(value).__name__}")


def _python_value(value: Any) -> Any:
    if isinstance(value, dict):
        return tuple(_python_value(v) for v in value["tuple"])
    if isinstance(value, list):
        return [_python_value(v) for v in value]
    return value


def _rebuild(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], path: str) -> Any:
    cls = DMP_CLASSES.get(meta["class"])
    if cls is None:
        raise DMPError(f"unknown DMP class {meta['class']!r} (known: {', '.join(DMP_CLASSES)})")
    obj = cls.__new__(cls)
    for key, value in meta["values"].items():
        setattr(obj, key, _python_value(value))
    for key in meta["arrays"]:
        where = f"{path}{key}"
        if where not in arrays:
            raise DMPError(f"DMP state lacks array {where!r}")
        setattr(obj, key, np.array(arrays[where], copy=True))
    for key, child in meta["children"].items():
        setattr(obj, key, _rebuild(child, arrays, f"{path}{key}{_SEPARATOR}"))
    return obj
