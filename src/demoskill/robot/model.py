r"""Robot models from the files robots come with: a URDF or an MJCF, through pinocchio.

A :class:`RobotModel` is the serial chain of a model file from a base link to an end-effector
link. Its joints are the ones on the path between them (base to end effector), less those the
caller holds fixed; every other joint of the model (the other arm, the head, a torso lift
above the base) sits at a value the caller gives or at the model's neutral. Poses are the end
effector's position (metres) and orientation (unit quaternion, **x y z w**) in the base frame:

.. math:: T_{\text{base}\leftarrow\text{ee}}(q) = T_{\text{world}\leftarrow\text{base}}^{-1}
          \, T_{\text{world}\leftarrow\text{ee}}(q)

Forward kinematics and the frame Jacobian come from pinocchio (Carpentier et al. 2019, "The
Pinocchio C++ library"), which reads URDF and MJCF alike; pinocchio was chosen over MuJoCo for
MJCF files by measurement (docs/robots.md: the same poses to 1e-12 m, three times faster per
call, and one code path for both formats). The ``<include>`` files of an MJCF, which
pinocchio's parser does not follow, are inlined first. The inverse is the
damped least-squares solver of :mod:`demoskill.robot.ik`, with joint limits, continuous joints
(no limits; the posture error taken the short way round) and a null-space posture term; a
pose the warm start does not reach is retried from seeded random configurations.

Continuous joints (URDF ``continuous``, pinocchio's unbounded revolute) are one angle each at
this interface, never wrapped by the model: ``unwrap`` makes a recorded one continuous in time.
"""

from __future__ import annotations

import difflib
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from demoskill._random import as_generator
from demoskill.exceptions import KinematicsError
from demoskill.robot.ik import (
    IKResult,
    IKSettings,
    checked_joints,
    checked_target,
    solve_damped_least_squares,
    unreached_message,
)
from demoskill.rotations import make_quaternions_continuous, quaternion_from_rotation_matrix

#: Model file suffixes: URDF, and MJCF (MuJoCo's XML).
URDF_SUFFIXES = (".urdf",)
MJCF_SUFFIXES = (".xml", ".mjcf")

_INSTALL_HINT = "install the robots extra: pip install 'demoskill[robots]'"


def require_pinocchio() -> ModuleType:
    """Import and return :mod:`pinocchio`, or raise :class:`KinematicsError` saying what to do."""
    try:
        import pinocchio
    except ImportError as exc:
        raise KinematicsError(f"pinocchio is not installed ({exc}); {_INSTALL_HINT}") from None
    return pinocchio


#: Deepest chain of ``<include>`` files followed (a file including itself stops here).
MAX_INCLUDE_DEPTH = 16


def _inline_includes(path: Path) -> str:
    """The MJCF text of ``path`` with every ``<include file=...>`` replaced by the children of
    the included file's root element (``<mujocoinclude>`` or ``<mujoco>``), as MuJoCo reads
    it: include paths are relative to the main file's folder."""
    import xml.etree.ElementTree as ET

    def parse(file: Path) -> ET.Element:
        try:
            return ET.parse(file).getroot()
        except FileNotFoundError:
            raise KinematicsError(f"{path}: included file {file} does not exist") from None
        except (ET.ParseError, OSError) as exc:
            raise KinematicsError(f"{file}: not a readable MJCF file: {exc}") from None

    def expand(element: ET.Element, depth: int) -> None:
        for index, child in reversed(list(enumerate(element))):
            if child.tag != "include":
                expand(child, depth)
                continue
            if depth >= MAX_INCLUDE_DEPTH:
                raise KinematicsError(
                    f"{path}: <include> files nested more than {MAX_INCLUDE_DEPTH} deep "
                    "(does a file include itself?)"
                )
            name = child.get("file")
            if not name:
                raise KinematicsError(f"{path}: an <include> without a 'file' attribute")
            included = parse(path.parent / name)
            expand(included, depth + 1)
            element.remove(child)
            for offset, item in enumerate(list(included)):
                element.insert(index + offset, item)

    root = parse(path)
    expand(root, 0)
    return ET.tostring(root, encoding="unicode")


