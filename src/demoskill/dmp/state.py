"""Fitted DMPs as data: their settings and learned state, for saving with a task.

A fitted DMP is its constructor settings plus the attributes ``fit`` set (the weights, start,
goal, τ, ...). :func:`dmp_to_state` turns one into a JSON-able description and a flat mapping
of named arrays (``.npz``-ready, no pickle); :func:`dmp_from_state` rebuilds an object that
plans exactly as the original did, bit for bit. Nested DMPs (the parts of a
:class:`~demoskill.dmp.PoseDMP`) are described recursively, their arrays named by their path
(``position_dmp_/goal_``).

Every attribute of a DMP object is stored; a value of a type this module cannot describe is a
:class:`~demoskill.exceptions.DMPError` at save time, never a silent loss. Reading a state
back checks every field explicitly against what a fit of its class makes (types, ranges,
shapes, dtypes, finite values, unit quaternions, derived values that agree with their
sources) and refuses any other field, so a new fitted attribute needs its check here (the
round-trip tests of every class say so). Nothing is planned to validate a state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from demoskill._fields import Fields, join
from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.dmp.bases import BASES
from demoskill.dmp.dmp import DMP, FIT_METHODS, alpha_from_convergence
from demoskill.dmp.log_quaternion import LogQuaternionDMP
from demoskill.dmp.pose import ORIENTATION_CLASSES, ORIENTATIONS, PoseDMP
from demoskill.dmp.quaternion import ComponentwiseQuaternionDMP, QuaternionDMP
from demoskill.exceptions import DemoskillError, DMPError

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


def dmp_from_state(
    meta: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    fields: Fields | None = None,
    where: str = "",
    array_file: Any = "the DMP's arrays",
    prefix: str = "",
) -> Any:
    """Rebuild the DMP that :func:`dmp_to_state` described, every field checked first.

    Every value and array of the state is checked against what a fit makes (the class's
    settings, the fitted sizes, durations and constants, array shapes, dtypes and finite
    values, unit-quaternion goals, weights of ``n_basis_`` rows); a derived value (``alpha_``,
    ``damping_``, ``duration_``) must agree with what it derives from. Nothing is planned.

    Parameters
    ----------
    meta, arrays
        As :func:`dmp_to_state` returns them (``meta`` read back from JSON).
    fields : Fields, optional
        Names the file in errors (and their class); default a :class:`DMPError` naming
        ``"DMP state"``.
    where : str
        The path of ``meta`` in that file (``dmps[0][1]``), for messages.
    array_file : str or path
        Names the arrays' file in errors.
    prefix : str
        What precedes the DMP's array names in ``arrays`` (``dmp_0_1/``).

    Raises
    ------
    DemoskillError
        Of ``fields``' class: one line naming the file and the field (or the array).
    """
    fields = Fields("DMP state", DMPError) if fields is None else fields
    fields.check(meta, "object", where or "DMP state")
    return _rebuild(meta, _Source(fields, arrays, array_file), where, prefix, None)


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


@dataclass(frozen=True)
class _Source:
    """Where a state is read from: the document's field checks and the named arrays."""

    fields: Fields
    arrays: Mapping[str, np.ndarray]
    array_file: Any

    def array_error(self, key: str, what: str) -> DemoskillError:
        return self.fields.error_class(f"{self.array_file}: array {key!r} {what}")


#: Largest ``| ‖q‖ - 1 |`` of a stored unit quaternion (a fit normalises them to rounding).
UNIT_NORM_TOLERANCE = 1e-6
#: Largest relative difference between a derived value and what it derives from.
_AGREE = 1e-12


def _rebuild(
    meta: Mapping[str, Any], source: _Source, at: str, path: str, expected: type | None
) -> Any:
    fields = source.fields
    name = fields.get(meta, "class", "string", at)
    cls = DMP_CLASSES.get(name)
    if cls is None:
        raise fields.error(
            join(at, "class"), f"is {name!r}: unknown DMP class (known: {', '.join(DMP_CLASSES)})"
        )
    if expected is not None and cls is not expected:
        raise fields.error(join(at, "class"), f"is {name!r}; expected {expected.__name__}")
    state = _State(source, cls, at, path, meta)
    read = _read_pose if cls is PoseDMP else _read_linear
    read(state)
    obj = cls.__new__(cls)
    vars(obj).update(state.finish())
    return obj


