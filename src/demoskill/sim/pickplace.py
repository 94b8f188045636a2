"""Experiment 1 of Niekum et al. (2012) in MuJoCo: configurations, the scripted demonstrator,
execution of joint commands with physics, and the success check.

The demonstrator plays the paper's hand-coded controllers: reach above the red block, descend,
grasp, lift, return home, move over the green block, descend, release, lift, return home, as one
continuous motion (each phase starts the moment the previous one ends). Each phase is a
minimum-jerk move of the end effector (Flash & Hogan 1985) with the hand pointing down; the
Cartesian path goes through the same IK and spline step as a replayed plan
(:func:`demoskill.robot.trajectory.plan_to_joint_trajectory`) and is executed with physics, so
the block is grasped by friction. What is recorded is what the paper records: the measured
joint angles and the gripper state over time, and each object's position at the start.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.demo import Demonstration, ObjectPose, Scene
from demoskill.exceptions import SimulationError
from demoskill.robot.trajectory import JointTrajectory, plan_to_joint_trajectory
from demoskill.rotations import quaternion_xyzw_from_wxyz
from demoskill.sim.assets import require_mujoco
from demoskill.sim.scene import (
    GREEN_BLOCK,
    GREEN_SIZE,
    HOME_Q,
    RED_BLOCK,
    RED_SIZE,
    TABLE_REGION,
    block_centre,
    build_model,
    held_commands,
    model_index,
    reset_data,
    run_commands,
)

BLOCKS = (RED_BLOCK, GREEN_BLOCK)
#: Smallest distance between the block centres in generated configurations, metres.
MIN_SEPARATION = 0.15
#: Default rate of joint commands and of the raw recording, Hz.
CONTROL_RATE = 100.0

# -- configurations ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PickPlaceConfig:
    """Where the blocks start, and how fast the demonstrator moves.

    Parameters
    ----------
    red, green : (x, y)
        Block centres on the table, metres, robot base frame.
    speed : float
        Demonstrator speed factor (phase durations are divided by it); default 1.
    name : str
    """

    red: tuple[float, float]
    green: tuple[float, float]
    speed: float = 1.0
    name: str = ""

    def __post_init__(self) -> None:
        for attr in ("red", "green"):
            try:
                xy = np.asarray(getattr(self, attr), dtype=float)
            except (TypeError, ValueError):
                xy = np.full(0, np.nan)  # not numbers: reported below
            if xy.shape != (2,) or not np.all(np.isfinite(xy)):
                raise SimulationError(
                    f"configuration {self.name!r}: {attr} must be (x, y) in metres; "
                    f"got {getattr(self, attr)!r}"
                )
            object.__setattr__(self, attr, (float(xy[0]), float(xy[1])))
        try:
            speed = float(self.speed)
        except (TypeError, ValueError):
            speed = np.nan
        if not np.isfinite(speed) or speed <= 0:
            raise SimulationError(
                f"configuration {self.name!r}: speed must be > 0; got {self.speed!r}"
            )
        object.__setattr__(self, "speed", speed)

    def scene(self) -> Scene:
        """The blocks' centres (and upright orientation) as a :class:`~demoskill.demo.Scene`."""
        upright = np.array([0.0, 0.0, 0.0, 1.0])
        return Scene(
            {
                RED_BLOCK: ObjectPose(block_centre(RED_BLOCK, self.red), upright),
                GREEN_BLOCK: ObjectPose(block_centre(GREEN_BLOCK, self.green), upright),
            }
        )

    @classmethod
    def from_scene(cls, scene: Scene, speed: float = 1.0, name: str = "") -> PickPlaceConfig:
        """The configuration whose blocks are where ``scene`` has them (x, y; z is ignored)."""
        try:
            red, green = scene.position(RED_BLOCK), scene.position(GREEN_BLOCK)
        except KeyError as exc:
            raise SimulationError(f"a pick-place scene needs both blocks: {exc}") from None
        return cls((red[0], red[1]), (green[0], green[1]), speed, name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "red": list(self.red),
            "green": list(self.green),
            "speed": self.speed,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PickPlaceConfig:
        """The configuration of :meth:`to_dict`'s mapping (``red``, ``green``, optional
        ``speed`` and ``name``).

        Raises
        ------
        SimulationError
            Not a mapping, a key missing or unknown (another object than the two blocks), or a
            value of the wrong kind.
        """
        if not isinstance(data, dict):
            raise SimulationError(
                f"a pick-place configuration must be a JSON object with 'red' and 'green'; "
                f"got {data!r}"
            )
        unknown = sorted(set(data) - {"red", "green", "speed", "name"})
        if unknown:
            raise SimulationError(
                f"a pick-place configuration has only 'red', 'green', 'speed' and 'name'; "
                f"got unknown key(s) {', '.join(map(repr, unknown))}"
            )
        try:
            return cls(
                red=tuple(data["red"]),
                green=tuple(data["green"]),
                speed=float(data.get("speed", 1.0)),
                name=str(data.get("name", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SimulationError(
                f"a pick-place configuration needs 'red' and 'green' as [x, y] (and optional "
                f"'speed', 'name'); got {data!r} ({exc})"
            ) from None


def demonstration_configurations() -> list[PickPlaceConfig]:
    """The paper's protocol: 5 demonstration configurations, the 5th the 1st at 1.5× speed.

    The red block is always to the robot's left of the green one (larger y), at varying
    places: an AR skill is a direction of motion, so reaching left and reaching right are two
    skills and a demonstration set that mixes them shares fewer skills across demonstrations
    (docs/segmentation.md measures both). The novel scenes, fixed and random, have no such
    restriction.
    """
    layouts = [
        ((0.45, 0.15), (0.55, -0.12)),
        ((0.60, 0.05), (0.42, -0.15)),
        ((0.40, 0.20), (0.60, -0.05)),
        ((0.55, 0.10), (0.45, -0.20)),
    ]
    configs = [PickPlaceConfig(r, g, 1.0, f"demo{i + 1}") for i, (r, g) in enumerate(layouts)]
    return [*configs, PickPlaceConfig(layouts[0][0], layouts[0][1], 1.5, "demo5")]


def novel_configurations() -> list[PickPlaceConfig]:
    """The 5 fixed novel test configurations (none equal to a demonstration's)."""
    layouts = [
        ((0.50, 0.05), (0.62, -0.18)),
        ((0.38, 0.18), (0.52, -0.02)),
        ((0.62, 0.05), (0.40, -0.15)),
        ((0.45, -0.20), (0.58, 0.18)),
        ((0.55, -0.02), (0.40, 0.20)),
    ]
    return [PickPlaceConfig(r, g, 1.0, f"novel{i + 1}") for i, (r, g) in enumerate(layouts)]


def random_configurations(
    n: int,
    seed: SeedLike = None,
    region: tuple[tuple[float, float], tuple[float, float]] = TABLE_REGION,
    min_separation: float = MIN_SEPARATION,
    red_left_of_green: bool = False,
) -> list[PickPlaceConfig]:
    """``n`` random configurations: both block centres uniform over ``region``, kept apart.

    The distribution: red and green centres independent and uniform on the rectangle
    ``region = ((x_min, x_max), (y_min, y_max))`` (default :data:`TABLE_REGION`, 0.35–0.65 m
    ahead of the base and ±0.25 m to the side, all reachable with the hand pointing down),
    conditioned on the centres being at least ``min_separation`` apart (rejection sampling)
    and, with ``red_left_of_green``, on the red centre having the larger y (the arrangement of
    :func:`demonstration_configurations`). Speed 1. The same seed gives the same
    configurations.
    """
    if n < 0:
        raise SimulationError(f"number of random configurations must be >= 0; got {n}")
    rng = as_generator(seed)
    (x0, x1), (y0, y1) = region
    low, high = np.array([x0, y0]), np.array([x1, y1])
    configs = []
    while len(configs) < n:
        red, green = rng.uniform(low, high), rng.uniform(low, high)
        if red_left_of_green and red[1] <= green[1]:
            continue
        if np.linalg.norm(red - green) >= min_separation:
            configs.append(
                PickPlaceConfig(tuple(red), tuple(green), 1.0, f"random{len(configs) + 1}")
            )
    return configs


def save_configurations(configs: Sequence[PickPlaceConfig], path: str | Path) -> None:
    """Write ``{"configurations": [...]}`` JSON atomically."""
    from demoskill._atomic import write_text_atomic

    data = {"task": "pick-place", "configurations": [c.to_dict() for c in configs]}
    write_text_atomic(Path(path), json.dumps(data, indent=2) + "\n")


def load_configurations(path: str | Path) -> list[PickPlaceConfig]:
    """Read configurations written by :func:`save_configurations` (or a bare JSON list)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SimulationError(f"cannot read configurations from {path}: {exc}") from None
    items = data.get("configurations") if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise SimulationError(f"{path}: expected a list under 'configurations'")
    configs = []
    for i, item in enumerate(items):
        try:
            configs.append(PickPlaceConfig.from_dict(item))
        except SimulationError as exc:
            raise SimulationError(f"{path}: configurations[{i}]: {exc}") from None
    return configs


# -- the scripted demonstrator ---------------------------------------------------------------

#: Height of the end-effector site above a grasped block's centre (fingertips ~1 cm above its
#: bottom), metres.
GRASP_OFFSET = 0.038
#: Clearance of the approach/lift poses above the grasp or release pose, metres.
APPROACH_HEIGHT = 0.10
#: Gap left under the red block when it is released over the green block, metres.
RELEASE_GAP = 0.005
#: The phases and their durations at speed 1 (seconds).
PHASES: tuple[tuple[str, float], ...] = (
    ("reach_red", 2.0),
    ("descend_red", 1.0),
    ("grasp", 0.7),
    ("lift_red", 1.0),
    ("home_1", 2.0),
    ("reach_green", 2.0),
    ("descend_green", 1.0),
    ("release", 0.5),
    ("lift_green", 1.0),
    ("home_2", 2.0),
)


@dataclass(frozen=True)
class Phase:
    """One phase of the scripted demonstration: ``name`` over ``[start, end)`` seconds."""

    name: str
    start: float
    end: float


@dataclass(frozen=True)
class ScriptedPlan:
    """The demonstrator's Cartesian plan (the shape :func:`plan_to_joint_trajectory` reads).

    Attributes
    ----------
    times : (n,) s; positions : (n, 3) m; quaternions : (n, 4) x y z w; gripper : (n,)
        command, 0 open, 1 closed; phases : the phases in order.
    """

    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray
    phases: tuple[Phase, ...]


def _minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile :math:`10 s^3 - 15 s^4 + 6 s^5` on ``s ∈ [0, 1]``."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _waypoints(config: PickPlaceConfig, home: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """End pose (site position) and gripper command of every phase of :data:`PHASES`."""
    red = block_centre(RED_BLOCK, config.red)
    green = block_centre(GREEN_BLOCK, config.green)
    grasp = red + np.array([0.0, 0.0, GRASP_OFFSET])
    release_height = GREEN_SIZE / 2 + RED_SIZE / 2 + RELEASE_GAP + GRASP_OFFSET
    release = green + np.array([0.0, 0.0, release_height])
    up = np.array([0.0, 0.0, APPROACH_HEIGHT])
    return [
        (grasp + up, 0.0),
        (grasp, 0.0),
        (grasp, 1.0),
        (grasp + up, 1.0),
        (home, 1.0),
        (release + up, 1.0),
        (release, 1.0),
        (release, 0.0),
        (release + up, 0.0),
        (home, 0.0),
    ]


#: The paper's five skills (Fig. 4) as groups of consecutive phases.
PAPER_SEGMENTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("reach_red", ("reach_red",)),
    ("pick", ("descend_red", "grasp", "lift_red")),
    ("home", ("home_1",)),
    ("place", ("reach_green", "descend_green", "release", "lift_green")),
    ("home", ("home_2",)),
)


def paper_segments(phases: Sequence[Phase]) -> list[dict[str, Any]]:
    """The phases grouped as the paper's five skills (Fig. 4): reach above red; descend, grasp
    and lift; return home; reach green, descend, release and lift; return home.

    Returns ``[{"name", "start", "end", "phases"}, ...]`` with times in seconds.
    """
    by_name = {p.name: p for p in phases}
    return [
        {
            "name": name,
            "start": by_name[members[0]].start,
            "end": by_name[members[-1]].end,
            "phases": list(members),
        }
        for name, members in PAPER_SEGMENTS
    ]


def scripted_plan(config: PickPlaceConfig, rate: float = CONTROL_RATE) -> ScriptedPlan:
    """The hand-coded pick-and-place path for ``config``, sampled at ``rate`` Hz.

    Every phase is a minimum-jerk move between its start and end (position and gripper) with a
    fixed downward hand orientation (the home orientation); durations are :data:`PHASES`
    divided by ``config.speed``; phases follow each other without pauses.
    """
    from demoskill.robot.panda import PandaKinematics

    home_position, home_quaternion = PandaKinematics().forward(HOME_Q)
    waypoints = _waypoints(config, home_position)
    return minimum_jerk_plan(PHASES, waypoints, home_position, home_quaternion, config.speed, rate)


def minimum_jerk_plan(
    phases: Sequence[tuple[str, float]],
    waypoints: Sequence[tuple[np.ndarray, float]],
    start: np.ndarray,
    quaternion: np.ndarray,
    speed: float = 1.0,
    rate: float = CONTROL_RATE,
) -> ScriptedPlan:
    """A path through ``waypoints``, one minimum-jerk move per phase, sampled at ``rate`` Hz.

    Phase ``k`` moves the position (m) and the gripper command from the end of phase ``k - 1``
    (``start`` and gripper 0 for the first) to ``waypoints[k]`` in ``phases[k][1] / speed``
    seconds along the profile of :func:`_minimum_jerk` (Flash & Hogan 1985):

    .. math:: x(t) = x_0 + (x_1 - x_0)\\,(10 s^3 - 15 s^4 + 6 s^5), \\quad s = t / T.

    The orientation is ``quaternion`` (x y z w) throughout; phases follow each other without
    pauses; the first sample is ``start`` at t = 0.

    Parameters
    ----------
    phases : sequence of (name, duration in s at speed 1)
    waypoints : sequence of ((3,) end position in m, end gripper command), one per phase
    start : (3,) position at t = 0, m
    quaternion : (4,) hand orientation, x y z w
    speed : duration divisor (> 0)
    rate : samples per second
    """
    position, gripper = np.asarray(start, dtype=float), 0.0
    times, positions, grippers, spans = [np.zeros(1)], [position[None]], [np.zeros(1)], []
    t = 0.0
    for (name, duration), (target, target_gripper) in zip(phases, waypoints, strict=True):
        duration /= speed
        n = max(2, round(duration * rate))
        s = _minimum_jerk(np.arange(1, n + 1) / n)
        times.append(t + duration * np.arange(1, n + 1) / n)
        positions.append(position + s[:, None] * (target - position))
        grippers.append(gripper + s * (target_gripper - gripper))
        spans.append(Phase(name, t, t + duration))
        t += duration
        position, gripper = target, target_gripper
    all_times = np.concatenate(times)
    return ScriptedPlan(
        times=all_times,
        positions=np.vstack(positions),
        quaternions=np.tile(quaternion, (len(all_times), 1)),
        gripper=np.concatenate(grippers),
        phases=tuple(spans),
    )


# -- execution with physics ------------------------------------------------------------------

#: Seconds the scene is simulated after the last command (the success check's window).
HOLD_TIME = 1.0
#: Largest distance of the first command from the home pose (rad) accepted by :func:`execute`.
START_TOLERANCE = 0.1


@dataclass(frozen=True)
class SuccessCheck:
    """Whether the red block rests on the green block's top face after the task.

    Attributes
    ----------
    success : bool
    reason : str
        ``"ok"`` or what failed.
    offset : (3,) red centre minus green centre at the end, in the green block's frame, m.
    drift : float
        Largest displacement of the red block during the hold window, metres.
    home_error : float
        Distance of the end effector from its home position at the end of the commands, m.
    """

    success: bool
    reason: str
    offset: np.ndarray
    drift: float
    home_error: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "reason": self.reason,
            "offset": self.offset.tolist(),
            "drift": self.drift,
            "home_error": self.home_error,
        }


@dataclass(frozen=True)
class ExecutionResult:
    """What one physics run of a joint trajectory measured, at the command rate.

    Attributes
    ----------
    times : (n,) seconds from the start; the last :data:`HOLD_TIME` s hold the final command.
    joints : (n, 7) measured arm joint angles, radians.
    gripper : (n,) gripper command (0 open, 1 closed) in force at each time.
    finger_width : (n,) measured opening between the fingers, metres.
    object_positions : name -> (n, 3) block centres, metres.
    object_quaternions : name -> (n, 4) block orientations, x y z w.
    commands_end : time (s) of the last command; the hold window starts here.
    check : SuccessCheck
    wall_time_s : wall-clock seconds the simulation took.
    """

    times: np.ndarray
    joints: np.ndarray
    gripper: np.ndarray
    finger_width: np.ndarray
    object_positions: dict[str, np.ndarray]
    object_quaternions: dict[str, np.ndarray]
    commands_end: float
    check: SuccessCheck
    wall_time_s: float

    @property
    def success(self) -> bool:
        return self.check.success

    def scene_at_start(self) -> Scene:
        """The blocks' measured poses at time 0 as a :class:`~demoskill.demo.Scene`."""
        return Scene(
            {
                name: ObjectPose(self.object_positions[name][0], self.object_quaternions[name][0])
                for name in BLOCKS
            }
        )


def _check_trajectory(trajectory: JointTrajectory) -> None:
    if trajectory.n_joints != len(HOME_Q):
        raise SimulationError(
            f"joint trajectory has {trajectory.n_joints} joints; the Panda has {len(HOME_Q)}"
        )
    if trajectory.n_steps < 2:
        raise SimulationError("joint trajectory needs at least 2 steps")
    gap = float(np.max(np.abs(trajectory.positions[0] - HOME_Q)))
    if gap > START_TOLERANCE:
        raise SimulationError(
            f"joint trajectory starts {gap:.3f} rad from the home pose (tolerance "
            f"{START_TOLERANCE} rad); runs start at home, so plan from the home pose"
        )


def execute(
    trajectory: JointTrajectory,
    config: PickPlaceConfig,
    hold: float = HOLD_TIME,
) -> ExecutionResult:
    """Run joint commands with physics from the home pose in the scene of ``config``.

    Each command is held for its control interval (zero-order hold) as the set-point of the
    arm's position servos, with a velocity feed-forward ``q* + (d / k_p) q̇*`` that cancels the
    joint damping's lag; the gripper command drives both finger servos. After the last command
    the scene runs ``hold`` more seconds and :func:`check_success` judges the result.

    Parameters
    ----------
    trajectory : JointTrajectory
        Starting within :data:`START_TOLERANCE` of :data:`~demoskill.sim.scene.HOME_Q`.
    config : PickPlaceConfig
        Where the blocks start.
    hold : float
        Seconds simulated after the commands end (default 1 s).

    Returns
    -------
    ExecutionResult
    """
    _check_trajectory(trajectory)
    mujoco = require_mujoco()
    started = time.perf_counter()
    model, index = build_model(), model_index()
    data = mujoco.MjData(model)
    reset_data(model, data, np.array(config.red), np.array(config.green))
    command_times, arm_ctrl, fingers, gripper = held_commands(
        trajectory, hold, index.arm_feedforward
    )
    n = len(command_times)
    joints = np.empty((n, len(HOME_Q)))
    width = np.empty(n)
    positions = {name: np.empty((n, 3)) for name in BLOCKS}
    quaternions = {name: np.empty((n, 4)) for name in BLOCKS}

    def record(k: int) -> None:
        joints[k] = data.qpos[index.arm_qpos]
        width[k] = data.qpos[index.finger_qpos].sum()
        for name in BLOCKS:
            adr = index.block_qpos[name]
            positions[name][k] = data.qpos[adr : adr + 3]
            quaternions[name][k] = data.qpos[adr + 3 : adr + 7]

    run_commands(model, data, index, command_times, arm_ctrl, fingers, record)
    times = command_times - command_times[0]
    quaternions = {name: quaternion_xyzw_from_wxyz(q) for name, q in quaternions.items()}
    commands_end = float(times[len(trajectory.times) - 1])
    check = check_success(times, joints, positions, quaternions, commands_end)
    return ExecutionResult(
        times=times,
        joints=joints,
        gripper=gripper,
        finger_width=width,
        object_positions=positions,
        object_quaternions=quaternions,
        commands_end=commands_end,
        check=check,
        wall_time_s=time.perf_counter() - started,
    )


#: The red block's bottom may be this far from the green block's top face (metres).
CONTACT_TOLERANCE = 0.005
#: Largest drift of the red block during the hold window (metres).
DRIFT_TOLERANCE = 0.005
#: Largest distance of the end effector from home when the commands end (metres).
HOME_TOLERANCE = 0.02


def check_success(
    times: np.ndarray,
    joints: np.ndarray,
    object_positions: dict[str, np.ndarray],
    object_quaternions: dict[str, np.ndarray],
    commands_end: float,
) -> SuccessCheck:
    """Did the red block end on the green block's top face, inside its footprint, and stay?

    Over the window ``times >= commands_end`` (the arm is home and the scene runs on for the
    hold time, 1 s by default), success requires at every instant: the red centre, in the green
    block's frame, within the green footprint (``|dx|, |dy| <= GREEN_SIZE / 2``) and at the
    height of resting on its top face (``|dz - (GREEN_SIZE + RED_SIZE) / 2| <=``
    :data:`CONTACT_TOLERANCE`), the red block moving less than :data:`DRIFT_TOLERANCE`, and
    the end effector within :data:`HOME_TOLERANCE` of home when the commands end.

    Parameters
    ----------
    times : (n,) s; joints : (n, 7) rad; object_positions / object_quaternions : name ->
        (n, 3) / (n, 4) x y z w; commands_end : s.
    """
    from scipy.spatial.transform import Rotation

    from demoskill.robot.panda import PandaKinematics

    window = times >= commands_end - 1e-9
    red = object_positions[RED_BLOCK][window]
    green = object_positions[GREEN_BLOCK][window]
    green_rotation = Rotation.from_quat(object_quaternions[GREEN_BLOCK][window])
    offsets = green_rotation.inv().apply(red - green)
    kinematics = PandaKinematics()
    home_position, _ = kinematics.forward(HOME_Q)
    end_position, _ = kinematics.forward(joints[int(np.argmax(window))])
    home_error = float(np.linalg.norm(end_position - home_position))
    drift = float(np.max(np.linalg.norm(red - red[0], axis=1)))
    half = GREEN_SIZE / 2
    resting = (GREEN_SIZE + RED_SIZE) / 2
    inside = np.all(np.abs(offsets[:, :2]) <= half)
    on_top = np.all(np.abs(offsets[:, 2] - resting) <= CONTACT_TOLERANCE)
    if not inside:
        reason = "red block not over the green block's footprint"
    elif not on_top:
        reason = "red block not resting on the green block's top face"
    elif drift > DRIFT_TOLERANCE:
        reason = f"red block moved {drift * 1e3:.1f} mm after the arm was home"
    elif home_error > HOME_TOLERANCE:
        reason = f"arm ended {home_error * 1e3:.0f} mm from home"
    else:
        reason = "ok"
    return SuccessCheck(reason == "ok", reason, offsets[-1], drift, home_error)


# -- recording demonstrations -----------------------------------------------------------------


@dataclass(frozen=True)
class DemonstrationRecording:
    """A scripted demonstration before conversion: the plan, its commands and the physics run."""

    config: PickPlaceConfig
    plan: ScriptedPlan
    trajectory: JointTrajectory
    execution: ExecutionResult
    timings: dict[str, float] = field(default_factory=dict)


def record_demonstration(
    config: PickPlaceConfig, control_rate: float = CONTROL_RATE
) -> DemonstrationRecording:
    """Run the scripted demonstrator in ``config`` with physics and record it.

    Raises
    ------
    SimulationError
        When the demonstrator itself fails the task (it should not: that would make the
        experiment measure the wrong thing).
    """
    from demoskill.robot.panda import PandaKinematics

    started = time.perf_counter()
    plan = scripted_plan(config, rate=control_rate)
    trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=control_rate)
    planned = time.perf_counter()
    execution = execute(trajectory, config)
    if not execution.success:
        raise SimulationError(
            f"the scripted demonstrator failed in configuration {config.name!r} "
            f"(red {config.red}, green {config.green}): {execution.check.reason}"
        )
    timings = {"plan_ik_s": planned - started, "execute_s": execution.wall_time_s}
    return DemonstrationRecording(config, plan, trajectory, execution, timings)


def demonstration_from_recording(
    recording: DemonstrationRecording, rate: float = 10.0
) -> Demonstration:
    """The 8-D demonstration ``x y z qx qy qz qw gripper`` of a recording.

    As in the paper: the recorded joint angles go through forward kinematics of the end-effector
    site, and the result is resampled to ``rate`` Hz (default 10) and smoothed
    (:func:`demoskill.preprocess.cartesian_from_joints`,
    :func:`demoskill.preprocess.preprocess_paper`).
    Only the command period is kept (the hold window is the success check's). ``metadata``
    holds the configuration, the speed and, for scoring only, the true phases
    (``"phases"``: name, start, end in seconds) and ``"phase_boundaries"`` (the 9 interior
    boundary times), and the same grouped into the paper's five skills
    (``"paper_segments"``, ``"paper_boundaries"``: 4 times; see :func:`paper_segments`); the
    learner must not read them.
    """
    from demoskill.preprocess import cartesian_from_joints, preprocess_paper
    from demoskill.robot.panda import PandaKinematics

    execution = recording.execution
    keep = execution.times <= execution.commands_end + 1e-9
    kinematics = PandaKinematics()
    phases = recording.plan.phases
    raw = Demonstration(
        times=execution.times[keep],
        values=np.column_stack([execution.joints[keep], execution.gripper[keep]]),
        channels=(*kinematics.joint_names, "gripper"),
        joints=execution.joints[keep],
        joint_names=kinematics.joint_names,
        scene=execution.scene_at_start(),
        name=recording.config.name or "pick_place",
        metadata={
            "task": "pick-place",
            "generator": "scripted demonstrator (demoskill.sim.pickplace)",
            "config": recording.config.to_dict(),
            "speed": recording.config.speed,
            "phases": [{"name": p.name, "start": p.start, "end": p.end} for p in phases],
            "phase_boundaries": [p.end for p in phases[:-1]],
            "paper_segments": paper_segments(phases),
            "paper_boundaries": [seg["end"] for seg in paper_segments(phases)[:-1]],
            "gripper": "command: 0 open, 1 closed",
        },
    )
    cartesian = cartesian_from_joints(raw, kinematics, gripper_channel="gripper")
    return preprocess_paper(cartesian, rate=rate)[0]


def scripted_demonstration(
    config: PickPlaceConfig, control_rate: float = CONTROL_RATE, rate: float = 10.0
) -> Demonstration:
    """Record the scripted demonstrator in ``config`` and return its 8-D demonstration."""
    return demonstration_from_recording(record_demonstration(config, control_rate), rate)