def load_pinocchio_model(path: str | os.PathLike[str]) -> Any:
    """The full pinocchio model of a URDF (``.urdf``) or MJCF (``.xml``, ``.mjcf``) file.

    Raises
    ------
    KinematicsError
        Missing file, unknown suffix, or a file the parser rejects (naming the file).
    """
    pin = require_pinocchio()
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in URDF_SUFFIXES + MJCF_SUFFIXES:
        raise KinematicsError(
            f"{path}: unknown robot model format {suffix or '(no suffix)'!r}; expected a URDF "
            "(.urdf) or an MJCF (.xml, .mjcf)"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise KinematicsError(f"{path}: no such robot model file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise KinematicsError(f"{path}: cannot read the robot model: {exc}") from None
    kind = "URDF" if suffix in URDF_SUFFIXES else "MJCF"
    try:
        if kind == "URDF":
            return pin.buildModelFromXML(text)
        if "<include" not in text:
            return pin.buildModelFromMJCF(str(path))
        # pinocchio's MJCF parser does not follow <include>: read the inlined text instead
        # (it needs no mesh files for the kinematics, so the copy may live anywhere)
        flat_text = _inline_includes(path)
        with tempfile.TemporaryDirectory() as folder:
            flat = Path(folder) / path.name
            flat.write_text(flat_text, encoding="utf-8")
            return pin.buildModelFromMJCF(str(flat))
    except KinematicsError:
        raise
    except Exception as exc:  # pinocchio raises RuntimeError/ValueError with the parser's text
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise KinematicsError(f"{path}: not a readable {kind} model: {first}") from None


def _is_unbounded_revolute(joint: Any) -> bool:
    return joint.nq == 2 and joint.nv == 1 and "RUB" in joint.shortname()


def _is_one_dof(joint: Any) -> bool:
    return joint.nv == 1 and (joint.nq == 1 or _is_unbounded_revolute(joint))


def _joint_ids(model: Any) -> dict[str, int]:
    return {model.names[j]: j for j in range(1, model.njoints)}


def _link_names(model: Any) -> list[str]:
    pin = require_pinocchio()
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    return [f.name for f in model.frames if f.type in kinds]


def _frame_id(model: Any, name: str, role: str, path: Path) -> int:
    """The frame named ``name``: a link (BODY), a site or operational frame, else any."""
    pin = require_pinocchio()
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        links = _link_names(model)
        close = difflib.get_close_matches(name, links, n=3, cutoff=0.5)
        hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        shown = " ".join(links[:16]) + (" ..." if len(links) > 16 else "")
        raise KinematicsError(
            f"{path}: no link or frame {name!r} for {role}{hint} (links: {shown})"
        )
    order = {pin.FrameType.BODY: 0, pin.FrameType.OP_FRAME: 1}
    return min(matches, key=lambda i: order.get(model.frames[i].type, 2))


def _set_joint(model: Any, q: np.ndarray, joint_id: int, value: float) -> None:
    joint = model.joints[joint_id]
    if _is_unbounded_revolute(joint):
        q[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
    else:
        q[joint.idx_q] = value


def _neutral_value(model: Any, joint_id: int) -> float:
    """pinocchio's neutral of a one-DoF joint, moved into its limits (0 may be outside)."""
    joint = model.joints[joint_id]
    if _is_unbounded_revolute(joint):
        return 0.0
    lower = float(model.lowerPositionLimit[joint.idx_q])
    upper = float(model.upperPositionLimit[joint.idx_q])
    return float(np.clip(0.0, lower, upper)) if lower <= upper else 0.0


class RobotModel:
    """The serial chain of a URDF or MJCF model from ``base`` to ``ee``; FK and IK.

    Implements :class:`~demoskill.robot.kinematics.Kinematics`, so
    :func:`~demoskill.robot.trajectory.plan_to_joint_trajectory` and
    :func:`~demoskill.preprocess.cartesian_from_joints` take it.

    Parameters
    ----------
    path : path-like
        A URDF (``.urdf``) or MJCF (``.xml``, ``.mjcf``) file.
    ee : str
        The end-effector link (a URDF link, an MJCF body or site), e.g. ``l_gripper_tool_frame``.
    base : str, optional
        The link whose frame poses are expressed in (the frame the object poses use; a PR2's
        AR-marker poses are in ``torso_lift_link``). Default: the model's root.
    fixed : mapping of str to float, optional
        Joints held at a value (radians or metres): joints on the chain the recording lacks (a
        torso lift between the base and the arm), or joints off the chain. Joints neither on
        the chain nor here sit at the model's neutral (0, moved into the joint's limits).
    home : sequence of float, optional
        The arm's preferred configuration (IK start and null-space posture; continuous joints
        have no posture term, their angle is where the solve leaves it). Default: the
        MJCF's ``home`` keyframe if it has one, else the middle of each joint's limits (0 for
        joints without limits).
    ik_settings : IKSettings, optional
        Tolerances and gains of the damped least-squares solver.
    ik_restarts : int
        Extra starts (the home, then seeded random configurations within the limits) tried
        when a solve from the given start does not reach the pose (default 16).
    seed : int
        Seed of the restarts' random configurations (the same pose gives the same answer).

    Attributes
    ----------
    joint_names : tuple of str
        The arm's joints, base to end effector: the order of every joint vector.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        ee: str,
        base: str | None = None,
        fixed: Mapping[str, float] | None = None,
        home: Sequence[float] | None = None,
        ik_settings: IKSettings | None = None,
        ik_restarts: int = 16,
        seed: int = 0,
    ) -> None:
        self.path = Path(path)
        self._full = load_pinocchio_model(self.path)
        self.ik_settings = ik_settings or IKSettings()
        self.ik_restarts = int(ik_restarts)
        self.seed = seed
        self._build(ee, base, dict(fixed or {}), home)

    # -- construction ------------------------------------------------------------------------
    def _build(
        self, ee: str, base: str | None, fixed: dict[str, float], home: Sequence[float] | None
    ) -> None:
        pin = require_pinocchio()
        full = self._full
        if not isinstance(ee, str) or not ee:
            raise KinematicsError(f"{self.path}: the end-effector link must be a name; got {ee!r}")
        ee_frame = _frame_id(full, ee, "the end effector (ee)", self.path)
        if base is None or (base in ("world", "universe") and not full.existFrame(base)):
            base_frame, base_name = 0, self._root_name()
        else:
            base_frame, base_name = _frame_id(full, base, "the base", self.path), base
        joints = _joint_ids(full)
        self.fixed = self._checked_fixed(fixed, joints)
        ee_support = list(full.supports[full.frames[ee_frame].parentJoint])
        base_support = set(full.supports[full.frames[base_frame].parentJoint])
        chain = [j for j in ee_support if j != 0 and j not in base_support]
        for j in chain:
            if not _is_one_dof(full.joints[j]):
                raise KinematicsError(
                    f"{self.path}: joint {full.names[j]!r} between {base_name} and {ee} is a "
                    f"{full.joints[j].shortname()} ({full.joints[j].nv} degrees of freedom); "
                    "a serial arm needs revolute, continuous or prismatic joints"
                )
        arm = [j for j in chain if full.names[j] not in self.fixed]
        if not arm:
            raise KinematicsError(
                f"{self.path}: no joint moves {ee} relative to {base_name} (chain: "
                f"{' '.join(full.names[j] for j in chain) or 'none'}; fixed: "
                f"{' '.join(self.fixed) or 'none'})"
            )
        reference = pin.neutral(full)
        for j in range(1, full.njoints):
            if _is_one_dof(full.joints[j]):
                _set_joint(
                    full, reference, j, self.fixed.get(full.names[j], _neutral_value(full, j))
                )
        locked = [j for j in range(1, full.njoints) if j not in arm]
        model = pin.buildReducedModel(full, locked, reference) if locked else full.copy()
        self._model, self._data = model, model.createData()
        self.ee, self.base = ee, base_name
        self.chain = tuple(full.names[j] for j in chain)
        self.joint_names = tuple(full.names[j] for j in arm)
        self._ee_frame = model.getFrameId(full.frames[ee_frame].name, full.frames[ee_frame].type)
        self._index_joints(model)
        pin.framesForwardKinematics(model, self._data, pin.neutral(model))
        if base_frame == 0:
            base_placement = pin.SE3.Identity()
        else:
            frame = full.frames[base_frame]
            base_placement = self._data.oMf[model.getFrameId(frame.name, frame.type)].copy()
        self._base_inverse = base_placement.inverse()
        self._home = self._default_home(home)
        # A continuous joint has no preferred angle worth pulling towards: "the short way to
        # home" flips direction half a turn away, which would swing the arm in the null space.
        self._posture_weights = np.where(self._continuous, 0.0, 1.0)

    def _root_name(self) -> str:
        """The root link's name: a URDF's first link fixed at the model's origin; an MJCF's
        world body ('world')."""
        pin = require_pinocchio()
        if self.path.suffix.lower() in MJCF_SUFFIXES:
            return "world"
        for frame in list(self._full.frames)[1:]:
            if frame.parentJoint != 0:
                break
            if frame.type == pin.FrameType.BODY and frame.placement.isIdentity():
                return str(frame.name)
        return "world"

    def _checked_fixed(self, fixed: dict[str, Any], joints: dict[str, int]) -> dict[str, float]:
        out = {}
        for name, value in fixed.items():
            if name not in joints:
                close = difflib.get_close_matches(str(name), list(joints), n=3, cutoff=0.5)
                hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
                raise KinematicsError(
                    f"{self.path}: fixed joint {name!r} is not in the model{hint}"
                )
            joint = self._full.joints[joints[name]]
            if not _is_one_dof(joint):
                raise KinematicsError(
                    f"{self.path}: fixed joint {name!r} is a {joint.shortname()}; only one-DoF "
                    "joints can be held at a value"
                )
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise KinematicsError(f"fixed joint {name!r}: {value!r} is not a number") from None
            lower = float(self._full.lowerPositionLimit[joint.idx_q])
            upper = float(self._full.upperPositionLimit[joint.idx_q])
            bounded = not _is_unbounded_revolute(joint)
            if not np.isfinite(number) or (bounded and not lower - 1e-9 <= number <= upper + 1e-9):
                raise KinematicsError(
                    f"fixed joint {name}={value!r} is outside its limits [{lower:g}, {upper:g}]"
                )
            out[str(name)] = number
        return out

    def _index_joints(self, model: Any) -> None:
        n = model.njoints - 1
        continuous = np.array([_is_unbounded_revolute(model.joints[j]) for j in range(1, n + 1)])
        idx_q = np.array([model.joints[j].idx_q for j in range(1, n + 1)])
        idx_v = np.array([model.joints[j].idx_v for j in range(1, n + 1)])
        self._continuous = continuous
        self._plain_q, self._plain_j = idx_q[~continuous], np.flatnonzero(~continuous)
        self._wrap_q, self._wrap_j = idx_q[continuous], np.flatnonzero(continuous)
        self._v_order = idx_v
        lower = np.where(continuous, -np.inf, model.lowerPositionLimit[idx_q])
        upper = np.where(continuous, np.inf, model.upperPositionLimit[idx_q])
        # a joint without limits in its file gets (-inf, inf) or (0, 0) depending on the parser
        empty = lower >= upper
        self._lower = np.where(empty, -np.inf, lower).astype(float)
        self._upper = np.where(empty, np.inf, upper).astype(float)
        self._velocity = np.asarray(model.velocityLimit[idx_v], dtype=float)
        self._velocity = np.where(self._velocity > 0, self._velocity, np.inf)

    def _default_home(self, home: Sequence[float] | None) -> np.ndarray:
        if home is not None:
            q = checked_joints(home, self.n_joints, f"home of {self.path.name}")
            return self._within_limits(q, "home")
        keyframes = self._model.referenceConfigurations  # MJCF keyframes, by name
        if "home" in keyframes and len(keyframes["home"]) == self._model.nq:
            q = self._from_pinocchio(np.asarray(keyframes["home"], dtype=float))
            return np.clip(q, self._lower, self._upper)
        finite = np.isfinite(self._lower) & np.isfinite(self._upper)
        middle = 0.5 * (np.where(finite, self._lower, 0.0) + np.where(finite, self._upper, 0.0))
        return np.where(finite, middle, 0.0)

    def _within_limits(self, q: np.ndarray, what: str) -> np.ndarray:
        outside = np.flatnonzero((q < self._lower - 1e-9) | (q > self._upper + 1e-9))
        if outside.size:
            j = int(outside[0])
            raise KinematicsError(
                f"{what}: joint {self.joint_names[j]} = {q[j]:g} is outside its limits "
                f"[{self._lower[j]:g}, {self._upper[j]:g}]"
            )
        return q

    def for_recording(self, joint_names: Sequence[str]) -> RobotModel:
        """This model with the chain joints a recording lacks held fixed.

        Joints of the chain that are not in ``joint_names`` (and not already fixed) are held at
        the model's neutral; the returned model's ``joint_names`` are then all recorded. The
        same model is the one to solve the IK with, so that the plan commands what was
        recorded. Returns ``self`` when nothing is missing.
        """
        recorded = set(joint_names)
        missing = [j for j in self.joint_names if j not in recorded]
        if not missing:
            return self
        ids = _joint_ids(self._full)
        fixed = {**self.fixed, **{j: _neutral_value(self._full, ids[j]) for j in missing}}
        if len(missing) == len(self.joint_names):
            raise KinematicsError(
                f"the recording has none of the joints that move {self.ee} relative to "
                f"{self.base} ({' '.join(self.joint_names)}); recorded: "
                f"{' '.join(joint_names) or 'none'}"
            )
        other = object.__new__(RobotModel)
        other.__dict__.update(self.__dict__)
        other._build(self.ee, None if self.base == self._root_name() else self.base, fixed, None)
        return other

    # -- description -------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of arm joints (the length of a joint vector)."""
        return len(self.joint_names)

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` position limits, ``(n_joints,)`` each; ±inf for continuous joints."""
        return self._lower.copy(), self._upper.copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """Joint speed limits ``(n_joints,)`` (rad/s or m/s) from the file; inf where none."""
        return self._velocity.copy()

    @property
    def continuous(self) -> np.ndarray:
        """``(n_joints,)`` bool: joints without limits whose angle wraps (URDF continuous)."""
        return self._continuous.copy()

    @property
    def home(self) -> np.ndarray:
        """The preferred configuration ``(n_joints,)``: IK start and null-space posture."""
        return self._home.copy()

    @property
    def held(self) -> dict[str, float]:
        """Joints of the chain between base and end effector held at a value (not commanded)."""
        return {j: self.fixed[j] for j in self.chain if j in self.fixed}

    def describe(self) -> str:
        """One line: end effector, base, joints (continuous ones marked), joints held."""
        names = [
            f"{n}*" if c else n for n, c in zip(self.joint_names, self._continuous, strict=True)
        ]
        held = ", ".join(f"{k}={v:g}" for k, v in self.held.items())
        return (
            f"{self.ee} in {self.base}: {self.n_joints} joints {' '.join(names)}"
            + (" (* continuous)" if self._continuous.any() else "")
            + (f"; held: {held}" if held else "")
        )

    def __repr__(self) -> str:
        return f"RobotModel({self.path.name!r}, ee={self.ee!r}, base={self.base!r})"

    # -- kinematics --------------------------------------------------------------------------
    def _to_pinocchio(self, q: np.ndarray) -> np.ndarray:
        if not self._wrap_j.size:
            return q[self._plain_j]
        out = np.empty(self._model.nq)
        out[self._plain_q] = q[self._plain_j]
        angles = q[self._wrap_j]
        out[self._wrap_q] = np.cos(angles)
        out[self._wrap_q + 1] = np.sin(angles)
        return out

    def _from_pinocchio(self, q_pin: np.ndarray) -> np.ndarray:
        out = np.empty(self.n_joints)
        out[self._plain_j] = q_pin[self._plain_q]
        out[self._wrap_j] = np.arctan2(q_pin[self._wrap_q + 1], q_pin[self._wrap_q])
        return out

    def _checked(self, q: Any) -> np.ndarray:
        return checked_joints(
            q, self.n_joints, f"joint vector of {self.ee} ({self.n_joints} joints)"
        )

    def _placement(self, q: np.ndarray) -> Any:
        pin = require_pinocchio()
        pin.forwardKinematics(self._model, self._data, self._to_pinocchio(q))
        return self._base_inverse * pin.updateFramePlacement(
            self._model, self._data, self._ee_frame
        )

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector ``(position (3,) m, quaternion (4,) x y z w)`` in the base frame."""
        pin = require_pinocchio()
        pose = self._placement(self._checked(q))
        quaternion = np.array(pin.Quaternion(pose.rotation).coeffs())  # Eigen order: x y z w
        return np.array(pose.translation), quaternion / np.linalg.norm(quaternion)

    def forward_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of ``(n, n_joints)`` joint vectors: positions (n, 3) and
        quaternions (n, 4) x y z w, sign-continuous along the sequence."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.n_joints:
            raise KinematicsError(
                f"joint rows must have shape (n, {self.n_joints}) for {self.ee}; got {q.shape}"
            )
        if len(q) == 0:
            return np.empty((0, 3)), np.empty((0, 4))
        if not np.all(np.isfinite(q)):
            row = int(np.flatnonzero(~np.all(np.isfinite(q), axis=1))[0])
            raise KinematicsError(f"joint row {row} for {self.ee} is not finite: {q[row]}")
        pin = require_pinocchio()
        positions = np.empty((len(q), 3))
        rotations = np.empty((len(q), 3, 3))
        model, data, frame = self._model, self._data, self._ee_frame
        for i, row in enumerate(q):
            pin.forwardKinematics(model, data, self._to_pinocchio(row))
            placement = pin.updateFramePlacement(model, data, frame)
            positions[i] = placement.translation
            rotations[i] = placement.rotation
        # into the base frame, all rows at once
        turn, shift = self._base_inverse.rotation, self._base_inverse.translation
        positions = positions @ turn.T + shift
        rotations = turn @ rotations
        return positions, make_quaternions_continuous(quaternion_from_rotation_matrix(rotations))

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(position (3,), rotation (3, 3), jacobian (6, n_joints))`` in the base frame.

        The Jacobian's rows are the end effector's linear then angular velocity, in base axes
        (pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian rotated into the base, which the arm's
        joints do not move).
        """
        pin = require_pinocchio()
        q_pin = self._to_pinocchio(np.asarray(q, dtype=float))
        jacobian = pin.computeFrameJacobian(
            self._model, self._data, q_pin, self._ee_frame, pin.LOCAL_WORLD_ALIGNED
        )
        pose = self._base_inverse * pin.updateFramePlacement(
            self._model, self._data, self._ee_frame
        )
        turn = self._base_inverse.rotation
        jacobian = np.vstack([turn @ jacobian[:3], turn @ jacobian[3:]])[:, self._v_order]
        return np.array(pose.translation), np.array(pose.rotation), jacobian

    def solve(
        self, position: np.ndarray, quaternion_xyzw: np.ndarray, q_init: np.ndarray | None = None
    ) -> IKResult:
        """The IK solve with restarts, without raising: the best result found.

        Starts from ``q_init`` (default: the home); if the tolerances are not met, from the home
        and then from ``ik_restarts`` random configurations within the limits (continuous joints
        within half a turn of the start), drawn from ``seed``.
        """
        target_p, _, target_r = checked_target(position, quaternion_xyzw)
        start = self.home if q_init is None else self._checked(q_init)
        starts = [start]
        if self.ik_restarts > 0:
            starts.append(self.home)
        rng = as_generator(self.seed)
        lower = np.where(np.isfinite(self._lower), self._lower, start - np.pi)
        upper = np.where(np.isfinite(self._upper), self._upper, start + np.pi)
        best: IKResult | None = None
        for k in range(self.ik_restarts + 1):
            q0 = starts[k] if k < len(starts) else rng.uniform(lower, upper)
            result = solve_damped_least_squares(
                self.pose_and_jacobian,
                target_p,
                target_r,
                q0,
                self._lower,
                self._upper,
                posture=self._home,
                settings=self.ik_settings,
                posture_weights=self._posture_weights,
                continuous=self._continuous,
            )
            if best is None or _score(result, self.ik_settings) < _score(best, self.ik_settings):
                best = result
            if result.converged:
                break
        assert best is not None  # the loop runs at least once
        return best

    def inverse(
        self, position: np.ndarray, quaternion_xyzw: np.ndarray, q_init: np.ndarray | None = None
    ) -> np.ndarray:
        """A joint vector reaching the pose within the limits (see :meth:`solve`).

        Raises
        ------
        KinematicsError
            Naming the pose, the residual errors and the tolerances.
        """
        result = self.solve(position, quaternion_xyzw, q_init)
        if not result.converged:
            target, quaternion, _ = checked_target(position, quaternion_xyzw)
            message = unreached_message(target, quaternion, result, self.ik_settings)
            raise KinematicsError(f"{self.ee}: {message}")
        return result.q

    def unwrap(self, joints: np.ndarray) -> np.ndarray:
        """``(n, n_joints)`` joint rows with the continuous joints unwrapped in time
        (:func:`numpy.unwrap`: no jump larger than π between rows)."""
        out = np.array(joints, dtype=float, copy=True)
        if self._continuous.any() and len(out):
            out[:, self._continuous] = np.unwrap(out[:, self._continuous], axis=0)
        return out


def _score(result: IKResult, settings: IKSettings) -> float:
    return (
        result.position_error / settings.position_tolerance
        + result.orientation_error / settings.orientation_tolerance
    )
