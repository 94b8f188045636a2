"""A simulated task: its objects, their configurations, its scripted demonstrator, what it
records and its success check (in the manner of dm_control's ``composer.Task``).

A task is a subclass of :class:`SimTask` that declares

- its objects: the MJCF bodies of its scene (:meth:`SimTask.objects_xml`), how a
  :class:`Configuration` places them (:meth:`SimTask.place`), and which of them a perception
  system reports (:attr:`SimTask.perceived`: sites or bodies of those names, whose poses at the
  start make the :class:`~demoskill.demo.Scene`);
- its configurations: the demonstrations', the fixed novel ones, and a stated random
  distribution (:meth:`SimTask.random_configurations`);
- its scripted demonstrator: a sequence of :class:`Move` (a phase: a target in an object's frame,
  a gripper command, a duration at speed 1), turned into minimum-jerk moves
  (:mod:`demoskill.sim.motion`);
- what it records beyond the robot and the free bodies (:meth:`SimTask.sense`: e.g. where a pen
  touches a board) and the true steps of its demonstrations (:attr:`SimTask.steps`);
- its success check (:meth:`SimTask.check`).

The base class does the rest once for every task: the model, :meth:`SimTask.execute` (joint
commands with physics, at :data:`CONTROL_RATE`), :meth:`SimTask.record_demonstration` and
:meth:`SimTask.demonstration`, which returns the recording as a real robot's would be: the
end-effector pose ``x y z qx qy qz qw`` and gripper command at the control rate, the joint
trajectory, the scene at the start and (for scoring only) the true phases in ``metadata``.
Nothing is preprocessed here: the pipeline's :func:`demoskill.learn` does that.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from demoskill._random import SeedLike
from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, ObjectPose, Scene
from demoskill.exceptions import KinematicsError, SimulationError
from demoskill.frames import ROBOT_FRAME
from demoskill.robot.panda_model import (
    ARM_JOINTS,
    HOME_Q,
    RobotIndex,
    compile_with_panda,
    require_mujoco,
)
from demoskill.robot.trajectory import JointTrajectory
from demoskill.rotations import (
    quaternion_from_rotation_matrix,
    quaternion_xyzw_from_wxyz,
    rotation_matrix_from_quaternion,
)
from demoskill.sim.motion import ScriptedPlan, Waypoint, minimum_jerk_plan
from demoskill.sim.scene import (
    CONTROL_RATE,
    held_commands,
    reset_robot,
    run_commands,
    scene_xml,
)

#: Largest distance of the first command from the home pose (rad) :meth:`SimTask.execute` takes.
START_TOLERANCE = 0.1


# -- configurations ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Configuration:
    """Where a task's objects start, and how fast the demonstrator moves.

    Parameters
    ----------
    placements : mapping of str to sequence of float
        The task's placement values by name (:attr:`SimTask.layout` says which and how many),
        e.g. ``{"red_block": (x, y), "green_block": (x, y)}``, metres.
    speed : float
        Demonstrator speed factor (phase durations are divided by it); default 1.
    name : str
    """

    placements: Mapping[str, tuple[float, ...]]
    speed: float = 1.0
    name: str = ""

    def __post_init__(self) -> None:
        placements = {}
        for key, value in dict(self.placements).items():
            try:
                array = np.asarray(value, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                array = np.full(1, np.nan)  # not numbers: reported below
            if array.size == 0 or not np.all(np.isfinite(array)):
                raise SimulationError(
                    f"configuration {self.name!r}: {key} must be finite numbers; got {value!r}"
                )
            placements[str(key)] = tuple(float(v) for v in array)
        object.__setattr__(self, "placements", placements)
        try:
            speed = float(self.speed)
        except (TypeError, ValueError):
            speed = np.nan
        if not np.isfinite(speed) or speed <= 0:
            raise SimulationError(
                f"configuration {self.name!r}: speed must be > 0; got {self.speed!r}"
            )
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "name", str(self.name))

    def __getitem__(self, key: str) -> np.ndarray:
        """The placement ``key`` as an array."""
        return np.array(self.placements[key])

    def to_dict(self) -> dict[str, Any]:
        """``{"name", "speed", <placement>: [values], ...}`` (JSON-ready)."""
        return {"name": self.name, "speed": self.speed} | {
            k: list(v) for k, v in self.placements.items()
        }


# -- the demonstrator's moves -----------------------------------------------------------------
@dataclass(frozen=True)
class Move:
    """One phase of the scripted demonstrator: a minimum-jerk move of the hand to a target.

    Attributes
    ----------
    name : str
    duration : float
        Seconds at speed 1.
    frame : str
        The perceived object whose frame ``offset`` is in, or ``"robot"`` (the base frame).
    offset : (3,) or None
        The end-effector target in ``frame`` (metres): :math:`p = p_o + R_o\\,\\text{offset}`.
        ``None``: the home position.
    gripper : float
        Gripper command at the end of the phase (0 open, 1 closed).
    roll : float
        Turn of the hand about its own axis at the end, relative to home (radians).
    """

    name: str
    duration: float
    frame: str = ROBOT_FRAME
    offset: tuple[float, float, float] | None = None
    gripper: float = 0.0
    roll: float = 0.0


# -- what a run measured ----------------------------------------------------------------------
@dataclass(frozen=True)
class Check:
    """A success check: ``success``, ``reason`` (``"ok"`` or what failed) and measurements."""

    success: bool
    reason: str
    details: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"success": self.success, "reason": self.reason, **self.details}


@dataclass(frozen=True)
class Run:
    """What one physics run measured, at the command rate.

    Attributes
    ----------
    config : Configuration
    times : (n,) seconds from the start; after ``commands_end`` the final command is held.
    qpos : (n, nq) the simulator's joint positions (robot, free bodies, other joints).
    joints : (n, 7) measured arm joint angles, radians.
    gripper : (n,) gripper command (0 open, 1 closed) in force at each time.
    finger_width : (n,) measured opening between the fingers, metres.
    object_positions, object_quaternions : free body name -> (n, 3) m / (n, 4) x y z w.
    sensed : (m, 1 + d) the task's own time-stamped readings (:meth:`SimTask.sense`).
    commands_end : time (s) of the last command.
    check : Check
    wall_time_s : wall-clock seconds the simulation took.
    """

    config: Configuration
    times: np.ndarray
    qpos: np.ndarray
    joints: np.ndarray
    gripper: np.ndarray
    finger_width: np.ndarray
    object_positions: Mapping[str, np.ndarray]
    object_quaternions: Mapping[str, np.ndarray]
    sensed: np.ndarray
    commands_end: float
    check: Check
    wall_time_s: float

    @property
    def success(self) -> bool:
        return self.check.success

    def sample(self, t: float) -> int:
        """Index of the recorded sample at or before ``t`` seconds (clipped to the run)."""
        k = np.searchsorted(self.times, t + 1e-9, side="right") - 1
        return int(np.clip(k, 0, len(self.times) - 1))


@dataclass(frozen=True)
class Recording:
    """A scripted demonstration: the plan, its joint commands and the physics run."""

    config: Configuration
    plan: ScriptedPlan
    trajectory: JointTrajectory
    run: Run
    timings: Mapping[str, float] = field(default_factory=dict)


# -- the task ---------------------------------------------------------------------------------
_MODELS: dict[type, Any] = {}


class SimTask:
    """Base class of the simulated tasks (see the module docstring for what a task declares)."""

    #: The task's name (``demoskill sim collect NAME``, ``demoskill experiment NAME``).
    name: ClassVar[str] = ""
    #: Placement names of a :class:`Configuration` and how many numbers each holds.
    layout: ClassVar[Mapping[str, int]] = {}
    #: The objects a perception system reports: sites (or bodies) of the model of these names.
    perceived: ClassVar[tuple[str, ...]] = ()
    #: The fixed cameras of the scene: name -> MJCF attributes (``pos``, ``xyaxes``, ``fovy``).
    cameras: ClassVar[Mapping[str, str]] = {}
    #: The task's steps as runs of the demonstrator's phases, for scoring.
    steps: ClassVar[tuple[tuple[str, tuple[str, ...]], ...]] = ()
    #: Seconds simulated after the last command (the success check's window).
    hold_time: ClassVar[float] = 1.0
    #: The view of figures and videos: a camera name or a free view mapping (``None``: the
    #: renderer's default, :data:`demoskill.sim.render.DEFAULT_VIEW`).
    view: ClassVar[str | Mapping[str, Any] | None] = None

    # -- what a task declares ----------------------------------------------------------------
    def objects_xml(self) -> str:
        """MJCF bodies of the task's objects (placed in the worldbody after the robot)."""
        raise NotImplementedError

    def cameras_xml(self) -> str:
        """The MJCF cameras of :attr:`cameras`."""
        return "".join(f'<camera name="{n}" {attrs}/>' for n, attrs in self.cameras.items())

    def assets_xml(self) -> str:
        """Extra MJCF assets the objects use (default none)."""
        return ""

    def place(self, data: Any, config: Configuration) -> None:
        """Put the objects where ``config`` has them (``qpos`` of free bodies, mocap poses)."""
        raise NotImplementedError

    def moves(self, config: Configuration) -> Sequence[Move]:
        """The scripted demonstrator's phases in ``config``."""
        raise NotImplementedError

    def check(self, run: Run) -> Check:
        """Did the run do the task?"""
        raise NotImplementedError

    def demonstration_configurations(self) -> list[Configuration]:
        raise NotImplementedError

    def novel_configurations(self) -> list[Configuration]:
        raise NotImplementedError

    def random_configurations(self, n: int, seed: SeedLike = None) -> list[Configuration]:
        raise NotImplementedError

    def sense(self, data: Any, config: Configuration) -> Sequence[float] | None:
        """A reading of the task's own sensor at this step, or None (default: none)."""
        return None

    def demonstrator_check(self, run: Run) -> Check:
        """Did the demonstrator do its task (default :meth:`check`)?"""
        return run.check

    def truth(self, recording: Recording) -> dict[str, Any]:
        """Extra metadata of a demonstration, for scoring only (default none)."""
        return {}

    # -- configurations ----------------------------------------------------------------------
    def configuration(
        self, placements: Mapping[str, Any], speed: float = 1.0, name: str = ""
    ) -> Configuration:
        """A :class:`Configuration` of this task, checked against :attr:`layout`."""
        missing = sorted(set(self.layout) - set(placements))
        unknown = sorted(set(placements) - set(self.layout))
        if missing or unknown:
            raise SimulationError(
                f"a {self.name} configuration places {', '.join(self.layout)}; "
                + (f"missing {', '.join(missing)}" if missing else "")
                + ("; " if missing and unknown else "")
                + (f"unknown key(s) {', '.join(map(repr, unknown))}" if unknown else "")
            )
        config = Configuration(placements, speed, name)
        for key, size in self.layout.items():
            if len(config.placements[key]) != size:
                raise SimulationError(
                    f"configuration {name!r}: {key} must be {size} numbers (metres); "
                    f"got {placements[key]!r}"
                )
        return config

    def configuration_from_dict(self, data: Any) -> Configuration:
        """The configuration of :meth:`Configuration.to_dict`'s mapping."""
        if not isinstance(data, Mapping):
            raise SimulationError(
                f"a {self.name} configuration must be a JSON object with "
                f"{', '.join(self.layout)}; got {data!r}"
            )
        placements = {k: v for k, v in data.items() if k not in ("name", "speed")}
        return self.configuration(placements, data.get("speed", 1.0), data.get("name", ""))

    def save_configurations(self, configs: Sequence[Configuration], path: str | Path) -> None:
        """Write ``{"task": name, "configurations": [...]}`` JSON atomically."""
        from demoskill._atomic import write_text_atomic

        data = {"task": self.name, "configurations": [c.to_dict() for c in configs]}
        write_text_atomic(Path(path), json.dumps(data, indent=2) + "\n")

    def load_configurations(self, path: str | Path) -> list[Configuration]:
        """Read configurations written by :meth:`save_configurations` (or a bare JSON list)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SimulationError(f"cannot read configurations from {path}: {exc}") from None
        if isinstance(data, dict) and data.get("task", self.name) != self.name:
            raise SimulationError(f"{path}: configurations of {data['task']!r}, not {self.name!r}")
        items = data.get("configurations") if isinstance(data, dict) else data
        if not isinstance(items, list):
            raise SimulationError(f"{path}: expected a list under 'configurations'")
        configs = []
        for i, item in enumerate(items):
            try:
                configs.append(self.configuration_from_dict(item))
            except SimulationError as exc:
                raise SimulationError(f"{path}: configurations[{i}]: {exc}") from None
        return configs

    def configuration_from_scene(self, scene: Scene, name: str = "") -> Configuration:
        """The configuration whose objects are where ``scene`` (as perceived) has them.

        The default reads each placement as the (x, y) of the perceived object of that name
        (objects on the table); tasks whose placements are not that override it.
        """
        missing = [k for k in self.layout if k not in scene]
        if missing:
            raise SimulationError(
                f"a {self.name} scene needs {', '.join(self.layout)}; missing "
                f"{', '.join(missing)} (scene has {', '.join(scene.names) or 'nothing'})"
            )
        placements = {k: scene.position(k)[: self.layout[k]] for k in self.layout}
        return self.configuration(placements, name=name)

    # -- the model ---------------------------------------------------------------------------
    def model(self) -> Any:  # -> mujoco.MjModel
        """The task's scene, compiled once per process (shared read-only)."""
        return self._compiled()[0]

    def robot_index(self) -> RobotIndex:
        """The robot's addresses in :meth:`model`."""
        return self._compiled()[1]

    def free_bodies(self) -> dict[str, int]:
        """Free-jointed bodies (by joint name) and their ``qpos`` addresses."""
        return dict(self._compiled()[2])

    def _compiled(self) -> tuple[Any, RobotIndex, dict[str, int]]:
        cls = type(self)
        if cls not in _MODELS:
            mujoco = require_mujoco()
            xml = scene_xml(self.name, self.objects_xml(), self.cameras_xml(), self.assets_xml())
            model = compile_with_panda(xml)
            free = {
                model.joint(j).name: int(model.jnt_qposadr[j])
                for j in range(model.njnt)
                if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
            }
            _MODELS[cls] = (model, RobotIndex.of(model), free)
        return _MODELS[cls]

    def reset(self, data: Any, config: Configuration, q: np.ndarray | None = None) -> None:
        """The arm at ``q`` (default home), gripper open, objects placed; ``mj_forward``."""
        mujoco = require_mujoco()
        model = self.model()
        mujoco.mj_resetData(model, data)
        reset_robot(data, self.robot_index(), q)
        self.place(data, config)
        mujoco.mj_forward(model, data)

    def scene(self, config: Configuration) -> Scene:
        """What perception reports at the start: the pose of every :attr:`perceived` object.

        Each is the site of that name in the model (a fiducial, a block's centre), else the
        body of that name; quaternions x y z w.
        """
        mujoco = require_mujoco()
        model = self.model()
        data = mujoco.MjData(model)
        self.reset(data, config)
        objects = {}
        for name in self.perceived:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name) >= 0:
                k = model.site(name).id
                position, rotation = data.site_xpos[k], data.site_xmat[k].reshape(3, 3)
            else:
                k = model.body(name).id
                position, rotation = data.xpos[k], data.xmat[k].reshape(3, 3)
            objects[name] = ObjectPose(position.copy(), quaternion_from_rotation_matrix(rotation))
        return Scene(objects)

    # -- the scripted demonstrator -----------------------------------------------------------
    def waypoints(self, config: Configuration, home: np.ndarray) -> list[Waypoint]:
        """The :meth:`moves` resolved against the scene: end positions in the base frame."""
        scene = self.scene(config)
        out = []
        for move in self.moves(config):
            if move.offset is None:
                target = np.asarray(home, dtype=float)
            elif move.frame == ROBOT_FRAME:
                target = np.asarray(move.offset, dtype=float)
            else:
                pose = scene[move.frame]
                rotation = rotation_matrix_from_quaternion(pose.orientation)
                target = pose.position + rotation @ np.asarray(move.offset, dtype=float)
            out.append(
                Waypoint(move.name, move.duration, target, move.gripper, move.roll, move.frame)
            )
        return out

    def scripted_plan(self, config: Configuration, rate: float = CONTROL_RATE) -> ScriptedPlan:
        """The demonstrator's path in ``config``, sampled at ``rate`` Hz, starting at home with
        the hand pointing down (the home orientation)."""
        from demoskill.robot.panda import PandaKinematics

        home_position, home_quaternion = PandaKinematics().forward(HOME_Q)
        waypoints = self.waypoints(config, home_position)
        return minimum_jerk_plan(waypoints, home_position, home_quaternion, config.speed, rate)

    # -- execution ---------------------------------------------------------------------------
    def execute(
        self, trajectory: JointTrajectory, config: Configuration, hold: float | None = None
    ) -> Run:
        """Run joint commands with physics from the home pose in ``config``, and check success.

        Each command is held for its control interval (zero-order hold) as the set-point of
        the arm's position servos, with a velocity feed-forward ``q* + (d / k_p) q̇*`` that
        cancels the joint damping's lag; the gripper command drives both finger servos. After
        the last command the scene runs ``hold`` more seconds (default :attr:`hold_time`).
        """
        _check_trajectory(trajectory)
        mujoco = require_mujoco()
        started = time.perf_counter()
        model, index = self.model(), self.robot_index()
        data = mujoco.MjData(model)
        self.reset(data, config)
        hold = self.hold_time if hold is None else hold
        command_times, arm_ctrl, fingers, gripper = held_commands(
            trajectory, hold, index.arm_feedforward
        )
        times = command_times - command_times[0]
        qpos = np.empty((len(times), model.nq))
        sensed: list[tuple[float, ...]] = []

        def record(k: int) -> None:
            qpos[k] = data.qpos
            reading = self.sense(data, config)
            if reading is not None:
                sensed.append((times[k], *reading))

        run_commands(model, data, index, command_times, arm_ctrl, fingers, record)
        bodies = self.free_bodies()
        run = Run(
            config=config,
            times=times,
            qpos=qpos,
            joints=qpos[:, index.arm_qpos],
            gripper=gripper,
            finger_width=qpos[:, index.finger_qpos].sum(axis=1),
            object_positions={b: qpos[:, a : a + 3] for b, a in bodies.items()},
            object_quaternions={
                b: quaternion_xyzw_from_wxyz(qpos[:, a + 3 : a + 7]) for b, a in bodies.items()
            },
            sensed=np.array(sensed, dtype=float) if sensed else np.zeros((0, 1)),
            commands_end=float(times[len(trajectory.times) - 1]),
            check=Check(False, "not checked"),
            wall_time_s=0.0,
        )
        elapsed = time.perf_counter() - started
        return dataclasses.replace(run, check=self.check(run), wall_time_s=elapsed)

    def execute_plan(self, plan: Any, config: Configuration) -> Run:
        """Execute a Cartesian plan (a replay :class:`~demoskill.replay.Plan`, from home): IK
        and splines at :data:`CONTROL_RATE` (:func:`~demoskill.robot.trajectory.
        plan_to_joint_trajectory`), then :meth:`execute`.

        Raises
        ------
        KinematicsError
            A pose of the plan is unreachable.
        """
        from demoskill.robot.panda import PandaKinematics
        from demoskill.robot.trajectory import plan_to_joint_trajectory

        trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=CONTROL_RATE)
        return self.execute(trajectory, config)

    def record_demonstration(
        self, config: Configuration, control_rate: float = CONTROL_RATE
    ) -> Recording:
        """Run the scripted demonstrator in ``config`` with physics and record it.

        The Cartesian path goes through the same IK and spline step as a replayed plan
        (:func:`demoskill.robot.trajectory.plan_to_joint_trajectory`).

        Raises
        ------
        SimulationError
            When the demonstrator itself fails (the experiment would measure the wrong thing)
            or the arm cannot follow its path.
        """
        from demoskill.robot.panda import PandaKinematics
        from demoskill.robot.trajectory import plan_to_joint_trajectory

        started = time.perf_counter()
        plan = self.scripted_plan(config, rate=control_rate)
        try:
            trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=control_rate)
        except KinematicsError as exc:
            raise SimulationError(
                f"{self.name} configuration {config.name!r}: the arm cannot follow the "
                f"demonstrator's path: {exc}"
            ) from None
        planned = time.perf_counter()
        run = self.execute(trajectory, config)
        check = self.demonstrator_check(run)
        if not check.success:
            raise SimulationError(
                f"the scripted demonstrator failed in {self.name} configuration "
                f"{config.name!r} ({config.to_dict()}): {check.reason}"
            )
        timings = {"plan_ik_s": planned - started, "execute_s": run.wall_time_s}
        return Recording(config, plan, trajectory, run, timings)

    def demonstration(self, recording: Recording) -> Demonstration:
        """The raw recording, as a real robot's: ``x y z qx qy qz qw gripper`` at the control
        rate (the end-effector site's pose from the measured joints, the gripper command),
        the joint trajectory, the perceived scene at the start.

        Only the command period is kept (the hold window is the success check's). ``metadata``
        holds the task, the configuration and, for scoring only, the true phases
        (``"phases"``: name, start and end in seconds, the frame the phase acts in) and the
        task's steps (``"task_steps"``);
        the learner must not read them. Nothing is resampled or smoothed.
        """
        from demoskill.robot.panda import PandaKinematics

        run = recording.run
        keep = run.times <= run.commands_end + 1e-9
        joints = run.joints[keep]
        positions, quaternions = PandaKinematics().forward_many(joints)
        phases = recording.plan.phases
        metadata = {
            "task": self.name,
            "generator": f"scripted demonstrator ({type(self).__module__})",
            "config": recording.config.to_dict(),
            "speed": recording.config.speed,
            "control_rate_hz": float(recording.trajectory.rate),
            "phases": [p.to_dict() for p in phases],
            "task_steps": task_steps(phases, self.steps),
            "gripper": "command: 0 open, 1 closed",
        }
        return Demonstration(
            times=run.times[keep],
            values=np.column_stack([positions, quaternions, run.gripper[keep]]),
            channels=CARTESIAN_CHANNELS,
            joints=joints,
            joint_names=ARM_JOINTS,
            scene=self.scene(recording.config),
            name=recording.config.name or self.name,
            metadata=metadata | self.truth(recording),
        )

    def scripted_demonstration(self, config: Configuration) -> Demonstration:
        """:meth:`record_demonstration` then :meth:`demonstration` (picklable for workers)."""
        return self.demonstration(self.record_demonstration(config))