class _State:
    """The fields of one DMP's state, read one by one with their checks.

    Every value, array and child the state holds must be read (:meth:`finish` refuses the
    rest), so a state is exactly what a fit of its class makes.
    """

    def __init__(
        self, source: _Source, cls: type, at: str, path: str, meta: Mapping[str, Any]
    ) -> None:
        fields = source.fields
        self.source, self.fields, self.cls, self.at, self.path = source, fields, cls, at, path
        self.values = fields.get(meta, "values", "object", at)
        self.names = fields.items(meta, "arrays", "string", at)
        self.children = fields.get(meta, "children", "object", at)
        self.values_at = join(at, "values")
        self.out: dict[str, Any] = {}

    @property
    def fitted(self) -> bool:
        """A fit sets ``tau_`` (an unfitted state holds only the settings)."""
        return "tau_" in self.values

    def error(self, key: str, what: str) -> DemoskillError:
        return self.fields.error(join(self.values_at, key), what)

    # -- values ----------------------------------------------------------------------------
    def number(
        self, key: str, low: float = -math.inf, strict: bool = False, nullable: bool = False
    ) -> float | None:
        """A finite number above ``low`` (``> low`` if ``strict``, else ``>=``)."""
        value = self.fields.number(self.values, key, self.values_at, nullable=nullable)
        if value is not None and not (value > low if strict else value >= low):
            raise self.error(
                key, f"is {value!r}; expected a number {'>' if strict else '>='} {low}"
            )
        self.out[key] = value
        return value

    def integer(self, key: str, low: int, nullable: bool = False) -> int | None:
        if nullable and self.fields.get(self.values, key, "integer", self.values_at, True) is None:
            self.out[key] = None
            return None
        value = self.fields.integer(self.values, key, self.values_at, low)
        self.out[key] = value
        return value

    def choice(self, key: str, options: tuple[str, ...]) -> str:
        value = self.fields.get(self.values, key, "string", self.values_at)
        if value not in options:
            raise self.error(key, f"is {value!r}; expected one of {', '.join(options)}")
        self.out[key] = value
        return value

    def boolean(self, key: str) -> bool:
        self.out[key] = self.fields.get(self.values, key, "boolean", self.values_at)
        return self.out[key]

    def agrees(self, key: str, expected: float, source: str) -> float:
        """A number a fit derives from others: it must equal ``expected`` (``source`` says
        from what)."""
        value = self.fields.number(self.values, key, self.values_at)
        if not abs(value - expected) <= _AGREE * max(abs(expected), 1e-300):
            raise self.error(key, f"is {value!r}; {source} makes it {expected!r}")
        self.out[key] = value
        return value

    def items(self, key: str, kind: str) -> tuple[Any, ...]:
        """A tuple value, stored as ``{"tuple": [...]}``, of elements of ``kind``."""
        value = self.fields.get(self.values, key, "object", self.values_at)
        at = join(self.values_at, key)
        if set(value) != {"tuple"}:
            raise self.fields.error(at, 'must be {"tuple": [...]}')
        items = self.fields.items(value, "tuple", kind, at)
        if kind == "number":
            items = [self.fields.number(items, i, join(at, "tuple")) for i in range(len(items))]
        self.out[key] = tuple(items)
        return self.out[key]

    def null(self, key: str, why: str) -> None:
        value = self.fields.get(self.values, key, "object", self.values_at, nullable=True)
        if value is not None:
            raise self.error(key, f"must be null ({why})")
        self.out[key] = None

    # -- arrays and children ---------------------------------------------------------------
    def array(
        self, key: str, shape: tuple[int | None, ...], low: float | None = None
    ) -> np.ndarray:
        """A finite float array of ``shape`` (``None``: any length), at least ``low``."""
        name = self._array_name(key)
        value = self._stored(name, "f")
        if value.ndim != len(shape) or any(
            n is not None and n != m for n, m in zip(shape, value.shape, strict=True)
        ):
            raise self.source.array_error(
                name, f"has shape {value.shape}; expected {_shape_text(shape)}"
            )
        if not np.all(np.isfinite(value)):
            raise self.source.array_error(name, "holds values that are not finite")
        if low is not None and np.any(value < low):
            raise self.source.array_error(name, f"holds values below {low}")
        self.out[key] = value
        return value

    def flags(self, key: str, n: int) -> np.ndarray:
        """A boolean array of ``n`` values."""
        name = self._array_name(key)
        value = self._stored(name, "b")
        if value.shape != (n,):
            raise self.source.array_error(name, f"has shape {value.shape}; expected ({n},)")
        self.out[key] = value
        return value

    def unit_quaternion(self, key: str) -> np.ndarray:
        value = self.array(key, (4,))
        norm = float(np.linalg.norm(value))
        if not abs(norm - 1.0) <= UNIT_NORM_TOLERANCE:
            raise self.source.array_error(
                self._array_name(key), f"is not a unit quaternion x y z w (norm {norm:.6g})"
            )
        return value

    def _array_name(self, key: str) -> str:
        if key not in self.names:
            raise self.fields.error(join(self.at, "arrays"), f"does not list {key!r}")
        return f"{self.path}{key}"

    def _stored(self, name: str, kind: str) -> np.ndarray:
        if name not in self.source.arrays:
            raise self.source.array_error(name, "is missing")
        value = np.asarray(self.source.arrays[name])
        if value.dtype.kind != kind:
            what = "numbers" if kind == "f" else "booleans"
            raise self.source.array_error(name, f"holds {value.dtype}; expected {what}")
        return np.array(value, copy=True)

    def child(self, key: str, cls: type) -> Any:
        """The fitted part ``key`` of class ``cls``."""
        children_at = join(self.at, "children")
        meta = self.fields.get(self.children, key, "object", children_at)
        at = join(children_at, key)
        part = _rebuild(meta, self.source, at, f"{self.path}{key}{_SEPARATOR}", cls)
        if not hasattr(part, "_weights"):
            raise self.fields.error(at, "is not fitted (its values lack tau_)")
        self.out[key] = part
        return part

    def finish(self) -> dict[str, Any]:
        """The attributes read, in the state's order; an error for anything not read."""
        unread = [k for k in self.values if k not in self.out]
        if unread:
            kind = "a fitted" if self.fitted else "an unfitted"
            raise self.error(unread[0], f"is not a field of {kind} {self.cls.__name__}")
        unread = [k for k in self.names if k not in self.out]
        if unread:
            raise self.fields.error(
                join(self.at, "arrays"),
                f"lists {unread[0]!r}, not an array of this {self.cls.__name__}",
            )
        unread = [k for k in self.children if k not in self.out]
        if unread:
            raise self.fields.error(
                join(join(self.at, "children"), unread[0]),
                f"is not a part of this {self.cls.__name__}",
            )
        return {k: self.out[k] for k in (*self.values, *self.names, *self.children)}