def task_steps(
    phases: Sequence[Any], steps: Sequence[tuple[str, Sequence[str]]]
) -> list[dict[str, Any]]:
    """The steps present in ``phases``: ``[{"name", "start", "end"}, ...]`` in time order.

    Each declared step spans its first to its last phase present; two declared steps may share
    a name (two returns home, each declared with its own phase).
    """
    out = []
    for step, names in steps:
        inside = [p for p in phases if p.name in names]
        if inside:
            out.append({"name": step, "start": inside[0].start, "end": inside[-1].end})
    return sorted(out, key=lambda s: s["start"])


def random_count(n: Any) -> int:
    """``n`` as a number of random configurations, or :class:`SimulationError`."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise SimulationError(f"number of random configurations must be an integer >= 0; got {n!r}")
    return int(n)


def _check_trajectory(trajectory: JointTrajectory) -> None:
    if trajectory.n_joints != len(HOME_Q) or trajectory.n_steps < 2:
        raise SimulationError(
            f"joint trajectory has {trajectory.n_joints} joints and {trajectory.n_steps} "
            f"steps; the Panda needs {len(HOME_Q)} joints and at least 2 steps"
        )
    gap = float(np.max(np.abs(trajectory.positions[0] - HOME_Q)))
    if gap > START_TOLERANCE:
        raise SimulationError(
            f"joint trajectory starts {gap:.3f} rad from the home pose (tolerance "
            f"{START_TOLERANCE} rad); runs start at home, so plan from the home pose"
        )