def _shape_text(shape: tuple[int | None, ...]) -> str:
    """``(3,)``, ``(n, 3)``: a shape with ``n`` for any length."""
    dims = ["n" if n is None else str(n) for n in shape]
    return f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"


def _read_settings(state: _State) -> dict[str, Any]:
    """The settings every DMP class shares (see :func:`~demoskill.dmp._validate.check_settings`)."""
    settings = {
        "n_basis": state.integer("n_basis", 1, nullable=True),
        "stiffness": state.number("stiffness", 0.0, strict=True),
        "damping": state.number("damping", 0.0, nullable=True),
        "convergence": state.number("convergence", 0.0, strict=True),
    }
    if not settings["convergence"] < 1.0:
        raise state.error("convergence", f"is {settings['convergence']!r}; expected it in (0, 1)")
    state.choice("basis", BASES)
    state.number("regularization", 0.0)
    state.integer("smoothing_window", 1, nullable=True)
    state.number("fit_tolerance", 0.0, strict=True)
    state.choice("fit_method", FIT_METHODS)
    return settings


def _read_linear(state: _State) -> None:
    """A :class:`DMP` or one of its orientation subclasses (settings, then what fit sets)."""
    settings = _read_settings(state)
    scaling = state.boolean("amplitude_scaling")
    if not state.fitted:
        return
    stiffness, damping = settings["stiffness"], settings["damping"]
    convergence = settings["convergence"]
    alpha = alpha_from_convergence(convergence)
    state.agrees("alpha_", alpha, f"-ln(1 - convergence) with convergence {convergence!r}")
    if damping is None:
        state.agrees("damping_", 2.0 * math.sqrt(stiffness), f"2 sqrt(stiffness {stiffness!r})")
    else:
        state.agrees("damping_", damping, "the setting damping")
    state.integer("n_samples_", 2)
    state.integer("n_segments_", 1)
    tau = state.number("tau_", 0.0, strict=True)
    state.agrees("duration_", tau, f"tau_ {tau!r}")
    state.number("dt_", 0.0, strict=True)
    n_dims = state.integer("n_dims_", 1)
    rotation = {QuaternionDMP: 3, LogQuaternionDMP: 3, ComponentwiseQuaternionDMP: 4}
    if state.cls in rotation and n_dims != rotation[state.cls]:
        raise state.error(
            "n_dims_", f"is {n_dims}; a {state.cls.__name__} has {rotation[state.cls]}"
        )
    n_basis = state.integer("n_basis_", 1)
    if settings["n_basis"] is not None and n_basis != settings["n_basis"]:
        raise state.error("n_basis_", f"is {n_basis}; the setting n_basis is {settings['n_basis']}")
    weights = state.array("_weights", (None, None))
    for key, n, axis in (("n_basis_", n_basis, 0), ("n_dims_", n_dims, 1)):
        if weights.shape[axis] != n:
            what = ("rows", "columns")[axis]
            raise state.error(
                key, f"is {n}; array {state.path + '_weights'!r} has {weights.shape[axis]} {what}"
            )
    if state.cls in (QuaternionDMP, LogQuaternionDMP):
        state.unit_quaternion("start_")
        state.unit_quaternion("goal_")
    else:
        state.array("start_", (n_dims,))
        state.array("goal_", (n_dims,))
    state.array("range_", (1 if state.cls is QuaternionDMP else n_dims,), low=0.0)
    state.array("initial_velocity_", (n_dims,))
    amplitude = state.array("amplitude_", (n_dims,))
    scaled = state.flags("scaled_", n_dims)
    if np.any(scaled) and not scaling:
        raise state.error("amplitude_scaling", "is false, but array 'scaled_' scales dimensions")
    if np.any(scaled & (amplitude == 0.0)):
        raise state.source.array_error(
            state.path + "scaled_", "scales a dimension whose amplitude_ is 0"
        )
    state.array("fit_residual_", (n_dims,), low=0.0)
    if state.cls is LogQuaternionDMP:
        state.array("tangent_start_", (3,))


def _read_pose(state: _State) -> None:
    """A :class:`PoseDMP`: its settings, then its parts and what fit sets from them."""
    _read_settings(state)
    state.number("position_extent", 0.0, nullable=True)
    orientation = state.choice("orientation", ORIENTATIONS)
    if not state.fitted:
        return
    channels = state.items("channels_", "string")
    if channels not in (CARTESIAN_CHANNELS, CARTESIAN_CHANNELS[:7]):
        raise state.error(
            "channels_", f"is {list(channels)}; expected {' '.join(CARTESIAN_CHANNELS)}, with or "
            "without gripper"
        )  # fmt: skip
    parts = {
        "position_dmp_": state.child("position_dmp_", DMP),
        "orientation_dmp_": state.child("orientation_dmp_", ORIENTATION_CLASSES[orientation]),
    }
    if len(channels) == len(CARTESIAN_CHANNELS):
        parts["gripper_dmp_"] = state.child("gripper_dmp_", DMP)
        low, high = _gripper_range(state)
        state.agrees("gripper_scale_", max(high - low, abs(low), abs(high)), "gripper_range_")
    else:
        state.null("gripper_dmp_", "the channels have no gripper")
    _check_parts(state, parts)
    position = parts["position_dmp_"]
    for key in ("tau_", "duration_", "dt_"):
        state.agrees(key, getattr(position, key), f"position_dmp_.{key}")
    for key in ("start_", "goal_"):
        value = state.array(key, (len(channels),))
        if not np.array_equal(value, np.concatenate([p.__dict__[key] for p in parts.values()])):
            raise state.source.array_error(
                state.path + key, f"differs from its parts' {key} ({', '.join(parts)})"
            )


def _gripper_range(state: _State) -> tuple[float, float]:
    values = state.items("gripper_range_", "number")
    if len(values) != 2 or not values[0] <= values[1]:
        raise state.error("gripper_range_", f"is {list(values)}; expected [low, high]")
    return values[0], values[1]


def _check_parts(state: _State, parts: Mapping[str, Any]) -> None:
    """Position in x y z, a 1-D gripper, one basis size for all (``weights_`` is one array)."""
    children_at = join(state.at, "children")
    for key, n_dims in (("position_dmp_", 3), ("gripper_dmp_", 1)):
        if key in parts and parts[key].n_dims_ != n_dims:
            raise state.fields.error(
                join(join(children_at, key), "values.n_dims_"),
                f"is {parts[key].n_dims_}; the {key[:-5]} of a pose has {n_dims}",
            )
    n_basis = parts["position_dmp_"].n_basis_
    for key, part in parts.items():
        if part.n_basis_ != n_basis:
            raise state.fields.error(
                join(join(children_at, key), "values.n_basis_"),
                f"is {part.n_basis_}; position_dmp_ has {n_basis} (the parts share one basis)",
            )
